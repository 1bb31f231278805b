"""``wbmpc sweep``: a bad sweep file refused before Ray starts, a one-run sweep end to end."""

from __future__ import annotations

import json

import pyarrow.parquet as pq
import pytest

from wbmpc.cli.main import main

ONE = """
scenarios = ["push"]
duration = 1.0

[grid]
controller = ["lq"]
"""


def test_a_bad_sweep_file_is_refused_with_its_field(tmp_path, capsys):
    path = tmp_path / "sweep.toml"
    path.write_text(ONE.replace('["lq"]', '["lq", 3]'))
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert f"{path}: grid.controller[1]: expected one of ['qp', 'lq'], got 3" in err
    assert not (tmp_path / "out").exists()  # refused before anything started
    path.write_text(ONE)
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--workers", "0"]) == 2
    assert "--workers: expected >= 1" in capsys.readouterr().err


@pytest.mark.slow
def test_a_one_run_sweep_from_the_command_line(tmp_path, capsys):
    path = tmp_path / "sweep.toml"
    path.write_text(ONE)
    out = tmp_path / "out"
    args = ["sweep", str(path), "--out", str(out), "--workers", "1", "--keep-traces",
            "--no-progress"]  # fmt: skip
    assert main(args) == 0
    assert "1 runs (1 run, 0 skipped as finished): 0 fell, 0 failed" in capsys.readouterr().out
    (row,) = pq.read_table(out / "results.parquet").to_pylist()
    assert row["controller"] == "lq" and row["status"] == "done" and row["sim_time_s"] > 1.0
    run_dir = out / "runs" / row["run"]
    assert (run_dir / "trace").is_dir() and json.loads((run_dir / "row.json").read_text())
    assert "| controller | runs | falls |" in (out / "summary.md").read_text()
