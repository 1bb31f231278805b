"""Raw memory and MuJoCo's C functions from compiled code (numba): what lets the control
tick (:mod:`wbmpc.sim.tick_kernel`) read MuJoCo's arrays and structs through their
addresses (:mod:`wbmpc.sim.arena`) and call ``mj_step`` without the Python bindings.

:func:`pointer` turns an int64 address into a ``void *`` for ``numba.carray``,
:func:`word` reads one value there, :func:`call_mujoco` calls a
``void f(const mjModel*, mjData*)`` at an address (:func:`call_mujoco_arrays` two more
kinds), :func:`call_int64` a compiled ``int64 f(int64, int64, int64)``.
"""

from __future__ import annotations

from llvmlite import ir
from numba import carray, njit, types
from numba.core import cgutils
from numba.extending import intrinsic


@intrinsic
def pointer(typingctx, address):
    """The int64 ``address`` as a ``void *`` (for ``numba.carray``)."""
    sig = types.voidptr(address)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], cgutils.voidptr_t)

    return sig, codegen


@intrinsic
def call_mujoco(typingctx, function, model, data):
    """``function(model, data)``: a MuJoCo ``void f(const mjModel*, mjData*)`` at the
    int64 address ``function`` (``mj_step``, ``mj_subtreeVel``), on int64 addresses."""
    sig = types.void(function, model, data)

    def codegen(context, builder, signature, args):
        kind = ir.FunctionType(ir.VoidType(), [cgutils.voidptr_t, cgutils.voidptr_t])
        target = builder.inttoptr(args[0], kind.as_pointer())
        builder.call(target, [builder.inttoptr(args[1], cgutils.voidptr_t),
                              builder.inttoptr(args[2], cgutils.voidptr_t)])  # fmt: skip
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def call_mujoco_arrays(typingctx, function, model, data, first, second, index):
    """``function(model, data, first, second[, index])`` on int64 addresses: a MuJoCo
    ``void f(const mjModel*, const mjData*, mjtNum*, mjtNum*)`` (``mj_mulM``: res, vec)
    when ``index`` < 0, else ``void f(..., mjtNum*, mjtNum*, int)`` (``mj_jacSite``:
    jacp, jacr, site)."""
    sig = types.void(function, model, data, first, second, index)

    def codegen(context, builder, signature, args):
        ptr = cgutils.voidptr_t
        f, m, d, a, b, k = args
        two = ir.FunctionType(ir.VoidType(), [ptr, ptr, ptr, ptr])
        three = ir.FunctionType(ir.VoidType(), [ptr, ptr, ptr, ptr, ir.IntType(32)])
        pointers = [builder.inttoptr(x, ptr) for x in (m, d, a, b)]
        negative = builder.icmp_signed("<", k, ir.Constant(k.type, 0))
        with builder.if_else(negative) as (plain, indexed):
            with plain:
                builder.call(builder.inttoptr(f, two.as_pointer()), pointers)
            with indexed:
                site = builder.trunc(k, ir.IntType(32))
                builder.call(builder.inttoptr(f, three.as_pointer()), [*pointers, site])
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def call_int64(typingctx, function, first, second, third):
    """``function(first, second, third)``: an ``int64 f(int64, int64, int64)`` at the int64
    address ``function`` (a numba ``cfunc`` compiled apart: its caller's compile does not
    include it)."""
    sig = types.int64(function, first, second, third)

    def codegen(context, builder, signature, args):
        i64 = ir.IntType(64)
        kind = ir.FunctionType(i64, [i64, i64, i64])
        target = builder.inttoptr(args[0], kind.as_pointer())
        return builder.call(target, list(args[1:]))

    return sig, codegen


@njit(cache=True, no_cpython_wrapper=True)
def word(address, dtype):
    """The ``dtype`` value at the int64 ``address``."""
    return carray(pointer(address), (1,), dtype)[0]
