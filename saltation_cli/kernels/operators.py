"""Finite-volume operators of the MAC grid (numba). Conventions: ``kernels/README.md``.

``vel`` is (3, nx+2, ny+2, nz+2) with ghosts filled; ``rng`` is the (3, 3, 2) array of
unknown index ranges [lo, hi) per component and axis (see ``StaggeredGrid.unknown_ranges``);
``inv_h`` is (1/dx, 1/dy, 1/dz).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange


@njit(cache=True, parallel=True)
def momentum_rhs(vel, nu, inv_h, rng, out):
    """Write out[c] = -div(u_c u) + nu lap(u_c) at the unknown faces of each component.

    Convection in the divergence form of Harlow & Welch with midpoint interpolation, which
    conserves kinetic energy for a discretely divergence-free field (Morinishi et al. 1998).
    """
    ix, iy, iz = inv_h[0], inv_h[1], inv_h[2]
    ix2, iy2, iz2 = ix * ix, iy * iy, iz * iz
    for c in range(3):
        cx = 1 if c == 0 else 0
        cy = 1 if c == 1 else 0
        cz = 1 if c == 2 else 0
        uc = vel[c]
        u = vel[0]
        v = vel[1]
        w = vel[2]
        for i in prange(rng[c, 0, 0], rng[c, 0, 1]):
            for j in range(rng[c, 1, 0], rng[c, 1, 1]):
                for k in range(rng[c, 2, 0], rng[c, 2, 1]):
                    q = uc[i, j, k]
                    qe, qw = uc[i + 1, j, k], uc[i - 1, j, k]
                    qn, qs = uc[i, j + 1, k], uc[i, j - 1, k]
                    qt, qb = uc[i, j, k + 1], uc[i, j, k - 1]
                    # advecting velocities at the six flux points, interpolated along c
                    ue = 0.5 * (u[i, j, k] + u[i + cx, j + cy, k + cz])
                    uw = 0.5 * (u[i - 1, j, k] + u[i - 1 + cx, j + cy, k + cz])
                    vn = 0.5 * (v[i, j, k] + v[i + cx, j + cy, k + cz])
                    vs = 0.5 * (v[i, j - 1, k] + v[i + cx, j - 1 + cy, k + cz])
                    wt = 0.5 * (w[i, j, k] + w[i + cx, j + cy, k + cz])
                    wb = 0.5 * (w[i, j, k - 1] + w[i + cx, j + cy, k - 1 + cz])
                    conv = (
                        (ue * (q + qe) - uw * (qw + q)) * ix
                        + (vn * (q + qn) - vs * (qs + q)) * iy
                        + (wt * (q + qt) - wb * (qb + q)) * iz
                    ) * 0.5
                    lap = (
                        (qe - 2.0 * q + qw) * ix2
                        + (qn - 2.0 * q + qs) * iy2
                        + (qt - 2.0 * q + qb) * iz2
                    )
                    out[c, i, j, k] = nu * lap - conv


@njit(cache=True, parallel=True)
def momentum_rhs_les(vel, nu, nu_t, inv_h, rng, out):
    """Write out[c] = -div(u_c u) + div((nu + nu_t)(grad u + grad u^T))_c at the unknowns.

    ``nu_t`` is cell-centred with ghosts filled; on the edges of the shear stresses it is
    the mean of the four surrounding centres.
    """
    for c in range(3):
        e = (1 if c == 0 else 0, 1 if c == 1 else 0, 1 if c == 2 else 0)
        uc = vel[c]
        u = vel[0]
        v = vel[1]
        w = vel[2]
        ihc = inv_h[c]
        for i in prange(rng[c, 0, 0], rng[c, 0, 1]):
            for j in range(rng[c, 1, 0], rng[c, 1, 1]):
                for k in range(rng[c, 2, 0], rng[c, 2, 1]):
                    q = uc[i, j, k]
                    ue = 0.5 * (u[i, j, k] + u[i + e[0], j + e[1], k + e[2]])
                    uw = 0.5 * (u[i - 1, j, k] + u[i - 1 + e[0], j + e[1], k + e[2]])
                    vn = 0.5 * (v[i, j, k] + v[i + e[0], j + e[1], k + e[2]])
                    vs = 0.5 * (v[i, j - 1, k] + v[i + e[0], j - 1 + e[1], k + e[2]])
                    wt = 0.5 * (w[i, j, k] + w[i + e[0], j + e[1], k + e[2]])
                    wb = 0.5 * (w[i, j, k - 1] + w[i + e[0], j + e[1], k - 1 + e[2]])
                    conv = 0.5 * (
                        (ue * (q + uc[i + 1, j, k]) - uw * (uc[i - 1, j, k] + q)) * inv_h[0]
                        + (vn * (q + uc[i, j + 1, k]) - vs * (uc[i, j - 1, k] + q)) * inv_h[1]
                        + (wt * (q + uc[i, j, k + 1]) - wb * (uc[i, j, k - 1] + q)) * inv_h[2]
                    )
                    visc = 0.0
                    for d in range(3):
                        dx_ = 1 if d == 0 else 0
                        dy_ = 1 if d == 1 else 0
                        dz_ = 1 if d == 2 else 0
                        ihd = inv_h[d]
                        qp = uc[i + dx_, j + dy_, k + dz_]
                        qm = uc[i - dx_, j - dy_, k - dz_]
                        if d == c:
                            np_ = nu + nu_t[i + e[0], j + e[1], k + e[2]]
                            nm_ = nu + nu_t[i, j, k]
                            fp = 2.0 * np_ * (qp - q) * ihc
                            fm = 2.0 * nm_ * (q - qm) * ihc
                        else:
                            ud = vel[d]
                            np_ = nu + 0.25 * (
                                nu_t[i, j, k]
                                + nu_t[i + e[0], j + e[1], k + e[2]]
                                + nu_t[i + dx_, j + dy_, k + dz_]
                                + nu_t[i + e[0] + dx_, j + e[1] + dy_, k + e[2] + dz_]
                            )
                            nm_ = nu + 0.25 * (
                                nu_t[i - dx_, j - dy_, k - dz_]
                                + nu_t[i + e[0] - dx_, j + e[1] - dy_, k + e[2] - dz_]
                                + nu_t[i, j, k]
                                + nu_t[i + e[0], j + e[1], k + e[2]]
                            )
                            fp = np_ * (
                                (qp - q) * ihd
                                + (ud[i + e[0], j + e[1], k + e[2]] - ud[i, j, k]) * ihc
                            )
                            fm = nm_ * (
                                (q - qm) * ihd
                                + (
                                    ud[i + e[0] - dx_, j + e[1] - dy_, k + e[2] - dz_]
                                    - ud[i - dx_, j - dy_, k - dz_]
                                )
                                * ihc
                            )
                        visc += (fp - fm) * ihd
                    out[c, i, j, k] = visc - conv


@njit(cache=True, parallel=True)
def divergence_f2c(vel, inv_h, scale, wrap, out):
    """Write out[i-1, j-1, k-1] = scale * div(u) at interior cell centres (no ghosts).

    Reads no ghost: the low face of the first cell is face 0, or face n on a periodic axis
    (``wrap[a]`` = n_a if axis a is periodic, else 0), so stale ghosts do not matter.
    """
    nx, ny, nz = out.shape
    u = vel[0]
    v = vel[1]
    w = vel[2]
    sx, sy, sz = scale * inv_h[0], scale * inv_h[1], scale * inv_h[2]
    for i in prange(1, nx + 1):
        im = i - 1 if i > 1 else wrap[0]
        for j in range(1, ny + 1):
            jm = j - 1 if j > 1 else wrap[1]
            for k in range(1, nz + 1):
                km = k - 1 if k > 1 else wrap[2]
                out[i - 1, j - 1, k - 1] = (
                    (u[i, j, k] - u[im, j, k]) * sx
                    + (v[i, j, k] - v[i, jm, k]) * sy
                    + (w[i, j, k] - w[i, j, km]) * sz
                )


@njit(cache=True, parallel=True)
def subtract_gradient_c2f(vel, phi, scale, inv_h, rng):
    """vel[c] -= scale * grad_c(phi) at the unknown faces.

    ``phi`` is interior-only (shape n): stored cell i is phi[i - 1]. Beyond the last face
    of a periodic axis the cell wraps to the first; wall faces are not unknowns.
    """
    nx, ny, nz = phi.shape
    u = vel[0]
    v = vel[1]
    w = vel[2]
    sx, sy, sz = scale * inv_h[0], scale * inv_h[1], scale * inv_h[2]
    for i in prange(rng[0, 0, 0], rng[0, 0, 1]):
        ip = i % nx
        for j in range(rng[0, 1, 0], rng[0, 1, 1]):
            for k in range(rng[0, 2, 0], rng[0, 2, 1]):
                u[i, j, k] -= sx * (phi[ip, j - 1, k - 1] - phi[i - 1, j - 1, k - 1])
    for i in prange(rng[1, 0, 0], rng[1, 0, 1]):
        for j in range(rng[1, 1, 0], rng[1, 1, 1]):
            jp = j % ny
            for k in range(rng[1, 2, 0], rng[1, 2, 1]):
                v[i, j, k] -= sy * (phi[i - 1, jp, k - 1] - phi[i - 1, j - 1, k - 1])
    khi = rng[2, 2, 1]
    kmain = min(khi, nz)  # faces 1..nz-1 have their upper cell inside
    for i in prange(rng[2, 0, 0], rng[2, 0, 1]):
        for j in range(rng[2, 1, 0], rng[2, 1, 1]):
            for k in range(rng[2, 2, 0], kmain):
                w[i, j, k] -= sz * (phi[i - 1, j - 1, k] - phi[i - 1, j - 1, k - 1])
            if khi > nz:  # periodic: face nz sits between cell nz and cell 1
                w[i, j, nz] -= sz * (phi[i - 1, j - 1, 0] - phi[i - 1, j - 1, nz - 1])


@njit(cache=True, parallel=True)
def combine_pressure(p, phi, a, b):
    """p <- (phi - b p) / a at interior centres (p with ghosts, phi interior-only)."""
    nx, ny, nz = phi.shape
    ia = 1.0 / a
    for i in prange(nx):
        for j in range(ny):
            for k in range(nz):
                p[i + 1, j + 1, k + 1] = (phi[i, j, k] - b * p[i + 1, j + 1, k + 1]) * ia


@njit(cache=True, parallel=True)
def axpy_update(vel, dt, a, h_now, b, h_old, force, rng):
    """vel[c] += dt (a h_now[c] + b h_old[c] + force[c]) at the unknown faces."""
    for c in range(3):
        fc = force[c]
        for i in prange(rng[c, 0, 0], rng[c, 0, 1]):
            for j in range(rng[c, 1, 0], rng[c, 1, 1]):
                for k in range(rng[c, 2, 0], rng[c, 2, 1]):
                    vel[c, i, j, k] += dt * (a * h_now[c, i, j, k] + b * h_old[c, i, j, k] + fc)


@njit(cache=True, parallel=True)
def max_abs_components(vel, rng):
    """The largest |u|, |v|, |w| over the unknown faces, as a length-3 array."""
    out = np.zeros(3)
    for c in range(3):
        lo0, hi0 = rng[c, 0, 0], rng[c, 0, 1]
        partial = np.zeros(hi0 - lo0)
        for i in prange(lo0, hi0):
            m = 0.0
            for j in range(rng[c, 1, 0], rng[c, 1, 1]):
                for k in range(rng[c, 2, 0], rng[c, 2, 1]):
                    a = abs(vel[c, i, j, k])
                    if a > m:
                        m = a
            partial[i - lo0] = m
        out[c] = partial.max() if partial.size else 0.0
    return out


@njit(cache=True, parallel=True)
def centre_cfl_rate(vel, inv_h):
    """max over cells of |u_c|/dx + |v_c|/dy + |w_c|/dz with centre-interpolated velocities."""
    nx, ny, nz = vel.shape[1] - 2, vel.shape[2] - 2, vel.shape[3] - 2
    partial = np.zeros(nx)
    for i in prange(1, nx + 1):
        m = 0.0
        for j in range(1, ny + 1):
            for k in range(1, nz + 1):
                r = (
                    abs(vel[0, i, j, k] + vel[0, i - 1, j, k]) * inv_h[0]
                    + abs(vel[1, i, j, k] + vel[1, i, j - 1, k]) * inv_h[1]
                    + abs(vel[2, i, j, k] + vel[2, i, j, k - 1]) * inv_h[2]
                ) * 0.5
                if not r <= m:  # also takes a NaN, so a blow-up shows in the result
                    m = r
        partial[i - 1] = m
    worst = 0.0
    for i in range(nx):
        if not partial[i] <= worst:
            worst = partial[i]
    return worst
