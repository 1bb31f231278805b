"""Sessions as datasets for learning: the LeRobot v3.0 layout, written with pyarrow and imageio.

A dataset directory (LeRobot's ``CODEBASE_VERSION = "v3.0"``)::

    meta/info.json                              codebase_version, fps, features, paths
    meta/stats.json                             min, max, mean, std, count, q01 ... q99
    meta/tasks.parquet                          task text (the pandas index) -> task_index
    meta/episodes/chunk-000/file-000.parquet    one row per episode: length, tasks, where
                                                its rows and video are, its own stats
    data/chunk-000/file-000.parquet             one row per frame, every episode
    videos/observation.images.viewer/chunk-000/file-EEE.mp4   one file per episode

Per frame: ``observation.state`` (float32: the joint positions, rad, in Pinocchio's
order; the base position, m, and quaternion xyzw; the table's x, y (m) and yaw (rad);
the hands' measured forces, N, left then right, x y z), ``action`` (float32: the
command's mode code, 0 none, 1 hands, 2 object, 3 robot; its three axes; the joint
targets sent to the position servos, rad), ``timestamp`` (s from the episode's start,
``frame_index / fps``), ``frame_index``, ``episode_index``, ``index`` (over the dataset)
and ``task_index``; the viewer camera (``observation.images.viewer``) in the video.
The names of each entry are in the features' ``names``.

:class:`DatasetWriter` creates a dataset or opens one to append: a new episode's frames
are added to the data file, its video is a file of its own (``file_index`` = episode
index within the chunk), its task is added to the tasks when new, the stats are
aggregated over the episodes as LeRobot aggregates them (counts weighting means and
variances and quantiles; min and max over all). An episode with other features (other
state or action names, fps or video size) is refused, naming what differs.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wbmpc.core.errors import WbmpcError

CODEBASE_VERSION = "v3.0"
CHUNKS_SIZE = 1000  # files per chunk directory
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
CAMERA = "observation.images.viewer"
QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)
INDEX_FEATURES = ("timestamp", "frame_index", "episode_index", "index", "task_index")
MODE_CODES = {"none": 0, "hands": 1, "object": 2, "robot": 3}


class DatasetError(WbmpcError):
    """A dataset cannot be written as asked (an episode that does not fit, a missing package)."""


@dataclass(frozen=True, kw_only=True)
class DatasetSpec:
    """What every episode of one dataset shares.

    Attributes:
        fps: frames per second (Hz) of the data and the video.
        state_names: the entries of ``observation.state``.
        action_names: the entries of ``action``.
        video_size: (height, width) of the camera's frames in pixels, or None (no video).
        robot_type: the robot's name (info.json ``robot_type``).
    """

    fps: int
    state_names: tuple[str, ...]
    action_names: tuple[str, ...]
    video_size: tuple[int, int] | None = (480, 640)
    robot_type: str = "talos"

    def features(self) -> dict:
        """info.json ``features``: dtype, shape and names of each column (and the video)."""
        out: dict = {
            "observation.state": {"dtype": "float32", "shape": [len(self.state_names)],
                                  "names": list(self.state_names)},
            "action": {"dtype": "float32", "shape": [len(self.action_names)],
                       "names": list(self.action_names)},
        }  # fmt: skip
        if self.video_size is not None:
            h, w = self.video_size
            out[CAMERA] = {
                "dtype": "video",
                "shape": [h, w, 3],
                "names": ["height", "width", "channels"],
                "info": {"video.height": h, "video.width": w, "video.codec": "h264",
                         "video.pix_fmt": "yuv420p", "video.is_depth_map": False,
                         "video.fps": self.fps, "video.channels": 3,
                         "has_audio": False},
            }  # fmt: skip
        out["timestamp"] = {"dtype": "float32", "shape": [1], "names": None}
        for name in INDEX_FEATURES[1:]:
            out[name] = {"dtype": "int64", "shape": [1], "names": None}
        return out


@dataclass(frozen=True)
class Episode:
    """One session's frames: ``state`` (n, len(state_names)), ``action`` (n, len(action_names)),
    the ``task`` text and the camera's ``video`` frames ((h, w, 3) uint8, n of them, or None)."""

    state: np.ndarray
    action: np.ndarray
    task: str
    video: Sequence[np.ndarray] | None = None

    @property
    def length(self) -> int:
        return int(self.state.shape[0])


def feature_stats(values: np.ndarray) -> dict[str, np.ndarray]:
    """min, max, mean, std, count and the :data:`QUANTILES` of ``values`` (n, k) per column
    (NaN entries left out; a column without a number gives NaN)."""
    v = np.asarray(values, dtype=np.float64).reshape(len(values), -1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # an all-NaN column: NaN, as said
        out = {
            "min": np.nanmin(v, axis=0) if len(v) else np.full(v.shape[1], np.nan),
            "max": np.nanmax(v, axis=0) if len(v) else np.full(v.shape[1], np.nan),
            "mean": np.nanmean(v, axis=0),
            "std": np.nanstd(v, axis=0),
            "count": np.array([len(v)]),
        }
        for q in QUANTILES:
            out[f"q{round(q * 100):02d}"] = np.nanquantile(v, q, axis=0)
    return out


def image_stats(frames: Iterable[np.ndarray], every: int = 1) -> dict[str, np.ndarray]:
    """Per-channel stats of video frames scaled to [0, 1], shaped (3, 1, 1) as LeRobot's
    (every ``every``-th frame; ``count`` is the frames seen)."""
    pixels, count = [], 0
    for k, frame in enumerate(frames):
        if k % every == 0:
            pixels.append(np.asarray(frame, dtype=np.float64).reshape(-1, 3)[::97] / 255.0)
            count += 1
    stats = feature_stats(np.concatenate(pixels) if pixels else np.zeros((0, 3)))
    out = {k: v.reshape(3, 1, 1) for k, v in stats.items() if k != "count"}
    out["count"] = np.array([count])
    return out


def aggregate_stats(parts: Sequence[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Stats of several episodes as one: counts weight the means, the pooled variance
    ``sum n_i (std_i^2 + (mean_i - mean)^2) / N`` and (as LeRobot) the quantiles."""
    counts = np.array([float(p["count"][0]) for p in parts])
    total = counts.sum()
    w = counts / total if total > 0 else np.full(len(parts), 1.0 / len(parts))
    shape = (-1,) + (1,) * (np.asarray(parts[0]["mean"]).ndim)
    weights = w.reshape(shape)
    means = np.stack([p["mean"] for p in parts])
    mean = (weights * means).sum(axis=0)
    variance = weights * (np.stack([p["std"] for p in parts]) ** 2 + (means - mean) ** 2)
    out = {
        "min": np.min(np.stack([p["min"] for p in parts]), axis=0),
        "max": np.max(np.stack([p["max"] for p in parts]), axis=0),
        "mean": mean,
        "std": np.sqrt(variance.sum(axis=0)),
        "count": np.array([int(total)]),
    }
    for key in parts[0]:
        if key.startswith("q"):
            out[key] = (weights * np.stack([p[key] for p in parts])).sum(axis=0)
    return out


def _pyarrow():
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError as exc:
        raise DatasetError("datasets need pyarrow: pip install 'wbmpc[dataset]'") from exc
    return pa, pq


def _json_stats(stats: dict[str, dict[str, np.ndarray]]) -> dict:
    return {f: {k: np.asarray(v).tolist() for k, v in s.items()} for f, s in stats.items()}


def _array_stats(stats: dict) -> dict[str, dict[str, np.ndarray]]:
    return {f: {k: np.asarray(v) for k, v in s.items()} for f, s in stats.items()}


class DatasetWriter:
    """A LeRobot v3.0 dataset at ``root``, created with ``spec`` or opened to append."""

    def __init__(self, root: str | Path, spec: DatasetSpec):
        self.root, self.spec = Path(root), spec
        info = self.root / "meta" / "info.json"
        self.info = json.loads(info.read_text()) if info.is_file() else None
        if self.info is not None:
            self._check(self.info)

    def _check(self, info: dict) -> None:
        if info.get("codebase_version") != CODEBASE_VERSION:
            raise DatasetError(f"{self.root}: codebase_version {info.get('codebase_version')!r}"
                               f", expected {CODEBASE_VERSION!r}")  # fmt: skip
        if info.get("fps") != self.spec.fps:
            raise DatasetError(f"{self.root}: fps {info.get('fps')}, this episode {self.spec.fps}")
        mine = self.spec.features()
        for name in sorted(set(mine) | set(info["features"])):
            theirs = info["features"].get(name)
            ours = mine.get(name)
            if (
                theirs is None
                or ours is None
                or theirs["shape"] != ours["shape"]
                or (theirs.get("names") != ours.get("names"))
            ):
                raise DatasetError(f"{self.root}: feature {name!r} differs: the dataset has "
                                   f"{theirs and theirs['shape']}, this episode "
                                   f"{ours and ours['shape']}")  # fmt: skip

    # -- appending -------------------------------------------------------------------
    def append(self, episode: Episode) -> int:
        """Write ``episode`` after those already there; returns its episode index."""
        pa, pq = _pyarrow()
        spec, n = self.spec, episode.length
        if episode.state.shape != (n, len(spec.state_names)) or episode.action.shape != (
            n, len(spec.action_names)
        ):  # fmt: skip
            raise DatasetError(f"episode shapes state {episode.state.shape}, action "
                               f"{episode.action.shape} do not match the spec")  # fmt: skip
        if n == 0:
            raise DatasetError("an episode needs at least one frame")
        video = episode.video
        if (spec.video_size is None) != (video is None):
            raise DatasetError("the spec and the episode disagree on having a video")
        info = self.info or self._new_info()
        index = int(info["total_episodes"])
        start = int(info["total_frames"])
        tasks = self._tasks()
        if episode.task not in tasks:
            tasks[episode.task] = len(tasks)
        task_index = tasks[episode.task]
        frame = np.arange(n, dtype=np.int64)
        columns = {
            "observation.state": episode.state.astype(np.float32),
            "action": episode.action.astype(np.float32),
            "timestamp": (frame / spec.fps).astype(np.float32),
            "frame_index": frame,
            "episode_index": np.full(n, index, dtype=np.int64),
            "index": start + frame,
            "task_index": np.full(n, task_index, dtype=np.int64),
        }
        stats = {name: feature_stats(v.reshape(n, -1)) for name, v in columns.items()}
        video_row = {}
        if video is not None:
            chunk, file = divmod(index, CHUNKS_SIZE)
            path = self.root / VIDEO_PATH.format(video_key=CAMERA, chunk_index=chunk,
                                                  file_index=file)  # fmt: skip
            frames = _write_video(path, video, spec.fps, spec.video_size)
            if frames != n:
                raise DatasetError(f"the video has {frames} frames, the episode {n}")
            stats[CAMERA] = image_stats(video, every=max(1, n // 50))
            video_row = {f"videos/{CAMERA}/chunk_index": chunk,
                         f"videos/{CAMERA}/file_index": file,
                         f"videos/{CAMERA}/from_timestamp": 0.0,
                         f"videos/{CAMERA}/to_timestamp": n / spec.fps}  # fmt: skip
        self._append_data(pa, pq, columns)
        row = {"episode_index": index, "tasks": [episode.task], "length": n,
               "data/chunk_index": 0, "data/file_index": 0,
               "dataset_from_index": start, "dataset_to_index": start + n, **video_row,
               "meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0}  # fmt: skip
        for feature, s in stats.items():
            for key, value in s.items():
                row[f"stats/{feature}/{key}"] = np.asarray(value).tolist()
        self._append_episode(pa, pq, row)
        self._write_tasks(pa, pq, tasks)
        info.update(total_episodes=index + 1, total_frames=start + n, total_tasks=len(tasks),
                    splits={"train": f"0:{index + 1}"})  # fmt: skip
        self._write_stats(stats, index)
        (self.root / "meta").mkdir(parents=True, exist_ok=True)
        (self.root / "meta" / "info.json").write_text(json.dumps(info, indent=4) + "\n")
        self.info = info
        return index

    def _new_info(self) -> dict:
        return {
            "codebase_version": CODEBASE_VERSION,
            "robot_type": self.spec.robot_type,
            "total_episodes": 0,
            "total_frames": 0,
            "total_tasks": 0,
            "chunks_size": CHUNKS_SIZE,
            "data_files_size_in_mb": 100,
            "video_files_size_in_mb": 200,
            "fps": self.spec.fps,
            "splits": {},
            "data_path": DATA_PATH,
            "video_path": VIDEO_PATH if self.spec.video_size is not None else None,
            "features": self.spec.features(),
        }

    def _tasks(self) -> dict[str, int]:
        path = self.root / "meta" / "tasks.parquet"
        if not path.is_file():
            return {}
        _, pq = _pyarrow()
        table = pq.read_table(path)
        return dict(zip(table["task"].to_pylist(), table["task_index"].to_pylist(), strict=True))

    def _write_tasks(self, pa, pq, tasks: dict[str, int]) -> None:
        """``task_index`` with the task text as the pandas index (LeRobot reads it with
        ``pd.read_parquet``): the ``pandas`` schema metadata says which column is the index."""
        names = sorted(tasks, key=tasks.get)
        meta = {"index_columns": ["task"], "column_indexes": [], "pandas_version": "2.2.3",
                "creator": {"library": "pyarrow", "version": pa.__version__},
                "columns": [{"name": "task_index", "field_name": "task_index",
                             "pandas_type": "int64", "numpy_type": "int64", "metadata": None},
                            {"name": "task", "field_name": "task", "pandas_type": "unicode",
                             "numpy_type": "object", "metadata": None}]}  # fmt: skip
        table = pa.table({"task_index": pa.array([tasks[t] for t in names], pa.int64()),
                          "task": pa.array(names, pa.string())})  # fmt: skip
        table = table.replace_schema_metadata({b"pandas": json.dumps(meta).encode()})
        (self.root / "meta").mkdir(parents=True, exist_ok=True)
        pq.write_table(table, self.root / "meta" / "tasks.parquet")

    def _append_data(self, pa, pq, columns: dict[str, np.ndarray]) -> None:
        arrays = {}
        for name, v in columns.items():
            if v.ndim == 2:
                flat = pa.array(v.reshape(-1), pa.float32())
                arrays[name] = pa.FixedSizeListArray.from_arrays(flat, v.shape[1])
            else:
                arrays[name] = pa.array(v)
        table = pa.table(arrays)
        path = self.root / DATA_PATH.format(chunk_index=0, file_index=0)
        if path.is_file():
            table = pa.concat_tables([pq.read_table(path), table])
        path.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(table, path)

    def _append_episode(self, pa, pq, row: dict) -> None:
        path = self.root / EPISODES_PATH.format(chunk_index=0, file_index=0)
        rows = pq.read_table(path).to_pylist() if path.is_file() else []
        path.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(pa.Table.from_pylist([*rows, row]), path)

    def episode_stats(self) -> list[dict[str, dict[str, np.ndarray]]]:
        """Each episode's own stats, from meta/episodes, in episode order."""
        _, pq = _pyarrow()
        path = self.root / EPISODES_PATH.format(chunk_index=0, file_index=0)
        out = []
        for row in pq.read_table(path).to_pylist():
            stats: dict[str, dict[str, np.ndarray]] = {}
            for key, value in row.items():
                if key.startswith("stats/"):
                    feature, name = key[len("stats/") :].rsplit("/", 1)
                    stats.setdefault(feature, {})[name] = np.asarray(value, dtype=float)
            out.append(stats)
        return out

    def _write_stats(self, new: dict, index: int) -> None:
        parts = self.episode_stats()
        assert len(parts) == index + 1, "meta/episodes holds every episode"
        stats = {f: aggregate_stats([p[f] for p in parts]) for f in new}
        for s in stats.values():
            s["count"] = s["count"].astype(np.int64)
        (self.root / "meta" / "stats.json").write_text(json.dumps(_json_stats(stats), indent=4))


def _write_video(path: Path, frames: Iterable[np.ndarray], fps: int, size) -> int:
    try:
        import imageio.v2 as imageio
    except ImportError as exc:
        raise DatasetError("the dataset's video needs imageio and imageio-ffmpeg: pip "
                           "install 'wbmpc[dataset]'") from exc  # fmt: skip
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = imageio.get_writer(str(path), fps=fps, codec="libx264", pixelformat="yuv420p",
                                macro_block_size=8, ffmpeg_log_level="error")  # fmt: skip
    count = 0
    try:
        for frame in frames:
            if frame.shape != (*size, 3):
                raise DatasetError(f"video frame {count} is {frame.shape}, expected {(*size, 3)}")
            writer.append_data(np.ascontiguousarray(frame, dtype=np.uint8))
            count += 1
    finally:
        writer.close()
    return count


def read_stats(root: str | Path) -> dict[str, dict[str, np.ndarray]]:
    """meta/stats.json as arrays."""
    return _array_stats(json.loads((Path(root) / "meta" / "stats.json").read_text()))
