"""Scenario TOML text shared by the scenario and CLI tests (not a test module)."""

ROBOT_AND_TABLE = """
[robot]
pose = [0.0, 0.0, 0.0]
grasping = true

[object]
mass = 55.0
viscous = 30.0
coulomb = 20.0
size = [0.8, 0.6, 0.75]
handles = [[[-0.45, 0.2, 0.9], [-0.45, -0.2, 0.9]]]
pose = [0.81, 0.0, 0.0]
"""


def scenario_text(name: str, duration: float, commands: str, *, grasping: bool = True) -> str:
    """Talos in front of the 55 kg table (grasping it or not), with the given tables."""
    setup = (
        ROBOT_AND_TABLE
        if grasping
        else ROBOT_AND_TABLE.replace("grasping = true", "grasping = false")
    )
    return f'\nname = "{name}"\nduration = {duration}\n{setup}{commands}'


def displace_table(monkeypatch, dx: float = 0.0, dy: float = 0.0, dyaw: float = 0.0) -> None:
    """Make the simulated table stand off the scenario's pose (the plan's) by
    (dx, dy, dyaw): wbmpc.loop.closed_loop.table_config patched for the test."""
    from dataclasses import replace

    from wbmpc.loop import closed_loop

    planned = closed_loop.table_config

    def displaced(scenario):
        table = planned(scenario)
        x, y, yaw = table.initial_pose
        return replace(table, initial_pose=(x + dx, y + dy, yaw + dyaw))

    monkeypatch.setattr(closed_loop, "table_config", displaced)
