"""Where ``MjData`` keeps this step's contacts, for a compiled reader: :func:`contact_layout`.

MuJoCo allocates ``d->contact`` and the constraint arrays (``d->efc_force``) in its arena
on every step: their addresses move with the number of contacts and constraints, so a
compiled tick cannot be handed them once. The Python bindings give fresh views each time
(~1-2 us apiece, with numba's dispatch of each array on top). A compiled tick reads
instead, at the address of the ``mjData`` struct, the counts ``ncon`` and ``nefc`` and
the two pointers, at byte offsets computed here from MuJoCo's own declaration of the
struct (``mujoco.introspect``, C layout: each field at the next multiple of its
alignment) starting from a field whose offset the bindings show (``solver_fwdinv``, a
view into the struct), and the fields of ``mjContact`` at the offsets and stride of the
bindings' views. Every offset is checked against the bindings' values on the data it
is computed for; :func:`contact_layout` returns None when one disagrees (another MuJoCo
build), and the caller reads the bindings' views instead.
"""

from __future__ import annotations

import ctypes
import glob
import os
from dataclasses import dataclass

import mujoco
from mujoco.introspect import structs

_SIZES = {"int": 4, "mjtBool": 1, "mjtByte": 1, "mjtNum": 8, "uint64_t": 8, "size_t": 8,
          "uintptr_t": 8, "float": 4, "double": 8}  # fmt: skip
START = "solver_fwdinv"  # the field the offsets are counted from (a view into mjData)


@dataclass(frozen=True)
class ContactLayout:
    """Byte offsets: of ``ncon``, ``nefc`` (int) and the ``contact``, ``efc_force``
    pointers in ``mjData``; of ``pos`` (3 mjtNum), ``geom`` (2 int) and ``efc_address``
    (int) in one ``mjContact`` of ``stride`` bytes."""

    ncon: int
    nefc: int
    contact: int
    efc_force: int
    stride: int
    pos: int
    geom: int
    efc_address: int


def _size_align(field_type) -> tuple[int, int] | None:
    """(size, alignment) in bytes of an introspected type; None when unknown."""
    kind = type(field_type).__name__
    if kind == "PointerType":
        return 8, 8
    if kind == "ArrayType":
        inner = _size_align(field_type.inner_type)
        if inner is None:
            return None
        count = 1
        for extent in field_type.extents:
            if not isinstance(extent, int):
                return None
            count *= extent
        return inner[0] * count, inner[1]
    if kind == "ValueType":
        if field_type.name in _SIZES:
            size = _SIZES[field_type.name]
            return size, size
        decl = structs.STRUCTS.get(field_type.name)
        return None if decl is None else _struct_size_align(decl)
    return None


def _struct_size_align(decl) -> tuple[int, int] | None:
    offset, align = 0, 1
    for field in decl.fields:
        sa = _size_align(getattr(field, "type", None))
        if sa is None:
            return None
        offset = -(-offset // sa[1]) * sa[1] + sa[0]
        align = max(align, sa[1])
    return -(-offset // align) * align, align


def _offsets(start_offset: int, names: tuple[str, ...]) -> dict[str, int] | None:
    """The byte offsets in ``mjData`` of ``names``, laid out from :data:`START`."""
    decl = structs.STRUCTS.get("mjData")
    if decl is None:
        return None
    fields = [f for f in decl.fields if hasattr(f, "name")]
    at = [f.name for f in fields].index(START) if START in [f.name for f in fields] else -1
    if at < 0:
        return None
    found, offset = {}, start_offset
    for field in fields[at:]:
        sa = _size_align(field.type)
        if sa is None:
            return None
        offset = -(-offset // sa[1]) * sa[1]
        if field.name in names:
            found[field.name] = offset
        if len(found) == len(names):
            return found
        offset += sa[0]
    return None


def _address(array) -> int:
    return int(array.ctypes.data)


def data_address(data: mujoco.MjData) -> int:
    """The address of ``data``'s ``mjData`` struct (the bindings' ``_address``)."""
    return int(data._address)


def model_address(model: mujoco.MjModel) -> int:
    """The address of ``model``'s ``mjModel`` struct (the bindings' ``_address``)."""
    return int(model._address)


def contact_layout(data: mujoco.MjData) -> ContactLayout | None:
    """The offsets of :class:`ContactLayout` for ``data``'s MuJoCo build, checked on
    ``data``, which must hold contacts and constraints (the pointers and the stride are
    checked on them); None when they cannot be computed or a check fails."""
    try:
        base = data_address(data)
        names = ("ncon", "nefc", "qpos", "contact", "efc_force")
        found = _offsets(_address(data.solver_fwdinv) - base, names)
        if found is None:
            return None

        def integer(offset: int) -> int:
            return ctypes.c_int.from_address(base + offset).value

        def pointer(offset: int) -> int:
            return ctypes.c_uint64.from_address(base + offset).value

        checks = [integer(found["ncon"]) == data.ncon, integer(found["nefc"]) == data.nefc,
                  pointer(found["qpos"]) == _address(data.qpos)]  # fmt: skip
        contact = data.contact
        if not (data.ncon and data.nefc):  # nothing to check the pointers and stride on
            return None
        checks.append(pointer(found["contact"]) == _address(contact.dist))
        checks.append(pointer(found["efc_force"]) == _address(data.efc_force))
        dist = _address(contact.dist)
        layout = ContactLayout(
            ncon=found["ncon"], nefc=found["nefc"], contact=found["contact"],
            efc_force=found["efc_force"], stride=int(contact.pos.strides[0]),
            pos=_address(contact.pos) - dist, geom=_address(contact.geom) - dist,
            efc_address=_address(contact.efc_address) - dist,
        )  # fmt: skip
        checks += [contact.geom.dtype.itemsize == 4, contact.efc_address.dtype.itemsize == 4,
                   layout.stride % 8 == 0, layout.pos % 8 == 0, layout.geom % 4 == 0,
                   layout.efc_address % 4 == 0]  # fmt: skip
    except (AttributeError, ValueError, TypeError, KeyError):  # the bindings changed
        return None
    return layout if all(checks) else None


def mujoco_functions() -> tuple[int, int] | None:
    """The addresses of ``mj_step`` and ``mj_subtreeVel`` in the MuJoCo library the
    bindings load (the one ``libmujoco*`` beside the ``mujoco`` package, opened again:
    the same mapping, so the same code and globals), for a compiled caller; None when
    it cannot be found. Called so, an error MuJoCo raises (``mju_error``) is not turned
    into a Python exception as the bindings' wrappers do."""
    try:
        found = sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco*")))
        if len(found) != 1:
            return None
        library = ctypes.CDLL(found[0])
        step = ctypes.cast(library.mj_step, ctypes.c_void_p).value
        subtree = ctypes.cast(library.mj_subtreeVel, ctypes.c_void_p).value
    except (OSError, AttributeError):
        return None
    return (int(step), int(subtree)) if step and subtree else None


def mujoco_function(name: str) -> int | None:
    """The address of MuJoCo's C function ``name`` (``mj_mulM``, ``mj_jacSite``) in the
    library the bindings load (as :func:`mujoco_functions`); None when not found."""
    try:
        found = sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco*")))
        if len(found) != 1:
            return None
        address = ctypes.cast(getattr(ctypes.CDLL(found[0]), name), ctypes.c_void_p).value
    except (OSError, AttributeError):
        return None
    return int(address) if address else None
