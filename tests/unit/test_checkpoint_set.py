"""A run directory's checkpoints of both kinds (one-process files, sharded ones) as one set:
listed by number, pruned, set aside, the newest complete one read (as a one-process
checkpoint's content, the flow of any block); a block's window of a whole-grid field.

The sharded checkpoints here are written on one rank through a stand-in communicator
(the layout does not depend on the rank count: tests/parallel writes them on 4)."""

from __future__ import annotations

import numpy as np
import pytest

from saltation_cli.domain import Domain
from saltation_cli.grid import NO_SLIP, PERIODIC, StaggeredGrid
from saltation_cli.io.checkpoint import CheckpointError, write_checkpoint
from saltation_cli.parallel.shards import write_sharded
from saltation_cli.phases.checkpoint_set import (
    files_of,
    list_all,
    newest_readable,
    prune_all,
    read_sharded,
    set_aside_after_any,
)

CELLS = (6, 4, 5)


class OneRank:
    """The calls of a communicator that write_sharded makes, on one rank."""

    def Get_rank(self):
        return 0

    def Barrier(self):
        pass

    def gather(self, value, root=0):
        return [value]


def _flow(step: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(step)
    return {"vel": rng.standard_normal((3, *CELLS)), "p": rng.standard_normal(CELLS)}


def _sharded(folder, number: int):
    flow = _flow(number)
    meta = {"phase": 1, "model": {"cells": list(CELLS), "ghosts": 2}}
    fields = {f"flow.{k}": v for k, v in flow.items()}
    shared = {"profiles": {"u": np.arange(4.0)}}
    block = ((0, 0, 0), CELLS)
    return write_sharded(folder, number, fields, meta, block, CELLS, (1, 1), OneRank(), shared)


def _file(folder, number: int):
    return write_checkpoint(folder, number, {"flow": _flow(number)}, {"phase": 1, "model": None})


def test_both_kinds_are_one_set_newest_first(tmp_path):
    a = _file(tmp_path, 10)
    b = _sharded(tmp_path, 20)
    c = _file(tmp_path, 30)
    assert list_all(tmp_path) == [c, b, a]
    assert [f.name for f in files_of(b)] == [b.name, "ckpt_000000020.rank_00000.h5"]
    removed = prune_all(tmp_path, 1)
    assert removed == [b, a] and sorted(p.name for p in tmp_path.iterdir()) == [c.name]


def test_the_newest_complete_one_is_read_and_the_later_are_set_aside(tmp_path):
    _sharded(tmp_path, 10)
    later = _sharded(tmp_path, 20)
    (tmp_path / "ckpt_000000020.rank_00000.h5").unlink()  # damaged
    path, groups, meta, skipped = newest_readable(tmp_path)
    assert path.name == "ckpt_000000010.index.json"
    assert [p for p, _ in skipped] == [later] and "missing" in skipped[0][1]
    want = _flow(10)
    assert np.array_equal(groups["flow"]["vel"], want["vel"])
    assert np.array_equal(groups["profiles"]["u"], np.arange(4.0))
    assert meta["model"]["ghosts"] == 0 and meta["model"]["block"] == [[0, 0, 0], list(CELLS)]
    moved = set_aside_after_any(tmp_path, path)
    assert [p.name for p in moved] == [later.name]
    assert list_all(tmp_path) == [path]


def test_a_block_of_a_sharded_checkpoint(tmp_path):
    index = _sharded(tmp_path, 10)
    groups, meta = read_sharded(index, (2, 0, 1), (3, 4, 2))
    assert np.array_equal(groups["flow"]["p"], _flow(10)["p"][2:5, :, 1:3])
    assert meta["model"]["block"] == [[2, 0, 1], [3, 4, 2]]


def test_none_complete_is_an_error_naming_the_shards(tmp_path):
    _sharded(tmp_path, 10)
    (tmp_path / "ckpt_000000010.rank_00000.h5").write_bytes(b"not hdf5")
    with pytest.raises(CheckpointError, match=r"rank_00000\.h5"):
        newest_readable(tmp_path)


@pytest.mark.parametrize("g", [1, 2])
def test_a_block_takes_its_window_of_a_whole_grid_field(g):
    """Domain.adopt on a rank's block: the block's interior of a whole-grid field of the
    one-ghost layout (the initial fields, the LES-to-DNS refinement)."""
    faces = (PERIODIC, PERIODIC, NO_SLIP, NO_SLIP, PERIODIC, PERIODIC)
    grid = StaggeredGrid((8, 4, 6), (1.0, 1.0, 1.0), faces)
    whole = np.random.default_rng(1).standard_normal((3, 10, 6, 8))
    block = Domain(grid, ghosts=g, offset=(4, 0, 3), local_cells=(4, 4, 3))
    got = block.adopt(whole)
    assert got.shape == (3, 4 + 2 * g, 4 + 2 * g, 3 + 2 * g)
    assert np.array_equal(block.interior_of(got), whole[:, 5:9, 1:5, 4:7])
    one = Domain(grid, ghosts=g)
    assert np.array_equal(one.gather_global(one.adopt(whole))[:, 1:-1, 1:-1, 1:-1],
                          whole[:, 1:-1, 1:-1, 1:-1])  # fmt: skip
