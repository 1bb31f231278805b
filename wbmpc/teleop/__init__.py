"""The operator (paper Sec. III): command sources (script, recording, keyboard, pad),
operator tasks and the autopilot that performs them, the operator display of Fig. 2.
"""
