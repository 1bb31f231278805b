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


def test_writing_adds_a_missing_key_after_the_tables_last_line_and_keeps_comments(tmp_path):
    text = (models_dir() / "g1.toml").read_text()
    line = "yaw_halfplanes = [[0.0000, 1.0000, 0.0900, -0.1400]]"
    edited = replace_in_section(text, "footstep_region", line, insert=True)
    path = tmp_path / "g1_edited.toml"
    path.write_text(edited)
    assert load_model_file(path).footstep_region.yaw_halfplanes == ((0.0, 1.0, 0.09, -0.14),)
    again = replace_in_section(edited + "", "footstep_region", line.replace("0.0900", "0.0800"))
    assert "0.0800" in again and again.count("yaw_halfplanes =") == 1
    with pytest.raises(ValueError, match="0 yaw_halfplanes lines"):
        replace_in_section(text, "footstep_region", line)  # not there, not inserted
    commented = edited.replace(line, line + "  # m, rad")
    assert replace_in_section(commented, "footstep_region", line) == edited.replace(
        line, line + "  # m, rad"
    )
