"""Whether this process was started by an MPI launcher, without importing MPI.

A serial run must not import mpi4py (it may not be installed, and initialising MPI costs
time and may need a launcher); the launchers say how many ranks they started in the
environment of every rank: ``PMI_SIZE`` (MPICH's Hydra, Intel MPI, Slurm's PMI),
``OMPI_COMM_WORLD_SIZE`` (Open MPI), ``PMIX_SIZE``... (PMIx) and ``MPI_LOCALNRANKS``
(Hydra: ranks on this node).
"""

from __future__ import annotations

import os

_SIZE_VARIABLES = ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE", "PMIX_SIZE")
_RANK_VARIABLES = ("PMI_RANK", "OMPI_COMM_WORLD_RANK", "PMIX_RANK")
_LOCAL_VARIABLES = ("MPI_LOCALNRANKS", "OMPI_COMM_WORLD_LOCAL_SIZE")


def _first_int(names, default: int) -> int:
    for name in names:
        value = os.environ.get(name, "")
        if value.isdigit() and int(value) > 0:
            return int(value)
    return default


def launched_ranks() -> int:
    """The rank count the launcher started (1 without a launcher)."""
    return _first_int(_SIZE_VARIABLES, 1)


def launched_rank() -> int:
    """This process's rank as the launcher says (0 without a launcher)."""
    for name in _RANK_VARIABLES:
        value = os.environ.get(name, "")
        if value.isdigit():
            return int(value)
    return 0


def ranks_on_this_node() -> int:
    """Ranks sharing this machine (its cores), as the launcher says; all ranks if it
    does not say."""
    return _first_int(_LOCAL_VARIABLES, launched_ranks())


def threads_per_rank(cores: int) -> int:
    """Threads for each rank so that the ranks on this node fill its ``cores`` without
    oversubscribing them (at least one): spinning thread pools of ranks that share cores
    run some 10x slower."""
    return max(1, cores // ranks_on_this_node())
