"""The solid-volume-fraction field of the spheres, for coupling and fluid-phase averages."""

from __future__ import annotations

import numpy as np

from saltation_cli.grid import StaggeredGrid
from saltation_cli.kernels.images import image_capacity, sphere_copies
from saltation_cli.kernels.volume_fraction import add_sphere_fractions

METHODS = ("level_set", "sampled")


def solid_fraction(
    grid: StaggeredGrid,
    centres: np.ndarray,
    radii: np.ndarray,
    *,
    method: str = "level_set",
    samples: int = 8,
) -> np.ndarray:
    """Cell-centred solid volume fraction (ghosts included, zero) of spheres on ``grid``.

    ``method="level_set"``: the corner level-set estimate of Kempe & Fröhlich (2012),
    Eq. (33), second order in dx (cheap: the coupling's choice). ``method="sampled"``: the
    sphere-cell overlap of cut cells counted on a ``samples``^3 midpoint lattice (for
    fluid-phase averages). See :mod:`saltation_cli.kernels.volume_fraction`.
    """
    if method not in METHODS:
        raise ValueError(f"unknown volume-fraction method {method!r}; known: {METHODS}")
    if method == "sampled" and samples < 1:
        raise ValueError("samples must be at least 1")
    out = grid.new_field()
    centres = np.ascontiguousarray(centres, dtype=np.float64).reshape(-1, 3)
    radii = np.ascontiguousarray(radii, dtype=np.float64).reshape(-1)
    h = np.asarray(grid.spacing, dtype=float)
    periodic = np.asarray(grid.periodic, dtype=np.bool_)
    # the spheres and their periodic images (the particle set's halo): the reach r + h
    # covers the cells the kernel visits
    n = len(radii)
    first = np.empty(n + 1, np.int64)
    offset = np.empty((image_capacity(n, periodic, with_self=True), 3))
    sphere_copies(
        centres, np.arange(n), radii + float(h.max()), np.asarray(grid.lengths, dtype=float),
        periodic, first, offset,
    )  # fmt: skip
    shape = np.asarray(grid.cells, dtype=np.int64)
    add_sphere_fractions(
        centres, radii, h, shape, first, offset, int(samples) if method == "sampled" else 0, out
    )
    return out
