"""The incompressible Navier-Stokes solver on the MAC grid: right-hand side, projection, step.

Notes
-----
Solves :math:`\\partial_t u + \\nabla\\cdot(uu) = -\\nabla p + \\nabla\\cdot(\\nu_e(\\nabla u +
\\nabla u^T)) + f`, :math:`\\nabla\\cdot u = 0` with second-order finite volumes (Harlow &
Welch 1965; kinetic-energy conserving, Morinishi et al. 1998), explicit diffusion, and a
direct pressure solver; :math:`\\nu_e = \\nu` in DNS, :math:`\\nu + \\nu_t` in LES.
"""

from __future__ import annotations

import copy
from typing import TYPE_CHECKING

import numpy as np

from saltation_cli.domain import Domain
from saltation_cli.fluid.poisson import PoissonSolver
from saltation_cli.fluid.timesteppers import TIME_SCHEMES
from saltation_cli.grid import StaggeredGrid
from saltation_cli.halo import Halo
from saltation_cli.kernels.halo import NEUMANN_SIGNS, WALL_ZERO_SIGNS
from saltation_cli.kernels.operators import (
    centre_cfl_rate,
    combine_pressure,
    divergence_f2c,
    momentum_rhs,
    momentum_rhs_les,
    subtract_gradient_c2f,
)
from saltation_cli.state import FlowState

if TYPE_CHECKING:
    from saltation_cli.fluid.interfaces import ImmersedForcing, PressureSolver


class FluidSolver:
    """Advance a :class:`FlowState` on a :class:`StaggeredGrid`.

    The fields live on a :class:`~saltation_cli.domain.Domain` (``solver.domain``): the
    block of the grid this process holds with its ghost layers, filled by one
    :class:`~saltation_cli.halo.Halo`; the kernels read the ghosts and never wrap a
    periodic index.

    Parameters
    ----------
    grid : the grid and its boundary conditions, or a Domain of it (a bare grid is the
        one-process domain with one ghost layer).
    nu : kinematic viscosity [m^2/s].
    body_force : constant body force per unit mass (fx, fy, fz) [m/s^2].
    bulk_velocity : if given, the streamwise bulk velocity is held at this value [m/s] by a
        uniform correction after every step (constant flow rate); the equivalent pressure
        gradient is recorded in ``state.pressure_gradient``.
    closure : an LES closure from :data:`saltation_cli.fluid.les.CLOSURES`, or None (DNS).
    closure_constant : its model constant (None: the closure's default).
    scheme : a key of :data:`~saltation_cli.fluid.timesteppers.TIME_SCHEMES`; the solver
        builds the scheme, which owns the history (``solver.scheme``).
    workers : threads for the FFTs of the default pressure solver.
    pressure : the pressure solver (:class:`~saltation_cli.fluid.interfaces.PressureSolver`,
        on the interior cells); default the direct
        :class:`~saltation_cli.fluid.poisson.PoissonSolver` of ``grid``.
    immersed : the immersed boundaries
        (:class:`~saltation_cli.fluid.interfaces.ImmersedForcing`) or None; see
        :meth:`with_immersed` for a solver with other ones.
    halo : the halo of ``grid``'s domain; default :class:`~saltation_cli.halo.Halo` (one
        process). A distributed run passes its
        :class:`~saltation_cli.parallel.halo_mpi.DistributedHalo` and
        :class:`~saltation_cli.parallel.pressure_mpi.DistributedPoissonSolver` and a
        domain with the communicator: the CFL rate, the eddy viscosity's maximum and the
        bulk velocity are then reduced over the ranks.
    """

    def __init__(
        self,
        grid: StaggeredGrid,
        nu: float,
        *,
        body_force: tuple[float, float, float] = (0.0, 0.0, 0.0),
        bulk_velocity: float | None = None,
        closure=None,
        closure_constant: float | None = None,
        u_tau: float | None = None,
        scheme: str = "ab2",
        workers: int = 1,
        wall_method: str = "tridiagonal",
        pressure: PressureSolver | None = None,
        immersed: ImmersedForcing | None = None,
        halo: Halo | None = None,
    ) -> None:
        if scheme not in TIME_SCHEMES:
            raise ValueError(f"unknown time scheme {scheme!r}; known: {sorted(TIME_SCHEMES)}")
        domain = Domain.of(grid)
        grid = domain.grid
        if bulk_velocity is not None and not grid.periodic[0]:
            raise ValueError("a constant flow rate needs a periodic x axis")
        self.grid = grid
        self.domain = domain
        self.halo = Halo(domain) if halo is None else halo
        self.nu = float(nu)
        self.scheme = TIME_SCHEMES[scheme](domain)
        self.body_force = np.asarray(body_force, dtype=np.float64)
        self.bulk_velocity = bulk_velocity
        self.closure = closure
        self.closure_constant = closure_constant
        self.u_tau = u_tau
        self.inv_h = 1.0 / np.asarray(grid.spacing)
        self.ranges = domain.ranges()
        if pressure is None:
            pressure = PoissonSolver(
                domain.cells, grid.spacing, grid.periodic, wall_method=wall_method, workers=workers
            )
        self.pressure = pressure
        self.immersed = immersed
        self._phi = domain.new_field()  # divergence, then (in place) the potential
        self._nu_t = domain.new_field() if closure is not None else None
        self._periodic_axes = tuple(a for a in range(3) if grid.periodic[a])
        self.nu_t = self._nu_t
        faces = grid.faces
        self._y_walls = (faces[2] == 1, faces[3] == 1)  # no-slip y faces, for Van Driest

    def with_immersed(self, immersed: ImmersedForcing | None) -> FluidSolver:
        """This solver with other immersed boundaries: the same pressure solver, time
        scheme (and its history) and eddy-viscosity field, shared, not copied."""
        other = copy.copy(self)
        other.immersed = immersed
        return other

    @property
    def les_built(self) -> bool:
        """Whether the solver has an LES closure (and its eddy-viscosity field)."""
        return self._nu_t is not None

    @property
    def eddy_viscosity_field(self) -> np.ndarray | None:
        """The eddy-viscosity field of the LES closure (cell centres, ghosts included),
        also while the closure is switched off (:meth:`set_les`); None without one."""
        return self._nu_t

    def set_les(self, enabled: bool) -> None:
        """Switch the LES closure on or off (a solver built without one stays DNS)."""
        if enabled and self._nu_t is None:
            raise ValueError("this solver was built without an LES closure")
        self.nu_t = self._nu_t if enabled else None

    # -- pieces the time schemes call -------------------------------------------------
    def force(self, state: FlowState) -> np.ndarray:
        """The body force per unit mass on each component [m/s^2]."""
        return self.body_force

    def rhs(self, vel: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Fill ghosts and write the explicit right-hand side h(u) into ``out`` (returned)."""
        self.halo.fill_velocity(vel)
        if self.nu_t is None:
            momentum_rhs(vel, self.nu, self.inv_h, self.ranges, out)
        else:
            self.closure.eddy_viscosity(
                vel,
                self.grid.spacing,
                self.nu_t,
                u_tau=self.u_tau or 0.0,
                nu=self.nu,
                constant=self.closure_constant,
                walls=self._y_walls,
                ghosts=self.domain.ghosts,
            )
            self.halo.fill_scalar(self.nu_t, WALL_ZERO_SIGNS)
            momentum_rhs_les(vel, self.nu, self.nu_t, self.inv_h, self.ranges, out)
        return out

    def immersed_forcing(self, vel: np.ndarray, dt: float) -> None:
        """Let the immersed boundaries (if any) force the predictor ``vel`` over ``dt``.

        Called by the time schemes between the explicit update and the projection; the
        forcing object (``immersed``, e.g.
        :class:`saltation_cli.particles.coupling.ImmersedSpheres`) updates ``vel`` in place.
        """
        if self.immersed is not None:
            self.immersed.force(vel, dt)

    def project(self, vel: np.ndarray, scale: float) -> np.ndarray:
        r"""Make ``vel`` divergence-free: solve :math:`\nabla^2\phi = \nabla\cdot u / s`,
        :math:`u \leftarrow u - s \nabla\phi`; return :math:`\phi` (cell-centred, with
        the domain's ghosts).

        The ghosts of the periodic axes are filled first (the divergence of the first cell
        reads the image of the last face); the wall faces hold zero normal velocity. The
        pressure solver works on the interior view of ``phi``; the halo then gives
        ``phi`` its periodic images for the gradient.
        """
        if self._periodic_axes:
            self.halo.fill_velocity(vel, self._periodic_axes)
        phi = self._phi
        divergence_f2c(vel, self.inv_h, 1.0 / scale, self.domain.ghosts, phi)
        inner = self.domain.interior_of(phi)
        self.pressure.solve(inner, out=inner)
        self.halo.fill_scalar(phi, NEUMANN_SIGNS)
        subtract_gradient_c2f(vel, phi, scale, self.inv_h, self.ranges)
        return phi

    def set_pressure(self, state: FlowState, phi: np.ndarray, a: float, b: float) -> None:
        """p <- (phi - b p) / a in the interior (``phi`` as :meth:`project` returns it)."""
        combine_pressure(state.p, phi, a, b, self.domain.ghosts)

    # -- the step ----------------------------------------------------------------------
    def step(self, state: FlowState, dt: float) -> None:
        """Advance ``state`` by ``dt`` [s] with the configured scheme."""
        self.scheme.step(self, state, dt)
        if self.bulk_velocity is not None:
            du = self.bulk_velocity - bulk_velocity(self.domain, state.vel)
            r = self.ranges[0]
            state.vel[0, r[0, 0] : r[0, 1], r[1, 0] : r[1, 1], r[2, 0] : r[2, 1]] += du
            state.pressure_gradient = du / dt
        state.clock.time += dt
        state.clock.step += 1
        state.clock.dt_prev = dt
        # ghosts consistent with the new unknowns, so that whatever reads them next (the
        # CFL rate of the next dt, diagnostics, statistics) sees the same field whether or
        # not an output filled them
        self.halo.fill_velocity(state.vel)

    def stable_dt(
        self, vel: np.ndarray, cfl: float, viscous_limit: float, rate: float | None = None
    ) -> float:
        """The largest dt with CFL number ``cfl`` and within ``viscous_limit`` of the
        explicit diffusion limit :math:`1 / (2 \\nu_e \\sum_a 1/h_a^2)`; ``rate``: this
        field's :meth:`cfl_rate` when the caller has it (it is not computed again)."""
        if rate is None:
            rate = self.cfl_rate(vel)
        nu_t = float(self.nu_t.max()) if self.nu_t is not None else 0.0
        nu_max = self.nu + self.domain.max_over_ranks(nu_t)
        dt_visc = viscous_limit / (2.0 * nu_max * float((self.inv_h**2).sum()))
        return dt_visc if rate == 0.0 else min(cfl / rate, dt_visc)

    def cfl_rate(self, vel: np.ndarray) -> float:
        """max(|u|/dx + |v|/dy + |w|/dz) over the cell centres [1/s] (of every rank)."""
        return float(
            self.domain.max_over_ranks(centre_cfl_rate(vel, self.inv_h, self.domain.ghosts))
        )

    def cfl(self, vel: np.ndarray, dt: float) -> float:
        """The convective CFL number dt max(|u|/dx + |v|/dy + |w|/dz)."""
        return self.cfl_rate(vel) * dt


def bulk_velocity(grid: StaggeredGrid | Domain, vel: np.ndarray) -> float:
    """Volume-averaged streamwise velocity over the box [m/s] (``grid`` a grid, or the
    domain whose fields ``vel`` is of: a rank's block, summed over the ranks)."""
    r = grid.unknown_ranges(0)
    block = vel[0, r[0, 0] : r[0, 1], r[1, 0] : r[1, 1], r[2, 0] : r[2, 1]]
    if isinstance(grid, Domain):
        return grid.sum_over_ranks(float(block.sum())) / grid.grid.n_cells
    return float(block.sum()) / grid.n_cells
