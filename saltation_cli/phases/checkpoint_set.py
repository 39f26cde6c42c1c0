"""The checkpoints of a run directory, one-process files and sharded ones alike.

A run on one process writes ``checkpoints/ckpt_STEP.h5`` (:mod:`saltation_cli.io.checkpoint`);
a run on several ranks writes a sharded checkpoint, one shard per rank and an index
(:mod:`saltation_cli.parallel.shards`). A run may hold both (stopped on one rank count,
continued on another). Here they are one ordered set: listed newest first by their number
(the phase and step, :func:`saltation_cli.phases.pipeline._checkpoint_step`), pruned, set
aside, and the newest complete one found for a restart, which reads it on any rank count.

A sharded checkpoint holds the engine's checkpoint (:mod:`saltation_cli.phases.checkpointing`)
with the flow's arrays as every rank's interior (group ``fields``, names ``flow.NAME``)
and the groups that are the same on every rank (the statistics sums) in rank 0's shard
only; the meta is rank 0's, in every shard. :func:`read_sharded` gives it back in the
shape of a one-process checkpoint's content, the flow arrays being the interior of the
block asked for (``meta["model"]["block"]``), which
:func:`saltation_cli.phases.model_state.restore_model` places.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from saltation_cli.io.checkpoint import (
    CheckpointError,
    list_checkpoints,
    newest_valid,
    read_checkpoint,
)
from saltation_cli.parallel import shards

_STEP = re.compile(r"ckpt_(\d{9,})\.")


def is_sharded(path: Path) -> bool:
    return Path(path).name.endswith(".index.json")


def step_of(path: Path) -> int:
    return int(_STEP.match(Path(path).name).group(1))


def list_all(directory: Path) -> list[Path]:
    """Every checkpoint of ``directory`` (files and sharded indexes), newest first."""
    found = list_checkpoints(directory) + shards.list_sharded(directory)
    return sorted(found, key=step_of, reverse=True)


def files_of(path: Path) -> list[Path]:
    """The files a checkpoint consists of: the file, or the index and the shards it names
    (the index first: removing it first leaves no complete-looking checkpoint behind)."""
    path = Path(path)
    if not is_sharded(path):
        return [path]
    try:
        names = [s["file"] for s in shards.read_index(path)["shards"]]
    except CheckpointError:
        step = step_of(path)
        names = sorted(p.name for p in path.parent.glob(f"ckpt_{step:09d}.rank_*.h5"))
    return [path, *(path.parent / n for n in names)]


def prune_all(directory: Path, keep: int) -> list[Path]:
    """Delete all but the ``keep`` newest checkpoints of either kind; the removed ones."""
    doomed = list_all(directory)[int(keep) :]
    for path in doomed:
        for f in files_of(path):
            f.unlink(missing_ok=True)
    return doomed


def set_aside_after_any(directory: Path, chosen: Path) -> list[Path]:
    """Move the checkpoints numbered after ``chosen`` (either kind) into
    ``directory/superseded/``; their new paths (the index or the file)."""
    directory = Path(directory)
    later = []
    mark = step_of(chosen)
    for path in list_all(directory):
        if step_of(path) <= mark or Path(path).resolve() == Path(chosen).resolve():
            continue
        target_dir = directory / "superseded"
        target_dir.mkdir(exist_ok=True)
        for f in reversed(files_of(path)):  # the index last
            if f.exists():
                os.replace(f, target_dir / f.name)
        later.append(target_dir / Path(path).name)
    return later


def read_sharded(index: Path, offset=(0, 0, 0), cells=None) -> tuple[dict, dict]:
    """(groups, meta) of a sharded checkpoint in a one-process checkpoint's shape, the
    flow arrays being the interior of the block (``offset``, ``cells``; default the whole
    grid). CheckpointError names a missing or damaged shard."""
    index = Path(index)
    if cells is None:
        cells = tuple(shards.read_index(index)["cells"])
    fields, meta = shards.read_block(index, tuple(offset), tuple(cells))
    groups = shards.read_shared(index)
    groups["flow"] = {k.removeprefix("flow."): v for k, v in fields.items()}
    if meta.get("model") is not None:
        meta["model"] = {
            **meta["model"],
            "ghosts": 0,
            "block": [list(map(int, offset)), list(map(int, cells))],
        }
    return groups, meta


def newest_readable(directory: Path) -> tuple[Path, dict, dict, list[tuple[Path, str]]]:
    """The newest checkpoint of either kind that reads and verifies whole: (path, groups,
    meta, skipped newer ones with the reason). A sharded one is read for the whole grid
    (every shard checked); its groups are those of :func:`read_sharded`. CheckpointError
    when none is left."""
    return newest_valid(directory, list_all(directory), read_whole)


def read_whole(path: Path) -> tuple[dict, dict]:
    """A checkpoint of either kind, for the whole grid."""
    return read_sharded(path) if is_sharded(path) else read_checkpoint(path)


def read_for_block(path: Path, offset, cells) -> tuple[dict, dict]:
    """A checkpoint of either kind for one rank's block: a sharded one's block read from
    the shards that overlap it; a one-process file read whole (restore takes the
    block's window)."""
    if is_sharded(path):
        return read_sharded(path, offset, cells)
    return read_checkpoint(path)


def flow_fields(groups: dict, domain) -> dict[str, np.ndarray]:
    """The flow arrays of a checkpoint's ``groups`` as the interiors of ``domain``'s
    block, named as in a shard (``flow.NAME``)."""
    return {
        f"flow.{name}": np.ascontiguousarray(domain.interior_of(arr))
        for name, arr in groups["flow"].items()
    }
