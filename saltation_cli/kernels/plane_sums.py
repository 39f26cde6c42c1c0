"""Fluid-weighted plane sums of one statistics sample, in one pass over the block (numba).

For every interior row j (cell centres at height (j + 1/2) dy above the block's bottom):

.. math::

    S_q(j) = \\sum_{i,k} w_{ijk}\\, q_{ijk}, \\qquad
    q \\in \\{1, u, v, w, uu, vv, ww, uv, \\nu_t\\, \\partial u/\\partial y\\},

with the face velocities averaged to the cell centre, ``u_ijk = (u[i] + u[i-1]) / 2``
along each component's own axis, ``w`` the fluid fraction (1 without spheres) and
``du/dy`` of the centred u by central differences, one-sided on the first and last rows
(``numpy.gradient``'s rule). The numpy twin :func:`plane_sums_ref` forms each quantity as
a whole array and sums it; the sums agree to rounding (the order of the additions
differs). Each row is summed by one thread in a fixed order, so the result does not
depend on the thread count.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

#: rows of ``out``: the quantities summed, in this order
NSUMS = 9


@njit(cache=True, inline="always")
def _centre_u(vel, i, j, k):
    return 0.5 * (vel[0, i, j, k] + vel[0, i - 1, j, k])


@njit(cache=True)
def _row_sums(vel, g, weight, has_weight, nu_t, has_nu_t, inv_dy, j, out):
    """The sums of interior row j (see the module notes) into ``out[:, j]``."""
    nx, ny, nz = vel.shape[1] - 2 * g, vel.shape[2] - 2 * g, vel.shape[3] - 2 * g
    jj = j + g
    # du/dy at the centres: numpy.gradient's differences (one-sided at the end rows)
    if j == 0:
        jp, jm, scale = jj + 1, jj, inv_dy
    elif j == ny - 1:
        jp, jm, scale = jj, jj - 1, inv_dy
    else:
        jp, jm, scale = jj + 1, jj - 1, 0.5 * inv_dy
    s0 = s1 = s2 = s3 = s4 = s5 = s6 = s7 = s8 = 0.0
    for i in range(nx):
        ii = i + g
        for k in range(nz):
            kk = k + g
            c = weight[i, j, k] if has_weight else 1.0
            u = _centre_u(vel, ii, jj, kk)
            v = 0.5 * (vel[1, ii, jj, kk] + vel[1, ii, jj - 1, kk])
            w = 0.5 * (vel[2, ii, jj, kk] + vel[2, ii, jj, kk - 1])
            s0 += c
            s1 += c * u
            s2 += c * v
            s3 += c * w
            s4 += c * (u * u)
            s5 += c * (v * v)
            s6 += c * (w * w)
            s7 += c * (u * v)
            if has_nu_t:
                dudy = (_centre_u(vel, ii, jp, kk) - _centre_u(vel, ii, jm, kk)) * scale
                s8 += c * (nu_t[ii, jj, kk] * dudy)
    out[0, j] = s0
    out[1, j] = s1
    out[2, j] = s2
    out[3, j] = s3
    out[4, j] = s4
    out[5, j] = s5
    out[6, j] = s6
    out[7, j] = s7
    out[8, j] = s8


@njit(cache=True, parallel=True)
def plane_sums(vel, g, weight, has_weight, nu_t, has_nu_t, inv_dy, out):
    """The nine plane sums of every interior row of ``vel`` into ``out`` (9, ny).

    ``vel`` (3, nx + 2g, ny + 2g, nz + 2g) with its ghosts filled; ``weight`` (nx, ny, nz)
    the fluid fraction (read only when ``has_weight``); ``nu_t`` the eddy viscosity shaped
    like one velocity component (read only when ``has_nu_t``; row 8 is zero otherwise);
    ``inv_dy`` = 1/dy.
    """
    ny = vel.shape[2] - 2 * g
    for j in prange(ny):
        # int64(j): the parallel lowering types j as uint64 (a second signature otherwise)
        _row_sums(vel, g, weight, has_weight, nu_t, has_nu_t, inv_dy, np.int64(j), out)


def plane_sums_ref(vel, g, weight=None, nu_t=None, dy=1.0):
    """numpy twin of :func:`plane_sums`: each quantity as a whole array, then its sums over
    x and z (``weight``/``nu_t`` None: 1 / no LES row)."""
    inner = slice(g, -g)
    low = slice(g - 1, -g - 1)  # the low face of each interior cell
    u = 0.5 * (vel[0, inner, inner, inner] + vel[0, low, inner, inner])
    v = 0.5 * (vel[1, inner, inner, inner] + vel[1, inner, low, inner])
    w = 0.5 * (vel[2, inner, inner, inner] + vel[2, inner, inner, low])
    wt = np.ones_like(u) if weight is None else np.asarray(weight)
    out = np.zeros((NSUMS, u.shape[1]))
    out[0] = wt.sum(axis=(0, 2))
    for row, q in enumerate((u, v, w, u * u, v * v, w * w, u * v), start=1):
        out[row] = (wt * q).sum(axis=(0, 2))
    if nu_t is not None:
        dudy = np.gradient(u, dy, axis=1)
        out[8] = (wt * (nu_t[inner, inner, inner] * dudy)).sum(axis=(0, 2))
    return out
