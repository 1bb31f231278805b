"""Write ``fig5_sequence.toml``: the paper's Fig. 5/6 task as a recorded joystick script.

Rerun with ``.venv/bin/python problems/scenarios/make_fig5_sequence.py``. A scripted
operator drives the object layer cycle by cycle (one command per Δt, like the
joystick): push and pull twice, rotate, release (HANDS: hands back), walk around
the table (ROBOT, through a waypoint beside its back corner), reach the other
handles (HANDS: the side ones, then the back ones again), grasp (the switch to
OBJECT closes the hands) and start over, rotating back and forth, for about 4.5
minutes (the paper's run), then a last push and pull. The operator steers by the
planned poses (proportional on the pose error, axes rounded to 0.01); the commands
it sent are written as the scenario's timed script, so ``wbmpc plan`` replays exactly this run.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from wbmpc.core.geometry import Pose2D, wrap_angle
from wbmpc.object_layer.commands import Mode, TeleopCommand
from wbmpc.object_layer.layer import ObjectLayer
from wbmpc.object_layer.plan import ObjectSpec
from wbmpc.object_layer.workspaces import ObjectLayerConstants

BACK = ((-0.45, 0.2, 0.9), (-0.45, -0.2, 0.9))
# Side handles on the table's -y side, for a robot facing +y (its left is world -x).
SIDE = ((-0.2, -0.35, 0.9), (0.2, -0.35, 0.9))
TABLE = ObjectSpec(
    mass=55.0,
    viscous=30.0,
    coulomb=20.0,
    size=(0.8, 0.6, 0.75),
    handles=(BACK, SIDE),
    pose=Pose2D(0.81, 0.0, 0.0),
)


class Operator:
    def __init__(self) -> None:
        self.c = ObjectLayerConstants.from_model_file("talos")
        self.layer = ObjectLayer(self.c, TABLE)
        self.state = self.layer.initial_state(Pose2D(0.0, 0.0, 0.0), grasping=True)
        self.t = 0.0
        self.sent: list[tuple[float, Mode, tuple[float, float, float]]] = []

    def send(self, mode: Mode | None, axes=(0.0, 0.0, 0.0)) -> None:
        t = round(self.t, 9)
        if mode is None:
            self.state, _ = self.layer.step(self.state, None, t)
        else:
            axes = tuple(float(np.clip(np.round(a * 100) / 100, -1, 1)) for a in axes)
            self.state, report = self.layer.step(
                self.state, TeleopCommand(time=t, mode=mode, axes=axes)
            )
            if report.refused or report.decision.deferred:
                raise RuntimeError(f"{t}: {report.refused or report.decision.message}")
            self.sent.append((t, mode, axes))
        self.t += self.c.gait.command_period

    def hold(self, mode: Mode, axes, seconds: float) -> None:
        for _ in range(round(seconds / self.c.gait.command_period)):
            self.send(mode, axes)

    def rest(self) -> None:
        while self.t < self.layer.rest_time(self.state) - 1e-9:
            self.send(None)
        self.send(None)

    @property
    def plan(self):
        return self.layer.plan(self.state)

    def walk_to(self, goal: Pose2D, tolerance=(0.01, 0.02), limit=60.0) -> None:
        """ROBOT mode, world-frame velocity proportional to the error of the pose the
        robot would stop at (ObjectLayer.stopping_pose): the error over the command
        validity, what a command held that long walks."""
        lim = self.c.teleop
        for _ in range(round(limit / self.c.gait.command_period)):
            now = self.layer.stopping_pose(self.state, round(self.t, 9))[0]
            err = np.array([goal.x - now.x, goal.y - now.y, wrap_angle(goal.yaw - now.yaw)])
            if np.hypot(*err[:2]) < tolerance[0] and abs(err[2]) < tolerance[1]:
                return
            velocity = err / self.c.gait.command_validity
            self.send(Mode.ROBOT, lim.axes_for(Mode.ROBOT, velocity, now.yaw))
        raise RuntimeError(f"did not reach {goal}")

    def reach(self, site: int, limit=10.0) -> None:
        """HANDS mode: move p_H to the midpoint of grasp site ``site``."""
        for _ in range(round(limit / self.c.gait.command_period)):
            plan = self.plan
            robot, obj = plan.robot_pose(self.t), plan.object_pose(self.t)
            handles = TABLE.handles_world(obj, site)
            mid = robot.inverse().transform_points(handles[:, :2].mean(axis=0))[0]
            err = np.r_[mid, handles[:, 2].mean()] - plan.hands_offset(self.t)
            if np.linalg.norm(err) < 0.004:
                return
            self.send(Mode.HANDS, err / (self.c.teleop.max_hand_speed * self.c.gait.command_period))
        raise RuntimeError("hands did not reach the handles")


# The robot's pose in the table's frame at each grasp site (facing the handles).
STANDS = (Pose2D(-0.81, 0.0, 0.0), Pose2D(0.0, -0.35 - 0.359, np.pi / 2))
CORNER = Pose2D(-0.85, -0.8, 0.0)  # the waypoint beside the table's back corner
DURATION = 270.0  # s: about the paper's 4.5 minutes


def push_pull_rotate(op: Operator, turn: float) -> None:
    """Push and pull twice along the robot's heading, then rotate the table by ``turn``."""
    heading = op.plan.robot_pose(op.t).yaw
    forward = np.array([np.cos(heading), np.sin(heading), 0.0])
    for sign in (1, -1, 1, -1):
        op.hold(Mode.OBJECT, tuple(sign * forward), 4.0)
    op.hold(Mode.OBJECT, (0, 0, turn), 8.0)
    op.rest()


def regrasp(op: Operator, site: int) -> None:
    """Release (HANDS: open, hands back 10 cm), walk around the table's back corner to
    grasp site ``site`` and grasp it (the HANDS -> OBJECT switch closes the hands)."""
    op.hold(Mode.HANDS, (-1, 0, 0), 1.05)
    obj = op.plan.object_pose(op.t)
    op.walk_to(obj.compose(CORNER))
    op.walk_to(obj.compose(STANDS[site]))
    op.rest()
    op.reach(site=site)
    op.hold(Mode.OBJECT, (0, 0, 0), 0.6)
    if op.state.grasp is None or op.state.grasp.site != site:
        raise RuntimeError(f"the grasp of site {site} did not close")


def record() -> Operator:
    """Repeat the paper's cycle (push/pull twice, rotate, release, walk around, grasp at
    the other site), rotating back and forth, and end with a last push/pull and rotation
    once a further cycle would run past ``DURATION``."""
    op, site, turn = Operator(), 0, 1.0
    while op.t < DURATION - 60.0:
        push_pull_rotate(op, turn)
        site, turn = 1 - site, -turn
        regrasp(op, site)
    push_pull_rotate(op, turn)
    return op


def to_toml(op: Operator) -> str:
    dt = op.c.gait.command_period
    entries: list[list] = []
    for t, mode, axes in op.sent:
        if (
            entries
            and entries[-1][2] == mode
            and entries[-1][3] == axes
            and abs(entries[-1][1] - t) < 1e-6
        ):
            entries[-1][1] = round(t + dt, 9)
        else:
            entries.append([t, round(t + dt, 9), mode, axes])
    fmt = lambda xs: "[" + ", ".join(f"{x:g}" for x in xs) + "]"  # noqa: E731
    lines = [
        "# The paper's Fig. 5/6 task, recorded from a scripted operator by",
        "# make_fig5_sequence.py (rerun it to regenerate): push and pull twice, rotate,",
        "# release, walk around the table, grasp it at the other handles; repeated for",
        "# about 4.5 minutes, then a last push and pull.",
        'name = "fig5_sequence"',
        'description = "Push/pull twice, rotate, release, walk around, regrasp; repeated 4.5 min."',
        f"duration = {np.ceil(op.t + 1.0):g}",
        'interpretation = "bounded"',
        "",
        "[robot]",
        'model = "talos"',
        "pose = [0, 0, 0]",
        "grasping = true",
        "",
        "[object]",
        f"mass = {TABLE.mass:g}",
        f"viscous = {TABLE.viscous:g}",
        f"coulomb = {TABLE.coulomb:g}",
        f"size = {fmt(TABLE.size)}",
        "# grasp sites: back handles (left, right), side handles (left, right)",
        f"handles = [[{fmt(BACK[0])}, {fmt(BACK[1])}], [{fmt(SIDE[0])}, {fmt(SIDE[1])}]]",
        f"pose = {fmt(TABLE.pose.as_array())}",
    ]
    for start, end, mode, axes in entries:
        lines += ["", "[[commands]]", f"start = {start:g}", f"end = {end:g}"]
        lines += [f'mode = "{mode.value}"', f"axes = {fmt(axes)}"]
    return "\n".join(lines) + "\n"


def task_list() -> list[dict]:
    """The same cycle as operator tasks (wbmpc.teleop.tasks) for a scripted operator that
    watches the run (wbmpc.teleop.autopilot): walks to, and reaches for, the *real* table."""
    tasks: list[dict] = []
    site, turn = 0, 1.0
    for cycle in range(5):
        for sign in (1, -1, 1, -1):
            tasks.append(dict(kind="hold", mode="object", axes=[sign, 0, 0], seconds=4.0,
                              frame="robot"))  # fmt: skip
        tasks += [dict(kind="hold", mode="object", axes=[0, 0, turn], seconds=8.0)]
        tasks += [dict(kind="rest")]
        if cycle == 4:
            break
        site, turn = 1 - site, -turn
        tasks += [
            dict(kind="hold", mode="hands", axes=[-1, 0, 0], seconds=1.05),
            dict(kind="walk_to", pose=[CORNER.x, CORNER.y, CORNER.yaw]),
            dict(kind="walk_to", pose=[float(v) for v in STANDS[site].as_array()]),
            dict(kind="rest"),
            dict(kind="reach", site=site),
            dict(kind="hold", mode="object", axes=[0, 0, 0], seconds=0.6),
        ]
    return tasks


def _toml_value(v) -> str:
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, list):
        return "[" + ", ".join(f"{x:g}" for x in v) + "]"
    return f"{v:g}"


def to_tasks_toml(text: str, tasks: list[dict] | None = None) -> str:
    """A scenario's text with its commands replaced by ``tasks`` (default
    :func:`task_list`), renamed ``fig5_operator`` when it was ``fig5_sequence``."""
    head = text[: text.index("[[commands]]")].rstrip() + "\n"
    head = head.replace('name = "fig5_sequence"', 'name = "fig5_operator"')
    old = "# The paper's Fig. 5/6 task, recorded from a scripted operator by"
    head = head.replace(
        old, "# The paper's Fig. 5/6 task as operator tasks (wbmpc.teleop.tasks), written by"
    )
    longer = round(float(re.search(r"duration = ([0-9.]+)", head).group(1)) * 1.13)
    head = re.sub(r"duration = [0-9.]+", f"duration = {longer}", head)  # its pace varies
    lines = [head.rstrip()]
    for task in task_list() if tasks is None else tasks:
        lines += ["", "[[tasks]]", *(f"{k} = {_toml_value(v)}" for k, v in task.items())]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    operator = record()
    out = Path(__file__).with_name("fig5_sequence.toml")
    out.write_text(to_toml(operator))
    out.with_name("fig5_operator.toml").write_text(to_tasks_toml(to_toml(operator)))
    print(f"{out}: {len(operator.sent)} commands, {len(operator.state.steps)} footsteps, "
          f"{operator.t:.1f} s")  # fmt: skip
