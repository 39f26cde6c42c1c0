"""Finite-volume operators of the MAC grid (numba). Conventions: ``kernels/README.md``.

``vel`` is (3, nx+2, ny+2, nz+2) with ghosts filled; ``rng`` is the (3, 3, 2) array of
unknown index ranges [lo, hi) per component and axis (see ``StaggeredGrid.unknown_ranges``);
``inv_h`` is (1/dx, 1/dy, 1/dz).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

#: Stored index of the first unknown along every axis (one ghost layer, kernels/README.md).
#: A compile-time constant: loops start at it so that LLVM proves the indices non-negative.
FIRST = 1


def _momentum_rhs_kernel(c: int):
    """The right-hand-side kernel of component ``c``, its offsets compile-time constants.

    Constant offsets and loops that start at the literal :data:`FIRST` let LLVM prove
    every index non-negative and consecutive along z, so the inner loop vectorises with
    plain loads instead of gathers (a generic-component loop compiled to 19 gathers and
    ran 15x slower on hosts with slow gathers).
    """
    cx, cy, cz = int(c == 0), int(c == 1), int(c == 2)

    @njit(cache=True, parallel=True)
    def kernel(vel, nu, ix, iy, iz, ihi, jhi, khi, out):  # pragma: no cover - compiled
        ix2, iy2, iz2 = ix * ix, iy * iy, iz * iz
        uc = vel[c]
        u = vel[0]
        v = vel[1]
        w = vel[2]
        oc = out[c]
        for i in prange(FIRST, ihi):
            for j in range(FIRST, jhi):
                for k in range(FIRST, khi):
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
                    oc[i, j, k] = nu * lap - conv

    return kernel


def _momentum_rhs_les_kernel(c: int):
    """The LES right-hand-side kernel of component ``c``, offsets compile-time constants.

    The viscous flux of each direction d is written out (d = c the normal stress, the
    other two the shear stresses on the edges), so every offset is a constant.
    """
    ex, ey, ez = int(c == 0), int(c == 1), int(c == 2)
    # the two directions d != c, in increasing order, and their unit offsets
    d1, d2 = [d for d in range(3) if d != c]
    ax, ay, az = int(d1 == 0), int(d1 == 1), int(d1 == 2)
    bx, by, bz = int(d2 == 0), int(d2 == 1), int(d2 == 2)

    @njit(cache=True, parallel=True)
    def kernel(vel, nu, nu_t, ih, ihi, jhi, khi, out):  # pragma: no cover - compiled
        ihc, iha, ihb = ih[c], ih[d1], ih[d2]
        ix, iy, iz = ih[0], ih[1], ih[2]
        uc = vel[c]
        ua = vel[d1]
        ub = vel[d2]
        u = vel[0]
        v = vel[1]
        w = vel[2]
        oc = out[c]
        for i in prange(FIRST, ihi):
            for j in range(FIRST, jhi):
                for k in range(FIRST, khi):
                    q = uc[i, j, k]
                    nt0 = nu_t[i, j, k]
                    nte = nu_t[i + ex, j + ey, k + ez]
                    ue = 0.5 * (u[i, j, k] + u[i + ex, j + ey, k + ez])
                    uw = 0.5 * (u[i - 1, j, k] + u[i - 1 + ex, j + ey, k + ez])
                    vn = 0.5 * (v[i, j, k] + v[i + ex, j + ey, k + ez])
                    vs = 0.5 * (v[i, j - 1, k] + v[i + ex, j - 1 + ey, k + ez])
                    wt = 0.5 * (w[i, j, k] + w[i + ex, j + ey, k + ez])
                    wb = 0.5 * (w[i, j, k - 1] + w[i + ex, j + ey, k - 1 + ez])
                    conv = 0.5 * (
                        (ue * (q + uc[i + 1, j, k]) - uw * (uc[i - 1, j, k] + q)) * ix
                        + (vn * (q + uc[i, j + 1, k]) - vs * (uc[i, j - 1, k] + q)) * iy
                        + (wt * (q + uc[i, j, k + 1]) - wb * (uc[i, j, k - 1] + q)) * iz
                    )
                    # normal stress along c
                    qp = uc[i + ex, j + ey, k + ez]
                    qm = uc[i - ex, j - ey, k - ez]
                    fp = 2.0 * (nu + nte) * (qp - q) * ihc
                    fm = 2.0 * (nu + nt0) * (q - qm) * ihc
                    fc = (fp - fm) * ihc
                    # shear stress on the edges normal to d1
                    qp = uc[i + ax, j + ay, k + az]
                    qm = uc[i - ax, j - ay, k - az]
                    np_ = nu + 0.25 * (
                        nt0
                        + nte
                        + nu_t[i + ax, j + ay, k + az]
                        + nu_t[i + ex + ax, j + ey + ay, k + ez + az]
                    )
                    nm_ = nu + 0.25 * (
                        nu_t[i - ax, j - ay, k - az]
                        + nu_t[i + ex - ax, j + ey - ay, k + ez - az]
                        + nt0
                        + nte
                    )
                    fp = np_ * ((qp - q) * iha + (ua[i + ex, j + ey, k + ez] - ua[i, j, k]) * ihc)
                    fm = nm_ * (
                        (q - qm) * iha
                        + (ua[i + ex - ax, j + ey - ay, k + ez - az] - ua[i - ax, j - ay, k - az])
                        * ihc
                    )
                    fa = (fp - fm) * iha
                    # shear stress on the edges normal to d2
                    qp = uc[i + bx, j + by, k + bz]
                    qm = uc[i - bx, j - by, k - bz]
                    np_ = nu + 0.25 * (
                        nt0
                        + nte
                        + nu_t[i + bx, j + by, k + bz]
                        + nu_t[i + ex + bx, j + ey + by, k + ez + bz]
                    )
                    nm_ = nu + 0.25 * (
                        nu_t[i - bx, j - by, k - bz]
                        + nu_t[i + ex - bx, j + ey - by, k + ez - bz]
                        + nt0
                        + nte
                    )
                    fp = np_ * ((qp - q) * ihb + (ub[i + ex, j + ey, k + ez] - ub[i, j, k]) * ihc)
                    fm = nm_ * (
                        (q - qm) * ihb
                        + (ub[i + ex - bx, j + ey - by, k + ez - bz] - ub[i - bx, j - by, k - bz])
                        * ihc
                    )
                    fb = (fp - fm) * ihb
                    # summed in the order d = 0, 1, 2 of the divergence
                    if c == 0:
                        visc = 0.0 + fc + fa + fb
                    elif c == 1:
                        visc = 0.0 + fa + fc + fb
                    else:
                        visc = 0.0 + fa + fb + fc
                    oc[i, j, k] = visc - conv

    return kernel


_RHS = tuple(_momentum_rhs_kernel(c) for c in range(3))
_RHS_LES = tuple(_momentum_rhs_les_kernel(c) for c in range(3))


def momentum_rhs(vel, nu, inv_h, rng, out):
    """Write out[c] = -div(u_c u) + nu lap(u_c) at the unknown faces of each component.

    Convection in the divergence form of Harlow & Welch with midpoint interpolation, which
    conserves kinetic energy for a discretely divergence-free field (Morinishi et al. 1998).
    One compiled kernel per component (:func:`_momentum_rhs_kernel`); ``rng[c, a, 0]`` must
    be :data:`FIRST`.
    """
    ix, iy, iz = float(inv_h[0]), float(inv_h[1]), float(inv_h[2])
    for c, kernel in enumerate(_RHS):
        hi = int(rng[c, 0, 1]), int(rng[c, 1, 1]), int(rng[c, 2, 1])
        kernel(vel, float(nu), ix, iy, iz, *hi, out)


def momentum_rhs_les(vel, nu, nu_t, inv_h, rng, out):
    """Write out[c] = -div(u_c u) + div((nu + nu_t)(grad u + grad u^T))_c at the unknowns.

    ``nu_t`` is cell-centred with ghosts filled; on the edges of the shear stresses it is
    the mean of the four surrounding centres. One kernel per component
    (:func:`_momentum_rhs_les_kernel`).
    """
    ih = np.ascontiguousarray(inv_h, dtype=np.float64)
    for c, kernel in enumerate(_RHS_LES):
        hi = int(rng[c, 0, 1]), int(rng[c, 1, 1]), int(rng[c, 2, 1])
        kernel(vel, float(nu), nu_t, ih, *hi, out)


@njit(cache=True, parallel=True)
def divergence_f2c(vel, inv_h, scale, wrap, out):
    """Write out[i-1, j-1, k-1] = scale * div(u) at interior cell centres (no ghosts).

    Reads no ghost: the low face of the first cell is face 0, or face n on a periodic axis
    (``wrap[a]`` = n_a if axis a is periodic, else 0), so stale ghosts do not matter. Along
    z the low face is carried from the previous cell (a first-order recurrence, which LLVM
    vectorises with shuffles: no gathers).
    """
    nx, ny, nz = out.shape
    u = vel[0]
    v = vel[1]
    w = vel[2]
    sx, sy, sz = scale * inv_h[0], scale * inv_h[1], scale * inv_h[2]
    kw = wrap[2]
    for i in prange(1, nx + 1):
        im = i - 1 if i > 1 else wrap[0]
        for j in range(1, ny + 1):
            jm = j - 1 if j > 1 else wrap[1]
            w_low = w[i, j, kw]  # the low face of the row's first cell
            for k in range(1, nz + 1):
                w_high = w[i, j, k]
                out[i - 1, j - 1, k - 1] = (
                    (u[i, j, k] - u[im, j, k]) * sx
                    + (v[i, j, k] - v[i, jm, k]) * sy
                    + (w_high - w_low) * sz
                )
                w_low = w_high


@njit(cache=True, parallel=True)
def subtract_gradient_c2f(vel, phi, scale, inv_h, rng):
    """vel[c] -= scale * grad_c(phi) at the unknown faces.

    ``phi`` is interior-only (shape n): stored cell i is phi[i - 1]. Beyond the last face
    of a periodic axis the cell wraps to the first; wall faces are not unknowns. Loops
    start at :data:`FIRST` (``rng[c, a, 0]`` must be it) so that they vectorise.
    """
    nx, ny, nz = phi.shape
    u = vel[0]
    v = vel[1]
    w = vel[2]
    sx, sy, sz = scale * inv_h[0], scale * inv_h[1], scale * inv_h[2]
    uhi, ujhi, ukhi = rng[0, 0, 1], rng[0, 1, 1], rng[0, 2, 1]
    for i in prange(FIRST, uhi):
        ip = i % nx
        for j in range(FIRST, ujhi):
            for k in range(FIRST, ukhi):
                u[i, j, k] -= sx * (phi[ip, j - 1, k - 1] - phi[i - 1, j - 1, k - 1])
    vhi, vjhi, vkhi = rng[1, 0, 1], rng[1, 1, 1], rng[1, 2, 1]
    for i in prange(FIRST, vhi):
        for j in range(FIRST, vjhi):
            jp = j % ny
            for k in range(FIRST, vkhi):
                v[i, j, k] -= sy * (phi[i - 1, jp, k - 1] - phi[i - 1, j - 1, k - 1])
    whi, wjhi, khi = rng[2, 0, 1], rng[2, 1, 1], rng[2, 2, 1]
    kmain = min(khi, nz)  # faces 1..nz-1 have their upper cell inside
    for i in prange(FIRST, whi):
        for j in range(FIRST, wjhi):
            for k in range(FIRST, kmain):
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
        vc = vel[c]
        hn = h_now[c]
        ho = h_old[c]
        ihi, jhi, khi = rng[c, 0, 1], rng[c, 1, 1], rng[c, 2, 1]
        for i in prange(FIRST, ihi):
            for j in range(FIRST, jhi):
                for k in range(FIRST, khi):
                    vc[i, j, k] += dt * (a * hn[i, j, k] + b * ho[i, j, k] + fc)


@njit(cache=True)
def max_abs_components(vel, rng):
    """The largest |u|, |v|, |w| over the unknown faces, as a length-3 array (a NaN
    anywhere in a component makes its entry NaN).

    Serial: it runs on diagnostic steps only, and a parallel loop cost seconds to compile
    on a first run."""
    out = np.zeros(3)
    for c in range(3):
        m = 0.0
        for i in range(rng[c, 0, 0], rng[c, 0, 1]):
            for j in range(rng[c, 1, 0], rng[c, 1, 1]):
                for k in range(rng[c, 2, 0], rng[c, 2, 1]):
                    a = abs(vel[c, i, j, k])
                    if a > m or a != a:  # a nan stays
                        m = a
        out[c] = m
    return out


@njit(cache=True, parallel=True)
def centre_cfl_rate(vel, inv_h):
    """max over cells of |u_c|/dx + |v_c|/dy + |w_c|/dz with centre-interpolated velocities.

    A NaN anywhere makes the result NaN (the maximum is kept once it is NaN), so that a
    blow-up shows in the time-step rule.
    """
    nx, ny, nz = vel.shape[1] - 2, vel.shape[2] - 2, vel.shape[3] - 2
    u = vel[0]
    v = vel[1]
    w = vel[2]
    ix, iy, iz = inv_h[0], inv_h[1], inv_h[2]
    partial = np.zeros((nx, ny))  # per row: a per-i maximum was vectorised with scatters
    for i in prange(1, nx + 1):
        for j in range(1, ny + 1):
            m = 0.0
            for k in range(1, nz + 1):
                r = (
                    abs(u[i, j, k] + u[i - 1, j, k]) * ix
                    + abs(v[i, j, k] + v[i, j - 1, k]) * iy
                    + abs(w[i, j, k] + w[i, j, k - 1]) * iz
                ) * 0.5
                if m == m and not r <= m:  # a NaN r is taken, and then kept
                    m = r
            partial[i - 1, j - 1] = m
    worst = 0.0
    for i in range(nx):
        for j in range(ny):
            if worst == worst and not partial[i, j] <= worst:
                worst = partial[i, j]
    return worst
