"""Force models saved per object as JSON (paper Sec. IX: "object models were
constructed during the initial interaction with a new load" and reused).

The file, SI units as in :mod:`wbmpc.force.model`::

    {"format": "wbmpc-force-model", "version": 1, "object": "table-55kg",
     "kind": "friction" | "online",
     "params": {"viscous": c, "coulomb": b, "rot_viscous": c_ω, "rot_coulomb": b_ω,
                "min_speed": ..., "min_rate": ...},      # online: the prior
     "latest": null | {"time", "velocity": [3], "force": [2], "torque", "in_contact"},
     # friction only: the push filtered over HOLD_FILTER (absent from older files)
     "push_hold": null | [2],
     # online only:
     "settings": {OnlineSettings fields, "screen": {SampleScreen fields}},
     "translation": {RLSChannel fields}, "rotation": {...},
     "run": {"last_time", "contact_since", "counts", "last_reason"}}

Floats are written with ``repr`` precision, so a saved model loads back equal.
A bad file is refused by its schema (:class:`ForceModelFile`) or by the dataclass it
fills, with :class:`ModelFileError` naming the dotted field.
"""

from __future__ import annotations

import json
from dataclasses import asdict, fields
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import ConfigDict, Field, RootModel, model_validator

from wbmpc.core.errors import InvalidProblemError, ModelFileError
from wbmpc.core.schema import (
    Index,
    NonNegative,
    Reason,
    Schema,
    Vec2,
    Vec3,
    field_error,
    read_json,
    validate,
)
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
        hold = None if model.push_hold is None else list(model.push_hold)
        doc.update(kind="friction", params=asdict(model.params), latest=_sample(model.latest),
                   push_hold=hold)  # fmt: skip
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
                "track_force": model.track_force,
                "track_speed": model.track_speed,
                "stall_time": model.stall_time,
                "stall_since": model.stall_since,
                "stall_push": model.stall_push,
                "push_mean": list(model.push_mean),
                "push_slow": list(model.push_slow),
                "push_hold": list(model.push_hold),
                "probing": model.probing,
                "probe_from": model.probe_from,
                "moving_since": model.moving_since,
                "moved_at": model.moved_at,
                "moved_along": list(model.moved_along),
            },
        )
    else:
        raise InvalidProblemError("model", f"a {model.name!r} model has nothing to save")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n")
    return path


# ------------------------------------------------------------------------ schema
# The tables mirror the dataclasses field for field (tests/test_force_model.py checks it);
# the dataclasses check the values, and their errors are reported on the field.
class ParamsTable(Schema):
    """:class:`FrictionParams`: c (N s/m), b (N), c_ω, b_ω, still thresholds."""

    viscous: float
    coulomb: float
    rot_viscous: float
    rot_coulomb: float
    min_speed: float
    min_rate: float


class SampleTable(Schema):
    """:class:`WrenchSample`: time (s), object twist (3), force (2, N), torque (N m)."""

    time: float
    velocity: Vec3
    force: Vec2
    torque: float
    in_contact: bool


class ScreenTable(Schema):
    """:class:`SampleScreen`."""

    max_force: float
    max_torque: float
    settle_time: float
    min_speed: float
    min_rate: float


class SettingsTable(Schema):
    """:class:`OnlineSettings`."""

    forgetting_time: float
    initial_covariance: float
    max_trace: float
    gate: float
    force_noise_floor: float
    torque_noise_floor: float
    persist_time: float
    min_samples: int
    min_span: float
    max_pending: int
    stall_margin: float = 10.0  # absent from files written before the stall floor
    stall_speed: float = 0.02
    stall_delay: float = 0.05
    start_delay: float = 0.3
    stall_ramp: float = 1000.0
    track_time: float = 0.3
    max_force: float = 120.0
    screen: ScreenTable


class ChannelTable(Schema):
    """:class:`RLSChannel`: θ, P as (p11, p12, p22) positive definite, σ² >= 0, ..."""

    theta: Vec2
    covariance: Vec3
    noise_var: NonNegative
    accepted: int
    identified: bool
    first_time: float | None
    last_time: float | None
    outlier_since: float | None
    pending: Annotated[
        tuple[tuple[float, float, float], ...],
        Reason("expected a list of [t, x, y] number triples"),
    ]
    resets: int

    @model_validator(mode="after")
    def _positive_definite(self) -> ChannelTable:
        p11, p12, p22 = self.covariance
        if p11 <= 0.0 or p22 <= 0.0 or p11 * p22 - p12 * p12 <= 0.0:
            raise field_error("covariance", "expected a positive definite (p11, p12, p22)")
        return self


class RunTable(Schema):
    """The online model's run state."""

    last_time: float | None
    contact_since: float | None
    counts: Annotated[dict[str, Index], Reason("expected a table of counts >= 0")]
    last_reason: str
    track_force: float | None = None  # the tracked push (absent from older files)
    track_speed: float = 0.0
    stall_time: float | None = None
    stall_since: float | None = None
    stall_push: float = 0.0
    push_mean: tuple[float, float] = (0.0, 0.0)
    push_slow: tuple[float, float] = (0.0, 0.0)
    push_hold: tuple[float, float] = (0.0, 0.0)
    probing: bool = False
    probe_from: float = 0.0
    moving_since: float | None = None
    moved_at: float | None = None
    moved_along: tuple[float, float] = (0.0, 0.0)


class _Document(Schema):
    format: Literal[FORMAT]
    version: Literal[VERSION]
    object: str
    params: ParamsTable
    latest: SampleTable | None


class FrictionDocument(_Document):
    """A fitted friction model (``kind = "friction"``)."""

    kind: Literal["friction"]
    push_hold: tuple[float, float] | None = None


class OnlineDocument(_Document):
    """An online (RLS) model with its prior and state (``kind = "online"``)."""

    kind: Literal["online"]
    settings: SettingsTable
    translation: ChannelTable
    rotation: ChannelTable
    run: RunTable


class ForceModelFile(
    RootModel[Annotated[FrictionDocument | OnlineDocument, Field(discriminator="kind")]]
):
    """A force-model file, by its ``kind``."""

    model_config = ConfigDict(strict=True, frozen=True)


def load_force_model(path: str | Path, object_name: str | None = None) -> ForceModel:
    """Read a model written by :func:`save_force_model` (of ``object_name`` when given)."""
    path = Path(path)
    doc = validate(ForceModelFile, read_json(path), path)
    if object_name is not None and doc.object != object_name:
        raise ModelFileError(path, "object", f"the model is of {doc.object!r}, not {object_name!r}")

    def build(cls: type, table: Schema, field: str, **nested: Any) -> Any:
        values = {f.name: getattr(table, f.name) for f in fields(cls) if f.name not in nested}
        try:
            return cls(**values, **nested)
        except InvalidProblemError as exc:
            raise ModelFileError(path, f"{field}.{exc.field}", exc.reason) from exc

    params = build(FrictionParams, doc.params, "params")
    latest = None if doc.latest is None else build(WrenchSample, doc.latest, "latest")
    if isinstance(doc, FrictionDocument):
        hold = None if doc.push_hold is None else tuple(doc.push_hold)
        return FrictionForceModel(params, latest, hold)
    screen = build(SampleScreen, doc.settings.screen, "settings.screen")
    settings = build(OnlineSettings, doc.settings, "settings", screen=screen)
    run = doc.run
    return OnlineForceModel(
        settings=settings,
        prior=params,
        translation=build(RLSChannel, doc.translation, "translation"),
        rotation=build(RLSChannel, doc.rotation, "rotation"),
        latest=latest,
        last_time=run.last_time,
        contact_since=run.contact_since,
        counts=dict(run.counts),
        last_reason=run.last_reason,
        track_force=run.track_force,
        track_speed=run.track_speed,
        stall_time=run.stall_time,
        stall_since=run.stall_since,
        stall_push=run.stall_push,
        push_mean=tuple(run.push_mean),
        push_slow=tuple(run.push_slow),
        push_hold=tuple(run.push_hold),
        probing=run.probing,
        probe_from=run.probe_from,
        moving_since=run.moving_since,
        moved_at=run.moved_at,
        moved_along=tuple(run.moved_along),
    )
