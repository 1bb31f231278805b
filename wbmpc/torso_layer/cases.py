"""Torso-layer test and benchmark cases, defined as data (``problems/torso/*.toml``).

A case file holds ``[[case]]`` tables; each names a straight walk (number of
steps, step length, timing), a hand force step, how the force is predicted,
and optional narrower feet or a torso box. Fields and units:

    name            str    case name
    steps           int    number of swings (0: stand)
    step_length     float  m, forward distance between consecutive footprints
    start           float  s, first lift after this much standing (default 1.0)
    duration        float  s, simulated time
    force           float  N, hand force on the object along +x after force_time
    force_time      float  s (default 3.0)
    prediction      str    "exact" | "reactive"
    foot_shrink     float  m, every sole edge moved inwards (narrow support)
    torso_half_width float m, |y_r - y_mid| bound on the point mass (torso box)
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import Field

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.feet import FootGeometry
from wbmpc.core.geometry import ConvexPolygon, Pose2D
from wbmpc.core.model import RobotModelFile, load_model_file
from wbmpc.core.schema import Index, Name, NonNegative, Positive, Schema, read_toml, validate
from wbmpc.object_layer.footsteps import Footstep, FootstepPlan
from wbmpc.torso_layer.cart_table import CartTableParams
from wbmpc.torso_layer.cart_table_loop import PREDICTIONS, TorsoScenario


class TorsoCase(Schema):
    """One ``[[case]]`` table (fields and units: the module docstring)."""

    name: Name
    steps: Index = 0
    step_length: float = 0.0
    start: float = 1.0
    duration: Positive
    force: float = 0.0
    force_time: float = 3.0
    prediction: Literal[PREDICTIONS] = "exact"
    foot_shrink: NonNegative = 0.0
    torso_half_width: Positive | None = None


class TorsoCaseFile(Schema):
    """A torso case file: one or more ``[[case]]`` tables."""

    case: Annotated[tuple[TorsoCase, ...], Field(min_length=1)]


def straight_walk(
    steps: int,
    step_length: float,
    foot: FootGeometry,
    half_stance_width: float,
    step_period: float,
    double_support: float,
    start: float = 1.0,
) -> FootstepPlan:
    """Walk along +x: right foot first, each landing ``step_length`` past the other foot."""
    swings = []
    for k in range(steps):
        side = "right" if k % 2 == 0 else "left"
        y = -half_stance_width if side == "right" else half_stance_width
        x = step_length * (k + 1) if k < steps - 1 else step_length * k
        lift = start + k * step_period
        swings.append(Footstep(side, Pose2D(x, y, 0.0), lift, lift + step_period - double_support))
    return FootstepPlan(
        initial_left=Pose2D(0.0, half_stance_width, 0.0),
        initial_right=Pose2D(0.0, -half_stance_width, 0.0),
        steps=tuple(swings),
        foot=foot,
        transfer_time=double_support,
    )


def force_step(magnitude: float, at: float):
    """Hand force profile: 0 before ``at``, ``magnitude`` N along +x after."""

    def profile(times):
        t = np.atleast_1d(np.asarray(times, dtype=float))
        return np.column_stack([np.where(t >= at, magnitude, 0.0), np.zeros(t.size)])

    return profile


def load_torso_cases(
    path: str | Path,
    model: RobotModelFile | str = "talos",
    unfit: list[tuple[str, str]] | None = None,
) -> list[TorsoScenario]:
    """Read a case file into closed-loop scenarios (refusing bad fields by name).

    A case the robot's feet cannot take (a ``foot_shrink`` that leaves no sole) raises
    InvalidProblemError naming ``case[i].foot_shrink``; with an ``unfit`` list it is
    left out and ``(name, reason)`` appended there instead (a benchmark over robots)."""
    path = Path(path)
    model = model if isinstance(model, RobotModelFile) else load_model_file(model)
    cases = validate(TorsoCaseFile, read_toml(path, "case file not found"), path).case
    params = CartTableParams.from_model_file(model)
    foot = FootGeometry(model.foot.front, model.foot.back, model.foot.half_width)
    scenarios = []
    for index, case in enumerate(cases):
        try:
            case_foot = foot.shrink(case.foot_shrink) if case.foot_shrink else foot
        except InvalidProblemError as exc:
            reason = f"foot_shrink {case.foot_shrink} m leaves no sole ({exc.reason})"
            if unfit is None:
                raise InvalidProblemError(f"case[{index}].foot_shrink", reason) from exc
            unfit.append((case.name, reason))
            continue
        plan = straight_walk(
            case.steps,
            case.step_length,
            case_foot,
            model.foot.half_stance_width,
            model.gait.step_period,
            model.gait.double_support,
            case.start,
        )
        bounds = None
        if case.torso_half_width is not None:
            bounds = _torso_corridor(plan, case.torso_half_width)
        scenarios.append(
            TorsoScenario(
                name=case.name,
                plan=plan,
                params=params,
                duration=case.duration,
                actual_force=force_step(case.force, case.force_time),
                prediction=case.prediction,
                torso_bounds=bounds,
            )
        )
    return scenarios


def _torso_corridor(plan: FootstepPlan, half_width: float):
    """A box on the point mass: |y - y_mid| <= half_width, x free within 10 m.

    ``y_mid`` is the midline of the feet placed at ``t`` (the swing foot's
    previous placement while it swings); one polygon per placement.
    """
    placements = plan.placements()
    starts = np.array([t for t, _, _ in placements])
    boxes = [
        ConvexPolygon.rectangle(Pose2D(0.0, (left.y + right.y) / 2.0, 0.0), 10.0, 10.0, half_width)
        for _, left, right in placements
    ]

    def bounds(t: float) -> ConvexPolygon:
        return boxes[max(int(np.searchsorted(starts, t, side="right")) - 1, 0)]

    return bounds
