"""Run under mpiexec: the LES channel of ``flow_check.py`` saved as a sharded checkpoint
and continued on another process grid.

``write DIR``: 2 x 30 steps with a checkpoint at step 30; the run restored from it on the
same process grid ends bit for bit as the uninterrupted one. ``read DIR``: restored from
the checkpoint (written on whatever grid) and continued 30 steps, it ends within 1e-12 of
the one-process run of 60 steps. Arguments: px pz write|read directory."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from flow_check import (
    advance,
    cases,
    initial,
    stored_window,
    wait,
)  # beside this script (on sys.path)
from mpi4py import MPI
from rank_report import report, run

from saltation_cli.domain import Domain
from saltation_cli.fluid.navier_stokes import FluidSolver
from saltation_cli.parallel.decomposition import Decomposition
from saltation_cli.parallel.flow_checkpoint import restore_flow, save_flow
from saltation_cli.parallel.rank_block import rank_domain, solver_parts
from saltation_cli.parallel.shards import index_name
from saltation_cli.state import FlowState

G = 2


def rank_run(grid, kw, d, comm):
    dom = rank_domain(grid, d, comm, G)
    return FluidSolver(dom, **kw, **solver_parts(dom, d)), FlowState.zeros(dom)


def main(px: int, pz: int, mode: str, directory: str) -> int:
    comm = MPI.COMM_WORLD
    rank = comm.Get_rank()
    _, grid, kw, _, amp = next(c for c in cases(0) if c[0] == "LES channel")
    d = Decomposition(grid.cells, px, pz)
    failures = []
    if mode == "write":
        solver, state = rank_run(grid, kw, d, comm)
        window = stored_window(solver.domain)
        state.vel[...] = initial(grid, amp, G).vel[(slice(None), *window)]
        advance(solver, state, 30)
        index = save_flow(Path(directory), solver, state, d.grid)
        advance(solver, state, 30)
        solver2, state2 = rank_run(grid, kw, d, comm)
        restore_flow(index, solver2, state2)
        advance(solver2, state2, 30)
        for field in ("vel", "p"):
            if not np.array_equal(getattr(state, field), getattr(state2, field)):
                failures.append(f"rank {rank}: {field} after the restart differs")
        if state.clock != state2.clock:
            failures.append(f"rank {rank}: clock {state2.clock} against {state.clock}")
        return report(comm, failures, f"ok write {px}x{pz}")
    if rank > 0:
        wait(comm)  # rank 0 compiles first, the others load from the cache
    serial = advance(FluidSolver(Domain(grid, ghosts=G), **kw), initial(grid, amp, G), 60)
    if rank == 0:
        wait(comm)
    solver, state = rank_run(grid, kw, d, comm)
    restore_flow(Path(directory) / index_name(30), solver, state)
    advance(solver, state, 30)
    dom = solver.domain
    window = stored_window(dom)
    inner = (slice(None), *dom.interior)
    want = serial.vel[(slice(None), *window)]
    diff = float(np.abs(state.vel[inner] - want[inner]).max())
    scale = float(np.abs(want[inner]).max())
    if not diff <= 1e-12 * scale:
        failures.append(f"rank {rank}: velocity {diff:.3g} from one process (of {scale:.3g})")
    if state.clock.step != 60 or abs(state.clock.time - serial.clock.time) > 1e-12:
        failures.append(f"rank {rank}: clock {state.clock} against {serial.clock}")
    worst = comm.allreduce(diff / scale, op=MPI.MAX)
    return report(comm, failures, f"ok read {px}x{pz}, largest difference {worst:.2g}")


if __name__ == "__main__":
    sys.exit(run(main, int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], sys.argv[4]))
