"""The normal lubrication correction of the DEM (Costa et al. 2015) against its formulas:
the lambda expansions and their leading asymptotes, the force law in the contact kernel
(range, saturation, sign, action and reaction), a sphere squeezing the fluid against a wall
against the integrated equation of motion, and bit-identical results with it switched off."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError
from scipy.integrate import solve_ivp

from saltation_cli.config.particles import Material
from saltation_cli.grid import FREE_SLIP, NO_SLIP, PERIODIC
from saltation_cli.kernels import lubrication as lub
from saltation_cli.kernels.dem.loads import contact_loads
from saltation_cli.kernels.dem.parameters import ContactParameters
from saltation_cli.particles.dem import DEM
from saltation_cli.state import MAX_CONTACTS, ParticleState
from tests.neighbour_lists import neighbour_lists

D, R, RHO = 1.0e-3, 0.5e-3, 2650.0
MU = 1.0e-3  # water [Pa s]
E_IN, E_OUT = lub.ROUGHNESS, lub.RANGE
CHANNEL = (PERIODIC, PERIODIC, NO_SLIP, FREE_SLIP, PERIODIC, PERIODIC)
BOX = (0.01, 0.01, 0.01)


def material(**kw) -> Material:
    base = dict(density=RHO, diameter=D, contact_law="linear", restitution=0.8, friction=0.4)
    base.update(kw)
    return Material(**base)


# -- (a) the lambda functions ----------------------------------------------------------------
EPS = np.array([1e-4, 1e-3, 3e-3, 1e-2, 0.03, 0.05, 0.2])


def test_lambda_kernels_match_the_formulas():
    for e in EPS:
        ln = math.log(e)
        pair = 1 / (2 * e) - 9 / 20 * ln - 3 / 56 * e * ln + 1.346
        wall = 1 / e - 1 / 5 * ln - 1 / 21 * e * ln + 0.9713
        assert lub.lambda_pair(e) == pytest.approx(pair, rel=1e-14)
        assert lub.lambda_wall(e) == pytest.approx(wall, rel=1e-14)
    np.testing.assert_allclose(lub.lambda_pair_reference(EPS), [lub.lambda_pair(e) for e in EPS])
    np.testing.assert_allclose(lub.lambda_wall_reference(EPS), [lub.lambda_wall(e) for e in EPS])


def test_lambda_leading_asymptotes():
    """Reynolds' squeeze film: lambda -> 1/eps (wall) and 1/(2 eps) (two spheres)."""
    e = 1e-4
    assert lub.lambda_wall(e) == pytest.approx(1 / e, rel=3e-4)  # next terms 2.8 / 1e4
    assert lub.lambda_pair(e) == pytest.approx(1 / (2 * e), rel=1.2e-3)  # next 5.5 / 5e3
    # what is left is the logarithmic term and the constant, to O(eps ln eps)
    assert lub.lambda_wall(e) - 1 / e == pytest.approx(-0.2 * math.log(e) + 0.9713, rel=1e-4)
    assert lub.lambda_pair(e) - 1 / (2 * e) == pytest.approx(-0.45 * math.log(e) + 1.346, rel=1e-4)


# -- (b) the force in the contact kernel -------------------------------------------------------
def loads(
    pos, vel, radius, fixed=None, walls=(), mu=MU, eps_in=E_IN, eps_out=E_OUT, compliance=0.0
):
    """Contact force on every sphere from the kernel (linear law, no history)."""
    pos = np.array(pos, float)
    n = len(pos)
    radius = np.array(radius, float)
    fixed = np.zeros(n, bool) if fixed is None else np.array(fixed, bool)
    lengths, periodic = np.array(BOX), np.array([True, False, True])
    nbr, count, origin, offset, _ = neighbour_lists(
        pos, radius, fixed, lengths, periodic, 0.1 * D, cap=8
    )
    walls = np.array(walls, np.int64).reshape(-1, 2)
    params = np.array([0.0, 1e7, 0.1])
    force, torque = np.zeros((n, 3)), np.zeros((n, 3))
    partner = np.full((n, MAX_CONTACTS), -1, np.int64)
    spring = np.zeros((n, MAX_CONTACTS, 3))
    new_p, new_s = partner.copy(), spring.copy()
    args = (np.array(vel, float), np.zeros((n, 3)), radius, RHO * np.pi / 6 * (2 * radius) ** 3)
    cp = ContactParameters.of(0, params, 0.1, 0.1, 0.4, mu, eps_in, eps_out, compliance)
    contact_loads(
        pos, *args, fixed, nbr, count, origin, offset, lengths, walls, cp, 1e-7, partner,
        spring, new_p, new_s, force, torque,
    )  # fmt: skip
    return force, torque


def pair_at(eps, u, r_j=R, fixed_j=False, eps_in=E_IN, eps_out=E_OUT, mu=MU):
    """Sphere 0 below sphere 1 at gap eps x the reduced radius, closing at speed u."""
    r_red = 2 * R * r_j / (R + r_j)
    y0 = 0.004
    pos = [[0.005, y0, 0.005], [0.005, y0 + R + r_j + eps * r_red, 0.005]]
    vel = [[0.0, 0.5 * u, 0.0], [0.0, 0.0 if fixed_j else -0.5 * u, 0.0]]
    force, torque = loads(
        pos, vel, [R, r_j], [False, fixed_j], mu=mu, eps_in=eps_in, eps_out=eps_out
    )
    gap = pos[1][1] - pos[0][1] - R - r_j  # the kernel's gap up to rounding
    un = 0.5 * u if fixed_j else u
    expected = lub.lubrication_force_reference(False, mu, r_red, un, gap / r_red, eps_in, eps_out)
    return force, torque, float(expected)


@pytest.mark.parametrize("eps", [0.002, 0.01, 0.03, 0.049])
def test_pair_force_in_range_is_equal_and_opposite(eps):
    u = 0.01
    force, torque, expected = pair_at(eps, u)
    lam = lub.lambda_pair_reference(eps) - lub.lambda_pair_reference(E_OUT)
    # Jeffrey: each sphere approaches at u / 2 (Reynolds squeeze film to leading order)
    assert expected == pytest.approx(-6 * math.pi * MU * R * 0.5 * u * lam, rel=1e-8)
    # on sphere 0 along the normal to sphere 1 (+y): pushed back while approaching
    assert force[0, 1] == pytest.approx(expected, rel=1e-10) and expected < 0.0
    assert force[1, 1] == -force[0, 1]  # equal and opposite, bit for bit
    assert np.all(force[:, [0, 2]] == 0.0) and np.all(torque == 0.0)
    # separating: pulled together, same magnitude
    back, _, _ = pair_at(eps, -u)
    assert back[0, 1] == pytest.approx(-expected, rel=1e-10) and back[0, 1] > 0.0


def test_pair_force_zero_out_of_range_and_in_overlap():
    # listed neighbours (skin 0.1 D) at and beyond the range
    for eps in (E_OUT * (1 + 1e-9), 0.06, 0.15):
        force, _, _ = pair_at(eps, 0.01)
        assert np.all(force == 0.0)
    force, _, expected = pair_at(-1e-4, 0.01)  # overlap: the contact force alone
    off, _, _ = pair_at(-1e-4, 0.01, mu=0.0)
    assert expected == 0.0 and force[0, 1] < 0.0
    np.testing.assert_array_equal(force, off)


def test_pair_force_saturates_below_the_roughness():
    u = 0.01
    at_sigma = -3 * math.pi * MU * R * u * (lub.lambda_pair(E_IN) - lub.lambda_pair(E_OUT))
    for eps in (0.0, 2e-4, 9e-4):
        force, _, _ = pair_at(eps, u)
        assert force[0, 1] == pytest.approx(at_sigma, rel=1e-12)
    # other range and roughness
    force, _, expected = pair_at(0.005, u, eps_in=0.01, eps_out=0.1)
    sat = -3 * math.pi * MU * R * u * (lub.lambda_pair(0.01) - lub.lambda_pair(0.1))
    assert force[0, 1] == pytest.approx(sat, rel=1e-12) == expected


def test_fixed_partner_and_unequal_radii():
    """A mobile sphere near a fixed one takes the whole force; unequal radii use the
    reduced radius 2 R_i R_j / (R_i + R_j)."""
    force, _, expected = pair_at(0.01, 0.01, fixed_j=True)
    assert force[0, 1] == pytest.approx(expected, rel=1e-10) and expected < 0.0
    assert np.all(force[1] == 0.0)
    force, _, expected = pair_at(0.01, 0.01, r_j=0.6 * R)
    r_red = 2 * R * 0.6 * R / 1.6 / R
    lam = lub.lambda_pair(0.01) - lub.lambda_pair(E_OUT)
    assert expected == pytest.approx(-3 * math.pi * MU * r_red * 0.01 * lam, rel=1e-8)
    assert force[0, 1] == pytest.approx(expected, rel=1e-10)
    assert force[1, 1] == -force[0, 1]


@pytest.mark.parametrize("side", [0, 1])
def test_wall_force_law(side):
    u = 0.01
    sign = 1.0 if side == 0 else -1.0  # the direction away from the wall
    for eps in (5e-4, 0.002, 0.02, 0.049, E_OUT * (1 + 1e-9), 0.2):
        y = R * (1 + eps) if side == 0 else BOX[1] - R * (1 + eps)
        gap = y - R if side == 0 else BOX[1] - y - R
        for approach in (u, -u):
            force, torque = loads(
                [[0.005, y, 0.005]], [[0, -sign * approach, 0]], [R], walls=[(1, side)]
            )
            expected = lub.lubrication_force_reference(True, MU, R, approach, gap / R)
            e = gap / R  # eps up to rounding of the position
            lam = lub.lambda_wall(max(e, E_IN)) - lub.lambda_wall(E_OUT)
            analytic = -6 * math.pi * MU * R * approach * lam if e < E_OUT else 0.0
            assert float(expected) == pytest.approx(analytic, rel=1e-8, abs=1e-30)
            # force on the sphere along the normal to the wall (-sign e_y)
            assert -sign * force[0, 1] == pytest.approx(float(expected), rel=1e-10, abs=1e-30)
            assert force[0, 0] == force[0, 2] == 0.0 and np.all(torque == 0.0)
            if eps < E_OUT:  # opposes the motion
                assert np.sign(force[0, 1]) == np.sign(sign * approach)


# -- (c) a sphere squeezing the film against a wall --------------------------------------------
def test_sphere_approaching_a_wall_follows_the_lubrication_ode():
    """Only lubrication acts (no gravity, no contact ever): m dv/dt = -6 pi mu R v
    (lambda_pw(eps) - lambda_pw(eps_delta)), dh/dt = -v, from eps0 = 0.045."""
    mu, eps0, v0, t_end = 1.0e-2, 0.045, 0.04, 6.0e-4
    mat = material(lubrication=True, restitution=1.0, friction=0.0)
    state = ParticleState.from_arrays(
        [[0.005, R * (1 + eps0), 0.005]], D, RHO, velocity=[[0.0, -v0, 0.0]]
    )
    m = float(state.mass[0])
    dem = DEM(BOX, CHANNEL, mat, impact_speed=0.1, fluid_viscosity=mu)
    dem.initialize(state)
    zero = np.zeros((1, 3))
    n_sub = dem.advance(state, zero, zero, t_end)
    assert n_sub > 100

    def rhs(_, y):
        h, v = y
        lam = lub.lambda_wall_reference(max(h / R, E_IN)) - lub.lambda_wall_reference(E_OUT)
        return [-v, -6 * math.pi * mu * R * v * lam / m]

    sol = solve_ivp(rhs, (0.0, t_end), [eps0 * R, v0], method="DOP853", rtol=1e-11, atol=1e-16)
    h_end, v_end = sol.y[:, -1]
    assert 0.15 * v0 < v_end < 0.6 * v0  # the film has slowed the sphere substantially
    assert h_end / R > 5 * E_IN  # and it has not reached the roughness
    assert -state.velocity[0, 1] == pytest.approx(v_end, rel=1e-3)
    assert state.position[0, 1] - R == pytest.approx(h_end, rel=1e-3)
    assert np.all(state.contact_partner == -1)  # never touched


# -- (d) switched off: as before, bit for bit --------------------------------------------------
def binary_collision(mat, steps=60, **kw):
    state = ParticleState.from_arrays(
        [[0.005, 0.005 - R - 1e-6, 0.005], [0.0052, 0.005 + R + 1e-6, 0.005]],
        D,
        RHO,
        velocity=[[0.01, 0.1, 0.0], [0.0, -0.1, 0.02]],
    )
    dem = DEM(BOX, (PERIODIC,) * 6, mat, impact_speed=0.2, **kw)
    dem.initialize(state)
    h = dem.time_step(state)
    zero = np.zeros((2, 3))
    out = []
    for _ in range(steps):
        dem.advance(state, zero, zero, 5 * h, dt_dem=h)
        used = (state.contact_partner != -1)[..., None]
        springs = np.where(used, state.contact_spring, 0.0)
        out.append(
            np.concatenate(
                [a.ravel() for a in (state.position, state.velocity, state.omega, state.quaternion)]
                + [state.contact_force.ravel(), state.contact_torque.ravel(), springs.ravel()]
            )
        )
    return np.array(out), h


def test_switched_off_is_bit_identical():
    plain, h = binary_collision(material())
    ignored, h1 = binary_collision(material(), fluid_viscosity=MU)  # lubrication = false
    zero_mu, h2 = binary_collision(material(lubrication=True), fluid_viscosity=0.0)
    np.testing.assert_array_equal(ignored, plain)
    np.testing.assert_array_equal(zero_mu, plain)
    assert h == h1 == h2
    assert np.abs(plain[:, 26:32]).max() > 0.0  # the spheres did collide
    wet, _ = binary_collision(material(lubrication=True), fluid_viscosity=MU)
    assert not np.array_equal(wet, plain)  # and the correction is live when on


# -- configuration and refusals ---------------------------------------------------------------
def test_material_keys_and_refusals():
    mat = material()
    assert (mat.lubrication_range, mat.lubrication_roughness) == (0.05, 0.001)
    with pytest.raises(ValidationError, match=r"lubrication_roughness.*lubrication_range"):
        material(lubrication_range=0.01, lubrication_roughness=0.01)
    with pytest.raises(ValidationError):
        material(lubrication_range=0.6)
    with pytest.raises(ValueError, match="viscosity"):
        DEM(BOX, CHANNEL, material(lubrication=True), impact_speed=0.1)
    state = ParticleState.from_arrays([[0.005, 0.005, 0.005]], D, RHO)
    dem = DEM(
        BOX, CHANNEL, material(lubrication=True), impact_speed=0.1, skin=0.04 * R,
        fluid_viscosity=MU,
    )  # fmt: skip
    with pytest.raises(ValueError, match="skin"):
        dem.initialize(state)


# -- (d) the elastohydrodynamic cut-off (Davis, Serayssol & Hinch 1986) -------------------------
def compliance_for(gap_over_r, u, a, r=R, mu=MU):
    """4 theta putting the elastic gap (4 theta mu u a^1.5)^0.4 at gap_over_r x r."""
    return (gap_over_r * r) ** 2.5 / (mu * u * a**1.5)


def test_elastic_gap_formula():
    c = lub.elastic_compliance(2.0e11, 0.3)
    assert c == pytest.approx(8 * (1 - 0.09) / (math.pi * 2.0e11), rel=1e-15)
    # steel sphere R = 1.5 mm at 0.43 m/s in a 0.027 Pa s oil: about 0.14 um, 1e-4 R
    h = lub.elastic_gap(c, 0.027, 1.5e-3, -0.43)
    assert h == pytest.approx((c * 0.027 * 0.43 * 1.5e-3**1.5) ** 0.4, rel=1e-14)
    assert 0.1e-6 < h < 0.2e-6
    assert lub.elastic_gap(0.0, 0.027, 1.5e-3, 0.43) == 0.0
    # Davis et al.'s elasticity parameter 4 theta mu u a^1.5 / h^2.5 is one there
    assert c * 0.027 * 0.43 * 1.5e-3**1.5 / h**2.5 == pytest.approx(1.0, rel=1e-12)


def test_wall_force_saturates_at_the_elastic_gap():
    u, e_el = 0.01, 5.0 * E_IN  # the elastic gap above the roughness
    comp = compliance_for(e_el, u, R)
    lam_sat = lub.lambda_wall(e_el) - lub.lambda_wall(E_OUT)
    for eps in (1e-4, 2e-3, 4.9e-3, 0.01, 0.03):
        y = R * (1 + eps)
        for approach in (u, -u):  # the cut-off takes |u_n|: the same for separation
            force, _ = loads([[0.005, y, 0.005]], [[0, -approach, 0]], [R], walls=[(1, 0)],
                             compliance=comp)  # fmt: skip
            e = (y - R) / R
            lam = lam_sat if e < e_el else lub.lambda_wall(e) - lub.lambda_wall(E_OUT)
            expected = -6 * math.pi * MU * R * approach * lam  # along the normal to the wall
            assert -force[0, 1] == pytest.approx(expected, rel=1e-9)
            ref = lub.lubrication_force_reference(True, MU, R, approach, e, E_IN, E_OUT, comp)
            assert float(ref) == pytest.approx(expected, rel=1e-9)
    # an elastic gap below the roughness changes nothing
    small = compliance_for(0.2 * E_IN, u, R)
    for eps in (1e-4, 5e-4, 0.02):
        y = R * (1 + eps)
        stiff, _ = loads([[0.005, y, 0.005]], [[0, -u, 0]], [R], walls=[(1, 0)], compliance=small)
        rigid, _ = loads([[0.005, y, 0.005]], [[0, -u, 0]], [R], walls=[(1, 0)])
        np.testing.assert_array_equal(stiff, rigid)


def test_pair_elastic_gap_uses_the_reduced_radius():
    u, e_el = 0.01, 4.0 * E_IN
    # two equal spheres: the formula's radius R, Davis et al.'s reduced radius R / 2
    comp = compliance_for(e_el, u, 0.5 * R)
    sat = -3 * math.pi * MU * R * u * (lub.lambda_pair(e_el) - lub.lambda_pair(E_OUT))
    for eps in (2e-3, 3.9e-3):
        pos = [[0.005, 0.004, 0.005], [0.005, 0.004 + 2 * R + eps * R, 0.005]]
        vel = [[0.0, 0.5 * u, 0.0], [0.0, -0.5 * u, 0.0]]
        force, _ = loads(pos, vel, [R, R], compliance=comp)
        assert force[0, 1] == pytest.approx(sat, rel=1e-9)
        assert force[1, 1] == -force[0, 1]
    pos = [[0.005, 0.004, 0.005], [0.005, 0.004 + 2 * R + 0.01 * R, 0.005]]
    force, _ = loads(pos, [[0, 0.5 * u, 0], [0, -0.5 * u, 0]], [R, R], compliance=comp)
    rigid = -3 * math.pi * MU * R * u * (lub.lambda_pair(0.01) - lub.lambda_pair(E_OUT))
    assert force[0, 1] == pytest.approx(rigid, rel=1e-6)


def test_dem_takes_the_compliance_from_the_material():
    mat = material(lubrication=True, lubrication_elastic_modulus=2.0e11, poisson_ratio=0.3)
    dem = DEM(BOX, CHANNEL, mat, impact_speed=0.1, fluid_viscosity=MU)
    assert dem.lub_compliance == pytest.approx(8 * 0.91 / (math.pi * 2.0e11), rel=1e-14)
    rigid = DEM(BOX, CHANNEL, material(lubrication=True), impact_speed=0.1, fluid_viscosity=MU)
    assert rigid.lub_compliance == 0.0
    with pytest.raises(ValidationError, match="lubrication_elastic_modulus"):
        material(lubrication=True, lubrication_elastic_modulus=-1.0)
    with pytest.raises(ValidationError, match="lubrication_elastic_modulus is set but"):
        material(lubrication=False, lubrication_elastic_modulus=2.0e11)
