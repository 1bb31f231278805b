"""Does lerobot itself load a wbmpc dataset? LeRobotDataset on ``wbmpc export --to lerobot``.

    python benchmarks/lerobot_load.py --out DIR [--dataset DS] [--venv VENV]
        [--scenario push] [--duration 1.2]

lerobot (0.4.4, the newest for Python 3.11) pulls in torch and pins rerun-sdk below
0.27, so it cannot share the project's environment: the script makes a venv of its own
(``python -m venv VENV``, default ``DIR/lerobot-venv``, reused when it exists) and,
unless it has lerobot 0.4.4 already, installs CPU torch and torchvision within
lerobot's pins (:data:`TORCH`) from PyTorch's CPU index, then ``lerobot==0.4.4``
(which takes PyPI's torch where that index cannot be reached: CUDA builds, which run
on the CPU). Without ``--dataset`` it makes one: ``wbmpc run SCENARIO`` for
``duration`` s, exported twice (``wbmpc export RUN --to lerobot``: two episodes of one
dataset, 320x240 video). In the venv it opens the dataset with
``LeRobotDataset(repo_id, root=DS, video_backend="pyav")`` and takes ``ds[i]`` for the
first and last frames of each episode: state, action, indices, task, and the camera
picture lerobot decodes at the item's timestamp, compared with that frame of the
episode's mp4 decoded by PyAV (``video_match``: the largest difference, 0 to 1).
Writes ``DIR/lerobot_load.json`` (what lerobot reported, or the install's or the
load's error, verbatim) and ``DIR/lerobot_load.md``.
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
from pathlib import Path

LEROBOT = "lerobot==0.4.4"
#: lerobot 0.4.4's own pins on torch and torchvision (its package metadata).
TORCH = ("torch>=2.2.1,<2.11", "torchvision>=0.21,<0.26")
TORCH_CPU_INDEX = "https://download.pytorch.org/whl/cpu"
LOADER = r"""
import json, sys
import av, numpy as np, torch, torchvision
import lerobot
from lerobot.datasets.lerobot_dataset import LeRobotDataset
root = sys.argv[1]
ds = LeRobotDataset("wbmpc/session", root=root, video_backend="pyav")
out = {"lerobot": getattr(lerobot, "__version__", "?"), "torch": torch.__version__,
       "torchvision": torchvision.__version__, "frames": len(ds),
       "episodes": ds.num_episodes, "fps": ds.fps,
       "features": {k: {"dtype": v["dtype"], "shape": list(v["shape"])}
                    for k, v in ds.features.items()},
       "camera_keys": list(ds.meta.camera_keys), "tasks": list(ds.meta.tasks.index),
       "samples": []}
key = ds.meta.camera_keys[0]
for ep in range(ds.num_episodes):
    first = int(ds.meta.episodes[ep]["dataset_from_index"])
    last = int(ds.meta.episodes[ep]["dataset_to_index"]) - 1
    path = ds.root / ds.meta.get_video_file_path(ep, key)
    with av.open(str(path)) as video:
        frames = [f.to_ndarray(format="rgb24") for f in video.decode(video=0)]
    for i in (first, last):
        item = ds[i]
        sample = {"index": i}
        for name, value in item.items():
            if name == key:
                picture = value.numpy()  # (3, h, w), float in [0, 1]
                k = int(item["frame_index"])
                mine = frames[k].transpose(2, 0, 1) / 255.0
                sample[name] = {"shape": list(picture.shape), "dtype": str(value.dtype),
                                "mean": round(float(picture.mean()), 4),
                                "video_match": round(float(np.abs(picture - mine).max()), 4),
                                "video_frames": len(frames)}
            elif hasattr(value, "shape") and value.ndim >= 1 and value.numel() > 1:
                v = value.tolist()
                sample[name] = {"shape": list(value.shape), "first": [round(x, 4) for x in v[:5]],
                                "finite": bool(torch.isfinite(value).all())}
            else:
                sample[name] = value.item() if hasattr(value, "item") else value
        out["samples"].append(sample)
stats = ds.meta.stats["observation.state"]
out["stats_state_mean_first"] = [round(float(x), 4) for x in stats["mean"][:4]]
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
        have = run([str(python), "-c", "import importlib.metadata as m, lerobot, torchvision; "
                    f"assert m.version('lerobot') == {LEROBOT.split('==')[1]!r}"], log)  # fmt: skip
        if have.returncode != 0:  # a reused venv with lerobot: no second pass over the indexes
            cpu = run([str(python), "-m", "pip", "install", "-q", "--index-url",
                       TORCH_CPU_INDEX, *TORCH], log)  # fmt: skip
            result["torch_cpu_index"] = "installed" if cpu.returncode == 0 else (
                cpu.stderr.strip().splitlines() or ["failed"])[-1][:300]  # fmt: skip
            done = run([str(python), "-m", "pip", "install", "-q", LEROBOT], log)
            if done.returncode != 0:
                raise RuntimeError(f"pip install {LEROBOT} failed: {done.stderr[-2000:]}")
        done = run([str(python), "-c", LOADER, str(dataset)], log, timeout=1800)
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


def action_cell(action: dict) -> str:
    finite = "all finite" if action.get("finite") else "NOT all finite"
    return f"{action.get('first')} ({finite})"


def markdown(result: dict) -> str:
    lines = ["# lerobot loads a wbmpc dataset", ""]
    if not result["ok"]:
        return "\n".join([*lines, f"Failed: {result['error']}", ""])
    got = result["loaded"]
    features = [f"`{k}` {v['dtype']} {v['shape']}" for k, v in got["features"].items()]
    lines += [
        f"lerobot {got['lerobot']} (torch {got['torch']}, torchvision {got['torchvision']}; "
        f"venv {result['venv']}) opened `{result['dataset']}`:",
        f"{got['episodes']} episodes, {got['frames']} frames at {got['fps']} Hz, cameras "
        f"{got['camera_keys']}, tasks {got['tasks']}.",
        "",
        "Features: " + ", ".join(features) + ".",
        "",
        "| index | episode | frame | timestamp | task | state (first entries) | action "
        "(first entries) | camera (decoded by lerobot) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for s in got["samples"]:
        camera = next((v for k, v in s.items() if k.startswith("observation.images")), {})
        picture = (f"{camera.get('shape')} {camera.get('dtype')}, mean {camera.get('mean')}, "
                   f"max diff to the mp4's frame {camera.get('video_match')}")  # fmt: skip
        cells = (s["index"], s.get("episode_index"), s.get("frame_index"), s.get("timestamp"),
                 s.get("task"), s.get("observation.state", {}).get("first"),
                 action_cell(s.get("action", {})), picture)  # fmt: skip
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
