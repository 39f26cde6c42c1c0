r"""Statistics of a sphere bed: crest height, solid-fraction profile, packing, coordination.

Notes
-----
Coordinates: y is the wall-normal axis, the bed wall is the plane y = 0; x and z are
periodic (a box that is not periodic along x or z is handled too: the face is then a wall).

The volume of a sphere of radius R centred at height c that lies below the plane y = c + t
is the cap volume

.. math:: V_<(t) = \frac{\pi}{3} (R + t)^2 (2R - t), \qquad -R \le t \le R,

(0 below the sphere, :math:`4\pi R^3/3` above it), so the volume between two planes is the
difference of two such caps: the solid-fraction profile is exact, not sampled.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from saltation_cli.bed.pairs import close_pairs
from saltation_cli.bed.sphere_file import SphereSet

CONTACT_TOLERANCE = 0.02  # a contact: centre distance < (Ri + Rj)(1 + tol), wall gap < R tol


def cap_volume_below(centre: np.ndarray, radius: np.ndarray, plane: np.ndarray) -> np.ndarray:
    r"""Volume of each sphere below each plane (broadcast) [m^3].

    Parameters
    ----------
    centre, radius : array_like
        Sphere centre heights and radii [m].
    plane : array_like
        Plane heights [m]; broadcast against ``centre``.

    Returns
    -------
    ndarray
        :math:`V_<(t) = \pi (R + t)^2 (2R - t) / 3` with ``t = clip(plane - centre, -R, R)``.
    """
    r = np.asarray(radius, dtype=np.float64)
    t = np.clip(np.asarray(plane, dtype=np.float64) - centre, -r, r)
    return np.pi / 3.0 * (r + t) ** 2 * (2.0 * r - t)


def slab_volumes(centre: np.ndarray, radius: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Volume of each sphere in each slab between consecutive ``edges``, (N, len(edges) - 1)."""
    below = cap_volume_below(
        np.asarray(centre, float)[:, None], np.asarray(radius, float)[:, None], edges[None, :]
    )
    return np.diff(below, axis=1)


def contact_pairs(
    position: np.ndarray,
    radius: np.ndarray,
    lengths,
    periodic=(True, False, True),
    tolerance: float = CONTACT_TOLERANCE,
) -> tuple[np.ndarray, np.ndarray]:
    """Sphere pairs in contact and their centre distances.

    Parameters
    ----------
    position : (N, 3) ndarray
        Centres [m].
    radius : (N,) ndarray
        Radii [m].
    lengths : (Lx, Ly, Lz)
        Box [m]; periodic axes wrap with the minimum image.
    periodic : three bools
        Which axes are periodic (by default x and z).
    tolerance : float
        A pair is in contact when the centre distance is below ``(Ri + Rj)(1 + tolerance)``.

    Returns
    -------
    pairs : (P, 2) int64 ndarray
        ``i < j``, sorted lexicographically.
    distance : (P,) ndarray
        Minimum-image centre distances [m].

    Notes
    -----
    A :class:`scipy.spatial.cKDTree` with ``boxsize`` finds the pairs; a non-periodic axis
    is padded (its box made longer than the spread of the centres plus the search radius),
    so no pair wraps across it.
    """
    pos = np.array(position, dtype=np.float64).reshape(-1, 3)
    radius = np.asarray(radius, dtype=np.float64)
    if len(pos) < 2:
        return np.zeros((0, 2), np.int64), np.zeros(0)
    reach = 2.0 * float(radius.max()) * (1.0 + tolerance)
    pairs, delta = close_pairs(pos, np.asarray(lengths, dtype=np.float64), periodic, reach)
    dist = np.linalg.norm(delta, axis=1)
    touching = dist < (radius[pairs[:, 0]] + radius[pairs[:, 1]]) * (1.0 + tolerance)
    return pairs[touching], dist[touching]


def wall_contacts(
    position: np.ndarray,
    radius: np.ndarray,
    lengths,
    periodic=(True, False, True),
    tolerance: float = CONTACT_TOLERANCE,
) -> np.ndarray:
    """Wall contacts per sphere, (N,) int64: a wall touches when its gap is < R (1 + tol)."""
    pos = np.asarray(position, dtype=np.float64).reshape(-1, 3)
    radius = np.asarray(radius, dtype=np.float64)
    count = np.zeros(len(pos), np.int64)
    for a in range(3):
        if periodic[a]:
            continue
        reach = radius * (1.0 + tolerance)
        count += pos[:, a] < reach
        count += lengths[a] - pos[:, a] < reach
    return count


def coordination(
    position: np.ndarray,
    radius: np.ndarray,
    lengths,
    periodic=(True, False, True),
    tolerance: float = CONTACT_TOLERANCE,
) -> tuple[np.ndarray, np.ndarray]:
    """Per sphere: (sphere-sphere contacts, wall contacts), both (N,) int64.

    Contacts as in :func:`contact_pairs` and :func:`wall_contacts`.
    """
    pairs, _ = contact_pairs(position, radius, lengths, periodic, tolerance)
    n = len(np.asarray(radius))
    spheres = np.bincount(pairs.ravel(), minlength=n).astype(np.int64)
    return spheres, wall_contacts(position, radius, lengths, periodic, tolerance)


def surface_heights(
    position: np.ndarray,
    radius: np.ndarray,
    lengths,
    periodic=(True, False, True),
    spacing: float | None = None,
) -> np.ndarray:
    r"""The bed surface seen from above on a regular (x, z) grid [m], (nx, nz).

    At each grid point the height of the highest sphere surface point above it,
    :math:`\max_i\, y_i + \sqrt{R_i^2 - r_i^2}` over the spheres whose horizontal distance
    :math:`r_i` is below :math:`R_i` (0 where no sphere covers the point). The grid spacing
    is a quarter of the smallest diameter unless given; points sit at cell centres.
    """
    pos = np.asarray(position, dtype=np.float64).reshape(-1, 3)
    radius = np.asarray(radius, dtype=np.float64)
    lengths = np.asarray(lengths, dtype=np.float64)
    h = 0.5 * float(radius.min()) if spacing is None else float(spacing)
    nx = max(1, round(lengths[0] / h))
    nz = max(1, round(lengths[2] / h))
    gx = (np.arange(nx) + 0.5) * lengths[0] / nx
    gz = (np.arange(nz) + 0.5) * lengths[2] / nz
    grid = np.stack(np.meshgrid(gx, gz, indexing="ij"), axis=-1).reshape(-1, 2)
    flat = pos[:, [0, 2]].copy()
    box = np.empty(2)
    for k, a in enumerate((0, 2)):
        if periodic[a]:
            flat[:, k] = np.mod(flat[:, k], lengths[a])
            box[k] = lengths[a]
        else:
            box[k] = max(lengths[a], flat[:, k].max()) + 4.0 * float(radius.max()) + 1.0
            flat[:, k] -= min(0.0, flat[:, k].min())
    flat = np.minimum(flat, np.nextafter(box, 0.0))
    tree = cKDTree(flat, boxsize=box)
    near = tree.query_ball_point(grid, float(radius.max()))
    counts = np.fromiter((len(v) for v in near), dtype=np.int64, count=len(near))
    point = np.repeat(np.arange(len(grid)), counts)
    idx = np.fromiter((j for v in near for j in v), dtype=np.int64, count=int(counts.sum()))
    d = flat[idx] - grid[point]
    for k, a in enumerate((0, 2)):
        if periodic[a]:
            d[:, k] -= box[k] * np.round(d[:, k] / box[k])
    r2 = radius[idx] ** 2 - (d**2).sum(axis=1)
    ok = r2 > 0.0
    height = np.zeros(len(grid))
    np.maximum.at(height, point[ok], pos[idx[ok], 1] + np.sqrt(r2[ok]))
    return height.reshape(nx, nz)


def bed_statistics(
    spheres: SphereSet,
    lengths,
    fixed: np.ndarray | None = None,
    bin_width: float | None = None,
    periodic=(True, False, True),
) -> dict:
    r"""Count, crest, solid-fraction profile, bed solid fraction and coordination of a bed.

    Parameters
    ----------
    spheres : SphereSet
        The bed; y is wall-normal, the bed wall is y = 0.
    lengths : (Lx, Ly, Lz)
        The box [m].
    fixed : (N,) bool ndarray, optional
        Fixed flags; adds the fixed/mobile split. ``spheres.fixed`` serves when omitted.
    bin_width : float, optional
        Width of the wall-parallel bins of the profile [m]; a tenth of the mean diameter
        by default.
    periodic : three bools
        Periodic axes (x and z by default); the faces of the others are walls.

    Returns
    -------
    dict
        ``count``; ``diameter`` (mean D [m]); ``crest_height`` k = max(y + R) [m];
        ``bin_edges`` (B + 1,) and ``solid_fraction`` (B,): the solid fraction of each bin
        between y = 0 and the first edge at or above k, from exact sphere-slab volumes;
        ``mean_surface`` :math:`\bar y_s` [m]: the mean height of the bed surface seen from
        above (:func:`surface_heights`, grid D/4); ``bed_solid_fraction``: the mean solid
        fraction between y = D/2 and :math:`\bar y_s`, i.e. the exact sphere volume in that
        slab over :math:`L_x L_z (\bar y_s - D/2)` (below D/2 the flat wall leaves the
        wedge-shaped gaps under the first layer, a property of the wall, not of the
        packing; NaN if :math:`\bar y_s \le D/2`); ``solid_fraction_below_surface``: the
        same from the wall up, the sphere volume below :math:`\bar y_s` over
        :math:`L_x L_z \bar y_s`; ``contacts`` (sphere-sphere contact pairs:
        centre distance < (Ri + Rj)(1 + 0.02), minimum image on periodic axes);
        ``coordination``: mean sphere-sphere contacts per sphere, 2 contacts / N;
        ``wall_contacts``: spheres touching a wall (gap < R (1 + 0.02)), counted
        separately; ``coordination_with_walls``: (2 contacts + wall contacts) / N;
        ``coordination_per_sphere`` (N,) sphere-sphere contacts of each sphere.
        With fixed flags also ``fixed`` and ``mobile`` (counts), ``fixed_top`` (max y + R of
        the fixed spheres, NaN if none) and ``mobile_coordination`` (mean sphere-sphere
        contacts of the mobile spheres, NaN if none).
    """
    pos = np.asarray(spheres.position, dtype=np.float64)
    radius = 0.5 * np.asarray(spheres.diameter, dtype=np.float64)
    lengths = np.asarray(lengths, dtype=np.float64)
    n = len(pos)
    diameter = float(np.mean(spheres.diameter))
    width = 0.1 * diameter if bin_width is None else float(bin_width)
    top = pos[:, 1] + radius
    crest = float(top.max())
    nbins = max(1, int(np.ceil(crest / width - 1e-9)))
    edges = np.arange(nbins + 1) * width
    area = lengths[0] * lengths[2]
    profile = slab_volumes(pos[:, 1], radius, edges).sum(axis=0) / (area * width)
    surface = float(surface_heights(pos, radius, lengths, periodic).mean())
    below = float(cap_volume_below(pos[:, 1], radius, surface).sum())
    base = 0.5 * diameter
    above_base = float(cap_volume_below(pos[:, 1], radius, base).sum())
    per_sphere, walls = coordination(pos, radius, lengths, periodic)
    out = {
        "count": n,
        "diameter": diameter,
        "crest_height": crest,
        "bin_edges": edges,
        "solid_fraction": profile,
        "mean_surface": surface,
        "bed_solid_fraction": (
            (below - above_base) / (area * (surface - base)) if surface > base else float("nan")
        ),
        "solid_fraction_below_surface": below / (area * surface) if surface > 0 else float("nan"),
        "contacts": int(per_sphere.sum()) // 2,
        "coordination": float(per_sphere.sum()) / n,
        "wall_contacts": int(walls.sum()),
        "coordination_with_walls": float(per_sphere.sum() + walls.sum()) / n,
        "coordination_per_sphere": per_sphere,
    }
    flags = fixed if fixed is not None else spheres.fixed
    if flags is not None:
        flags = np.asarray(flags, dtype=bool)
        out["fixed"] = int(flags.sum())
        out["mobile"] = int(n - flags.sum())
        out["fixed_top"] = float(top[flags].max()) if flags.any() else float("nan")
        out["mobile_coordination"] = (
            float(per_sphere[~flags].mean()) if (~flags).any() else float("nan")
        )
    return out
