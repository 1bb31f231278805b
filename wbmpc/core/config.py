"""Loading robot model files (``models/*.toml``) with field-level errors.

A model file is TOML. Each layer reads its own table through
:class:`ModelFile`, whose typed getters raise :class:`ModelFileError` naming
the file, the dotted field and what was expected, so a bad file is refused
before anything starts.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from wbmpc.core.errors import ModelFileError
from wbmpc.core.resources import models_dir


@dataclass(frozen=True)
class ModelFile:
    """A parsed model file and typed access to its fields."""

    path: Path
    data: dict[str, Any]

    @classmethod
    def load(cls, name_or_path: str | Path = "talos") -> ModelFile:
        """Load ``models/<name>.toml`` or an explicit path."""
        path = Path(name_or_path)
        if path.suffix != ".toml":
            path = models_dir() / f"{name_or_path}.toml"
        if not path.is_file():
            known = sorted(p.stem for p in models_dir().glob("*.toml"))
            raise ModelFileError(path, "<file>", f"not found; shipped models: {known}")
        try:
            with path.open("rb") as stream:
                data = tomllib.load(stream)
        except tomllib.TOMLDecodeError as exc:
            raise ModelFileError(path, "<file>", f"not valid TOML: {exc}") from exc
        return cls(path, data)

    def table(self, name: str) -> dict[str, Any]:
        value = self.data.get(name)
        if not isinstance(value, dict):
            raise ModelFileError(self.path, name, "missing table")
        return value

    def _get(self, dotted: str) -> Any:
        node: Any = self.data
        for part in dotted.split("."):
            if not isinstance(node, dict) or part not in node:
                raise ModelFileError(self.path, dotted, "missing field")
            node = node[part]
        return node

    def number(self, dotted: str, *, positive: bool = False, minimum: float | None = None) -> float:
        """A finite float; ``positive`` requires > 0, ``minimum`` requires >= it."""
        value = self._get(dotted)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ModelFileError(self.path, dotted, f"expected a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise ModelFileError(self.path, dotted, f"expected a finite number, got {value}")
        if positive and value <= 0.0:
            raise ModelFileError(self.path, dotted, f"expected > 0, got {value}")
        if minimum is not None and value < minimum:
            raise ModelFileError(self.path, dotted, f"expected >= {minimum}, got {value}")
        return value

    def string(self, dotted: str) -> str:
        value = self._get(dotted)
        if not isinstance(value, str) or not value:
            raise ModelFileError(self.path, dotted, f"expected a non-empty string, got {value!r}")
        return value

    def numbers(self, dotted: str, length: int | None = None) -> tuple[float, ...]:
        """A list of finite numbers, of ``length`` entries when given."""
        value = self._get(dotted)
        if not isinstance(value, list) or not all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
            for v in value
        ):
            raise ModelFileError(self.path, dotted, f"expected a list of numbers, got {value!r}")
        if length is not None and len(value) != length:
            raise ModelFileError(self.path, dotted, f"expected {length} numbers, got {len(value)}")
        return tuple(float(v) for v in value)
