"""The robot model file's ``[workspaces]`` section: how ``wbmpc workspaces MODEL`` samples
the robot's reach for the footstep region P and the torso workspace W_T (paper Sec. VI-A;
:mod:`wbmpc.wholebody.footstep_reach`, :mod:`wbmpc.wholebody.torso_reach`).

The sampled numbers themselves are the file's ``[footstep_region]`` and
``[torso_workspace]``; this section holds what the sampling needs beyond the rest of the
file: the grids, the margins and the caps that say what the closed loop walks. SI units
(m, rad).
"""

from __future__ import annotations

from typing import Annotated

from pydantic import Field, model_validator

from wbmpc.core.schema import NonNegative, Positive, Schema, Vec2, field_error, vector


class WorkspacesSection(Schema):
    """``[workspaces]``: the reach sampling's grids, margins and caps.

    P: the right sole on a grid of ``region_step`` over ``region_x`` x ``region_y`` (the
    left stance sole's frame), both legs solved within ``limit_margin`` of their limits;
    the largest reachable rectangle is capped by ``region_caps`` (forward, backward,
    lateral: what the closed loop walks) and by the soles' collision with ``clearance``.
    W_T: CoM offsets on a ``com_step`` grid out to ``com_range``, ``ik_steps`` whole-body
    IK steps per cell, the hands turned by at most ``hand_rotation``; the polygon has
    ``normals`` half-plane directions. ``polygon_yaw`` (rad; default the yaw bound): the
    relative yaw up to which P's polygon alone keeps the soles apart; beyond it, up to
    the bound, yaw half-planes widen the stance (:mod:`wbmpc.wholebody.footstep_reach`).
    """

    region_x: Vec2
    region_y: Vec2
    region_step: Positive
    region_caps: vector(3, positive=True)
    limit_margin: NonNegative
    clearance: NonNegative
    hand_rotation: Positive
    com_step: Positive
    com_range: Positive
    ik_steps: Annotated[int, Field(ge=1)]
    normals: Annotated[int, Field(ge=3)]
    polygon_yaw: NonNegative | None = None

    @model_validator(mode="after")
    def _ordered_ranges(self) -> WorkspacesSection:
        for key in ("region_x", "region_y"):
            low, high = getattr(self, key)
            if not low < high:
                raise field_error(key, f"expected [low, high] with low < high, got {[low, high]}")
        if self.region_y[1] >= 0.0:
            raise field_error("region_y", "expected the right sole's y < 0 (left stance frame)")
        return self
