"""The model: grid + flow state + solver (+ spheres and their coupling), built from a
resolved case (``from_case``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from saltation_cli.bed.build import build_bed
from saltation_cli.config.particles import InlineSource
from saltation_cli.config.resolve import ResolvedCase
from saltation_cli.config.scales import velocity_scale
from saltation_cli.domain import Domain
from saltation_cli.fluid import initial
from saltation_cli.fluid.les import CLOSURES, get_closure
from saltation_cli.fluid.navier_stokes import FluidSolver
from saltation_cli.grid import StaggeredGrid
from saltation_cli.kernels.delta import KERNELS
from saltation_cli.particles.coupling import ImmersedSpheres
from saltation_cli.particles.dem import DEM
from saltation_cli.particles.ibm import ghost_layers
from saltation_cli.particles.material import ContactMaterial
from saltation_cli.state import FlowState, ParticleState


def ghost_width(rc: ResolvedCase) -> int:
    """The ghost layers of a run's fields: one for the flow solver's kernels; with spheres
    what the immersed boundaries' delta kernel reaches (two for roma3, three for peskin4:
    :func:`~saltation_cli.domain.ghosts_for_kernel`)."""
    if rc.case.particles is None:
        return 1
    return ghost_layers(KERNELS[str(rc.case.ibm.kernel)])


@dataclass
class FluidModel:
    """What a single-phase run advances: grid, solver and state (on ``solver.domain``)."""

    grid: StaggeredGrid
    solver: FluidSolver
    state: FlowState

    @property
    def decomposition(self):
        """The process grid of a distributed run (None on one process)."""
        return getattr(self.solver.halo, "decomposition", None)

    def step(self, dt: float) -> None:
        """Advance by ``dt`` [s]."""
        self.solver.step(self.state, dt)

    def stable_dt(self, cfl: float, viscous_limit: float, rate: float | None = None) -> float:
        """The adaptive step: CFL number ``cfl`` and the viscous limit (see FluidSolver;
        ``rate`` the velocity's CFL rate if known)."""
        return self.solver.stable_dt(self.state.vel, cfl, viscous_limit, rate)

    @classmethod
    def from_case(
        cls,
        rc: ResolvedCase,
        *,
        cells: tuple[int, int, int] | None = None,
        les: bool = False,
        workers: int = 1,
        comm=None,
    ) -> FluidModel:
        """Grid, solver and initial state of ``rc`` on ``cells`` (the DNS grid by default).

        ``comm``: the communicator of a distributed run; the model is then this rank's
        block of the case's ``[run] decomposition`` (automatic when unset) with the
        distributed halo and pressure solver
        (:mod:`saltation_cli.parallel.rank_block`)."""
        case = rc.case
        names = case.domain.boundaries.names()
        grid = StaggeredGrid.from_names(cells or rc.dns_cells, case.domain.lengths, names)
        closure = None
        if les and case.les.closure != "none":
            closure = (
                get_closure("smagorinsky", a_plus=case.les.van_driest_a_plus)
                if case.les.closure == "smagorinsky"
                else CLOSURES[str(case.les.closure)]
            )
        domain, parts = Domain(grid, ghosts=ghost_width(rc)), {}
        if comm is not None:
            from saltation_cli.parallel.decomposition import decomposition_for
            from saltation_cli.parallel.rank_block import rank_domain, solver_parts

            ghosts = ghost_width(rc)
            d = decomposition_for(grid.cells, comm.Get_size(), case.run.decomposition, ghosts)
            domain = rank_domain(grid, d, comm, ghosts)
            parts = solver_parts(domain, d, workers=workers)
        solver = FluidSolver(
            domain,
            case.fluid.kinematic_viscosity,
            body_force=case.forcing.body_force or (0.0, 0.0, 0.0),
            bulk_velocity=case.forcing.bulk_velocity,
            closure=closure,
            closure_constant=case.les.constant,
            u_tau=rc.scales.u_tau,
            scheme=str(case.numerics.scheme),
            workers=workers,
            **parts,
        )
        state = FlowState.zeros(solver.domain)
        state.vel[...] = initial_velocity(rc, solver)
        return cls(grid, solver, state)


def initial_velocity(rc: ResolvedCase, solver: FluidSolver) -> np.ndarray:
    """The velocity the case starts from (``[initial]``)."""
    case = rc.case
    grid = solver.grid
    init = case.initial
    kind = init.kind
    channel = initial.channel_kind(grid) is not None and grid.periodic[0]
    driven = case.forcing.driven
    if kind == "auto":
        kind = "channel" if (channel and driven) else "rest"
    if kind == "rest":
        return solver.domain.new_velocity()
    if kind == "file":
        path = rc.base_dir / init.path
        vel = solver.domain.adopt(initial.read_velocity_file(path, grid))
        solver.halo.fill_velocity(vel)
        return vel
    if not channel:
        raise ValueError(f"initial kind '{kind}' needs a channel (periodic x, no-slip y = 0)")
    nu = case.fluid.kinematic_viscosity
    if case.forcing.bulk_velocity is not None:
        laminar = case.forcing.bulk_velocity
    else:
        laminar = initial.laminar_bulk(grid, nu, (case.forcing.body_force or (0, 0, 0))[0])
    if kind == "laminar":
        bulk = laminar
        amplitude = init.perturbation or 0.0
    else:  # channel
        turbulent = (
            initial.turbulent_bulk(rc.scales.u_tau, rc.scales.h, nu) if rc.scales.u_tau else 0.0
        )
        bulk = init.bulk_velocity or (min(laminar, turbulent) if turbulent > 0 else laminar)
        amplitude = 0.1 if init.perturbation is None else init.perturbation
    rng = np.random.default_rng(case.run.seed)
    return initial.perturbed_channel(solver, bulk, amplitude, rng)


@dataclass
class ParticleFluidModel(FluidModel):
    """A particle-laden run: the fluid model plus resolved spheres coupled by the IBM.

    ``free_fixed`` is the case's fixed mask (the ``[particles.mobility]`` rule); while the
    bed is held (``held``: the phases before ``release``) every sphere is fixed and
    ``particles.fixed`` is all True; :meth:`release` frees the mobile ones.
    """

    particles: ParticleState
    coupling: ImmersedSpheres
    last_substeps: int = 0
    free_fixed: np.ndarray | None = None
    held: bool = False
    rc: ResolvedCase | None = None

    def step(self, dt: float) -> None:
        """The fluid step with the immersed-boundary forcing, then the particles' step."""
        self.solver.step(self.state, dt)
        self.last_substeps = self.coupling.after_fluid_step(self.state.vel, dt)

    def stable_dt(self, cfl: float, viscous_limit: float, rate: float | None = None) -> float:
        """As the fluid's, with the surface speeds of the spheres in the CFL number too
        (a sphere launched into fluid at rest must not cross a cell in one step)."""
        dt = self.solver.stable_dt(self.state.vel, cfl, viscous_limit, rate)
        p = self.particles
        if len(p):
            surface = np.abs(p.velocity) + (np.linalg.norm(p.omega, axis=1) * p.radius)[:, None]
            rate = float((surface / np.asarray(self.grid.spacing)).sum(axis=1).max())
            if rate > 0.0:
                dt = min(dt, cfl / rate)
        return dt

    def release(self, layout: np.ndarray | None = None) -> None:
        """Free the mobile spheres (``free_fixed``): a DEM and the coupling anew.

        ``layout``: the sphere positions the coupling's markers were laid out (sorted) at,
        when continuing from a checkpoint (the default: the current positions).
        """
        self.particles.fixed[...] = self.free_fixed
        self.held = False
        self.coupling = couple(
            self.rc, self.solver.domain, self.state, self.particles, layout, halo=self.solver.halo
        )
        self.solver = self.solver.with_immersed(self.coupling)

    @classmethod
    def from_case(
        cls,
        rc: ResolvedCase,
        *,
        cells: tuple[int, int, int] | None = None,
        les: bool = False,
        workers: int = 1,
        particles: ParticleState | None = None,
        hold: bool = False,
        layout: np.ndarray | None = None,
        comm=None,
    ) -> ParticleFluidModel:
        """Fluid model, spheres (:func:`~saltation_cli.bed.build.build_bed`), DEM, coupling.

        ``particles``: the spheres to use (a bed built before, or a checkpoint's) instead
        of building the case's bed; their ``fixed`` is the case's mask. ``hold``: keep
        every sphere fixed until :meth:`release`. ``layout``: see :meth:`release`.
        ``comm``: the ranks of a distributed run: the flow is this rank's block
        (:meth:`FluidModel.from_case`) and the spheres are shared by position
        (:mod:`saltation_cli.parallel.ibm_mpi`); ``particles`` is then the whole set, alike
        on every rank, brought up to date after every step.
        """
        fluid = FluidModel.from_case(rc, cells=cells, les=les, workers=workers, comm=comm)
        if particles is None:
            spheres, fixed = build_bed(rc)
            particles = particle_state(rc, spheres.position, spheres.diameter, fixed)
        free_fixed = particles.fixed.copy()
        if hold:
            particles.fixed[...] = True
        coupling = couple(
            rc, fluid.solver.domain, fluid.state, particles, layout, halo=fluid.solver.halo
        )
        return cls(
            fluid.grid,
            fluid.solver.with_immersed(coupling),
            fluid.state,
            particles,
            coupling,
            free_fixed=free_fixed,
            held=hold,
            rc=rc,
        )


def couple(
    rc: ResolvedCase,
    grid: Domain,
    state: FlowState,
    particles: ParticleState,
    layout=None,
    *,
    halo=None,
):
    """The DEM (for mobile spheres) and the IBM coupling of ``particles`` to the flow on
    ``grid``, started on ``state``'s velocity (a solver takes it as its immersed forcing:
    :meth:`~saltation_cli.fluid.navier_stokes.FluidSolver.with_immersed`).

    The markers are laid out at ``layout`` (positions; default: the particles' own) and
    then moved to the particles' positions: a coupling rebuilt from a checkpoint keeps the
    marker order of the one it continues. On a rank's block of a distributed run
    (``grid.comm``, ``halo`` its distributed halo) the coupling of the ranks
    (:func:`couple_on_ranks`).
    """
    if grid.comm is not None:
        return couple_on_ranks(rc, grid, halo, state, particles)
    dem = case_dem(rc, grid, particles)
    current = None
    if layout is not None:
        current = particles.position.copy()
        particles.position[...] = layout
    coupling = ImmersedSpheres(grid, particles, dem, **coupling_options(rc))
    if current is not None:
        particles.position[...] = current
        coupling.layout = layout.copy()
        coupling.refresh()
    coupling.start(state.vel)
    return coupling


def case_dem(rc: ResolvedCase, grid: Domain, particles: ParticleState) -> DEM | None:
    """The case's DEM for ``particles`` (None when every sphere is fixed)."""
    if particles.fixed.all():
        return None
    case = rc.case
    u_ref, _ = velocity_scale(case, rc.scales)
    return DEM(
        tuple(case.domain.lengths),
        grid.faces,
        ContactMaterial.from_config(case.particles.material),
        impact_speed=max(2.0 * (u_ref or 0.0), 1.0e-3),
        steps_per_contact=case.numerics.dem_steps_per_contact,
        fluid_viscosity=case.fluid.density * case.fluid.kinematic_viscosity,
    )


def coupling_options(rc: ResolvedCase) -> dict:
    """The case's keywords of a coupling (fluid density, gravity, the ``[ibm]`` table)."""
    case = rc.case
    ibm = case.ibm
    tolerance = None
    if ibm.slip_tolerance is not None:
        tolerance = ibm.slip_tolerance * (ibm.velocity_scale or rc.scales.u_tau)
    return {
        "rho_f": case.fluid.density,
        "gravity": case.gravity.acceleration,
        "kernel": str(ibm.kernel),
        "sweeps": ibm.forcing_sweeps,
        "slip_tolerance": tolerance,
        "retraction": ibm.retraction,
        "markers_per_sphere": ibm.markers_per_sphere,
        "skip_buried": ibm.skip_buried_markers,
    }


def couple_on_ranks(rc: ResolvedCase, grid: Domain, halo, state: FlowState, particles):
    """The coupling on the ranks of a distributed run: each rank's spheres (by centre)
    with the DEM of the ranks; ``particles`` (the whole set, alike on every rank) is its
    view. The contact loads of the fresh state are taken on the whole set first, as one
    process takes them. Collective."""
    from saltation_cli.parallel.dem_mpi import DistributedDEM
    from saltation_cli.parallel.ibm_mpi import DistributedImmersedSpheres
    from saltation_cli.parallel.particle_exchange import ParticleExchange

    comm = grid.comm
    exchange = ParticleExchange(halo.decomposition, grid.lengths, grid.periodic, comm)
    dem = case_dem(rc, grid, particles)
    if dem is not None:
        dem.initialize(particles)
    coupling = DistributedImmersedSpheres(
        grid,
        halo,
        exchange.share(particles),
        exchange,
        None if dem is None else DistributedDEM(dem, exchange),
        view=particles,
        **coupling_options(rc),
    )
    coupling.start(state.vel)
    return coupling


def particle_state(rc: ResolvedCase, position, diameter, fixed) -> ParticleState:
    """The spheres of the case at their initial velocities (inline spheres may give them)."""
    case = rc.case
    velocity = omega = None
    source = case.particles.source
    if isinstance(source, InlineSource):
        velocity = [s.velocity for s in source.spheres]
        omega = [s.angular_velocity for s in source.spheres]
    return ParticleState.from_arrays(
        position, diameter, case.particles.material.density, fixed, velocity, omega
    )
