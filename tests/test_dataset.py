"""LeRobot v3.0 datasets: layout, columns and stats against the spec (wbmpc.record.dataset)."""

from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from wbmpc.record.dataset import (
    CAMERA,
    DatasetError,
    DatasetSpec,
    DatasetWriter,
    Episode,
    aggregate_stats,
    feature_stats,
    read_stats,
)

SPEC = DatasetSpec(fps=25, state_names=("q0", "q1", "table_x"), action_names=("mode", "a0"),
                   video_size=(48, 64))  # fmt: skip
STATS = ("min", "max", "mean", "std", "count", "q01", "q10", "q50", "q90", "q99")


def episode(n: int, offset: float, task: str) -> Episode:
    rng = np.random.default_rng(n)
    state = offset + rng.normal(size=(n, 3))
    action = np.column_stack([np.full(n, 2.0), rng.uniform(-1, 1, n)])
    video = [np.full((48, 64, 3), 10 * k % 256, dtype=np.uint8) for k in range(n)]
    return Episode(state=state, action=action, task=task, video=video)


@pytest.fixture(scope="module")  # read by every test below; the last one's writes are refused
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("dataset") / "ds"
    first, second = episode(12, 0.0, "push the table"), episode(8, 5.0, "pull the table")
    assert DatasetWriter(root, SPEC).append(first) == 0
    assert DatasetWriter(root, SPEC).append(second) == 1  # a second session appends
    return root, (first, second)


def test_the_layout_is_lerobots_v3(dataset):
    root, _ = dataset
    for path in ("meta/info.json", "meta/stats.json", "meta/tasks.parquet",
                 "meta/episodes/chunk-000/file-000.parquet", "data/chunk-000/file-000.parquet",
                 f"videos/{CAMERA}/chunk-000/file-000.mp4",
                 f"videos/{CAMERA}/chunk-000/file-001.mp4"):  # fmt: skip
        assert (root / path).is_file(), path
    info = json.loads((root / "meta/info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["fps"] == 25
    assert (info["total_episodes"], info["total_frames"], info["total_tasks"]) == (2, 20, 2)
    assert info["splits"] == {"train": "0:2"}
    assert info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    features = info["features"]
    assert features["observation.state"] == {"dtype": "float32", "shape": [3],
                                             "names": ["q0", "q1", "table_x"]}  # fmt: skip
    assert features[CAMERA]["dtype"] == "video" and features[CAMERA]["shape"] == [48, 64, 3]
    assert features[CAMERA]["info"]["video.fps"] == 25
    for name in ("timestamp", "frame_index", "episode_index", "index", "task_index"):
        assert features[name]["shape"] == [1]


def test_the_frames_hold_every_column_with_its_indices(dataset):
    root, (_, second) = dataset
    table = pq.read_table(root / "data/chunk-000/file-000.parquet")
    assert set(table.column_names) == {
        "observation.state",
        "action",
        "timestamp",
        "frame_index",
        "episode_index",
        "index",
        "task_index",
    }
    kind = table.schema.field("observation.state").type  # HF datasets' Sequence(length=3)
    assert kind.list_size == 3 and str(kind.value_type) == "float"
    assert table["index"].to_pylist() == list(range(20))
    assert table["episode_index"].to_pylist() == [0] * 12 + [1] * 8
    assert table["frame_index"].to_pylist() == [*range(12), *range(8)]
    assert table["task_index"].to_pylist() == [0] * 12 + [1] * 8
    assert np.allclose(table["timestamp"].to_numpy()[12:], np.arange(8) / 25)
    state = np.array(table["observation.state"].to_pylist())
    assert np.allclose(state[12:], second.state, atol=1e-6)
    tasks = pq.read_table(root / "meta/tasks.parquet")
    assert tasks.to_pylist() == [{"task_index": 0, "task": "push the table"},
                                 {"task_index": 1, "task": "pull the table"}]  # fmt: skip
    assert json.loads(tasks.schema.metadata[b"pandas"])["index_columns"] == ["task"]
    episodes = pq.read_table(root / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    assert [(e["episode_index"], e["length"], e["dataset_from_index"], e["dataset_to_index"])
            for e in episodes] == [(0, 12, 0, 12), (1, 8, 12, 20)]  # fmt: skip
    assert episodes[1][f"videos/{CAMERA}/file_index"] == 1
    assert episodes[1][f"videos/{CAMERA}/to_timestamp"] == pytest.approx(8 / 25)
    assert episodes[0]["tasks"] == ["push the table"]


def test_the_stats_are_those_of_all_frames(dataset):
    root, (first, second) = dataset
    stats = read_stats(root)
    assert set(stats) == {"observation.state", "action", CAMERA, "timestamp", "frame_index",
                          "episode_index", "index", "task_index"}  # fmt: skip
    state = np.vstack([first.state, second.state]).astype(np.float32).astype(float)
    s = stats["observation.state"]
    assert set(s) == set(STATS) and s["count"].tolist() == [20]
    assert np.allclose(s["mean"], state.mean(axis=0), atol=1e-6)
    assert np.allclose(s["std"], state.std(axis=0), atol=1e-6)  # pooled over both episodes
    assert np.allclose(s["min"], state.min(axis=0)) and np.allclose(s["max"], state.max(axis=0))
    assert stats["index"]["max"].tolist() == [19.0]
    image = stats[CAMERA]
    assert image["mean"].shape == (3, 1, 1) and 0.0 <= image["min"].min() <= image["max"].max() <= 1


def test_an_episode_that_does_not_fit_is_refused(dataset):
    root, _ = dataset
    other = DatasetSpec(fps=25, state_names=("q0", "q1"), action_names=("mode", "a0"),
                        video_size=(48, 64))  # fmt: skip
    with pytest.raises(DatasetError, match=r"observation\.state"):
        DatasetWriter(root, other)
    with pytest.raises(DatasetError, match="fps 25, this episode 30"):
        DatasetWriter(
            root,
            DatasetSpec(
                fps=30,
                state_names=SPEC.state_names,
                action_names=SPEC.action_names,
                video_size=(48, 64),
            ),
        )
    bad = episode(5, 0.0, "x")
    short = Episode(state=bad.state, action=bad.action, task="x", video=bad.video[:4])
    with pytest.raises(DatasetError, match="4 frames, the episode 5"):
        DatasetWriter(root, SPEC).append(short)


def test_aggregated_stats_equal_the_stats_of_the_union():
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(30, 2)), rng.normal(4.0, 2.0, size=(10, 2))
    merged = aggregate_stats([feature_stats(a), feature_stats(b)])
    union = feature_stats(np.vstack([a, b]))
    for key in ("min", "max", "mean", "std", "count"):
        assert np.allclose(merged[key], union[key]), key
