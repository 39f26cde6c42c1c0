"""Finite-volume operators of the MAC grid (numba). Conventions: ``kernels/README.md``.

``vel`` is (3, nx+2g, ny+2g, nz+2g) with its ``g`` ghost layers filled
(:class:`saltation_cli.halo.Halo`); ``rng`` is the (3, 3, 2) array of unknown index ranges
[lo, hi) per component and axis (``Domain.ranges``; ``rng[c, a, 0]`` is g); ``inv_h`` is
(1/dx, 1/dy, 1/dz). The kernels read ghosts and never wrap a periodic index: the halo
provides the periodic images. Each is built per ghost width g (:func:`functools.cache`d
factories), so that every offset is a compile-time constant: LLVM then proves the
indices non-negative and vectorises with plain loads instead of gathers. The innermost
loops run from 0 with ``k = kk + g``: the same loop written ``range(g, khi)`` compiled to
gathers for g > 1 (not for g = 1), measured with ``tests/unit/test_kernel_machine_code.py``.
"""

from __future__ import annotations

from functools import cache

import numpy as np
from numba import njit, prange

#: Stored index of the first unknown of the one-process grid (one ghost layer,
#: kernels/README.md); a :class:`~saltation_cli.domain.Domain` of g ghosts starts at g.
FIRST = 1


@cache
def _momentum_rhs_kernel(c: int, g: int):
    """The right-hand-side kernel of component ``c`` on ``g`` ghosts, its offsets and first
    index compile-time constants.

    Constant offsets and loops that start at the constant ``g`` let LLVM prove every
    index non-negative and consecutive along z, so the inner loop vectorises with plain
    loads instead of gathers (a generic-component loop compiled to 19 gathers and ran 15x
    slower on hosts with slow gathers).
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
        for i in prange(g, ihi):
            for j in range(g, jhi):
                for kk in range(khi - g):
                    k = kk + g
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


@cache
def _momentum_rhs_les_kernel(c: int, g: int):
    """The LES right-hand-side kernel of component ``c`` on ``g`` ghosts, offsets and first
    index compile-time constants.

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
        for i in prange(g, ihi):
            for j in range(g, jhi):
                for kk in range(khi - g):
                    k = kk + g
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


def _first(rng) -> int:
    """The ghost width g of a range table (its first unknown index, the same for all)."""
    return int(rng[0, 0, 0])


def momentum_rhs(vel, nu, inv_h, rng, out):
    """Write out[c] = -div(u_c u) + nu lap(u_c) at the unknown faces of each component.

    Convection in the divergence form of Harlow & Welch with midpoint interpolation, which
    conserves kinetic energy for a discretely divergence-free field (Morinishi et al. 1998).
    One compiled kernel per component and ghost width (:func:`_momentum_rhs_kernel`).
    """
    ix, iy, iz = float(inv_h[0]), float(inv_h[1]), float(inv_h[2])
    g = _first(rng)
    for c in range(3):
        hi = int(rng[c, 0, 1]), int(rng[c, 1, 1]), int(rng[c, 2, 1])
        _momentum_rhs_kernel(c, g)(vel, float(nu), ix, iy, iz, *hi, out)


def momentum_rhs_les(vel, nu, nu_t, inv_h, rng, out):
    """Write out[c] = -div(u_c u) + div((nu + nu_t)(grad u + grad u^T))_c at the unknowns.

    ``nu_t`` is cell-centred with ghosts filled; on the edges of the shear stresses it is
    the mean of the four surrounding centres. One kernel per component and ghost width
    (:func:`_momentum_rhs_les_kernel`).
    """
    ih = np.ascontiguousarray(inv_h, dtype=np.float64)
    g = _first(rng)
    for c in range(3):
        hi = int(rng[c, 0, 1]), int(rng[c, 1, 1]), int(rng[c, 2, 1])
        _momentum_rhs_les_kernel(c, g)(vel, float(nu), nu_t, ih, *hi, out)


@cache
def _divergence_kernel(g: int):
    """:func:`divergence_f2c` on ``g`` ghosts."""

    @njit(cache=True, parallel=True)
    def kernel(vel, sx, sy, sz, ihi, jhi, khi, out):  # pragma: no cover - compiled
        u = vel[0]
        v = vel[1]
        w = vel[2]
        for i in prange(g, ihi):
            for j in range(g, jhi):
                w_low = w[i, j, g - 1]  # the low face of the row's first cell
                for kk in range(khi - g):
                    k = kk + g
                    w_high = w[i, j, k]
                    out[i, j, k] = (
                        (u[i, j, k] - u[i - 1, j, k]) * sx
                        + (v[i, j, k] - v[i, j - 1, k]) * sy
                        + (w_high - w_low) * sz
                    )
                    w_low = w_high

    return kernel


def divergence_f2c(vel, inv_h, scale, ghosts, out):
    """Write out = scale * div(u) at the interior cell centres (``out`` cell-centred with
    ``ghosts`` ghost layers, like ``vel``; its ghosts are not written).

    Reads the low face of the first cell: the ghost face g - 1, which is the wall face
    (zero normal velocity) or, on a periodic axis, the image of face g + n - 1 that the
    halo filled. Along z the low face is carried from the previous cell (a first-order
    recurrence, which LLVM vectorises with shuffles: no gathers).
    """
    g = int(ghosts)
    hi = tuple(int(s) - g for s in out.shape)
    sx, sy, sz = scale * inv_h[0], scale * inv_h[1], scale * inv_h[2]
    _divergence_kernel(g)(vel, float(sx), float(sy), float(sz), *hi, out)


@cache
def _gradient_kernel(g: int):
    """:func:`subtract_gradient_c2f` on ``g`` ghosts."""

    @njit(cache=True, parallel=True)
    def kernel(vel, phi, sx, sy, sz, rng):  # pragma: no cover - compiled
        u = vel[0]
        v = vel[1]
        w = vel[2]
        uhi, ujhi, ukhi = rng[0, 0, 1], rng[0, 1, 1], rng[0, 2, 1]
        for i in prange(g, uhi):
            for j in range(g, ujhi):
                for kk in range(ukhi - g):
                    k = kk + g
                    u[i, j, k] -= sx * (phi[i + 1, j, k] - phi[i, j, k])
        vhi, vjhi, vkhi = rng[1, 0, 1], rng[1, 1, 1], rng[1, 2, 1]
        for i in prange(g, vhi):
            for j in range(g, vjhi):
                for kk in range(vkhi - g):
                    k = kk + g
                    v[i, j, k] -= sy * (phi[i, j + 1, k] - phi[i, j, k])
        whi, wjhi, wkhi = rng[2, 0, 1], rng[2, 1, 1], rng[2, 2, 1]
        for i in prange(g, whi):
            for j in range(g, wjhi):
                for kk in range(wkhi - g):
                    k = kk + g
                    w[i, j, k] -= sz * (phi[i, j, k + 1] - phi[i, j, k])

    return kernel


def subtract_gradient_c2f(vel, phi, scale, inv_h, rng):
    """vel[c] -= scale * grad_c(phi) at the unknown faces.

    ``phi`` is cell-centred with the ghosts of ``vel`` filled: beyond the last face of a
    periodic axis it reads the ghost cell, the image of the first; wall faces are not
    unknowns.
    """
    sx, sy, sz = scale * inv_h[0], scale * inv_h[1], scale * inv_h[2]
    _gradient_kernel(_first(rng))(vel, phi, float(sx), float(sy), float(sz), rng)


@cache
def _combine_pressure_kernel(g: int):
    """:func:`combine_pressure` on ``g`` ghosts."""

    @njit(cache=True, parallel=True)
    def kernel(p, phi, ia, b, ihi, jhi, khi):  # pragma: no cover - compiled
        for i in prange(g, ihi):
            for j in range(g, jhi):
                for kk in range(khi - g):
                    k = kk + g
                    p[i, j, k] = (phi[i, j, k] - b * p[i, j, k]) * ia

    return kernel


def combine_pressure(p, phi, a, b, ghosts):
    """p <- (phi - b p) / a at the interior centres (both cell-centred with ``ghosts``)."""
    g = int(ghosts)
    hi = tuple(int(s) - g for s in p.shape)
    _combine_pressure_kernel(g)(p, phi, 1.0 / a, float(b), *hi)


@cache
def _axpy_kernel(g: int):
    """:func:`axpy_update` on ``g`` ghosts."""

    @njit(cache=True, parallel=True)
    def kernel(vel, dt, a, h_now, b, h_old, force, rng):  # pragma: no cover - compiled
        for c in range(3):
            fc = force[c]
            vc = vel[c]
            hn = h_now[c]
            ho = h_old[c]
            ihi, jhi, khi = rng[c, 0, 1], rng[c, 1, 1], rng[c, 2, 1]
            for i in prange(g, ihi):
                for j in range(g, jhi):
                    for kk in range(khi - g):
                        k = kk + g
                        vc[i, j, k] += dt * (a * hn[i, j, k] + b * ho[i, j, k] + fc)

    return kernel


def axpy_update(vel, dt, a, h_now, b, h_old, force, rng):
    """vel[c] += dt (a h_now[c] + b h_old[c] + force[c]) at the unknown faces."""
    _axpy_kernel(_first(rng))(vel, dt, a, h_now, b, h_old, force, rng)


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


@cache
def _cfl_kernel(g: int):
    """:func:`centre_cfl_rate` on ``g`` ghosts."""

    @njit(cache=True, parallel=True)
    def kernel(vel, inv_h):  # pragma: no cover - compiled
        nx, ny, nz = vel.shape[1] - 2 * g, vel.shape[2] - 2 * g, vel.shape[3] - 2 * g
        u = vel[0]
        v = vel[1]
        w = vel[2]
        ix, iy, iz = inv_h[0], inv_h[1], inv_h[2]
        partial = np.zeros((nx, ny))  # per row: a per-i maximum was vectorised with scatters
        for ii in prange(nx):
            i = ii + g
            for jj in range(ny):
                j = jj + g
                m = 0.0
                for kk in range(nz):
                    k = kk + g
                    r = (
                        abs(u[i, j, k] + u[i - 1, j, k]) * ix
                        + abs(v[i, j, k] + v[i, j - 1, k]) * iy
                        + abs(w[i, j, k] + w[i, j, k - 1]) * iz
                    ) * 0.5
                    if m == m and not r <= m:  # a NaN r is taken, and then kept
                        m = r
                partial[ii, jj] = m
        worst = 0.0
        for i in range(nx):
            for j in range(ny):
                if worst == worst and not partial[i, j] <= worst:
                    worst = partial[i, j]
        return worst

    return kernel


def centre_cfl_rate(vel, inv_h, ghosts=FIRST):
    """max over cells of |u_c|/dx + |v_c|/dy + |w_c|/dz with centre-interpolated velocities
    (``vel`` with ``ghosts`` ghost layers, the low faces filled).

    A NaN anywhere makes the result NaN (the maximum is kept once it is NaN), so that a
    blow-up shows in the time-step rule.
    """
    return _cfl_kernel(int(ghosts))(vel, inv_h)


#: The factories of the structured kernels, by name: each takes the ghost width (and the
#: component first, for the two right-hand sides); the machine-code test loops over them.
STRUCTURED_FACTORIES = {
    "momentum_rhs": _momentum_rhs_kernel,
    "momentum_rhs_les": _momentum_rhs_les_kernel,
    "divergence_f2c": _divergence_kernel,
    "subtract_gradient_c2f": _gradient_kernel,
    "combine_pressure": _combine_pressure_kernel,
    "axpy_update": _axpy_kernel,
    "centre_cfl_rate": _cfl_kernel,
}
