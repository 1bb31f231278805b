"""wbmpc: humanoid teleoperation for whole-body manipulation.

A reimplementation of Stilman, Nishiwaki and Kagami, *Humanoid Teleoperation for Whole
Body Manipulation*, on PAL Talos: the object layer turns joystick commands into an object
path and footsteps (Sec. VI), the torso layer balances the ZMP with the predicted hand
force, by a receding-horizon QP or the LQ preview law (Sec. VII), the whole-body IK turns
both into joints (Sec. V), replanned every 150 ms and run closed loop in MuJoCo.
SI units everywhere: m, s, kg, N, rad.

    >>> import wbmpc
    >>> result = wbmpc.run_scenario("push_pull", wbmpc.RunSettings(duration=3.0))
    >>> wbmpc.lq_preview_gains(0.814, 0.005, 320).integral   # Kajita's published 618.7

The names below are the public API; each is loaded on first use, so ``import wbmpc``
stays light (neither MuJoCo nor matplotlib is imported until a run or a plot needs it).
The layers themselves are the subpackages, bottom to top: ``core``, ``qp``,
``object_layer``, ``force``, ``torso_layer``, ``wholebody``, ``sim``, ``planning``,
``teleop``, ``reliability``, ``record``, ``scenario``, ``loop``, ``sweep``, ``cli``.
"""

from __future__ import annotations

import logging
from importlib import import_module
from typing import TYPE_CHECKING, Any

from wbmpc.core import started  # the first wbmpc import: first_tick_s counts from it
from wbmpc.core.errors import (
    InfeasibleProblemError,
    InvalidProblemError,
    InvalidTrajectoryError,
    ModelFileError,
    SolverError,
    WbmpcError,
)
from wbmpc.core.lazy import lazy_exports
from wbmpc.core.numba_cache import configure as _configure_numba_cache
from wbmpc.core.version import __version__

try:  # kernels cached by their sources' hash (wbmpc.core.numba_cache)
    _configure_numba_cache()
except (OSError, RuntimeError):  # no sources to read, no home: numba's own default
    pass

# A library says what happens through the ``wbmpc`` loggers and prints nothing itself;
# the command line shows them as console lines (wbmpc.record.progress.console_logging).
logging.getLogger("wbmpc").addHandler(logging.NullHandler())

#: Public name -> the module that defines it (imported on first access); ``"module:attr"``
#: where the module's own name for it differs.
_LAZY = {
    # geometry and the robot
    "Pose2D": "wbmpc.core.geometry",
    "ConvexPolygon": "wbmpc.core.geometry",
    "FootGeometry": "wbmpc.core.feet",
    "RobotModel": "wbmpc.core.robot",
    "load_robot": "wbmpc.core.robot",
    # object layer (Sec. III, IV, VI)
    "Mode": "wbmpc.object_layer.commands",
    "TeleopCommand": "wbmpc.object_layer.commands",
    "Footstep": "wbmpc.object_layer.footsteps",
    "FootstepPlan": "wbmpc.object_layer.footsteps",
    "ObjectLayer": "wbmpc.object_layer.layer",
    "ObjectPlan": "wbmpc.object_layer.plan",
    # force model (Sec. VIII-A)
    "make_force_model": "wbmpc.force.registry",
    # torso layer (Sec. VII)
    "CartTableParams": "wbmpc.torso_layer.cart_table",
    "lq_preview_gains": "wbmpc.torso_layer.lq_preview",
    "TorsoHorizonProblem": "wbmpc.torso_layer.problem",
    "TorsoHorizonSolution": "wbmpc.torso_layer.problem",
    "build_torso_problem": "wbmpc.torso_layer.problem",
    "solve_torso_horizon": "wbmpc.torso_layer.solve",
    "TorsoSolver": "wbmpc.torso_layer.solve",
    # whole-body IK (Sec. V)
    "WholeBodyIK": "wbmpc.wholebody.ik",
    "solve_horizon": "wbmpc.wholebody.horizon",
    "TorsoReference": "wbmpc.wholebody.references",
    "ik_case": "wbmpc.wholebody.cases:make_case",  # the IK's canonical plans (goldens)
    # the 150 ms replan
    "Planner": "wbmpc.planning.planner",
    # scenarios and runs
    "Scenario": "wbmpc.scenario.file",
    "find_scenario": "wbmpc.scenario.shipped",
    "shipped_scenarios": "wbmpc.scenario.shipped",
    "RunSettings": "wbmpc.loop.settings",
    "RunResult": "wbmpc.loop.run",
    "run_scenario": "wbmpc.loop.run",
    "read_trace": "wbmpc.record.trace",
    "Event": "wbmpc.record.events",
    "Kind": "wbmpc.record.events",
    # sweeps on Ray (Ray itself is imported when a sweep starts)
    "load_sweep": "wbmpc.sweep.spec",
    "run_sweep": "wbmpc.sweep.sweep",
}

__all__ = [
    "InfeasibleProblemError",
    "InvalidProblemError",
    "InvalidTrajectoryError",
    "ModelFileError",
    "SolverError",
    "WbmpcError",
    "__version__",
    *_LAZY,
]


__getattr__, __dir__ = lazy_exports(__name__, _LAZY)


if TYPE_CHECKING:  # what type checkers and editors see
    from wbmpc.core.feet import FootGeometry
    from wbmpc.core.geometry import ConvexPolygon, Pose2D
    from wbmpc.core.robot import RobotModel, load_robot
    from wbmpc.force.registry import make_force_model
    from wbmpc.loop.run import RunResult, run_scenario
    from wbmpc.loop.settings import RunSettings
    from wbmpc.object_layer.commands import Mode, TeleopCommand
    from wbmpc.object_layer.footsteps import Footstep, FootstepPlan
    from wbmpc.object_layer.layer import ObjectLayer
    from wbmpc.object_layer.plan import ObjectPlan
    from wbmpc.planning.planner import Planner
    from wbmpc.record.events import Event, Kind
    from wbmpc.record.trace import read_trace
    from wbmpc.scenario.file import Scenario
    from wbmpc.scenario.shipped import find_scenario, shipped_scenarios
    from wbmpc.sweep.spec import load_sweep
    from wbmpc.sweep.sweep import run_sweep
    from wbmpc.torso_layer.cart_table import CartTableParams
    from wbmpc.torso_layer.lq_preview import lq_preview_gains
    from wbmpc.torso_layer.problem import (
        TorsoHorizonProblem,
        TorsoHorizonSolution,
        build_torso_problem,
    )
    from wbmpc.torso_layer.solve import TorsoSolver, solve_torso_horizon
    from wbmpc.wholebody.cases import make_case as ik_case
    from wbmpc.wholebody.horizon import solve_horizon
    from wbmpc.wholebody.ik import WholeBodyIK
    from wbmpc.wholebody.references import TorsoReference
