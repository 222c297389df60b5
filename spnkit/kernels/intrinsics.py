"""LLVM operations the kernels use that numba does not expose: a fused multiply-add
with one rounding, a cache prefetch and an atomic add.

They are ``numba.extending.intrinsic`` functions: callable only from jitted code,
inlined as single LLVM instructions (no call, no reference counting).
"""

from __future__ import annotations

from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic

__all__ = ["atomic_add", "fma32", "prefetch"]


@intrinsic
def fma32(typingctx, a, b, c):
    """``a * b + c`` with one rounding (float32 ``llvm.fma``): the sums' edge step.

    Written out rather than left to the compiler: with the ``reassoc`` and
    ``contract`` flags it may evaluate ``A + wa * x + wb * y`` as ``A + (wa * x + wb *
    y)``, which is not the order of adds that
    :func:`spnkit.kernels.scaled.weight_sums` mirrors (a marginalised sum must come
    out exactly 1)."""
    if not all(t == types.float32 for t in (a, b, c)):
        return None
    sig = types.float32(types.float32, types.float32, types.float32)

    def codegen(context, builder, signature, args):
        return builder.fma(*args)

    return sig, codegen


@intrinsic
def prefetch(typingctx, arr, i, j):
    """Ask the CPU to bring ``arr[i, j]``'s cache line in (``llvm.prefetch``, a read
    kept in every level); no effect on any value."""
    if not (isinstance(arr, types.Array) and arr.ndim == 2):
        return None
    sig = types.void(arr, i, j)

    def codegen(context, builder, signature, args):
        aryty = signature.args[0]
        ary = context.make_array(aryty)(context, builder, args[0])
        idx = [context.cast(builder, a, t, types.intp) for a, t in zip(args[1:], signature.args[1:])]
        ptr = cgutils.get_item_pointer(context, builder, aryty, ary, idx, wraparound=False)
        i8p = ir.IntType(8).as_pointer()
        fn = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(ir.VoidType(), [i8p, ir.IntType(32), ir.IntType(32),
                                                              ir.IntType(32)]), "llvm.prefetch.p0i8")
        i32 = ir.IntType(32)
        builder.call(fn, [builder.bitcast(ptr, i8p), i32(0), i32(3), i32(1)])
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def atomic_add(typingctx, arr, i, v):
    """``arr[i] += v`` as one atomic read-modify-write (int64 ``arr``); returns the
    value before. The threads of one kernel call claim chunks with it."""
    if not (isinstance(arr, types.Array) and arr.ndim == 1 and arr.dtype == types.int64):
        return None
    sig = types.int64(arr, i, v)

    def codegen(context, builder, signature, args):
        aryty = signature.args[0]
        ary = context.make_array(aryty)(context, builder, args[0])
        idx = context.cast(builder, args[1], signature.args[1], types.intp)
        ptr = cgutils.get_item_pointer(context, builder, aryty, ary, [idx], wraparound=False)
        val = context.cast(builder, args[2], signature.args[2], types.int64)
        return builder.atomic_rmw("add", ptr, val, "seq_cst")

    return sig, codegen
