"""``wbmpc report``: plots and page from a short synthetic trace, complete or cut short."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from wbmpc.cli.main import main
from wbmpc.record.report import summary, write_report
from wbmpc.record.trace import SAMPLES, Column, TraceSchema, TraceWriter, read_trace, run_schema

PLOTS = ("force_velocity.png", "zmp_support.png", "top_view.png", "solver_times.png")


def synthetic_run(directory: Path, duration: float = 12.0, *, close: bool = True) -> TraceWriter:
    """Push 4 s (OBJECT), stand, adjust the hands (HANDS), walk (ROBOT); 20 Hz samples."""
    w = TraceWriter(directory, run_schema(joints=4), meta={"scenario": "synthetic"})
    for k in range(int(duration / 0.05)):
        t = k * 0.05
        mode = "object" if t < 5 else "hands" if t < 7 else "robot"
        v = 0.1 if t < 4 or t >= 8 else 0.0
        force = -(30 * v + 20 * (v > 0)) / 2
        w.append(
            t,
            mode=mode,
            command_axes=[v / 0.1, 0.0, 0.0],
            commanded_velocity=[v, 0.0, 0.0],
            object_velocity=[v if mode == "object" else 0.0, 0.0, 0.0],
            robot_pose=[0.1 * t, 0.0, 0.0],
            object_pose=[0.81 + 0.1 * min(t, 4.0), 0.0, 0.0],
            hand_force=[[force, 0.0, 0.0], [force, 0.0, 0.0]],
            zmp=[0.1 * t + 0.01 * np.sin(t), 0.02 * np.sin(3 * t)],
            zmp_planned=[0.1 * t, 0.02 * np.sin(3 * t)],
            support_margin=0.03 - 0.04 * (abs(t - 9.0) < 0.1),
            q=[0.0, 0.1, 0.2, t],
            **(
                {"solve_time_object": 2e-3, "solve_time_torso": 1e-3, "solve_time_ik": 3e-2}
                if k % 3 == 0
                else {}
            ),
        )
        if k % 18 == 0:
            side = "left" if (k // 18) % 2 else "right"
            y = 0.1 if side == "left" else -0.1
            w.event(t, f"{side} foot lands", "footstep", {"side": side, "x": 0.1 * t, "y": y})
    w.event(5.0, "mode object -> hands", "mode")
    w.event(7.0, "switch hands -> robot deferred until rest", "mode")
    if close:
        w.close()
    else:
        w.flush()
    return w


@pytest.mark.slow
def test_report_writes_every_plot_and_a_page(tmp_path: Path):
    synthetic_run(tmp_path / "run")
    files = write_report(tmp_path / "run")
    assert files.complete and files.skipped == ()
    assert [p.name for p in files.plots] == list(PLOTS)
    for plot in files.plots:
        assert plot.stat().st_size > 10_000 and plot.read_bytes()[:4] == b"\x89PNG"
    page = files.page.read_text()
    assert files.page == tmp_path / "run" / "report" / "report.md"
    for name in PLOTS:
        assert f"]({name})" in page
    assert "# Run report: synthetic" in page and "deferred until rest" in page
    assert "footstep: 14" in page


def test_summary_numbers(tmp_path: Path):
    synthetic_run(tmp_path)
    s = summary(read_trace(tmp_path))
    assert s["samples"] == 240 and s["complete"]
    assert s["time_object"] == pytest.approx(5.0, abs=0.06)
    assert s["max_hand_force"] == pytest.approx(23.0)
    assert s["min_support_margin"] == pytest.approx(-0.01)
    assert s["solve_time_ik_max"] == pytest.approx(3e-2)


@pytest.mark.slow
def test_report_on_a_partial_trace(tmp_path: Path):
    writer = synthetic_run(tmp_path / "run", close=False)  # the run "crashed"
    data = (tmp_path / "run" / SAMPLES).read_bytes()
    (tmp_path / "run" / SAMPLES).write_bytes(data[: len(data) // 2 + 7])
    files = write_report(tmp_path / "run", tmp_path / "out")
    assert not files.complete and len(files.plots) == 4
    page = files.page.read_text()
    assert "**partial**" in page and "partial last record" in page and "not closed" in page
    writer.close()


def test_report_skips_plots_without_data_and_handles_an_empty_trace(tmp_path: Path):
    schema = TraceSchema.of(
        Column(name="support_margin", shape=(), unit="m"), Column(name="other", shape=(2,))
    )
    with TraceWriter(tmp_path / "a", schema) as w:
        for k in range(10):
            w.append(k * 0.1, support_margin=0.02)
    files = write_report(tmp_path / "a")
    assert [p.name for p in files.plots] == ["zmp_support.png"]
    assert len(files.skipped) == 3 and "Not drawn" in files.page.read_text()
    TraceWriter(tmp_path / "b", schema).close()
    empty = write_report(tmp_path / "b")
    assert empty.plots == () and "0 samples" in empty.page.read_text()


@pytest.mark.slow
def test_cli_report(tmp_path: Path, capsys):
    synthetic_run(tmp_path / "run" / "trace")  # a run directory with a trace/ inside
    assert main(["report", str(tmp_path / "run"), "--out", str(tmp_path / "r")]) == 0
    assert "4 plots" in capsys.readouterr().out
    assert all((tmp_path / "r" / name).is_file() for name in PLOTS)
    assert main(["report", str(tmp_path / "nothing")]) == 2
    assert "missing trace.json" in capsys.readouterr().err
