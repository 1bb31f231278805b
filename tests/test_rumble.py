"""Rumble: its strength from the hands' excess force and the ZMP margin (wbmpc.teleop.rumble)."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from tests.fake_pad import RumblePad
from wbmpc.core.errors import ModelFileError
from wbmpc.force.model import FrictionForceModel, FrictionParams, WrenchSample
from wbmpc.force.online import OnlineForceModel, OnlineSettings
from wbmpc.loop.loop_record import LoopRecord
from wbmpc.teleop.joystick import DEFAULT_CONFIG, JoystickConfig
from wbmpc.teleop.rumble import (
    PULSE_MS,
    RumbleConfig,
    RumbleObserver,
    rumble_observer,
    rumble_strength,
    table_growth,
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


def event(t: float, measured: float, needed: float, margins: list[float], model=None,
          speed: float | None = None):  # fmt: skip
    """A cycle of a loop whose hands push ``measured`` N (x) against ``needed`` N predicted;
    with ``model`` (the loop's force model now) and ``speed``, a plan moving the table
    along x at ``speed`` m/s."""
    force = SimpleNamespace(force=np.array([measured / 2, 0.0, 0.0]))
    record = LoopRecord()
    record.add_force_plan(np.array([0.0, 10.0]), np.array([[needed, 0.0]] * 2))
    for margin in margins:
        record.margins.append(margin)
    wrenches = {"left": force, "right": force}
    executor = SimpleNamespace(hand_wrenches_now=lambda: wrenches)
    loop = SimpleNamespace(executor=executor, record=record, force_model=model)
    plan = SimpleNamespace(grasp=object())
    if speed is not None:
        plan.object_track = SimpleNamespace(velocity=lambda _t: (speed, 0.0, 0.0))
    return SimpleNamespace(time=t, loop=loop, executing=SimpleNamespace(plan=plan))


def test_the_observer_rumbles_each_cycle_and_stops_once():
    pad = RumblePad()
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
    pad = RumblePad()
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


NOMINAL = FrictionParams(viscous=30.0, coulomb=20.0)  # the scenario's 55 kg table: 23 N at 0.1 m/s


def test_the_rumble_rises_as_the_online_model_learns_the_table_needs_more():
    """A push at 0.1 m/s whose table needs four times the force from 1 s on (a carpet,
    issue 25: 92 N instead of 23 N). The online model learns it from the hands'
    measurements within about a second, and the hands push what it predicts (so the
    hands' force over the plan's, e_plan, stays 0): the force motor rises with what the
    model says the table needs over what it needed at the start, and stays there."""
    model = OnlineForceModel.start(OnlineSettings(), NOMINAL)
    pad = RumblePad()
    observer = RumbleObserver(pad, CONFIG)
    observer.on_start(SimpleNamespace(force_model=model))
    velocity, lows, needs = np.array([0.1, 0.0, 0.0]), [], []
    for k in range(20):  # cycles of 0.15 s, the model fed every 10 ms
        for i in range(15):
            t = 0.15 * k + 0.01 * i
            push = 23.0 if t < 1.0 else 92.0  # N: what the table takes
            model = model.observe(
                WrenchSample(
                    time=t,
                    velocity=velocity,
                    force=np.array([push, 0.0]),
                    torque=0.0,
                    in_contact=True,
                )
            )
        need = float(np.linalg.norm(model.params.force(velocity.reshape(1, 3))[0]))
        observer.on_cycle(event(0.15 * (k + 1), need, need, [0.1], model, speed=0.1))
        lows.append(observer.sent[0])
        needs.append(need)
    assert needs[5] == pytest.approx(23.0) and needs[-1] == pytest.approx(92.0, abs=1.0)
    assert lows[:6] == [0.0] * 6  # the table as at the start: quiet
    assert lows == sorted(lows) and lows[-1] == pytest.approx((92.0 - 23.0 - 20.0) / 80.0,
                                                              abs=0.02)  # fmt: skip
    rising = [k for k in range(1, 20) if needs[k] > needs[k - 1] + 1.0]
    assert rising and all(lows[k] > lows[k - 1] for k in rising if needs[k - 1] - 23.0 > 20.0)
    assert len(pad.calls) == 20 - lows.count(0.0)  # one call a cycle while it rumbles


def test_the_rumble_tells_an_unlearned_resistance_then_the_learned_one():
    """The same step, the hands pushing what the table takes while the plan still asks
    for the old 23 N: the pad rumbles at once (e_plan), before the model has learned."""
    start = OnlineForceModel.start(OnlineSettings(), NOMINAL)
    observer = RumbleObserver(RumblePad(), CONFIG)
    observer.on_start(SimpleNamespace(force_model=start))
    observer.on_cycle(event(1.05, 92.0, 23.0, [0.1], start, speed=0.1))
    assert observer.sent[0] == pytest.approx((92.0 - 23.0 - 20.0) / 80.0)


def test_a_faster_push_of_the_same_table_does_not_rumble():
    """The force the table needs rises with the speed (Eq. 8), not because the table got
    harder: with the hands pushing what the model says, the pad stays quiet."""
    model = FrictionForceModel(NOMINAL)
    pad = RumblePad()
    observer = RumbleObserver(pad, CONFIG)
    observer.on_start(SimpleNamespace(force_model=model))
    for k, speed in enumerate((0.05, 0.1, 0.2, 0.4)):
        need = 30.0 * speed + 20.0
        observer.on_cycle(event(0.15 * k, need, need, [0.1], model, speed=speed))
    assert pad.calls == []
    assert table_growth(model, model, SimpleNamespace(object_track=None), 0.0) == 0.0
