"""A tiny sweep on a local Ray instance: its rows, its files, resumed, and machine-free rows."""

from __future__ import annotations

import json
import math

import pyarrow.parquet as pq
import pytest

from wbmpc.loop.settings import RunSettings
from wbmpc.record.trace import read_trace
from wbmpc.scenario.shipped import find_scenario
from wbmpc.sweep.engine import RayPool
from wbmpc.sweep.spec import load_sweep, make_run
from wbmpc.sweep.sweep import run_sweep
from wbmpc.sweep.worker import WALL_CLOCK_KEYS

TINY = """
scenarios = ["push"]
duration = 3.0

[grid]
"object.mass" = [20.0, 55.0]
controller = ["qp", "lq"]
"""


@pytest.fixture(scope="module")
def ray_pool():
    """One local instance for the module (a sweep uses a running one as it is)."""
    with RayPool(workers=2) as pool:
        yield pool


def _plain(rows):
    return json.loads(json.dumps(rows, allow_nan=True, default=str))


def _physical(row):
    return {k: v for k, v in row.items() if k not in WALL_CLOCK_KEYS}


def _differences(a, b, where=""):
    """Where ``a`` and ``b`` differ, exactly (floats to the bit; NaN equals NaN): the
    same run gives the same row in any process (docs/sweeps.md)."""
    if isinstance(a, dict) and isinstance(b, dict):
        if set(a) != set(b):
            return [f"{where}: keys {sorted(set(a) ^ set(b))}"]
        return [d for k in a for d in _differences(a[k], b[k], f"{where}.{k}")]
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return [
            d
            for i, (x, y) in enumerate(zip(a, b, strict=True))
            for d in _differences(x, y, f"{where}[{i}]")
        ]
    if isinstance(a, float) and isinstance(b, float):
        same = (math.isnan(a) and math.isnan(b)) or a == b
        return [] if same else [f"{where}: {a!r} != {b!r}"]
    return [] if (type(a), a) == (type(b), b) else [f"{where}: {a!r} != {b!r}"]


@pytest.mark.slow
def test_a_tiny_sweep_writes_a_row_per_run_and_skips_them_next_time(ray_pool, tmp_path):
    (tmp_path / "sweep.toml").write_text(TINY)
    sweep = load_sweep(tmp_path / "sweep.toml")
    out = tmp_path / "out"
    first = run_sweep(sweep.runs, out, workers=2, grid_keys=sweep.grid_keys, progress=False)
    assert len(first.ran) == 4 and first.skipped == () and first.workers == 2
    points = [(r["object.mass"], r["controller"]) for r in first.rows]
    assert points == [(20.0, "qp"), (20.0, "lq"), (55.0, "qp"), (55.0, "lq")]
    for row, run in zip(first.rows, sweep.runs, strict=True):
        assert row["status"] == "done" and row["message"] == "" and row["fell"] is False
        assert row["scenario"] == "push" and row["controller"] == run.settings.controller
        assert row["key"] == run.key and row["run"] == run.name
        assert row["plan_time_s"] == pytest.approx(3.0, abs=0.16)  # 3 s of plan, one cycle
        assert math.isfinite(row["force_pred_rms_n"]) and row["grasps"] >= 1
        directory = out / "runs" / run.name
        summary = json.loads((directory / "summary.json").read_text())
        assert _plain(summary) == _plain({k: row[k] for k in summary})  # the same numbers
        assert json.loads((directory / "row.json").read_text())["key"] == run.key
        assert not (directory / "trace").exists()  # no --keep-traces
    table = pq.read_table(out / "results.parquet")
    assert table.num_rows == 4 and table["object.mass"].to_pylist() == [20.0, 20.0, 55.0, 55.0]
    assert {"fell", "zmp_min_margin_m", "replan_ms_p99", "force_pred_rms_n"} <= set(
        table.column_names
    )
    text = (out / "summary.md").read_text()
    assert (
        "| object.mass | controller | runs | falls |" in text and "| 55 | lq | 1 | 0 | 0 |" in text
    )
    assert (out / "sweep.png").is_file()

    again = run_sweep(sweep.runs, out, workers=2, grid_keys=sweep.grid_keys, progress=False)
    assert again.ran == () and sorted(again.skipped) == sorted(r.key for r in sweep.runs)
    assert again.workers == 0  # nothing to run: Ray not even asked
    assert _plain(again.rows) == _plain(first.rows)


@pytest.mark.slow
def test_a_row_is_the_same_whichever_worker_ran_it(ray_pool, tmp_path):
    push = find_scenario("push")
    document = __import__("tomllib").loads(push.read_text())
    settings = RunSettings(duration=2.0)
    twins = [make_run(push, document, settings, seed=s, labels={"seed": s}) for s in (0, 1)]
    broken = make_run(push, document, RunSettings(duration=2.0, force_model_path=tmp_path / "no"))
    result = run_sweep([*twins, broken], tmp_path / "out", workers=2, keep_traces=True,
                       grid_keys=("seed",), progress=False)  # fmt: skip
    a, b, error = result.rows
    assert a["worker"] != b["worker"]  # two processes ran the twins at once
    assert a["key"] != b["key"] and a["seed"] == 0 and b["seed"] == 1
    keys = set(_physical(a)) - {"run", "key", "seed"}
    assert len(keys) > 30 and {"fell", "zmp_min_margin_m", "robot_final_pose"} <= keys
    assert _differences({k: a[k] for k in keys}, {k: b[k] for k in keys}) == []
    trace = read_trace(tmp_path / "out" / "runs" / a["run"] / "trace")
    assert trace.complete and trace.time[-1] > 1.9
    assert error["status"] == "error" and "ModelFileError" in error["message"]
    assert result.count("error") == 1 and result.count("done") == 2  # the sweep went on
    assert (tmp_path / "out" / "runs" / error["run"] / "row.json").is_file()
