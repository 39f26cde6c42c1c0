"""Reference maps of the immersed boundary method, for the tests: one velocity component
at a time, in numba (:func:`interpolate_face`, :func:`spread_face`, :func:`spread_face_serial`)
and in plain numpy (the ``*_ref`` twins). No production path uses them; the fused kernels
of :mod:`~saltation_cli.kernels.ibm.transfer` equal them (the interpolation to the bit,
the spreading to rounding) and the tests check it.

Arguments shared by the maps:

- ``field`` is ONE velocity component ``vel[c]``, shape (nx+2g, ny+2g, nz+2g) with g
  ghost layers (g taken from the shape and the box: ``_ghost_shift``); ``component`` is
  c, which fixes the staggering (:mod:`~saltation_cli.kernels.ibm.stencils`). On a
  periodic axis the interpolation reads the ghosts (fill them first) and the spreading
  writes into them (accumulate them after), as in production.
- ``markers`` (M, 3) absolute positions; ``inv_h``, ``h`` (3,) spacings and inverses;
  ``kernel_id`` from ``delta.KERNELS``; ``periodic`` (3,) bool; ``lengths`` (3,) domain
  lengths (used to wrap markers on periodic axes).

Both build each marker's stencil with the production routine
(:func:`.stencils._axis_stencil`), so they stay exact adjoints;
``spread_face`` keeps the x-slab colouring of :mod:`~saltation_cli.kernels.ibm.slabs`
(bit-for-bit independent of the thread count), ``spread_face_serial`` is the one-thread
loop over the markers in their order.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from saltation_cli.kernels.delta import delta1d_np
from saltation_cli.kernels.ibm.slabs import colour_parts, marker_cell, slab_layout
from saltation_cli.kernels.ibm.stencils import CHUNK, MAXW, _axis_stencil

_SORT_CHUNKS = 64  # runs of markers of the parallel counting sort of spread_face


@njit(cache=True, inline="always")
def _cells(length, inv_h):
    """The interior cells n of an axis of ``length``."""
    return math.floor(length * inv_h + 0.5)


@njit(cache=True, inline="always")
def _ghost_shift(n_stored, length, inv_h):
    """g - 1 for a stored axis of ``n_stored`` = n + 2 g entries over ``length``."""
    return (n_stored - _cells(length, inv_h)) // 2 - 1


@njit(cache=True, error_model="numpy")
def _interpolate_run(field, component, markers, inv_h, kernel_id, periodic, lengths, out, j0, j1):
    """out[p] for the markers p in j0..j1-1."""
    ix = np.empty(MAXW, np.uint64)
    iy = np.empty(MAXW, np.uint64)
    iz = np.empty(MAXW, np.uint64)
    wx = np.empty(MAXW)
    wy = np.empty(MAXW)
    wz = np.empty(MAXW)
    # the geometry as scalars: array arguments in the per-marker calls cost twice the time
    sx = 0.0 if component == 0 else 0.5
    sy = 0.0 if component == 1 else 0.5
    sz = 0.0 if component == 2 else 0.5
    hx, hy, hz = inv_h[0], inv_h[1], inv_h[2]
    px, py, pz = periodic[0], periodic[1], periodic[2]
    lx, ly, lz = lengths[0], lengths[1], lengths[2]
    nsx, nsy, nsz = field.shape
    gx = _ghost_shift(nsx, lx, hx)
    gy = _ghost_shift(nsy, ly, hy)
    gz = _ghost_shift(nsz, lz, hz)
    for p in range(j0, j1):
        nx = _axis_stencil(markers[p, 0], sx, hx, kernel_id, px, lx, nsx, gx, ix, wx)
        ny = _axis_stencil(markers[p, 1], sy, hy, kernel_id, py, ly, nsy, gy, iy, wy)
        nz = _axis_stencil(markers[p, 2], sz, hz, kernel_id, pz, lz, nsz, gz, iz, wz)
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
    for t in prange((nm + CHUNK - 1) // CHUNK):
        j0 = t * CHUNK
        j1 = min(nm, j0 + CHUNK)
        _interpolate_run(
            field, component, markers, inv_h, kernel_id, periodic, lengths, out, j0, j1
        )


@njit(cache=True, error_model="numpy")
def _spread_run(
    values, weights, component, markers, inv_h, kernel_id, periodic, lengths, out, order, j0, j1
):
    """Spread the markers order[j0..j1-1] (the markers j0..j1-1 if ``order`` is empty) into
    ``out``, one after the other."""
    ix = np.empty(MAXW, np.uint64)
    iy = np.empty(MAXW, np.uint64)
    iz = np.empty(MAXW, np.uint64)
    wx = np.empty(MAXW)
    wy = np.empty(MAXW)
    wz = np.empty(MAXW)
    sx = 0.0 if component == 0 else 0.5
    sy = 0.0 if component == 1 else 0.5
    sz = 0.0 if component == 2 else 0.5
    hx, hy, hz = inv_h[0], inv_h[1], inv_h[2]
    px, py, pz = periodic[0], periodic[1], periodic[2]
    lx, ly, lz = lengths[0], lengths[1], lengths[2]
    nsx, nsy, nsz = out.shape
    gx = _ghost_shift(nsx, lx, hx)
    gy = _ghost_shift(nsy, ly, hy)
    gz = _ghost_shift(nsz, lz, hz)
    inv_vol = hx * hy * hz
    ordered = order.shape[0] > 0
    for j in range(j0, j1):
        p = order[j] if ordered else j
        nx = _axis_stencil(markers[p, 0], sx, hx, kernel_id, px, lx, nsx, gx, ix, wx)
        ny = _axis_stencil(markers[p, 1], sy, hy, kernel_id, py, ly, nsy, gy, iy, wy)
        nz = _axis_stencil(markers[p, 2], sz, hz, kernel_id, pz, lz, nsz, gz, iz, wz)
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
    # np.int64: a literal 0 would compile a second signature
    _spread_run(
        values, weights, component, markers, inv_h, kernel_id, periodic, lengths, out,
        no_order, np.int64(0), markers.shape[0],
    )  # fmt: skip


@njit(cache=True, parallel=True, error_model="numpy")
def spread_face(values, weights, component, markers, inv_h, h, kernel_id, periodic, lengths, out):
    """out[i] += sum_l values[l] weights[l] delta_h(x_i - X_l), in parallel over x-slabs.

    Deterministic: the result does not depend on the number of threads (see the module
    docstring); it equals :func:`spread_face_serial` to rounding.
    """
    nm = markers.shape[0]
    # the slabs are laid out on the one-ghost layout's n + 2 stored x indices
    nslab, span = slab_layout(_cells(lengths[0], inv_h[0]) + 2, periodic[0], kernel_id)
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
        # equal marker shares per part (colour_parts), so the static schedule of the
        # prange balances the threads; any split gives the same sums, as the slabs of a
        # colour write disjoint x-planes
        ncs = colour_parts(start, nslab, colour, part)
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
# numpy reference twins: full-axis weight vectors over the stored indices, ghosts included


def _axis_weights_ref(x, a, component, h, kernel_id, periodic, lengths, n_stored):
    """1-D weights over ALL stored indices 0..n_stored-1 along axis a (g ghost layers:
    stored index i sits at (i - g + 1 - s) h); on a periodic axis the marker is taken into
    [0, L) and its weights reach into the ghosts; on a wall axis they are clipped to the
    one-ghost layout's stored indices g - 1 .. g + n."""
    n = round(lengths[a] / h[a])
    shift = (n_stored - n) // 2 - 1
    s = 0.0 if a == component else 0.5
    if periodic[a]:
        x = x - lengths[a] * np.floor(x / lengths[a])
    i = np.arange(n_stored, dtype=float)
    r = (i - shift) - (x / h[a] + s)
    w = delta1d_np(kernel_id, r)
    if not periodic[a]:  # clipped to the one-ghost layout's stored range
        w[:shift] = 0.0
        w[n_stored - shift :] = 0.0
    return w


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
