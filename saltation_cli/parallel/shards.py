"""Checkpoints of a distributed run: one shard per rank and an index, read on any rank count.

Layout in the checkpoint directory, for step ``s`` (9 digits) written on ``P`` ranks::

    ckpt_s.rank_00000.h5 ... ckpt_s.rank_{P-1}.h5
        each rank's shard: a checkpoint file (:mod:`saltation_cli.io.checkpoint`:
        atomic, checksummed) holding the interior of the rank's block of every field
        (group ``fields``; leading axes kept, e.g. a velocity's three components)
    ckpt_s.index.json
        written by rank 0 once every shard is on disk: the step, the global cells, the
        process grid, and per shard its file, block (offset, cells) and SHA-256

The index is written last (atomically, after a barrier that follows every shard's
fsync), so a checkpoint without an index is incomplete and never read: a crash while
writing leaves the previous checkpoint as it was. A checkpoint is complete when its index
reads and every shard it names reads, verifies and carries the checksum the index
recorded. :func:`read_block` gives any block of the global fields from the shards that
overlap it, so a restart may use another process grid (4 ranks -> 2 -> 1) than the
run that wrote it; reading needs no communicator.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from saltation_cli.io.atomic import atomic_write_text
from saltation_cli.io.checkpoint import CheckpointError, read_checkpoint, write_checkpoint

FORMAT = "saltate sharded checkpoint 1"
_INDEX = re.compile(r"ckpt_(\d{9,})\.index\.json")


def shard_name(step: int, rank: int) -> str:
    return f"ckpt_{step:09d}.rank_{rank:05d}.h5"


def index_name(step: int) -> str:
    return f"ckpt_{step:09d}.index.json"


def _stored_checksum(path: Path) -> str:
    """The SHA-256 a checkpoint file carries (read after :func:`read_checkpoint`
    verified it, or right after writing)."""
    import h5py

    with h5py.File(path, "r") as f:
        value = f.attrs["sha256"]
    return value if isinstance(value, str) else value.decode()


def write_sharded(
    directory: Path,
    step: int,
    fields: dict[str, np.ndarray],
    meta: dict,
    block: tuple[tuple[int, int, int], tuple[int, int, int]],
    cells: tuple[int, int, int],
    process_grid: tuple[int, int],
    comm,
    shared: dict[str, dict[str, np.ndarray]] | None = None,
) -> Path:
    """Write this rank's shard of ``step`` (``fields``: the interiors of its ``block``,
    (offset, cells)); rank 0 then writes the index. ``shared``: groups that are the same
    on every rank (written in rank 0's shard only, read back by :func:`read_shared`).
    Collective over ``comm``; returns the index's path on every rank."""
    directory = Path(directory)
    rank = comm.Get_rank()
    offset, local = block
    for name, arr in fields.items():
        if tuple(arr.shape[-3:]) != tuple(local):
            raise ValueError(f"field {name!r}: shape {arr.shape}, the block is {local}")
    if rank == 0:
        directory.mkdir(parents=True, exist_ok=True)
    comm.Barrier()  # the directory exists before any rank writes into it
    groups = {"fields": fields}
    if rank == 0 and shared:
        if "fields" in shared:
            raise ValueError("a shared group may not be named 'fields'")
        groups |= shared
    path = write_checkpoint(directory, step, groups, meta, name=shard_name(step, rank))
    entry = {
        "file": path.name,
        "rank": rank,
        "offset": list(map(int, offset)),
        "cells": list(map(int, local)),
        "sha256": _stored_checksum(path),
    }
    entries = comm.gather(entry, root=0)  # after every rank's shard is fsynced
    index = directory / index_name(step)
    if rank == 0:
        text = json.dumps(
            {
                "format": FORMAT,
                "step": int(step),
                "cells": list(map(int, cells)),
                "process_grid": list(map(int, process_grid)),
                "shards": entries,
            },
            indent=1,
        )
        atomic_write_text(index, text)
    comm.Barrier()  # complete on every rank's return
    return index


def read_index(path: Path) -> dict:
    """The index of a sharded checkpoint, checked for its layout (CheckpointError)."""
    path = Path(path)
    try:
        index = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise CheckpointError(f"checkpoint index {path}: unreadable ({exc})") from exc
    if not isinstance(index, dict) or index.get("format") != FORMAT:
        raise CheckpointError(f"checkpoint index {path}: not a {FORMAT!r} index")
    return index


def _overlap(a_lo, a_n, b_lo, b_n):
    lo, hi = max(a_lo, b_lo), min(a_lo + a_n, b_lo + b_n)
    return (lo, hi) if hi > lo else None


def read_block(
    index_path: Path, offset: tuple[int, int, int], cells: tuple[int, int, int]
) -> tuple[dict[str, np.ndarray], dict]:
    """The fields of the block (``offset``, ``cells``) from the shards that overlap it,
    and the checkpoint's meta. Every shard read is verified (its own checksum and the
    index's record of it); CheckpointError names the shard and the reason."""
    index_path = Path(index_path)
    index = read_index(index_path)
    directory = index_path.parent
    out: dict[str, np.ndarray] = {}
    meta: dict | None = None
    covered = 0
    for shard in index["shards"]:
        parts = [
            _overlap(offset[a], cells[a], shard["offset"][a], shard["cells"][a]) for a in range(3)
        ]
        if any(p is None for p in parts):
            continue
        path = directory / shard["file"]
        groups, shard_meta = read_checkpoint(path)
        if _stored_checksum(path) != shard["sha256"]:
            raise CheckpointError(
                f"checkpoint {path}: not the shard the index {index_path.name} recorded"
            )
        meta = shard_meta
        src = tuple(slice(lo - shard["offset"][a], hi - shard["offset"][a])
                    for a, (lo, hi) in enumerate(parts))  # fmt: skip
        dst = tuple(slice(lo - offset[a], hi - offset[a]) for a, (lo, hi) in enumerate(parts))
        for name, arr in groups["fields"].items():
            if name not in out:
                out[name] = np.empty((*arr.shape[:-3], *cells), arr.dtype)
            out[name][(..., *dst)] = arr[(..., *src)]
        covered += int(np.prod([hi - lo for lo, hi in parts]))
    if covered != int(np.prod(cells)):
        raise CheckpointError(
            f"checkpoint index {index_path}: its shards cover {covered} of the block's"
            f" {int(np.prod(cells))} cells"
        )
    return out, meta


def read_shared(index_path: Path) -> dict[str, dict[str, np.ndarray]]:
    """The groups rank 0's shard holds beside its fields (``write_sharded``'s ``shared``),
    the shard verified against the index."""
    index_path = Path(index_path)
    index = read_index(index_path)
    first = next(s for s in index["shards"] if s["rank"] == 0)
    path = index_path.parent / first["file"]
    groups, _ = read_checkpoint(path)
    if _stored_checksum(path) != first["sha256"]:
        raise CheckpointError(
            f"checkpoint {path}: not the shard the index {index_path.name} recorded"
        )
    groups.pop("fields", None)
    return groups


def list_sharded(directory: Path) -> list[Path]:
    """The indexes of the complete-looking sharded checkpoints, newest first."""
    directory = Path(directory)
    if not directory.is_dir():
        return []
    found = [(int(m.group(1)), p) for p in directory.iterdir()
             if (m := _INDEX.fullmatch(p.name))]  # fmt: skip
    return [p for _, p in sorted(found, reverse=True)]


def newest_complete(directory: Path) -> tuple[Path, list[tuple[Path, str]]]:
    """The newest sharded checkpoint every shard of which reads and verifies (the whole
    box read once, shard by shard), with the newer ones skipped and why (a shard
    missing, truncated or damaged). CheckpointError when none is left. A restart runs
    this on one rank and tells the others, so that all continue from the same one."""
    skipped: list[tuple[Path, str]] = []
    for index_path in list_sharded(directory):
        try:
            index = read_index(index_path)
            read_block(index_path, (0, 0, 0), tuple(index["cells"]))
        except CheckpointError as exc:
            skipped.append((index_path, str(exc)))
            continue
        return index_path, skipped
    reasons = "; ".join(r for _, r in skipped) or "none written"
    raise CheckpointError(f"no complete sharded checkpoint in {directory}: {reasons}")
