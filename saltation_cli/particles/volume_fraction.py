"""The solid-volume-fraction field of the spheres, for coupling and fluid-phase averages."""

from __future__ import annotations

import numpy as np

from saltation_cli.grid import StaggeredGrid
from saltation_cli.kernels.images import copies_of
from saltation_cli.kernels.volume_fraction import add_sphere_fractions

METHODS = ("level_set", "sampled")


def solid_fraction(
    grid: StaggeredGrid,
    centres: np.ndarray,
    radii: np.ndarray,
    *,
    method: str = "level_set",
    samples: int = 8,
    block: tuple | None = None,
) -> np.ndarray:
    """Cell-centred solid volume fraction (ghosts included, zero) of spheres on ``grid``.

    ``block`` = (offset, cells): only the cells ``offset .. offset + cells - 1`` (a rank's
    block), shaped ``cells + 2``; equal to that window of the whole grid's to the bit.

    ``method="level_set"``: the corner level-set estimate of Kempe & Fröhlich (2012),
    Eq. (33), second order in dx (cheap: the coupling's choice). ``method="sampled"``: the
    sphere-cell overlap of cut cells counted on a ``samples``^3 midpoint lattice (for
    fluid-phase averages). See :mod:`saltation_cli.kernels.volume_fraction`.
    """
    if method not in METHODS:
        raise ValueError(f"unknown volume-fraction method {method!r}; known: {METHODS}")
    if method == "sampled" and samples < 1:
        raise ValueError("samples must be at least 1")
    if block is None:  # origin an array either way: one compiled signature
        out, origin = grid.new_field(), np.zeros(3, np.int64)
    else:
        out = np.zeros(tuple(int(n) + 2 for n in block[1]))
        origin = np.asarray(block[0], dtype=np.int64)
    centres = np.ascontiguousarray(centres, dtype=np.float64).reshape(-1, 3)
    radii = np.ascontiguousarray(radii, dtype=np.float64).reshape(-1)
    h = np.asarray(grid.spacing, dtype=float)
    # the spheres and their periodic images (the particle set's halo): the reach r + h
    # covers the cells the kernel visits
    first, offset = copies_of(
        centres, np.arange(len(radii)), radii + float(h.max()), grid.lengths, grid.periodic
    )
    shape = np.asarray(grid.cells, dtype=np.int64)
    add_sphere_fractions(
        centres, radii, h, shape, first, offset, int(samples) if method == "sampled" else 0, out,
        origin,
    )  # fmt: skip
    return out
