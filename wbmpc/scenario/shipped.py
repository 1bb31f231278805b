"""The scenarios wbmpc ships, found by name (``push_pull``) as well as by path.

Shipped scenarios are ``problems/scenarios/*.toml`` and the fault cases
``problems/faults/*.toml`` (package data in a wheel, see :mod:`wbmpc.core.resources`).
A fault case is named ``faults/<name>`` (``faults/table_jam``); a scenario's plain
name is its file's stem.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

from wbmpc.core.errors import ModelFileError
from wbmpc.core.resources import problems_dir

FAULTS_PREFIX = "faults/"


@dataclass(frozen=True)
class ShippedScenario:
    """One shipped scenario file: ``name`` as :func:`find_scenario` takes it."""

    name: str
    path: Path
    description: str


def shipped_scenarios() -> tuple[ShippedScenario, ...]:
    """Every shipped scenario, then every fault case, each sorted by name."""
    out = []
    for folder, prefix in (("scenarios", ""), ("faults", FAULTS_PREFIX)):
        for path in sorted((problems_dir() / folder).glob("*.toml")):
            out.append(ShippedScenario(prefix + path.stem, path, _description(path)))
    return tuple(out)


def find_scenario(name_or_path: str | Path) -> Path:
    """The file of a shipped scenario's name, or ``name_or_path`` itself when it is a file.

    Raises:
        ModelFileError: neither an existing file nor a shipped name (the message lists
            the shipped names).
    """
    path = Path(name_or_path)
    if path.is_file():
        return path
    name = str(name_or_path)
    stem = name.removesuffix(".toml")
    folder = "faults" if stem.startswith(FAULTS_PREFIX) else "scenarios"
    candidate = problems_dir() / folder / f"{stem.removeprefix(FAULTS_PREFIX)}.toml"
    if "/" not in stem.removeprefix(FAULTS_PREFIX) and candidate.is_file():
        return candidate
    names = ", ".join(s.name for s in shipped_scenarios())
    raise ModelFileError(
        path,
        "<file>",
        f"not found: no such file, nor a shipped scenario of that name; shipped: {names}",
    )


def _description(path: Path) -> str:
    """The file's ``description`` (its first line), "" when it has none or is unreadable."""
    try:
        with path.open("rb") as stream:
            text = tomllib.load(stream).get("description", "")
    except (OSError, tomllib.TOMLDecodeError):
        return ""
    return text.strip().splitlines()[0] if isinstance(text, str) and text.strip() else ""
