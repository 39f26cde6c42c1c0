"""Checkpoint files: named groups of arrays plus a JSON ``meta`` dict, in HDF5, checksummed.

This is the file layer only; what goes into a checkpoint is decided by the caller.

Layout of ``DIR/ckpt_{step:09d}.h5``::

    /<group>/<name>          one dataset per array, stored exactly (no compression, no
                             filters; dtype and shape kept, 0-d and bool arrays included)
    /  attrs["meta"]         the ``meta`` dict as one JSON string
    /  attrs["format_version"]  :data:`FORMAT_VERSION`
    /  attrs["sha256"]       hex SHA-256 of the content (:func:`content_sha256`)

A checkpoint is written to ``DIR/.ckpt_{step:09d}.h5.tmp``, flushed, closed and fsynced, then
moved onto its final name with :func:`os.replace` and the directory is fsynced, so that a
final name always holds a complete file: a crash leaves either the previous checkpoint of
that name or the new one, plus at worst a temporary file, which :func:`list_checkpoints`,
:func:`newest_valid` and :func:`prune` ignore.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from pathlib import Path
from typing import Any

import numpy as np

FORMAT_VERSION = 1

_FINAL = re.compile(r"ckpt_(\d{9,})\.h5")
# bool, signed and unsigned integers, floats, complex: the kinds HDF5 stores exactly.
_KINDS = "biufc"

Groups = dict[str, dict[str, np.ndarray]]


class CheckpointError(RuntimeError):
    """A checkpoint cannot be read: missing, truncated, checksum mismatch, wrong format."""


def checkpoint_name(step: int) -> str:
    """The final file name of the checkpoint of ``step``: ``ckpt_{step:09d}.h5``."""
    return f"ckpt_{step:09d}.h5"


def _tmp(path: Path) -> Path:
    return path.with_name(f".{path.name}.tmp")


def _meta_json(meta: dict) -> str:
    if not isinstance(meta, dict):
        raise TypeError(f"meta must be a dict, got {type(meta).__name__}")
    return json.dumps(meta)


def _c_order(arr: np.ndarray) -> np.ndarray:
    # np.ascontiguousarray would turn a 0-d array into shape (1,).
    return arr if arr.flags.c_contiguous else arr.copy(order="C")


def content_sha256(groups: Groups, meta_json: str) -> str:
    """The checksum stored in a checkpoint's ``sha256`` attribute.

    Parameters
    ----------
    groups : dict
        Group name -> array name -> array.
    meta_json : str
        The JSON text of the ``meta`` attribute.

    Returns
    -------
    str
        Hex SHA-256 over, for each dataset in sorted ``group/name`` order, the path's UTF-8
        bytes, its dtype string, its shape (comma-separated) and its C-contiguous bytes, each
        field followed by a NUL byte, then the UTF-8 bytes of ``meta_json``. Dtype and bytes
        are taken in little-endian order, so the sum does not depend on the byte order in
        which an array is held in memory.
    """
    items = sorted(
        (f"{group}/{name}", np.asarray(arr))
        for group, arrays in groups.items()
        for name, arr in arrays.items()
    )
    h = hashlib.sha256()
    for path, arr in items:
        arr = _c_order(arr.astype(arr.dtype.newbyteorder("<"), copy=False))
        h.update(path.encode("utf-8") + b"\0")
        h.update(arr.dtype.str.encode("ascii") + b"\0")
        h.update(",".join(str(n) for n in arr.shape).encode("ascii") + b"\0")
        h.update(arr.reshape(-1).view(np.uint8).data)
        h.update(b"\0")
    h.update(meta_json.encode("utf-8"))
    return h.hexdigest()


def _check_name(what: str, name: Any) -> None:
    if not isinstance(name, str) or not name or "/" in name or name in (".", ".."):
        raise ValueError(f"bad checkpoint {what} name {name!r}")


def _prepare(groups: Groups) -> Groups:
    out: Groups = {}
    for group, arrays in groups.items():
        _check_name("group", group)
        out[group] = {}
        for name, value in arrays.items():
            _check_name("dataset", name)
            arr = np.asarray(value)
            if arr.dtype.kind not in _KINDS:
                raise ValueError(
                    f"{group}/{name}: dtype {arr.dtype} cannot be checkpointed "
                    "(bool, integer, float or complex only)"
                )
            out[group][name] = _c_order(arr)
    return out


def _fsync_dir(directory: Path) -> None:
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_checkpoint(
    directory: Path, step: int, groups: Groups, meta: dict, name: str | None = None
) -> Path:
    """Write the checkpoint of ``step`` atomically and return its path.

    Parameters
    ----------
    directory : Path
        The checkpoint directory (created if missing).
    step : int
        The time step, >= 0; the file is ``directory/ckpt_{step:09d}.h5``.
    groups : dict
        Group name -> array name -> array (bool, integer, float or complex; any shape,
        0-d and empty included). Names must be non-empty and hold no ``/``.
    meta : dict
        Anything JSON can hold (stored as JSON text: tuples come back as lists, keys as
        strings; floats, NaN and infinities exactly).
    name : str, optional
        The file name (default :func:`checkpoint_name` of ``step``; a distributed run's
        shards have their own, :mod:`saltation_cli.parallel.shards`).

    Returns
    -------
    Path
        The final checkpoint file.

    Raises
    ------
    ValueError, TypeError
        Bad step, names, dtypes or a ``meta`` that JSON cannot hold (nothing is written).
    OSError
        The file cannot be written. The temporary file is removed and an existing
        checkpoint of the same name is left as it was.
    """
    import h5py

    if isinstance(step, bool) or not isinstance(step, (int, np.integer)) or step < 0:
        raise ValueError(f"checkpoint step must be an integer >= 0, got {step!r}")
    directory = Path(directory)
    data = _prepare(groups)
    meta_json = _meta_json(meta)
    checksum = content_sha256(data, meta_json)
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / (checkpoint_name(int(step)) if name is None else name)
    tmp = _tmp(path)
    try:
        with h5py.File(tmp, "w") as f:
            for group, arrays in data.items():
                g = f.create_group(group)
                for name, arr in arrays.items():
                    g.create_dataset(name, data=arr)
            f.attrs["meta"] = meta_json
            f.attrs["format_version"] = FORMAT_VERSION
            f.attrs["sha256"] = checksum
            f.flush()
        fd = os.open(tmp, os.O_RDWR)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _fsync_dir(directory)
    return path


def _attr_str(f, name: str) -> str:
    value = f.attrs[name]
    if isinstance(value, bytes):
        value = value.decode("utf-8")
    if not isinstance(value, str):
        raise TypeError(f"attribute {name!r} is not a string")
    return value


def read_checkpoint(path: Path) -> tuple[Groups, dict]:
    """Read and verify a checkpoint.

    Parameters
    ----------
    path : Path
        A checkpoint file written by :func:`write_checkpoint`.

    Returns
    -------
    groups : dict
        Group name -> array name -> array, as written (dtype and shape; 0-d arrays as
        0-d arrays).
    meta : dict
        The ``meta`` dict.

    Raises
    ------
    CheckpointError
        The file is missing, truncated or not HDF5, has another format version, an
        unexpected layout or missing attributes, or its content does not match its
        checksum. The message names the file and the reason.
    """
    import h5py

    path = Path(path)

    def fail(reason: str, exc: BaseException | None = None) -> CheckpointError:
        err = CheckpointError(f"checkpoint {path}: {reason}")
        err.__cause__ = exc
        return err

    if not path.exists():
        raise fail("missing")
    try:
        f = h5py.File(path, "r")
    except (OSError, ValueError) as exc:
        raise fail("truncated or not HDF5", exc) from exc
    try:
        with f:
            if "format_version" not in f.attrs:
                raise fail("no format_version attribute (not a checkpoint)")
            version = f.attrs["format_version"]
            try:
                version_ok = int(version) == FORMAT_VERSION
            except (TypeError, ValueError):
                version_ok = False
            if not version_ok:
                raise fail(f"format version {version!r}, expected {FORMAT_VERSION}")
            stored = _attr_str(f, "sha256")
            meta_json = _attr_str(f, "meta")
            groups: Groups = {}
            for group, obj in f.items():
                if not isinstance(obj, h5py.Group):
                    raise fail(f"unexpected layout: /{group} is not a group")
                groups[group] = {}
                for name, ds in obj.items():
                    if not isinstance(ds, h5py.Dataset):
                        raise fail(f"unexpected layout: /{group}/{name} is not a dataset")
                    groups[group][name] = np.asarray(ds[()])
    except CheckpointError:
        raise
    except (OSError, KeyError, TypeError, ValueError, RuntimeError) as exc:
        raise fail(f"truncated or unreadable ({exc})", exc) from exc
    if content_sha256(groups, meta_json) != stored:
        raise fail("checksum mismatch (content changed or damaged)")
    try:
        meta = json.loads(meta_json)
    except ValueError as exc:
        raise fail("meta attribute is not JSON", exc) from exc
    if not isinstance(meta, dict):
        raise fail("meta attribute is not a JSON object")
    return groups, meta


def list_checkpoints(directory: Path) -> list[Path]:
    """The final checkpoint files of ``directory``, newest (highest step) first.

    Temporary files of writes in progress (``.ckpt_*.h5.tmp``) and other files are ignored;
    a missing directory has none.
    """
    directory = Path(directory)
    if not directory.is_dir():
        return []
    found: list[tuple[int, Path]] = []
    for entry in directory.iterdir():
        m = _FINAL.fullmatch(entry.name)
        if m and entry.is_file():
            found.append((int(m.group(1)), entry))
    found.sort(key=lambda item: item[0], reverse=True)
    return [p for _, p in found]


def newest_valid(
    directory: Path, candidates: list[Path] | None = None, reader=None
) -> tuple[Path, Groups, dict, list[tuple[Path, str]]]:
    """The newest checkpoint of ``directory`` that reads and verifies (of ``candidates``,
    newest first, read by ``reader``, when given: default its checkpoint files and
    :func:`read_checkpoint`).

    Returns
    -------
    path : Path
        The checkpoint read.
    groups, meta
        Its content (:func:`read_checkpoint`).
    skipped : list of (Path, str)
        The newer checkpoints that failed, newest first, with the reason.

    Raises
    ------
    CheckpointError
        No checkpoint exists, or none is valid (the message lists the reasons).
    """
    directory = Path(directory)
    if candidates is None:
        candidates = list_checkpoints(directory)
    reader = reader or read_checkpoint
    if not candidates:
        raise CheckpointError(f"no checkpoints in {directory}")
    skipped: list[tuple[Path, str]] = []
    for path in candidates:
        try:
            groups, meta = reader(path)
        except CheckpointError as exc:
            skipped.append((path, str(exc)))
            continue
        return path, groups, meta, skipped
    reasons = "; ".join(reason for _, reason in skipped)
    raise CheckpointError(f"no valid checkpoint in {directory}: {reasons}")


def set_aside_after(directory: Path, chosen: Path) -> list[Path]:
    """Move the final checkpoints that sort after ``chosen`` into ``directory/superseded/``
    (a run continued from ``chosen`` writes its own; they must not be taken for newer).
    Returns their new paths."""
    directory = Path(directory)
    chosen = Path(chosen).resolve()
    later = []
    ranked = list_checkpoints(directory)
    names = [p.resolve() for p in ranked]
    if chosen not in names:
        return later
    for path in ranked[: names.index(chosen)]:
        target = directory / "superseded" / path.name
        target.parent.mkdir(exist_ok=True)
        os.replace(path, target)
        later.append(target)
    return later


def prune(directory: Path, keep: int) -> list[Path]:
    """Delete all but the ``keep`` newest final checkpoints of ``directory``.

    Temporary files are left alone (a write may be in progress). Validity is not checked:
    the ``keep`` highest steps are kept whether or not they read.

    Returns
    -------
    list of Path
        The deleted files, newest first.
    """
    if isinstance(keep, bool) or not isinstance(keep, (int, np.integer)) or keep < 0:
        raise ValueError(f"keep must be an integer >= 0, got {keep!r}")
    doomed = list_checkpoints(directory)[int(keep) :]
    for path in doomed:
        path.unlink(missing_ok=True)
    return doomed
