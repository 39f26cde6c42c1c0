"""One rank's share of a distributed run: its block of the grid and the flow solver's parts.

:func:`rank_domain` is the :class:`~saltation_cli.domain.Domain` of the rank's block of a
:class:`~saltation_cli.parallel.decomposition.Decomposition`; :func:`solver_parts` the
halo and pressure solver a :class:`~saltation_cli.fluid.navier_stokes.FluidSolver` on that
domain takes (``FluidSolver(domain, nu, ..., **solver_parts(...))``). The kernels, the
time schemes and the closures are those of one process: they read the block's ghosts,
which the distributed halo fills.
"""

from __future__ import annotations

from saltation_cli.domain import Domain
from saltation_cli.grid import StaggeredGrid
from saltation_cli.parallel.decomposition import Decomposition
from saltation_cli.parallel.halo_mpi import DistributedHalo
from saltation_cli.parallel.pressure_mpi import DistributedPoissonSolver


def rank_domain(grid: StaggeredGrid, decomposition: Decomposition, comm, ghosts: int) -> Domain:
    """The block of ``comm``'s rank, with ``ghosts`` ghost layers and the communicator."""
    offset, local = decomposition.block(comm.Get_rank())
    return Domain(grid, ghosts=ghosts, offset=offset, local_cells=local, comm=comm)


def solver_parts(
    domain: Domain,
    decomposition: Decomposition,
    *,
    wall_method: str = "tridiagonal",
    workers: int = 1,
) -> dict:
    """``halo`` and ``pressure`` for a flow solver on ``domain`` (a :func:`rank_domain`)."""
    comm = domain.comm
    return {
        "halo": DistributedHalo(domain, decomposition, comm),
        "pressure": DistributedPoissonSolver(
            decomposition,
            comm,
            domain.spacing,
            domain.periodic,
            wall_method=wall_method,
            workers=workers,
        ),
    }
