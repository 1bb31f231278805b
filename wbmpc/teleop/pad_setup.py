"""``wbmpc pad``: see a pad as the operator gets it, and write a mapping file for it.

:func:`live_line` is one line of the pad's state as :func:`~wbmpc.teleop.joystick.pad_command`
reads it: the three command axes after deadzone, exponent and inversion, the mode held
and the stop button, then the raw axes and buttons (SDL's indices).

:class:`MappingLearner` writes a mapping by asking: push the stick you want for forward,
then left, then turn counter-clockwise, then press the HANDS, OBJECT, ROBOT and (optional)
STOP buttons. An axis is taken when it moves more than :data:`AXIS_TAKEN` from where it
rested when the question was asked (``invert`` when it went negative), a button when it
is pressed; each is taken once, and the pad must be let go before the next question.
:func:`mapping_toml` writes the result with the raw indices (no ``[controller]`` table,
so the learned indices apply even to a pad SDL knows). Raw states are plain values
(axis index -> value in [-1, 1], the set of held buttons), so a scripted pad tests it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from wbmpc.object_layer.commands import Mode
from wbmpc.teleop.joystick import JoystickConfig, pad_command, shape_axis

AXIS_TAKEN = 0.6  # an axis this far from its rest value is the one the operator moves
RELEASED = 0.2  # back within this of its rest value: let go
STEPS = (
    ("x", "axis", "push the stick for FORWARD (vx) all the way forward, then let go"),
    ("y", "axis", "push the stick for LEFT (vy) all the way left, then let go"),
    ("z", "axis", "push the stick for TURNING counter-clockwise (HANDS: up) left, then let go"),
    ("hands", "button", "press the button to hold for HANDS, then let go"),
    ("object", "button", "press the button to hold for OBJECT, then let go"),
    ("robot", "button", "press the button to hold for ROBOT, then let go"),
    ("stop", "button", "press the STOP button (or wait to skip: no stop button)"),
)


def live_line(config: JoystickConfig, axes: dict[int, float], pressed: set[int]) -> str:
    """The pad as the operator gets it (see the module docstring)."""
    shaped = []
    for a in config.axes:
        raw = axes.get(a.index, 0.0)
        shaped.append(shape_axis(-raw if a.invert else raw, config.deadzone, config.exponent))
    command, message = pad_command(config, axes, pressed, 0.0)
    mode = command.mode.value.upper() if command is not None else "-"
    if message:
        mode = "several"
    stop = " STOP" if config.stop_button in pressed else ""
    raw = " ".join(f"{i}:{v:+.2f}" for i, v in sorted(axes.items()))
    return (
        f"x {shaped[0]:+.2f} y {shaped[1]:+.2f} z {shaped[2]:+.2f}  mode {mode}{stop}  |  "
        f"raw axes {raw or '-'}  buttons {sorted(pressed) or '-'}"
    )


@dataclass
class MappingLearner:
    """The questions of the module docstring, answered from raw pad states."""

    step: int = 0
    axes: dict[str, tuple[int, bool]] = field(default_factory=dict)
    buttons: dict[str, int] = field(default_factory=dict)
    _rest: dict[int, float] | None = None
    _held: set[int] = field(default_factory=set)
    _waiting_release: int | None = None  # the axis or button just taken, until let go
    _kind: str = ""

    @property
    def done(self) -> bool:
        return self.step >= len(STEPS)

    @property
    def waiting(self) -> bool:
        """An answer was taken; the pad is not let go yet."""
        return self._waiting_release is not None

    @property
    def question(self) -> str:
        return "" if self.done else STEPS[self.step][2]

    def skip(self) -> None:
        """No answer to the current (optional) question: go on."""
        self.step += 1
        self._rest = None

    def feed(self, axes: dict[int, float], pressed: set[int]) -> str | None:
        """One raw pad state; a line for the operator when an answer was taken."""
        if self._waiting_release is not None:
            if not self._let_go(axes, pressed):
                return None
            self._waiting_release = None
            self.step += 1
            self._rest = None
        if self.done:
            return None
        if self._rest is None:  # the question is asked now: where the pad rests
            self._rest, self._held = dict(axes), set(pressed)
            return None
        name, kind, _ = STEPS[self.step]
        if kind == "axis":
            used = {i for i, _ in self.axes.values()}
            moved = [(abs(v - self._rest.get(i, 0.0)), i, v) for i, v in axes.items()
                     if i not in used]  # fmt: skip
            if moved:
                distance, index, value = max(moved)
                if distance > AXIS_TAKEN:
                    invert = value < self._rest.get(index, 0.0)
                    self.axes[name] = (index, invert)
                    self._waiting_release, self._kind = index, "axis"
                    return f"{name}: axis {index}{' inverted' if invert else ''}"
            return None
        new = sorted(b for b in pressed - self._held if b not in self.buttons.values())
        if new:
            self.buttons[name] = new[0]
            self._waiting_release, self._kind = new[0], "button"
            return f"{name}: button {new[0]}"
        return None

    def _let_go(self, axes: dict[int, float], pressed: set[int]) -> bool:
        i = self._waiting_release
        if self._kind == "button":
            return i not in pressed
        return abs(axes.get(i, 0.0) - (self._rest or {}).get(i, 0.0)) < RELEASED


def mapping_toml(learner: MappingLearner, name: str = "", deadzone: float = 0.1,
                 exponent: float = 1.5) -> str:  # fmt: skip
    """The mapping file for the answers (raw indices; see ``models/joystick_default.toml``)."""
    lines = [
        "# Written by `wbmpc pad --write` (raw SDL indices of this pad; see",
        "# models/joystick_default.toml for the format). Use: wbmpc teleop --joystick-config FILE",
        f"name = {_quoted(name)}",
        f"deadzone = {deadzone!r}",
        f"exponent = {exponent!r}",
        "",
        "[axes]",
    ]
    for key in ("x", "y", "z"):
        index, invert = learner.axes[key]
        lines.append(f"{key} = {{ index = {index}, invert = {str(invert).lower()} }}")
    lines += ["", "[buttons]"]
    for key in (*(m.value for m in Mode), "stop"):
        if key in learner.buttons:
            lines.append(f"{key} = {learner.buttons[key]}")
    return "\n".join(lines) + "\n"


def _quoted(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def learn_mapping(
    read: Callable[[], tuple[dict[int, float], set[int]]],
    say: Callable[[str], None],
    wait: Callable[[float], None],
    timeout: float = 20.0,
    period: float = 0.02,
) -> MappingLearner:
    """Ask the questions, reading the pad with ``read`` every ``period`` s (``wait``);
    a question unanswered for ``timeout`` s is skipped when optional (stop), else ends
    the session with the answers so far (``done`` False)."""
    learner = MappingLearner()
    asked, waited = -1, 0.0
    while not learner.done:
        if learner.step != asked:
            asked, waited = learner.step, 0.0
            say(learner.question)
        answer = learner.feed(*read())
        if answer:
            say(f"  got {answer}")
        wait(period)
        waited += period
        if waited >= timeout:
            if learner.waiting:
                say(f"  not let go in {timeout:g} s: stopped")
                return learner
            if STEPS[learner.step][0] != "stop":
                say(f"  no answer in {timeout:g} s: stopped")
                return learner
            say("  no stop button")
            learner.skip()
    return learner
