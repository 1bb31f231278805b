"""``wbmpc workspaces``: the polygon lines it prints and writes into a model file."""

from __future__ import annotations

import pytest

from wbmpc.cli.main import build_parser
from wbmpc.cli.workspaces import polygon_line, replace_in_section
from wbmpc.core.model import load_model_file
from wbmpc.core.resources import models_dir


def test_polygon_lines_are_rounded_to_the_millimetre_without_negative_zero():
    assert polygon_line([-0.0001, 0.28649, -0.2304]) == "polygon = [0.000, 0.286, -0.230]"


def test_writing_replaces_only_that_tables_polygon(tmp_path):
    text = (models_dir() / "g1.toml").read_text()
    line = "polygon = [-0.100, -0.100, 0.100, -0.100, 0.100, 0.100, -0.100, 0.100]"
    edited = replace_in_section(text, "torso_workspace", line)
    changed = [(a, b) for a, b in zip(text.splitlines(), edited.splitlines(), strict=True)
               if a != b]  # fmt: skip
    assert len(changed) == 1 and changed[0][1] == line
    path = tmp_path / "g1_edited.toml"
    path.write_text(edited)
    model = load_model_file(path)
    assert model.torso_workspace.polygon == (-0.1, -0.1, 0.1, -0.1, 0.1, 0.1, -0.1, 0.1)
    assert model.footstep_region == load_model_file("g1").footstep_region
    with pytest.raises(ValueError, match="no \\[nowhere\\]"):
        replace_in_section(text, "nowhere", line)


def test_the_command_is_there():
    args = build_parser().parse_args(["workspaces", "g1", "--skip-torso", "--write"])
    assert args.model == "g1" and args.skip_torso and args.write and not args.skip_region
