"""A plan's trajectories sampled where the planner needs them: the torso layer's point
mass between its samples (:func:`torso_state_at`), its CoM (:func:`torso_com`), the hand
force it was planned under (:func:`torso_force_at`) and the point where the hands' force
acts (:func:`hand_midpoints`); a force profile continued from the plan it replaces
(:func:`continued_force`), and one evaluated once on the grids a replan samples it on
(:class:`ProfileOnGrids`). SI units: m, s, N.
"""

from __future__ import annotations

import numpy as np

from wbmpc.core.geometry import interp_columns
from wbmpc.force.model import ForceModel, fade_weight
from wbmpc.force.planned import planned_prediction
from wbmpc.object_layer.plan import ObjectPlan
from wbmpc.torso_layer.cart_table import CartTableParams
from wbmpc.torso_layer.problem import TorsoHorizonSolution


def torso_state_at(torso: TorsoHorizonSolution, t: float, k: int):
    """The point mass's state (2, 3) at ``t`` and the jerk (2,) applied just before it.

    On the torso grid (``t = times[k]``) they are ``states[k]`` and ``jerks[k - 1]``;
    between two samples (a planning delay that is not a multiple of the QP period) the
    state is ``states[j]`` carried exactly over ``tau = t - times[j]`` by the constant
    jerk ``jerks[j]`` of that interval: ``p + v tau + a tau^2/2 + j tau^3/6``, ``v + a tau
    + j tau^2/2``, ``a + j tau``.
    """
    times = torso.times
    if abs(t - times[k]) <= 1e-9:
        return torso.states[k], torso.jerks[k - 1]
    j = int(np.searchsorted(times, t, side="right")) - 1
    tau, s, jerk = t - times[j], torso.states[j], torso.jerks[j]
    p, v, a = s[:, 0], s[:, 1], s[:, 2]
    state = np.column_stack([
        p + v * tau + a * tau**2 / 2.0 + jerk * tau**3 / 6.0,
        v + a * tau + jerk * tau**2 / 2.0,
        a + jerk * tau,
    ])  # fmt: skip
    return state, jerk


def torso_com(torso: TorsoHorizonSolution):
    """``times -> (n, 2)``: the torso layer's planned CoM, linear between its samples."""
    com = torso.com_positions

    def sample(times):
        times = np.atleast_1d(np.asarray(times, dtype=float))
        return interp_columns(times, torso.times, com[:, :2])

    return sample


def torso_force_at(torso: TorsoHorizonSolution, params: CartTableParams, t: float) -> np.ndarray:
    """The hand force (2,) N on the object the torso plan was solved under, at ``t``: Eq. 4
    solved for it at the plan's samples (its ZMP is the point mass's under that force),
    linear between them as the predicted force profile is (``params``: the plan's)."""
    force = params.hand_force(torso.states, torso.zmp)
    return interp_columns(np.array([float(t)]), torso.times, force)[0]


def continued_force(profile, start: float, force0: np.ndarray, blend: float):
    """``profile`` (``times -> (n, 2)`` N) made to start at ``force0`` (2,) at ``start``:
    its jump there, ``force0 - profile(start)``, is added back and fades out linearly over
    ``blend`` s. From ``start + blend`` on it is ``profile`` itself."""
    jump = np.asarray(force0, dtype=float) - profile(np.array([float(start)]))[0]

    def force_at(times):
        times = np.atleast_1d(np.asarray(times, dtype=float))
        return profile(times) + fade_weight(times, start, blend)[:, None] * jump

    return force_at


class ProfileOnGrids:
    """A force profile ``times -> (n, 2)`` (N) evaluated once, on ``grids`` joined.

    A replan samples the force model's prediction on three grids: the torso layer's, the
    switch's one instant (:func:`continued_force`) and the whole-body IK's; each
    prediction builds the planned motion, the friction law and the residual anew, about
    10 % of a replan three times over. Every force model predicts row by row (a row's
    force depends on its own time only), so the rows of one evaluation on the joined
    grids are the same numbers as an evaluation on each grid alone. A call with one of
    ``grids`` returns its rows (a copy); any other times are evaluated then.
    """

    def __init__(self, profile, grids):
        self.profile = profile
        self.grids = [np.atleast_1d(np.asarray(g, dtype=float)) for g in grids]
        values = np.asarray(profile(np.concatenate(self.grids)), dtype=float)
        ends = np.cumsum([g.size for g in self.grids])
        self._values = np.split(values, ends[:-1])

    def __call__(self, times) -> np.ndarray:
        times = np.atleast_1d(np.asarray(times, dtype=float))
        for grid, values in zip(self.grids, self._values, strict=True):
            if grid.shape == times.shape and np.array_equal(grid, times):
                return values.copy()
        return self.profile(times)


def replan_force_profile(
    model: ForceModel, plan: ObjectPlan, unload_from: float | None, grids
) -> ProfileOnGrids:
    """The force a replan plans for (:func:`~wbmpc.force.planned.planned_prediction`: the
    model's prediction on ``plan``, or a stuck table's push unloading from
    ``unload_from``: the hands stop pushing into it, the torso leans for less and less,
    and the release that follows costs no balance), on ``grids``."""

    def profile(times):
        return planned_prediction(model, plan, times, unload_from).force

    return ProfileOnGrids(profile, grids)


def hand_midpoints(plan: ObjectPlan, times: np.ndarray, robot: np.ndarray) -> np.ndarray:
    """Mean of ``plan.hand_targets(t)`` (n, 3) at ``times``, ``robot`` the p_R samples:
    the grasped handle pair's midpoint on the object, else p_H placed from p_R."""
    if plan.grasp is not None and plan.obj is not None:
        handles = np.asarray(plan.obj.handles[plan.grasp.site], dtype=float)
        local, height = handles[:, :2].mean(axis=0), float(handles[:, 2].mean())
        poses = plan.object_track.sample(times) if plan.object_track is not None else robot
    else:
        knots = np.array([k[0] for k in plan.hand_track])
        values = np.array([k[1] for k in plan.hand_track])
        offsets = interp_columns(times, knots, values[:, :3])
        local, height, poses = offsets[:, :2], offsets[:, 2], robot
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    local = np.broadcast_to(local, (times.size, 2))
    x = poses[:, 0] + c * local[:, 0] - s * local[:, 1]
    y = poses[:, 1] + s * local[:, 0] + c * local[:, 1]
    return np.column_stack([x, y, np.broadcast_to(height, times.size)])
