"""The solid-volume-fraction field of the spheres, for coupling and fluid-phase averages."""

from __future__ import annotations

import numpy as np

from saltation_cli.grid import StaggeredGrid
from saltation_cli.kernels.volume_fraction import add_sphere_fractions


def solid_fraction(grid: StaggeredGrid, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Cell-centred solid volume fraction (ghosts included, zero) of spheres on ``grid``.

    Uses the corner level-set estimate of Kempe & Fröhlich (2012), Eq. (33); see
    :mod:`saltation_cli.kernels.volume_fraction`.
    """
    out = grid.new_field()
    add_sphere_fractions(
        np.ascontiguousarray(centres, dtype=np.float64).reshape(-1, 3),
        np.ascontiguousarray(radii, dtype=np.float64).reshape(-1),
        np.asarray(grid.spacing),
        np.asarray(grid.cells, dtype=np.int64),
        np.asarray(grid.periodic),
        out,
    )
    return out
