"""``mpiexec -n N saltate bench ibm``: the particle-laden step on N ranks.

The configuration of :mod:`saltation_cli.bench.ibm` (the subdomain of the paper's bed,
CP3d ``channelACM``'s), or with ``case`` a case's own DNS grid and bed (e.g.
``cases/paper.toml``: 960 x 160 x 640 cells, 6355 spheres), on the default process grid
(:func:`~saltation_cli.parallel.decomposition.process_grid`): each rank its block of the
flow with the distributed halo and pressure solver, its spheres
(:class:`~saltation_cli.parallel.ibm_mpi.DistributedImmersedSpheres`,
:class:`~saltation_cli.parallel.dem_mpi.DistributedDEM`). A step is timed between
barriers (the slowest rank's is the step's); the split into fluid, IBM forcing, loads
and inner fluid, DEM, and the time in messages (halo exchanges, transposes, sphere
exchanges; inside the other parts) is the largest over the ranks, and so is the peak
resident memory. On the subdomain the single-phase step on the same ranks is timed too.
"""

from __future__ import annotations

import resource
import time
from dataclasses import asdict, dataclass, field

import numpy as np


@dataclass
class DistributedIBMBenchResult:
    """Measured figures of one distributed laden-step benchmark (the slowest rank's)."""

    case: str
    cells: tuple[int, int, int]
    spheres: int
    mobile: int
    markers: int
    ranks: int
    process_grid: tuple[int, int]
    threads_per_rank: int
    steps: int
    seconds_per_step: float
    ns_per_cell_step_laden: float
    ns_per_cell_step_single_phase: float | None
    ratio: float | None
    split_seconds_per_step: dict = field(default_factory=dict)
    markers_per_rank: list = field(default_factory=list)
    spheres_per_rank: list = field(default_factory=list)
    peak_rss_bytes_per_rank: list = field(default_factory=list)
    setup_seconds: float = 0.0
    machine: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        return asdict(self)


def _configuration(case_path):
    """(label, resolved case, cells, lengths) of the bench."""
    from saltation_cli.config.resolve import load_case
    from saltation_cli.embedded import cases_dir

    if case_path is None:
        from saltation_cli.bench.ibm import CELLS, SUBDOMAIN

        return "paper-bed subdomain", load_case(cases_dir() / "paper.toml"), CELLS, SUBDOMAIN
    rc = load_case(case_path)
    cells = tuple(int(n) for n in rc.dns_cells)
    return str(case_path), rc, cells, tuple(float(x) for x in rc.case.domain.lengths)


def _bed(rc, case_path):
    """(centres, diameters, fixed) of the bench's spheres."""
    if case_path is None:
        from saltation_cli.bench.ibm import bed_subdomain

        return bed_subdomain()
    from saltation_cli.bed.build import build_bed

    spheres, fixed = build_bed(rc)
    return spheres.position, spheres.diameter, fixed


def run_distributed_ibm_bench(
    steps: int, threads: int, scheme: str = "ab2", case_path=None
) -> DistributedIBMBenchResult | None:
    """Time ``steps`` laden steps (after one warm-up step) on every rank of
    ``MPI.COMM_WORLD``; the result on rank 0, None on the others."""
    import numba
    from mpi4py import MPI

    from saltation_cli.fluid.navier_stokes import FluidSolver
    from saltation_cli.grid import StaggeredGrid
    from saltation_cli.kernels.delta import KERNELS
    from saltation_cli.parallel.decomposition import process_grid
    from saltation_cli.parallel.dem_mpi import DistributedDEM
    from saltation_cli.parallel.ibm_mpi import DistributedImmersedSpheres
    from saltation_cli.parallel.particle_exchange import ParticleExchange
    from saltation_cli.parallel.rank_block import rank_domain, solver_parts
    from saltation_cli.particles.dem import DEM
    from saltation_cli.particles.ibm import ghost_layers
    from saltation_cli.state import FlowState, ParticleState

    numba.set_num_threads(threads)
    comm = MPI.COMM_WORLD
    rank = comm.Get_rank()
    t_setup = time.perf_counter()
    label, rc, cells, lengths = _configuration(case_path)
    bed = _bed(rc, case_path) if rank == 0 else None  # a generated bed: built once, sent
    pos, dia, fixed = comm.bcast(bed)
    case = rc.case
    grid = StaggeredGrid.from_names(cells, lengths, case.domain.boundaries.names())
    g = ghost_layers(KERNELS[str(case.ibm.kernel)])
    d = process_grid(grid.cells, comm.Get_size())
    d.check(g)
    dom = rank_domain(grid, d, comm, g)
    parts = solver_parts(dom, d, workers=threads)
    nu = case.fluid.kinematic_viscosity
    u_tau = rc.scales.u_tau
    dt = case.numerics.dt or 1.0e-5
    force = case.forcing.body_force or (0.0, 0.0, 0.0)
    mat = case.particles.material

    def fresh_flow() -> FlowState:
        state = FlowState.zeros(dom)
        y = dom.centres(1)[dom.interior[1]]
        inner = dom.interior_of(state.vel)
        inner[0] = (u_tau * (np.log1p(y * u_tau / nu) / 0.41 + 2.0))[None, :, None]
        inner += 0.1 * u_tau * np.random.default_rng(rank).standard_normal(inner.shape)
        return state

    def dem() -> DEM:
        return DEM(
            lengths, grid.faces, mat, impact_speed=10.0 * u_tau,
            steps_per_contact=case.numerics.dem_steps_per_contact,
            fluid_viscosity=case.fluid.density * nu,
        )  # fmt: skip

    particles = ParticleState.from_arrays(pos, dia, mat.density, fixed)
    dem().initialize(particles)
    exchange = ParticleExchange(d, lengths, grid.periodic, comm)
    owned = exchange.share(particles)
    del particles
    ddem = DistributedDEM(dem(), exchange)
    ibm = case.ibm
    coupling = DistributedImmersedSpheres(
        dom, parts["halo"], owned, exchange, ddem, rho_f=case.fluid.density,
        gravity=case.gravity.acceleration, kernel=str(ibm.kernel),
        sweeps=ibm.forcing_sweeps, retraction=ibm.retraction,
        skip_buried=ibm.skip_buried_markers,
    )  # fmt: skip
    laden = FluidSolver(
        dom, nu, body_force=force, scheme=scheme, workers=threads, immersed=coupling, **parts
    )
    state = fresh_flow()
    coupling.start(state.vel)
    t_setup = comm.allreduce(time.perf_counter() - t_setup, op=MPI.MAX)

    split = {"fluid": 0.0, "ibm forcing": 0.0, "loads and inner fluid": 0.0, "dem": 0.0}
    hook, advance = coupling.force, ddem.advance

    def timed_hook(vel, dt_stage):
        t0 = time.perf_counter()
        hook(vel, dt_stage)
        split["ibm forcing"] += time.perf_counter() - t0

    def timed_advance(*args, **kwargs):
        t0 = time.perf_counter()
        out = advance(*args, **kwargs)
        split["dem"] += time.perf_counter() - t0
        return out

    coupling.force, ddem.advance = timed_hook, timed_advance
    counters = (parts["halo"], *parts["pressure"].transposes)
    laden.step(state, dt)  # compile and warm up
    coupling.after_fluid_step(state.vel, dt)
    for k in split:
        split[k] = 0.0
    for c in counters:
        c.seconds = 0.0
    exchange.seconds = 0.0
    comm.Barrier()
    t_start = time.perf_counter()
    for _ in range(steps):
        t0 = time.perf_counter()
        laden.step(state, dt)
        t1 = time.perf_counter()
        coupling.after_fluid_step(state.vel, dt)
        split["fluid"] += t1 - t0
        split["loads and inner fluid"] += time.perf_counter() - t1
    comm.Barrier()
    elapsed = comm.allreduce((time.perf_counter() - t_start) / steps, op=MPI.MAX)
    split["fluid"] -= split["ibm forcing"]
    split["loads and inner fluid"] -= split["dem"]
    split["messages (inside the above)"] = sum(c.seconds for c in counters) + exchange.seconds
    split = {k: comm.allreduce(v / steps, op=MPI.MAX) for k, v in split.items()}
    coupling.force, ddem.advance = hook, advance

    single_s = None
    if case_path is None:  # the single-phase step on the same ranks and grid
        single = FluidSolver(dom, nu, body_force=force, scheme=scheme, workers=threads, **parts)
        s_state = fresh_flow()
        single.step(s_state, dt)
        comm.Barrier()
        t0 = time.perf_counter()
        for _ in range(steps):
            single.step(s_state, dt)
        comm.Barrier()
        single_s = comm.allreduce((time.perf_counter() - t0) / steps, op=MPI.MAX)
    markers = comm.gather(len(coupling._markers), root=0)
    spheres = comm.gather(len(coupling.particles), root=0)
    mobile = comm.allreduce(int((~coupling.particles.fixed).sum()))
    rss = comm.gather(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024, root=0)
    if rank != 0:
        return None
    from saltation_cli.bench.machine import measure_machine

    n_cells = int(np.prod(cells))
    return DistributedIBMBenchResult(
        case=label,
        cells=tuple(cells),
        spheres=int(sum(spheres)),
        mobile=mobile,
        markers=int(sum(markers)),
        ranks=d.ranks,
        process_grid=d.grid,
        threads_per_rank=threads,
        steps=steps,
        seconds_per_step=elapsed,
        ns_per_cell_step_laden=elapsed / n_cells * 1e9,
        ns_per_cell_step_single_phase=None if single_s is None else single_s / n_cells * 1e9,
        ratio=None if single_s is None else elapsed / single_s,
        split_seconds_per_step=split,
        markers_per_rank=[int(m) for m in markers],
        spheres_per_rank=[int(s) for s in spheres],
        peak_rss_bytes_per_rank=[int(r) for r in rss],
        setup_seconds=t_setup,
        machine=measure_machine(threads).as_dict(),
    )
