"""Four-way coupling (particles/coupling.py): momentum conservation of a free sphere in a
periodic box, and the force balance of a fixed bed in steady laminar flow."""

from __future__ import annotations

import math

import numpy as np
import pytest

from saltation_cli.config.particles import Material
from saltation_cli.domain import Domain
from saltation_cli.fluid.navier_stokes import FluidSolver, bulk_velocity
from saltation_cli.fluid.timesteppers import TIME_SCHEMES
from saltation_cli.grid import FREE_SLIP, NO_SLIP, PERIODIC, StaggeredGrid
from saltation_cli.kernels.coupling import inner_integrals_ref
from saltation_cli.particles.coupling import ImmersedSpheres, inner_fluid_integrals
from saltation_cli.particles.dem import DEM
from saltation_cli.state import FlowState, ParticleState

RHO_F = 1000.0
G = 2  # ghost layers of the coupled domains (the 3-point kernel's)


def total_momentum(grid, state, particles, coupling):
    """rho_f sum u dV - rho_f J + sum m u_p: the coupling's conserved momentum [kg m/s]."""
    dv = float(np.prod(grid.spacing))
    fluid = RHO_F * dv * grid.interior_of(state.vel).sum(axis=(1, 2, 3))
    inner = coupling.inner_momentum.sum(axis=0)
    mob = ~particles.fixed
    solid = (particles.mass[mob, None] * particles.velocity[mob]).sum(axis=0)
    return fluid - inner + solid


@pytest.mark.parametrize("scheme", sorted(TIME_SCHEMES))
def test_free_sphere_conserves_total_momentum(scheme):
    n, length = 20, 1.0e-2
    grid = Domain(StaggeredGrid((n, n, n), (length,) * 3, (PERIODIC,) * 6), ghosts=G)
    nu = 1.0e-5
    solver = FluidSolver(grid, nu, scheme=scheme)
    state = FlowState.zeros(grid)
    rng = np.random.default_rng(3)
    state.vel[...] = 0.02 * rng.standard_normal(state.vel.shape)
    state.vel[0] += 0.05  # a mean flow, so the total is not near zero
    solver.project(state.vel, 1.0)
    diameter = 6.0 * length / n
    particles = ParticleState.from_arrays(
        [[0.43 * length, 0.51 * length, 0.58 * length]],
        diameter,
        2500.0,
        velocity=[[0.03, -0.02, 0.01]],
        omega=[[5.0, -3.0, 2.0]],
    )
    mat = Material(density=2500.0, diameter=diameter)
    dem = DEM(grid.lengths, grid.faces, mat, impact_speed=0.1)
    coupling = ImmersedSpheres(grid, particles, dem, rho_f=RHO_F)
    solver = solver.with_immersed(coupling)
    coupling.start(state.vel)
    q0 = total_momentum(grid, state, particles, coupling)
    dt = 0.2 * grid.spacing[0] / 0.12
    for _ in range(25):
        solver.step(state, dt)
        coupling.after_fluid_step(state.vel, dt)
    q1 = total_momentum(grid, state, particles, coupling)
    # the sphere exchanged momentum with the fluid (the test is not trivially true) ...
    assert np.abs(particles.velocity[0] - [0.03, -0.02, 0.01]).max() > 1e-3
    # ... and the total stayed put to round-off
    assert np.abs(q1 - q0).max() / np.linalg.norm(q0) < 1e-10


@pytest.mark.parametrize("periodic", [(True, True, True), (True, False, False)])
def test_inner_integrals_match_the_reference_twin_and_the_sphere_volume(periodic):
    n = 16
    grid = StaggeredGrid((n, n, n), (1.0, 1.0, 1.0), (PERIODIC,) * 6)
    vel = grid.new_velocity()
    rng = np.random.default_rng(0)
    vel[...] = rng.standard_normal(vel.shape)
    # one across two seams (on wall axes: cut by the box faces), one inside
    centres = np.array([[0.05, 0.5, 0.93], [0.5, 0.47, 0.5]])
    radii = np.array([0.25, 0.3])
    h = np.asarray(grid.spacing)
    spheres = np.array([0, 1], dtype=np.int64)
    lin, ang = inner_fluid_integrals(vel, 1, spheres, centres, radii, h, grid.lengths, periodic)
    lin_ref, ang_ref = inner_integrals_ref(vel, spheres, centres, radii, h, list(periodic))
    np.testing.assert_allclose(lin, lin_ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(ang, ang_ref, rtol=1e-12, atol=1e-12)


def test_inner_volume_converges_at_second_order():
    """A uniform field integrates to the sphere volume; the corner level set errs by O(dx^2)
    (measured -2.13 %, -0.51 %, -0.13 % at D/dx = 8, 16, 32)."""
    errors = []
    for n in (16, 32, 64):
        vel = np.ones((3, n + 2, n + 2, n + 2))
        lin, _ = inner_fluid_integrals(
            vel, 1, [0], np.array([[0.513, 0.47, 0.55]]), np.array([0.25]), np.full(3, 1.0 / n),
            (1.0, 1.0, 1.0), (True, True, True),
        )  # fmt: skip
        errors.append(abs(lin[0] / (4.0 / 3.0 * math.pi * 0.25**3) - 1.0).max())
    assert errors[1] < 0.006  # D/dx = 16
    order = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(order > 1.9)


@pytest.mark.parametrize("scheme", sorted(TIME_SCHEMES))
def test_fixed_bed_force_balance_in_steady_laminar_flow(scheme):
    """Body force on the box = drag on the spheres + shear on the bed wall (steady state)."""
    cells, lengths = (18, 12, 18), (1.5e-3, 1.0e-3, 1.5e-3)
    grid = Domain(
        StaggeredGrid(cells, lengths, (PERIODIC, PERIODIC, NO_SLIP, FREE_SLIP, PERIODIC, PERIODIC)),
        ghosts=G,
    )
    nu, f = 1.0e-4, 0.5
    solver = FluidSolver(grid, nu, body_force=(f, 0.0, 0.0), scheme=scheme)
    state = FlowState.zeros(grid)
    d = 0.5e-3  # 6 cells
    centres = [[0.4e-3, 0.25e-3, 0.5e-3], [0.9e-3, 0.25e-3, 0.5e-3], [1.2e-3, 0.3e-3, 1.2e-3]]
    particles = ParticleState.from_arrays(centres, d, 2650.0, fixed=[True] * 3)
    # start from the sphere-free half-Poiseuille profile: only the spheres' effect relaxes
    y = grid.centres(1)[grid.interior[1]]
    grid.interior_of(state.vel)[0] = (f * y * (2 * lengths[1] - y) / (2 * nu))[None, :, None]
    coupling = ImmersedSpheres(grid, particles, None, rho_f=RHO_F, retraction=0.3)
    solver = solver.with_immersed(coupling)
    coupling.start(state.vel)
    # 0.8 of AB2's explicit diffusion limit; RK3's (Wray) reaches 2.5 times as far on the
    # negative real axis: twice the step, half the steps, the same test for steadiness
    # over the same time span
    factor = 2 if scheme == "rk3" else 1
    dt = factor * 0.4 / (2 * nu * 3 / grid.spacing[0] ** 2)
    previous = 0.0
    for step in range(1, 20001):
        solver.step(state, dt)
        coupling.after_fluid_step(state.vel, dt)
        if step % (100 // factor) == 0:
            ub = bulk_velocity(grid, state.vel)
            if abs(ub - previous) < 1e-5 * abs(ub):
                break
            previous = ub
    assert step < 20000, "no steady state"
    dx, dy, dz = grid.spacing
    body = RHO_F * f * np.prod(lengths)
    drag = particles.hydro_force[:, 0].sum()
    u_first = state.vel[0, G:-G, G, G:-G]  # the u faces half a cell above the wall
    wall = RHO_F * nu * (2.0 * u_first / dy).sum() * dx * dz
    assert drag > 0.1 * body  # the spheres carry a real share of the load
    assert abs(body - drag - wall) / body < 0.01


def _one_fixed_two_mobile():
    """A periodic open channel with one fixed and two mobile spheres of D = 3 mm, and their
    DEM: (domain, positions, particles, dem)."""
    grid = Domain(
        StaggeredGrid(
            (24, 16, 20),
            (0.012, 0.008, 0.010),
            (PERIODIC, PERIODIC, NO_SLIP, FREE_SLIP, PERIODIC, PERIODIC),
        ),
        ghosts=G,
    )
    pos = np.array([[0.003, 0.0015, 0.004], [0.009, 0.0035, 0.0021], [0.0005, 0.005, 0.0095]])
    particles = ParticleState.from_arrays(
        pos, np.full(3, 0.003), 2650.0, np.array([True, False, False])
    )
    mat = Material(density=2650.0, diameter=0.003)
    dem = DEM((0.012, 0.008, 0.010), grid.faces, mat, impact_speed=0.1)
    return grid, pos, particles, dem


def test_marker_bookkeeping_keeps_the_stencils_of_moved_markers():
    """Markers stored per group (fixed first) in the forcing's cell order, which then
    visits each slab's markers in storage order; after the spheres move, positions,
    targets and stencils equal a fresh build; the forcing skips the last measurement."""
    from saltation_cli.particles.ibm import MarkerSet, MarkerStencils, _wrap, forcing_order

    grid, _, particles, dem = _one_fixed_two_mobile()
    co = ImmersedSpheres(grid, particles, dem, rho_f=RHO_F)
    ms, nf = co.markers, co.n_fixed_markers
    assert np.all(ms.owner[:nf] == 0) and np.all(ms.owner[nf:] > 0)
    for sl in (slice(0, nf), slice(nf, None)):
        order = forcing_order(co.grid, ms.positions[sl], co.kernel_id)
        np.testing.assert_array_equal(order, np.arange(len(order)))
    st = co._stencils
    for s in range(st.nslab):
        assert np.all(np.diff(st.order[st.start[s] : st.start[s + 1]]) > 0)
    rng = np.random.default_rng(2)
    particles.position[1:] += rng.uniform(-0.002, 0.002, (2, 3))
    particles.velocity[1:] = rng.standard_normal((2, 3))
    particles.omega[1:] = rng.standard_normal((2, 3))
    co.refresh()
    want = _wrap(particles.position[ms.owner] + ms.offsets, grid.lengths, grid.periodic)
    np.testing.assert_allclose(ms.positions, want, atol=1e-15)
    rigid = MarkerSet(want, ms.weights, ms.owner, ms.offsets).rigid_velocity(
        particles.velocity, particles.omega
    )
    np.testing.assert_allclose(co._target[nf:], rigid[nf:], atol=1e-13)
    fresh = MarkerStencils(grid, ms.positions, co.kernel_id)
    for name in ("idx", "wts", "cnt", "order", "start"):
        np.testing.assert_array_equal(getattr(co._stencils, name), getattr(fresh, name))
    vel = grid.new_velocity()
    vel[0] = 0.1
    co.force(vel, 1e-4)
    assert co.sweeps_done == co.sweeps and co.max_slip > 0.0


def test_mobile_markers_are_laid_out_anew_once_their_spheres_moved_a_diameter():
    """Below RELAYOUT_SHARE of the mobile spheres a diameter from their layout, the markers
    keep their order; past it they are laid out anew at the current positions, in the
    forcing's cell order: the same markers, targets, stencils and forcing, to the bit, as
    a coupling built there (a restart from the checkpoint's layout builds it so)."""
    import copy

    from saltation_cli.particles.coupling import RELAYOUT_SHARE

    grid, pos, particles, dem = _one_fixed_two_mobile()
    co = ImmersedSpheres(grid, particles, dem, rho_f=RHO_F)
    first = co.markers
    assert 0.5 > RELAYOUT_SHARE  # one of the two mobile spheres is enough
    particles.position[1, 0] += 0.4 * 0.003  # under a diameter: the order is kept
    co.refresh()
    assert co.markers is first and np.array_equal(co.layout, pos)
    assert co.displaced_share() == 0.0
    # 1.5 diameters along x, across the periodic seam (the nearest image is what counts)
    particles.position[2, 0] = (particles.position[2, 0] - 1.5 * 0.003) % 0.012
    particles.velocity[1:] = [[0.1, -0.2, 0.05], [0.3, 0.0, -0.1]]
    particles.omega[1:] = [[5.0, 1.0, -2.0], [0.0, 3.0, 1.0]]
    assert co.displaced_share() == 0.5
    co.refresh()
    assert co.markers is not first and np.array_equal(co.layout, particles.position)
    assert co.displaced_share() == 0.0
    ms, nf = co.markers, co.n_fixed_markers
    from saltation_cli.particles.ibm import forcing_order

    order = forcing_order(co.grid, ms.positions[nf:], co.kernel_id)
    np.testing.assert_array_equal(order, np.arange(len(order)))  # in cell order again
    fresh = ImmersedSpheres(
        grid, copy.deepcopy(particles), copy.deepcopy(dem), rho_f=RHO_F
    )  # fmt: skip
    for name in ("positions", "weights", "owner", "offsets"):
        np.testing.assert_array_equal(getattr(ms, name), getattr(fresh.markers, name))
    np.testing.assert_array_equal(co._target, fresh._target)
    for name in ("idx", "wts", "cnt", "order", "start"):
        np.testing.assert_array_equal(getattr(co._stencils, name), getattr(fresh._stencils, name))
    vel = grid.new_velocity()
    vel[0] = 0.1
    vel_fresh = vel.copy()
    co.force(vel, 1e-4)
    fresh.force(vel_fresh, 1e-4)
    np.testing.assert_array_equal(vel, vel_fresh)
