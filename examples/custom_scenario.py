"""Build a scenario in code, check it, plan it, and run it closed loop.

    python examples/custom_scenario.py

A scenario is data (docs/scenarios.md): the robot's start, an optional object, the
commands the operator gives over time (mode and three stick axes in [-1, 1]), optional
faults and what the run must achieve. Here the document is a dict, validated exactly
as a TOML file would be (a wrong field is refused, naming it).
"""

from __future__ import annotations

import wbmpc

DOCUMENT = {
    "name": "walk_then_turn",
    "description": "walk forward for 1 s, then turn left on the spot",
    "duration": 2.0,
    "robot": {"pose": [0.0, 0.0, 0.0]},
    "commands": [
        {"start": 0.0, "end": 1.0, "mode": "robot", "axes": [1.0, 0.0, 0.0]},
        {"start": 1.0, "end": 2.0, "mode": "robot", "axes": [0.0, 0.0, 1.0]},
    ],
}


def main():
    scenario = wbmpc.Scenario.from_document(DOCUMENT, "walk_then_turn.toml")
    print(f"{scenario.name}: {scenario.description}, {len(scenario.entries)} commands")
    try:  # the same checks as a file's: the field and what was expected
        wbmpc.Scenario.from_document({**DOCUMENT, "duration": -1.0}, "bad.toml")
    except wbmpc.ModelFileError as exc:
        print(f"refused: {exc}")
    result = wbmpc.run_scenario(scenario, wbmpc.RunSettings(progress=False))
    x, y, yaw = result.summary["robot_final_pose"]
    print(f"fell {result.fell}; the robot ended at ({x:.2f}, {y:.2f}) m, yaw {yaw:.2f} rad")
    return result


if __name__ == "__main__":
    main()
