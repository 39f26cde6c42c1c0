"""Three-point grid rows as 4-lane vectors: the inner loops of the fused IBM kernels.

A marker of the 3-point kernel touches, per velocity component, 9 rows of 3 consecutive
z-entries (``flat[o_r + q]``, q = 0, 1, 2, of the field's flat view). LLVM keeps such code
scalar (numba leaves its straight-line vectoriser off), so these two numba intrinsics emit
the 4-lane form directly: one unaligned vector load per row and lane-wise arithmetic,
lane 3 (the entry after the row) weighted zero and never summed or changed.

- :func:`dot_rows`: ``sum_q sum_r (w_r z_q) flat[o_r + q]``, each lane q summed over the
  rows in their order, the lanes added as ``(L_0 + L_1) + L_2``.
- :func:`add_rows`: ``flat[o_r + q] += w_r z_q`` for q < 3, each entry rounded as the
  scalar ``x + w_r * z_q``; ``flat[o_r + 3]`` is read and stored back unchanged.

Caller's contract: ``flat`` is a C-contiguous float64 array, every ``o_r + 3`` indexes it,
the rows do not overlap, and for :func:`add_rows` no other thread writes ``flat[o_r + 3]``
meanwhile (the fused spreading keeps it in the row, whose x-plane its slab owns). The
``*_ref`` functions are the plain twins.
"""

from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.extending import intrinsic

_LANES = 4
_V4 = ir.VectorType(ir.DoubleType(), _LANES)
_I32 = ir.IntType(32)
_KEEP3 = ir.Constant(ir.VectorType(ir.IntType(1), _LANES), [1, 1, 1, 0])


def _lane(i):
    return ir.Constant(_I32, i)


def _splat(builder, x):
    v = ir.Constant(_V4, ir.Undefined)
    for q in range(_LANES):
        v = builder.insert_element(v, x, _lane(q))
    return v


def _z_vector(builder, z):
    """(z_0, z_1, z_2, 0) from the 3-tuple z."""
    v = ir.Constant(_V4, [0.0] * _LANES)
    for q in range(3):
        v = builder.insert_element(v, builder.extract_value(z, q), _lane(q))
    return v


def _row_pointer(context, builder, array_type, array, offset):
    data = context.make_array(array_type)(context, builder, array).data
    return builder.bitcast(builder.gep(data, [offset]), _V4.as_pointer())


def _check(flat, offsets, weights, z):
    ok = (
        isinstance(flat, types.Array)
        and flat.dtype == types.float64
        and flat.ndim == 1
        and flat.layout == "C"
        and isinstance(offsets, types.UniTuple)
        and isinstance(offsets.dtype, types.Integer)
        and isinstance(weights, types.UniTuple)
        and weights.dtype == types.float64
        and weights.count == offsets.count
        and isinstance(z, types.UniTuple)
        and z.dtype == types.float64
        and z.count == 3
    )
    return ok


@intrinsic
def dot_rows(typingctx, flat, offsets, weights, z):
    """sum over rows r and q < 3 of ``(weights[r] z[q]) flat[offsets[r] + q]`` (see above)."""
    if not _check(flat, offsets, weights, z):
        return None
    sig = types.float64(flat, offsets, weights, z)

    def codegen(context, builder, sig, args):
        ary, offs, wts, zz = args
        zv = _z_vector(builder, zz)
        acc = ir.Constant(_V4, [0.0] * _LANES)
        for r in range(sig.args[1].count):
            ptr = _row_pointer(context, builder, sig.args[0], ary, builder.extract_value(offs, r))
            row = builder.load(ptr, align=8)
            wz = builder.fmul(_splat(builder, builder.extract_value(wts, r)), zv)
            acc = builder.fadd(acc, builder.fmul(wz, row))
        lanes = [builder.extract_element(acc, _lane(q)) for q in range(3)]
        return builder.fadd(builder.fadd(lanes[0], lanes[1]), lanes[2])

    return sig, codegen


@intrinsic
def add_rows(typingctx, flat, offsets, weights, z):
    """``flat[offsets[r] + q] += weights[r] z[q]`` for every row r and q < 3 (see above)."""
    if not _check(flat, offsets, weights, z):
        return None
    sig = types.void(flat, offsets, weights, z)

    def codegen(context, builder, sig, args):
        ary, offs, wts, zz = args
        zv = _z_vector(builder, zz)
        for r in range(sig.args[1].count):
            ptr = _row_pointer(context, builder, sig.args[0], ary, builder.extract_value(offs, r))
            row = builder.load(ptr, align=8)
            new = builder.fadd(
                row, builder.fmul(_splat(builder, builder.extract_value(wts, r)), zv)
            )
            builder.store(builder.select(_KEEP3, new, row), ptr, align=8)
        return context.get_dummy_value()

    return sig, codegen


def dot_rows_ref(flat, offsets, weights, z):
    """Plain twin of :func:`dot_rows` (the same lane sums in the same order)."""
    lanes = [0.0, 0.0, 0.0]
    for o, w in zip(offsets, weights, strict=True):
        for q in range(3):
            lanes[q] += (w * z[q]) * flat[int(o) + q]
    return (lanes[0] + lanes[1]) + lanes[2]


def add_rows_ref(flat, offsets, weights, z):
    """Plain twin of :func:`add_rows` (in place)."""
    for o, w in zip(offsets, weights, strict=True):
        for q in range(3):
            flat[int(o) + q] += w * z[q]
