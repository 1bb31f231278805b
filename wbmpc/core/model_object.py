"""The robot model file's object-layer sections: ``[gait]``, ``[footstep_region]``,
``[hands]``, ``[torso_workspace]``, ``[swing]`` and ``[teleop]`` (read by
:mod:`wbmpc.core.model` into :class:`~wbmpc.core.model.RobotModelFile`; used by
:mod:`wbmpc.object_layer`), and the polygon type they share.

SI units throughout (m, s, rad); each field's meaning is documented in
``models/talos.toml`` and ``docs/robots.md``.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import AfterValidator, model_validator

from wbmpc.core.errors import InvalidProblemError
from wbmpc.core.geometry import ConvexPolygon
from wbmpc.core.schema import (
    NonNegative,
    Numbers,
    Positive,
    Schema,
    Vec2,
    Vec3,
    field_error,
    vector,
)

Vec4 = vector(4)


def _polygon(flat: tuple[float, ...]) -> tuple[float, ...]:
    if len(flat) < 6 or len(flat) % 2:
        raise field_error("", f"expected x0, y0, x1, y1, ... (>= 3 vertices), got {list(flat)}")
    try:
        ConvexPolygon(np.reshape(flat, (-1, 2)))
    except InvalidProblemError as exc:
        raise field_error("", exc.reason) from None
    return flat


#: A convex polygon as its counter-clockwise vertices ``x0, y0, x1, y1, ...`` (m).
Polygon = Annotated[Numbers, AfterValidator(_polygon)]


class GaitSection(Schema):
    """``[gait]``: constant stance period and its double support (s); ``transfer``: the ZMP
    shift from standing to the first lift and from the last landing to standing (s; None:
    the double support); ``restart_wait``: how much longer (s) than the double support a
    walk started again on the landing of a walk's last step (nothing planned after it)
    waits before its first lift (0: no longer)."""

    step_period: Positive
    double_support: Positive
    transfer: Positive | None = None
    restart_wait: NonNegative = 0.0

    @model_validator(mode="after")
    def _double_support_below_step_period(self) -> GaitSection:
        if self.double_support >= self.step_period:
            raise field_error("double_support", "must be below step_period")
        return self


class FootstepRegionSection(Schema):
    """``[footstep_region]``: P, the right swing sole in the left stance frame;
    ``yaw_halfplanes``: rows ``(n_x, n_y, n_yaw, b)`` with ``n_x x + n_y y + n_yaw yaw <=
    b`` (m, rad), the room a turned sole needs beside the other (``wbmpc workspaces``)."""

    polygon: Polygon
    yaw_min: float
    yaw_max: float
    yaw_halfplanes: tuple[Vec4, ...] = ()

    @model_validator(mode="after")
    def _yaw_bounds_ordered(self) -> FootstepRegionSection:
        if not self.yaw_min < self.yaw_max:
            raise field_error("yaw_max", f"expected > yaw_min ({self.yaw_min}), got {self.yaw_max}")
        return self


class HandsSection(Schema):
    """``[hands]``: the nominal grasp and the HANDS-mode box, in the p_R frame (m)."""

    nominal: Vec3
    half_span: Positive
    box_min: Vec3
    box_max: Vec3
    grasp_tolerance: Positive


class TorsoWorkspaceSection(Schema):
    """``[torso_workspace]``: W_T, its safety margin and the control rectangle's growth."""

    polygon: Polygon
    safety_margin: NonNegative
    control_margin: Vec2


class SwingSection(Schema):
    """``[swing]``: apex height of the swing sole (m); ``stance_sag`` (m): how much lower a
    leg stands under the whole weight than its joint targets put it, which the soles'
    height targets make up for (:class:`wbmpc.object_layer.footsteps.FootstepPlan`)."""

    lift_height: Positive
    stance_sag: NonNegative = 0.0


class TeleopSection(Schema):
    """``[teleop]``: command period and validity (s), speed scales of the axes (OBJECT:
    ``max_*``; ROBOT: ``robot_*`` in the robot's frame, default the OBJECT scales)."""

    command_period: Positive
    command_validity: Positive
    max_linear_speed: Positive
    max_angular_speed: Positive
    max_hand_speed: Positive
    robot_forward_speed: Positive | None = None
    robot_backward_speed: Positive | None = None
    robot_lateral_speed: Positive | None = None
    robot_angular_speed: Positive | None = None
    # OBJECT mode's twist is about the object's centre or about the robot (p_R)
    rotation_pivot: Literal["object", "robot"] = "object"
