"""Normal contact laws: the closed-form potential law against quadratures of Eq. 4, and every
registry entry against independent head-on impact integrations (restitution, energy,
stiffness, contact duration)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from numba import njit
from scipy import integrate
from scipy.special import beta as beta_fn

from saltation_cli.config.particles import ContactLaw, Material
from saltation_cli.kernels import contact as ck
from saltation_cli.particles import contact_laws as cl

D = 1.0e-3
R = 0.5 * D
RHO = 2650.0


def paper_material(**changes) -> Material:
    """The paper's FDEM material (E = 10 MPa, nu = 0.3, e = 0.97, kp = 10 lambda)."""
    return Material(density=RHO, diameter=D, **changes)


def mass(r: float) -> float:
    return RHO * 4.0 / 3.0 * math.pi * r**3


# (r_i, r_j, m_eff): two equal spheres, two unequal ones, a sphere on a wall
GEOMETRIES = {
    "equal": (R, R, 0.5 * mass(R)),
    "unequal": (R, 0.6 * R, mass(R) * mass(0.6 * R) / (mass(R) + mass(0.6 * R))),
    "wall": (R, 0.0, mass(R)),
}
SPEEDS = (0.05, 0.15, 0.5)


def params_of(name: str, **changes) -> np.ndarray:
    return cl.CONTACT_LAWS[name].parameters(paper_material(**changes))


def impact(law_id, params, r_i, r_j, m_eff, v0):
    """Head-on impact m delta'' = -F(delta, delta'), delta(0) = 0, delta'(0) = v0.

    Integrated with DOP853 to the return to delta = 0 (separation), dense output kept.
    """

    def rhs(_t, y):
        return (y[1], -ck.normal_force(law_id, params, y[0], y[1], r_i, r_j, m_eff) / m_eff)

    def separated(_t, y):
        return y[0]

    separated.terminal = True
    separated.direction = -1.0
    scale = v0 * 1.0e-4  # overlap scale [m]
    return integrate.solve_ivp(
        rhs, (0.0, 1.0), (0.0, v0), method="DOP853", events=separated, dense_output=True,
        rtol=1e-12, atol=(1e-12 * scale, 1e-12 * v0), first_step=1e-9,
    )  # fmt: skip


def force_pulse_end(sol, law_id, params, r_i, r_j, m_eff):
    """The instant the clipped normal force last vanishes, by bisection on the dense output."""
    t_sep = sol.t_events[0][0]
    lo = sol.t[np.argmax(sol.y[0])]  # the turning point, where the force is positive
    hi = t_sep
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        d, dd = sol.sol(mid)
        if ck.normal_force(law_id, params, d, dd, r_i, r_j, m_eff) > 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


# ---------------------------------------------------------------- registry and parameters


def test_registry_covers_the_config_laws_with_distinct_ids():
    assert set(cl.CONTACT_LAWS) == {m.value for m in ContactLaw}
    ids = {entry.law_id for entry in cl.CONTACT_LAWS.values()}
    assert ids == {ck.LINEAR, ck.HERTZ, ck.POTENTIAL}
    for name, entry in cl.CONTACT_LAWS.items():
        assert entry.name == name
        assert cl.get_law(name) is entry
        assert cl.get_law(entry.law_id) is entry
        assert cl.get_law(ContactLaw(name)) is entry
    with pytest.raises(ValueError):
        cl.get_law("plastic")
    with pytest.raises(ValueError):
        cl.get_law(7)


@pytest.mark.parametrize("name", cl.CONTACT_LAWS)
def test_parameters_from_pydantic_and_plain_namespace(name):
    mat = paper_material()
    entry = cl.CONTACT_LAWS[name]
    p = entry.parameters(mat)
    q = entry.parameters(SimpleNamespace(**mat.model_dump()))
    assert p.dtype == np.float64
    assert p.shape == (ck.N_PARAMS,)
    np.testing.assert_array_equal(p, q)
    assert np.all(np.isfinite(p))


def test_lame_lambda_and_penalty_parameter_of_the_paper():
    lam = cl.lame_lambda(1.0e7, 0.3)
    assert lam == pytest.approx(3.0e6 / 0.52, rel=1e-15)
    assert lam == pytest.approx(5.769e6, rel=1e-4)
    kp = params_of("potential")[ck.POT_KP]
    assert kp == pytest.approx(10.0 * lam, rel=1e-15)
    assert kp == pytest.approx(5.769e7, rel=1e-4)


def test_linear_stiffness_default_and_given():
    p = params_of("linear")
    # k = E D_eff / 2 = E r_eff: E R / 2 for two equal spheres, E R on a wall
    assert ck.normal_stiffness(ck.LINEAR, p, 1e-6, R, R) == pytest.approx(1.0e7 * R / 2)
    assert ck.normal_stiffness(ck.LINEAR, p, 1e-6, R, 0.0) == pytest.approx(1.0e7 * R)
    p = params_of("linear", linear_stiffness=1234.0)
    assert ck.normal_stiffness(ck.LINEAR, p, 1e-6, R, 0.3 * R) == 1234.0


def test_hertz_modulus_of_equal_materials():
    p = params_of("hertz")
    estar = 1.0e7 / (2.0 * (1.0 - 0.09))
    assert p[ck.HZ_ESTAR] == pytest.approx(estar, rel=1e-15)
    delta = 2.0e-6
    f = ck.normal_force(ck.HERTZ, p, delta, 0.0, R, R, 1.0)
    assert f == pytest.approx(4.0 / 3.0 * estar * math.sqrt(R / 2) * delta**1.5, rel=1e-14)


# ------------------------------------------------ the potential law against Eq. 4 quadratures

KP = 5.0e7
PAIRS = [(R, R), (R, 0.6 * R), (0.3 * R, R)]
OVERLAPS = [1e-4 * D, 1e-3 * D, 1e-2 * D, 0.1 * D]


def eq4_boundary_pair(delta, ri, rj):
    """Eq. 4 as written: the boundary integral of n (phi_j - phi_i) over the lens, along z.

    Sphere i at the origin, j at z = d. The lens boundary is the cap of sphere i inside j
    (phi_i = 0) and the cap of sphere j inside i (phi_j = 0); both give positive z parts.
    """
    d = ri + rj - delta
    zs = (d * d + ri * ri - rj * rj) / (2.0 * d)  # the plane of the intersection circle

    def on_cap_i(a):  # point ri (sin a, cos a) of sphere i, outward normal n_z = cos a
        rho, z = ri * math.sin(a), ri * math.cos(a)
        phi_j = KP * (rj - math.hypot(rho, d - z)) / rj
        return math.cos(a) * phi_j * 2.0 * math.pi * ri * ri * math.sin(a)

    def on_cap_j(a):  # point c_j + rj (sin a, -cos a), n_z = -cos a, integrand -n_z phi_i
        rho, z = rj * math.sin(a), d - rj * math.cos(a)
        phi_i = KP * (ri - math.hypot(rho, z)) / ri
        return math.cos(a) * phi_i * 2.0 * math.pi * rj * rj * math.sin(a)

    ai = math.acos(zs / ri)
    aj = math.acos((d - zs) / rj)
    opts = {"epsabs": 0.0, "epsrel": 1e-12, "limit": 200}
    return (
        integrate.quad(on_cap_i, 0.0, ai, **opts)[0] + integrate.quad(on_cap_j, 0.0, aj, **opts)[0]
    )


def eq4_volume_pair(delta, ri, rj, energy=False):
    """The volume form int (grad phi_j - grad phi_i) dV (or int (phi_i + phi_j) dV) in (z, rho)."""
    d = ri + rj - delta
    zs = (d * d + ri * ri - rj * rj) / (2.0 * d)

    def force(rho, z):
        return (
            2.0 * math.pi * rho * KP
            * (z / (ri * math.hypot(z, rho)) + (d - z) / (rj * math.hypot(d - z, rho)))
        )  # fmt: skip

    def potentials(rho, z):
        phi_i = KP * (ri - math.hypot(z, rho)) / ri
        phi_j = KP * (rj - math.hypot(d - z, rho)) / rj
        return 2.0 * math.pi * rho * (phi_i + phi_j)

    f = potentials if energy else force
    opts = {"epsabs": 0.0, "epsrel": 1e-12}
    below = integrate.dblquad(
        f, d - rj, zs, 0.0, lambda z: math.sqrt(max(rj * rj - (d - z) ** 2, 0.0)), **opts
    )[0]
    above = integrate.dblquad(
        f, zs, ri, 0.0, lambda z: math.sqrt(max(ri * ri - z * z, 0.0)), **opts
    )[0]
    return below + above


def eq4_boundary_wall(delta, r):
    """Eq. 4 for a sphere on the half-space wall with phi_w = kp depth / r, upwards.

    Boundary: the disc on the plane (phi_w = 0, n = up) and the sphere's cap below it
    (phi_s = 0, n_z = -cos theta, theta from the downward axis).
    """
    h = r - delta
    a = math.sqrt(r * r - h * h)

    def disc(rho):
        return 2.0 * math.pi * rho * KP * (r - math.hypot(h, rho)) / r

    def cap(t):
        phi_w = KP * (r * math.cos(t) - h) / r
        return math.cos(t) * phi_w * 2.0 * math.pi * r * r * math.sin(t)

    opts = {"epsabs": 0.0, "epsrel": 1e-12, "limit": 200}
    return (
        integrate.quad(disc, 0.0, a, **opts)[0]
        + integrate.quad(cap, 0.0, math.acos(h / r), **opts)[0]
    )


def eq4_volume_wall(delta, r, energy=False):
    """int (grad phi_s - grad phi_w) dV, or int (phi_s + phi_w) dV, over the cap (depth, rho)."""
    h = r - delta

    def force(rho, s):  # s: depth below the plane; the point is at s + h below the centre
        return 2.0 * math.pi * rho * KP / r * (1.0 + (s + h) / math.hypot(s + h, rho))

    def potentials(rho, s):
        return 2.0 * math.pi * rho * KP * ((r - math.hypot(s + h, rho)) / r + s / r)

    f = potentials if energy else force
    return integrate.dblquad(
        f, 0.0, delta, 0.0, lambda s: math.sqrt(max(r * r - (s + h) ** 2, 0.0)),
        epsabs=0.0, epsrel=1e-12,
    )[0]  # fmt: skip


@pytest.mark.parametrize("ri,rj", PAIRS)
def test_potential_pair_force_equals_eq4_quadrature(ri, rj):
    p = np.array([KP, 0.0, 0.0])
    for delta in OVERLAPS:
        f = ck.normal_force(ck.POTENTIAL, p, delta, 0.0, ri, rj, 1.0)
        assert f == pytest.approx(eq4_boundary_pair(delta, ri, rj), rel=1e-9)
        assert f == pytest.approx(eq4_volume_pair(delta, ri, rj), rel=1e-9)


@pytest.mark.parametrize("ri,rj", PAIRS[:2])
def test_potential_pair_energy_is_the_overlap_integral_of_both_potentials(ri, rj):
    p = np.array([KP, 0.0, 0.0])
    for delta in OVERLAPS[1:]:
        u = ck.elastic_energy(ck.POTENTIAL, p, delta, ri, rj)
        assert u == pytest.approx(eq4_volume_pair(delta, ri, rj, energy=True), rel=1e-9)


def test_potential_wall_force_and_energy_equal_eq4_quadrature():
    p = np.array([KP, 0.0, 0.0])
    for delta in OVERLAPS:
        f = ck.normal_force(ck.POTENTIAL, p, delta, 0.0, R, 0.0, 1.0)
        assert f == pytest.approx(eq4_boundary_wall(delta, R), rel=1e-9)
        assert f == pytest.approx(eq4_volume_wall(delta, R), rel=1e-9)
        assert f == pytest.approx(math.pi * KP * delta**2 * (2.0 - delta / R), rel=1e-14)
        u = ck.elastic_energy(ck.POTENTIAL, p, delta, R, 0.0)
        assert u == pytest.approx(eq4_volume_wall(delta, R, energy=True), rel=1e-9)


@pytest.mark.parametrize("ri,rj", PAIRS)
def test_potential_small_overlap_limit(ri, rj):
    """F = pi kp delta^2 [1 - (2 delta / 3)(Ri^3 + Rj^3) / (Ri Rj (Ri + Rj)^2) + O(delta^2)]."""
    p = np.array([KP, 0.0, 0.0])
    c1 = 2.0 / 3.0 * (ri**3 + rj**3) / (ri * rj * (ri + rj) ** 2)
    rmin = min(ri, rj)
    for x in (1e-5, 1e-4, 1e-3, 1e-2):
        delta = x * rmin
        ratio = ck.normal_force(ck.POTENTIAL, p, delta, 0.0, ri, rj, 1.0) / (
            math.pi * KP * delta**2
        )
        assert abs(ratio - 1.0) < 2.0 * c1 * delta
        assert abs(ratio - (1.0 - c1 * delta)) < 5.0 * (delta / rmin) ** 2


def test_potential_continues_linearly_beyond_its_range():
    p = np.array([KP, 0.0, 0.0])
    for rj in (0.6 * R, 0.0):
        lim = min(R, rj) if rj > 0 else R
        f0 = ck.normal_force(ck.POTENTIAL, p, lim, 0.0, R, rj, 1.0)
        k0 = ck.normal_stiffness(ck.POTENTIAL, p, lim, R, rj)
        assert k0 > 0.0
        f1 = ck.normal_force(ck.POTENTIAL, p, 1.1 * lim, 0.0, R, rj, 1.0)
        assert f1 == pytest.approx(f0 + k0 * 0.1 * lim, rel=1e-14)
        below = ck.normal_force(ck.POTENTIAL, p, lim * (1 - 1e-9), 0.0, R, rj, 1.0)
        assert below == pytest.approx(f0, rel=1e-8)


# ------------------------------------------------------- every law: elastic part consistency


@pytest.mark.parametrize("geometry", GEOMETRIES)
@pytest.mark.parametrize("name", cl.CONTACT_LAWS)
def test_normal_stiffness_is_the_derivative_of_the_elastic_force(name, geometry):
    ri, rj, m = GEOMETRIES[geometry]
    law, p = cl.CONTACT_LAWS[name].law_id, params_of(name)
    for delta in (1e-7, 1e-6, 1e-5, 1e-4):
        h = 1e-5 * delta
        fd = (
            ck.normal_force(law, p, delta + h, 0.0, ri, rj, m)
            - ck.normal_force(law, p, delta - h, 0.0, ri, rj, m)
        ) / (2.0 * h)
        assert ck.normal_stiffness(law, p, delta, ri, rj) == pytest.approx(fd, rel=1e-7)


@pytest.mark.parametrize("geometry", GEOMETRIES)
@pytest.mark.parametrize("name", cl.CONTACT_LAWS)
def test_elastic_energy_is_the_integral_of_the_elastic_force(name, geometry):
    ri, rj, m = GEOMETRIES[geometry]
    law, p = cl.CONTACT_LAWS[name].law_id, params_of(name)
    for delta in (1e-6, 1e-5, 1e-4):
        work = integrate.quad(
            lambda x: ck.normal_force(law, p, x, 0.0, ri, rj, m), 0.0, delta,
            epsabs=0.0, epsrel=1e-12,
        )[0]  # fmt: skip
        assert ck.elastic_energy(law, p, delta, ri, rj) == pytest.approx(work, rel=1e-10)


@pytest.mark.parametrize("geometry", GEOMETRIES)
@pytest.mark.parametrize("name", cl.CONTACT_LAWS)
def test_force_and_stiffness_equal_their_numpy_twins(name, geometry):
    """Every registry law, inside the potential law's range and beyond it (where it goes
    on linearly), approaching and separating."""
    ri, rj, m = GEOMETRIES[geometry]
    law, p = cl.CONTACT_LAWS[name].law_id, params_of(name)
    for delta in (1e-7, 1e-6, 1e-5, 1e-4, 0.5 * rj if rj > 0 else 0.5 * ri, 1.2 * ri):
        for rate in (0.0, 0.1, -0.05):
            twin = ck.normal_force_reference(law, p, delta, rate, ri, rj, m)
            assert ck.normal_force(law, p, delta, rate, ri, rj, m) == pytest.approx(
                twin, rel=1e-12, abs=1e-300
            )
        assert ck.normal_stiffness(law, p, delta, ri, rj) == pytest.approx(
            ck.normal_stiffness_reference(law, p, delta, ri, rj), rel=1e-12
        )


@pytest.mark.parametrize("name", cl.CONTACT_LAWS)
def test_no_force_without_overlap_and_no_attraction(name):
    law, p = cl.CONTACT_LAWS[name].law_id, params_of(name)
    for ri, rj, m in GEOMETRIES.values():
        assert ck.normal_force(law, p, 0.0, 1.0, ri, rj, m) == 0.0
        assert ck.normal_force(law, p, -1e-6, 1.0, ri, rj, m) == 0.0
        assert ck.normal_force(law, p, 1e-6, -1e3, ri, rj, m) == 0.0
        assert ck.normal_force(law, p, 1e-6, 0.1, ri, rj, m) > ck.normal_force(
            law, p, 1e-6, 0.0, ri, rj, m
        )


def test_kernels_are_callable_from_numba():
    @njit
    def total(law, params, delta, r_i, r_j, m):
        return (
            ck.normal_force(law, params, delta, 0.1, r_i, r_j, m)
            + ck.normal_stiffness(law, params, delta, r_i, r_j)
            + ck.elastic_energy(law, params, delta, r_i, r_j)
        )

    for name, entry in cl.CONTACT_LAWS.items():
        p = params_of(name)
        expect = (
            ck.normal_force(entry.law_id, p, 2e-6, 0.1, R, 0.0, 1e-6)
            + ck.normal_stiffness(entry.law_id, p, 2e-6, R, 0.0)
            + ck.elastic_energy(entry.law_id, p, 2e-6, R, 0.0)
        )
        assert total(entry.law_id, p, 2e-6, R, 0.0, 1e-6) == pytest.approx(expect, rel=1e-15)


# ------------------------------------------------------------------------ damping calibration


@pytest.mark.parametrize("power", [1.0, 1.5, 2.0])
def test_undamped_scaled_impact_duration_is_the_beta_function_value(power):
    """T* = 2 x_m B(1/(p+1), 1/2) / (p+1), x_m = ((p+1)/2)^(1/(p+1)); e = 1."""
    e, t = cl.dimensionless_impact(power, 0.0)
    xm = ((power + 1.0) / 2.0) ** (1.0 / (power + 1.0))
    assert t == pytest.approx(
        2.0 * xm * beta_fn(1.0 / (power + 1.0), 0.5) / (power + 1.0), rel=1e-9
    )
    assert e == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize("restitution", [0.97, 0.7, 0.3])
def test_linear_damping_ratio_is_exact_for_the_clipped_law(restitution):
    zeta = cl.linear_damping_ratio(restitution)
    assert cl.linear_restitution(zeta)[0] == pytest.approx(restitution, rel=1e-13)
    assert cl.dimensionless_impact(1.0, 2.0 * zeta)[0] == pytest.approx(restitution, rel=1e-9)
    classic = cl.linear_damping_ratio(restitution, clipped=False)
    assert math.exp(-math.pi * classic / math.sqrt(1 - classic**2)) == pytest.approx(
        restitution, rel=1e-13
    )


def test_calibrated_damping_factors_for_the_paper_restitution():
    # regression values of the scaled-impact root-finds (5 significant digits)
    assert cl.calibrate_damping(1.5, 0.97) == pytest.approx(0.0218142, rel=1e-5)
    assert cl.calibrate_damping(2.0, 0.97) == pytest.approx(0.0238962, rel=1e-5)
    assert cl.calibrate_damping(1.0, 0.97) == pytest.approx(2.0 * 0.00975559, rel=1e-5)
    for power in (1.0, 1.5, 2.0):
        assert cl.calibrate_damping(power, 1.0) == 0.0
    with pytest.raises(ValueError):
        cl.linear_damping_ratio(0.1)


# --------------------------------------------------------- head-on impacts, every law


@pytest.mark.parametrize("restitution", [0.97, 0.7])
@pytest.mark.parametrize("geometry", GEOMETRIES)
@pytest.mark.parametrize("name", cl.CONTACT_LAWS)
def test_restitution_is_the_set_value_at_every_impact_speed(name, geometry, restitution):
    ri, rj, m = GEOMETRIES[geometry]
    law, p = cl.CONTACT_LAWS[name].law_id, params_of(name, restitution=restitution)
    # linear and Hertz scale exactly; the potential law only to O(delta / R): at 0.5 m/s
    # delta / R ~ 0.02 and e falls 1e-4 (e = 0.97) to 1.2e-3 (e = 0.7) below the set value
    tol = 2e-3 if name == "potential" else 1e-6
    for v0 in SPEEDS:
        sol = impact(law, p, ri, rj, m, v0)
        assert sol.status == 1
        e = -sol.y_events[0][0][1] / v0
        assert e == pytest.approx(restitution, rel=tol)


@pytest.mark.parametrize("name", cl.CONTACT_LAWS)
def test_fixed_step_rk4_gives_the_same_restitution(name):
    """A plain RK4 (no adaptivity, no event location) as a check on the adaptive impacts."""
    ri, rj, m = GEOMETRIES["equal"]
    law, p = cl.CONTACT_LAWS[name].law_id, params_of(name)
    v0, steps = 0.3, 2000
    dt = 2.0 * math.pi * math.sqrt(m / ck.normal_stiffness(law, p, v0 * 3e-5, ri, rj)) / steps

    def acc(d, dd):
        return -ck.normal_force(law, p, d, dd, ri, rj, m) / m

    d, dd = 0.0, v0
    while d >= 0.0:
        k1 = (dd, acc(d, dd))
        k2 = (dd + 0.5 * dt * k1[1], acc(d + 0.5 * dt * k1[0], dd + 0.5 * dt * k1[1]))
        k3 = (dd + 0.5 * dt * k2[1], acc(d + 0.5 * dt * k2[0], dd + 0.5 * dt * k2[1]))
        k4 = (dd + dt * k3[1], acc(d + dt * k3[0], dd + dt * k3[1]))
        d += dt / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
        dd += dt / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
    assert -dd / v0 == pytest.approx(0.97, rel=1e-3)
    assert -dd / v0 == pytest.approx(
        -impact(law, p, ri, rj, m, v0).y_events[0][0][1] / v0, rel=1e-4
    )


@pytest.mark.parametrize("geometry", GEOMETRIES)
@pytest.mark.parametrize("name", cl.CONTACT_LAWS)
def test_energy_is_conserved_without_damping(name, geometry):
    ri, rj, m = GEOMETRIES[geometry]
    law, p = cl.CONTACT_LAWS[name].law_id, params_of(name, restitution=1.0)
    v0 = 0.3
    sol = impact(law, p, ri, rj, m, v0)
    e0 = 0.5 * m * v0 * v0
    for t in np.linspace(0.0, sol.t_events[0][0], 201):
        d, dd = sol.sol(t)
        total = 0.5 * m * dd * dd + ck.elastic_energy(law, p, d, ri, rj)
        assert total == pytest.approx(e0, rel=1e-6)
    assert -sol.y_events[0][0][1] == pytest.approx(v0, rel=1e-8)


@pytest.mark.parametrize("geometry", GEOMETRIES)
@pytest.mark.parametrize("name", cl.CONTACT_LAWS)
def test_contact_duration_matches_the_integrated_impact(name, geometry):
    ri, rj, m = GEOMETRIES[geometry]
    law, p = cl.CONTACT_LAWS[name].law_id, params_of(name)
    for v0 in (SPEEDS[0], SPEEDS[-1]):
        sol = impact(law, p, ri, rj, m, v0)
        measured = force_pulse_end(sol, law, p, ri, rj, m)
        assert cl.contact_duration(name, p, ri, rj, m, v0) == pytest.approx(measured, rel=1e-3)
    if name == "linear":  # independent of the speed; pi / omega_d up to the clip
        k = ck.normal_stiffness(law, p, 0.0, ri, rj)
        zeta = p[ck.LIN_ZETA]
        omega_d = math.sqrt(k / m) * math.sqrt(1.0 - zeta**2)
        assert measured == pytest.approx(math.pi / omega_d, rel=1e-2)
