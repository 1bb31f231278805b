"""The MuJoCo closed loop: run settings, the loop and its cycles and ticks, the summary,
the library entry point run_scenario and the live teleop session.
"""
