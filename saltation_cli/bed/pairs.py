"""Close pairs of points in a box periodic along some axes (any dimension), by k-d tree."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def close_pairs(points, lengths, periodic, reach: float) -> tuple[np.ndarray, np.ndarray]:
    """Pairs of points closer than ``reach``, with their minimum-image separations.

    Parameters
    ----------
    points : (N, d) ndarray
    lengths : the box length along each of the d axes.
    periodic : d bools; a periodic axis wraps with the minimum image.
    reach : search radius (same unit).

    Returns
    -------
    pairs : (P, 2) int64, ``i < j``, sorted lexicographically (a deterministic order).
    delta : (P, d) separations ``x_j - x_i`` (minimum image on periodic axes).

    Notes
    -----
    :class:`scipy.spatial.cKDTree` with ``boxsize`` wraps every axis; a non-periodic axis is
    padded to more than the spread of the points plus three search radii, so nothing wraps
    across it.
    """
    pos = np.array(points, dtype=np.float64)
    dims = pos.shape[1]
    box = np.empty(dims)
    for a in range(dims):
        if periodic[a]:
            pos[:, a] = np.mod(pos[:, a], lengths[a])
            box[a] = lengths[a]
        else:
            pos[:, a] -= pos[:, a].min() if len(pos) else 0.0
            box[a] = (pos[:, a].max() if len(pos) else 0.0) + 3.0 * reach + 1.0
    pos = np.minimum(pos, np.nextafter(box, 0.0))
    if len(pos) < 2:
        return np.zeros((0, 2), np.int64), np.zeros((0, dims))
    pairs = cKDTree(pos, boxsize=box).query_pairs(reach, output_type="ndarray")
    pairs = np.sort(pairs.astype(np.int64).reshape(-1, 2), axis=1)
    pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
    delta = pos[pairs[:, 1]] - pos[pairs[:, 0]]
    for a in range(dims):
        if periodic[a]:
            delta[:, a] -= box[a] * np.round(delta[:, a] / box[a])
    return pairs, delta
