"""The forcing's sweeps fused into one pass over the field (numba): a wavefront over x-slabs.

:func:`~saltation_cli.particles.ibm.direct_forcing` sweeps K times over all markers:
interpolation (the slip), then spreading (the forcing), then the wall ghosts refilled.
On a bed the band of rows the markers reach is tens of MB: each sweep streams it from
memory again. Here the sweeps run skewed over the x-slabs of
:mod:`~saltation_cli.kernels.ibm.slabs` instead (temporal blocking), so that a slab's
rows are read by all its sweeps while they are still in cache, and the result is the same
as the sweeps one after the other (Jacobi: every interpolation of sweep k sees every
spreading of sweep k - 1 and none of sweep k), to rounding: only the order in which the
spreadings of neighbouring slabs add into a grid point differs.

Dependencies. A marker of slab s reads and writes only x-planes of slabs s - 1 .. s + 1
(the slabs are at least twice the stencil reach wide), so with I_k(s) the interpolation
and S_k(s) the spreading of sweep k over slab s, the only constraints are, for
|s - s'| <= 1: I_k(s) after S_j(s') for j < k, and before S_j(s') for j >= k.

Schedule (:func:`fused_schedule`). The periodic ring of nslab slabs is cut into ``nreg``
regions [a, b) (a power of two) of at least 4 S + 1 slabs (S the interpolation stages:
K, or K + 1 when the slip after the last sweep is measured). Phase 1: every region runs,
on its own thread, a trapezoid: I_k over [a + 2k, b - 2k), S_k over
[a + 2k + 1, b - 2k - 1), in the wavefront order of ticks t = 0, 1, ...: for
k = 0 .. S - 1, I_k(a + t - 2k), then S_k(a + t - 2k - 1) (the skew of 2 slabs a sweep
is the least the constraints allow: within a tick, S_{k-1} of the slab after comes before
I_k). Phase 2: around every region boundary a, the rest, I_k over [a - 2k, a + 2k) and
S_k over [a - 2k - 1, a + 2k + 1), in the same wavefront order (:func:`_wavefront`) from
the zone's first slab a - 2S; these zones are a slab apart, so they run in parallel too.
The regions depend on nslab and S only: the sums are formed in the same order whatever
the thread count (bit-for-bit independent of it). The wall ghosts the interpolation of a
slab reads are refilled just before it (:func:`_fill_slab_walls`), from the rows the
spreading of the sweep before left.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from saltation_cli.kernels.ibm.transfer import _slip_run, _spread_stencil_run

INTERP, SPREAD = 0, 1  # the operations of a schedule


@njit(cache=True)
def fused_regions(nslab, stages):
    """The number of regions of :func:`fused_schedule`: the largest power of two with at
    least 4 stages + 1 slabs each (0: too few slabs for two). A power of two, so that 1, 2,
    4, ... threads share them evenly; not the thread count, so that the sums are formed
    in the same order whatever it is."""
    most = nslab // (4 * stages + 1)
    if most < 2:
        return 0
    nreg = 2
    while 2 * nreg <= most:
        nreg *= 2
    return nreg


@njit(cache=True)
def _wavefront(ops, n, lo, ticks, sweeps, stages, nslab, i_lo, i_hi, s_lo, s_hi):
    """Append to ``ops`` (from row n; returns the new n) the wavefront from slab ``lo``
    (unwrapped): for ticks t and k = 0 .. stages - 1, I_k(lo + t - 2k) if that slab is in
    [i_lo[k], i_hi[k]), then S_k(lo + t - 2k - 1) if in [s_lo[k], s_hi[k]) (k < sweeps);
    slabs taken mod nslab."""
    for t in range(ticks):
        for k in range(stages):
            s = lo + t - 2 * k
            if i_lo[k] <= s < i_hi[k]:
                ops[n, 0], ops[n, 1], ops[n, 2] = INTERP, k, s % nslab
                n += 1
            s -= 1
            if k < sweeps and s_lo[k] <= s < s_hi[k]:
                ops[n, 0], ops[n, 1], ops[n, 2] = SPREAD, k, s % nslab
                n += 1
    return n


@njit(cache=True)
def fused_schedule(nslab, sweeps, stages):
    """(ops, first, nreg): the fused forcing's operations and their split (module notes).

    ``ops`` (n, 3) int64 rows (kind, sweep k, slab): kind INTERP (with the wall refill
    when k > 0) or SPREAD; ``stages`` = ``sweeps`` or ``sweeps + 1`` (the last
    interpolation measures the slip only). Region r's phase-1 operations are
    ``ops[first[r]:first[r + 1]]``, in order; the phase-2 zone around region r's first
    slab is ``ops[first[nreg + r]:first[nreg + r + 1]]``. Every interpolation and spreading
    of every slab appears once. nreg = 0 (no operations) when the ring holds fewer than
    two regions (:func:`fused_regions`)."""
    nreg = fused_regions(nslab, stages)
    ops = np.empty(((stages + sweeps) * nslab if nreg else 0, 3), np.int64)
    first = np.zeros(2 * nreg + 1, np.int64)
    k2 = 2 * np.arange(stages)
    n = 0
    for r in range(nreg):  # phase 1: the trapezoids inside the regions
        first[r] = n
        a, b = (r * nslab) // nreg, ((r + 1) * nslab) // nreg
        n = _wavefront(
            ops, n, a, b - a + 2 * stages + 1, sweeps, stages, nslab, a + k2, b - k2,
            a + k2 + 1, b - k2 - 1,
        )  # fmt: skip
    for r in range(nreg):  # phase 2: the zones around the region boundaries
        first[nreg + r] = n
        a = (r * nslab) // nreg
        n = _wavefront(
            ops, n, a - 2 * stages, 6 * stages + 1, sweeps, stages, nslab, a - k2, a + k2,
            a - k2 - 1, a + k2 + 1,
        )  # fmt: skip
    first[2 * nreg] = n
    return ops, first, nreg


@njit(cache=True)
def _fill_slab_walls(vel, s, nslab, span, reach, g, walls):
    """Refill the wall ghosts of the x-planes slab s's stencils reach (its base cells
    ceil(s span / nslab) .. ceil((s + 1) span / nslab) - 1, widened by ``reach`` on each
    side, cyclically; stored index = unknown + g) as :meth:`~saltation_cli.halo.Halo.
    fill_velocity` does for the whole planes: the y walls, then the z walls. ``walls``
    (2, 4): for axis 1 + w, (fill low, fill high, low sign, high sign) of the tangential
    components (1.0 / 0.0 flags, no-slip -1, free-slip +1); the normal component is zero
    on the wall face and odd about it."""
    k0 = (s * span + nslab - 1) // nslab
    k1 = ((s + 1) * span + nslab - 1) // nslab
    ny, nz = vel.shape[2] - 2 * g, vel.shape[3] - 2 * g
    for u in range(k0 - reach, k1 + reach):
        i = g + u % span
        if walls[0, 0] != 0.0 or walls[0, 1] != 0.0:
            for z in range(vel.shape[3]):
                _wall_line(vel[0, i, :, z], g, ny, walls[0], False)
                _wall_line(vel[1, i, :, z], g, ny, walls[0], True)
                _wall_line(vel[2, i, :, z], g, ny, walls[0], False)
        if walls[1, 0] != 0.0 or walls[1, 1] != 0.0:
            for y in range(vel.shape[2]):
                _wall_line(vel[0, i, y], g, nz, walls[1], False)
                _wall_line(vel[1, i, y], g, nz, walls[1], False)
                _wall_line(vel[2, i, y], g, nz, walls[1], True)


@njit(cache=True, inline="always")
def _wall_line(f, g, n, wall, normal):
    """The wall ghosts of one line ``f`` (n unknowns, g ghosts) across a wall axis:
    ``wall`` = (fill low, fill high, low sign, high sign); a tangential component is
    sign x its mirror image, the ``normal`` one zero on the wall face, odd about it."""
    if not normal:
        for k in range(g):
            if wall[0] != 0.0:
                f[g - 1 - k] = wall[2] * f[g + k]
            if wall[1] != 0.0:
                f[g + n + k] = wall[3] * f[g + n - 1 - k]
        return
    lo, hi = g - 1, g + n - 1  # the wall faces
    if wall[0] != 0.0:
        f[lo] = 0.0
        for k in range(1, g):
            f[lo - k] = -f[lo + k]
    if wall[1] != 0.0:
        f[hi] = 0.0
        for k in range(1, g + 1):
            f[hi + k] = -f[hi - k]


@njit(cache=True, parallel=True, error_model="numpy")
def fused_sweeps(
    vel, idx, wts, cnt, target, inv_dt, force, order, start, nslab, span, reach, g, walls,
    weights, dt, inv_vol, force_out, with_out, total, ops, first, nreg, smax,
):  # fmt: skip
    """Run the schedule ``ops``/``first`` of :func:`fused_schedule` (phase 1, then phase 2,
    each over its regions in parallel). An interpolation of slab s in sweep k refills the
    walls it reads (k > 0: :func:`_fill_slab_walls`), then sets the marker forces of the
    direct forcing (:func:`~.transfer.interpolate_slip`'s, from ``target`` and ``inv_dt``)
    and ``smax[k, s]`` = the slab's max slip; a spreading adds them into ``vel`` (and
    ``force_out``, ``total``) as :func:`~.transfer.spread_stencils` does. ``order``,
    ``start``: the slab sort of :func:`~.slabs.stencil_slabs`; ``span`` its x cells,
    ``reach`` :func:`~.slabs.slab_reach`, ``g`` the ghost layers."""
    for phase in range(2):
        for r in prange(nreg):
            q = phase * nreg + r
            for o in range(first[q], first[q + 1]):
                k, s = ops[o, 1], ops[o, 2]
                j0, j1 = start[s], start[s + 1]
                if j0 == j1:
                    continue
                if ops[o, 0] == INTERP:
                    if k > 0:
                        _fill_slab_walls(vel, s, nslab, span, reach, g, walls)
                    smax[k, s] = _slip_run(vel, idx, wts, cnt, target, inv_dt, force, order, j0, j1)
                else:
                    _spread_stencil_run(
                        force, weights, dt, idx, wts, cnt, inv_vol, vel, force_out, with_out,
                        total, order, j0, j1,
                    )  # fmt: skip
