"""Lagrangian surface markers of the resolved spheres (immersed boundary method).

Markers are spread evenly over a sphere by the golden-spiral (Fibonacci) lattice:
marker k of N sits at height ``z_k = 1 - (2k + 1)/N`` and azimuth ``k * golden_angle``,
which gives nearly equal areas per marker without clustering at the poles.

Default count (Uhlmann 2005): ``N = round(pi/3 (12 (R/dx)^2 + 1))``, the volume of a
shell of thickness dx around the sphere divided by dx^3, so each marker "owns" about one
grid cell (805 markers at R/dx = 8). It is computed from the nominal radius R even when
the markers are retracted.

Retraction (Breugem 2012): the markers sit at ``R_m = R - retraction * dx`` inside the
surface, which compensates the effective thickening of the diffuse interface.

Volume weight (choice documented here): ``dV_l = 4 pi R_m^2 dx / N`` (``weight="area"``,
the default): the shell's surface area on the marker sphere times dx, shared equally, so
``sum_l dV_l = 4 pi R_m^2 dx``. Uhlmann's exact shell volume
``pi dx / 3 (12 R_m^2 + dx^2) / N`` (``weight="shell"``) differs by the relative amount
``1 / (12 (R_m/dx)^2)`` (0.13 % at R/dx = 8).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

GOLDEN_ANGLE = math.pi * (3.0 - math.sqrt(5.0))


def default_marker_count(radius: float, dx: float) -> int:
    """Uhlmann's marker count round(pi/3 (12 (R/dx)^2 + 1))."""
    return round(math.pi / 3.0 * (12.0 * (radius / dx) ** 2 + 1.0))


def fibonacci_sphere(count: int) -> np.ndarray:
    """(count, 3) points on the unit sphere by the golden-spiral lattice."""
    if count < 1:
        raise ValueError("marker count must be at least 1")
    k = np.arange(count, dtype=float)
    z = 1.0 - (2.0 * k + 1.0) / count
    rho = np.sqrt(np.clip(1.0 - z * z, 0.0, None))
    phi = GOLDEN_ANGLE * k
    return np.column_stack((rho * np.cos(phi), rho * np.sin(phi), z))


def sphere_markers(
    radius: float,
    dx: float,
    *,
    count: int | None = None,
    retraction: float = 0.0,
    weight: str = "area",
) -> tuple[np.ndarray, np.ndarray]:
    """Markers of one sphere: (offsets (N, 3) from the centre, volume weights (N,)).

    The offsets are unit-sphere points scaled by the marker radius
    ``R_m = radius - retraction * dx``; the weights are described in the module docstring.
    """
    if radius <= 0.0 or dx <= 0.0:
        raise ValueError("radius and dx must be positive")
    r_m = radius - retraction * dx
    if r_m <= 0.0:
        raise ValueError("retraction leaves no marker sphere (R - retraction dx <= 0)")
    n = default_marker_count(radius, dx) if count is None else int(count)
    points = r_m * fibonacci_sphere(n)
    if weight == "area":
        total = 4.0 * math.pi * r_m * r_m * dx
    elif weight == "shell":
        total = math.pi * dx / 3.0 * (12.0 * r_m * r_m + dx * dx)
    else:
        raise ValueError(f"unknown marker weight convention {weight!r}")
    return points, np.full(n, total / n)


def buried_mask(
    centres: np.ndarray,
    radii: np.ndarray,
    marker_positions: np.ndarray,
    owner: np.ndarray,
    wall_y: float | None = 0.0,
    periodic: tuple[bool, bool, bool] = (True, False, True),
    lengths: tuple[float, float, float] | np.ndarray | None = None,
) -> np.ndarray:
    """True for markers strictly inside another sphere or below the bed wall y = wall_y.

    ``centres`` (P, 3) and ``radii`` (P,) of the spheres; ``marker_positions`` (M, 3)
    absolute positions and ``owner`` (M,) the index of each marker's own sphere (never
    counted against it). Periodic axes use the minimum image through a cKDTree with
    ``boxsize`` (``lengths`` required there); ``wall_y=None`` disables the wall test.
    """
    centres = np.asarray(centres, dtype=float).reshape(-1, 3)
    radii = np.asarray(radii, dtype=float).reshape(-1)
    pos = np.asarray(marker_positions, dtype=float).reshape(-1, 3)
    owner = np.asarray(owner).reshape(-1)
    mask = np.zeros(len(pos), dtype=bool)
    if wall_y is not None:
        mask |= pos[:, 1] < wall_y
    if len(centres) == 0 or len(pos) == 0:
        return mask

    # Box for the tree: the true period on periodic axes; on the others a box wide enough
    # that wrapping never brings points within reach (data shifted to start at 0).
    per = np.asarray(periodic, dtype=bool)
    if per.any() and lengths is None:
        raise ValueError("lengths are required on periodic axes")
    lo = np.minimum(pos.min(axis=0), centres.min(axis=0))
    hi = np.maximum(pos.max(axis=0), centres.max(axis=0))
    rmax = float(radii.max())
    box = np.empty(3)
    shift = np.zeros(3)
    for a in range(3):
        if per[a]:
            box[a] = float(lengths[a])
        else:
            box[a] = 2.0 * (hi[a] - lo[a] + 2.0 * rmax) + 1.0
            shift[a] = -lo[a] + rmax
    pw = np.mod(pos + shift, box)
    cw = np.mod(centres + shift, box)
    # guard against values rounding up to the box edge
    pw = np.where(pw >= box, 0.0, pw)
    cw = np.where(cw >= box, 0.0, cw)

    tree = cKDTree(pw, boxsize=box)
    hits = tree.query_ball_point(cw, radii)
    for p, found in enumerate(hits):
        if not found:
            continue
        idx = np.asarray(found, dtype=np.int64)
        idx = idx[owner[idx] != p]
        if idx.size == 0:
            continue
        d = pw[idx] - cw[p]
        d[:, per] -= box[per] * np.round(d[:, per] / box[per])
        inside = np.einsum("ij,ij->i", d, d) < radii[p] ** 2
        mask[idx[inside]] = True
    return mask
