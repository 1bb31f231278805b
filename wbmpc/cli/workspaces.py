"""``wbmpc workspaces MODEL``: sample a robot's reach for P and W_T (paper Sec. VI-A).

Prints the footstep region P (:mod:`wbmpc.wholebody.footstep_reach`) and the torso
workspace W_T (:mod:`wbmpc.wholebody.torso_reach`) of a robot model file, as the
``polygon = [...]`` lines of its ``[footstep_region]`` and ``[torso_workspace]``;
``--write`` puts them into the model file (the rest of the file, comments included,
untouched), ``--json FILE`` also writes the reach grids. Minutes on one core.
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "workspaces",
        help="sample a robot's reach: footstep region P and torso workspace W_T",
        description=__doc__.splitlines()[0] + " See docs/robots.md.",
    )
    p.add_argument("model", help="robot model: a name in models/ (talos, g1) or a .toml file")
    p.add_argument("--json", metavar="FILE", help="also write the numbers and reach grids")
    p.add_argument("--write", action="store_true", help="write the polygons into the model file")
    p.add_argument("--skip-region", action="store_true", help="W_T only")
    p.add_argument("--skip-torso", action="store_true", help="P only")
    p.set_defaults(func=main)


def polygon_line(flat) -> str:
    return "polygon = [" + ", ".join(f"{round(v, 3) + 0.0:.3f}" for v in flat) + "]"  # no -0.000


def replace_in_section(text: str, section: str, line: str, *, insert: bool = False) -> str:
    """``text`` with the one-line ``key = [...]`` of TOML table ``[section]`` set to
    ``line`` (the key is ``line``'s); with ``insert``, a table without that key gets the
    line after its last ``key = value`` line."""
    key = line.split("=", 1)[0].strip()
    start = re.search(rf"^\[{re.escape(section)}\]\s*$", text, flags=re.M)
    if start is None:
        raise ValueError(f"no [{section}] table")
    end = re.search(r"^\[", text[start.end() :], flags=re.M)
    stop = start.end() + (end.start() if end else len(text) - start.end())
    pattern = rf"^{re.escape(key)} = \[.*\](?=[ \t]*(#[^\n]*)?$)"  # a comment kept
    body, count = re.subn(pattern, lambda _: line, text[start.end() : stop], flags=re.M)
    if count == 0 and insert:
        last = list(re.finditer(r"^\w+ = .*$", body, flags=re.M))[-1]
        body, count = body[: last.end()] + "\n" + line + body[last.end() :], 1
    if count != 1:
        raise ValueError(f"[{section}] has {count} {key} lines, not one")
    return text[: start.end()] + body + text[stop:]


def main(args: argparse.Namespace) -> int:
    import numpy as np

    from wbmpc.core.model import model_file_path
    from wbmpc.core.robot import load_robot
    from wbmpc.wholebody.footstep_reach import sample_footstep_region
    from wbmpc.wholebody.torso_reach import WorkspaceSampler

    path = model_file_path(args.model)
    robot = load_robot(str(path))
    out: dict = {"model": str(path)}
    lines = {}
    if not args.skip_region:
        p = sample_footstep_region(robot)
        print(
            f"# P, IK-reachable for every sampled yaw in +-{p.yaw}: x [{p.legs_x[0]:.3f}, "
            f"{p.legs_x[1]:.3f}]  |y| [{p.legs_y[0]:.3f}, {p.legs_y[1]:.3f}]  (reachable "
            f"fraction {p.fraction:.2f})"
        )
        print(f"# P after caps and collision: x [{p.x[0]:.3f}, {p.x[1]:.3f}] "
              f"|y| [{p.y[0]:.4f}, {p.y[1]:.4f}]")  # fmt: skip
        print("[footstep_region]")
        print(polygon_line(p.polygon()))
        lines["footstep_region"] = [polygon_line(p.polygon())]
        if p.yaw_planes:
            print(p.yaw_halfplanes_line())
            lines["footstep_region"].append(p.yaw_halfplanes_line())
        out["footstep_region"] = {"legs_reach": {"x": p.legs_x, "y": p.legs_y}, "x": p.x,
                                  "y": p.y, "yaw": p.yaw, "polygon": p.polygon(),
                                  "yaw_halfplanes": p.yaw_planes}  # fmt: skip
    if not args.skip_torso:
        t = WorkspaceSampler(robot).sample()
        np.set_printoptions(precision=4, suppress=True)
        print(f"# W_T: nominal CoM {t.com_nominal}, chest {t.chest_nominal}")
        print(f"# W_T reached cells {int(t.reached.sum())} of {t.reached.size}")
        for name, (dx, dy) in {"+x": (1, 0), "-x": (-1, 0), "+y": (0, 1), "-y": (0, -1)}.items():
            print(f"#   reach along {name}: {t.reach_along(dx, dy):.2f} m")
        flat = [float(v) for v in t.polygon.ravel()]
        print("[torso_workspace]")
        print(polygon_line(flat))
        lines["torso_workspace"] = [polygon_line(flat)]
        out["torso_workspace"] = {
            "polygon": t.polygon.round(4).tolist(),
            "offsets": t.offsets.tolist(),
            "reached": t.reached.astype(int).tolist(),
            "chest": {f"{t.offsets[i]:.2f},{t.offsets[j]:.2f}": v.round(4).tolist()
                      for (i, j), v in t.chest.items()},
        }  # fmt: skip
    if args.json:
        Path(args.json).write_text(json.dumps(out))
    if args.write:
        text = path.read_text()
        for section, section_lines in lines.items():
            for line in section_lines:
                text = replace_in_section(text, section, line, insert=True)
        path.write_text(text)
        written = [f"[{s}] {line.split(' =')[0]}" for s, ls in lines.items() for line in ls]
        print(f"wrote {', '.join(written)} into {path}")
    return 0
