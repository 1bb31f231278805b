"""One schema layer for every input file: strict pydantic models, errors as :class:`ModelFileError`.

Every file wbmpc reads (scenarios with their faults, expectations and operator tasks,
``models/*.toml``, joystick mappings, force-model JSON, command recordings, torso case
files) is described by a pydantic v2 model derived from :class:`Schema`, and read by
:func:`validate` into the frozen dataclasses of the layer that uses it. The models are
strict: an unknown key is refused (``extra="forbid"``), and no value is coerced: an int
where a float is expected is fine, a float or a bool where an int is expected is not, a
bool is never a number, a string never a number, NaN and infinities are refused
(``allow_inf_nan=False``). A TOML or JSON document is validated in pydantic's JSON mode
(as its JSON text), so a TOML array fills a tuple field and a string an enum field, as
their JSON counterparts do, while every scalar keeps its own type.

Why pydantic v2 and not msgspec: msgspec decodes faster, but its validators are limited
to ``__post_init__`` and its errors carry a ``$.path`` string only; pydantic gives the
structured error location (``loc``) of each error, field and model validators for the
cross-field checks, discriminated unions (``kind = "..."`` tables) and a JSON Schema for
editors (``wbmpc schema scenario``). The files are small; validation costs milliseconds.

Errors keep the form of :class:`ModelFileError`: the file, the dotted field
(``commands[2].axes``, list indices in brackets) and what was expected
(``expected 3 finite numbers, got [1.0, 0.0]``). :func:`validate` reports one error:
the first unknown key if there is one (a misspelt key also makes its real name go
missing; the unknown key is the one to fix), else pydantic's first error. A field's
annotation may carry a :class:`Reason`: any type or shape error within that field is
then reported on the field as a whole with that text. Validators report an error on
a field below the model they check with :func:`field_error`.
"""

from __future__ import annotations

import difflib
import json
import tomllib
import types
import typing
from dataclasses import dataclass
from enum import Enum
from functools import cache
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, RootModel, TypeAdapter, ValidationError
from pydantic_core import PydanticCustomError

from wbmpc.core.errors import InvalidProblemError, ModelFileError

_CUSTOM = "wbmpc"  # the error type of field_error()


class Schema(BaseModel):
    """Base of every file schema: strict, unknown keys refused, frozen, finite floats."""

    model_config = ConfigDict(
        strict=True,
        extra="forbid",
        frozen=True,
        allow_inf_nan=False,
        use_attribute_docstrings=True,
        defer_build=True,  # validators built on first use: importing wbmpc stays cheap
    )


@dataclass(frozen=True)
class Reason:
    """Annotation metadata: report any type or shape error within the field as ``text``."""

    text: str


def field_error(field: str, reason: str) -> PydanticCustomError:
    """An error on ``field`` (dotted, relative to the model whose validator raises it)."""
    return PydanticCustomError(_CUSTOM, "{reason}", {"field": field, "reason": reason})


# ------------------------------------------------------------------- field types
Positive = Annotated[float, Field(gt=0.0)]
NonNegative = Annotated[float, Field(ge=0.0)]
Name = Annotated[str, Field(min_length=1)]
Index = Annotated[int, Field(ge=0)]


def vector(size: int, *, positive: bool = False) -> Any:
    """A tuple of ``size`` finite floats (> 0 each when ``positive``), a TOML/JSON array."""
    item = Positive if positive else float
    sign = " > 0" if positive else ""
    return Annotated[tuple[(item,) * size], Reason(f"expected {size} finite numbers{sign}")]


Vec2 = vector(2)
Vec3 = vector(3)
Numbers = Annotated[tuple[float, ...], Reason("expected a list of finite numbers")]


# ------------------------------------------------------------------- limits
# Numbers a file may hold: beyond these a run would go on for ever (a duration of 1e9 s)
# or its arithmetic overflow (a pose at 1e300 m); each is refused with its field named.
MAX_DURATION = 3600.0  # s: a scenario's duration and any time in a file (an hour)
MAX_DISTANCE = 1000.0  # m: |x|, |y| of a pose
MAX_ANGLE = 100.0  # rad: |yaw| of a pose (it is wrapped where used)
MAX_ENTRIES = 100_000  # entries of one list in a file (commands, tasks)
MAX_SEED = 2**32 - 1


def bounded(low: float, high: float, *, open_low: bool = False) -> Any:
    """A finite number in [low, high] (``(low, high]`` with ``open_low``)."""
    return Annotated[float, Field(gt=low, le=high) if open_low else Field(ge=low, le=high)]


#: A time in a file (s): from 0 to MAX_DURATION.
Seconds = bounded(0.0, MAX_DURATION)
#: A duration (s): over 0, at most MAX_DURATION.
Duration = bounded(0.0, MAX_DURATION, open_low=True)
_Coordinate = Annotated[float, Field(ge=-MAX_DISTANCE, le=MAX_DISTANCE)]
_Angle = Annotated[float, Field(ge=-MAX_ANGLE, le=MAX_ANGLE)]
#: A planar pose [x, y, yaw] (m, m, rad) within MAX_DISTANCE and MAX_ANGLE.
Pose = Annotated[
    tuple[_Coordinate, _Coordinate, _Angle],
    Reason(
        f"expected 3 finite numbers [x, y, yaw], |x| and |y| <= {MAX_DISTANCE:g} m, "
        f"|yaw| <= {MAX_ANGLE:g} rad"
    ),
]


def entries(item: Any, most: int = MAX_ENTRIES) -> Any:
    """A list of at most ``most`` ``item`` entries."""
    return Annotated[tuple[item, ...], Field(max_length=most)]


# ----------------------------------------------------------------------- reading
def read_toml(path: Path, missing: str = "file not found") -> dict[str, Any]:
    """The parsed TOML document at ``path``; ``ModelFileError`` on ``<file>`` otherwise."""
    if not path.is_file():
        raise ModelFileError(path, "<file>", missing)
    try:
        with path.open("rb") as stream:
            return tomllib.load(stream)
    except tomllib.TOMLDecodeError as exc:
        raise ModelFileError(path, "<file>", f"not valid TOML: {exc}") from exc


def read_json(path: Path, missing: str = "not found") -> Any:
    """The parsed JSON document at ``path``; ``ModelFileError`` on ``<file>`` otherwise."""
    if not path.is_file():
        raise ModelFileError(path, "<file>", missing)
    try:
        return json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ModelFileError(path, "<file>", f"not valid JSON: {exc}") from exc


@cache
def _adapter(schema: Any) -> TypeAdapter:
    return TypeAdapter(schema)


def validate(schema: type[BaseModel], data: Any, path: Path, prefix: str = "") -> Any:
    """``data`` (a parsed TOML or JSON document) validated by ``schema``.

    ``prefix`` starts every field name (``"line 3"`` for a line of a recording).
    Raises :class:`ModelFileError` naming ``path``, the field and what was expected.
    """
    text = json.dumps(data, allow_nan=True, default=str)  # TOML dates become strings
    try:
        value = _adapter(schema).validate_json(text, strict=True)
    except ValidationError as exc:
        field, reason = _reported(schema, exc, data)
        raise ModelFileError(path, _join(prefix, field) or "<file>", reason) from None
    return value.root if isinstance(value, RootModel) else value


def json_schema(schema: type[BaseModel]) -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of the files ``schema`` validates."""
    return {"$schema": "https://json-schema.org/draft/2020-12/schema"} | schema.model_json_schema()


# ----------------------------------------------------------- errors -> dotted fields
@dataclass
class _Where:
    parts: list[str | int]  # data path (keys, indices)
    annotation: Any  # the type at the end of the path (None when unknown)
    reason: Reason | None = None  # the outermost Reason on the path
    reason_depth: int = 0  # len(parts) where it applies
    known: tuple[str, ...] = ()  # fields of the model holding an unknown key


def _reported(schema: Any, exc: ValidationError, data: Any) -> tuple[str, str]:
    """(dotted field, reason) of the error :func:`validate` reports for ``exc``."""
    errors = exc.errors()
    first = next((e for e in errors if e["type"] == "extra_forbidden"), errors[0])
    return _describe(schema, first, data)


def _describe(schema: Any, error: Any, data: Any) -> tuple[str, str]:
    kind, ctx = error["type"], error.get("ctx") or {}
    where = _locate(schema, error["loc"])
    field = _dotted(where.parts)
    if kind == _CUSTOM:
        return _join(field, ctx["field"]), ctx["reason"]
    if kind == "value_error" and isinstance(ctx.get("error"), InvalidProblemError):
        return field, ctx["error"].reason
    if kind in ("union_tag_invalid", "union_tag_not_found"):
        tag = _join(field, str(ctx.get("discriminator", "kind")).strip("'"))
        if kind == "union_tag_not_found":
            return tag, "missing field"
        return tag, f"expected one of [{ctx['expected_tags']}], got {ctx['tag']!r}"
    if kind == "missing" and (where.reason is None or len(where.parts) <= where.reason_depth):
        inner = _strip(where.annotation)[0]
        table = isinstance(inner, type) and issubclass(inner, BaseModel)
        return field, "missing table" if table else "missing field"
    if kind == "extra_forbidden":
        known = sorted(where.known)
        close = difflib.get_close_matches(str(where.parts[-1]), known, 1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        return field, f"unknown field{hint}; known {known}"
    if where.reason is not None:
        parts = where.parts[: where.reason_depth]
        return _dotted(parts), f"{where.reason.text}, got {_value_at(data, parts)!r}"
    return field, _default_reason(kind, ctx, error["input"], where.annotation, error["msg"])


def _default_reason(kind: str, ctx: dict, value: Any, annotation: Any, msg: str) -> str:
    got = f"got {value!r}"
    if kind in ("float_type", "float_parsing", "finite_number"):
        return f"expected a finite number, {got}"
    if kind in ("int_type", "int_parsing", "int_from_float"):
        return f"expected an integer, {got}"
    if kind in ("bool_type", "bool_parsing"):
        return f"expected a bool (true or false), {got}"
    if kind == "string_type":
        return f"expected a string, {got}"
    if kind == "string_too_short":
        return f"expected a non-empty string, {got}"
    bounds = {"greater_than": ("gt", ">"), "greater_than_equal": ("ge", ">="),
              "less_than": ("lt", "<"), "less_than_equal": ("le", "<=")}  # fmt: skip
    if kind in bounds:
        key, sign = bounds[kind]
        return f"expected {sign} {ctx[key]:g}, {got}"
    if kind in ("literal_error", "enum"):
        return f"expected one of {_choices(annotation)}, {got}"
    if kind in ("model_type", "model_attributes_type", "dict_type", "dataclass_type"):
        return f"expected a table, {got}"
    if kind in ("list_type", "tuple_type"):
        return f"expected a list, {got}"
    if kind == "too_short":
        return f"expected at least {ctx['min_length']} entries, {got}"
    if kind == "too_long":  # the list itself may be long: its length, not its text
        return f"expected at most {ctx['max_length']} entries, got {ctx.get('actual_length')}"
    return f"{msg[:1].lower()}{msg[1:]}, {got}"


def _choices(annotation: Any) -> list[Any]:
    inner = _strip(annotation)[0]
    if isinstance(inner, type) and issubclass(inner, Enum):
        return [m.value for m in inner]
    if typing.get_origin(inner) is Literal:
        return list(typing.get_args(inner))
    return []


def _strip(annotation: Any) -> tuple[Any, list[Any]]:
    """``annotation`` without ``Annotated[...]`` layers, and their metadata."""
    metadata: list[Any] = []
    while typing.get_origin(annotation) is Annotated:
        args = typing.get_args(annotation)
        annotation, metadata = args[0], metadata + list(args[1:])
    return annotation, metadata


def _union_members(annotation: Any) -> list[Any] | None:
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        return [a for a in typing.get_args(annotation) if a is not type(None)]
    return None


def _tag_of(member: Any) -> tuple[Any, ...]:
    """The values of a union member's ``Literal`` fields (its discriminator tags)."""
    member = _strip(member)[0]
    if not (isinstance(member, type) and issubclass(member, BaseModel)):
        return ()
    tags: tuple[Any, ...] = ()
    for f in member.model_fields.values():
        if typing.get_origin(f.annotation) is Literal:
            tags += typing.get_args(f.annotation)
    return tags


def _locate(schema: Any, loc: tuple[Any, ...]) -> _Where:
    """Follow pydantic's error ``loc`` through the annotations (dropping union tags)."""
    where = _Where([], schema)
    annotation, i = schema, 0
    while annotation is not None:
        annotation, metadata = _strip(annotation)
        reason = next((m for m in metadata if isinstance(m, Reason)), None)
        if where.reason is None and reason is not None:
            where.reason, where.reason_depth = reason, len(where.parts)
        where.annotation = annotation
        members = _union_members(annotation)
        if members is not None:
            if len(members) == 1:
                annotation = members[0]
                continue
            if i < len(loc):
                tagged = [m for m in members if loc[i] in _tag_of(m)]
                if tagged:
                    annotation, i = tagged[0], i + 1
                    continue
            break
        if isinstance(annotation, type) and issubclass(annotation, RootModel):
            annotation = annotation.model_fields["root"].annotation
            continue
        if i >= len(loc):
            break
        key, i = loc[i], i + 1
        where.parts.append(key)
        annotation = _child(annotation, key, where)
    return where


def _child(annotation: Any, key: Any, where: _Where) -> Any:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        f = annotation.model_fields.get(key)
        if f is None:
            where.known = tuple(annotation.model_fields)
            return None
        return Annotated[(f.annotation, *f.metadata)] if f.metadata else f.annotation
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin is dict and len(args) == 2:
        return args[1]
    if origin in (list, tuple) and args and isinstance(key, int):
        if origin is list or args[-1] is Ellipsis:
            return args[0]
        return args[key] if key < len(args) else None
    return None


def _dotted(parts: list[str | int]) -> str:
    text = ""
    for p in parts:
        text += f"[{p}]" if isinstance(p, int) else (f".{p}" if text else str(p))
    return text


def _join(prefix: str, field: str) -> str:
    if not prefix or not field:
        return prefix or field
    return prefix + field if field.startswith("[") else f"{prefix}.{field}"


def _value_at(data: Any, parts: list[str | int]) -> Any:
    for p in parts:
        try:
            data = data[p]
        except (KeyError, IndexError, TypeError):
            return None
    return data
