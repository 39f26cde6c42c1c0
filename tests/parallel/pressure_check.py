"""Run under mpiexec: the distributed pressure solver on every rank's block equals the
window of the one-process solver's solution: to the last bit with walls in y (both wall
methods), within 1e-12 of its largest value with y periodic (the inverse transforms run
in another order). Exits 1 with a message on any difference. Arguments: px pz."""

from __future__ import annotations

import sys

import numpy as np
from mpi4py import MPI
from rank_report import report, run  # beside this script (its folder is on sys.path)

from saltation_cli.fluid.poisson import PoissonSolver
from saltation_cli.parallel.decomposition import Decomposition
from saltation_cli.parallel.pressure_mpi import DistributedPoissonSolver


def main(px: int, pz: int) -> int:
    comm = MPI.COMM_WORLD
    rank = comm.Get_rank()
    cells, spacing = (12, 7, 10), (0.11, 0.07, 0.13)
    d = Decomposition(cells, px, pz)
    offset, local = d.block(rank)
    window = tuple(slice(o, o + n) for o, n in zip(offset, local, strict=True))
    rng = np.random.default_rng(3)  # the same global right-hand side on every rank
    rhs = rng.standard_normal(cells)
    failures = []
    for periodic, method, exact in [
        ((True, False, True), "tridiagonal", True),
        ((True, False, True), "dct", True),
        ((True, True, True), "dct", False),
    ]:
        want = PoissonSolver(cells, spacing, periodic, wall_method=method).solve(rhs)
        solver = DistributedPoissonSolver(d, comm, spacing, periodic, wall_method=method)
        got = solver.solve(np.ascontiguousarray(rhs[window]))
        diff = np.abs(got - want[window]).max()
        name = f"rank {rank}, y {'periodic' if periodic[1] else 'walls'}, {method}"
        if exact and not np.array_equal(got, want[window]):
            failures.append(f"{name}: not bit for bit, max diff {diff:.3g}")
        if not exact and diff > 1e-12 * np.abs(want).max():
            failures.append(f"{name}: max diff {diff:.3g}")
    return report(comm, failures, f"ok {px}x{pz}")


if __name__ == "__main__":
    sys.exit(run(main, int(sys.argv[1]), int(sys.argv[2])))
