"""The whole-body layer (paper Sec. V): a differential QP IK on Pinocchio, the 2 s joint
horizon it solves and validates, and the multi-body ZMP it is checked with.

The IK is composed as pink composes its own: tasks (:mod:`~wbmpc.wholebody.tasks`,
each an error and its Jacobian), a box on the step
(:class:`~wbmpc.wholebody.limits.ConfigurationLimit`) and one QP per step
(:class:`~wbmpc.wholebody.ik.WholeBodyIK`).
"""

from wbmpc.wholebody.horizon import (
    HorizonSolution,
    JointTrajectory,
    horizon_times,
    solve_horizon,
    validate,
)
from wbmpc.wholebody.ik import WholeBodyIK
from wbmpc.wholebody.limits import ConfigurationLimit
from wbmpc.wholebody.multibody_zmp import multibody_zmp, zmp_error
from wbmpc.wholebody.references import GraspOffsets, ObjectTrajectory, TorsoReference
from wbmpc.wholebody.tasks import (
    ComTask,
    HandTask,
    PostureTask,
    SoleTask,
    Task,
    TorsoOrientationTask,
    default_tasks,
)
from wbmpc.wholebody.types import IKStep, IKTargets, TaskResiduals, TaskTerm

__all__ = [
    "ComTask",
    "ConfigurationLimit",
    "GraspOffsets",
    "HandTask",
    "HorizonSolution",
    "IKStep",
    "IKTargets",
    "JointTrajectory",
    "ObjectTrajectory",
    "PostureTask",
    "SoleTask",
    "Task",
    "TaskResiduals",
    "TaskTerm",
    "TorsoOrientationTask",
    "TorsoReference",
    "WholeBodyIK",
    "default_tasks",
    "horizon_times",
    "multibody_zmp",
    "solve_horizon",
    "validate",
    "zmp_error",
]
