"""Flow diagnostics: divergence, CFL, kinetic energy, bulk velocity, wall shear stress."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from saltation_cli.domain import Domain
from saltation_cli.fluid.navier_stokes import FluidSolver, bulk_velocity
from saltation_cli.grid import NO_SLIP, StaggeredGrid
from saltation_cli.kernels.operators import divergence_f2c, max_abs_components


@dataclass
class Diagnostics:
    """One row of the diagnostics time series (SI units)."""

    step: int
    time: float
    dt: float
    cfl: float
    max_divergence: float  # max |div u| dx / max |u|
    kinetic_energy: float  # (1/2) mean of |u|^2 over the box [m^2/s^2]
    bulk_velocity: float
    wall_shear_low: float  # nu dU/dy on y = 0, plane-averaged [m^2/s^2]
    wall_shear_high: float
    pressure_gradient: float

    def as_dict(self) -> dict:
        return asdict(self)


def kinetic_energy(grid: StaggeredGrid | Domain, vel: np.ndarray) -> float:
    """(1/2) volume mean of |u|^2, each component summed over its own unknown faces
    (``grid`` a grid, or the domain whose fields ``vel`` is of: a rank's block gives the
    mean over the whole grid)."""
    total = 0.0
    for c in range(3):
        r = grid.unknown_range
        (a0, a1), (b0, b1), (c0, c1) = (r(c, 0), r(c, 1), r(c, 2))
        block = vel[c, a0:a1, b0:b1, c0:c1]
        total += float(np.einsum("ijk,ijk->", block, block))
    if isinstance(grid, Domain) and grid.comm is not None:
        return 0.5 * grid.sum_over_ranks(total) / grid.grid.n_cells
    return 0.5 * total / grid.n_cells


def relative_divergence(solver: FluidSolver, vel: np.ndarray, work: np.ndarray) -> float:
    """max |div u| * dx / max |u| (0 for a fluid at rest); ``vel``'s ghosts filled,
    ``work`` a cell-centred scratch field of the solver's domain."""
    dom = solver.domain
    divergence_f2c(vel, solver.inv_h, 1.0, dom.ghosts, work)
    div = dom.max_over_ranks(float(np.abs(dom.interior_of(work)).max()))
    umax = dom.max_over_ranks(float(max_abs_components(vel, solver.ranges).max()))
    return 0.0 if umax == 0.0 else div * min(solver.grid.spacing) / umax


def wall_shear(grid: StaggeredGrid | Domain, vel: np.ndarray, nu: float) -> tuple[float, float]:
    """Plane-averaged nu dU/dy at the no-slip y walls (0 where the face is not no-slip);
    ``grid`` a grid, or the domain whose fields ``vel`` is of.

    With the mirrored ghost, dU/dy at the wall is (u_1 - u_ghost) / dy = 2 u_1 / dy.
    A rank's block averages over the whole wall (its plane sums added over the ranks).
    """
    dy = grid.spacing[1]
    g = grid.ghosts
    ny = grid.cells[1]
    inner_x = slice(g, grid.cells[0] + g)
    inner_z = slice(g, grid.cells[2] + g)
    distributed = isinstance(grid, Domain) and grid.comm is not None

    def plane_mean(plane: np.ndarray) -> float:
        if not distributed:
            return float(plane.mean())
        nx, _, nz = grid.grid.cells
        return grid.sum_over_ranks(float(plane.sum())) / (nx * nz)

    low = high = 0.0
    if grid.faces[2] == NO_SLIP:
        low = nu * 2.0 * plane_mean(vel[0, inner_x, g, inner_z]) / dy
    if grid.faces[3] == NO_SLIP:
        high = nu * 2.0 * plane_mean(vel[0, inner_x, ny + g - 1, inner_z]) / dy
    return low, high


def diagnose(solver: FluidSolver, state, dt: float, work: np.ndarray) -> Diagnostics:
    """All diagnostics of the current state; ``work`` is a cell-centred scratch field
    of the solver's domain (``solver.domain.new_field()``)."""
    grid = solver.domain
    solver.halo.fill_velocity(state.vel)
    low, high = wall_shear(grid, state.vel, solver.nu)
    return Diagnostics(
        step=state.clock.step,
        time=state.clock.time,
        dt=dt,
        cfl=solver.cfl(state.vel, dt),
        max_divergence=relative_divergence(solver, state.vel, work),
        kinetic_energy=kinetic_energy(grid, state.vel),
        bulk_velocity=bulk_velocity(grid, state.vel),
        wall_shear_low=low,
        wall_shear_high=high,
        pressure_gradient=state.pressure_gradient,
    )
