"""Solid volume fraction of spheres in the cells of the MAC grid (numba).

Notes
-----
A box (a cell, or the control volume of a staggered face) wholly inside a sphere gets 1,
wholly outside 0 (decided from its centre's distance and its half diagonal). A box cut by
the surface takes either the level-set estimate of Kempe & Fröhlich (2012), Eq. (33),
:math:`\\alpha = \\sum_{m=1}^{8} -\\phi_m H(-\\phi_m) / \\sum_{m=1}^{8} |\\phi_m|` over its
corners, with the signed distance :math:`\\phi = |x - x_p| - R` (negative inside)
(:func:`box_fraction`), or the share of a ``samples``^3 midpoint lattice inside the sphere
(:func:`box_fraction_sampled`). Overlapping spheres add (clipped at 1). The field is
cell-centred with one ghost layer; periodic axes wrap the sphere's cells by index.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _whole(dx, dy, dz, hx, hy, hz, r):
    """1 (inside), 0 (outside) or -1 (cut) for the box at offset d from the centre."""
    d = math.sqrt(dx * dx + dy * dy + dz * dz)
    half_diag = 0.5 * math.sqrt(hx * hx + hy * hy + hz * hz)
    if d - half_diag >= r:
        return 0.0
    if d + half_diag <= r:
        return 1.0
    return -1.0


@njit(cache=True)
def box_fraction(dx, dy, dz, hx, hy, hz, r):
    """Solid fraction of the box of sides h centred at offset (dx, dy, dz) from the centre
    of a sphere of radius r: 0/1 away from the surface, the corner level set near it."""
    whole = _whole(dx, dy, dz, hx, hy, hz, r)
    if whole >= 0.0:
        return whole
    neg = 0.0
    tot = 0.0
    for a in range(2):
        ex = dx + (a - 0.5) * hx
        for b in range(2):
            ey = dy + (b - 0.5) * hy
            for q in range(2):
                ez = dz + (q - 0.5) * hz
                phi = math.sqrt(ex * ex + ey * ey + ez * ez) - r
                tot += abs(phi)
                if phi < 0.0:
                    neg -= phi
    return neg / tot if tot > 0.0 else 0.0


@njit(cache=True)
def box_fraction_sampled(dx, dy, dz, hx, hy, hz, r, samples):
    """As :func:`box_fraction`, a cut box counted on a ``samples``^3 midpoint lattice."""
    whole = _whole(dx, dy, dz, hx, hy, hz, r)
    if whole >= 0.0:
        return whole
    inside = 0
    for a in range(samples):
        sx = dx + ((a + 0.5) / samples - 0.5) * hx
        for b in range(samples):
            sy = dy + ((b + 0.5) / samples - 0.5) * hy
            for q in range(samples):
                sz = dz + ((q + 0.5) / samples - 0.5) * hz
                if sx * sx + sy * sy + sz * sz < r * r:
                    inside += 1
    return inside / (samples * samples * samples)


@njit(cache=True)
def add_sphere_fractions(centres, radii, h, shape, first, offset, samples, out, origin):
    """Add every sphere's volume fraction into the interior of ``out`` (n + 2 per axis):
    cut cells by the level set (``samples`` = 0) or a ``samples``^3 lattice.

    Sphere p is added at each of its copies ``offset[first[p]:first[p + 1]]`` (itself and
    its periodic images: :func:`~saltation_cli.kernels.images.sphere_copies`, reach
    r + h), each clipped to the block's cells; no index is wrapped. ``origin`` (3,) int64:
    the block is the cells ``origin .. origin + n - 1`` of a larger grid (the cell
    ``origin`` at ``out[1, 1, 1]``; zeros for the whole grid), the cells' positions those of
    that grid, so that a block's values equal its window of the whole grid's to the bit.
    """
    n = (out.shape[0] - 2, out.shape[1] - 2, out.shape[2] - 2)
    o = origin
    lo = np.empty(3, np.int64)
    hi = np.empty(3, np.int64)
    for p in range(centres.shape[0]):
        r = radii[p]
        for m in range(first[p], first[p + 1]):
            c = (
                centres[p, 0] + offset[m, 0],
                centres[p, 1] + offset[m, 1],
                centres[p, 2] + offset[m, 2],
            )
            for a in range(3):  # 0-based cell indices of the low and high corners
                lo[a] = max(int(np.floor((c[a] - r) / h[a])), 0, o[a])
                hi[a] = min(int(np.floor((c[a] + r) / h[a])), shape[a] - 1, o[a] + n[a] - 1)
            for i in range(lo[0], hi[0] + 1):
                dx = (i + 0.5) * h[0] - c[0]
                for j in range(lo[1], hi[1] + 1):
                    dy = (j + 0.5) * h[1] - c[1]
                    for k in range(lo[2], hi[2] + 1):
                        dz = (k + 0.5) * h[2] - c[2]
                        if samples > 0:
                            frac = box_fraction_sampled(dx, dy, dz, h[0], h[1], h[2], r, samples)
                        else:
                            frac = box_fraction(dx, dy, dz, h[0], h[1], h[2], r)
                        if frac > 0.0:
                            ii, jj, kk = i - o[0] + 1, j - o[1] + 1, k - o[2] + 1
                            v = out[ii, jj, kk] + frac
                            out[ii, jj, kk] = v if v < 1.0 else 1.0


def box_fraction_ref(dx, dy, dz, hx, hy, hz, r):
    """Plain-Python twin of :func:`box_fraction`."""
    d = math.sqrt(dx * dx + dy * dy + dz * dz)
    half_diag = 0.5 * math.sqrt(hx * hx + hy * hy + hz * hz)
    if d - half_diag >= r:
        return 0.0
    if d + half_diag <= r:
        return 1.0
    phis = [
        math.sqrt((dx + a * hx) ** 2 + (dy + b * hy) ** 2 + (dz + q * hz) ** 2) - r
        for a in (-0.5, 0.5)
        for b in (-0.5, 0.5)
        for q in (-0.5, 0.5)
    ]
    tot = sum(abs(v) for v in phis)
    return sum(-v for v in phis if v < 0.0) / tot if tot > 0.0 else 0.0
