"""Interpolation and spreading of the direct forcing, three components in one pass (numba).

Uhlmann (2005): ``U_c(X_l) = sum_i u_c[i] delta_h(x_i - X_l) dx dy dz`` at every marker
(:func:`interpolate_slip`, with the slip and the marker force of the direct forcing), and
the marker forces spread back, ``f_c[i] += F_l delta_h(x_i - X_l) dV_l``
(:func:`spread_stencils`); the two maps are adjoint:
``sum_l U_c(X_l) F_l dV_l == sum_i u_c[i] f_c[i] dx dy dz``. Both read the precomputed
stencils of :mod:`~saltation_cli.kernels.ibm.stencils` through the flat velocity with
unsigned offsets; a marker with full 3-point rows and no z wrap takes 4-lane rows
(:mod:`~saltation_cli.kernels.rows3`: LLVM would leave rows of 3 scalar). The spreading
runs in parallel by the x-slab colouring of :mod:`~saltation_cli.kernels.ibm.slabs`,
bit-for-bit independent of the thread count. The per-component maps these equal (to the
bit for the interpolation, to rounding for the spreading) are
:mod:`~saltation_cli.kernels.ibm.reference`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from saltation_cli.kernels.ibm.slabs import colour_parts
from saltation_cli.kernels.ibm.stencils import CHUNK
from saltation_cli.kernels.rows3 import add_rows, dot_rows


@njit(cache=True, error_model="numpy", inline="always")
def _fast_roma3(idx, cnt, p, nsz):
    """True if marker p has full 3-point rows everywhere, consecutive z-indices in both z
    rows (no periodic wrap along z) and an entry after each z row in the same row (not
    the top ghost of a wall axis; ``nsz`` the stored z size): the 4-lane paths of the
    fused kernels (:mod:`~saltation_cli.kernels.rows3`) apply."""
    return (
        (cnt[p, 0] == 3) & (cnt[p, 1] == 3) & (cnt[p, 2] == 3) & (cnt[p, 3] == 3)
        & (cnt[p, 4] == 3) & (cnt[p, 5] == 3)
        & (idx[p, 4, 2] == idx[p, 4, 0] + 2) & (idx[p, 5, 2] == idx[p, 5, 0] + 2)
        & (idx[p, 4, 2] < nsz - 1) & (idx[p, 5, 2] < nsz - 1)
    )  # fmt: skip


@njit(cache=True, error_model="numpy", inline="always")
def _rows9(x, y, z):
    """The 9 row offsets x[a] + y[b] + z, a-major."""
    return (
        x[0] + y[0] + z, x[0] + y[1] + z, x[0] + y[2] + z,
        x[1] + y[0] + z, x[1] + y[1] + z, x[1] + y[2] + z,
        x[2] + y[0] + z, x[2] + y[1] + z, x[2] + y[2] + z,
    )  # fmt: skip


@njit(cache=True, error_model="numpy", inline="always")
def _weights9(f, wx, wy):
    """The 9 row weights (f wx[a]) wy[b], a-major (f = 1: wx[a] wy[b])."""
    a0, a1, a2 = f * wx[0], f * wx[1], f * wx[2]
    return (
        a0 * wy[0], a0 * wy[1], a0 * wy[2],
        a1 * wy[0], a1 * wy[1], a1 * wy[2],
        a2 * wy[0], a2 * wy[1], a2 * wy[2],
    )  # fmt: skip


@njit(cache=True, error_model="numpy", inline="always")
def _rows3(idx, wts, p, r, stride, base):
    """Row r of marker p as (offsets base + i stride, weights) 3-tuples."""
    offsets = (
        base + idx[p, r, 0] * stride, base + idx[p, r, 1] * stride,
        base + idx[p, r, 2] * stride,
    )  # fmt: skip
    return offsets, (wts[p, r, 0], wts[p, r, 1], wts[p, r, 2])


@njit(cache=True, error_model="numpy", inline="always")
def _interpolate_rows(flat, base, sx, sy, idx, wts, cnt, p, rx, ry, rz):
    """sum over the rows rx, ry, rz of marker p of ``wts wts wts flat[base + i sx + j sy + k]``
    (any row lengths, wrapped indices); the order of :func:`_interpolate_run`."""
    acc = 0.0
    for a in range(cnt[p, rx]):
        oa = base + idx[p, rx, a] * sx
        wa = wts[p, rx, a]
        for b in range(cnt[p, ry]):
            o = oa + idx[p, ry, b] * sy
            wab = wa * wts[p, ry, b]
            for q in range(cnt[p, rz]):
                acc += wab * wts[p, rz, q] * flat[o + idx[p, rz, q]]
    return acc


@njit(cache=True, error_model="numpy", inline="always")
def _roma3_stencil(sc, sx, sy, idx, wts, p):
    """Per component of a marker of :func:`_fast_roma3`: its nine z-row offsets into the
    flat velocity, its x and y weights and its z weights, as (rows9, wx, wy, wz). Component
    0 takes rows (0, 3, 5), 1 rows (1, 2, 5), 2 rows (1, 3, 4); the x offsets carry the
    component's base. Shared by the interpolation and the spreading."""
    zero = np.uint64(0)
    oxf, wxf = _rows3(idx, wts, p, 0, sx, zero)
    oxc1, wxc = _rows3(idx, wts, p, 1, sx, sc)
    oxc2 = (oxc1[0] + sc, oxc1[1] + sc, oxc1[2] + sc)
    oyf, wyf = _rows3(idx, wts, p, 2, sy, zero)
    oyc, wyc = _rows3(idx, wts, p, 3, sy, zero)
    kf = np.uint64(idx[p, 4, 0])
    kc = np.uint64(idx[p, 5, 0])
    zf = (wts[p, 4, 0], wts[p, 4, 1], wts[p, 4, 2])
    zc = (wts[p, 5, 0], wts[p, 5, 1], wts[p, 5, 2])
    return (
        (_rows9(oxf, oyc, kc), wxf, wyc, zc),
        (_rows9(oxc1, oyf, kc), wxc, wyf, zc),
        (_rows9(oxc2, oyc, kf), wxc, wyc, zf),
    )


@njit(cache=True, error_model="numpy", inline="always")
def _interpolate_roma3(flat, sc, sx, sy, idx, wts, p):
    """(U_0, U_1, U_2) of a marker of :func:`_fast_roma3`, in 4-lane rows: the products of
    :func:`_interpolate_rows`, each z lane summed over the rows, then the lanes."""
    c0, c1, c2 = _roma3_stencil(sc, sx, sy, idx, wts, p)
    u0 = dot_rows(flat, c0[0], _weights9(1.0, c0[1], c0[2]), c0[3])
    u1 = dot_rows(flat, c1[0], _weights9(1.0, c1[1], c1[2]), c1[3])
    u2 = dot_rows(flat, c2[0], _weights9(1.0, c2[1], c2[2]), c2[3])
    return u0, u1, u2


@njit(cache=True, error_model="numpy")
def _interpolate_general(flat, sc, sx, sy, idx, wts, cnt, p):
    """(U_0, U_1, U_2) of any marker by :func:`_interpolate_rows` (rows (0, 3, 5),
    (1, 2, 5), (1, 3, 4)): the few markers that are not :func:`_fast_roma3`'s. A call of
    its own, not inlined: see :func:`_slip_run`."""
    u0 = _interpolate_rows(flat, np.uint64(0), sx, sy, idx, wts, cnt, p, 0, 3, 5)
    u1 = _interpolate_rows(flat, sc, sx, sy, idx, wts, cnt, p, 1, 2, 5)
    u2 = _interpolate_rows(flat, sc + sc, sx, sy, idx, wts, cnt, p, 1, 3, 4)
    return u0, u1, u2


@njit(cache=True, error_model="numpy")
def _slip_run(vel, idx, wts, cnt, target, inv_dt, force, order, j0, j1):
    """:func:`interpolate_slip` of the markers order[j0..j1-1]; returns
    their max slip. One thread's share, a function of its own: inlined in the parallel
    loop it took seconds longer to compile.

    The loop body is written out here, the fast path inlined and the general one a call
    (:func:`_interpolate_general`): numba's inlining of a helper taking the arrays left
    an atomic reference-count increment and decrement per marker, on arrays the threads
    share (0.74x the time on one thread, 0.77x on two, the ``bench ibm`` bed)."""
    flat = vel.reshape(-1)
    sc = np.uint64(vel.shape[1] * vel.shape[2] * vel.shape[3])
    sx = np.uint64(vel.shape[2] * vel.shape[3])
    sy = np.uint64(vel.shape[3])
    nsz = vel.shape[3]
    smax = 0.0
    for j in range(j0, j1):
        p = order[j]
        if _fast_roma3(idx, cnt, p, nsz):
            u0, u1, u2 = _interpolate_roma3(flat, sc, sx, sy, idx, wts, p)
        else:
            u0, u1, u2 = _interpolate_general(flat, sc, sx, sy, idx, wts, cnt, p)
        d0 = target[p, 0] - u0
        d1 = target[p, 1] - u1
        d2 = target[p, 2] - u2
        force[p, 0] = d0 * inv_dt
        force[p, 1] = d1 * inv_dt
        force[p, 2] = d2 * inv_dt
        ss = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        if ss > smax or ss != ss:  # a nan stays
            smax = ss
    return smax


@njit(cache=True, parallel=True, error_model="numpy")
def interpolate_slip(vel, idx, wts, cnt, target, inv_dt, force, chunk_max, order):
    """All three components at every marker in one pass, and the direct-forcing update.

    ``U_c`` as :func:`.reference.interpolate_face` (the same sums in the same order), then the slip
    ``V - U`` and the marker force ``force[l, c] = (target[l, c] - U_c) * inv_dt``;
    ``chunk_max`` (ceil(M / CHUNK),) receives the max Euclidean slip of each chunk of
    markers (the caller takes the max: independent of the thread count). The markers are
    visited in ``order`` (e.g. the slab order of :func:`.slabs.stencil_slabs`): markers
    visited by cell make it several times faster (the field's rows in cache), and stored
    in that order faster again (their stencil rows read in sequence); the values do not
    depend on the order.

    The field is read through its flat view with unsigned offsets (no negative-index
    wraparound per load). A marker with full 3-point rows and no z wrap
    (:func:`_fast_roma3`: all but a few markers of the 3-point kernel) takes an unrolled
    path that forms the three components' sums side by side, each over z-contiguous rows;
    each sum keeps the terms and the order of the general loop, so the result is the same
    to the bit.
    """
    nm = target.shape[0]
    for t in prange((nm + CHUNK - 1) // CHUNK):
        j0 = np.int64(t * CHUNK)  # int64: the parallel lowering types t as uint64
        j1 = np.int64(min(nm, j0 + CHUNK))
        chunk_max[t] = _slip_run(vel, idx, wts, cnt, target, inv_dt, force, order, j0, j1)


@njit(cache=True, error_model="numpy", inline="always")
def _spread_rows(flat, base, sx, sy, idx, wts, cnt, p, rx, ry, rz, f):
    """``flat[base + i sx + j sy + k] += f wts wts wts`` over the rows rx, ry, rz of marker p
    (any row lengths, wrapped indices)."""
    for a in range(cnt[p, rx]):
        oa = base + idx[p, rx, a] * sx
        wa = wts[p, rx, a]
        for b in range(cnt[p, ry]):
            o = oa + idx[p, ry, b] * sy
            fab = f * wa * wts[p, ry, b]
            for q in range(cnt[p, rz]):
                flat[o + idx[p, rz, q]] += fab * wts[p, rz, q]


@njit(cache=True, error_model="numpy", inline="always")
def _spread_roma3(flat, sc, sx, sy, idx, wts, p, f0, f1, f2):
    """:func:`_spread_rows` of the three components (rows (0, 3, 5), (1, 2, 5), (1, 3, 4))
    for a marker of :func:`_fast_roma3`, in 4-lane rows; the same products and sums per
    grid point, in the same order."""
    c0, c1, c2 = _roma3_stencil(sc, sx, sy, idx, wts, p)
    add_rows(flat, c0[0], _weights9(f0, c0[1], c0[2]), c0[3])
    add_rows(flat, c1[0], _weights9(f1, c1[1], c1[2]), c1[3])
    add_rows(flat, c2[0], _weights9(f2, c2[1], c2[2]), c2[3])


@njit(cache=True, error_model="numpy")
def _spread_general(flat, sc, sx, sy, idx, wts, cnt, p, v0, v1, v2):
    """:func:`_spread_rows` of the three components (rows (0, 3, 5), (1, 2, 5), (1, 3, 4))
    for any marker: the few that are not :func:`_fast_roma3`'s. A call of its own, not
    inlined: see :func:`_slip_run`."""
    _spread_rows(flat, np.uint64(0), sx, sy, idx, wts, cnt, p, 0, 3, 5, v0)
    _spread_rows(flat, sc, sx, sy, idx, wts, cnt, p, 1, 2, 5, v1)
    _spread_rows(flat, sc + sc, sx, sy, idx, wts, cnt, p, 1, 3, 4, v2)


@njit(cache=True, error_model="numpy")
def _spread_stencil_run(
    force, weights, dt, idx, wts, cnt, inv_vol, vel, force_out, with_out, total, order, j0, j1
):
    """Spread the markers order[j0..j1-1] of all three components, one after the other;
    ``total`` += force (the markers' sums over the sweeps). Through the flat views with
    unsigned offsets, unrolled for the markers of :func:`_fast_roma3`; the others through
    a call (:func:`_spread_general`), which keeps reference counting out of the loop
    (0.95x the time on one thread, the ``bench ibm`` bed; see :func:`_slip_run`)."""
    flat = vel.reshape(-1)
    flat_out = force_out.reshape(-1)
    sc = np.uint64(vel.shape[1] * vel.shape[2] * vel.shape[3])
    sx = np.uint64(vel.shape[2] * vel.shape[3])
    sy = np.uint64(vel.shape[3])
    nsz = vel.shape[3]
    for j in range(j0, j1):
        p = order[j]
        f0 = force[p, 0]
        f1 = force[p, 1]
        f2 = force[p, 2]
        total[p, 0] += f0
        total[p, 1] += f1
        total[p, 2] += f2
        wv = weights[p]
        v0 = (f0 * dt) * wv * inv_vol  # u_c += dt f_c
        v1 = (f1 * dt) * wv * inv_vol
        v2 = (f2 * dt) * wv * inv_vol
        if _fast_roma3(idx, cnt, p, nsz):
            _spread_roma3(flat, sc, sx, sy, idx, wts, p, v0, v1, v2)
            if with_out:
                _spread_roma3(
                    flat_out, sc, sx, sy, idx, wts, p, f0 * wv * inv_vol, f1 * wv * inv_vol,
                    f2 * wv * inv_vol,
                )  # fmt: skip
        else:
            _spread_general(flat, sc, sx, sy, idx, wts, cnt, p, v0, v1, v2)
            if with_out:
                _spread_general(
                    flat_out, sc, sx, sy, idx, wts, cnt, p, f0 * wv * inv_vol, f1 * wv * inv_vol,
                    f2 * wv * inv_vol,
                )  # fmt: skip


@njit(cache=True, parallel=True, error_model="numpy")
def spread_stencils(
    force, weights, dt, idx, wts, cnt, inv_h, vel, force_out, with_out, total, order, start,
    nslab,
):  # fmt: skip
    """vel[c] += dt f_c, f_c[i] = sum_l force[l, c] weights[l] delta_h(x_i - X_l), for the
    three components in one pass; also ``force_out[c] += f_c`` when ``with_out`` and
    ``total += force``. Slab-coloured (``order``, ``start``, ``nslab`` of
    :func:`.slabs.stencil_slabs`; nslab < 2: serial), so bit-for-bit independent of the
    thread count; per component it equals :func:`.reference.spread_face` of
    ``force[:, c] * dt`` to rounding.
    """
    inv_vol = inv_h[0] * inv_h[1] * inv_h[2]
    if nslab < 2:
        _spread_stencil_run(
            force,
            weights,
            dt,
            idx,
            wts,
            cnt,
            inv_vol,
            vel,
            force_out,
            with_out,
            total,
            order,
            np.int64(0),
            order.shape[0],
        )  # fmt: skip  (np.int64: a literal 0 would compile a second signature)
        return
    part = np.empty(nslab, np.int64)
    for colour in range(2):
        # the parts of spread_face: equal shares of the colour's markers per thread run
        ncs = colour_parts(start, nslab, colour, part)
        if ncs == 0:
            continue
        for w in prange(ncs):
            for t in range(ncs):
                s = colour + 2 * t
                if part[s] == w and start[s + 1] > start[s]:
                    _spread_stencil_run(
                        force, weights, dt, idx, wts, cnt, inv_vol, vel, force_out, with_out,
                        total, order, start[s], start[s + 1],
                    )  # fmt: skip
