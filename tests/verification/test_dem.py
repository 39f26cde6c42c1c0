"""The DEM against theory: neighbour lists, impacts, energy, rolling, a static bed."""

from __future__ import annotations

import itertools
import math
from types import SimpleNamespace

import numpy as np
import pytest

from saltation_cli.grid import FREE_SLIP, NO_SLIP, PERIODIC
from saltation_cli.kernels.neighbours import entry_origin, neighbour_pairs_reference
from saltation_cli.particles.contact_laws import CONTACT_LAWS
from saltation_cli.particles.dem import DEM
from saltation_cli.state import ParticleState
from tests.neighbour_lists import neighbour_lists

CHANNEL = (PERIODIC, PERIODIC, NO_SLIP, FREE_SLIP, PERIODIC, PERIODIC)
D, RHO = 1.0e-3, 2650.0


def material(law="linear", e=0.97, mu=0.4, **kw):
    base = dict(
        density=RHO,
        diameter=D,
        youngs_modulus=1.0e7,
        poisson_ratio=0.3,
        friction=mu,
        restitution=e,
        contact_law=law,
        penalty_factor=10.0,
        tangential_stiffness_ratio=0.1,
        linear_stiffness=None,
        lubrication=False,
    )
    base.update(kw)
    return SimpleNamespace(**base)


def test_neighbour_list_matches_brute_force():
    rng = np.random.default_rng(4)
    n, lengths = 400, np.array([0.012, 0.004, 0.008])
    pos = rng.random((n, 3)) * lengths
    radius = rng.uniform(0.4e-3, 0.6e-3, n)
    fixed = rng.random(n) < 0.3
    periodic = np.array([True, False, True])
    nbr, count, origin, _, worst = neighbour_lists(pos, radius, fixed, lengths, periodic, 1e-4)
    assert worst <= 64
    listed = [[entry_origin(e, n, origin) for e in nbr[i, : count[i]]] for i in range(n)]
    got = {(i, j) for i in range(n) for j in listed[i]}
    assert any(e >= n for i in range(n) for e in nbr[i, : count[i]])  # images are listed
    assert got == neighbour_pairs_reference(pos, radius, fixed, lengths, periodic, 1e-4)
    assert all(np.all(np.diff(listed[i]) > 0) for i in range(n))  # sorted, each sphere once


def collide(law, e, speed, wall=False, mu=0.0):
    """Head-on impact along y; returns (restitution, sub-steps in contact)."""
    mat = material(law, e, mu)
    lengths = (0.01, 0.01, 0.01)
    if wall:
        state = ParticleState.from_arrays(
            [[0.005, 0.5005e-3 + 1e-6, 0.005]], D, RHO, velocity=[[0.0, -speed, 0.0]]
        )
        faces = (PERIODIC, PERIODIC, NO_SLIP, NO_SLIP, PERIODIC, PERIODIC)
    else:
        state = ParticleState.from_arrays(
            [[0.005, 0.005 - 0.5e-3 - 1e-6, 0.005], [0.005, 0.005 + 0.5e-3 + 1e-6, 0.005]],
            D,
            RHO,
            velocity=[[0.0, speed / 2, 0.0], [0.0, -speed / 2, 0.0]],
        )
        faces = (PERIODIC,) * 6
    dem = DEM(lengths, faces, mat, impact_speed=speed)
    dem.initialize(state)
    h = dem.time_step(state)
    zero = np.zeros((len(state), 3))
    in_contact = 0
    for _ in range(20000):
        before = state.velocity[:, 1].copy()
        dem.advance(state, zero, zero, h, dt_dem=h)
        touching = np.abs(state.contact_force).sum() > 0
        in_contact += touching
        if in_contact and not touching:
            break
    v_after = state.velocity[:, 1]
    rel_after = v_after[0] if wall else v_after[1] - v_after[0]
    del before
    return rel_after / speed, in_contact


@pytest.mark.parametrize("wall", [False, True])
@pytest.mark.parametrize("speed", [0.05, 0.15, 0.5])
def test_linear_law_gives_the_set_restitution(speed, wall):
    e, steps = collide("linear", 0.8, speed, wall)
    assert e == pytest.approx(0.8, rel=0.01)
    assert steps >= 20


@pytest.mark.parametrize("law", sorted(CONTACT_LAWS))
@pytest.mark.parametrize("speed", [0.05, 0.5])
def test_elastic_laws_conserve_energy_without_damping(law, speed):
    for wall in (False, True):
        e, steps = collide(law, 1.0, speed, wall)
        assert e * e == pytest.approx(1.0, abs=1e-4)  # kinetic energy after / before
        assert steps >= 20


def test_sliding_sphere_rolls_at_five_sevenths():
    """v -> 5/7 v0 at t = 2 v0 / (7 mu g) (a sphere on a rough plane)."""
    g, mu, v0 = 9.81, 0.4, 0.1
    mat = material("linear", 0.5, mu)
    state = ParticleState.from_arrays([[0.005, 0.5e-3, 0.005]], D, RHO, velocity=[[v0, 0.0, 0.0]])
    dem = DEM((0.01, 0.01, 0.01), CHANNEL, mat, impact_speed=0.1)
    weight = np.array([[0.0, -state.mass[0] * g, 0.0]])
    zero = np.zeros((1, 3))
    # settle vertically first without sliding, then launch
    state.velocity[0] = 0.0
    dem.initialize(state)
    h = dem.time_step(state)
    for _ in range(3000):
        dem.advance(state, weight, zero, h, dt_dem=h)
    state.velocity[0] = [v0, 0.0, 0.0]
    state.omega[0] = 0.0
    t_roll = 2 * v0 / (7 * mu * g)
    t, history = 0.0, []
    while t < 2 * t_roll:
        dem.advance(state, weight, zero, h, dt_dem=h)
        t += h
        slip = state.velocity[0, 0] - state.omega[0, 2] * -1 * 0.5e-3  # u - (omega x r)_x
        history.append((t, state.velocity[0, 0], slip))
    times, vx, slip = (np.array(c) for c in zip(*history, strict=True))
    assert vx[-1] == pytest.approx(5 / 7 * v0, rel=0.01)
    rolling = times[np.argmax(np.abs(slip) < 1e-3 * v0)]
    assert rolling == pytest.approx(t_roll, rel=0.01)


def test_static_bed_carries_its_weight_and_stays_put():
    """Three layers of a body-centred packing on the bed wall, all spheres mobile: at rest
    the wall carries the whole weight, and nothing creeps."""
    g, n = 9.81, 4
    lengths = (n * D, 0.02, n * D)
    pos = []
    for layer in range(3):
        shift = 0.5 * D if layer % 2 else 0.0
        y = 0.5 * D + layer * D / math.sqrt(2.0)
        pos += [
            [(i + 0.5) * D + shift, y, (k + 0.5) * D + shift] for i in range(n) for k in range(n)
        ]
    state = ParticleState.from_arrays(np.array(pos), D, RHO)
    dem = DEM(lengths, CHANNEL, material("linear", 0.3, 0.4), impact_speed=0.2)
    weight = np.zeros((len(state), 3))
    weight[:, 1] = -state.mass * g
    zero = np.zeros_like(weight)
    dem.initialize(state)
    h = dem.time_step(state)
    for _ in range(50):  # settle under gravity
        dem.advance(state, weight, zero, 200 * h, dt_dem=h)
    assert np.abs(state.velocity).max() < 1e-4
    before = state.position.copy()
    dem.advance(state, weight, zero, 1000 * h, dt_dem=h)
    # sphere-sphere forces cancel in the sum: what is left is the wall reaction
    reaction = state.contact_force[:, 1].sum()
    assert reaction == pytest.approx(-weight[:, 1].sum(), rel=0.005)
    assert np.abs(state.position - before).max() < 1e-3 * D


def oblique_impact(psi: float, e: float = 0.8, mu: float = 0.4, vn: float = 0.2) -> float:
    """Tangential restitution of the contact point, -u_t' / u_t, of a sphere hitting the
    bed wall with incidence ratio psi = u_t / v_n and no spin."""
    state = ParticleState.from_arrays(
        [[0.005, 0.5e-3 + 1e-7, 0.005]], D, RHO, velocity=[[psi * vn, -vn, 0.0]]
    )
    faces = (PERIODIC, PERIODIC, NO_SLIP, NO_SLIP, PERIODIC, PERIODIC)
    dem = DEM((0.01, 0.01, 0.01), faces, material("linear", e, mu), impact_speed=vn)
    dem.initialize(state)
    h = dem.time_step(state)
    zero = np.zeros((1, 3))
    dem.advance(state, zero, zero, 200 * h, dt_dem=h)
    u_contact = state.velocity[0, 0] + state.omega[0, 2] * 0.5 * D  # v + omega x (-R e_y)
    return -u_contact / (psi * vn)


@pytest.mark.parametrize("psi", [4.0, 6.0, 10.0])
def test_oblique_impact_sliding_regime(psi):
    """Gross sliding (Walton 1993; Maw, Barber & Fawcett 1976): for psi above
    psi_c = 7/2 mu (1 + e), beta = -1 + 7/2 mu (1 + e) / psi."""
    e, mu = 0.8, 0.4
    assert psi > 3.5 * mu * (1 + e)
    assert oblique_impact(psi, e, mu) == pytest.approx(-1 + 3.5 * mu * (1 + e) / psi, abs=0.005)


def test_oblique_impact_sticking_regime():
    """Small psi: the contact sticks and the tangential spring rebounds the contact point.

    Its velocity follows the damped oscillator u'' = -(7/2)(k_t u + eta_t u') / m over the
    normal contact time t_c: beta = -e^(-z w t_c) (cos(w_d t_c) - z w / w_d sin(w_d t_c)),
    w = sqrt(7/2 k_t / m), z = sqrt(7/2) zeta (the explicit numbers of the linear model).
    """
    from saltation_cli.kernels.contact import normal_stiffness
    from saltation_cli.particles.contact_laws import CONTACT_LAWS, contact_duration
    from saltation_cli.particles.dem import damping_ratio

    e, mu = 0.8, 0.4
    params = CONTACT_LAWS["linear"].parameters(material("linear", e, mu))
    m = RHO * math.pi * D**3 / 6
    t_c = contact_duration("linear", params, D / 2, 0.0, m, 0.2)
    kt = 0.1 * normal_stiffness(0, params, 1e-6, D / 2, 0.0)
    w = math.sqrt(3.5 * kt / m)
    z = math.sqrt(3.5) * damping_ratio(e)
    wd = w * math.sqrt(1 - z * z)
    beta0 = -math.exp(-z * w * t_c) * (math.cos(wd * t_c) - z * w / wd * math.sin(wd * t_c))
    assert beta0 == pytest.approx(0.252, abs=1e-3)
    assert oblique_impact(0.1, e, mu) == pytest.approx(beta0, abs=0.01)
    # between the regimes beta falls monotonically with psi
    betas = [oblique_impact(p, e, mu) for p in (0.5, 1.5, 2.5, 4.0)]
    assert all(a > b for a, b in itertools.pairwise(betas))


def test_fixed_spheres_never_move_and_hold_the_mobile_ones():
    """A mobile sphere dropped on a fixed one: the fixed one stays bit for bit."""
    state = ParticleState.from_arrays(
        [[0.005, 0.5e-3, 0.005], [0.005, 1.6e-3, 0.005]], D, RHO, fixed=[True, False]
    )
    dem = DEM((0.01, 0.01, 0.01), CHANNEL, material("linear", 0.5, 0.4), impact_speed=0.2)
    weight = np.zeros((2, 3))
    weight[:, 1] = -state.mass * 9.81
    zero = np.zeros_like(weight)
    dem.initialize(state)
    before = state.position[0].copy()
    for _ in range(1000):  # fall, bounce, come to rest
        dem.advance(state, weight, zero, 1e-4)
    np.testing.assert_array_equal(state.position[0], before)
    assert np.all(state.velocity[0] == 0.0) and np.all(state.contact_force[0] == 0.0)
    # the mobile sphere rests on top: centre one diameter above (less the static overlap)
    assert state.position[1, 1] == pytest.approx(0.5e-3 + D, abs=0.01 * D)
    assert state.contact_force[1, 1] == pytest.approx(state.mass[1] * 9.81, rel=1e-3)
