"""``wbmpc schema KIND``: the JSON Schema of an input file, for editors and checkers.

Editors complete and check TOML against a JSON Schema: e.g. Taplo (VS Code's Even
Better TOML) with a first line ``#:schema ./scenario.schema.json`` in the file, after
``wbmpc schema scenario > scenario.schema.json``. The schema describes the file's
structure, types and bounds; cross-field checks (overlapping commands, handle
geometry, ...) run when wbmpc reads the file.
"""

from __future__ import annotations

import argparse
import importlib
import json

#: kind -> (module, schema class, what it describes)
SCHEMAS = {
    "scenario": ("wbmpc.scenario.file", "ScenarioFile",
                 "scenario files with [[faults]], [expect] and [[tasks]] (problems/scenarios)"),
    "model": ("wbmpc.core.model", "RobotModelFile", "robot model files (models/talos.toml)"),
    "table": ("wbmpc.core.model", "TableModelFile", "table model files (models/table.toml)"),
    "joystick": ("wbmpc.teleop.joystick", "JoystickFile",
                 "joystick mappings (models/joystick_default.toml)"),
    "force-model": ("wbmpc.force.files", "ForceModelFile", "saved force models (JSON)"),
    "recording": ("wbmpc.teleop.recording_file", "RecordingLine",
                  "one line of a command recording after its header (JSON lines)"),
    "torso-cases": ("wbmpc.torso_layer.cases", "TorsoCaseFile",
                    "torso-layer case files (problems/torso/benchmark.toml)"),
}  # fmt: skip


def add_parser(subparsers) -> None:
    kinds = "; ".join(f"{kind}: {what}" for kind, (_, _, what) in SCHEMAS.items())
    p = subparsers.add_parser(
        "schema",
        help="print the JSON Schema of an input file kind (editor completion, checks)",
        description=f"Prints the JSON Schema (draft 2020-12) of a file kind on stdout. {kinds}.",
    )
    p.add_argument("kind", choices=tuple(SCHEMAS), help="file kind")
    p.set_defaults(func=main)


def schema_of(kind: str) -> dict:
    """The JSON Schema of file kind ``kind`` (a key of :data:`SCHEMAS`)."""
    from wbmpc.core.schema import json_schema

    module, name, _ = SCHEMAS[kind]
    return json_schema(getattr(importlib.import_module(module), name))


def main(args: argparse.Namespace) -> int:
    print(json.dumps(schema_of(args.kind), indent=2))
    return 0
