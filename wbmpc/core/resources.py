"""The files wbmpc ships: robot models, scenarios, fault cases, torso problem sets.

In a wheel they are package data (``wbmpc/_models``, ``wbmpc/_problems``, read through
:mod:`importlib.resources`); in an editable install (a checkout) they are the
repository's top-level ``models/`` and ``problems/``, which is where a wheel's copies
come from (``pyproject.toml``, ``[tool.hatch.build.targets.wheel.force-include]``).
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

_CHECKOUT = Path(__file__).resolve().parents[2]  # the repository root of an editable install


def _shipped(packaged: str, checkout: str) -> Path:
    data = files("wbmpc").joinpath(packaged)
    if data.is_dir():
        return Path(str(data))
    candidate = _CHECKOUT / checkout
    if candidate.is_dir():
        return candidate
    raise FileNotFoundError(
        f"wbmpc's shipped {checkout}/ is missing: neither wbmpc/{packaged} (a wheel) nor "
        f"{candidate} (a checkout) exists; reinstall wbmpc"
    )


def models_dir() -> Path:
    """Directory of the shipped model files (``talos.toml``, ``table.toml``, ...)."""
    return _shipped("_models", "models")


def problems_dir() -> Path:
    """Directory of the shipped problems: ``scenarios/``, ``faults/``, ``torso/``."""
    return _shipped("_problems", "problems")
