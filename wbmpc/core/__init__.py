"""Shared ground of every layer: errors (one tree under WbmpcError), planar geometry,
the feet, the robot model (Pinocchio, from the example-robot-data wheel), model files and
the shipped data files. Imports nothing else of wbmpc.
"""
