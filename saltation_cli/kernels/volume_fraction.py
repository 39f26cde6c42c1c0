"""Solid volume fraction of spheres in the cells of the MAC grid (numba).

Notes
-----
Each cell takes the level-set estimate of Kempe & Fröhlich (2012), Eq. (33):
:math:`\\alpha = \\sum_{m=1}^{8} -\\phi_m H(-\\phi_m) / \\sum_{m=1}^{8} |\\phi_m|` over the
cell's corners, with the signed distance :math:`\\phi = |x - x_p| - R` (negative inside).
Cells whose corners are all inside get 1, all outside 0. Overlapping spheres add (clipped
at 1). The field is cell-centred with one ghost layer; periodic axes wrap the sphere's
cells by index.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def add_sphere_fractions(centres, radii, h, shape, periodic, out):
    """Add every sphere's volume fraction into the interior of ``out`` (n + 2 per axis)."""
    nx, ny, nz = shape[0], shape[1], shape[2]
    n = (nx, ny, nz)
    for p in range(centres.shape[0]):
        cx, cy, cz = centres[p, 0], centres[p, 1], centres[p, 2]
        r = radii[p]
        lo = np.empty(3, np.int64)
        hi = np.empty(3, np.int64)
        c = (cx, cy, cz)
        for a in range(3):
            lo[a] = int(np.floor((c[a] - r) / h[a]))  # 0-based cell index of the low corner
            hi[a] = int(np.floor((c[a] + r) / h[a]))
            if not periodic[a]:
                lo[a] = max(lo[a], 0)
                hi[a] = min(hi[a], n[a] - 1)
        for i in range(lo[0], hi[0] + 1):
            ii = i % nx if periodic[0] else i
            for j in range(lo[1], hi[1] + 1):
                jj = j % ny if periodic[1] else j
                for k in range(lo[2], hi[2] + 1):
                    kk = k % nz if periodic[2] else k
                    neg = 0.0
                    tot = 0.0
                    for a in range(2):
                        dx = (i + a) * h[0] - cx
                        for b in range(2):
                            dy = (j + b) * h[1] - cy
                            for q in range(2):
                                dz = (k + q) * h[2] - cz
                                phi = np.sqrt(dx * dx + dy * dy + dz * dz) - r
                                tot += abs(phi)
                                if phi < 0.0:
                                    neg -= phi
                    if neg > 0.0:
                        v = out[ii + 1, jj + 1, kk + 1] + neg / tot
                        out[ii + 1, jj + 1, kk + 1] = v if v < 1.0 else 1.0


@njit(cache=True)
def add_sphere_fractions_sampled(centres, radii, h, shape, periodic, samples, out):
    """Add every sphere's volume fraction into ``out``, cells cut by the surface sampled on
    a ``samples``^3 midpoint lattice (cells wholly inside get 1, wholly outside nothing)."""
    nx, ny, nz = shape[0], shape[1], shape[2]
    n = (nx, ny, nz)
    half_diag = 0.5 * np.sqrt(h[0] * h[0] + h[1] * h[1] + h[2] * h[2])
    inv_s3 = 1.0 / (samples * samples * samples)
    for p in range(centres.shape[0]):
        c = (centres[p, 0], centres[p, 1], centres[p, 2])
        r = radii[p]
        lo = np.empty(3, np.int64)
        hi = np.empty(3, np.int64)
        for a in range(3):
            lo[a] = int(np.floor((c[a] - r) / h[a]))
            hi[a] = int(np.floor((c[a] + r) / h[a]))
            if not periodic[a]:
                lo[a] = max(lo[a], 0)
                hi[a] = min(hi[a], n[a] - 1)
        for i in range(lo[0], hi[0] + 1):
            ii = i % nx if periodic[0] else i
            x0 = i * h[0] - c[0]
            for j in range(lo[1], hi[1] + 1):
                jj = j % ny if periodic[1] else j
                y0 = j * h[1] - c[1]
                for k in range(lo[2], hi[2] + 1):
                    kk = k % nz if periodic[2] else k
                    z0 = k * h[2] - c[2]
                    dx = x0 + 0.5 * h[0]
                    dy = y0 + 0.5 * h[1]
                    dz = z0 + 0.5 * h[2]
                    d = np.sqrt(dx * dx + dy * dy + dz * dz)
                    if d - half_diag >= r:
                        continue
                    if d + half_diag <= r:
                        frac = 1.0
                    else:
                        inside = 0
                        for a in range(samples):
                            sx = x0 + (a + 0.5) * h[0] / samples
                            for b in range(samples):
                                sy = y0 + (b + 0.5) * h[1] / samples
                                for q in range(samples):
                                    sz = z0 + (q + 0.5) * h[2] / samples
                                    if sx * sx + sy * sy + sz * sz < r * r:
                                        inside += 1
                        frac = inside * inv_s3
                    if frac > 0.0:
                        v = out[ii + 1, jj + 1, kk + 1] + frac
                        out[ii + 1, jj + 1, kk + 1] = v if v < 1.0 else 1.0
