"""Write ``long_mixed.toml``: a 10-minute continuous mixed run for ``wbmpc run``.

Rerun with ``.venv/bin/python problems/scenarios/make_long_mixed.py``. The same
scripted operator as ``make_fig5_sequence.py`` (its ``Operator`` and ``to_toml``)
repeats, holding the 55 kg table by its back handles: push and pull 5 s each,
turn it left and right 4 s each, turn it back square, come to rest, release (hands
back 10 cm), step back 0.4 m and return, reach the handles and grasp them again;
until 10 minutes have passed. Only the back handles
are used (the MuJoCo table has one handle pair).
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

import numpy as np
from make_fig5_sequence import Operator, to_toml

from wbmpc.commands import Mode
from wbmpc.geometry import Pose2D

DURATION = 600.0  # s


def square_up(op: Operator, limit: float = 10.0) -> None:
    """Turn the table back to yaw 0 (the left and right turns do not cancel exactly)."""
    speed = op.c.teleop.max_angular_speed
    for _ in range(round(limit / op.c.gait.command_period)):
        yaw = op.plan.object_pose(op.layer.rest_time(op.state)).yaw
        if abs(yaw) < 0.01:
            return
        op.send(Mode.OBJECT, (0.0, 0.0, float(np.clip(-yaw / speed, -1.0, 1.0))))
    raise RuntimeError(f"{op.t:.2f} s: the table did not turn back to yaw 0")


def record() -> Operator:
    op = Operator()
    while op.t < DURATION - 60.0:
        for axes, seconds in (
            ((1, 0, 0), 5.0),
            ((-1, 0, 0), 5.0),
            ((0, 0, 1), 4.0),
            ((0, 0, -1), 4.0),
        ):
            op.hold(Mode.OBJECT, axes, seconds)
        square_up(op)
        op.rest()
        op.hold(Mode.HANDS, (-1, 0, 0), 1.05)  # release: hands open, move back 10 cm
        start = op.plan.robot_pose(op.t)
        op.walk_to(start.compose(Pose2D(-0.4, 0.0, 0.0)))
        op.walk_to(start, tolerance=(0.004, 0.01))
        op.rest()
        op.reach(site=0)
        op.hold(Mode.OBJECT, (0, 0, 0), 0.3)  # HANDS -> OBJECT closes the hands: a grasp
        if op.state.grasp is None:
            raise RuntimeError(f"{op.t:.2f} s: the hands did not close on the handles")
    while op.t < DURATION:
        op.hold(Mode.OBJECT, (1, 0, 0) if op.t < DURATION - 25 else (-1, 0, 0), 5.0)
    op.rest()
    return op


if __name__ == "__main__":
    operator = record()
    text = to_toml(operator).splitlines()
    body = text[text.index('interpretation = "bounded"') :]
    header = [
        "# A 10-minute continuous mixed run, recorded from a scripted operator by",
        "# make_long_mixed.py (rerun it to regenerate): push/pull, turn left/right,",
        "# release, step back and return, grasp again; repeated. Back handles only.",
        'name = "long_mixed"',
        'description = "10 minutes: push, pull, turn, release, step back, regrasp; repeated."',
        f"duration = {operator.t + 1.0:.0f}",
    ]
    out = Path(__file__).with_name("long_mixed.toml")
    out.write_text("\n".join(header + body) + "\n")
    print(f"{out}: {len(operator.sent)} commands, {len(operator.state.steps)} footsteps, "
          f"{operator.t:.1f} s")  # fmt: skip
