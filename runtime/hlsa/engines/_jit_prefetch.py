"""A prefetch of one element of an array, for the compiled engine's kernel (numba intrinsic).

The kernel runs replicas one after the other, and each replica's block lies a
block further on: too far apart for the hardware's prefetchers to follow, so
the first read of every block waited for memory (a fifth of the kernel's time
on the paper's machine). `prefetch(a, i)` asks for the cache line of `a[i]`
(LLVM's `llvm.prefetch`, for reading, into every cache level): it returns at
once, never faults and changes nothing but the caches.
"""

from __future__ import annotations

from typing import Any

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ["prefetch"]


@intrinsic
def prefetch(typingctx: Any, arr: Any, i: Any) -> Any:
    """Prefetch the cache line holding arr[i] (arr a numpy array, i an integer)."""
    if not isinstance(arr, types.Array) or not isinstance(i, types.Integer):
        return None

    def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
        ary = context.make_array(sig.args[0])(context, builder, args[0])
        at = builder.gep(ary.data, [context.cast(builder, args[1], sig.args[1], types.intp)])
        at = builder.bitcast(at, ir.IntType(8).as_pointer())  # one declaration for any dtype
        i32 = ir.IntType(32)
        fnty = ir.FunctionType(ir.VoidType(), [at.type, i32, i32, i32])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.prefetch.p0")
        builder.call(fn, [at, i32(0), i32(3), i32(1)])  # read, keep in every level, data
        return context.get_dummy_value()

    return types.void(arr, i), codegen
