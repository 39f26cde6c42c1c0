"""LES eddy-viscosity closures: numba kernels against their numpy twins and closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from saltation_cli.fluid.les import CLOSURES, Smagorinsky, get_closure
from saltation_cli.kernels.sgs import (
    filter_width,
    van_driest_damping,
    velocity_gradient_kernel,
    velocity_gradient_reference,
)

N = (6, 7, 5)  # interior cells (nx, ny, nz)
SPACING = (0.11, 0.07, 0.13)  # anisotropic on purpose
DELTA = filter_width(*SPACING)
SHAPE = tuple(n + 2 for n in N)
NU = 1.0e-2
U_TAU = 1.0  # y+ of the cell centres from 3.5 to 45.5: damping f from 0.13 to 0.84
WALL_CASES = [(False, False), (True, False), (False, True), (True, True)]
NAMES = list(CLOSURES)


def random_velocity(seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).standard_normal((3, *SHAPE))


def linear_velocity(grad: np.ndarray, offset=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Face velocities (ghosts included) of ``u_a = offset_a + grad[a, b] x_b``."""
    vel = np.empty((3, *SHAPE))
    for a in range(3):
        coords = [(np.arange(SHAPE[b]) - (0.0 if b == a else 0.5)) * SPACING[b] for b in range(3)]
        x = np.meshgrid(*coords, indexing="ij")
        vel[a] = offset[a] + sum(grad[a, b] * x[b] for b in range(3))
    return vel


def nu_t(name: str, vel: np.ndarray, *, walls=(False, False), solid=None, constant=None, **kw):
    out = np.full(SHAPE, np.nan)  # the ghosts must stay untouched
    CLOSURES[name].eddy_viscosity(
        vel,
        SPACING,
        out,
        u_tau=kw.get("u_tau", U_TAU),
        nu=kw.get("nu", NU),
        constant=constant,
        walls=walls,
        solid=solid,
    )
    interior = out[1:-1, 1:-1, 1:-1]
    ghosts = out.copy()
    ghosts[1:-1, 1:-1, 1:-1] = np.nan
    assert np.all(np.isnan(ghosts)), "a ghost of out was written"
    assert np.all(np.isfinite(interior))
    return interior


def damping_rows(walls) -> np.ndarray:
    """Van Driest f at the interior cell centres along y, written out independently."""
    ny, dy = N[1], SPACING[1]
    y = (np.arange(ny) + 0.5) * dy
    dist = []
    if walls[0]:
        dist.append(y)
    if walls[1]:
        dist.append(ny * dy - y)
    if not dist:
        return np.ones(ny)
    return 1.0 - np.exp(-np.min(dist, axis=0) * U_TAU / NU / 25.0)


def wale_closed_form(g: np.ndarray, c_w: float = 0.5) -> float:
    """WALE from an analytic (constant) gradient tensor ``g[a, b] = du_a/dx_b``."""
    s = 0.5 * (g + g.T)
    g2 = g @ g
    sd = 0.5 * (g2 + g2.T) - np.trace(g2) / 3.0 * np.eye(3)
    ss, sdsd = np.sum(s * s), np.sum(sd * sd)
    return (c_w * DELTA) ** 2 * sdsd**1.5 / (ss**2.5 + sdsd**1.25)


# ---------------------------------------------------------------- (a) kernels against twins


def test_gradient_kernel_matches_twin():
    vel = random_velocity(1)
    grad = np.full((3, 3, *SHAPE), np.nan)
    velocity_gradient_kernel(vel, *SPACING, grad)
    ref = velocity_gradient_reference(vel, SPACING)
    np.testing.assert_allclose(grad[:, :, 1:-1, 1:-1, 1:-1], ref, rtol=1e-12, atol=0)
    assert np.all(np.isnan(grad[:, :, 0])) and np.all(np.isnan(grad[:, :, :, :, -1]))


def test_gradient_is_exact_for_a_linear_field():
    g = np.random.default_rng(2).standard_normal((3, 3))
    grad = np.zeros((3, 3, *SHAPE))
    velocity_gradient_kernel(linear_velocity(g, offset=(0.3, -0.2, 0.1)), *SPACING, grad)
    expected = np.broadcast_to(g[:, :, None, None, None], (3, 3, *N))
    # round-off only: values of O(|g| L) differenced over one cell
    np.testing.assert_allclose(grad[:, :, 1:-1, 1:-1, 1:-1], expected, rtol=0, atol=1e-13)


@pytest.mark.parametrize("name", NAMES)
def test_kernel_matches_twin_on_a_random_field(name):
    vel = random_velocity(3)
    solid = np.random.default_rng(4).random(SHAPE)
    for walls in WALL_CASES:
        for mask in (None, solid):
            got = nu_t(name, vel, walls=walls, solid=mask)
            ref = CLOSURES[name].reference(
                vel, SPACING, u_tau=U_TAU, nu=NU, constant=None, walls=walls, solid=mask
            )
            np.testing.assert_allclose(got, ref, rtol=1e-12, atol=0)
    if name != "none":
        assert np.max(got) > 0.0


# ------------------------------------------------------------------------ (b) pure shear


@pytest.mark.parametrize("walls", WALL_CASES)
@pytest.mark.parametrize(("comp", "axis"), [(a, b) for a in range(3) for b in range(3) if a != b])
def test_pure_shear(comp, axis, walls):
    shear = -3.7
    g = np.zeros((3, 3))
    g[comp, axis] = shear
    vel = linear_velocity(g)
    scale = DELTA**2 * abs(shear)
    # WALE: Sd = 0 for pure shear; the products vanish exactly, allow round-off anyway
    assert np.max(np.abs(nu_t("wale", vel, walls=walls))) <= 1e-14 * scale
    assert np.all(nu_t("none", vel, walls=walls) == 0.0)
    # Smagorinsky: |S| = |a|, so nu_t = (C_s Delta f)^2 |a| row by row
    expected = (0.17 * DELTA * damping_rows(walls)[None, :, None]) ** 2 * abs(shear)
    got = nu_t("smagorinsky", vel, walls=walls)
    np.testing.assert_allclose(got, np.broadcast_to(expected, N), rtol=1e-12, atol=0)


# ------------------------------------------------------------- (c) WALE on non-shear fields


def test_wale_matches_the_hand_formula_for_strain_plus_rotation():
    # u = a y, v = b x: g = [[0, a, 0], [b, 0, 0], [0, 0, 0]], g.g = diag(ab, ab, 0),
    # Sd = ab diag(1/3, 1/3, -2/3), Sd:Sd = 2/3 (ab)^2, S:S = (a + b)^2 / 2
    a, b = 2.0, 0.5
    sdsd, ss = 2.0 / 3.0 * (a * b) ** 2, (a + b) ** 2 / 2.0
    expected = (0.5 * DELTA) ** 2 * sdsd**1.5 / (ss**2.5 + sdsd**1.25)
    g = np.array([[0.0, a, 0.0], [b, 0.0, 0.0], [0.0, 0.0, 0.0]])
    assert wale_closed_form(g) == pytest.approx(expected, rel=1e-14)
    got = nu_t("wale", linear_velocity(g))
    assert expected > 1e-3 * DELTA**2 * a
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=0)


def test_wale_matches_numpy_for_a_general_linear_field():
    rng = np.random.default_rng(5)
    g = rng.standard_normal((3, 3))
    g -= np.trace(g) / 3.0 * np.eye(3)  # solenoidal, as the resolved field
    expected = wale_closed_form(g, c_w=0.45)
    assert expected > 1e-3 * DELTA**2 * np.max(np.abs(g))
    got = nu_t("wale", linear_velocity(g, offset=(1.0, 0.0, -2.0)), constant=0.45)
    # the discrete gradient carries round-off of ~1e-14 relative; WALE amplifies it mildly
    np.testing.assert_allclose(got, expected, rtol=1e-11, atol=0)


@pytest.mark.parametrize("name", [n for n in NAMES if n != "none"])
def test_nu_t_scales_with_the_square_of_the_constant(name):
    vel = random_velocity(6)
    base = nu_t(name, vel, walls=(True, False))
    c = 2.0 * CLOSURES[name].default_constant
    np.testing.assert_allclose(nu_t(name, vel, walls=(True, False), constant=c), 4.0 * base)


# -------------------------------------------------------------------------- (d) solid mask


@pytest.mark.parametrize("name", NAMES)
def test_solid_mask_zeroes_nu_t(name):
    vel = random_velocity(7)
    solid = np.random.default_rng(8).random(SHAPE)
    solid[2, 3, 4] = 0.5  # exactly at the threshold counts as solid
    solid[3, 3, 4] = np.nextafter(0.5, 0.0)
    inside = solid[1:-1, 1:-1, 1:-1] >= 0.5
    assert 0 < inside.sum() < inside.size
    for walls in WALL_CASES:
        free = nu_t(name, vel, walls=walls)
        masked = nu_t(name, vel, walls=walls, solid=solid)
        assert np.all(masked[inside] == 0.0)
        assert np.array_equal(masked[~inside], free[~inside])
        if name != "none":
            assert masked[2, 2, 3] > 0.0  # cell (3, 3, 4), just below the threshold


# ------------------------------------------------------------------------ (e) uniform field


@pytest.mark.parametrize("name", NAMES)
def test_uniform_velocity_gives_zero(name):
    vel = linear_velocity(np.zeros((3, 3)), offset=(1.3, -0.4, 2.1))
    for walls in WALL_CASES:
        assert np.all(nu_t(name, vel, walls=walls) == 0.0)


# -------------------------------------------------------------------- (f) Van Driest damping


def test_van_driest_function_values():
    y_plus = np.array([0.0, 25.0, 50.0, 2.5, np.inf])
    expected = [0.0, 1.0 - math.exp(-1.0), 1.0 - math.exp(-2.0), 1.0 - math.exp(-0.1), 1.0]
    np.testing.assert_allclose(van_driest_damping(y_plus), expected, rtol=1e-15, atol=0)
    assert van_driest_damping(26.0, a_plus=26.0) == pytest.approx(1.0 - math.exp(-1.0))


@pytest.mark.parametrize(
    ("walls", "exponents"),
    [
        ((True, False), [1, 3, 5, 7, 9, 11, 13]),
        ((False, True), [13, 11, 9, 7, 5, 3, 1]),
        ((True, True), [1, 3, 5, 7, 5, 3, 1]),
    ],
)
def test_van_driest_damping_in_the_kernel(walls, exponents):
    # u_tau / nu = 50 / dy: the cell centres sit at y+ = 25, 75, 125, ... = A+ (1, 3, 5, ...)
    u_tau = 50.0 / SPACING[1] * NU
    shear = 2.0
    g = np.zeros((3, 3))
    g[0, 1] = shear
    got = nu_t("smagorinsky", linear_velocity(g), walls=walls, u_tau=u_tau)
    f = np.sqrt(got / abs(shear)) / (0.17 * DELTA)
    expected = 1.0 - np.exp(-np.array(exponents, dtype=float))
    np.testing.assert_allclose(f, np.broadcast_to(expected[None, :, None], N), rtol=1e-12)
    # no wall: no damping; u_tau = 0 beside a wall: fully damped
    f_free = np.sqrt(nu_t("smagorinsky", linear_velocity(g), u_tau=u_tau) / shear) / 0.17 / DELTA
    np.testing.assert_allclose(f_free, 1.0, rtol=1e-12)
    assert np.all(nu_t("smagorinsky", linear_velocity(g), walls=walls, u_tau=0.0) == 0.0)


def test_smagorinsky_a_plus_is_configurable():
    g = np.zeros((3, 3))
    g[0, 1] = 1.0
    closure = get_closure("smagorinsky", a_plus=50.0)
    assert isinstance(closure, Smagorinsky) and closure.a_plus == 50.0
    assert get_closure("smagorinsky") is CLOSURES["smagorinsky"]
    out = np.zeros(SHAPE)
    u_tau = 50.0 / SPACING[1] * NU  # first centre at y+ = 25 = A+ / 2
    closure.eddy_viscosity(
        linear_velocity(g), SPACING, out, u_tau=u_tau, nu=NU, constant=None, walls=(True, False)
    )
    f = math.sqrt(out[1, 1, 1]) / (0.17 * DELTA)
    assert f == pytest.approx(1.0 - math.exp(-0.5), rel=1e-12)


# ------------------------------------------------------------------------- registry, checks


def test_registry_names_and_defaults():
    assert set(CLOSURES) == {"wale", "smagorinsky", "none"}
    assert CLOSURES["wale"].default_constant == 0.5
    assert CLOSURES["smagorinsky"].default_constant == 0.17
    assert CLOSURES["smagorinsky"].a_plus == 25.0
    assert CLOSURES["none"].default_constant == 0.0
    for name, closure in CLOSURES.items():
        assert closure.name == name and get_closure(name) is closure


def test_bad_inputs_are_rejected():
    closure = CLOSURES["wale"]
    vel = random_velocity(9)
    good = dict(u_tau=U_TAU, nu=NU, constant=None, walls=(True, True))
    with pytest.raises(ValueError, match="unknown LES closure"):
        get_closure("dynamic")
    with pytest.raises(ValueError, match="out must"):
        closure.eddy_viscosity(vel, SPACING, np.zeros((2, 2, 2)), **good)
    with pytest.raises(ValueError, match="out must"):
        closure.eddy_viscosity(vel, SPACING, np.zeros(SHAPE, dtype=np.float32), **good)
    with pytest.raises(ValueError, match="vel must"):
        closure.eddy_viscosity(vel[:2], SPACING, np.zeros(SHAPE), **good)
    with pytest.raises(ValueError, match="solid must"):
        closure.eddy_viscosity(vel, SPACING, np.zeros(SHAPE), **good, solid=np.zeros((3, 3, 3)))
    with pytest.raises(ValueError, match="spacing"):
        closure.eddy_viscosity(vel, (0.1, 0.0, 0.1), np.zeros(SHAPE), **good)
    with pytest.raises(ValueError, match="walls"):
        closure.eddy_viscosity(vel, SPACING, np.zeros(SHAPE), **{**good, "walls": (1, 0)})
    with pytest.raises(ValueError, match="constant"):
        closure.eddy_viscosity(vel, SPACING, np.zeros(SHAPE), **{**good, "constant": -0.5})
    with pytest.raises(ValueError, match="nu must"):
        closure.eddy_viscosity(vel, SPACING, np.zeros(SHAPE), **{**good, "nu": 0.0})
