"""The planner's typed values: the plan being executed, what the loop measured, one
cycle's report and the Sec. VII multi-body ZMP feedback (see
:mod:`wbmpc.planning.planner`). SI units: s, m, ms where named."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from wbmpc.core.geometry import Pose2D
from wbmpc.force.model import ForceModel
from wbmpc.object_layer.force_bound import ForceBound
from wbmpc.object_layer.layer import CycleReport, TeleopState
from wbmpc.object_layer.plan import ObjectPlan
from wbmpc.planning.hands import GraspSettle
from wbmpc.torso_layer.problem import TorsoHorizonSolution
from wbmpc.wholebody.references import GraspOffsets
from wbmpc.wholebody.trajectory import HorizonSolution, JointTrajectory, ResidualTrace


@dataclass(frozen=True, kw_only=True)
class PlanState:
    """The valid plan being executed, from ``start`` over the horizon."""

    start: float
    teleop: TeleopState
    plan: ObjectPlan
    trajectory: JointTrajectory
    torso: TorsoHorizonSolution
    grasp: GraspOffsets | None
    solution: HorizonSolution | None = None  # of ``trajectory``: seeds the next horizon
    settle: GraspSettle | None = None  # how the held object is brought onto the plan's
    # a stuck table's plan: its hand force unloads from this time (s) on, in the torso
    # layer's plan and the hands' Eq. 9 alike (wbmpc.force.planned.unloading); None: held
    unload_from: float | None = None


@dataclass(frozen=True, kw_only=True)
class Measurements:
    """What the closed loop measured at a cycle's start, for :meth:`Planner.measure`.

    Attributes:
        force_model: the force model fed with every wrench measurement so far (None:
            keep the planner's).
        table_in_plan: the real table in the plan's frame, ``D^-1 T_real`` (None: no
            table feedback).
        handles: (sites, 2, 3) the real handles of every grasp site in the plan's
            frame (m; None without an object or while both hands hold it).
        force_bound: what the held table needs against the most the balance allows
            (:func:`wbmpc.force.bound.force_bound`; None: no bound, the command's speed).
        table_stuck: the real table in the plan's frame once the run guard found it
            jammed while the hands hold it (None otherwise): the plan holds it there
            (:meth:`~wbmpc.object_layer.layer.ObjectLayer.hold_object`).
    """

    force_model: ForceModel | None = None
    table_in_plan: Pose2D | None = None
    handles: np.ndarray | None = None
    force_bound: ForceBound | None = None
    table_stuck: Pose2D | None = None


@dataclass(frozen=True, kw_only=True)
class ZmpFeedback:
    """The multi-body ZMP error of one joint horizon (Sec. VII), what a correction round
    takes.

    Attributes:
        times: (n,) the IK's sample times (s).
        model: (n, 2) ``zmp_mb - zmp_pm`` of this round (m): the point-mass model's
            error, which the next torso reference subtracts.
        planned: (n, 2) the first round's point-mass ZMP (m), what the torso layer planned.
        tracking: ``max |zmp_mb - planned|`` per round so far (m).
        zmp_ms: time spent on the multi-body ZMP over the rounds so far (ms).
    """

    times: np.ndarray
    model: np.ndarray
    planned: np.ndarray
    tracking: tuple[float, ...]
    zmp_ms: float


@dataclass(frozen=True, kw_only=True)
class ReplanReport:
    """One cycle: accepted or not (with reasons), time per layer (ms), IK work.

    ``ik_ms`` is the joint horizons (with validation); ``zmp_ms`` the multi-body
    ZMP evaluations; both summed over the correction rounds, like ``torso_ms``.
    """

    time: float
    accepted: bool
    reasons: tuple[str, ...]
    object_ms: float
    torso_ms: float
    ik_ms: float
    zmp_ms: float
    total_ms: float
    ik_steps: int
    # max |zmp_mb - zmp_pm,0| per round (m): whole-body ZMP against the ZMP the
    # torso layer planned in the first round, before and after each correction
    zmp_errors: tuple[float, ...] = field(default=())
    # the new horizon's task residuals per sample (accepted or not), for joint-space reports
    residuals: ResidualTrace | None = field(default=None, repr=False)
    trajectory: JointTrajectory | None = field(default=None, repr=False)
    # the object layer's account of the cycle (mode decision, refusal, velocity bound)
    cycle: CycleReport | None = field(default=None, repr=False)
