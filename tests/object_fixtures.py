"""Shared values for the object-layer tests (not a test module)."""

from __future__ import annotations

from wbmpc.core.geometry import Pose2D
from wbmpc.object_layer.plan import ObjectSpec
from wbmpc.object_layer.workspaces import ObjectLayerConstants

#: Talos's object layer (it turns the table about the robot: ``[teleop] rotation_pivot``).
C = ObjectLayerConstants.from_model_file("talos")
#: Talos's 55 kg table 0.81 m ahead, held by its back handles.
TABLE = ObjectSpec(
    mass=55.0,
    viscous=30.0,
    coulomb=20.0,
    size=(0.8, 0.6, 0.75),
    handles=(((-0.45, 0.2, 0.9), (-0.45, -0.2, 0.9)),),
    pose=Pose2D(0.81, 0.0, 0.0),
)
