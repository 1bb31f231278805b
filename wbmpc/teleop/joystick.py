"""A 3-axis joystick or gamepad through pygame (SDL2), as a :class:`CommandSource`.

The pad's axes and buttons are mapped by a small TOML file (axis indices differ
across pads, and between wired and Bluetooth), by default
``models/joystick_default.toml``::

    name = ""                    # pick the first pad whose name contains this ("": any)
    deadzone = 0.1               # |raw| below this reads 0
    exponent = 1.5               # out = sign(u) ((|u| - deadzone) / (1 - deadzone))^exponent
    [axes]                       # command axis <- pad axis (index, invert)
    x = { index = 1, invert = true }   # vx (forward)
    y = { index = 0, invert = true }   # vy (left)
    z = { index = 3, invert = true }   # ω counter-clockwise; vz (up) in HANDS
    [buttons]                    # held button -> mode (Sec. III); stop is optional
    hands = 0
    object = 1
    robot = 2
    stop = 5
    [controller]                 # optional: pads SDL knows by name (wbmpc.teleop.controller)
    x = { axis = "lefty", invert = true }
    ...
    [rumble]                     # optional: wbmpc.teleop.rumble
    enabled = true

A pad SDL's game-controller database knows (Xbox, PlayStation, Switch, ...) takes the
``[controller]`` layout, resolved to its raw indices by SDL's mapping; any other pad,
or a file without ``[controller]``, takes ``[axes]`` and ``[buttons]``.

Every :meth:`JoystickSource.poll` pumps SDL's event queue and updates the pad's
state from its events (axis motion, buttons, device added/removed), so state
injected with ``pygame.event.post`` and SDL virtual joysticks behave like a pad.
A command is sent while exactly one mode button is held. A pad that disconnects
sends zero commands in the last mode (the walk plans zero velocity and the robot
is at rest within the 2 s command validity) and says so once; it is picked up
again when it reconnects. While it is unplugged each sample says ``rest_now`` (the
robot comes to rest at once on a stop plan, not after the 2 s validity). No window is
opened: ``SDL_VIDEODRIVER`` defaults to ``dummy`` and background joystick events are
allowed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Annotated

from pydantic import Field, model_validator

from wbmpc.core.errors import NoJoystickError
from wbmpc.core.resources import models_dir
from wbmpc.core.schema import Index, Positive, Schema, field_error, read_toml, validate
from wbmpc.object_layer.commands import CommandSample, CommandSource, Mode, TeleopCommand
from wbmpc.teleop.controller import ControllerLayout, ControllerTable, resolve_layout, sdl_mapping
from wbmpc.teleop.rumble import RumbleConfig, RumbleTable

DEFAULT_CONFIG = models_dir() / "joystick_default.toml"
#: The SDL environment a pad needs to be read without a window (no video output, events
#: while the window is not focused, no pygame banner). An application sets it before
#: pygame is first imported (``wbmpc teleop`` does); the library never changes it.
HEADLESS_SDL = {
    "SDL_VIDEODRIVER": "dummy",
    "SDL_JOYSTICK_ALLOW_BACKGROUND_EVENTS": "1",
    "PYGAME_HIDE_SUPPORT_PROMPT": "1",
}
_PACKAGED_CONFIG = Path(__file__).resolve().parent / "_models" / "joystick_default.toml"


@dataclass(frozen=True)
class AxisMap:
    """Command axis from pad axis ``index``, sign flipped when ``invert``."""

    index: int
    invert: bool = False


@dataclass(frozen=True, kw_only=True)
class JoystickConfig:
    """Pad mapping; see the module docstring for the file format. ``controller``: the
    layout for pads SDL knows (None: raw indices for every pad)."""

    axes: tuple[AxisMap, AxisMap, AxisMap]
    mode_buttons: tuple[tuple[int, Mode], ...]
    stop_button: int | None = None
    deadzone: float = 0.1
    exponent: float = 1.0
    name: str = ""
    controller: ControllerLayout | None = None
    rumble: RumbleConfig = field(default_factory=RumbleConfig)

    @classmethod
    def load(cls, path: str | Path | None = None) -> JoystickConfig:
        """Read a mapping file (:class:`JoystickFile`); errors name the file, the field
        and what was expected."""
        if path is None:
            path = DEFAULT_CONFIG if DEFAULT_CONFIG.is_file() else _PACKAGED_CONFIG
        path = Path(path)
        f = validate(JoystickFile, read_toml(path, "joystick mapping file not found"), path)
        axes = tuple(AxisMap(a.index, a.invert) for a in (f.axes.x, f.axes.y, f.axes.z))
        modes = tuple((getattr(f.buttons, mode.value), mode) for mode in Mode)
        return cls(
            axes=axes,  # type: ignore[arg-type]
            mode_buttons=modes,
            stop_button=f.buttons.stop,
            deadzone=f.deadzone,
            exponent=f.exponent,
            name=f.name,
            controller=f.controller.layout() if f.controller is not None else None,
            rumble=f.rumble.config(),
        )

    def for_pad(self, mapping: dict[str, str] | None) -> tuple[JoystickConfig, str]:
        """This mapping for a pad whose SDL game-controller mapping is ``mapping`` (None:
        SDL does not know it), and which layout it took, in words."""
        if self.controller is None or mapping is None:
            return self, "the mapping file's indices"
        resolved = resolve_layout(self.controller, mapping)
        if isinstance(resolved, str):
            return self, f"the mapping file's indices ({resolved})"
        axes, modes, stop = resolved
        maps = tuple(AxisMap(i, inv) for i, inv in axes)
        raw = replace(self, axes=maps, mode_buttons=modes, stop_button=stop)
        return raw, "SDL's game-controller layout"


# ------------------------------------------------------------------------ schema
class AxisTable(Schema):
    """A command axis from pad axis ``index``, sign flipped when ``invert``."""

    index: Index
    invert: bool = False


class AxesTable(Schema):
    """``[axes]``: vx (forward), vy (left), ω counter-clockwise (HANDS: vz up)."""

    x: AxisTable
    y: AxisTable
    z: AxisTable


class ButtonsTable(Schema):
    """``[buttons]``: the button held for each mode (Sec. III); ``stop`` is optional."""

    hands: Index
    object: Index
    robot: Index
    stop: Index | None = None

    @model_validator(mode="after")
    def _each_button_once(self) -> ButtonsTable:
        used = [b for b in (self.hands, self.object, self.robot, self.stop) if b is not None]
        if len(set(used)) != len(used):
            raise field_error("", f"each button once, got {self.model_dump(exclude_none=True)}")
        return self


class JoystickFile(Schema):
    """A joystick mapping file (``models/joystick_default.toml``)."""

    name: str = ""
    """The first pad whose name contains this ("": any pad)."""
    deadzone: Annotated[float, Field(ge=0.0, lt=1.0)] = 0.1
    """|raw axis| below this reads as 0."""
    exponent: Positive = 1.0
    """> 1: finer control near the centre."""
    axes: AxesTable
    buttons: ButtonsTable
    controller: ControllerTable | None = None
    """The layout for pads SDL knows by name (absent: the indices above for every pad)."""
    rumble: RumbleTable = Field(default_factory=RumbleTable)


def shape_axis(raw: float, deadzone: float, exponent: float) -> float:
    """Deadzone and power shaping of one raw axis value in [-1, 1] (continuous at the
    deadzone edge, ±1 at the ends)."""
    u = min(1.0, max(-1.0, float(raw)))
    magnitude = abs(u)
    if magnitude <= deadzone:
        return 0.0
    return math.copysign(((magnitude - deadzone) / (1.0 - deadzone)) ** exponent, u)


def pad_command(
    config: JoystickConfig, axes: dict[int, float], pressed: set[int], time: float
) -> tuple[TeleopCommand | None, str | None]:
    """The command for a pad state (raw axis values by index, buttons held): None
    without exactly one mode button held; a message when several are held."""
    held = [mode for button, mode in config.mode_buttons if button in pressed]
    if len(held) != 1:
        message = None
        if len(held) > 1:
            message = f"joystick: several mode buttons held ({[m.value for m in held]}): ignored"
        return None, message
    values = []
    for a in config.axes:
        raw = axes.get(a.index, 0.0)
        value = shape_axis(-raw if a.invert else raw, config.deadzone, config.exponent)
        values.append(value + 0.0)  # no -0.0 in the record
    buttons = frozenset({"stop"}) if config.stop_button in pressed else frozenset()
    return TeleopCommand(time=time, mode=held[0], axes=tuple(values), buttons=buttons), None


class JoystickSource(CommandSource):
    """A pad read through pygame's joystick events; see the module docstring.

    Args:
        config: the mapping (default: ``models/joystick_default.toml``).
        require_pad: raise :class:`NoJoystickError` when no pad is connected now.
    """

    name = "joystick"

    def __init__(self, config: JoystickConfig | None = None, *, require_pad: bool = True):
        import pygame

        self._pg = pygame
        self.config = config or JoystickConfig.load()
        try:
            pygame.display.init()  # the event queue needs the (dummy) video subsystem
        except pygame.error as exc:
            raise NoJoystickError(
                f"SDL could not start its event queue ({exc}); without a display, set "
                "SDL_VIDEODRIVER=dummy before pygame is imported (wbmpc teleop does: "
                "wbmpc.teleop.joystick.HEADLESS_SDL)"
            ) from exc
        pygame.joystick.init()
        self._pad = None
        self.active, self.layout = self.config, "the mapping file's indices"
        self._axes: dict[int, float] = {}
        self._pressed: set[int] = set()
        self._last_mode: Mode | None = None
        self._messages: list[str] = []
        self._said_ambiguous = False
        self._seen = False
        for index in range(pygame.joystick.get_count()):
            if self._open(index):
                break
        if self._pad is None and require_pad:
            seen = [self._device_name(i) for i in range(pygame.joystick.get_count())]
            wanted = f" named like {self.config.name!r}" if self.config.name else ""
            raise NoJoystickError(
                f"no joystick{wanted} connected (SDL sees {seen or 'none'}); "
                "connect one, or use the keyboard (--keyboard) or a script (--scenario)"
            )

    @property
    def connected(self) -> bool:
        return self._pad is not None

    @property
    def instance_id(self) -> int | None:
        """SDL's instance id of the pad in use (its events carry it; None when none is)."""
        return self._pad.get_instance_id() if self._pad is not None else None

    @property
    def pad_name(self) -> str:
        """SDL's name of the pad in use ("" when none is)."""
        return self._pad.get_name() if self._pad is not None else ""

    def _device_name(self, index: int) -> str:
        try:
            return self._pg.joystick.Joystick(index).get_name()
        except self._pg.error:
            return "?"

    def _open(self, index: int) -> bool:
        try:
            pad = self._pg.joystick.Joystick(index)
        except self._pg.error:
            return False
        if self.config.name and self.config.name.lower() not in pad.get_name().lower():
            return False
        self._pad = pad
        self._seen = True
        self._axes = {i: pad.get_axis(i) for i in range(pad.get_numaxes())}
        self._pressed = {i for i in range(pad.get_numbuttons()) if pad.get_button(i)}
        self.active, self.layout = self.config.for_pad(sdl_mapping(self._pg, index))
        self._messages.append(
            f"joystick: using {pad.get_name()!r} ({pad.get_numaxes()} axes, "
            f"{pad.get_numbuttons()} buttons) with {self.layout}"
        )
        missing_axes = [a.index for a in self.active.axes if a.index >= pad.get_numaxes()]
        buttons = [b for b, _ in self.active.mode_buttons] + [self.active.stop_button]
        missing = [b for b in buttons if b is not None and b >= pad.get_numbuttons()]
        if missing_axes or missing:
            self._messages.append(
                f"joystick: the mapping names axes {missing_axes} and buttons {missing} "
                "this pad lacks (they read as 0 / released): check the mapping file"
            )
        return True

    def _ours(self, event) -> bool:
        return self._pad is not None and event.instance_id == self._pad.get_instance_id()

    def pump(self) -> None:
        """Drain SDL's joystick events into the pad state (called by :meth:`poll`)."""
        pg = self._pg
        for event in pg.event.get(
            (
                pg.JOYAXISMOTION,
                pg.JOYBUTTONDOWN,
                pg.JOYBUTTONUP,
                pg.JOYDEVICEADDED,
                pg.JOYDEVICEREMOVED,
            )
        ):
            if event.type == pg.JOYDEVICEADDED:
                was_seen = self._seen
                if self._pad is None and self._open(event.device_index) and was_seen:
                    self._messages[-1] += " (reconnected)"
            elif event.type == pg.JOYDEVICEREMOVED:
                if self._ours(event):
                    self._pad = None
                    self._axes, self._pressed = {}, set()
                    self._messages.append(
                        "joystick disconnected: the robot comes to rest now; reconnect the "
                        "pad to go on"
                    )
            elif not self._ours(event):
                continue
            elif event.type == pg.JOYAXISMOTION:
                self._axes[event.axis] = float(event.value)
            elif event.type == pg.JOYBUTTONDOWN:
                self._pressed.add(event.button)
            else:
                self._pressed.discard(event.button)

    def poll(self, time: float) -> CommandSample:
        self.pump()
        lost = self._pad is None and self._seen
        if self._pad is None:
            command = None
            if self._last_mode is not None:
                command = TeleopCommand(time=time, mode=self._last_mode, axes=(0.0, 0.0, 0.0))
        else:
            command, message = pad_command(self.active, self._axes, self._pressed, time)
            if message and not self._said_ambiguous:
                self._messages.append(message)
            self._said_ambiguous = message is not None
            if command is not None:
                self._last_mode = command.mode
        messages, self._messages = tuple(self._messages), []
        reason = "joystick disconnected" if lost else ""
        return CommandSample(
            time=time, command=command, messages=messages, rest_now=lost, rest_reason=reason
        )

    def state(self) -> tuple[dict[int, float], set[int]]:
        """The pad's raw axes (by index) and held buttons after the last pump."""
        return dict(self._axes), set(self._pressed)

    def rumble(self, low: float, high: float, duration_ms: int) -> bool:
        """Rumble the pad (motor levels in [0, 1]) for ``duration_ms``; False when the pad
        is gone or has no rumble motors."""
        if self._pad is None:
            return False
        try:
            return bool(self._pad.rumble(low, high, int(duration_ms)))
        except self._pg.error:
            return False

    def close(self) -> None:
        self._pad = None
        self._pg.joystick.quit()
