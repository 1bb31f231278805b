"""wbmpc: humanoid teleoperation for whole-body manipulation.

Layers (paper: Stilman, Nishiwaki, Kagami): object trajectory and footsteps,
torso trajectory balancing the ZMP with the hand force, whole-body joints.
SI units everywhere: m, s, kg, N, rad.
"""

from wbmpc.core.errors import (
    InfeasibleProblemError,
    InvalidProblemError,
    ModelFileError,
    SolverError,
    WbmpcError,
)

__all__ = [
    "InfeasibleProblemError",
    "InvalidProblemError",
    "ModelFileError",
    "SolverError",
    "WbmpcError",
]
