"""Sharded checkpoints: written on 2 x 2 ranks (mpiexec), read back on any process grid
(4 -> 2 -> 1 and one the writer never had) to the last bit; an incomplete checkpoint (no
index) is never read; a shard deleted, truncated or swapped makes the checkpoint
incomplete, and the newest complete one before it is found; with none left, an error
that names the shards."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

pytest.importorskip("mpi4py")

from saltation_cli.io.checkpoint import CheckpointError
from saltation_cli.parallel.decomposition import Decomposition
from saltation_cli.parallel.shards import (
    index_name,
    newest_complete,
    read_block,
    shard_name,
)
from tests.parallel import shards_fields as check
from tests.parallel.mpirun import MPIEXEC, mpirun

pytestmark = pytest.mark.skipif(MPIEXEC is None, reason="no mpiexec")


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    directory = tmp_path_factory.mktemp("sharded")
    done = mpirun("shards_check.py", 4, 2, 2, directory)
    assert done.returncode == 0, done.stdout + done.stderr
    return directory, check


@pytest.mark.parametrize(("px", "pz"), [(1, 1), (2, 1), (1, 2), (2, 2), (3, 2)])
def test_any_process_grid_reads_its_blocks_bit_for_bit(written, px, pz):
    directory, check = written
    want = check.global_fields(20)
    d = Decomposition(check.CELLS, px, pz)
    for rank in range(d.ranks):
        offset, cells = d.block(rank)
        fields, meta = read_block(directory / index_name(20), offset, cells)
        window = tuple(slice(o, o + n) for o, n in zip(offset, cells, strict=True))
        assert meta == {"step": 20, "t": 2.0}
        for name, arr in want.items():
            assert np.array_equal(fields[name], arr[(..., *window)]), (name, rank)


def test_the_newest_complete_checkpoint_is_taken(written):
    directory, _ = written
    index, skipped = newest_complete(directory)
    assert index.name == index_name(20) and skipped == []


def _copy(written, tmp_path):
    directory, check = written
    shutil.copytree(directory, tmp_path / "c")
    return tmp_path / "c", check


def test_a_checkpoint_without_its_index_was_never_complete(written, tmp_path):
    directory, _ = _copy(written, tmp_path)
    (directory / index_name(20)).unlink()  # a crash before rank 0 wrote the index
    index, skipped = newest_complete(directory)
    assert index.name == index_name(10) and skipped == []


@pytest.mark.parametrize("damage", ["deleted", "truncated", "swapped"])
def test_a_damaged_shard_falls_back_to_the_previous_checkpoint(written, tmp_path, damage):
    directory, _ = _copy(written, tmp_path)
    shard = directory / shard_name(20, 3)
    if damage == "deleted":
        shard.unlink()
    elif damage == "truncated":
        shard.write_bytes(shard.read_bytes()[:-200])
    else:  # a valid shard, but not the one the index recorded
        shutil.copy(directory / shard_name(10, 3), shard)
    index, skipped = newest_complete(directory)
    assert index.name == index_name(10)
    assert [p.name for p, _ in skipped] == [index_name(20)]
    assert shard_name(20, 3) in skipped[0][1]


def test_with_no_complete_checkpoint_left_the_error_names_the_shards(written, tmp_path):
    directory, _ = _copy(written, tmp_path)
    (directory / shard_name(20, 1)).unlink()
    (directory / shard_name(10, 2)).write_bytes(b"")
    with pytest.raises(CheckpointError) as exc:
        newest_complete(directory)
    assert shard_name(20, 1) in str(exc.value) and shard_name(10, 2) in str(exc.value)
