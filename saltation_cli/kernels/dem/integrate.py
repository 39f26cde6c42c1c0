"""Velocity-Verlet sub-stepping of the DEM (numba): kick, drift, predict, the sub-step loop.

Translation and rotation by kick-drift-kick; orientation quaternions by the exact rotation
over the step; the contact loads (:func:`~saltation_cli.kernels.dem.loads.contact_loads`)
each sub-step with the velocity extrapolated to its end, the neighbour lists rebuilt when
a sphere has moved half the skin. The numpy twins are in
:mod:`saltation_cli.kernels.dem.reference`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from saltation_cli.kernels.dem.loads import contact_loads
from saltation_cli.kernels.neighbours import build_neighbour_list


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
    """x += dt v (wrapped on periodic axes); q <- exp(dt omega / 2) (x) q; track motion.

    ``moved`` accumulates each sphere's displacement since the last neighbour build; a
    sphere wrapped across a periodic face gets an infinite one, so that the lists and the
    images, which were built for its position before the wrap, are rebuilt at once (in a
    distributed run this is where a sphere migrates to its new owner).
    """
    for i in range(pos.shape[0]):
        if not fixed[i]:
            d2 = 0.0
            wrapped = False
            for d in range(3):
                step = dt * vel[i, d]
                x = pos[i, d] + step
                if periodic[d]:
                    if x < 0.0:
                        x += lengths[d]
                        wrapped = True
                    elif x >= lengths[d]:
                        x -= lengths[d]
                        wrapped = True
                pos[i, d] = x
                d2 += step * step
            moved[i] += np.inf if wrapped else np.sqrt(d2)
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
    cp,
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
    origin,
    offset,
    moved,
    skin,
):
    """``n_sub`` velocity-Verlet steps of length ``h``; neighbour lists rebuilt whenever a
    sphere has moved half the skin (``moved``: motion since the last build, carried across
    calls) or a sphere has been wrapped across a periodic face; ``origin`` and ``offset``
    hold the lists' periodic images (:mod:`saltation_cli.kernels.neighbours`). The final
    history is left in the caller's (a_p, a_s).

    ``cp`` is the :class:`~saltation_cli.kernels.dem.parameters.ContactParameters` record;
    its lubrication correction (``cp.lub_mu = 0``: none) is evaluated every sub-step. With
    it the lists must reach ``reach = cp.lub_eps_out`` x the largest radius beyond contact,
    so they are rebuilt once a sphere has moved half of ``skin - reach`` (the caller
    ensures ``skin >= reach``); without it ``reach = 0``.

    Returns 0, or -1 if a rebuilt neighbour list overflowed its capacity.
    """
    cap = nbr.shape[1]
    reach = 0.0
    if cp.lub_mu > 0.0 and radius.shape[0] > 0:
        reach = cp.lub_eps_out * radius.max()
    trigger = 0.5 * (skin - reach)
    for _ in range(n_sub):
        kick(vel, omega, force, torque, ext_force, ext_torque, mass, inertia, fixed, 0.5 * h)
        drift(pos, quat, vel, omega, fixed, lengths, periodic, h, moved)
        if moved.max() > trigger:
            worst, _ = build_neighbour_list(
                pos, radius, fixed, lengths, periodic, skin, nbr, nbr_count, origin, offset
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
            origin,
            offset,
            lengths,
            walls,
            cp,
            h,
            a_p,
            a_s,
            b_p,
            b_s,
            force,
            torque,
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
