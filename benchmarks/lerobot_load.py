"""Does lerobot itself load a wbmpc dataset? LeRobotDataset on ``wbmpc export --to lerobot``.

    python benchmarks/lerobot_load.py --out DIR [--dataset DS] [--venv VENV]
        [--scenario push] [--duration 1.2]

lerobot (0.4.4, the newest for Python 3.11) pulls in torch and pins rerun-sdk below
0.27, so it cannot share the project's environment: the script makes a venv of its own
(``python -m venv VENV``, default ``DIR/lerobot-venv``, reused when it exists) and
installs ``torch==2.13.0`` first, then ``lerobot==0.4.4`` (each unless the venv has it).
Without ``--dataset`` it makes one: ``wbmpc run SCENARIO`` for ``duration`` s, exported twice
(``wbmpc export RUN --to lerobot``: two episodes of one dataset, 320x240 video). In the
venv it opens the dataset with ``LeRobotDataset(repo_id, root=DS, video_backend=...)``
(pyav), and reads the first and last frames of each episode (state, action, indices,
the decoded camera picture; where the venv's torchvision does not load with its torch,
lerobot runs with a stand-in torchvision, :data:`STUB`, and PyAV decodes the pictures:
said in the result). Writes ``DIR/lerobot_load.json`` (what lerobot reported,
or the install's or the load's error, verbatim) and ``DIR/lerobot_load.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

LEROBOT = "lerobot==0.4.4"
TORCH = "torch==2.13.0"
#: A stand-in for torchvision (what lerobot.datasets imports of it), for a machine whose
#: torchvision wheels do not load with its torch (CUDA builds beside a CPU torch): the
#: dataset is then opened by lerobot, and the video decoded by PyAV instead of ds[i].
STUB = {
    "torchvision/__init__.py": "from . import transforms\n__version__ = '0-stub'\n",
    "torchvision/transforms/__init__.py": (
        "class ToTensor:\n    def __call__(self, img):\n        import numpy, torch\n"
        "        return torch.from_numpy(numpy.asarray(img)).permute(2, 0, 1).float() / 255\n"
        "class _Any:\n    def __init__(self, *a, **k):\n        pass\n"
        "def __getattr__(name):\n    return _Any\n"
    ),
    "torchvision/transforms/v2/__init__.py": (
        "def __getattr__(name):\n    from .. import _Any\n    return _Any\n"
    ),
}
LOADER = r"""
import json, sys
from lerobot.datasets.lerobot_dataset import LeRobotDataset
import lerobot
import torchvision
root, stub = sys.argv[1], torchvision.__version__ == "0-stub"
ds = LeRobotDataset("wbmpc/session", root=root, video_backend="pyav")
out = {"lerobot": getattr(lerobot, "__version__", "?"), "frames": len(ds), "stub": stub,
       "episodes": ds.num_episodes, "fps": ds.fps, "features": sorted(ds.features),
       "camera_keys": list(ds.meta.camera_keys), "tasks": list(ds.meta.tasks.index),
       "samples": []}
for ep in range(ds.num_episodes):
    first = int(ds.meta.episodes[ep]["dataset_from_index"])
    last = int(ds.meta.episodes[ep]["dataset_to_index"]) - 1
    for i in (first, last):
        item = ds.hf_dataset[i] if stub else ds[i]
        sample = {"index": i}
        if stub:  # the camera's frame at the item's timestamp, decoded by PyAV
            import av
            key = ds.meta.camera_keys[0]
            path = ds.root / ds.meta.get_video_file_path(ep, key)
            with av.open(str(path)) as video:
                frames = list(video.decode(video=0))
            k = round(float(item["timestamp"]) * ds.fps)
            sample[key] = [3, frames[k].height, frames[k].width]
            sample["video_frames"] = len(frames)
        for key, value in item.items():
            shape = list(getattr(value, "shape", []))
            if len(shape) > 1 or key.startswith("observation.images"):
                sample[key] = shape
            else:
                v = value.tolist() if hasattr(value, "tolist") else value
                sample[key] = [round(x, 4) for x in v[:6]] if isinstance(v, list) else v
        out["samples"].append(sample)
stats = ds.meta.stats["observation.state"]
out["stats_state_mean_first"] = [float(x) for x in stats["mean"][:4]]
print("RESULT " + json.dumps(out))
"""


def run(command: list[str], log: list[dict], timeout: float = 3600,
        env: dict | None = None) -> subprocess.CompletedProcess:  # fmt: skip
    done = subprocess.run(command, capture_output=True, text=True, timeout=timeout, env=env)
    log.append({"command": " ".join(command), "returncode": done.returncode,
                "stderr_tail": done.stderr[-3000:]})  # fmt: skip
    return done


def make_dataset(out: Path, scenario: str, duration: float, log: list[dict]) -> Path:
    dataset, run_dir = out / "dataset", out / "run"
    wbmpc = [sys.executable, "-m", "wbmpc"]
    steps = [
        [*wbmpc, "run", scenario, "--out", str(run_dir), "--duration", str(duration),
         "--no-progress"],
        [*wbmpc, "export", str(run_dir), "--to", "lerobot", "--out", str(dataset),
         "--video-size", "320x240"],
        [*wbmpc, "export", str(run_dir), "--to", "lerobot", "--out", str(dataset),
         "--video-size", "320x240"],
    ]  # fmt: skip
    for command in steps:
        if run(command, log).returncode not in (0, 3):  # 3: the run's job verdict only
            raise RuntimeError(f"{' '.join(command)} failed: {log[-1]['stderr_tail']}")
    return dataset


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--dataset", type=Path)
    parser.add_argument("--venv", type=Path)
    parser.add_argument("--scenario", default="push")
    parser.add_argument("--duration", type=float, default=1.2)
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    venv = args.venv or args.out / "lerobot-venv"
    log: list[dict] = []
    result: dict = {"python": platform.python_version(), "venv": str(venv), "steps": log}
    try:
        dataset = args.dataset or make_dataset(args.out, args.scenario, args.duration, log)
        result["dataset"] = str(dataset)
        python = venv / "bin" / "python"
        if not python.exists():
            run([sys.executable, "-m", "venv", str(venv)], log)
        for package, module in ((TORCH, "torch"), (LEROBOT, "lerobot")):
            have = run([str(python), "-c", f"import {module}, importlib.metadata as m; "
                        f"assert m.version({module!r}).startswith({package.split('==')[1]!r})"],
                       log)  # fmt: skip
            if have.returncode == 0:  # a reused venv: no second pass over the indexes
                continue
            done = run([str(python), "-m", "pip", "install", "-q", package], log)
            if done.returncode != 0:
                raise RuntimeError(f"pip install {package} failed: {done.stderr[-2000:]}")
        done = run([str(python), "-c", LOADER, str(dataset)], log, timeout=1800)
        if done.returncode != 0 and "torchvision" in done.stderr:
            result["torchvision"] = done.stderr.strip().splitlines()[-1][:300]
            stub = args.out / "torchvision-stub"
            for name, text in STUB.items():
                (stub / name).parent.mkdir(parents=True, exist_ok=True)
                (stub / name).write_text(text)
            env = {**os.environ, "PYTHONPATH": str(stub)}
            done = run([str(python), "-c", LOADER, str(dataset)], log, timeout=1800, env=env)
        lines = [x for x in done.stdout.splitlines() if x.startswith("RESULT ")]
        if done.returncode != 0 or not lines:
            raise RuntimeError(f"LeRobotDataset failed: {done.stderr[-3000:]}")
        result["loaded"] = json.loads(lines[-1][len("RESULT ") :])
        result["ok"] = True
    except (RuntimeError, subprocess.TimeoutExpired, OSError) as exc:
        result["ok"], result["error"] = False, str(exc)
    (args.out / "lerobot_load.json").write_text(json.dumps(result, indent=2) + "\n")
    (args.out / "lerobot_load.md").write_text(markdown(result))
    print(markdown(result))
    return 0 if result["ok"] else 1


def markdown(result: dict) -> str:
    lines = ["# lerobot loads a wbmpc dataset", ""]
    if not result["ok"]:
        return "\n".join([*lines, f"Failed: {result['error']}", ""])
    got = result["loaded"]
    if got.get("stub"):
        lines += [
            f"torchvision did not load with this torch ({result.get('torchvision')}): lerobot "
            "ran with a stand-in torchvision (only its imports), so the frames below are "
            "lerobot's rows and the camera pictures were decoded by PyAV at their timestamps.",
            "",
        ]
    lines += [
        f"lerobot {got['lerobot']} (venv {result['venv']}) opened `{result['dataset']}`:",
        f"{got['episodes']} episodes, {got['frames']} frames at {got['fps']} Hz, cameras "
        f"{got['camera_keys']}, tasks {got['tasks']}.",
        "",
        "| index | episode | frame | timestamp | state (first entries) | camera |",
        "|---|---|---|---|---|---|",
    ]
    for s in got["samples"]:
        camera = next((v for k, v in s.items() if k.startswith("observation.images")), "-")
        cells = (s["index"], s.get("episode_index"), s.get("frame_index"), s.get("timestamp"),
                 s.get("observation.state"), camera)  # fmt: skip
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
