"""Neighbour lists with their periodic images for the kernel tests (one call, fresh arrays)."""

from __future__ import annotations

import numpy as np

from saltation_cli.kernels.images import image_capacity
from saltation_cli.kernels.neighbours import build_neighbour_list


def neighbour_lists(pos, radius, fixed, lengths, periodic, skin, cap=64):
    """(nbr, count, origin, offset, worst) of :func:`build_neighbour_list` on new arrays."""
    n = len(pos)
    nbr, count = np.zeros((n, cap), np.int64), np.zeros(n, np.int64)
    m = image_capacity(n, periodic)
    origin, offset = np.zeros(m, np.int64), np.zeros((m, 3))
    worst, _ = build_neighbour_list(
        pos, radius, fixed, np.asarray(lengths, float), np.asarray(periodic), skin, nbr, count,
        origin, offset,
    )  # fmt: skip
    return nbr, count, origin, offset, worst
