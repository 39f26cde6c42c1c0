"""Plain numpy twins of the DEM kernels, for the tests: the contact loads by a loop over
every sphere pair (no neighbour lists) and the walls, and the kick and the drift.

They follow the equations of :mod:`~saltation_cli.kernels.dem.loads` and
:mod:`~saltation_cli.kernels.dem.integrate` written with numpy vectors; partners are
visited in the kernels' order (spheres by index, then the walls), so the contact histories
come out in the same slots.
"""

from __future__ import annotations

import numpy as np

from saltation_cli.kernels.contact import normal_force_reference, normal_stiffness_reference
from saltation_cli.kernels.dem.parameters import EMPTY, ContactParameters
from saltation_cli.kernels.lubrication import lubrication_force_reference


def _partners(i, pos, radius, mass, fixed, lengths, periodic, walls):
    """(history id, sphere index or -1, normal, overlap, partner radius, m_eff, r_lub) of
    every partner of sphere i: the other spheres (minimum image), then the walls."""
    ri = radius[i]
    for j in range(len(pos)):
        if j == i:
            continue
        d = pos[j] - pos[i]
        d = np.where(periodic, d - lengths * np.round(d / lengths), d)
        dist = float(np.linalg.norm(d))
        rj = radius[j]
        m_eff = mass[i] if fixed[j] else mass[i] * mass[j] / (mass[i] + mass[j])
        yield j, j, d / dist, ri + rj - dist, rj, m_eff, 2 * ri * rj / (ri + rj)
    for w, (axis, side) in enumerate(walls):
        gap = pos[i, axis] if side == 0 else lengths[axis] - pos[i, axis]
        n = np.zeros(3)
        n[axis] = -1.0 if side == 0 else 1.0
        yield -2 - w, -1, n, ri - gap, 0.0, mass[i], ri


def _tangential(cp: ContactParameters, spring_old, n, vt, delta, ri, rj, m_eff, fn, dt):
    """(tangential force, new spring) of one contact (paper Eqs. 6-7, Coulomb cap)."""
    s = np.zeros(3) if spring_old is None else np.array(spring_old, float)
    proj = s - (s @ n) * n  # turned into the current tangent plane, magnitude kept
    if np.linalg.norm(proj) > 0.0:
        s = proj * (np.linalg.norm(s) / np.linalg.norm(proj))
    else:
        s = proj
    s = s + vt * dt
    kt = cp.kt_ratio * normal_stiffness_reference(cp.law, cp.params, delta, ri, rj)
    eta = 2.0 * cp.zeta_t * np.sqrt(m_eff * kt)
    ft = -kt * s - eta * vt
    cap = cp.mu * fn
    if np.linalg.norm(ft) > cap:
        ft = ft * (cap / np.linalg.norm(ft))
        if kt > 0.0:
            s = -(ft + eta * vt) / kt
    return ft, s


def contact_loads_reference(
    pos, vel, omega, radius, mass, fixed, lengths, periodic, walls, cp: ContactParameters, dt,
    old_partner, old_spring, slots,
):  # fmt: skip
    """numpy twin of :func:`~saltation_cli.kernels.dem.loads.contact_loads` over all pairs:
    (force, torque, new_partner, new_spring)."""
    n = len(pos)
    force, torque = np.zeros((n, 3)), np.zeros((n, 3))
    new_partner = np.full((n, slots), EMPTY, np.int64)
    new_spring = np.zeros((n, slots, 3))
    lengths, periodic = np.asarray(lengths, float), np.asarray(periodic, bool)
    for i in range(n):
        if fixed[i]:
            continue
        ri, k = radius[i], 0
        for pid, j, nrm, delta, rj, m_eff, r_lub in _partners(
            i, pos, radius, mass, fixed, lengths, periodic, walls
        ):
            wv = vel[j] if j >= 0 else np.zeros(3)
            wo = omega[j] if j >= 0 else np.zeros(3)
            if delta > 0.0:
                ai = ri - 0.5 * delta
                aj = rj - 0.5 * delta if rj > 0.0 else 0.0
                vc = vel[i] - wv + ai * np.cross(omega[i], nrm) + aj * np.cross(wo, nrm)
                vn = vc @ nrm
                vt = vc - vn * nrm
                fn = normal_force_reference(cp.law, cp.params, delta, vn, ri, rj, m_eff)
                slot = [s for s in range(old_partner.shape[1]) if old_partner[i, s] == pid]
                old = old_spring[i, slot[0]] if slot else None
                ft, s = _tangential(cp, old, nrm, vt, delta, ri, rj, m_eff, fn, dt)
                force[i] += ft - fn * nrm
                torque[i] += np.cross(ai * nrm, ft)
                if k < slots:
                    new_partner[i, k], new_spring[i, k] = pid, s
                k += 1
            elif cp.lub_mu > 0.0 and -delta / r_lub < cp.lub_eps_out:
                un = (vel[i] - wv) @ nrm
                fl = lubrication_force_reference(
                    j < 0, cp.lub_mu, r_lub, un, -delta / r_lub, cp.lub_eps_in,
                    cp.lub_eps_out, cp.lub_compliance,
                )  # fmt: skip
                force[i] += float(fl) * nrm
    return force, torque, new_partner, new_spring


def kick_reference(vel, omega, force, torque, ext_force, ext_torque, mass, inertia, fixed, h):
    """numpy twin of :func:`~saltation_cli.kernels.dem.integrate.kick`: new (vel, omega)."""
    mobile = ~np.asarray(fixed, bool)[:, None]
    v = vel + np.where(mobile, h / mass[:, None] * (force + ext_force), 0.0)
    w = omega + np.where(mobile, h / inertia[:, None] * (torque + ext_torque), 0.0)
    return v, w


def _quat_mul(r, q):
    r0, r1, r2, r3 = r
    q0, q1, q2, q3 = q
    return np.array([
        r0 * q0 - r1 * q1 - r2 * q2 - r3 * q3,
        r0 * q1 + r1 * q0 + r2 * q3 - r3 * q2,
        r0 * q2 - r1 * q3 + r2 * q0 + r3 * q1,
        r0 * q3 + r1 * q2 - r2 * q1 + r3 * q0,
    ])  # fmt: skip


def drift_reference(pos, quat, vel, omega, fixed, lengths, periodic, dt):
    """numpy twin of :func:`~saltation_cli.kernels.dem.integrate.drift`: new (pos, quat,
    displacement): ``x += dt v`` wrapped into [0, L) on periodic axes, ``q <- exp(dt omega
    / 2) q`` (the rotation by |omega| dt about omega); a wrapped sphere's displacement is
    infinite (its neighbour lists and images are rebuilt)."""
    lengths, periodic = np.asarray(lengths, float), np.asarray(periodic, bool)
    mobile = ~np.asarray(fixed, bool)
    step = np.where(mobile[:, None], dt * vel, 0.0)
    x = pos + step
    wrap = periodic & mobile[:, None] & ((x < 0.0) | (x >= lengths))
    x = np.where(wrap, np.mod(x, lengths), x)
    q = np.array(quat, float)
    for i in np.flatnonzero(mobile):
        wm = np.linalg.norm(omega[i])
        if wm > 0.0:
            half = 0.5 * wm * dt
            r = np.concatenate([[np.cos(half)], omega[i] * (np.sin(half) / wm)])
            q[i] = _quat_mul(r, q[i])
            q[i] /= np.linalg.norm(q[i])
    return x, q, np.where(wrap.any(axis=1), np.inf, np.linalg.norm(step, axis=1))
