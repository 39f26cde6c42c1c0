"""Interpolation and spreading of the immersed boundary method (numba). See ``README.md``.

Uhlmann (2005): the velocity at a Lagrangian marker X_l is
``U_c(X_l) = sum_i u_c[i] delta_h(x_i - X_l) dx dy dz`` and a marker force F_l with volume
weight dV_l is spread as ``f_c[i] += F_l delta_h(x_i - X_l) dV_l``, with the tensor-product
delta ``delta_h(x) = prod_a phi(x_a / h_a) / h_a`` of ``kernels/delta.py``. The two maps are
adjoint: ``sum_l U_c(X_l) F_l dV_l == sum_i u_c[i] f_c[i] dx dy dz``.

Arguments shared by both kernels:

- ``field`` is ONE velocity component ``vel[c]``, shape (nx+2, ny+2, nz+2) with ghosts;
  ``component`` is c, which fixes the staggering: along axis a the stored index i sits at
  ``(i - s_a) h_a`` with ``s_a = 0`` for a == c (faces) and 1/2 otherwise (centres).
- ``markers`` (M, 3) absolute positions; ``inv_h``, ``h`` (3,) spacings and inverses;
  ``kernel_id`` from ``delta.KERNELS``; ``periodic`` (3,) bool; ``lengths`` (3,) domain
  lengths (used to wrap markers on periodic axes).
- Periodic axis: stencil indices are mapped onto the unknowns 1..n by
  ``((i - 1) mod n) + 1`` (face n is face 0), so ghosts are neither read nor written; a
  halo fill is needed after spreading only if the ghosts are used.
- Non-periodic axis: the stencil is clipped to the stored range 0..n+1 (ghosts included).
  Markers should stay at least a half-width from the wall for the moment conditions to
  hold; near a wall the clipped stencil reads/writes ghost and wall entries. Clipping keeps
  the two maps exact adjoints over all stored entries of that axis.

Both maps build each marker's stencil with the same routine (:func:`_axis_stencil`: one
square root per axis for the registry kernels, by the closed forms of the 3 or 4 weights;
the generic ``delta1d`` loop otherwise), so they stay exact adjoints.

``interpolate_face`` runs in parallel over chunks of markers. ``spread_face`` runs in
parallel too, although markers of one sphere (and of touching spheres) share cells: the
markers are coloured by x-slabs at least twice the stencil reach wide (see
:func:`slab_layout`), bucketed by slab with a stable counting sort, and the even slabs are
spread in parallel, then the odd ones. Slabs of one colour write disjoint x-planes and a
slab keeps its markers in their order, so the sum at every grid point is formed in the
same order whatever the thread count: the result is bit-for-bit independent of it.
``spread_face_serial`` is the one-thread loop over the markers in their order (the
fallback for x axes too short for two slabs; it equals ``spread_face`` to rounding).
Neither allocates a grid-sized array: the bucketing takes two (M,) index arrays per call.

The hot helpers take the geometry as scalars (array arguments in per-marker calls doubled
the cost), index fields with unsigned indices (no negative-index wraparound) and use
numba's numpy error model, so no ZeroDivisionError path sits inside a parallel loop. A
non-finite marker coordinate gives an empty stencil. The ``*_ref`` functions are the plain
numpy twins.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from saltation_cli.kernels.delta import (
    KERNEL_PESKIN4,
    KERNEL_ROMA3,
    delta1d,
    delta1d_np,
    half_width,
)
from saltation_cli.kernels.rows3 import add_rows, dot_rows

_MAXW = 6  # stencil points per axis (4 needed for peskin4, +slack at integer offsets)
_CHUNK = 256  # markers per task of the parallel interpolation
_SORT_CHUNKS = 64  # runs of markers of the parallel counting sort of spread_face


@njit(cache=True, error_model="numpy")
def _axis_stencil(x, stag, inv_h_a, kernel_id, periodic_a, length_a, n_stored, idx, wts):
    """Fill idx/wts with the stored indices and 1-D weights along one axis; return the count.

    ``x`` is the marker coordinate, ``stag`` the staggering s_a (0 or 1/2); zero weights
    are left out. ``idx`` is unsigned, so that indexing a field with it needs no
    negative-index wraparound. Scalars only (no array of the geometry): this is the hot
    path of both maps.
    """
    if periodic_a:
        x = x - length_a * math.floor(x / length_a)
    q = x * inv_h_a + stag  # fractional stored index of the marker
    if not (q > -1.0e15 and q < 1.0e15):  # nan/inf: no stencil (nor a loop over one)
        return 0
    if kernel_id == KERNEL_ROMA3:
        # support |r| < 3/2: the points i0 - 1, i0, i0 + 1 around the nearest index i0,
        # r = i0 - q in [-1/2, 1/2]; all three weights share sqrt(1 - 3 r^2)
        i0 = math.floor(q + 0.5)
        r = i0 - q
        root = math.sqrt(max(0.0, 1.0 - 3.0 * r * r))
        lo = i0 - 1
        npt = 3
        wts[0] = (2.0 + 3.0 * r - root) * (1.0 / 6.0)
        wts[1] = (1.0 + root) * (1.0 / 3.0)
        wts[2] = (2.0 - 3.0 * r - root) * (1.0 / 6.0)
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
        npt = min(math.floor(q + hw) - lo + 1, _MAXW)
        for j in range(npt):
            wts[j] = delta1d(kernel_id, lo + j - q)
    cnt = 0
    if periodic_a:
        n = n_stored - 2
        m = lo
        if m < 1 or m > n:  # the stencil starts across the seam (few markers)
            m = (m - 1) % n + 1
        for j in range(npt):
            w = wts[j]
            if w != 0.0:
                idx[cnt] = m
                wts[cnt] = w
                cnt += 1
            m += 1
            if m > n:
                m = 1
    else:
        for j in range(npt):
            w = wts[j]
            i = lo + j
            if w != 0.0 and i >= 0 and i < n_stored:
                idx[cnt] = i
                wts[cnt] = w
                cnt += 1
    return cnt


@njit(cache=True, error_model="numpy")
def _interpolate_run(field, component, markers, inv_h, kernel_id, periodic, lengths, out, j0, j1):
    """out[p] for the markers p in j0..j1-1."""
    ix = np.empty(_MAXW, np.uint64)
    iy = np.empty(_MAXW, np.uint64)
    iz = np.empty(_MAXW, np.uint64)
    wx = np.empty(_MAXW)
    wy = np.empty(_MAXW)
    wz = np.empty(_MAXW)
    # the geometry as scalars: array arguments in the per-marker calls cost twice the time
    sx = 0.0 if component == 0 else 0.5
    sy = 0.0 if component == 1 else 0.5
    sz = 0.0 if component == 2 else 0.5
    hx, hy, hz = inv_h[0], inv_h[1], inv_h[2]
    px, py, pz = periodic[0], periodic[1], periodic[2]
    lx, ly, lz = lengths[0], lengths[1], lengths[2]
    nsx, nsy, nsz = field.shape
    for p in range(j0, j1):
        nx = _axis_stencil(markers[p, 0], sx, hx, kernel_id, px, lx, nsx, ix, wx)
        ny = _axis_stencil(markers[p, 1], sy, hy, kernel_id, py, ly, nsy, iy, wy)
        nz = _axis_stencil(markers[p, 2], sz, hz, kernel_id, pz, lz, nsz, iz, wz)
        acc = 0.0
        for a in range(nx):
            for b in range(ny):
                wab = wx[a] * wy[b]
                for c in range(nz):
                    acc += wab * wz[c] * field[ix[a], iy[b], iz[c]]
        out[p] = acc


@njit(cache=True, parallel=True, error_model="numpy")
def interpolate_face(field, component, markers, inv_h, h, kernel_id, periodic, lengths, out):
    """out[l] = sum_i field[i] delta_h(x_i - X_l) dx dy dz for each marker l."""
    nm = markers.shape[0]
    for t in prange((nm + _CHUNK - 1) // _CHUNK):
        j0 = t * _CHUNK
        j1 = min(nm, j0 + _CHUNK)
        _interpolate_run(
            field, component, markers, inv_h, kernel_id, periodic, lengths, out, j0, j1
        )


@njit(cache=True, error_model="numpy")
def _spread_run(
    values, weights, component, markers, inv_h, kernel_id, periodic, lengths, out, order, j0, j1
):
    """Spread the markers order[j0..j1-1] (the markers j0..j1-1 if ``order`` is empty) into
    ``out``, one after the other."""
    ix = np.empty(_MAXW, np.uint64)
    iy = np.empty(_MAXW, np.uint64)
    iz = np.empty(_MAXW, np.uint64)
    wx = np.empty(_MAXW)
    wy = np.empty(_MAXW)
    wz = np.empty(_MAXW)
    sx = 0.0 if component == 0 else 0.5
    sy = 0.0 if component == 1 else 0.5
    sz = 0.0 if component == 2 else 0.5
    hx, hy, hz = inv_h[0], inv_h[1], inv_h[2]
    px, py, pz = periodic[0], periodic[1], periodic[2]
    lx, ly, lz = lengths[0], lengths[1], lengths[2]
    nsx, nsy, nsz = out.shape
    inv_vol = hx * hy * hz
    ordered = order.shape[0] > 0
    for j in range(j0, j1):
        p = order[j] if ordered else j
        nx = _axis_stencil(markers[p, 0], sx, hx, kernel_id, px, lx, nsx, ix, wx)
        ny = _axis_stencil(markers[p, 1], sy, hy, kernel_id, py, ly, nsy, iy, wy)
        nz = _axis_stencil(markers[p, 2], sz, hz, kernel_id, pz, lz, nsz, iz, wz)
        f = values[p] * weights[p] * inv_vol
        for a in range(nx):
            for b in range(ny):
                fab = f * wx[a] * wy[b]
                for c in range(nz):
                    out[ix[a], iy[b], iz[c]] += fab * wz[c]


@njit(cache=True)
def spread_face_serial(
    values, weights, component, markers, inv_h, h, kernel_id, periodic, lengths, out
):
    """:func:`spread_face` in one thread, over the markers in their order."""
    no_order = np.empty(0, np.int64)
    _spread_run(
        values, weights, component, markers, inv_h, kernel_id, periodic, lengths, out,
        no_order, 0, markers.shape[0],
    )  # fmt: skip


@njit(cache=True)
def slab_reach(kernel_id):
    """Cells R such that a marker with base cell k touches only x-indices in [k - R, k + R]:
    the stencil stays within ceil(half-width) of k (see :func:`marker_cell`), plus one cell
    of slack for rounding."""
    return math.ceil(half_width(kernel_id)) + 1


@njit(cache=True)
def slab_layout(n_stored, periodic_x, kernel_id):
    """(number of x-slabs, index span) of the coloured spreading; under 2 slabs: serial.

    The span is the n unknowns of a periodic x axis (base cells taken mod n) or the n + 2
    stored indices of a wall axis. Slab s holds the base cells k with
    ``k * nslab // span == s``: the widths differ by at most one and are at least 2 R
    (:func:`slab_reach`), so the x-index ranges [start - R, end + R] of slabs two apart are
    disjoint. A periodic axis gets an even slab count (an odd count is cut by one and its
    cells shared out), so that the last slab and slab 0, neighbours across the seam, have
    different colours and every colour is a set of pairwise separated slabs.
    """
    span = n_stored - 2 if periodic_x else n_stored
    nslab = span // (2 * slab_reach(kernel_id))
    if periodic_x and nslab % 2 == 1:
        nslab -= 1
    return nslab, span


@njit(cache=True, error_model="numpy")
def marker_cell(x, stag_x, inv_h_x, periodic_x, length_x, span):
    """The base cell k of a marker at x, from the same wrap and fractional index q as
    :func:`_axis_stencil`: ``k = floor(q) - 1 mod n`` (the 0-based unknown) on a periodic
    axis, ``k = floor(q)`` clipped to the stored range 0..span-1 otherwise. The stencil
    touches only x-indices within ``ceil(half-width)`` of k, cyclically on a periodic axis
    (in the 0-based unknowns, i.e. stored index - 1), clipped otherwise."""
    if periodic_x:
        x = x - length_x * math.floor(x / length_x)
    q = x * inv_h_x + stag_x
    if not (q > -1.0e15 and q < 1.0e15):  # nan/inf: such a marker touches nothing
        return 0
    k = math.floor(q)
    if periodic_x:
        k -= 1
        if k < 0 or k >= span:
            k = k % span
    elif k < 0:
        k = 0
    elif k > span - 1:
        k = span - 1
    return k


@njit(cache=True)
def _colour_parts(start, nslab, colour, part):
    """Split the slabs colour, colour + 2, ... into parts of equal marker shares.

    Part w takes the slabs whose marker-count midpoints fall in the fraction w/ncs ..
    (w+1)/ncs of the colour's markers (written into ``part``); returns ncs, or 0 when the
    colour has no markers.
    """
    ncs = (nslab - colour + 1) // 2
    total = 0
    for t in range(ncs):
        total += start[colour + 2 * t + 1] - start[colour + 2 * t]
    if total == 0:
        return 0
    before = 0
    for t in range(ncs):
        s = colour + 2 * t
        cnt = start[s + 1] - start[s]
        part[s] = min(((2 * before + cnt) * ncs) // (2 * total), ncs - 1)
        before += cnt
    return ncs


@njit(cache=True, parallel=True, error_model="numpy")
def spread_face(values, weights, component, markers, inv_h, h, kernel_id, periodic, lengths, out):
    """out[i] += sum_l values[l] weights[l] delta_h(x_i - X_l), in parallel over x-slabs.

    Deterministic: the result does not depend on the number of threads (see the module
    docstring); it equals :func:`spread_face_serial` to rounding.
    """
    nm = markers.shape[0]
    nslab, span = slab_layout(out.shape[0], periodic[0], kernel_id)
    if nslab < 2:
        spread_face_serial(
            values, weights, component, markers, inv_h, h, kernel_id, periodic, lengths, out
        )
        return
    stag_x = 0.0 if component == 0 else 0.5
    cell_slab = np.empty(span, np.int64)  # slab s holds the base cells k * nslab // span == s
    for k in range(span):
        cell_slab[k] = (k * nslab) // span
    # stable counting sort of the markers by slab, in parallel over _SORT_CHUNKS runs of
    # markers: order[start[s]:start[s + 1]] is slab s, its markers in their order (the
    # output of a stable sort is unique, so it does not depend on the chunking either)
    nch = min(_SORT_CHUNKS, nm)
    slab = np.empty(nm, np.int64)
    offset = np.zeros((nch, nslab), np.int64)
    for ch in prange(nch):
        for p in range(ch * nm // nch, (ch + 1) * nm // nch):
            sp = cell_slab[
                marker_cell(markers[p, 0], stag_x, inv_h[0], periodic[0], lengths[0], span)
            ]
            slab[p] = sp
            offset[ch, sp] += 1
    start = np.zeros(nslab + 1, np.int64)
    run = 0
    for s in range(nslab):  # slab-major, then chunk: offset[ch, s] is where chunk ch writes
        start[s] = run
        for ch in range(nch):
            cnt = offset[ch, s]
            offset[ch, s] = run
            run += cnt
    start[nslab] = run
    order = np.empty(nm, np.int64)
    for ch in prange(nch):
        for p in range(ch * nm // nch, (ch + 1) * nm // nch):
            sp = slab[p]
            order[offset[ch, sp]] = p
            offset[ch, sp] += 1
    part = np.empty(nslab, np.int64)
    for colour in range(2):
        # equal marker shares per part (_colour_parts), so the static schedule of the
        # prange balances the threads; any split gives the same sums, as the slabs of a
        # colour write disjoint x-planes
        ncs = _colour_parts(start, nslab, colour, part)
        if ncs == 0:
            continue
        for w in prange(ncs):
            for t in range(ncs):
                s = colour + 2 * t
                if part[s] == w and start[s + 1] > start[s]:
                    _spread_run(
                        values, weights, component, markers, inv_h, kernel_id, periodic,
                        lengths, out, order, start[s], start[s + 1],
                    )  # fmt: skip


# ----------------------------------------------------------------------------------------
# numpy reference twins: full-axis weight vectors, minimum-image distance on periodic axes


def _axis_weights_ref(x, a, component, h, kernel_id, periodic, lengths, n_stored):
    """1-D weights over ALL stored indices 0..n_stored-1 along axis a (zeros on ghosts of
    periodic axes)."""
    n = n_stored - 2
    s = 0.0 if a == component else 0.5
    i = np.arange(n_stored, dtype=float)
    r = i - (x / h[a] + s)
    if periodic[a]:
        r = r - n * np.round(r / n)
        w = delta1d_np(kernel_id, r)
        w[0] = 0.0
        w[-1] = 0.0
        return w
    return delta1d_np(kernel_id, r)


def interpolate_face_ref(field, component, markers, h, kernel_id, periodic, lengths):
    """numpy twin of :func:`interpolate_face`; returns the (M,) marker values."""
    out = np.empty(len(markers))
    for p, x in enumerate(np.asarray(markers, dtype=float)):
        w = [
            _axis_weights_ref(x[a], a, component, h, kernel_id, periodic, lengths, field.shape[a])
            for a in range(3)
        ]
        out[p] = np.einsum("i,j,k,ijk->", w[0], w[1], w[2], field)
    return out


def spread_face_ref(values, weights, component, markers, h, kernel_id, periodic, lengths, out):
    """numpy twin of :func:`spread_face`; adds into ``out`` in place."""
    vol = float(h[0] * h[1] * h[2])
    for p, x in enumerate(np.asarray(markers, dtype=float)):
        w = [
            _axis_weights_ref(x[a], a, component, h, kernel_id, periodic, lengths, out.shape[a])
            for a in range(3)
        ]
        out += (values[p] * weights[p] / vol) * np.einsum("i,j,k->ijk", w[0], w[1], w[2])
    return out


# ----------------------------------------------------------------------------------------
# precomputed stencils and the fused three-component kernels of the direct forcing
#
# A marker's stencil along axis a depends only on its coordinate and the staggering s_a;
# component c uses the face staggering (s = 0) along a == c and the centre one (s = 1/2)
# along the others, so six 1-D stencils per marker serve all three components. They are
# built with :func:`_axis_stencil` (the routine of the single-component maps, hence the same
# indices and weights) into ``idx`` (M, 6, W) uint32, ``wts`` (M, 6, W) and ``cnt`` (M, 6)
# int64, row ``2 a + t`` for axis a and staggering t (0 face, 1 centre), W the kernel's
# point count (:func:`stencil_width`). The fused kernels read them instead of recomputing
# the weights in every map. The spreading keeps the x-slab colouring of
# :func:`spread_face`, with one slab per marker for all three components: the base cell of
# the centre staggering (:func:`marker_cell`); the face stencil along x sits half a cell
# lower and stays within [k - R, k + R] of it too (R of :func:`slab_reach` has a cell of
# slack), so the colouring stays race-free. ``order``/``start`` (the stable counting sort
# of the markers by slab) are built with the stencils (:func:`stencil_slabs`).


@njit(cache=True)
def stencil_width(kernel_id):
    """Points per axis kept in the precomputed stencils (3 roma3, 4 peskin4, else _MAXW)."""
    if kernel_id == KERNEL_ROMA3:
        return 3
    if kernel_id == KERNEL_PESKIN4:
        return 4
    return _MAXW


@njit(cache=True, error_model="numpy", inline="always")
def _fill_axis(p, a, x, inv_h_a, kernel_id, periodic_a, length_a, n_stored, idx, wts, cnt, ii, ww):
    """Rows 2 a (face) and 2 a + 1 (centre) of marker p from its coordinate x along axis a:
    the indices and weights of :func:`_axis_stencil`; roma3 has an inline path (one wrap
    for both staggerings, no scratch copies), near a wall or for other kernels the routine
    itself is called."""
    width = idx.shape[2]
    if periodic_a:
        x = x - length_a * math.floor(x / length_a)
    for s in range(2):
        row = 2 * a + s
        q = x * inv_h_a + 0.5 * s
        # inside, the stencil i0 - 1 .. i0 + 1 needs neither wrap nor clipping
        fast = kernel_id == KERNEL_ROMA3 and q > 2.0 and q < n_stored - 3.0
        if fast:
            i0 = math.floor(q + 0.5)
            r = i0 - q
            root = math.sqrt(max(0.0, 1.0 - 3.0 * r * r))
            w0 = (2.0 + 3.0 * r - root) * (1.0 / 6.0)
            w1 = (1.0 + root) * (1.0 / 3.0)  # >= 1/3
            w2 = (2.0 - 3.0 * r - root) * (1.0 / 6.0)
            m = i0 - 1
            if w0 != 0.0 and w2 != 0.0:  # the common case: straight stores
                idx[p, row, 0] = m
                idx[p, row, 1] = m + 1
                idx[p, row, 2] = m + 2
                wts[p, row, 0] = w0
                wts[p, row, 1] = w1
                wts[p, row, 2] = w2
                c = 3
            else:  # a marker on a half index: zero weights are left out
                c = 0
                if w0 != 0.0:
                    idx[p, row, c] = m
                    wts[p, row, c] = w0
                    c += 1
                idx[p, row, c] = m + 1
                wts[p, row, c] = w1
                c += 1
                if w2 != 0.0:
                    idx[p, row, c] = m + 2
                    wts[p, row, c] = w2
                    c += 1
        else:
            # x is wrapped already: the wrap in _axis_stencil leaves it unchanged
            c = min(_axis_stencil(x, 0.5 * s, inv_h_a, kernel_id, periodic_a, length_a,
                                  n_stored, ii, ww), width)  # fmt: skip
            for j in range(c):
                idx[p, row, j] = ii[j]
                wts[p, row, j] = ww[j]
        cnt[p, row] = c
        for j in range(c, width):
            idx[p, row, j] = 0
            wts[p, row, j] = 0.0


@njit(cache=True, error_model="numpy")
def build_stencils(markers, inv_h, kernel_id, periodic, lengths, shape, idx, wts, cnt, j0):
    """Fill the stencils of the markers j0..M-1 (rows ``2 a + t``, see above).

    ``shape`` (3,) int64: the stored sizes (n + 2) of the velocity components. Serial: it
    runs once per marker set (the moving markers are refreshed by :func:`refresh_markers`),
    and a parallel loop would cost seconds more to compile on a first run."""
    ii = np.empty(_MAXW, np.uint64)
    ww = np.empty(_MAXW)
    for p in range(j0, markers.shape[0]):
        for a in range(3):
            _fill_axis(
                p, a, markers[p, a], inv_h[a], kernel_id, periodic[a], lengths[a],
                shape[a], idx, wts, cnt, ii, ww,
            )  # fmt: skip


@njit(cache=True, error_model="numpy")
def _refresh_run(
    centres, velocity, omega, owner, offsets, inv_h, kernel_id, periodic, lengths, shape,
    positions, target, idx, wts, cnt, p0, p1,
):  # fmt: skip
    """:func:`refresh_markers` of the markers p0..p1-1 (one thread's share: a function of
    its own, which the parallel loop calls, compiles in a fraction of the time inlined)."""
    ii = np.empty(_MAXW, np.uint64)
    ww = np.empty(_MAXW)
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
            _fill_axis(
                p, a, x, inv_h[a], kernel_id, periodic[a], lengths[a], shape[a], idx,
                wts, cnt, ii, ww,
            )  # fmt: skip


@njit(cache=True, parallel=True, error_model="numpy")
def refresh_markers(
    centres, velocity, omega, owner, offsets, j0, inv_h, kernel_id, periodic, lengths,
    shape, positions, target, idx, wts, cnt,
):  # fmt: skip
    """Markers j0..M-1 of rigid spheres: positions ``x_p + r_l`` (wrapped into [0, L) on
    periodic axes), target velocities ``u_p + omega_p x r_l`` and their stencils."""
    nm = positions.shape[0]
    nchunk = (nm - j0 + _CHUNK - 1) // _CHUNK
    for t in prange(nchunk):
        # int64 bounds: the parallel lowering types t as uint64 (a second signature)
        p0 = np.int64(j0 + t * _CHUNK)
        p1 = np.int64(min(nm, p0 + _CHUNK))
        _refresh_run(
            centres, velocity, omega, owner, offsets, inv_h, kernel_id, periodic, lengths,
            shape, positions, target, idx, wts, cnt, p0, p1,
        )  # fmt: skip


@njit(cache=True, error_model="numpy", inline="always")
def _row_cell(x, inv_h_a, ncell):
    """floor(x / h) clipped to 0..ncell-1 (0 for a non-finite x): a sort key only."""
    q = x * inv_h_a
    if not (q >= 0.0):  # negative or nan
        return 0
    if q >= ncell - 1:
        return ncell - 1
    return int(q)


@njit(cache=True, parallel=True, error_model="numpy")
def stencil_slabs(markers, inv_h, kernel_id, periodic, lengths, n_stored_x, order, start):
    """Sort of the markers by x-slab of the fused spreading (the slab of the x base cell of
    :func:`marker_cell`, centre staggering), within a slab by cell ``floor(x / h)`` (x,
    then y, then z); returns nslab.

    ``order`` (M,) receives the markers slab by slab (the processing order of the fused
    kernels: a sweep over the cells, fixed and moving markers together, so that markers
    with the same centre stencils follow each other and the grid rows they share stay in
    cache), ``start`` (at least nslab + 1) the slab offsets; nslab < 2 means: spread
    serially (one slab of all markers, in this order too). Two stable counting sorts, by
    (y, z) cell and then by (slab, x cell): the order is unique, whatever the thread count
    (the keys are computed in parallel, the counting is serial).
    """
    nm = markers.shape[0]
    nslab, span = slab_layout(n_stored_x, periodic[0], kernel_id)
    if nslab < 2:
        nslab = 1
    ny = int(lengths[1] * inv_h[1]) + 2
    nz = int(lengths[2] * inv_h[2]) + 2
    nx = span + 2  # x cells 0..span+1 (a base cell k covers the x cells k and k + 1)
    slab_base = np.empty(span, np.int64)  # slab s holds the base cells k * nslab // span == s
    for k in range(span):
        slab_base[k] = ((k * nslab) // span) * nx
    key_yz = np.empty(nm, np.int32)
    key_sx = np.empty(nm, np.int32)
    for t in prange((nm + _CHUNK - 1) // _CHUNK):
        for p in range(t * _CHUNK, min(nm, (t + 1) * _CHUNK)):
            y = _row_cell(markers[p, 1], inv_h[1], ny)
            key_yz[p] = y * nz + _row_cell(markers[p, 2], inv_h[2], nz)
            k = marker_cell(markers[p, 0], 0.5, inv_h[0], periodic[0], lengths[0], span)
            key_sx[p] = slab_base[k] + _row_cell(markers[p, 0], inv_h[0], nx)
    count = np.zeros(max(ny * nz, nslab * nx) + 1, np.int32)
    for p in range(nm):
        count[key_yz[p] + 1] += 1
    for k in range(ny * nz):
        count[k + 1] += count[k]
    by_yz = np.empty(nm, np.int32)
    sx_by_yz = np.empty(nm, np.int32)  # key_sx in the order of by_yz (read in sequence)
    for p in range(nm):
        j = count[key_yz[p]]
        count[key_yz[p]] = j + 1
        by_yz[j] = p
        sx_by_yz[j] = key_sx[p]
    count[:] = 0
    for p in range(nm):
        count[key_sx[p] + 1] += 1
    for k in range(nslab * nx):
        count[k + 1] += count[k]
    for s in range(nslab):
        start[s] = count[s * nx]
    start[nslab] = nm
    for j in range(nm):
        k = sx_by_yz[j]
        order[count[k]] = by_yz[j]
        count[k] += 1
    return nslab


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


@njit(cache=True, error_model="numpy")
def _interpolate_roma3(flat, sc, sx, sy, idx, wts, p):
    """(U_0, U_1, U_2) of a marker of :func:`_fast_roma3`, in 4-lane rows: the products of
    :func:`_interpolate_rows`, each z lane summed over the rows, then the lanes."""
    c0, c1, c2 = _roma3_stencil(sc, sx, sy, idx, wts, p)
    u0 = dot_rows(flat, c0[0], _weights9(1.0, c0[1], c0[2]), c0[3])
    u1 = dot_rows(flat, c1[0], _weights9(1.0, c1[1], c1[2]), c1[3])
    u2 = dot_rows(flat, c2[0], _weights9(1.0, c2[1], c2[2]), c2[3])
    return u0, u1, u2


@njit(cache=True, error_model="numpy", inline="always")
def _slip_marker(flat, sc, sx, sy, nsz, idx, wts, cnt, target, inv_dt, force, p):
    """U_c of marker p (three components), ``force[p]`` and the Euclidean slip returned."""
    if _fast_roma3(idx, cnt, p, nsz):
        u0, u1, u2 = _interpolate_roma3(flat, sc, sx, sy, idx, wts, p)
    else:
        u0 = _interpolate_rows(flat, np.uint64(0), sx, sy, idx, wts, cnt, p, 0, 3, 5)
        u1 = _interpolate_rows(flat, sc, sx, sy, idx, wts, cnt, p, 1, 2, 5)
        u2 = _interpolate_rows(flat, sc + sc, sx, sy, idx, wts, cnt, p, 1, 3, 4)
    d0 = target[p, 0] - u0
    d1 = target[p, 1] - u1
    d2 = target[p, 2] - u2
    force[p, 0] = d0 * inv_dt
    force[p, 1] = d1 * inv_dt
    force[p, 2] = d2 * inv_dt
    return math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)


@njit(cache=True, error_model="numpy")
def _slip_run(vel, idx, wts, cnt, target, inv_dt, force, order, j0, j1):
    """:func:`interpolate_slip` of the markers order[j0..j1-1] (None: j0..j1-1); returns
    their max slip. One thread's share, a function of its own: inlined in the parallel
    loop it took seconds longer to compile."""
    flat = vel.reshape(-1)
    sc = np.uint64(vel.shape[1] * vel.shape[2] * vel.shape[3])
    sx = np.uint64(vel.shape[2] * vel.shape[3])
    sy = np.uint64(vel.shape[3])
    nsz = vel.shape[3]
    smax = 0.0
    for j in range(j0, j1):
        p = j if order is None else order[j]
        ss = _slip_marker(flat, sc, sx, sy, nsz, idx, wts, cnt, target, inv_dt, force, p)
        if ss > smax or ss != ss:  # a nan stays
            smax = ss
    return smax


@njit(cache=True, parallel=True, error_model="numpy")
def interpolate_slip(vel, idx, wts, cnt, target, inv_dt, force, chunk_max, order=None):
    """All three components at every marker in one pass, and the direct-forcing update.

    ``U_c`` as :func:`interpolate_face` (the same sums in the same order), then the slip
    ``V - U`` and the marker force ``force[l, c] = (target[l, c] - U_c) * inv_dt``;
    ``chunk_max`` (ceil(M / _CHUNK),) receives the max Euclidean slip of each chunk of
    markers (the caller takes the max: independent of the thread count). The markers are
    visited in ``order`` (e.g. the cell order of :func:`stencil_slabs`; None: 0..M-1):
    markers sorted by cell make it several times faster (cache); the values do not depend
    on the order.

    The field is read through its flat view with unsigned offsets (no negative-index
    wraparound per load). A marker with full 3-point rows and no z wrap
    (:func:`_fast_roma3`: all but a few markers of the 3-point kernel) takes an unrolled
    path that forms the three components' sums side by side, each over z-contiguous rows;
    each sum keeps the terms and the order of the general loop, so the result is the same
    to the bit.
    """
    nm = target.shape[0]
    for t in prange((nm + _CHUNK - 1) // _CHUNK):
        j0 = np.int64(t * _CHUNK)  # int64: the parallel lowering types t as uint64
        j1 = np.int64(min(nm, j0 + _CHUNK))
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
def _spread_stencil_run(
    force, weights, dt, idx, wts, cnt, inv_vol, vel, force_out, with_out, total, order, j0, j1
):
    """Spread the markers order[j0..j1-1] of all three components, one after the other;
    ``total`` += force (the markers' sums over the sweeps). Through the flat views with
    unsigned offsets, unrolled for the markers of :func:`_fast_roma3`."""
    flat = vel.reshape(-1)
    flat_out = force_out.reshape(-1)
    sc = np.uint64(vel.shape[1] * vel.shape[2] * vel.shape[3])
    sx = np.uint64(vel.shape[2] * vel.shape[3])
    sy = np.uint64(vel.shape[3])
    zero = np.uint64(0)
    sc2 = sc + sc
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
            _spread_rows(flat, zero, sx, sy, idx, wts, cnt, p, 0, 3, 5, v0)
            _spread_rows(flat, sc, sx, sy, idx, wts, cnt, p, 1, 2, 5, v1)
            _spread_rows(flat, sc2, sx, sy, idx, wts, cnt, p, 1, 3, 4, v2)
            if with_out:
                _spread_rows(flat_out, zero, sx, sy, idx, wts, cnt, p, 0, 3, 5, f0 * wv * inv_vol)
                _spread_rows(flat_out, sc, sx, sy, idx, wts, cnt, p, 1, 2, 5, f1 * wv * inv_vol)
                _spread_rows(flat_out, sc2, sx, sy, idx, wts, cnt, p, 1, 3, 4, f2 * wv * inv_vol)


@njit(cache=True, parallel=True, error_model="numpy")
def spread_stencils(
    force, weights, dt, idx, wts, cnt, inv_h, vel, force_out, with_out, total, order, start,
    nslab,
):  # fmt: skip
    """vel[c] += dt f_c, f_c[i] = sum_l force[l, c] weights[l] delta_h(x_i - X_l), for the
    three components in one pass; also ``force_out[c] += f_c`` when ``with_out`` and
    ``total += force``. Slab-coloured as :func:`spread_face` (``order``, ``start``, ``nslab``
    of :func:`stencil_slabs`; nslab < 2: serial), so bit-for-bit independent of the thread
    count; per component it equals :func:`spread_face` of ``force[:, c] * dt`` to rounding.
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
        ncs = _colour_parts(start, nslab, colour, part)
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
