"""Run under mpiexec: the distributed halo of every rank's block equals the window of the
one-process halo's field (fill of a scalar and a velocity, and the reverse accumulation),
to the last bit. Exits 1 with a message on any difference. Arguments: px pz ghosts."""

from __future__ import annotations

import sys

import numpy as np
from mpi4py import MPI
from rank_report import report, run  # beside this script (its folder is on sys.path)

from saltation_cli.domain import Domain
from saltation_cli.grid import FREE_SLIP, NO_SLIP, PERIODIC, StaggeredGrid
from saltation_cli.halo import Halo
from saltation_cli.parallel.decomposition import Decomposition
from saltation_cli.parallel.halo_mpi import DistributedHalo


def main(px: int, pz: int, g: int) -> int:
    comm = MPI.COMM_WORLD
    rank = comm.Get_rank()
    cells = (11, 6, 9)
    grid = StaggeredGrid(
        cells, (1.1, 0.6, 0.9), (PERIODIC, PERIODIC, NO_SLIP, FREE_SLIP, PERIODIC, PERIODIC)
    )
    whole = Domain(grid, ghosts=g)
    d = Decomposition(cells, px, pz)
    offset, local = d.block(rank)
    mine = Domain(grid, ghosts=g, offset=offset, local_cells=local, comm=comm)
    serial, dist = Halo(whole), DistributedHalo(mine, d, comm)
    rng = np.random.default_rng(1)  # the same global fields on every rank
    window = (slice(offset[0], offset[0] + local[0] + 2 * g), slice(None),
              slice(offset[2], offset[2] + local[2] + 2 * g))  # fmt: skip
    inner = (slice(g + offset[0], g + offset[0] + local[0]), slice(g, g + cells[1]),
             slice(g + offset[2], g + offset[2] + local[2]))  # fmt: skip
    failures = []

    def check(name, want, got):
        if not np.array_equal(want, got):
            failures.append(f"rank {rank}: {name}: max diff {np.abs(want - got).max():.3g}")

    # fill: a scalar with Neumann walls and a velocity
    p = whole.new_field()
    whole.interior_of(p)[...] = rng.standard_normal(cells)
    q = mine.new_field()
    mine.interior_of(q)[...] = p[inner]
    serial.fill_scalar(p, (1.0,) * 8)
    dist.fill_scalar(q, (1.0,) * 8)
    check("scalar fill", p[window], q)
    u = whole.new_velocity()
    for c in range(3):
        whole.interior_of(u[c])[...] = rng.standard_normal(cells)
    v = mine.new_velocity()
    interior = (slice(None), *[slice(g, g + n) for n in local])
    v[interior] = u[(slice(None), *inner)]
    serial.fill_velocity(u)
    dist.fill_velocity(v)
    check("velocity fill", u[(slice(None), *window)], v)

    # reverse: every rank writes into its block and its ghosts (as the spreading does);
    # on one process the same writes land in one field, summed where the windows overlap
    # (another rank's ghost is my cell). After the accumulation each rank's cells hold
    # the one-process sums (to round-off: the sums run in another order) and its periodic
    # ghosts are zero
    total = np.zeros(u.shape)
    for r in range(d.ranks):
        o, n = d.block(r)
        w = (slice(None), slice(o[0], o[0] + n[0] + 2 * g), slice(None),
             slice(o[2], o[2] + n[2] + 2 * g))  # fmt: skip
        part = np.random.default_rng(100 + r).standard_normal(total[w].shape)
        total[w] += part
        if r == rank:
            mine_part = part.copy()
    serial.accumulate(total)
    dist.accumulate(mine_part)
    want = total[(slice(None), *window)]
    err = np.abs(want[interior] - mine_part[interior]).max()
    if not err <= 1e-14 * np.abs(want).max():
        failures.append(f"rank {rank}: accumulate: max diff {err:.3g}")
    for axis in (0, 2):  # the periodic ghosts are zero
        for ghost in (slice(0, g), slice(g + local[axis], 2 * g + local[axis])):
            sel = [slice(None)] * 4
            sel[1 + axis] = ghost
            if np.any(mine_part[tuple(sel)]):
                failures.append(f"rank {rank}: ghosts along axis {axis} left after accumulate")
    return report(comm, failures, f"ok {px}x{pz} g={g}")


if __name__ == "__main__":
    sys.exit(run(main, *map(int, sys.argv[1:4])))
