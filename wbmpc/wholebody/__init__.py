"""The whole-body layer (paper Sec. V): a differential QP IK on Pinocchio, the 2 s joint
horizon it solves and validates, and the multi-body ZMP it is checked with.

The IK is composed as pink composes its own: tasks (:mod:`~wbmpc.wholebody.tasks`,
each an error and its Jacobian), a box on the step
(:class:`~wbmpc.wholebody.limits.ConfigurationLimit`) and one QP per step
(:class:`~wbmpc.wholebody.ik.WholeBodyIK`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from wbmpc.core.lazy import lazy_exports

#: Public name -> the module that defines it (imported on first use: importing one
#: submodule does not import its siblings; wbmpc.core.lazy).
_WHERE = {
    "HorizonSolution": "wbmpc.wholebody.trajectory",
    "JointTrajectory": "wbmpc.wholebody.trajectory",
    "horizon_times": "wbmpc.wholebody.horizon",
    "solve_horizon": "wbmpc.wholebody.horizon",
    "validate": "wbmpc.wholebody.horizon",
    "WholeBodyIK": "wbmpc.wholebody.ik",
    "ConfigurationLimit": "wbmpc.wholebody.limits",
    "multibody_zmp": "wbmpc.wholebody.multibody_zmp",
    "zmp_error": "wbmpc.wholebody.multibody_zmp",
    "GraspOffsets": "wbmpc.wholebody.references",
    "ObjectTrajectory": "wbmpc.wholebody.references",
    "TorsoReference": "wbmpc.wholebody.references",
    "ComTask": "wbmpc.wholebody.tasks",
    "HandTask": "wbmpc.wholebody.tasks",
    "PostureTask": "wbmpc.wholebody.tasks",
    "SoleTask": "wbmpc.wholebody.tasks",
    "Task": "wbmpc.wholebody.tasks",
    "TorsoOrientationTask": "wbmpc.wholebody.tasks",
    "default_tasks": "wbmpc.wholebody.tasks",
    "IKStep": "wbmpc.wholebody.types",
    "IKTargets": "wbmpc.wholebody.types",
    "TaskResiduals": "wbmpc.wholebody.types",
    "TaskTerm": "wbmpc.wholebody.types",
}

__all__ = sorted(_WHERE)
__getattr__, __dir__ = lazy_exports(__name__, _WHERE)

if TYPE_CHECKING:  # what type checkers and editors see
    from wbmpc.wholebody.horizon import (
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
    from wbmpc.wholebody.trajectory import HorizonSolution, JointTrajectory
    from wbmpc.wholebody.types import IKStep, IKTargets, TaskResiduals, TaskTerm
