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

import numpy as np

from wbmpc.core.config import ModelFile
from wbmpc.core.errors import ModelFileError
from wbmpc.core.feet import FootGeometry
from wbmpc.core.geometry import ConvexPolygon, Pose2D
from wbmpc.object_layer.footsteps import Footstep, FootstepPlan
from wbmpc.torso_layer.cart_table import CartTableParams
from wbmpc.torso_layer.cart_table_loop import PREDICTIONS, TorsoScenario

_FIELDS = {
    "name": str,
    "steps": int,
    "step_length": float,
    "start": float,
    "duration": float,
    "force": float,
    "force_time": float,
    "prediction": str,
    "foot_shrink": float,
    "torso_half_width": float,
}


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
        Pose2D(0.0, half_stance_width, 0.0),
        Pose2D(0.0, -half_stance_width, 0.0),
        tuple(swings),
        foot,
        transfer_time=double_support,
    )


def force_step(magnitude: float, at: float):
    """Hand force profile: 0 before ``at``, ``magnitude`` N along +x after."""

    def profile(times):
        t = np.atleast_1d(np.asarray(times, dtype=float))
        return np.column_stack([np.where(t >= at, magnitude, 0.0), np.zeros(t.size)])

    return profile


def load_torso_cases(path: str | Path, model: ModelFile | str = "talos") -> list[TorsoScenario]:
    """Read a case file into closed-loop scenarios (refusing bad fields by name)."""
    import tomllib

    path = Path(path)
    model = model if isinstance(model, ModelFile) else ModelFile.load(model)
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ModelFileError(path, "<file>", str(exc)) from exc
    cases = data.get("case")
    if not isinstance(cases, list) or not cases:
        raise ModelFileError(path, "case", "expected one or more [[case]] tables")
    params = CartTableParams.from_model(model)
    foot = FootGeometry(
        model.number("foot.front", positive=True),
        model.number("foot.back", positive=True),
        model.number("foot.half_width", positive=True),
    )
    half_width = model.number("foot.half_stance_width", positive=True)
    step_period = model.number("gait.step_period", positive=True)
    double_support = model.number("gait.double_support", positive=True)
    scenarios = []
    for k, case in enumerate(cases):
        where = f"case[{k}]"
        for key, value in case.items():
            expected = _FIELDS.get(key)
            if expected is None:
                raise ModelFileError(
                    path, f"{where}.{key}", f"unknown field; known: {sorted(_FIELDS)}"
                )
            if expected is float and isinstance(value, int) and not isinstance(value, bool):
                value = float(value)
            if not isinstance(value, expected) or isinstance(value, bool):
                raise ModelFileError(path, f"{where}.{key}", f"expected {expected.__name__}")
        for key in ("name", "duration"):
            if key not in case:
                raise ModelFileError(path, f"{where}.{key}", "missing field")
        prediction = case.get("prediction", "exact")
        if prediction not in PREDICTIONS:
            raise ModelFileError(path, f"{where}.prediction", f"expected one of {PREDICTIONS}")
        shrink = case.get("foot_shrink", 0.0)
        case_foot = foot.shrink(shrink) if shrink else foot
        plan = straight_walk(
            case.get("steps", 0),
            case.get("step_length", 0.0),
            case_foot,
            half_width,
            step_period,
            double_support,
            case.get("start", 1.0),
        )
        bounds = None
        if "torso_half_width" in case:
            bounds = _torso_corridor(plan, case["torso_half_width"])
        scenarios.append(
            TorsoScenario(
                name=case["name"],
                plan=plan,
                params=params,
                duration=case["duration"],
                actual_force=force_step(case.get("force", 0.0), case.get("force_time", 3.0)),
                prediction=prediction,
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
