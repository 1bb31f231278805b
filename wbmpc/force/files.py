"""Force models saved per object as JSON (paper Sec. IX: "object models were
constructed during the initial interaction with a new load" and reused).

The file, SI units as in :mod:`wbmpc.force.model`::

    {"format": "wbmpc-force-model", "version": 1, "object": "table-55kg",
     "kind": "friction" | "online",
     "params": {"viscous": c, "coulomb": b, "rot_viscous": c_ω, "rot_coulomb": b_ω,
                "min_speed": ..., "min_rate": ...},      # online: the prior
     "latest": null | {"time", "velocity": [3], "force": [2], "torque", "in_contact"},
     # online only:
     "settings": {OnlineSettings fields, "screen": {SampleScreen fields}},
     "translation": {RLSChannel fields}, "rotation": {...},
     "run": {"last_time", "contact_since", "counts", "last_reason"}}

Floats are written with ``repr`` precision, so a saved model loads back equal.
A bad file raises :class:`ModelFileError` naming the dotted field.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, fields
from pathlib import Path
from typing import Any

from wbmpc.core.config import ModelFile
from wbmpc.core.errors import InvalidProblemError, ModelFileError
from wbmpc.force.fit import SampleScreen
from wbmpc.force.model import (
    ForceModel,
    FrictionForceModel,
    FrictionParams,
    WrenchSample,
)
from wbmpc.force.online import OnlineForceModel, OnlineSettings, RLSChannel

FORMAT = "wbmpc-force-model"
VERSION = 1


def model_path(directory: str | Path, object_name: str) -> Path:
    """Where the model of ``object_name`` lives in ``directory``."""
    return Path(directory) / f"{object_name}.force.json"


def _sample(sample: WrenchSample | None) -> dict[str, Any] | None:
    if sample is None:
        return None
    return {
        "time": sample.time,
        "velocity": [float(v) for v in sample.velocity],
        "force": [float(v) for v in sample.force],
        "torque": sample.torque,
        "in_contact": sample.in_contact,
    }


def save_force_model(model: ForceModel, path: str | Path, object_name: str) -> Path:
    """Write ``model`` (friction or online) for ``object_name``; returns the path."""
    doc: dict[str, Any] = {"format": FORMAT, "version": VERSION, "object": object_name}
    if isinstance(model, FrictionForceModel):
        doc.update(kind="friction", params=asdict(model.params), latest=_sample(model.latest))
    elif isinstance(model, OnlineForceModel):
        doc.update(
            kind="online",
            params=asdict(model.prior),
            latest=_sample(model.latest),
            settings=asdict(model.settings),
            translation=asdict(model.translation),
            rotation=asdict(model.rotation),
            run={
                "last_time": model.last_time,
                "contact_since": model.contact_since,
                "counts": model.counts,
                "last_reason": model.last_reason,
            },
        )
    else:
        raise InvalidProblemError("model", f"a {model.name!r} model has nothing to save")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n")
    return path


class _Reader:
    """Typed access to a parsed JSON document, errors naming the dotted field."""

    def __init__(self, path: Path, data: dict[str, Any]):
        self.file = ModelFile(path, data)
        self.path = path

    def error(self, dotted: str, reason: str) -> ModelFileError:
        return ModelFileError(self.path, dotted, reason)

    def raw(self, dotted: str) -> Any:
        return self.file._get(dotted)

    def value(self, dotted: str, kind: str) -> Any:
        """A field of ``kind``: float, int, bool, str, optional float, tuple[float, n]."""
        if kind == "float":
            return self.file.number(dotted)
        if kind.startswith("float | None"):
            return None if self.raw(dotted) is None else self.file.number(dotted)
        if kind == "str":
            value = self.raw(dotted)
            if not isinstance(value, str):
                raise self.error(dotted, f"expected a string, got {value!r}")
            return value
        if kind in ("int", "bool"):
            value = self.raw(dotted)
            if kind == "bool" and not isinstance(value, bool):
                raise self.error(dotted, f"expected true or false, got {value!r}")
            if kind == "int" and (isinstance(value, bool) or not isinstance(value, int)):
                raise self.error(dotted, f"expected an integer, got {value!r}")
            return value
        if kind.startswith("tuple[float"):
            return self.file.numbers(dotted, kind.count("float"))
        raise AssertionError(kind)

    def dataclass(self, dotted: str, cls: type, **nested: Any) -> Any:
        if not isinstance(self.raw(dotted), dict):
            raise self.error(dotted, "expected a table of fields")
        kwargs = dict(nested)
        for f in fields(cls):
            if f.name not in kwargs:
                kwargs[f.name] = self.value(f"{dotted}.{f.name}", str(f.type))
        try:
            return cls(**kwargs)
        except InvalidProblemError as exc:
            raise self.error(f"{dotted}.{exc.field}", exc.reason) from exc

    def sample(self, dotted: str) -> WrenchSample | None:
        if self.raw(dotted) is None:
            return None
        return WrenchSample(
            self.value(f"{dotted}.time", "float"),
            self.file.numbers(f"{dotted}.velocity", 3),
            self.file.numbers(f"{dotted}.force", 2),
            self.value(f"{dotted}.torque", "float"),
            self.value(f"{dotted}.in_contact", "bool"),
        )

    def channel(self, dotted: str) -> RLSChannel:
        pending = self.raw(f"{dotted}.pending")
        if not isinstance(pending, list) or not all(
            isinstance(row, list)
            and len(row) == 3
            and all(isinstance(v, int | float) and not isinstance(v, bool) for v in row)
            and all(math.isfinite(v) for v in row)
            for row in pending
        ):
            raise self.error(f"{dotted}.pending", "expected a list of [t, x, y] number triples")
        rows = tuple(tuple(float(v) for v in row) for row in pending)
        channel = self.dataclass(dotted, RLSChannel, pending=rows)
        p11, p12, p22 = channel.covariance
        if p11 <= 0.0 or p22 <= 0.0 or p11 * p22 - p12 * p12 <= 0.0:
            raise self.error(f"{dotted}.covariance", "expected a positive definite (p11, p12, p22)")
        if channel.noise_var < 0.0:
            raise self.error(f"{dotted}.noise_var", f"expected >= 0, got {channel.noise_var}")
        return channel


def load_force_model(path: str | Path, object_name: str | None = None) -> ForceModel:
    """Read a model written by :func:`save_force_model` (of ``object_name`` when given)."""
    path = Path(path)
    if not path.is_file():
        raise ModelFileError(path, "<file>", "not found")
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ModelFileError(path, "<file>", f"not valid JSON: {exc}") from exc
    if not isinstance(data, dict):
        raise ModelFileError(path, "<file>", "expected a JSON object")
    r = _Reader(path, data)
    if r.raw("format") != FORMAT:
        raise r.error("format", f"expected {FORMAT!r}, got {data.get('format')!r}")
    if r.raw("version") != VERSION:
        raise r.error("version", f"expected {VERSION}, got {data.get('version')!r}")
    name = r.value("object", "str")
    if object_name is not None and name != object_name:
        raise r.error("object", f"the model is of {name!r}, not {object_name!r}")
    kind = r.raw("kind")
    if kind not in ("friction", "online"):
        raise r.error("kind", f"expected 'friction' or 'online', got {kind!r}")
    params = r.dataclass("params", FrictionParams)
    latest = r.sample("latest")
    if kind == "friction":
        return FrictionForceModel(params, latest)
    screen = r.dataclass("settings.screen", SampleScreen)
    settings = r.dataclass("settings", OnlineSettings, screen=screen)
    counts = r.raw("run.counts")
    if not isinstance(counts, dict) or not all(
        isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in counts.values()
    ):
        raise r.error("run.counts", "expected a table of counts >= 0")
    return OnlineForceModel(
        settings,
        params,
        r.channel("translation"),
        r.channel("rotation"),
        latest,
        r.value("run.last_time", "float | None"),
        r.value("run.contact_since", "float | None"),
        dict(counts),
        r.value("run.last_reason", "str"),
    )
