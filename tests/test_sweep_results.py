"""A sweep's results.parquet, summary.md and plot, from made-up rows (no runs)."""

from __future__ import annotations

import json
import math

import pyarrow.parquet as pq

from wbmpc.sweep.results import load_axis, markdown, write_results


def _row(mass, controller, seed, margin, force, *, fell=False, status="done"):
    return {
        "run": f"r{mass}{controller}{seed}",
        "scenario": "push",
        "object.mass": mass,
        "controller": controller,
        "seed": seed,
        "fell": fell,
        "zmp_min_margin_m": margin,
        "zmp_rms_error_m": 0.01,
        "object_path_rms_error_m": None,
        "force_pred_rms_n": force,
        "real_time_factor": 1.0,
        "rejection_reasons": {"too far": 2} if fell else {},
        "object_final_pose": [1.0, 0.0, 0.5],
        "status": status,
        "message": "fell: torso low" if fell else "",
    }


ROWS = [
    _row(20.0, "qp", 0, 0.010, 5.0),
    _row(20.0, "qp", 1, 0.004, 7.0),
    _row(20.0, "lq", 0, -0.002, 9.0, fell=True),
    _row(55, "qp", 0, 0.003, 12.0),
    {**_row(55, "lq", 0, math.nan, math.nan), "status": "error", "message": "Boom: x"},
]
GRID = ("object.mass", "controller", "seed")


def test_the_parquet_keeps_every_row_and_column_with_their_kinds(tmp_path):
    write_results(tmp_path, ROWS, GRID, "Sweep", "note")
    table = pq.read_table(tmp_path / "results.parquet")
    assert table.num_rows == len(ROWS) and table.column_names == list(ROWS[0])
    types = {f.name: str(f.type) for f in table.schema}
    assert types["object.mass"] == "double"  # 20.0 and 55 in one float column
    assert types["seed"] == "int64" and types["fell"] == "bool" and types["run"] == "string"
    assert table["object_path_rms_error_m"].null_count == 5  # none in any row
    reasons = table["rejection_reasons"].to_pylist()
    assert json.loads(reasons[2]) == {"too far": 2} and json.loads(reasons[0]) == {}
    assert json.loads(table["object_final_pose"].to_pylist()[0]) == [1.0, 0.0, 0.5]


def test_the_summary_groups_by_the_grid_pooling_seeds(tmp_path):
    text = markdown(ROWS, GRID, "Sweep", "note")
    lines = [line for line in text.splitlines() if line.startswith("| ")]
    assert lines[0].startswith("| object.mass | controller | runs | falls | failed |")
    by_group = {tuple(c.strip() for c in line.split("|")[1:3]): line for line in lines[1:]}
    assert set(by_group) == {("20", "qp"), ("20", "lq"), ("55", "qp"), ("55", "lq")}
    cells = [c.strip() for c in by_group[("20", "qp")].split("|")[1:-1]]
    assert cells[2:5] == ["2", "0", "0"]  # two seeds in one row
    assert cells[5] == "+4.0" and cells[8] == "6.0"  # the worst margin, the mean force
    assert [c.strip() for c in by_group[("20", "lq")].split("|")[3:6]] == ["1", "1", "0"]
    assert [c.strip() for c in by_group[("55", "lq")].split("|")[3:7]] == ["1", "0", "1", "-"]
    assert "fell: torso low" in text and "error, Boom: x" in text


def test_the_plot_is_against_the_load(tmp_path):
    files = write_results(tmp_path, ROWS, GRID, "Sweep", "note")
    assert tmp_path / "sweep.png" in files and (tmp_path / "sweep.png").stat().st_size > 10_000
    assert load_axis(ROWS, GRID) == "object.mass"
    assert load_axis(ROWS, ("controller", "seed")) is None  # seeds are pooled, not an axis
    (tmp_path / "sweep.png").unlink()
    assert tmp_path / "sweep.png" not in write_results(tmp_path, ROWS, ("controller",), "S", "n")
    assert not (tmp_path / "sweep.png").exists()
