"""The DEM kernels against their numpy twins (kernels/dem/reference.py): the contact loads
of the pair loop (spheres and walls as pseudo-partners, tangential history, lubrication)
for every contact law of the registry, and the kick and the drift."""

from __future__ import annotations

import numpy as np
import pytest

from saltation_cli.config.particles import Material
from saltation_cli.kernels.dem import reference as ref
from saltation_cli.kernels.dem.integrate import drift, kick
from saltation_cli.kernels.dem.loads import contact_loads
from saltation_cli.kernels.dem.parameters import ContactParameters
from saltation_cli.particles import contact_laws as cl
from tests.neighbour_lists import neighbour_lists

D = 1.0e-3
RHO = 2650.0
BOX = np.array([4 * D, 3 * D, 3 * D])
PERIODIC = np.array([True, False, True])
WALLS = np.array([[1, 0], [1, 1]], np.int64)  # the planes y = 0 and y = Ly
SLOTS = 16


def packing(seed=3, n=40):
    """Spheres of diameters 0.8-1.2 D in the box, many in contact (some across the
    periodic seams, some with the walls), a few fixed; random velocities and spins."""
    rng = np.random.default_rng(seed)
    radius = 0.5 * D * rng.uniform(0.8, 1.2, n)
    pos = rng.uniform(0.0, 1.0, (n, 3)) * BOX
    pos[:4, 1] = radius[:4] * 0.97  # on the bed wall
    pos[4, 1] = BOX[1] - radius[4] * 0.98  # at the lid
    pos[5, 0], pos[6, 0] = 0.1 * D, BOX[0] - 0.2 * D  # across the x seam
    pos[6, 1:] = pos[5, 1:]
    vel = rng.normal(0.0, 0.05, (n, 3))
    omega = rng.normal(0.0, 50.0, (n, 3))
    mass = RHO * np.pi / 6 * (2 * radius) ** 3
    fixed = np.zeros(n, bool)
    fixed[[2, 9]] = True
    vel[fixed] = omega[fixed] = 0.0
    return pos, vel, omega, radius, mass, fixed


def params(name, lub_mu=0.0):
    law = cl.CONTACT_LAWS[name]
    p = law.parameters(Material(density=RHO, diameter=D))
    return ContactParameters.of(law.law_id, p, 0.1, 0.2, 0.4, lub_mu, 0.001, 0.05, 0.0)


def kernel_loads(pos, vel, omega, radius, mass, fixed, cp, dt, old_p, old_s):
    n = len(pos)
    nbr, count, origin, offset, _ = neighbour_lists(pos, radius, fixed, BOX, PERIODIC, 0.1 * D)
    force, torque = np.zeros((n, 3)), np.zeros((n, 3))
    new_p, new_s = np.empty_like(old_p), np.empty_like(old_s)
    over = contact_loads(
        pos, vel, omega, radius, mass, fixed, nbr, count, origin, offset, BOX, WALLS, cp,
        dt, old_p, old_s, new_p, new_s, force, torque,
    )  # fmt: skip
    assert over == 0
    return force, torque, new_p, new_s


@pytest.mark.parametrize("lub_mu", [0.0, 1.0e-3])
@pytest.mark.parametrize("name", cl.CONTACT_LAWS)
def test_contact_loads_equal_the_all_pairs_twin_with_history(name, lub_mu):
    pos, vel, omega, radius, mass, fixed = packing()
    cp, dt = params(name, lub_mu), 1.0e-6
    n = len(pos)
    hist_p = np.full((n, SLOTS), -1, np.int64)
    hist_s = np.zeros((n, SLOTS, 3))
    contacts = 0
    for _ in range(3):  # the history of one call feeds the next, positions moved between
        got = kernel_loads(pos, vel, omega, radius, mass, fixed, cp, dt, hist_p, hist_s)
        want = ref.contact_loads_reference(
            pos, vel, omega, radius, mass, fixed, BOX, PERIODIC, WALLS, cp, dt, hist_p,
            hist_s, SLOTS,
        )  # fmt: skip
        scale = np.abs(want[0]).max()
        np.testing.assert_allclose(got[0], want[0], rtol=1e-10, atol=1e-12 * scale)
        np.testing.assert_allclose(got[1], want[1], rtol=1e-10, atol=1e-12 * scale * D)
        np.testing.assert_array_equal(got[2], want[2])
        np.testing.assert_allclose(got[3], want[3], rtol=1e-10, atol=1e-22)
        contacts = max(contacts, int((got[2] >= 0).sum()))
        hist_p, hist_s = got[2], got[3]
        pos = pos + np.where(fixed[:, None], 0.0, 2e-3 * vel * 0.1)
        pos[:, [0, 2]] %= BOX[[0, 2]]
    assert contacts > 20  # pairs, walls and a seam: the test sees contacts
    assert (hist_p <= -2).any() and np.abs(hist_s).max() > 0.0  # walls and springs in it


def test_kick_and_drift_equal_their_twins():
    pos, vel, omega, radius, mass, fixed = packing(seed=5)
    n = len(pos)
    rng = np.random.default_rng(1)
    force, torque = rng.normal(size=(n, 3)) * 1e-5, rng.normal(size=(n, 3)) * 1e-9
    ext_f, ext_t = rng.normal(size=(n, 3)) * 1e-5, rng.normal(size=(n, 3)) * 1e-9
    inertia = 0.1 * mass * (2 * radius) ** 2
    want_v, want_w = ref.kick_reference(
        vel, omega, force, torque, ext_f, ext_t, mass, inertia, fixed, 1e-4
    )
    v, w = vel.copy(), omega.copy()
    kick(v, w, force, torque, ext_f, ext_t, mass, inertia, fixed, 1e-4)
    np.testing.assert_allclose(v, want_v, rtol=1e-14, atol=0.0)
    np.testing.assert_allclose(w, want_w, rtol=1e-14, atol=0.0)
    quat = rng.normal(size=(n, 4))
    quat /= np.linalg.norm(quat, axis=1)[:, None]
    pos[0, 0], vel[0, 0] = 1e-7, -1.0  # leaves through the low x seam
    want_x, want_q, want_m = ref.drift_reference(pos, quat, vel, omega, fixed, BOX, PERIODIC, 1e-5)
    x, q, moved = pos.copy(), quat.copy(), np.zeros(n)
    drift(x, q, vel, omega, fixed, BOX, PERIODIC, 1e-5, moved)
    np.testing.assert_allclose(x, want_x, rtol=1e-14, atol=1e-18)
    np.testing.assert_allclose(q, want_q, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(moved, want_m, rtol=1e-14, atol=0.0)
    assert x[0, 0] > BOX[0] - 1e-5 and (x[fixed] == pos[fixed]).all()
