"""The bed of a case: imported (file or inline) or generated, and which spheres are fixed."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from saltation_cli.bed.generator import generate_bed
from saltation_cli.bed.mobility import mobility_mask
from saltation_cli.bed.sphere_file import SphereSet
from saltation_cli.bed.statistics import contact_pairs
from saltation_cli.config.domain import AXES
from saltation_cli.config.particles import ByFlag, GeneratorSource
from saltation_cli.config.resolve import ResolvedCase
from saltation_cli.grid import StaggeredGrid


def face_codes(rc: ResolvedCase) -> tuple[int, ...]:
    """The six face codes of the case's boundaries (``saltation_cli.grid`` constants)."""
    names = rc.case.domain.boundaries.names()
    return StaggeredGrid.from_names((1, 1, 1), rc.case.domain.lengths, names).faces


def worst_overlap(spheres: SphereSet, lengths, periodic) -> tuple[float, float]:
    """Largest sphere-sphere overlap and largest protrusion through a wall, both over the
    smaller diameter [-] (0 when there is none)."""
    radius = 0.5 * np.asarray(spheres.diameter, dtype=np.float64)
    pairs, dist = contact_pairs(spheres.position, radius, lengths, periodic, tolerance=0.0)
    pair = 0.0
    if len(pairs):
        ri, rj = radius[pairs[:, 0]], radius[pairs[:, 1]]
        pair = float(((ri + rj - dist) / (2.0 * np.minimum(ri, rj))).max())
    wall = 0.0
    pos = np.asarray(spheres.position)
    for a in range(3):
        if not periodic[a]:
            low = (radius - pos[:, a]) / (2.0 * radius)
            high = (pos[:, a] + radius - lengths[a]) / (2.0 * radius)
            wall = max(wall, float(low.max()), float(high.max()))
    return max(pair, 0.0), max(wall, 0.0)


def build_bed(
    rc: ResolvedCase, progress: Callable[[str, float], None] | None = None
) -> tuple[SphereSet, np.ndarray]:
    """The spheres of the case and their fixed mask.

    Parameters
    ----------
    rc : ResolvedCase
        A resolved case with ``[particles]``. File and inline sources were read by the
        resolver (``rc.spheres``, ``rc.fixed``); a generator source is generated here with
        the case's material, ``run.seed`` and the magnitude of ``gravity.acceleration``,
        then checked (inside the box, overlaps within ``particles.overlap_tolerance``).
    progress : callable, optional
        Passed to :func:`saltation_cli.bed.generator.generate_bed`.

    Returns
    -------
    spheres : SphereSet
        With ``fixed`` set to the mask.
    fixed : (N,) bool ndarray
        The ``[particles.mobility]`` rule applied.

    Raises
    ------
    ValueError
        No ``[particles]``; rule ``flag`` on a generated bed (it has no flags); a
        generated bed that leaves the box or overlaps beyond the tolerance.
    """
    particles = rc.case.particles
    if particles is None:
        raise ValueError("the case has no [particles] section: there is no bed to build")
    source = particles.source
    if isinstance(source, GeneratorSource):
        faces = face_codes(rc)
        lengths = tuple(float(v) for v in rc.case.domain.lengths)
        g = float(np.linalg.norm(rc.case.gravity.acceleration))
        if isinstance(particles.mobility, ByFlag):
            raise ValueError("mobility rule 'flag' cannot apply to a generated bed (no flags)")
        spheres = generate_bed(
            lengths, faces, particles.material, source, rc.case.run.seed, g, progress=progress
        )
        periodic = tuple(rc.case.domain.boundaries.periodic(a) for a in AXES)
        pair, wall = worst_overlap(spheres, lengths, periodic)
        tol = particles.overlap_tolerance
        if pair > tol or wall > tol:
            raise ValueError(
                f"the generated bed overlaps by {pair:.3g} D (walls {wall:.3g} D), more than"
                f" particles.overlap_tolerance = {tol:g}"
            )
        fixed = mobility_mask(particles.mobility, spheres)
    else:
        if rc.spheres is None:
            raise ValueError("the resolved case holds no spheres")
        spheres = rc.spheres
        fixed = rc.fixed if rc.fixed is not None else mobility_mask(particles.mobility, spheres)
        fixed = np.asarray(fixed, dtype=bool).copy()
    return SphereSet(spheres.position, spheres.diameter, fixed, spheres.lines), fixed
