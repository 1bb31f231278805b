"""Write ``long_mixed.toml``: a 10-minute continuous mixed run for ``wbmpc run``.

Rerun with ``.venv/bin/python problems/scenarios/make_long_mixed.py``. The same
scripted operator as ``make_fig5_sequence.py`` (its ``Operator`` and ``to_toml``)
repeats, holding the 55 kg table by its back handles: push and pull 5 s each,
turn it left and right 4 s each, turn it back square, come to rest, release (hands
back 10 cm), step back 0.4 m and return, reach the handles and grasp them again;
until 10 minutes have passed. Only the back handles
are used (the MuJoCo table has one handle pair).

``make_long_mixed.py g1`` writes ``g1_long_mixed.toml`` instead: the same cycle as
operator tasks (:func:`task_list`) on the Unitree G1 (``models/g1.toml``) with its table
(:data:`ROBOTS`: its stand behind the table's centre, its step back, its turns). The
recorded form is Talos's only: its scripted operator plans with Talos's object layer.
Shipped; ``benchmarks/soak.py --scenario g1_long_mixed`` plays it (docs/robots.md, "Ten
minutes").
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

import numpy as np
from make_fig5_sequence import Operator, to_tasks_toml, to_toml

from wbmpc.core.geometry import Pose2D
from wbmpc.object_layer.commands import Mode

DURATION = 600.0  # s

#: Per robot: where it stands to grasp the back handles (m behind the table's centre,
#: the table's pose in the scenario), how far it steps back, the walk back's tolerance
#: (m, rad; None: the task's default), the stick of its left and right turns, and its
#: table's ``[object]`` block.
ROBOTS = {
    "talos": dict(stand=0.81, step_back=0.4, tolerance=[0.004, 0.01], turn=1, table=None),
    "g1": dict(
        stand=0.6,
        step_back=0.4,
        # Half stick, as g1_rotate.toml: at full stick the G1 loses the table's centre
        # (docs/robots.md).
        turn=0.5,
        # As g1_regrasp.toml, which says why: inside 1.6 cm the G1's stick rounds to zero.
        tolerance=[0.02, 0.02],
        table=[
            "# The G1's default table (docs/robots.md): 25 kg, f = 15 v + 10 N, 0.6 x 0.5 x",
            "# 0.6 m, 0.6 m ahead of p_R. Grasp sites: back handles (left, right), side",
            "# handles (left, right).",
            "mass = 25",
            "viscous = 15",
            "coulomb = 10",
            "size = [0.6, 0.5, 0.6]",
            "handles = [[[-0.33, 0.15, 0.78], [-0.33, -0.15, 0.78]], "
            "[[-0.12, -0.28, 0.78], [0.12, -0.28, 0.78]]]",
            "pose = [0.6, 0, 0]",
        ],
    ),
}


def square_up(op: Operator, limit: float = 20.0) -> None:
    """Turn the table back to yaw 0 (the left and right turns do not cancel exactly)."""
    speed = op.c.teleop.max_angular_speed
    validity = op.c.gait.command_validity  # the error over it: what a held command turns
    for _ in range(round(limit / op.c.gait.command_period)):
        yaw = op.layer.stopping_pose(op.state, round(op.t, 9))[1].yaw
        if abs(yaw) < 0.01:
            op.rest()
            return
        op.send(Mode.OBJECT, (0.0, 0.0, float(np.clip(-yaw / validity / speed, -1.0, 1.0))))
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


def task_list(cycles: int = 17, robot: str = "talos") -> list[dict]:
    """The same cycle as operator tasks (wbmpc.teleop.tasks) for ``long_mixed_operator.toml``
    (``robot`` "talos") and ``g1_long_mixed.toml`` ("g1"): the step back and return are
    taken from the real table (``ROBOTS[robot]["stand"]`` behind its centre), so no
    square-up is needed; ``cycles`` of about 34 s, then a last push and pull."""
    r = ROBOTS[robot]
    stand, back = -r["stand"], -r["stand"] - r["step_back"]
    walk_back = dict(kind="walk_to", pose=[stand, 0, 0])
    if r["tolerance"] is not None:
        walk_back["tolerance"] = r["tolerance"]
    tasks: list[dict] = []
    for _ in range(cycles):
        turn = r["turn"]
        for axes, seconds in (([1, 0, 0], 5.0), ([-1, 0, 0], 5.0), ([0, 0, turn], 4.0),
                              ([0, 0, -turn], 4.0)):  # fmt: skip
            tasks.append(dict(kind="hold", mode="object", axes=axes, seconds=seconds,
                              frame="robot"))  # fmt: skip
        tasks += [
            dict(kind="rest"),
            dict(kind="hold", mode="hands", axes=[-1, 0, 0], seconds=1.05),
            dict(kind="walk_to", pose=[round(back, 9), 0, 0]),
            dict(walk_back),
            dict(kind="rest"),
            dict(kind="reach", site=0),
            dict(kind="hold", mode="object", axes=[0, 0, 0], seconds=0.3),
        ]
    for axes in ([1, 0, 0], [-1, 0, 0]):
        tasks.append(dict(kind="hold", mode="object", axes=axes, seconds=5.0, frame="robot"))
    return [*tasks, dict(kind="rest")]


def g1_long_mixed(duration: int = 607) -> str:
    """``g1_long_mixed.toml``: :func:`task_list` on the G1 with its table; ``duration``
    (s) as ``long_mixed.toml``'s, lengthened by 13 % as ``long_mixed_operator.toml``'s
    (``to_tasks_toml``: the operator's pace varies)."""
    head = [
        "# The Unitree G1 (models/g1.toml) in long_mixed_operator.toml's 10-minute cycle, as",
        "# operator tasks, written by make_long_mixed.py (rerun it to regenerate): push/pull,",
        "# turn left/right, release, step back 0.4 m and return (0.6 m behind the table's",
        "# centre), reach the back handles and grasp again; repeated, with the G1's table.",
        'name = "g1_long_mixed"',
        'description = "G1: 10 minutes: push, pull, turn, release, step back, regrasp; repeated."',
        f"duration = {duration}",
        'interpretation = "bounded"',
        "",
        "[robot]",
        'model = "g1"',
        "pose = [0, 0, 0]",
        "grasping = true",
        "",
        "[object]",
        *ROBOTS["g1"]["table"],
        "",
        "[[commands]]",
    ]
    return to_tasks_toml("\n".join(head) + "\n", task_list(robot="g1"))


def main(argv: list[str]) -> None:
    if argv == ["g1"]:  # g1_long_mixed.toml, shipped (docs/robots.md "Ten minutes")
        out = Path(__file__).with_name("g1_long_mixed.toml")
        out.write_text(g1_long_mixed())
        print(f"{out}: {out.read_text().count('[[tasks]]')} tasks")
        return
    if argv:
        raise SystemExit("usage: make_long_mixed.py [g1]")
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
    tasks = to_tasks_toml(out.read_text(), task_list())
    tasks = tasks.replace('name = "long_mixed"', 'name = "long_mixed_operator"')
    tasks = tasks.replace("recorded from a scripted operator by", "as operator tasks, written by")
    out.with_name("long_mixed_operator.toml").write_text(tasks)
    print(f"{out}: {len(operator.sent)} commands, {len(operator.state.steps)} footsteps, "
          f"{operator.t:.1f} s")  # fmt: skip


if __name__ == "__main__":
    main(sys.argv[1:])
