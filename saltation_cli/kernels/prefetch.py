"""A software prefetch for numba kernels whose loads the hardware cannot foresee.

:func:`prefetch` asks for the cache line of ``flat[index]`` (``llvm.prefetch``: a read,
kept in every cache level) and returns at once; it changes no value and cannot fault, so
an index out of the array does no harm. The inner-fluid integrals use it: they read short
z-rows of the velocity a kilobyte or more apart (a sphere's box), which the hardware
prefetchers do not follow, so each row waited on memory.
"""

from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

_I8P = ir.IntType(8).as_pointer()
_I32 = ir.IntType(32)


@intrinsic
def prefetch(typingctx, flat, index):
    """Prefetch the cache line of ``flat[index]`` (``flat`` a 1-D C-contiguous float64
    array, ``index`` an integer)."""
    if not (
        isinstance(flat, types.Array)
        and flat.ndim == 1
        and flat.layout == "C"
        and flat.dtype == types.float64
        and isinstance(index, types.Integer)
    ):
        return None
    sig = types.void(flat, index)

    def codegen(context, builder, sig, args):
        ary, i = args
        fnty = ir.FunctionType(ir.VoidType(), [_I8P, _I32, _I32, _I32])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.prefetch.p0i8")
        data = context.make_array(sig.args[0])(context, builder, ary).data
        ptr = builder.bitcast(builder.gep(data, [i]), _I8P)
        # read (0), locality 3 (keep in all levels), data cache (1)
        builder.call(fn, [ptr, ir.Constant(_I32, 0), ir.Constant(_I32, 3), ir.Constant(_I32, 1)])
        return context.get_dummy_value()

    return sig, codegen
