"""Soft-sphere DEM kernels (numba): contact loads with tangential history, velocity Verlet.

The contact loads optionally include the normal lubrication correction of
:mod:`saltation_cli.kernels.lubrication` for spheres near (not in) contact; ``lub_mu = 0``
switches it off and leaves the contact loads bit for bit as without it.

Conventions: ``walls`` is a (W, 2) int64 array of (axis, side) with side 0 the plane
x_axis = 0 and side 1 the plane x_axis = L_axis; a wall is stored as partner ``-2 - w`` in
the contact history; -1 marks an empty slot. The normal ``n`` points from sphere i to its
partner; the overlap rate is positive while approaching.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from saltation_cli.kernels.contact import normal_force, normal_stiffness
from saltation_cli.kernels.lubrication import lubrication_force
from saltation_cli.kernels.neighbours import build_neighbour_list

EMPTY = -1


@njit(cache=True, inline="always")
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True)
def _contact(
    i,
    partner,
    n0,
    n1,
    n2,
    delta,
    ri,
    rj,
    m_eff,
    wv0,
    wv1,
    wv2,
    wo0,
    wo1,
    wo2,
    vel,
    omega,
    law,
    params,
    kt_ratio,
    zeta_t,
    mu,
    dt,
    old_partner,
    old_spring,
):
    """Load on sphere i from one contact.

    Returns (fx, fy, fz, tx, ty, tz, sx, sy, sz): force and torque on i, and its new spring.
    ``wv``/``wo`` are the partner's velocity and angular velocity (zero for a wall).
    """
    ai = ri - 0.5 * delta  # lever arms to the contact point
    aj = rj - 0.5 * delta if rj > 0.0 else 0.0
    ci = _cross(omega[i, 0], omega[i, 1], omega[i, 2], n0, n1, n2)
    cj = _cross(wo0, wo1, wo2, n0, n1, n2)
    vc0 = vel[i, 0] - wv0 + ai * ci[0] + aj * cj[0]
    vc1 = vel[i, 1] - wv1 + ai * ci[1] + aj * cj[1]
    vc2 = vel[i, 2] - wv2 + ai * ci[2] + aj * cj[2]
    vn = vc0 * n0 + vc1 * n1 + vc2 * n2  # overlap rate
    vt0, vt1, vt2 = vc0 - vn * n0, vc1 - vn * n1, vc2 - vn * n2
    fn = normal_force(law, params, delta, vn, ri, rj, m_eff)
    # the spring of this pair from the last step, turned into the current tangent plane
    s0 = s1 = s2 = 0.0
    slot = -1
    for k in range(old_partner.shape[1]):  # no break: a prange body must have one exit
        if slot < 0 and old_partner[i, k] == partner:
            slot = k
    if slot >= 0:
        s0, s1, s2 = old_spring[i, slot, 0], old_spring[i, slot, 1], old_spring[i, slot, 2]
    mag = np.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
    sn = s0 * n0 + s1 * n1 + s2 * n2
    s0, s1, s2 = s0 - sn * n0, s1 - sn * n1, s2 - sn * n2
    proj = np.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
    if proj > 0.0:
        scale = mag / proj
        s0, s1, s2 = s0 * scale, s1 * scale, s2 * scale
    s0 += vt0 * dt
    s1 += vt1 * dt
    s2 += vt2 * dt
    kt = kt_ratio * normal_stiffness(law, params, delta, ri, rj)
    eta = 2.0 * zeta_t * np.sqrt(m_eff * kt)
    ft0 = -kt * s0 - eta * vt0
    ft1 = -kt * s1 - eta * vt1
    ft2 = -kt * s2 - eta * vt2
    ftm = np.sqrt(ft0 * ft0 + ft1 * ft1 + ft2 * ft2)
    cap = mu * fn
    if ftm > cap:  # Coulomb sliding: cap the force, keep the spring consistent with it
        r = cap / ftm
        ft0, ft1, ft2 = ft0 * r, ft1 * r, ft2 * r
        if kt > 0.0:
            s0 = -(ft0 + eta * vt0) / kt
            s1 = -(ft1 + eta * vt1) / kt
            s2 = -(ft2 + eta * vt2) / kt
    tq = _cross(ai * n0, ai * n1, ai * n2, ft0, ft1, ft2)
    return (ft0 - fn * n0, ft1 - fn * n1, ft2 - fn * n2, tq[0], tq[1], tq[2], s0, s1, s2)


@njit(cache=True, inline="always")
def _record(new_partner, new_spring, i, k, partner, load):
    """Keep contact ``k`` of sphere i (its partner and new spring) if a slot is left."""
    if k < new_partner.shape[1]:
        new_partner[i, k] = partner
        new_spring[i, k, 0] = load[6]
        new_spring[i, k, 1] = load[7]
        new_spring[i, k, 2] = load[8]


@njit(cache=True)
def _sphere_loads(
    i,
    pos,
    vel,
    omega,
    radius,
    mass,
    fixed,
    nbr,
    nbr_count,
    lengths,
    periodic,
    walls,
    law,
    params,
    kt_ratio,
    zeta_t,
    mu,
    dt,
    old_partner,
    old_spring,
    new_partner,
    new_spring,
    force,
    torque,
    lub_mu,
    lub_eps_in,
    lub_eps_out,
    lub_compliance,
):
    """Contact (and lubrication) force and torque on sphere i, its new history; returns
    1 if its history slots overflowed. One compiled function that the parallel loop of
    :func:`contact_loads` calls: inlined there (twice over, for pairs and walls) it took
    numba's parallel lowering some 25 s to compile on a first run, 12 s called."""
    slots = new_partner.shape[1]
    for k in range(slots):  # empty slots hold zero springs (checkpoints compare exactly)
        new_partner[i, k] = EMPTY
        new_spring[i, k, 0] = 0.0
        new_spring[i, k, 1] = 0.0
        new_spring[i, k, 2] = 0.0
    f0 = f1 = f2 = t0 = t1 = t2 = 0.0
    if fixed[i]:
        force[i, 0] = force[i, 1] = force[i, 2] = 0.0
        torque[i, 0] = torque[i, 1] = torque[i, 2] = 0.0
        return 0
    else:
        ri = radius[i]
        k = 0
        for p in range(nbr_count[i]):
            j = nbr[i, p]
            d0 = pos[j, 0] - pos[i, 0]
            d1 = pos[j, 1] - pos[i, 1]
            d2 = pos[j, 2] - pos[i, 2]
            if periodic[0]:
                d0 -= lengths[0] * np.round(d0 / lengths[0])
            if periodic[1]:
                d1 -= lengths[1] * np.round(d1 / lengths[1])
            if periodic[2]:
                d2 -= lengths[2] * np.round(d2 / lengths[2])
            dist = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            delta = ri + radius[j] - dist
            if delta > 0.0:
                m_eff = mass[i] if fixed[j] else mass[i] * mass[j] / (mass[i] + mass[j])
                inv = 1.0 / dist
                load = _contact(
                    i,
                    j,
                    d0 * inv,
                    d1 * inv,
                    d2 * inv,
                    delta,
                    ri,
                    radius[j],
                    m_eff,
                    vel[j, 0],
                    vel[j, 1],
                    vel[j, 2],
                    omega[j, 0],
                    omega[j, 1],
                    omega[j, 2],
                    vel,
                    omega,
                    law,
                    params,
                    kt_ratio,
                    zeta_t,
                    mu,
                    dt,
                    old_partner,
                    old_spring,
                )
                f0 += load[0]
                f1 += load[1]
                f2 += load[2]
                t0 += load[3]
                t1 += load[4]
                t2 += load[5]
                _record(new_partner, new_spring, i, k, j, load)
                k += 1
            elif lub_mu > 0.0:  # near contact: the unresolved lubrication force
                rj = radius[j]
                r_lub = 2.0 * ri * rj / (ri + rj)
                eps = -delta / r_lub
                if eps < lub_eps_out:
                    inv = 1.0 / dist
                    n0, n1, n2 = d0 * inv, d1 * inv, d2 * inv
                    un = (
                        (vel[i, 0] - vel[j, 0]) * n0
                        + (vel[i, 1] - vel[j, 1]) * n1
                        + (vel[i, 2] - vel[j, 2]) * n2
                    )
                    fl = lubrication_force(
                        False, lub_mu, r_lub, un, eps, lub_eps_in, lub_eps_out, lub_compliance
                    )
                    f0 += fl * n0
                    f1 += fl * n1
                    f2 += fl * n2
        for w in range(walls.shape[0]):
            axis, side = walls[w, 0], walls[w, 1]
            x = pos[i, axis]
            gap = x if side == 0 else lengths[axis] - x
            delta = ri - gap
            if delta > 0.0:
                nn = -1.0 if side == 0 else 1.0
                n0 = nn if axis == 0 else 0.0
                n1 = nn if axis == 1 else 0.0
                n2 = nn if axis == 2 else 0.0
                load = _contact(
                    i,
                    -2 - w,
                    n0,
                    n1,
                    n2,
                    delta,
                    ri,
                    0.0,
                    mass[i],
                    0.0,
                    0.0,
                    0.0,
                    0.0,
                    0.0,
                    0.0,
                    vel,
                    omega,
                    law,
                    params,
                    kt_ratio,
                    zeta_t,
                    mu,
                    dt,
                    old_partner,
                    old_spring,
                )
                f0 += load[0]
                f1 += load[1]
                f2 += load[2]
                t0 += load[3]
                t1 += load[4]
                t2 += load[5]
                _record(new_partner, new_spring, i, k, -2 - w, load)
                k += 1
            elif lub_mu > 0.0:
                eps = -delta / ri
                if eps < lub_eps_out:
                    nn = -1.0 if side == 0 else 1.0
                    un = vel[i, axis] * nn
                    fl = lubrication_force(
                        True, lub_mu, ri, un, eps, lub_eps_in, lub_eps_out, lub_compliance
                    )
                    if axis == 0:
                        f0 += fl * nn
                    elif axis == 1:
                        f1 += fl * nn
                    else:
                        f2 += fl * nn
        force[i, 0], force[i, 1], force[i, 2] = f0, f1, f2
        torque[i, 0], torque[i, 1], torque[i, 2] = t0, t1, t2
    return 1 if k > slots else 0


@njit(cache=True, parallel=True)
def contact_loads(
    pos,
    vel,
    omega,
    radius,
    mass,
    fixed,
    nbr,
    nbr_count,
    lengths,
    periodic,
    walls,
    law,
    params,
    kt_ratio,
    zeta_t,
    mu,
    dt,
    old_partner,
    old_spring,
    new_partner,
    new_spring,
    force,
    torque,
    lub_mu=0.0,
    lub_eps_in=0.001,
    lub_eps_out=0.05,
    lub_compliance=0.0,
):
    """Contact force and torque on every mobile sphere; new contact history.

    With ``lub_mu > 0`` (the fluid's dynamic viscosity [Pa s]) the force includes the
    normal lubrication correction of every sphere pair from the neighbour lists and every
    wall whose gap over radius lies in [0, ``lub_eps_out``) (saturated below the larger
    of ``lub_eps_in`` and, with ``lub_compliance > 0``, the elastic gap of
    :func:`~saltation_cli.kernels.lubrication.elastic_gap`);
    it uses ``vel``, the velocity the damping sees, and adds no torque and
    no history. The neighbour lists must then reach ``lub_eps_out`` x the largest radius
    beyond contact (a skin at least that large). A fixed partner takes no load.

    Returns the number of spheres whose history slots overflowed (0 when all fit).
    """
    n = pos.shape[0]
    overflow = np.zeros(n, np.int64)
    for i in prange(n):
        # int64(i): the parallel lowering types i as uint64, the typing pass as int64, and
        # a call with both would compile _sphere_loads twice
        overflow[i] = _sphere_loads(
            np.int64(i),
            pos,
            vel,
            omega,
            radius,
            mass,
            fixed,
            nbr,
            nbr_count,
            lengths,
            periodic,
            walls,
            law,
            params,
            kt_ratio,
            zeta_t,
            mu,
            dt,
            old_partner,
            old_spring,
            new_partner,
            new_spring,
            force,
            torque,
            lub_mu,
            lub_eps_in,
            lub_eps_out,
            lub_compliance,
        )
    return overflow.sum()


# kick, drift, predict and the neighbour lists are serial: a few flops per sphere, where a
# parallel loop costs more to start (each of the tens of sub-steps per fluid step) than it
# saves, and three times longer to compile; contact_loads, the DEM's cost, stays parallel.
@njit(cache=True)
def kick(vel, omega, force, torque, ext_force, ext_torque, mass, inertia, fixed, h):
    """v += h (F + F_ext) / m, omega += h (T + T_ext) / I for mobile spheres."""
    for i in range(vel.shape[0]):
        if not fixed[i]:
            im = h / mass[i]
            ii = h / inertia[i]
            for d in range(3):
                vel[i, d] += im * (force[i, d] + ext_force[i, d])
                omega[i, d] += ii * (torque[i, d] + ext_torque[i, d])


@njit(cache=True)
def drift(pos, quat, vel, omega, fixed, lengths, periodic, dt, moved):
    """x += dt v (wrapped on periodic axes); q <- q (x) exp(dt omega / 2); track motion.

    ``moved`` accumulates each sphere's displacement since the last neighbour build.
    """
    for i in range(pos.shape[0]):
        if not fixed[i]:
            d2 = 0.0
            for d in range(3):
                step = dt * vel[i, d]
                x = pos[i, d] + step
                if periodic[d]:
                    if x < 0.0:
                        x += lengths[d]
                    elif x >= lengths[d]:
                        x -= lengths[d]
                pos[i, d] = x
                d2 += step * step
            moved[i] += np.sqrt(d2)
            # rotation by the angle |omega| dt about omega (exact for constant omega)
            w0, w1, w2 = omega[i, 0], omega[i, 1], omega[i, 2]
            wm = np.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
            if wm > 0.0:
                half = 0.5 * wm * dt
                s = np.sin(half) / wm
                r0, r1, r2, r3 = np.cos(half), w0 * s, w1 * s, w2 * s
                q0, q1, q2, q3 = quat[i, 0], quat[i, 1], quat[i, 2], quat[i, 3]
                a0 = r0 * q0 - r1 * q1 - r2 * q2 - r3 * q3
                a1 = r0 * q1 + r1 * q0 + r2 * q3 - r3 * q2
                a2 = r0 * q2 - r1 * q3 + r2 * q0 + r3 * q1
                a3 = r0 * q3 + r1 * q2 - r2 * q1 + r3 * q0
                norm = 1.0 / np.sqrt(a0 * a0 + a1 * a1 + a2 * a2 + a3 * a3)
                quat[i, 0], quat[i, 1], quat[i, 2], quat[i, 3] = (
                    a0 * norm,
                    a1 * norm,
                    a2 * norm,
                    a3 * norm,
                )


@njit(cache=True)
def predict(
    vel, omega, force, torque, ext_force, ext_torque, mass, inertia, fixed, h, vel_out, omega_out
):
    """Full-step velocities extrapolated from the half step, for velocity-dependent loads:
    v(t + h) ~ v(t + h/2) + h/2 a(t); fixed spheres keep theirs (zero)."""
    for i in range(vel.shape[0]):
        if fixed[i]:
            for d in range(3):
                vel_out[i, d] = vel[i, d]
                omega_out[i, d] = omega[i, d]
        else:
            im = h / mass[i]
            ii = h / inertia[i]
            for d in range(3):
                vel_out[i, d] = vel[i, d] + im * (force[i, d] + ext_force[i, d])
                omega_out[i, d] = omega[i, d] + ii * (torque[i, d] + ext_torque[i, d])


@njit(cache=True)
def substeps(
    n_sub,
    h,
    pos,
    vel,
    omega,
    quat,
    radius,
    mass,
    inertia,
    fixed,
    lengths,
    periodic,
    walls,
    law,
    params,
    kt_ratio,
    zeta_t,
    mu,
    ext_force,
    ext_torque,
    force,
    torque,
    a_p,
    a_s,
    b_p,
    b_s,
    v_pred,
    w_pred,
    nbr,
    nbr_count,
    moved,
    skin,
    lub_mu=0.0,
    lub_eps_in=0.001,
    lub_eps_out=0.05,
    lub_compliance=0.0,
):
    """``n_sub`` velocity-Verlet steps of length ``h``; neighbour lists rebuilt whenever a
    sphere has moved half the skin (``moved``: motion since the last build, carried across
    calls). The final history is left in the caller's (a_p, a_s).

    ``lub_mu``, ``lub_eps_in``, ``lub_eps_out``, ``lub_compliance``: the lubrication correction of
    :func:`contact_loads` (``lub_mu = 0``: none), evaluated every sub-step. With it the
    lists must reach ``reach = lub_eps_out`` x the largest radius beyond contact, so they
    are rebuilt once a sphere has moved half of ``skin - reach`` (the caller ensures
    ``skin >= reach``); without it ``reach = 0``.

    Returns 0, or -1 if a rebuilt neighbour list overflowed its capacity.
    """
    cap = nbr.shape[1]
    reach = 0.0
    if lub_mu > 0.0 and radius.shape[0] > 0:
        reach = lub_eps_out * radius.max()
    trigger = 0.5 * (skin - reach)
    for _ in range(n_sub):
        kick(vel, omega, force, torque, ext_force, ext_torque, mass, inertia, fixed, 0.5 * h)
        drift(pos, quat, vel, omega, fixed, lengths, periodic, h, moved)
        if moved.max() > trigger:
            worst = build_neighbour_list(
                pos, radius, fixed, lengths, periodic, skin, nbr, nbr_count
            )
            for i in range(moved.shape[0]):
                moved[i] = 0.0
            if worst > cap:
                return -1
        # damping and friction see the velocity at the end of the step, extrapolated
        predict(
            vel,
            omega,
            force,
            torque,
            ext_force,
            ext_torque,
            mass,
            inertia,
            fixed,
            0.5 * h,
            v_pred,
            w_pred,
        )
        over = contact_loads(
            pos,
            v_pred,
            w_pred,
            radius,
            mass,
            fixed,
            nbr,
            nbr_count,
            lengths,
            periodic,
            walls,
            law,
            params,
            kt_ratio,
            zeta_t,
            mu,
            h,
            a_p,
            a_s,
            b_p,
            b_s,
            force,
            torque,
            lub_mu,
            lub_eps_in,
            lub_eps_out,
            lub_compliance,
        )
        if over:
            return -2
        a_p, b_p = b_p, a_p  # the new history becomes the current one: no copy
        a_s, b_s = b_s, a_s
        kick(vel, omega, force, torque, ext_force, ext_torque, mass, inertia, fixed, 0.5 * h)
    if n_sub % 2 == 1:  # the newest history sits in the caller's b buffers
        _copy_history(a_p, a_s, b_p, b_s)
    return 0


@njit(cache=True)
def _copy_history(src_p, src_s, dst_p, dst_s):
    """dst_p[...] = src_p and dst_s[...] = src_s as loops (a broadcasting assignment
    would compile numba's shape-mismatch error formatting, seconds on a first run)."""
    for i in range(src_p.shape[0]):
        for k in range(src_p.shape[1]):
            dst_p[i, k] = src_p[i, k]
            for d in range(3):
                dst_s[i, k, d] = src_s[i, k, d]
