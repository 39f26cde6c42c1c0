"""``mpiexec -n N saltate bench fluid``: the single-phase step on N ranks.

The closed channel of :mod:`saltation_cli.bench.fluid` (its
:func:`~saltation_cli.bench.fluid.perturbed_channel` start) on the default process grid
(:func:`~saltation_cli.parallel.decomposition.process_grid`), each rank on its block with
the distributed halo and pressure solver. A step is timed between barriers (the slowest
rank's time is the step's); beside it, per step and rank, the time in halo exchanges and
in the pressure solver's transposes (packing included; the largest over the ranks) and
the bytes each rank sends (the largest).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field

import numpy as np

from saltation_cli.bench.fluid import CHANNEL_FACES, CHANNEL_LENGTHS, perturbed_channel
from saltation_cli.grid import StaggeredGrid


@dataclass
class DistributedFluidBenchResult:
    """Measured figures of one distributed benchmark run (the slowest rank's)."""

    grid: tuple[int, int, int]
    scheme: str
    ranks: int
    process_grid: tuple[int, int]
    threads_per_rank: int
    steps: int
    ns_per_cell_step: float
    seconds_per_step: float
    halo_seconds_per_step: float
    transpose_seconds_per_step: float
    pressure_seconds_per_step: float
    halo_bytes_per_step: int
    transpose_bytes_per_step: int
    machine: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        return asdict(self)


def run_distributed_fluid_bench(
    cells: tuple[int, int, int], steps: int, scheme: str, threads: int, repeats: int = 3
) -> DistributedFluidBenchResult | None:
    """Time ``steps`` steps on every rank of ``MPI.COMM_WORLD``; the result on rank 0,
    None on the others."""
    import numba
    from mpi4py import MPI

    from saltation_cli.fluid.navier_stokes import FluidSolver
    from saltation_cli.parallel.decomposition import process_grid
    from saltation_cli.parallel.rank_block import rank_domain, solver_parts
    from saltation_cli.state import FlowState

    numba.set_num_threads(threads)
    comm = MPI.COMM_WORLD
    grid = StaggeredGrid(tuple(cells), CHANNEL_LENGTHS, CHANNEL_FACES)
    d = process_grid(grid.cells, comm.Get_size())
    d.check(1)
    dom = rank_domain(grid, d, comm, 1)
    parts = solver_parts(dom, d, workers=threads)
    solver = FluidSolver(dom, 1.0 / 3000.0, body_force=(1.0e-3, 0.0, 0.0), scheme=scheme, **parts)
    state = FlowState.zeros(dom)
    noise = np.random.default_rng(comm.Get_rank())
    dt = perturbed_channel(solver, state, noise)
    solver.step(state, dt)  # compile and warm up
    counters = (parts["halo"], *parts["pressure"].transposes)

    best, costs = np.inf, None
    for _ in range(repeats):
        for c in counters:
            c.seconds, c.bytes_sent = 0.0, 0
        comm.Barrier()
        t0 = time.perf_counter()
        for _ in range(steps):
            solver.step(state, dt)
        comm.Barrier()
        elapsed = comm.allreduce((time.perf_counter() - t0) / steps, op=MPI.MAX)
        if elapsed < best:
            best = elapsed
            costs = [(c.seconds / steps, c.bytes_sent / steps) for c in counters]
    # the pressure solves alone (transposes included), once the steps are timed
    rhs = dom.new_interior()
    rhs[...] = noise.standard_normal(rhs.shape)
    comm.Barrier()
    t0 = time.perf_counter()
    for _ in range(steps):
        solver.pressure.solve(rhs)
    solve = comm.allreduce((time.perf_counter() - t0) / steps, op=MPI.MAX)
    solves = solver.scheme.pressure_solves
    halo_s = comm.allreduce(costs[0][0], op=MPI.MAX)
    halo_b = comm.allreduce(costs[0][1], op=MPI.MAX)
    tr_s = comm.allreduce(sum(c[0] for c in costs[1:]), op=MPI.MAX)
    tr_b = comm.allreduce(sum(c[1] for c in costs[1:]), op=MPI.MAX)
    if comm.Get_rank() != 0:
        return None
    from saltation_cli.bench.machine import measure_machine

    return DistributedFluidBenchResult(
        grid=tuple(cells),
        scheme=scheme,
        ranks=d.ranks,
        process_grid=d.grid,
        threads_per_rank=threads,
        steps=steps,
        ns_per_cell_step=best / grid.n_cells * 1e9,
        seconds_per_step=best,
        halo_seconds_per_step=halo_s,
        transpose_seconds_per_step=tr_s,
        pressure_seconds_per_step=solve * solves,
        halo_bytes_per_step=int(halo_b),
        transpose_bytes_per_step=int(tr_b),
        machine=measure_machine(threads).as_dict(),
    )
