"""The single-phase solver against analytic solutions: projection, KE, Taylor-Green, Poiseuille."""

from __future__ import annotations

import math

import numpy as np
import pytest

from saltation_cli.fluid.navier_stokes import FluidSolver, bulk_velocity
from saltation_cli.fluid.timesteppers import TIME_SCHEMES
from saltation_cli.grid import FREE_SLIP, NO_SLIP, PERIODIC, StaggeredGrid
from saltation_cli.kernels.halo import fill_velocity_halo
from saltation_cli.kernels.operators import divergence_f2c, momentum_rhs
from saltation_cli.state import FlowState

PERIODIC_BOX = (PERIODIC,) * 6
OPEN_CHANNEL = (PERIODIC, PERIODIC, NO_SLIP, FREE_SLIP, PERIODIC, PERIODIC)
CLOSED_CHANNEL = (PERIODIC, PERIODIC, NO_SLIP, NO_SLIP, PERIODIC, PERIODIC)
CLOSED_BOX = (NO_SLIP,) * 6
MIXED = (NO_SLIP, FREE_SLIP, PERIODIC, PERIODIC, FREE_SLIP, NO_SLIP)


def random_state(grid: StaggeredGrid, seed: int = 0) -> FlowState:
    state = FlowState.zeros(grid)
    state.vel[...] = np.random.default_rng(seed).standard_normal(state.vel.shape)
    fill_velocity_halo(state.vel, grid.faces)
    return state


def max_div_ratio(grid: StaggeredGrid, vel: np.ndarray) -> float:
    div = np.zeros(grid.shape)
    divergence_f2c(vel, 1.0 / np.asarray(grid.spacing), 1.0, 1, div)
    return float(np.abs(div).max() * min(grid.spacing) / np.abs(vel).max())


@pytest.mark.parametrize("faces", [PERIODIC_BOX, OPEN_CHANNEL, CLOSED_BOX, MIXED])
def test_projection_is_divergence_free_to_round_off(faces):
    grid = StaggeredGrid((16, 12, 10), (1.0, 0.8, 0.6), faces)
    state = random_state(grid)
    solver = FluidSolver(grid, 1.0e-3)
    assert max_div_ratio(grid, state.vel) > 1.0
    solver.project(state.vel, 1.0e-3)
    fill_velocity_halo(state.vel, grid.faces)
    assert max_div_ratio(grid, state.vel) < 1e-12


@pytest.mark.parametrize("scheme", sorted(TIME_SCHEMES))
@pytest.mark.parametrize("faces", [PERIODIC_BOX, OPEN_CHANNEL, MIXED])
def test_a_full_step_leaves_the_field_divergence_free(faces, scheme):
    grid = StaggeredGrid((16, 12, 10), (1.0, 0.8, 0.6), faces)
    state = random_state(grid, seed=2)
    solver = FluidSolver(grid, 1.0e-2, body_force=(0.3, 0.1, 0.0), scheme=scheme)
    solver.project(state.vel, 1.0)
    for _ in range(3):
        solver.step(state, 1.0e-3)
    fill_velocity_halo(state.vel, grid.faces)
    assert max_div_ratio(grid, state.vel) < 1e-12


def test_convection_conserves_kinetic_energy():
    """sum over faces of u_c conv_c dV vanishes for a divergence-free periodic field."""
    grid = StaggeredGrid((16, 12, 10), (1.0, 0.8, 0.6), PERIODIC_BOX)
    state = random_state(grid, seed=3)
    FluidSolver(grid, 1.0).project(state.vel, 1.0)
    fill_velocity_halo(state.vel, grid.faces)
    out = np.zeros_like(state.vel)
    momentum_rhs(state.vel, 0.0, 1.0 / np.asarray(grid.spacing), grid.ranges(), out)
    inner = (slice(1, -1),) * 3
    terms = np.stack([state.vel[c][inner] * out[c][inner] for c in range(3)])
    dke_dt = terms.sum()
    scale = np.abs(terms).sum()
    assert scale > 1.0
    assert abs(dke_dt) / scale < 1e-14


def taylor_green_error(n: int, scheme: str) -> float:
    """Max error of the 2-D Taylor-Green vortex at t_end on an n x n x 4 periodic grid."""
    L, nu, t_end = 2 * math.pi, 0.05, 1.0
    grid = StaggeredGrid((n, n, 4), (L, L, L * 4 / n), PERIODIC_BOX)
    xf, xc = grid.faces_at(0), grid.centres(0)
    yf, yc = grid.faces_at(1), grid.centres(1)
    state = FlowState.zeros(grid)
    state.vel[0] = (np.sin(xf)[:, None] * np.cos(yc)[None, :])[:, :, None]
    state.vel[1] = (-np.cos(xc)[:, None] * np.sin(yf)[None, :])[:, :, None]
    solver = FluidSolver(grid, nu, scheme=scheme)
    steps = n * 2  # dt proportional to dx: CFL about 0.16
    dt = t_end / steps
    for _ in range(steps):
        solver.step(state, dt)
    decay = math.exp(-2 * nu * t_end)
    exact_u = (np.sin(xf)[:, None] * np.cos(yc)[None, :])[1:-1, 1:-1, None] * decay
    return float(np.abs(state.vel[0][1:-1, 1:-1, 1:-1] - exact_u).max())


@pytest.mark.parametrize("scheme", sorted(TIME_SCHEMES))
def test_taylor_green_second_order(scheme):
    errors = [taylor_green_error(n, scheme) for n in (16, 32, 64)]
    ratios = [errors[i] / errors[i + 1] for i in range(2)]
    assert errors[-1] < 2e-3
    assert min(ratios) >= 3.6, (errors, ratios)


def poiseuille_error(ny: int, faces, scheme: str) -> float:
    """Max error of the steady laminar channel profile against the exact parabola."""
    L, nu, f = 1.0, 1.0, 1.0
    grid = StaggeredGrid((4, ny, 4), (L, L, L), faces)
    yc = grid.centres(1)
    closed = faces[3] == NO_SLIP
    exact = f * yc * (L - yc) / (2 * nu) if closed else f * yc * (2 * L - yc) / (2 * nu)
    state = FlowState.zeros(grid)
    state.vel[0] = exact[None, :, None]  # the O(dy^2) gap to the discrete steady state decays
    solver = FluidSolver(grid, nu, body_force=(f, 0.0, 0.0), scheme=scheme)
    # explicit diffusion: AB2 is stable to 0.5 of the Euler limit, RK3 to 1.25
    dt = solver.stable_dt(state.vel, cfl=0.5, viscous_limit=0.4 if scheme == "ab2" else 1.0)
    # slowest decay rate pi^2 nu / (4 L^2) open, pi^2 nu / L^2 closed: the gap falls 1e-3
    t_end = (0.75 if closed else 3.0) * L * L / nu
    for _ in range(int(t_end / dt) + 1):
        solver.step(state, dt)
    return float(np.abs(state.vel[0][1:-1, 1:-1, 1:-1] - exact[None, 1:-1, None]).max())


@pytest.mark.parametrize(
    ("faces", "scheme"), [(OPEN_CHANNEL, "ab2"), (CLOSED_CHANNEL, "ab2"), (CLOSED_CHANNEL, "rk3")]
)
def test_laminar_channel_second_order(faces, scheme):
    errors = [poiseuille_error(ny, faces, scheme) for ny in (8, 16, 32)]
    ratios = [errors[i] / errors[i + 1] for i in range(2)]
    assert min(ratios) >= 3.6, (errors, ratios)


def test_constant_flow_rate_holds_the_bulk_velocity():
    grid = StaggeredGrid((4, 16, 4), (1.0, 1.0, 1.0), CLOSED_CHANNEL)
    state = FlowState.zeros(grid)
    solver = FluidSolver(grid, 1.0, bulk_velocity=0.5)
    dt = solver.stable_dt(state.vel, 0.5, 0.4)
    for _ in range(int(2.0 / dt)):
        solver.step(state, dt)
    assert bulk_velocity(grid, state.vel) == pytest.approx(0.5, rel=1e-12)
    # steady Poiseuille: dp/dx = 12 nu U_b / L^2 (to second order in dy)
    assert state.pressure_gradient == pytest.approx(12 * 0.5, rel=0.01)
