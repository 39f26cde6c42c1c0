"""The solid-volume-fraction field of the spheres, for coupling and fluid-phase averages."""

from __future__ import annotations

import numpy as np

from saltation_cli.grid import StaggeredGrid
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
    out = grid.new_field()
    args = (
        np.ascontiguousarray(centres, dtype=np.float64).reshape(-1, 3),
        np.ascontiguousarray(radii, dtype=np.float64).reshape(-1),
        np.asarray(grid.spacing),
        np.asarray(grid.cells, dtype=np.int64),
        np.asarray(grid.periodic),
    )
    if method == "sampled" and samples < 1:
        raise ValueError("samples must be at least 1")
    add_sphere_fractions(*args, int(samples) if method == "sampled" else 0, out)
    return out
