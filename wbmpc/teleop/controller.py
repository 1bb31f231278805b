"""Pads SDL knows by name (Xbox, PlayStation, Switch, ...): the default layout without indices.

SDL's game-controller API keeps a database of pads (by USB/Bluetooth GUID) with a
mapping from the pad's raw axes and buttons to one standard layout: ``leftx``, ``lefty``,
``rightx``, ``righty``, ``lefttrigger``, ``righttrigger``; buttons ``a``, ``b``, ``x``,
``y``, ``back``, ``guide``, ``start``, ``leftstick``, ``rightstick``, ``leftshoulder``,
``rightshoulder``, ``dpup``, ... (``a`` is the bottom face button: Xbox A, PlayStation
cross, Switch B). The mapping file's ``[controller]`` table names the layout in those
words::

    [controller]
    x = { axis = "lefty", invert = true }    # left stick up: forward
    y = { axis = "leftx", invert = true }    # left stick left
    z = { axis = "rightx", invert = true }   # right stick left: counter-clockwise
    hands = "a"
    object = "b"
    robot = "x"
    stop = "rightshoulder"

:func:`resolve_layout` turns it into raw indices for one pad through the pad's SDL
mapping (``pygame._sdl2.controller.Controller.get_mapping()``, e.g. ``{"lefty": "a1",
"a": "b0", ...}``; ``~a1`` is an inverted axis). A pad SDL does not know, a file without
``[controller]`` (``wbmpc pad`` writes raw indices), or a layout entry the pad's mapping
gives as a hat or a half axis: the raw ``[axes]``/``[buttons]`` of the file apply.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from pydantic import model_validator

from wbmpc.core.schema import Schema, field_error
from wbmpc.object_layer.commands import Mode

AXIS_NAMES = ("leftx", "lefty", "rightx", "righty", "lefttrigger", "righttrigger")
BUTTON_NAMES = (
    "a", "b", "x", "y", "back", "guide", "start", "leftstick", "rightstick", "leftshoulder",
    "rightshoulder", "dpup", "dpdown", "dpleft", "dpright", "misc1", "paddle1", "paddle2",
    "paddle3", "paddle4", "touchpad",
)  # fmt: skip


@dataclass(frozen=True)
class ControllerLayout:
    """The command's axes and buttons in SDL's game-controller names.

    Attributes:
        axes: (name, invert) for the command axes x, y, z.
        mode_buttons: (name, mode) per mode.
        stop_button: the stop button's name, or None.
    """

    axes: tuple[tuple[str, bool], tuple[str, bool], tuple[str, bool]]
    mode_buttons: tuple[tuple[str, Mode], ...]
    stop_button: str | None = None


# ------------------------------------------------------------------------ schema
AxisName = Literal[AXIS_NAMES]  # type: ignore[valid-type]
ButtonName = Literal[BUTTON_NAMES]  # type: ignore[valid-type]


class ControllerAxis(Schema):
    """A command axis from the controller axis ``axis``, sign flipped when ``invert``."""

    axis: AxisName
    invert: bool = False


class ControllerTable(Schema):
    """``[controller]``: the layout for pads SDL knows, in SDL's names (module docstring)."""

    x: ControllerAxis
    y: ControllerAxis
    z: ControllerAxis
    hands: ButtonName
    object: ButtonName
    robot: ButtonName
    stop: ButtonName | None = None

    @model_validator(mode="after")
    def _each_button_once(self) -> ControllerTable:
        used = [b for b in (self.hands, self.object, self.robot, self.stop) if b is not None]
        if len(set(used)) != len(used):
            raise field_error("", f"each button once, got {self.model_dump(exclude_none=True)}")
        return self

    def layout(self) -> ControllerLayout:
        axes = tuple((a.axis, a.invert) for a in (self.x, self.y, self.z))
        modes = tuple((getattr(self, m.value), m) for m in Mode)
        return ControllerLayout(axes, modes, self.stop)  # type: ignore[arg-type]


def _raw(binding: str | None, kind: str) -> tuple[int, bool] | None:
    """``"a3"`` -> (3, False), ``"~a3"`` -> (3, True) for kind ``"a"``; None for a hat, a
    half axis or a missing binding."""
    if not binding:
        return None
    inverted = binding.startswith("~")
    body = binding.lstrip("~")
    if len(body) < 2 or body[0] != kind or not body[1:].isdigit():
        return None
    return int(body[1:]), inverted


def resolve_layout(
    layout: ControllerLayout, mapping: dict[str, str]
) -> tuple[tuple[tuple[int, bool], ...], tuple[tuple[int, Mode], ...], int | None] | str:
    """Raw (axes (index, invert), mode buttons (index, mode), stop index) for a pad whose
    SDL mapping is ``mapping``; a string saying what is missing when it cannot be done."""
    axes = []
    for name, invert in layout.axes:
        raw = _raw(mapping.get(name), "a")
        if raw is None:
            return f"the pad's SDL mapping gives {name!r} as {mapping.get(name)!r}, not an axis"
        axes.append((raw[0], invert != raw[1]))
    modes = []
    for name, mode in layout.mode_buttons:
        raw = _raw(mapping.get(name), "b")
        if raw is None:
            return f"the pad's SDL mapping gives {name!r} as {mapping.get(name)!r}, not a button"
        modes.append((raw[0], mode))
    stop = None
    if layout.stop_button is not None:
        raw = _raw(mapping.get(layout.stop_button), "b")
        if raw is None:
            return f"the pad's SDL mapping has no button {layout.stop_button!r} (stop)"
        stop = raw[0]
    return tuple(axes), tuple(modes), stop


def sdl_mapping(pygame, index: int) -> dict[str, str] | None:
    """SDL's game-controller mapping of the pad at device ``index`` (None: SDL does not
    know the pad, or this pygame lacks the controller module)."""
    try:
        from pygame._sdl2 import controller
    except ImportError:
        return None
    try:
        if not controller.get_init():
            controller.init()
        if not controller.is_controller(index):
            return None
        pad = controller.Controller(index)
        mapping = dict(pad.get_mapping())
    except pygame.error:
        return None
    mapping.pop("crc", None)
    return {str(k): str(v) for k, v in mapping.items()}
