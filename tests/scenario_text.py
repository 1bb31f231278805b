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


def scenario_text(name: str, duration: float, commands: str) -> str:
    """A grasping Talos in front of the 55 kg table, with the given command tables."""
    return f'\nname = "{name}"\nduration = {duration}\n{ROBOT_AND_TABLE}{commands}'
