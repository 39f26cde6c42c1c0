"""The x-slab colouring that makes the parallel spreading race-free and deterministic.

Markers of one sphere (and of touching spheres) share grid cells, so spreading cannot
simply run in parallel over markers. They are coloured by x-slabs at least twice the
stencil reach wide (:func:`slab_layout`), bucketed by slab with a stable counting sort
(:func:`stencil_slabs`), and the even slabs are spread in parallel, then the odd ones
(:func:`colour_parts` shares a colour's slabs among the threads). Slabs of one colour
write disjoint x-planes and a slab keeps its markers in their order, so the sum at every
grid point is formed in the same order whatever the thread count: the result is
bit-for-bit independent of it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from saltation_cli.kernels.delta import half_width
from saltation_cli.kernels.ibm.stencils import CHUNK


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
    :func:`.stencils._axis_stencil`: ``k = floor(q) - 1 mod n`` (the 0-based unknown) on a periodic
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
def colour_parts(start, nslab, colour, part):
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


@njit(cache=True, error_model="numpy", inline="always")
def _row_cell(x, inv_h_a, ncell):
    """floor(x / h) clipped to 0..ncell-1 (0 for a non-finite x): a sort key only."""
    q = x * inv_h_a
    if not (q >= 0.0):  # negative or nan
        return 0
    if q >= ncell - 1:
        return ncell - 1
    return int(q)


@njit(cache=True)
def _sort_by_slab(slab, nslab, order, start):
    """``order`` = the markers by their ``slab``, stable; ``start`` the slab offsets;
    returns nslab."""
    nm = slab.shape[0]
    count = np.zeros(nslab + 1, np.int64)
    for p in range(nm):
        count[slab[p] + 1] += 1
    for s in range(nslab):
        count[s + 1] += count[s]
    for s in range(nslab + 1):
        start[s] = count[s]
    for p in range(nm):
        s = slab[p]
        order[count[s]] = p
        count[s] += 1
    return nslab


@njit(cache=True, parallel=True, error_model="numpy")
def stencil_slabs(
    markers, inv_h, kernel_id, periodic, lengths, n_stored_x, order, start, by_cell
):  # fmt: skip
    """Sort of the markers by x-slab of the fused spreading (the slab of the x base cell of
    :func:`marker_cell`, centre staggering); returns nslab.

    ``order`` (M,) receives the markers slab by slab (the processing order of the fused
    kernels), ``start`` (at least nslab + 1) the slab offsets; nslab < 2 means: spread
    serially (one slab of all markers). Within a slab the markers keep their storage
    order, or with ``by_cell`` are sorted by cell ``floor(x / h)`` (x, then y, then z), so
    that markers with the same centre stencils follow each other and the grid rows they
    share stay in cache. The forcing visits in storage order (``by_cell`` False) markers
    stored in the ``by_cell`` order (the couplings lay them out so): their stencil rows
    are then read in sequence, whatever the cells the moving ones have reached since.
    Stable counting sorts (by (y, z) cell, then by (slab, x cell); by slab alone without
    ``by_cell``): the order is unique, whatever the thread count (the keys are computed in
    parallel, the counting is serial).
    """
    nm = markers.shape[0]
    nslab, span = slab_layout(n_stored_x, periodic[0], kernel_id)
    if nslab < 2:
        nslab = 1
    ny = int(lengths[1] * inv_h[1]) + 2
    nz = int(lengths[2] * inv_h[2]) + 2
    nx = span + 2  # x cells 0..span+1 (a base cell k covers the x cells k and k + 1)
    slab_of = np.empty(span, np.int64)  # slab s holds the base cells k * nslab // span == s
    for k in range(span):
        slab_of[k] = (k * nslab) // span
    key_yz = np.empty(nm if by_cell else 0, np.int32)
    key_sx = np.empty(nm, np.int32)  # the slab, with by_cell slab * nx + x cell
    for t in prange((nm + CHUNK - 1) // CHUNK):
        for p in range(t * CHUNK, min(nm, (t + 1) * CHUNK)):
            k = marker_cell(markers[p, 0], 0.5, inv_h[0], periodic[0], lengths[0], span)
            if by_cell:
                y = _row_cell(markers[p, 1], inv_h[1], ny)
                key_yz[p] = y * nz + _row_cell(markers[p, 2], inv_h[2], nz)
                key_sx[p] = slab_of[k] * nx + _row_cell(markers[p, 0], inv_h[0], nx)
            else:
                key_sx[p] = slab_of[k]
    if not by_cell:
        return _sort_by_slab(key_sx, nslab, order, start)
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
