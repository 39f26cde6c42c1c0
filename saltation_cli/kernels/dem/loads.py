"""Contact loads of the DEM (numba): one loop over each sphere's partners, walls included.

Each sphere sums the loads on itself from its partners: the spheres of its neighbour list
(``nbr[i, :nbr_count[i]]``), then the walls, which the loop visits as pseudo-partners
after them (a plane has zero radius, velocity and spin, and a sphere's own mass as the
effective mass). The contact loads include the tangential spring with its history and,
optionally (``cp.lub_mu > 0``), the normal lubrication correction of
:mod:`saltation_cli.kernels.lubrication` for partners near (not in) contact; ``lub_mu = 0``
leaves the contact loads bit for bit as without it.

Conventions: ``walls`` is a (W, 2) int64 array of (axis, side) with side 0 the plane
x_axis = 0 and side 1 the plane x_axis = L_axis; a wall is stored as partner ``-2 - w`` in
the contact history; :data:`~saltation_cli.kernels.dem.parameters.EMPTY` marks an empty
slot. The normal ``n`` points from sphere i to its partner; the overlap rate is positive
while approaching. ``cp`` is the
:class:`~saltation_cli.kernels.dem.parameters.ContactParameters` record. The numpy twin is
:func:`saltation_cli.kernels.dem.reference.contact_loads_reference`.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from saltation_cli.kernels.contact import normal_load
from saltation_cli.kernels.dem.parameters import EMPTY
from saltation_cli.kernels.lubrication import lubrication_force
from saltation_cli.kernels.neighbours import separation


@njit(cache=True, inline="always")
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True)
def _contact(
    i, partner, n0, n1, n2, delta, ri, rj, m_eff, wv0, wv1, wv2, wo0, wo1, wo2, vel, omega,
    law, params, kt_ratio, zeta_t, mu, dt, old_partner, old_spring, hint,
):  # fmt: skip
    """Load on sphere i from one contact (the fields of the contact record as scalars:
    a record passed by value to this per-contact call cost some 10 % of the DEM).

    Returns (fx, fy, fz, tx, ty, tz, sx, sy, sz, slot): force and torque on i, its new
    spring, and the slot of the pair's spring in the last step's history (-1: a new contact).
    ``wv``/``wo`` are the partner's velocity and angular velocity (zero for a wall). The
    search for that slot starts at ``hint`` (the slot after the last contact's) and wraps:
    the partners come in the order of the last step, so it usually hits at once, and a
    partner has at most one slot, so the order of the search cannot change the result.

    Notes
    -----
    The tangential spring (the paper's Eqs. 6-7) of this pair from the last step is turned
    into the current tangent plane (magnitude kept) and advanced with the tangential
    velocity of the contact point, ``xi += v_t dt``; ``F_t = -k_t xi - eta_t v_t`` with
    ``k_t = kt_ratio dF_n/d delta``, ``eta_t = 2 zeta_t sqrt(m_eff k_t)``, capped at
    ``mu F_n`` (the spring then reset to match the cap, Luding 2008).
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
    fn, kn = normal_load(law, params, delta, vn, ri, rj, m_eff)
    # the spring of this pair from the last step, turned into the current tangent plane
    s0 = s1 = s2 = 0.0
    slot = -1
    slots = old_partner.shape[1]
    k = hint
    for _ in range(slots):
        if old_partner[i, k] == partner:
            slot = k
            break
        k = k + 1 if k + 1 < slots else 0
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
    kt = kt_ratio * kn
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
    return (ft0 - fn * n0, ft1 - fn * n1, ft2 - fn * n2, tq[0], tq[1], tq[2], s0, s1, s2, slot)


@njit(cache=True)
def _sphere_loads(
    i, pos, vel, omega, radius, mass, fixed, nbr, nbr_count, origin, offset, lengths, walls,
    cp, far, dt, old_partner, old_spring, new_partner, new_spring, force, torque,
):  # fmt: skip
    """Contact (and lubrication) force and torque on sphere i, its new history; returns
    1 if its history slots overflowed. A listed pair whose squared distance exceeds
    ``far (r_i + r_j)^2`` is neither in contact nor near it (:func:`contact_loads`).
    One compiled function that the parallel loop of :func:`contact_loads` calls (inlined
    there it took numba's parallel lowering some 25 s to compile on a first run)."""
    slots = new_partner.shape[1]
    for k in range(slots):  # empty slots hold zero springs (checkpoints compare exactly)
        new_partner[i, k] = EMPTY
        new_spring[i, k, 0] = 0.0
        new_spring[i, k, 1] = 0.0
        new_spring[i, k, 2] = 0.0
    if fixed[i]:
        force[i, 0] = force[i, 1] = force[i, 2] = 0.0
        torque[i, 0] = torque[i, 1] = torque[i, 2] = 0.0
        return 0
    f0 = f1 = f2 = t0 = t1 = t2 = 0.0
    law, params, kt_ratio, zeta_t, mu = cp.law, cp.params, cp.kt_ratio, cp.zeta_t, cp.mu
    lub_mu, lub_eps_in, lub_eps_out = cp.lub_mu, cp.lub_eps_in, cp.lub_eps_out
    lub_compliance = cp.lub_compliance
    ri = radius[i]
    k = 0
    # where the search for the next contact's old spring starts (np.int64: a literal 0
    # made numba compile _contact a second time, for Literal[int](0))
    hint = np.int64(0)
    npair = nbr_count[i]
    for p in range(npair + walls.shape[0]):
        # partner p: the npair listed neighbours first, then the walls as pseudo-partners
        # -> (history id, sphere index or -1, separation d, its squared length, partner
        # radius (0 for a wall), a wall's overlap). In the loop itself, not in a helper:
        # an inlined helper taking the arrays left reference counting at every partner
        # (tests/unit/test_kernel_refcounts.py). A listed entry is a sphere or a periodic
        # image (kernels.neighbours.separation); its history id and velocity are its
        # origin's. A wall's separation is its unit normal (squared length 1), so the
        # normal comes out exact. Nothing divides or takes a root here: the distance, the
        # normal, the effective mass and the lubrication radius are formed only for
        # partners in or near contact (most of a list is neither). ri is read once:
        # stores into the outputs would make the compiler reload it every partner.
        if p < npair:
            j, d0, d1, d2 = separation(i, nbr[i, p], pos, origin, offset)
            pid = j
            sumsq = d0 * d0 + d1 * d1 + d2 * d2
            rj = radius[j]
            delta = 0.0
        else:
            w = p - npair
            axis, side = walls[w, 0], walls[w, 1]
            x = pos[i, axis]
            gap = x if side == 0 else lengths[axis] - x
            nn = -1.0 if side == 0 else 1.0
            d0 = nn if axis == 0 else 0.0
            d1 = nn if axis == 1 else 0.0
            d2 = nn if axis == 2 else 0.0
            pid, j, sumsq, rj, delta = -2 - w, -1, 1.0, 0.0, ri - gap
        dist = 1.0
        if j >= 0:
            if sumsq > far * (ri + rj) * (ri + rj):
                continue  # neither in contact nor near it: no root taken
            dist = np.sqrt(sumsq)
            delta = ri + rj - dist
        if delta > 0.0:
            inv = 1.0 / dist
            n0, n1, n2 = d0 * inv, d1 * inv, d2 * inv
            if j >= 0:
                m_eff = mass[i] if fixed[j] else mass[i] * mass[j] / (mass[i] + mass[j])
                wv0, wv1, wv2 = vel[j, 0], vel[j, 1], vel[j, 2]
                wo0, wo1, wo2 = omega[j, 0], omega[j, 1], omega[j, 2]
            else:
                m_eff = mass[i]
                wv0 = wv1 = wv2 = wo0 = wo1 = wo2 = 0.0
            load = _contact(
                i, pid, n0, n1, n2, delta, ri, rj, m_eff, wv0, wv1, wv2, wo0, wo1, wo2, vel,
                omega, law, params, kt_ratio, zeta_t, mu, dt, old_partner, old_spring, hint,
            )  # fmt: skip
            if load[9] >= 0:
                hint = load[9] + 1 if load[9] + 1 < slots else 0
            f0 += load[0]
            f1 += load[1]
            f2 += load[2]
            t0 += load[3]
            t1 += load[4]
            t2 += load[5]
            if k < slots:  # keep the contact's partner and new spring if a slot is left
                new_partner[i, k] = pid
                new_spring[i, k, 0] = load[6]
                new_spring[i, k, 1] = load[7]
                new_spring[i, k, 2] = load[8]
            k += 1
        elif lub_mu > 0.0:  # near contact: the unresolved lubrication force
            r_lub = ri if j < 0 else 2.0 * ri * rj / (ri + rj)
            eps = -delta / r_lub
            if eps < lub_eps_out:
                inv = 1.0 / dist
                n0, n1, n2 = d0 * inv, d1 * inv, d2 * inv
                if j >= 0:
                    un = (
                        (vel[i, 0] - vel[j, 0]) * n0
                        + (vel[i, 1] - vel[j, 1]) * n1
                        + (vel[i, 2] - vel[j, 2]) * n2
                    )
                else:
                    un = vel[i, 0] * n0 + vel[i, 1] * n1 + vel[i, 2] * n2
                fl = lubrication_force(
                    j < 0, lub_mu, r_lub, un, eps, lub_eps_in, lub_eps_out, lub_compliance,
                )  # fmt: skip
                f0 += fl * n0
                f1 += fl * n1
                f2 += fl * n2
    force[i, 0], force[i, 1], force[i, 2] = f0, f1, f2
    torque[i, 0], torque[i, 1], torque[i, 2] = t0, t1, t2
    return 1 if k > slots else 0


@njit(cache=True, parallel=True)
def contact_loads(
    pos, vel, omega, radius, mass, fixed, nbr, nbr_count, origin, offset, lengths, walls,
    cp, dt, old_partner, old_spring, new_partner, new_spring, force, torque,
):  # fmt: skip
    """Contact force and torque on every mobile sphere; new contact history.

    With ``cp.lub_mu > 0`` (the fluid's dynamic viscosity [Pa s]) the force includes the
    normal lubrication correction of every sphere pair from the neighbour lists and every
    wall whose gap over the lubrication radius lies in [0, ``cp.lub_eps_out``) (saturated
    below the larger of ``cp.lub_eps_in`` and, with ``cp.lub_compliance > 0``, the elastic
    gap of :func:`~saltation_cli.kernels.lubrication.elastic_gap`); it uses ``vel``, the
    velocity the damping sees, and adds no torque and no history. The neighbour lists must
    then reach ``cp.lub_eps_out`` x the largest radius beyond contact (a skin at least that
    large). A fixed partner takes no load.

    Returns the number of spheres whose history slots overflowed (0 when all fit).
    """
    n = pos.shape[0]
    overflow = np.zeros(n, np.int64)
    # a pair is "far" beyond (1 + eps_out)(r_i + r_j) (r_lub <= r_i + r_j): the margin
    # 1e-6 keeps every pair that the exact tests could take
    far = (1.0 + max(cp.lub_eps_out, 0.0) if cp.lub_mu > 0.0 else 1.0) * (1.0 + 1e-6)
    far *= far
    for i in prange(n):
        # int64(i): the parallel lowering types i as uint64, the typing pass as int64, and
        # a call with both would compile _sphere_loads twice
        overflow[i] = _sphere_loads(
            np.int64(i), pos, vel, omega, radius, mass, fixed, nbr, nbr_count, origin, offset,
            lengths, walls, cp, far, dt, old_partner, old_spring, new_partner, new_spring, force,
            torque,
        )  # fmt: skip
    return overflow.sum()
