"""Run under mpiexec: every rank writes its shard of two sharded checkpoints (steps 10 and
20) of seeded global fields (``shards_fields``), rank 0 the indexes. Arguments: px pz
directory."""

from __future__ import annotations

import sys
from pathlib import Path

from mpi4py import MPI
from rank_report import report, run  # beside this script (its folder is on sys.path)
from shards_fields import CELLS, global_fields

from saltation_cli.parallel.decomposition import Decomposition
from saltation_cli.parallel.shards import write_sharded


def main(px: int, pz: int, directory: str) -> int:
    comm = MPI.COMM_WORLD
    d = Decomposition(CELLS, px, pz)
    offset, local = d.block(comm.Get_rank())
    window = tuple(slice(o, o + n) for o, n in zip(offset, local, strict=True))
    for step in (10, 20):
        fields = {k: v[(..., *window)].copy() for k, v in global_fields(step).items()}
        write_sharded(Path(directory), step, fields, {"step": step, "t": 0.1 * step},
                      (offset, local), CELLS, d.grid, comm)  # fmt: skip
    return report(comm, [], f"ok {px}x{pz}")


if __name__ == "__main__":
    sys.exit(run(main, int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]))
