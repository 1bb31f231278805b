"""Rumble: its strength from the hands' excess force and the ZMP margin (wbmpc.teleop.rumble)."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from wbmpc.core.errors import ModelFileError
from wbmpc.teleop.joystick import DEFAULT_CONFIG, JoystickConfig
from wbmpc.teleop.rumble import (
    PULSE_MS,
    RumbleConfig,
    RumbleObserver,
    rumble_observer,
    rumble_strength,
)

CONFIG = RumbleConfig()  # force 20 -> 100 N on "low", margin 0.04 -> 0.01 m on "high"


def test_the_strength_rises_with_the_excess_force_and_the_shrinking_margin():
    assert rumble_strength(CONFIG, 0.0, 0.10) == (0.0, 0.0)  # pushing what the table needs
    assert rumble_strength(CONFIG, 60.0, 0.10) == pytest.approx((0.5, 0.0))
    assert rumble_strength(CONFIG, 500.0, 0.10) == (1.0, 0.0)
    assert rumble_strength(CONFIG, 0.0, 0.025) == pytest.approx((0.0, 0.5))
    assert rumble_strength(CONFIG, 0.0, -0.02) == (0.0, 1.0)  # the ZMP outside: full
    assert rumble_strength(CONFIG, math.nan, math.nan) == (0.0, 0.0)  # no grasp, no contact
    lows = [rumble_strength(CONFIG, f, 0.1)[0] for f in np.linspace(0, 120, 25)]
    assert lows == sorted(lows)


def test_strength_motors_and_off_come_from_the_config():
    half = RumbleConfig(strength=0.5, margin_motor="low")
    assert rumble_strength(half, 60.0, 0.025) == pytest.approx((0.25, 0.0))  # max on one motor
    assert rumble_strength(RumbleConfig(enabled=False), 500.0, -1.0) == (0.0, 0.0)


class FakePad:
    """A pad that records its rumble calls."""

    def __init__(self):
        self.calls: list[tuple[float, float, int]] = []
        self.config = JoystickConfig.load()

    def rumble(self, low: float, high: float, duration_ms: int) -> bool:
        self.calls.append((low, high, duration_ms))
        return True


def event(t: float, measured: float, needed: float, margins: list[float]):
    """A cycle of a loop whose hands push ``measured`` N (x) against ``needed`` N predicted."""
    force = SimpleNamespace(force=np.array([measured / 2, 0.0, 0.0]))
    record = SimpleNamespace(force_plans=[(np.array([0.0, 10.0]), np.array([[needed, 0.0]] * 2))],
                             margins=margins)  # fmt: skip
    wrenches = {"left": force, "right": force}
    executor = SimpleNamespace(hand_wrenches_now=lambda: wrenches)
    loop = SimpleNamespace(executor=executor, record=record)
    executing = SimpleNamespace(plan=SimpleNamespace(grasp=object()))
    return SimpleNamespace(time=t, loop=loop, executing=executing)


def test_the_observer_rumbles_each_cycle_and_stops_once():
    pad = FakePad()
    observer = RumbleObserver(pad, CONFIG)
    margins: list[float] = []
    for k, (measured, margin) in enumerate([(40, 0.1), (140, 0.1), (40, 0.1), (40, 0.1),
                                            (40, 0.02), (40, 0.1)]):  # fmt: skip
        margins += [0.2, margin]
        assert observer.on_cycle(event(0.15 * k, measured, 40.0, list(margins)))
    assert pad.calls == [
        (1.0, 0.0, PULSE_MS),  # 100 N over the need: full
        (0.0, 0.0, PULSE_MS),  # back to what the table needs: one stop, then quiet
        pytest.approx((0.0, 2 / 3, PULSE_MS)),  # the margin of this cycle only
        (0.0, 0.0, PULSE_MS),
    ]


def test_no_rumble_flag_and_the_files_table(tmp_path: Path):
    pad = FakePad()
    assert isinstance(rumble_observer(pad), RumbleObserver)
    assert rumble_observer(pad, setting=False) is None  # --no-rumble
    assert rumble_observer(object()) is None  # a source without motors (keyboard, script)
    text = DEFAULT_CONFIG.read_text().replace("enabled = true", "enabled = false")
    (tmp_path / "off.toml").write_text(text)
    pad.config = JoystickConfig.load(tmp_path / "off.toml")
    assert rumble_observer(pad) is None
    (tmp_path / "bad.toml").write_text(text.replace("force_full = 100.0", "force_full = 10.0"))
    with pytest.raises(ModelFileError, match="force_full"):
        JoystickConfig.load(tmp_path / "bad.toml")
