"""Reading sphere files: text (``x y z D [fixed]`` per line) and HDF5.

Text format: one sphere per line, centre ``x y z`` and diameter ``D`` in metres, and an
optional fifth column ``fixed`` (1 fixed, 0 mobile); ``#`` starts a comment, blank lines are
skipped. HDF5 format: datasets ``spheres/position`` (N x 3), ``spheres/diameter`` (N) and
optionally ``spheres/fixed`` (N, 0/1).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

HDF5_SUFFIXES = (".h5", ".hdf5")


class SphereFileError(ValueError):
    """A sphere file that cannot be read; the message names the file and, for text, the line."""


@dataclass(frozen=True)
class SphereSet:
    """Spheres as arrays: ``position`` (N, 3) [m], ``diameter`` (N,) [m], ``fixed`` (N,) or None.

    ``lines`` holds, for spheres read from a text file, the line each came from (for
    messages that point at the file).
    """

    position: np.ndarray
    diameter: np.ndarray
    fixed: np.ndarray | None = None
    lines: np.ndarray | None = None

    def __len__(self) -> int:
        return self.position.shape[0]


def read_sphere_file(path: Path) -> SphereSet:
    """Read a text or HDF5 sphere file, chosen by suffix; raise :class:`SphereFileError`."""
    if not path.is_file():
        raise SphereFileError(f"sphere file not found: {path}")
    if path.suffix.lower() in HDF5_SUFFIXES:
        return _read_hdf5(path)
    return _read_text(path)


def _read_text(path: Path) -> SphereSet:
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SphereFileError(f"cannot read sphere file {path}: {exc}") from None
    rows: list[list[float]] = []
    lines: list[int] = []
    ncol = None
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        words = line.split()
        if len(words) not in (4, 5):
            raise SphereFileError(
                f"{path.name} line {lineno}: expected 4 or 5 numbers (x y z D [fixed]),"
                f" got {len(words)}: {raw.strip()!r}"
            )
        if ncol is not None and len(words) != ncol:
            raise SphereFileError(
                f"{path.name} line {lineno}: {len(words)} columns where earlier lines have {ncol}"
            )
        ncol = len(words)
        try:
            values = [float(w) for w in words]
        except ValueError:
            raise SphereFileError(
                f"{path.name} line {lineno}: not a number in {raw.strip()!r}"
            ) from None
        if not all(np.isfinite(values)):
            raise SphereFileError(f"{path.name} line {lineno}: non-finite value in {raw.strip()!r}")
        if values[3] <= 0:
            raise SphereFileError(
                f"{path.name} line {lineno}: diameter must be > 0, got {words[3]}"
            )
        if ncol == 5 and values[4] not in (0.0, 1.0):
            raise SphereFileError(
                f"{path.name} line {lineno}: fixed flag must be 0 or 1, got {words[4]}"
            )
        rows.append(values)
        lines.append(lineno)
    if not rows:
        raise SphereFileError(f"{path.name}: no spheres in the file")
    table = np.asarray(rows, dtype=np.float64)
    fixed = table[:, 4].astype(bool) if ncol == 5 else None
    return SphereSet(
        np.ascontiguousarray(table[:, :3]), table[:, 3].copy(), fixed, np.asarray(lines)
    )


def _read_hdf5(path: Path) -> SphereSet:
    import h5py

    try:
        with h5py.File(path, "r") as f:
            if "spheres/position" not in f or "spheres/diameter" not in f:
                raise SphereFileError(
                    f"{path.name}: needs datasets spheres/position (N x 3) and spheres/diameter (N)"
                )
            pos = np.asarray(f["spheres/position"], dtype=np.float64)
            dia = np.asarray(f["spheres/diameter"], dtype=np.float64)
            fixed = np.asarray(f["spheres/fixed"]).astype(bool) if "spheres/fixed" in f else None
    except OSError as exc:
        raise SphereFileError(f"cannot read HDF5 sphere file {path}: {exc}") from None
    if pos.ndim != 2 or pos.shape[1] != 3:
        raise SphereFileError(f"{path.name}: spheres/position must be N x 3, got {pos.shape}")
    n = pos.shape[0]
    if dia.shape != (n,) or (fixed is not None and fixed.shape != (n,)):
        raise SphereFileError(f"{path.name}: spheres/diameter and spheres/fixed must have {n} rows")
    if n == 0:
        raise SphereFileError(f"{path.name}: no spheres in the file")
    if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(dia))):
        raise SphereFileError(f"{path.name}: non-finite values")
    if np.any(dia <= 0):
        raise SphereFileError(
            f"{path.name}: sphere {int(np.argmax(dia <= 0))}: diameter must be > 0"
        )
    return SphereSet(pos, dia, fixed)


def write_sphere_hdf5(path: Path, spheres: SphereSet) -> None:
    """Write spheres in the HDF5 sphere-file layout read by :func:`read_sphere_file`."""
    import h5py

    with h5py.File(path, "w") as f:
        f["spheres/position"] = spheres.position
        f["spheres/diameter"] = spheres.diameter
        if spheres.fixed is not None:
            f["spheres/fixed"] = spheres.fixed.astype(np.uint8)
