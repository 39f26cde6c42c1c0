"""Run under mpiexec: the flow solver on every rank's block against the one-process solver
(run on each rank): a laminar open channel, a 3-D Taylor-Green box and a turbulent open
channel with LES (WALE) at a constant flow rate, each from the same perturbed field. Every
field equals the one-process field within 1e-12 of its largest value, and a second run on
the same process grid equals the first to the last bit. Exits 1 with a message on any
difference. Arguments: px pz [steps of the LES channel, default 200]."""

from __future__ import annotations

import sys
from types import SimpleNamespace

import numpy as np
from mpi4py import MPI
from rank_report import report, run, wait  # beside this script (its folder is on sys.path)

from saltation_cli.domain import Domain
from saltation_cli.fluid.les import CLOSURES
from saltation_cli.fluid.navier_stokes import FluidSolver
from saltation_cli.grid import FREE_SLIP, NO_SLIP, PERIODIC, StaggeredGrid
from saltation_cli.parallel.decomposition import Decomposition
from saltation_cli.parallel.rank_block import rank_domain, solver_parts
from saltation_cli.state import FlowState

OPEN = (PERIODIC, PERIODIC, NO_SLIP, FREE_SLIP, PERIODIC, PERIODIC)
BOX = (PERIODIC,) * 6


def cases(les_steps: int):
    """(name, grid, solver keywords, steps, initial field maker)."""
    yield "laminar channel", StaggeredGrid((8, 12, 6), (1.0, 1.0, 0.7), OPEN), {
        "nu": 0.05, "body_force": (1.0, 0.0, 0.0)}, 40, 0.1  # fmt: skip
    yield "Taylor-Green", StaggeredGrid((8, 10, 6), (6.2, 6.2, 4.0), BOX), {"nu": 0.05}, 40, 1.0
    yield "LES channel", StaggeredGrid((16, 12, 10), (2.0, 1.0, 1.0), OPEN), {
        "nu": 1e-3, "bulk_velocity": 1.0, "closure": CLOSURES["wale"],
        "u_tau": 0.05}, les_steps, 0.3  # fmt: skip


def initial(grid: StaggeredGrid, amplitude: float, g: int) -> FlowState:
    """A divergence-free field: a shear profile (or a Taylor-Green vortex) plus noise."""
    whole = Domain(grid, ghosts=g)
    state = FlowState.zeros(whole)
    rng = np.random.default_rng(7)
    inner = (slice(None), *whole.interior)
    state.vel[inner] = amplitude * rng.standard_normal(state.vel[inner].shape)
    y = whole.centres(1)[None, :, None]
    if grid.periodic[1]:
        x = whole.faces_at(0)[:, None, None]
        state.vel[0] += np.sin(x) * np.cos(y)
    else:
        state.vel[0] += y * (2.0 - y)
    FluidSolver(whole, 1.0).project(state.vel, 1.0)
    return state


def stored_window(dom: Domain) -> tuple[slice, ...]:
    """The slices of a one-process field (same ghost width) that a rank's stored block,
    ghosts included, stands for."""
    o, n, g = dom.offset, dom.local_cells, dom.ghosts
    return tuple(slice(o[a], o[a] + n[a] + 2 * g) for a in range(3))


def advance(solver: FluidSolver, state: FlowState, steps: int) -> FlowState:
    for _ in range(steps):
        solver.step(state, solver.stable_dt(state.vel, 0.3, 0.4))
    return state


def main(px: int, pz: int, les_steps: int) -> int:
    comm = MPI.COMM_WORLD
    rank = comm.Get_rank()
    g = 2
    failures = []
    worst = 0.0
    # the one-process runs on rank 0 alone (the others wait asleep, then load its
    # compiled kernels from numba's cache); their fields are sent to every rank
    serial_runs = None
    if rank == 0:
        serial_runs = [
            advance(FluidSolver(Domain(grid, ghosts=g), **kw), initial(grid, amp, g), steps)
            for _, grid, kw, steps, amp in cases(les_steps)
        ]
        serial_runs = [(s.vel, s.p, s.clock.time) for s in serial_runs]
    wait(comm)
    serial_runs = [SimpleNamespace(vel=v, p=p, time=t) for v, p, t in comm.bcast(serial_runs)]
    for (name, grid, kw, steps, amp), serial in zip(cases(les_steps), serial_runs, strict=True):
        d = Decomposition(grid.cells, px, pz)
        results = []
        for _ in range(2):
            dom = rank_domain(grid, d, comm, g)
            mine = FlowState.zeros(dom)
            window = stored_window(dom)
            mine.vel[...] = initial(grid, amp, g).vel[(slice(None), *window)]
            solver = FluidSolver(dom, **kw, **solver_parts(dom, d))
            results.append(advance(solver, mine, steps))
        inner = (slice(None), *dom.interior)
        for field in ("vel", "p"):
            want = getattr(serial, field)
            want = want[(slice(None), *window)] if field == "vel" else want[window]
            got, again = getattr(results[0], field), getattr(results[1], field)
            sel = inner if field == "vel" else dom.interior
            diff = float(np.abs(got[sel] - want[sel]).max())
            scale = float(np.abs(want[sel]).max())
            worst = max(worst, diff / scale)
            if not diff <= 1e-12 * scale:
                failures.append(f"rank {rank}, {name}, {field}: max diff {diff:.3g} of {scale:.3g}")
            if not np.array_equal(got, again):
                failures.append(f"rank {rank}, {name}, {field}: two runs differ")
        t, want_t = results[0].clock.time, serial.time
        if abs(t - want_t) > 1e-12 * want_t:
            failures.append(f"rank {rank}, {name}: time {t} against {want_t}")
    worst = comm.allreduce(worst, op=MPI.MAX)
    return report(
        comm, failures, f"ok {px}x{pz}, largest difference {worst:.2g} of the largest value"
    )


if __name__ == "__main__":
    les_steps = int(sys.argv[3]) if len(sys.argv) > 3 else 200
    sys.exit(run(main, int(sys.argv[1]), int(sys.argv[2]), les_steps))
