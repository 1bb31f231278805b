"""Sweep files (``SWEEP.toml``): scenarios times a grid of values, expanded into runs.

    scenarios = ["push", "problems/scenarios/pull.toml"]   # shipped names or files
    duration = 3.0                                        # s of each run (optional)

    [grid]                                                # the sweep: their product
    "object.mass" = [20.0, 55.0]                          # a (dotted) scenario field
    controller = ["qp", "lq"]                             # a run setting

    [[faults]]                                            # appended to every run (optional)
    kind = "sensor_noise"
    start = 0.0
    duration = 100.0
    force_std = 2.0

A grid key is a run setting (:data:`RUN_SETTINGS`: ``controller``, ``force_model``,
``seed``, ``duration``, ``replan_budget``, ``trace_ticks``, ``table_feedback``,
``force_model_path``) or a scenario field, dotted with list indices in brackets as the
scenario file's errors name them (``object.mass``, ``robot.pose``, ``commands[0].end``).
A scenario field is applied by setting it in the parsed scenario document, and the
document is validated again by the scenario file's schema
(:class:`wbmpc.scenario.file.ScenarioFile`), so a value of the wrong type or range is
refused like a wrong value in the file itself. ``seed`` is added to the ``seed`` of
every ``sensor_noise`` fault of the run (0: the faults as written).

The whole sweep is expanded and every run validated before anything starts: errors are
:class:`~wbmpc.core.errors.ModelFileError` naming the sweep file, the dotted field
(``grid."object.mass"[1]``) and what was expected. Each run is keyed
(:func:`run_key`) by a hash of its resolved scenario document, its settings and
``wbmpc.__version__``; a sweep's runs are resumed by that key (:mod:`wbmpc.sweep.sweep`).
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import hashlib
import itertools
import json
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, model_validator

from wbmpc.core.errors import ModelFileError
from wbmpc.core.schema import Index, Name, Positive, Reason, Schema, field_error, read_toml
from wbmpc.core.schema import validate as validate_schema
from wbmpc.core.version import __version__
from wbmpc.force.registry import FORCE_MODELS
from wbmpc.loop.settings import RunSettings
from wbmpc.reliability.faults import FaultTable
from wbmpc.scenario.file import Scenario, ScenarioFile
from wbmpc.scenario.shipped import find_scenario
from wbmpc.torso_layer.solve import METHODS

#: Called in the worker when a run finishes: ``after(loop, run_dir) -> extra row fields``
#: (JSON values); files it writes into ``run_dir`` come back with the run.
AfterRun = Callable[[Any, Path], Mapping[str, Any]]


class RunTable(Schema):
    """The run settings a grid may vary (:class:`wbmpc.loop.settings.RunSettings`)."""

    controller: Literal[METHODS] | None = None
    """Torso layer."""
    force_model: Literal[FORCE_MODELS] | None = None
    seed: Index | None = None
    """Added to every ``sensor_noise`` fault's seed."""
    duration: Positive | None = None
    """s of plan time (default: the sweep's ``duration``, else the scenario's)."""
    replan_budget: Positive | None = None
    trace_ticks: Annotated[int, Field(ge=1)] | None = None
    table_feedback: bool | None = None
    force_model_path: Name | None = None
    """A saved force model (JSON) to start from."""
    command_period: Positive | None = None
    """Δt between commands and replans (s; default the scenario's, else the model's)."""
    planning_delay: Positive | None = None
    """s from asking for a plan to taking it (default Δt)."""


RUN_SETTINGS = tuple(RunTable.model_fields)
GridValues = Annotated[
    tuple[Any, ...], Field(min_length=1), Reason("expected a non-empty list of values")
]


class SweepFile(Schema):
    """A sweep file (``SWEEP.toml``; :mod:`wbmpc.sweep.spec`)."""

    scenarios: Annotated[tuple[Name, ...], Field(min_length=1)]
    """Shipped scenario names or scenario files (relative to the sweep file or the
    working directory)."""
    duration: Positive | None = None
    """s of plan time of every run (default: each scenario's)."""
    grid: dict[str, GridValues] = Field(default_factory=dict)
    """Run settings or dotted scenario fields, each a list of values: their product."""
    faults: tuple[FaultTable, ...] = ()
    """Faults appended to every run's scenario (``[[faults]]`` of a scenario file)."""

    @model_validator(mode="after")
    def _known_grid(self) -> SweepFile:
        scenario_fields = tuple(ScenarioFile.model_fields)
        for key, values in self.grid.items():
            head = _path(key)
            if head is None:
                raise field_error(f"grid.{_quote(key)}", "expected a dotted field name")
            if key in RUN_SETTINGS:
                for i, value in enumerate(values):
                    try:
                        validate_schema(RunTable, {key: value}, Path("<grid>"))
                    except ModelFileError as exc:
                        raise field_error(f"grid.{_quote(key)}[{i}]", exc.reason) from None
            elif head[0] not in scenario_fields:
                known = sorted({*RUN_SETTINGS, *scenario_fields})
                close = difflib.get_close_matches(str(head[0]), known, 1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                raise field_error(
                    f"grid.{_quote(key)}",
                    f"unknown key{hint}; expected a run setting {list(RUN_SETTINGS)} or a "
                    f"scenario field {list(scenario_fields)}",
                )
        return self


@dataclass(frozen=True, kw_only=True)
class SweepRun:
    """One run of a sweep: a resolved scenario document and the settings it runs with.

    Attributes:
        name: its directory under ``DIR/runs``.
        key: :func:`run_key` (hex); a finished run with this key is not run again.
        source: the scenario file it came from (errors name it).
        scenario: the scenario document with the grid values and faults applied.
        settings: how it runs (``progress`` off).
        seed: added to its ``sensor_noise`` faults' seeds (already in ``scenario``).
        labels: the row's own columns: ``scenario_file`` and the grid values, named as in
            the grid.
        after: :data:`AfterRun`, run in the worker when the run finishes.
    """

    name: str
    key: str
    source: str
    scenario: Mapping[str, Any]
    settings: RunSettings
    seed: int = 0
    labels: Mapping[str, Any] = field(default_factory=dict)
    after: AfterRun | None = None


@dataclass(frozen=True)
class Sweep:
    """A sweep file expanded: its runs in grid order and its grid's keys."""

    path: Path
    runs: tuple[SweepRun, ...]
    grid_keys: tuple[str, ...]


def load_sweep(path: str | Path) -> Sweep:
    """Read, validate and expand a sweep file; every run's scenario validated."""
    path = Path(path)
    data = read_toml(path, "sweep file not found")
    spec = validate_schema(SweepFile, data, path)
    keys = tuple(spec.grid)
    faults = [dict(f) for f in data.get("faults", [])]
    runs = []
    for i, entry in enumerate(spec.scenarios):
        source = _scenario_file(path, entry, i)
        base = read_toml(source, "scenario file not found")
        for point in itertools.product(*(range(len(spec.grid[k])) for k in keys)):
            index = dict(zip(keys, point, strict=True))
            values = {k: spec.grid[k][i] for k, i in index.items()}
            settings = {k: v for k, v in values.items() if k in RUN_SETTINGS}
            fields = {k: v for k, v in values.items() if k not in RUN_SETTINGS}
            if spec.duration is not None:
                settings.setdefault("duration", spec.duration)
            runs.append(_resolve(path, source, base, fields, settings, faults, index))
    return Sweep(path, tuple(runs), keys)


def make_run(
    source: str | Path,
    document: Mapping[str, Any],
    settings: RunSettings,
    *,
    seed: int = 0,
    labels: Mapping[str, Any] | None = None,
    after: AfterRun | None = None,
    name: str | None = None,
) -> SweepRun:
    """A :class:`SweepRun` of ``document`` (a scenario file's tables, validated here) as is.

    ``name``: its run directory (default ``<scenario name>-<key[:12]>``).
    """
    document = json.loads(json.dumps(document))  # a plain JSON copy
    scenario = Scenario.from_document(document, source)
    settings = dataclasses.replace(settings, progress=False)
    key = run_key(document, settings, seed, after)
    labels = {"scenario_file": str(source), **(labels or {})}
    return SweepRun(
        name=name or f"{scenario.name}-{key[:12]}",
        key=key,
        source=str(source),
        scenario=document,
        settings=settings,
        seed=seed,
        labels=labels,
        after=after,
    )


def run_key(
    document: Mapping[str, Any], settings: RunSettings, seed: int = 0, after: AfterRun | None = None
) -> str:
    """SHA-256 (hex) of the resolved scenario, the settings, the force-model file's
    content, the ``after`` hook (a function's qualified name, an object's ``repr``: give
    it one made of its fields) and ``wbmpc.__version__``; not where the planner runs
    (inline or in a process: the same run to the bit)."""
    record = dataclasses.asdict(settings)
    for same in ("progress", "planner", "planner_timeout"):  # the same run either way
        record.pop(same)
    model_file = settings.force_model_path
    digest = None
    if model_file is not None and Path(model_file).is_file():
        digest = hashlib.sha256(Path(model_file).read_bytes()).hexdigest()
    payload = {
        "version": __version__,
        "scenario": document,
        "settings": record,
        "seed": seed,
        "force_model_file": digest,
        "after": _hook_name(after),
    }
    text = json.dumps(payload, sort_keys=True, default=str, allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()


# ----------------------------------------------------------------------- internals
def _hook_name(after: AfterRun | None) -> str | None:
    if after is None:
        return None
    name = getattr(after, "__qualname__", None)
    if name is not None:
        return f"{after.__module__}.{name}"
    return f"{type(after).__module__}.{after!r}"


def _resolve(sweep: Path, source: Path, base: dict, fields: dict, settings: dict,
             faults: list[dict], index: dict[str, int]) -> SweepRun:  # fmt: skip
    """One grid point (``index``: each grid key's value index): ``base`` with ``fields``
    set, ``faults`` appended, seeds offset; the run settings ``settings``."""
    values = {**fields, **settings}
    values = {k: values[k] for k in index if k in values}
    document = copy.deepcopy(base)
    for key, value in fields.items():
        try:
            _set(document, _path(key), value)
        except (KeyError, IndexError, TypeError) as exc:
            reason = f"cannot set {key!r} in {source}: {exc}"
            raise ModelFileError(sweep, f"grid.{_quote(key)}[{index[key]}]", reason) from None
    original = len(document.get("faults", []))
    if faults:
        document["faults"] = [*document.get("faults", []), *copy.deepcopy(faults)]
    seed = settings.pop("seed", 0)
    for fault in document.get("faults", []):
        if isinstance(fault, dict) and fault.get("kind") == "sensor_noise":
            fault["seed"] = fault.get("seed", 0) + seed
    if "force_model_path" in settings:
        settings["force_model_path"] = Path(settings["force_model_path"])
    try:
        return make_run(source, document, RunSettings(**settings), seed=seed, labels=values)
    except ModelFileError as exc:
        raise _blame(sweep, source, exc, fields, original, index) from None


def _blame(sweep: Path, source: Path, exc: ModelFileError, fields: dict, original: int,
           index: dict[str, int]) -> ModelFileError:  # fmt: skip
    """The scenario's refusal of a grid point, named on the sweep's field that caused it."""
    for key in fields:
        if exc.field == key or exc.field.startswith((f"{key}.", f"{key}[")):
            reason = f"{fields[key]!r} refused by {source}: {exc.field}: {exc.reason}"
            return ModelFileError(sweep, f"grid.{_quote(key)}[{index[key]}]", reason)
    found = re.match(r"faults\[(\d+)\](.*)", exc.field)
    if found and int(found[1]) >= original:
        return ModelFileError(sweep, f"faults[{int(found[1]) - original}]{found[2]}", exc.reason)
    point = ", ".join(f"{_quote(k)}[{i}]" for k, i in index.items())
    return ModelFileError(sweep, "grid", f"({point}) refused by {source}: {exc}")


def _scenario_file(sweep: Path, entry: str, index: int) -> Path:
    beside = sweep.parent / entry
    if beside.is_file():
        return beside
    try:
        return find_scenario(entry)
    except ModelFileError as exc:
        raise ModelFileError(sweep, f"scenarios[{index}]", exc.reason) from None


_PART = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)")


def _path(key: str) -> list[str | int] | None:
    """``"commands[0].end"`` -> ``["commands", 0, "end"]``; None when malformed."""
    parts: list[str | int] = []
    for piece in key.split("."):
        found = _PART.fullmatch(piece)
        if found is None:
            return None
        parts.append(found[1])
        parts += [int(i) for i in re.findall(r"\[(\d+)\]", found[2])]
    return parts


def _set(document: dict, path: list[str | int], value: Any) -> None:
    """Set ``path`` in ``document``, making the missing tables on the way."""
    node: Any = document
    for part, after in itertools.pairwise(path):
        if isinstance(part, str) and part not in node:
            node[part] = [] if isinstance(after, int) else {}
        node = node[part]
    if isinstance(path[-1], int) and path[-1] >= len(node):
        raise IndexError(f"no entry [{path[-1]}] (the list has {len(node)})")
    node[path[-1]] = copy.deepcopy(value)


def _quote(key: str) -> str:
    return f'"{key}"' if "." in key or "[" in key else key
