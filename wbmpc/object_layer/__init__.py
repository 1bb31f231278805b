"""The object layer (paper Sec. III, IV, VI): teleoperation commands and the mode machine,
the footstep plan and its ZMP reference, the workspaces P and W_T, and the layer that turns
each command into an object path, footsteps, support polygons and torso boxes.
"""
