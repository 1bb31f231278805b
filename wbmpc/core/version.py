"""The installed package's version (``pyproject.toml``), as ``wbmpc --version`` prints it."""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("wbmpc")
except PackageNotFoundError:  # a checkout on sys.path, not installed
    __version__ = "0+unknown"
