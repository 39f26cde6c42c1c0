"""The 1-D stencils of a Lagrangian marker along each axis (numba).

Uhlmann (2005): the velocity at a marker X_l is
``U_c(X_l) = sum_i u_c[i] delta_h(x_i - X_l) dx dy dz``, the tensor-product delta
``delta_h(x) = prod_a phi(x_a / h_a) / h_a`` of :mod:`saltation_cli.kernels.delta`; along
axis a the stored index i of component c sits at ``(i - s_a) h_a`` with ``s_a = 0`` for
a == c (faces) and 1/2 otherwise (centres), for one ghost layer; with g ghost layers
(a :class:`~saltation_cli.domain.Domain`) every stored index is shifted by g - 1.
:func:`_axis_stencil` gives the indices and weights along one axis (one square root per
axis for the registry kernels, by the closed forms of the 3 or 4 weights; the generic
``delta1d`` loop otherwise). Along each axis:

- periodic axis: the marker's coordinate is taken into [0, L), and its stencil reaches
  into the ghosts (``domain.ghosts_for_kernel`` layers suffice): the interpolation reads
  the periodic images the halo filled, the spreading writes into them and
  :meth:`~saltation_cli.halo.Halo.accumulate` adds them to their owners; or, with the
  axis's ``wrap`` set (an axis whole on this block), the indices are wrapped into the
  unknowns g .. g + n - 1 (:func:`_wrapped`), so that neither reads nor writes a ghost
  and the forcing needs no periodic halo work;
- wall axis: the stencil is clipped to the one-ghost layout's stored range (the first
  ghost layer included, stored indices g - 1 .. g + n), whatever the ghost width: the
  same stencils as with one layer, and interpolation and spreading stay exact adjoints
  over the stored entries.

A marker's stencil along axis a depends only on its coordinate and the staggering s_a;
component c uses the face staggering along a == c and the centre one along the others, so
six 1-D stencils per marker serve all three components: ``idx`` (M, 6, W) uint32, ``wts``
(M, 6, W) and ``cnt`` (M, 6) int64, row ``2 a + t`` for axis a and staggering t (0 face,
1 centre), W the kernel's point count (:func:`stencil_width`). They are built once per
marker set (:func:`build_stencils`) and refreshed for moving spheres every step
(:func:`refresh_markers`); :mod:`~saltation_cli.kernels.ibm.transfer` reads them.

Scalars only in the per-marker helpers (array arguments doubled the cost), unsigned
indices (no negative-index wraparound), numba's numpy error model (no ZeroDivisionError
path in a parallel loop); a non-finite coordinate gives an empty stencil.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from saltation_cli.kernels.delta import KERNEL_PESKIN4, KERNEL_ROMA3, delta1d, half_width

MAXW = 6  # stencil points per axis (4 needed for peskin4, +slack at integer offsets)
CHUNK = 256  # markers per task of the parallel loops over markers


@njit(cache=True, error_model="numpy", inline="always")
def _roma3_weights(q):
    """(i0, w0, w1, w2) of the 3-point kernel at the fractional index q: the points
    i0 - 1, i0, i0 + 1 around the nearest index ``i0 = floor(q + 1/2)`` (a float),
    ``r = i0 - q`` in [-1/2, 1/2], the weights ``(2 + 3 r - s) / 6``, ``(1 + s) / 3``,
    ``(2 - 3 r - s) / 6`` with ``s = sqrt(1 - 3 r^2)`` (Roma et al. 1999; support
    |r| < 3/2). Scalars only: the one formula of every stencil builder."""
    i0 = np.floor(q + 0.5)
    r = i0 - q
    root = math.sqrt(max(0.0, 1.0 - 3.0 * r * r))
    w0 = (2.0 + 3.0 * r - root) * (1.0 / 6.0)
    w1 = (1.0 + root) * (1.0 / 3.0)  # >= 1/3
    w2 = (2.0 - 3.0 * r - root) * (1.0 / 6.0)
    return i0, w0, w1, w2


@njit(cache=True, error_model="numpy", inline="always")
def _inline_top(n_stored, shift):
    """The fractional indices q with ``2 < q < _inline_top`` take the roma3 rows unclipped
    (i0 - 1 .. i0 + 1 inside the one-ghost layout's n + 2 stored indices)."""
    return n_stored - 2 * shift - 3.0


@njit(cache=True, error_model="numpy")
def _axis_stencil(
    x, stag, inv_h_a, kernel_id, periodic_a, length_a, n_stored, shift, idx, wts
):  # fmt: skip
    """Fill idx/wts with the stored indices and 1-D weights along one axis; return the count.

    ``x`` is the marker coordinate, ``stag`` the staggering s_a (0 or 1/2), ``shift`` the
    ghost shift g - 1 (an integer added to the indices only, so that the weights do not
    depend on the ghost width); zero weights are left out, and so are points outside the
    stored range 0..n_stored-1 (none on a periodic axis with enough ghosts) and, on a wall
    axis, outside the one-ghost layout's (shift .. n_stored-1-shift). ``idx`` is
    unsigned, so that indexing a field with it needs no negative-index wraparound. Scalars
    only (no array of the geometry): this is the hot path of both maps.
    """
    if periodic_a:
        x = x - length_a * math.floor(x / length_a)
    q = x * inv_h_a + stag  # fractional index of the marker in the one-ghost layout
    if not (q > -1.0e15 and q < 1.0e15):  # nan/inf: no stencil (nor a loop over one)
        return 0
    if kernel_id == KERNEL_ROMA3:
        i0, wts[0], wts[1], wts[2] = _roma3_weights(q)
        lo = np.int64(i0) - 1
        npt = 3
    elif kernel_id == KERNEL_PESKIN4:
        # support |r| < 2: the points f - 1 .. f + 2, f = floor(q), d = q - f in [0, 1);
        # all four weights share sqrt(1 + 4 d - 4 d^2)
        f = math.floor(q)
        d = q - f
        root = math.sqrt(max(0.0, 1.0 + 4.0 * d - 4.0 * d * d))
        lo = f - 1
        npt = 4
        wts[0] = (3.0 - 2.0 * d - root) * 0.125
        wts[1] = (3.0 - 2.0 * d + root) * 0.125
        wts[2] = (1.0 + 2.0 * d + root) * 0.125
        wts[3] = (1.0 + 2.0 * d - root) * 0.125
    else:  # any other kernel of the registry: the plain loop over its support
        hw = half_width(kernel_id)
        lo = math.floor(q - hw) + 1
        npt = min(math.floor(q + hw) - lo + 1, MAXW)
        for j in range(npt):
            wts[j] = delta1d(kernel_id, lo + j - q)
    cnt = 0
    lo += shift
    first, end = (0, n_stored) if periodic_a else (shift, n_stored - shift)
    for j in range(npt):
        w = wts[j]
        i = lo + j
        if w != 0.0 and i >= first and i < end:
            idx[cnt] = i
            wts[cnt] = w
            cnt += 1
    return cnt


@njit(cache=True)
def stencil_width(kernel_id):
    """Points per axis kept in the precomputed stencils (3 roma3, 4 peskin4, else MAXW)."""
    if kernel_id == KERNEL_ROMA3:
        return 3
    if kernel_id == KERNEL_PESKIN4:
        return 4
    return MAXW


@njit(cache=True, error_model="numpy", inline="always")
def _wrapped(i, wrap_a, n_stored, shift):
    """The stored index i of a periodic axis taken into its unknowns g .. g + n - 1 (g =
    shift + 1 ghost layers, n = n_stored - 2 g) when ``wrap_a``; else i."""
    if wrap_a:
        n = n_stored - 2 * (shift + 1)
        if i <= shift:
            return i + n
        if i > shift + n:
            return i - n
    return i


@njit(cache=True, error_model="numpy", inline="always")
def _store_row3(p, row, m, w0, w1, w2, wrap_a, n_stored, shift, idx, wts):
    """Row ``row`` of marker p: the stored indices m, m + 1, m + 2 (:func:`_wrapped`) and
    the weights w0, w1, w2."""
    idx[p, row, 0] = _wrapped(m, wrap_a, n_stored, shift)
    idx[p, row, 1] = _wrapped(m + 1, wrap_a, n_stored, shift)
    idx[p, row, 2] = _wrapped(m + 2, wrap_a, n_stored, shift)
    wts[p, row, 0] = w0
    wts[p, row, 1] = w1
    wts[p, row, 2] = w2


@njit(cache=True, error_model="numpy", inline="always")
def _fill_axis(
    p, a, x, inv_h_a, kernel_id, periodic_a, wrap_a, length_a, n_stored, shift, idx, wts, cnt,
    ii, ww,
):  # fmt: skip
    """Rows 2 a (face) and 2 a + 1 (centre) of marker p from its coordinate x along axis a
    (taken into [0, L) by the caller on a periodic axis: one division a coordinate, which
    was a sixth of the refresh's time when done here again): the indices and weights of
    :func:`_axis_stencil` (``shift`` = g - 1 for g ghost layers), wrapped into the
    unknowns when ``wrap_a`` (:func:`_wrapped`); roma3 has an inline path (no scratch
    copies), near the ends of the stored range or for other kernels the routine itself is
    called."""
    width = idx.shape[2]
    for s in range(2):
        row = 2 * a + s
        q = x * inv_h_a + 0.5 * s  # the one-ghost layout's: weights independent of g
        # inside, the stencil i0 - 1 .. i0 + 1 needs no clipping (in the one-ghost layout's
        # n + 2 stored indices, as before the ghosts: the same stencils)
        fast = kernel_id == KERNEL_ROMA3 and q > 2.0 and q < _inline_top(n_stored, shift)
        if fast:
            i0, w0, w1, w2 = _roma3_weights(q)
            m = np.int64(i0) - 1 + shift
            if w0 != 0.0 and w2 != 0.0:  # the common case: straight stores
                _store_row3(p, row, m, w0, w1, w2, wrap_a, n_stored, shift, idx, wts)
                c = 3
            else:  # a marker on a half index: zero weights are left out
                c = 0
                if w0 != 0.0:
                    idx[p, row, c] = _wrapped(m, wrap_a, n_stored, shift)
                    wts[p, row, c] = w0
                    c += 1
                idx[p, row, c] = _wrapped(m + 1, wrap_a, n_stored, shift)
                wts[p, row, c] = w1
                c += 1
                if w2 != 0.0:
                    idx[p, row, c] = _wrapped(m + 2, wrap_a, n_stored, shift)
                    wts[p, row, c] = w2
                    c += 1
        else:
            # x is wrapped already: the wrap in _axis_stencil leaves it unchanged
            c = min(_axis_stencil(x, 0.5 * s, inv_h_a, kernel_id, periodic_a, length_a,
                                  n_stored, shift, ii, ww), width)  # fmt: skip
            for j in range(c):
                idx[p, row, j] = _wrapped(np.int64(ii[j]), wrap_a, n_stored, shift)
                wts[p, row, j] = ww[j]
        cnt[p, row] = c
        for j in range(c, width):
            idx[p, row, j] = 0
            wts[p, row, j] = 0.0


@njit(cache=True, error_model="numpy")
def build_stencils(
    markers, inv_h, kernel_id, periodic, wrap, lengths, shape, ghosts, idx, wts, cnt, j0
):  # fmt: skip
    """Fill the stencils of the markers j0..M-1 (rows ``2 a + t``, see above).

    ``shape`` (3,) int64: the stored sizes (n + 2 g) of the velocity components, ``ghosts``
    their ghost layers g; ``wrap`` (3,) bool: the periodic axes whose indices are wrapped
    into the unknowns (see above). Serial: it
    runs once per marker set (the moving markers are refreshed by :func:`refresh_markers`),
    and a parallel loop would cost seconds more to compile on a first run."""
    ii = np.empty(MAXW, np.uint64)
    ww = np.empty(MAXW)
    shift = ghosts - 1
    for p in range(j0, markers.shape[0]):
        for a in range(3):
            x = markers[p, a]
            if periodic[a]:
                x = x - lengths[a] * math.floor(x / lengths[a])
            _fill_axis(
                p, a, x, inv_h[a], kernel_id, periodic[a], wrap[a], lengths[a],
                shape[a], shift, idx, wts, cnt, ii, ww,
            )  # fmt: skip


@njit(cache=True, error_model="numpy")
def _roma3_rows(xs, n, stag, inv_h_a, hi, w0, w1, w2, base, ok):
    """The roma3 rows (:func:`_roma3_weights`) of n wrapped coordinates ``xs`` along one
    axis at once, ``q = x / h + stag``: the weights into ``w0, w1, w2``, i0 into ``base``,
    and into ``ok`` whether :func:`_fill_axis`'s inline path applies (``2 < q < hi`` and
    no zero weight). Contiguous arrays and no branch: LLVM vectorises it (4 lanes, square
    roots included)."""
    for j in range(n):
        q = xs[j] * inv_h_a + stag
        base[j], a0, w1[j], a2 = _roma3_weights(q)
        w0[j] = a0
        w2[j] = a2
        ok[j] = (q > 2.0) & (q < hi) & (a0 != 0.0) & (a2 != 0.0)


@njit(cache=True, error_model="numpy")
def _refresh_run(
    centres, velocity, omega, owner, offsets, inv_h, kernel_id, periodic, wrap, lengths,
    shape, ghosts, positions, target, idx, wts, cnt, p0, p1,
):  # fmt: skip
    """:func:`refresh_markers` of the markers p0..p1-1 (one thread's share: a function of
    its own, which the parallel loop calls, compiles in a fraction of the time inlined).

    Positions and targets first; then for roma3 the six rows of all the share's markers
    by :func:`_roma3_rows` (vectorised: under half the time of the rows one marker at a
    time on the ``bench ibm`` bed), a marker whose rows do not all take that path (a
    wall's clipping, a zero weight) and other kernels by :func:`_fill_axis`."""
    ii = np.empty(MAXW, np.uint64)
    ww = np.empty(MAXW)
    shift = ghosts - 1
    for p in range(p0, p1):
        o = owner[p]
        rx, ry, rz = offsets[p, 0], offsets[p, 1], offsets[p, 2]
        wx, wy, wz = omega[o, 0], omega[o, 1], omega[o, 2]
        target[p, 0] = velocity[o, 0] + (wy * rz - wz * ry)
        target[p, 1] = velocity[o, 1] + (wz * rx - wx * rz)
        target[p, 2] = velocity[o, 2] + (wx * ry - wy * rx)
        for a in range(3):
            x = centres[o, a] + offsets[p, a]
            if periodic[a]:
                x = x - lengths[a] * math.floor(x / lengths[a])
                if x >= lengths[a]:  # rounding up to L
                    x = 0.0
            positions[p, a] = x
    n = p1 - p0
    # the rows by _roma3_rows where they apply, the rest by _fill_axis: one loop, so that
    # _fill_axis is inlined once (each inlined copy is seconds of compilation)
    roma3 = kernel_id == KERNEL_ROMA3 and idx.shape[2] == 3
    m = n if roma3 else 0
    xs = np.empty(m)
    w = np.empty((6, 3, m))
    base = np.empty((6, m))
    ok = np.empty((6, m), np.bool_)
    if roma3:
        for a in range(3):
            for j in range(n):
                xs[j] = positions[p0 + j, a]
            hi = _inline_top(shape[a], shift)
            for s in range(2):
                row = 2 * a + s
                _roma3_rows(
                    xs, n, 0.5 * s, inv_h[a], hi, w[row, 0], w[row, 1], w[row, 2], base[row],
                    ok[row],
                )  # fmt: skip
    for j in range(n):
        p = p0 + j
        good = roma3
        if roma3:
            for row in range(6):
                good = good & ok[row, j]
        if good:
            for row in range(6):
                a = row // 2
                i0 = np.int64(base[row, j]) - 1 + shift
                _store_row3(
                    p, row, i0, w[row, 0, j], w[row, 1, j], w[row, 2, j], wrap[a], shape[a],
                    shift, idx, wts,
                )  # fmt: skip
                cnt[p, row] = 3
        else:
            for a in range(3):
                _fill_axis(
                    p, a, positions[p, a], inv_h[a], kernel_id, periodic[a], wrap[a],
                    lengths[a], shape[a], shift, idx, wts, cnt, ii, ww,
                )  # fmt: skip


@njit(cache=True, parallel=True, error_model="numpy")
def refresh_markers(
    centres, velocity, omega, owner, offsets, j0, inv_h, kernel_id, periodic, wrap, lengths,
    shape, ghosts, positions, target, idx, wts, cnt,
):  # fmt: skip
    """Markers j0..M-1 of rigid spheres: positions ``x_p + r_l`` (wrapped into [0, L) on
    periodic axes), target velocities ``u_p + omega_p x r_l`` and their stencils (the
    indices wrapped along the axes of ``wrap``, as :func:`build_stencils`)."""
    nm = positions.shape[0]
    nchunk = (nm - j0 + CHUNK - 1) // CHUNK
    for t in prange(nchunk):
        # int64 bounds: the parallel lowering types t as uint64 (a second signature)
        p0 = np.int64(j0 + t * CHUNK)
        p1 = np.int64(min(nm, p0 + CHUNK))
        _refresh_run(
            centres, velocity, omega, owner, offsets, inv_h, kernel_id, periodic, wrap,
            lengths, shape, ghosts, positions, target, idx, wts, cnt, p0, p1,
        )  # fmt: skip


@njit(cache=True)
def stencil_band(idx, cnt):
    """(j0, j1): the stored y indices of every marker's stencil lie in j0 <= j < j1 (rows 2
    and 3, the y face and centre stencils); (0, 0) without markers. The rows the forcing
    reads and writes, to which it limits its halo work (:class:`saltation_cli.halo.Halo`'s
    ``band``)."""
    lo = np.iinfo(np.int64).max
    hi = -1
    for p in range(cnt.shape[0]):
        for row in range(2, 4):
            for q in range(cnt[p, row]):
                j = np.int64(idx[p, row, q])
                lo = min(lo, j)
                hi = max(hi, j)
    if hi < 0:
        return np.int64(0), np.int64(0)
    return lo, hi + 1
