"""The spheres a case lists (inline or in a file): read, and checked against the box, each
other and the mobility rule, each finding with its TOML key path.

The resolver (:mod:`saltation_cli.config.resolve`) calls :func:`load_case_spheres` and
:func:`check_case_spheres` with its collector of findings (any object with
``error(path, message)``); a generator source has no spheres before the bed phase.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from saltation_cli.bed.mobility import mobility_mask
from saltation_cli.bed.pairs import close_pairs
from saltation_cli.bed.sphere_file import SphereFileError, SphereSet, read_sphere_file
from saltation_cli.config.case import Case
from saltation_cli.config.domain import AXES
from saltation_cli.config.particles import FileSource, InlineSource


def check_case_spheres(case, spheres: SphereSet, found) -> np.ndarray | None:
    """Every sphere inside the box, no pair overlapping beyond
    ``particles.overlap_tolerance``; returns the fixed mask of the mobility rule (None
    with an error found)."""
    _check_spheres_in_box(case, spheres, found)
    _check_overlaps(case, spheres, found)
    return _fixed_mask(case, spheres, found)


def load_case_spheres(case: Case, base_dir: Path, found) -> SphereSet | None:
    particles = case.particles
    if particles is None:
        return None
    source = particles.source
    nominal = particles.material.diameter
    if isinstance(source, InlineSource):
        pos = np.array([s.position for s in source.spheres], dtype=np.float64)
        dia = np.array([s.diameter or nominal for s in source.spheres], dtype=np.float64)
        flags = [s.fixed for s in source.spheres]
        fixed = None if any(f is None for f in flags) else np.array(flags, dtype=bool)
        return SphereSet(pos, dia, fixed)
    if isinstance(source, FileSource):
        path = Path(source.path)
        path = path if path.is_absolute() else base_dir / path
        try:
            return read_sphere_file(path)
        except SphereFileError as exc:
            found.error("particles.source.path", str(exc))
            return None
    return None  # the generator builds its spheres in the bed phase


def _sphere_where(case: Case, spheres: SphereSet, i: int) -> tuple[str, str]:
    """Key path and a phrase naming sphere ``i`` for messages."""
    source = case.particles.source
    if isinstance(source, InlineSource):
        return f"particles.source.spheres[{i}].position", f"sphere {i}"
    line = f" (line {int(spheres.lines[i])})" if spheres.lines is not None else ""
    return "particles.source.path", f"sphere {i}{line}"


def _check_spheres_in_box(case: Case, spheres: SphereSet, found) -> None:
    tol = case.particles.overlap_tolerance
    lengths = np.asarray(case.domain.lengths)
    radius = spheres.diameter / 2.0
    reported = 0
    for axis, name in enumerate(AXES):
        c = spheres.position[:, axis]
        if case.domain.boundaries.periodic(name):
            outside = (c < 0.0) | (c > lengths[axis])
            limit = f"periodic: centre must lie in [0, {lengths[axis]:g}]"
        else:
            slack = tol * spheres.diameter
            outside = (c - radius < -slack) | (c + radius > lengths[axis] + slack)
            limit = f"sphere must lie within [0, {lengths[axis]:g}]"
        for i in np.flatnonzero(outside)[: max(0, 3 - reported)]:
            path, who = _sphere_where(case, spheres, int(i))
            found.error(
                path,
                f"{who} is outside the domain along {name}: centre {c[i]:.6g} m, D ="
                f" {spheres.diameter[i]:.4g} m ({limit})",
            )
            reported += 1
        if np.count_nonzero(outside) > 3:
            found.error(
                "particles.source",
                f"{np.count_nonzero(outside)} spheres lie outside the domain along {name}",
            )


def _check_overlaps(case: Case, spheres: SphereSet, found) -> None:
    if len(spheres) < 2:
        return
    lengths = np.asarray(case.domain.lengths, dtype=np.float64)
    periodic = [case.domain.boundaries.periodic(a) for a in AXES]
    reach = float(spheres.diameter.max())
    pairs, delta = close_pairs(spheres.position, lengths, periodic, reach)
    if pairs.size == 0:
        return
    dist = np.linalg.norm(delta, axis=1)
    d_i, d_j = spheres.diameter[pairs[:, 0]], spheres.diameter[pairs[:, 1]]
    overlap = (0.5 * (d_i + d_j) - dist) / np.minimum(d_i, d_j)
    bad = np.flatnonzero(overlap > case.particles.overlap_tolerance)
    for k in bad[np.argsort(-overlap[bad])][:3]:
        i, j = int(pairs[k, 0]), int(pairs[k, 1])
        path, who_i = _sphere_where(case, spheres, i)
        _, who_j = _sphere_where(case, spheres, j)
        found.error(
            path,
            f"{who_i} and {who_j} overlap by {overlap[k]:.3g} D, more than"
            f" particles.overlap_tolerance = {case.particles.overlap_tolerance:g}",
        )
    if bad.size > 3:
        found.error("particles.source", f"{bad.size} sphere pairs overlap beyond the tolerance")


def _fixed_mask(case: Case, spheres: SphereSet, found) -> np.ndarray | None:
    try:
        return mobility_mask(case.particles.mobility, spheres)
    except ValueError as exc:
        found.error("particles.mobility.rule", str(exc))
        return None
