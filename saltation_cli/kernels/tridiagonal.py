"""Batched tridiagonal (Thomas) solves with unit off-diagonals, along the middle axis.

The systems are stored as 3-D arrays of shape ``(na, n, nb)``: ``na * nb`` independent
systems of size ``n``, each one a line ``d[a, :, b]`` along axis 1. Every system has the form

    x[j - 1] + diag[a, j, b] * x[j] + x[j + 1] = scale * d[a, j, b],   j = 0 .. n - 1,

with ``x[-1]`` and ``x[n]`` absent. This is the shape the pressure solver meets after it has
Fourier/cosine transformed the other two axes: scaled by the squared spacing, the 3-point
operator along the solve axis has unit off-diagonals and a mode-dependent diagonal.

The factorization (:func:`unit_tridiagonal_factor`) keeps only the reciprocal pivots
``cp[a, j, b] = 1 / (diag[a, j, b] - cp[a, j - 1, b])``: with unit off-diagonals they are
at once the inverse pivots and the modified super-diagonal of the Thomas algorithm, so one
real array of the system's shape is the whole factorization. No pivoting is done; the
systems must be diagonally dominant (the pressure operator is, see
:mod:`saltation_cli.fluid.poisson`).

:func:`unit_tridiagonal_reference` is the plain numpy twin of the kernel.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

__all__ = [
    "unit_tridiagonal_factor",
    "unit_tridiagonal_reference",
    "unit_tridiagonal_solve",
]


def unit_tridiagonal_factor(diag: np.ndarray) -> np.ndarray:
    """Reciprocal pivots of the batched unit-off-diagonal tridiagonal systems.

    Parameters
    ----------
    diag : ndarray, shape (na, n, nb), float64
        Main diagonal of every system (line ``diag[a, :, b]``).

    Returns
    -------
    cp : ndarray, shape (na, n, nb), float64
        ``cp[:, 0] = 1 / diag[:, 0]``, ``cp[:, j] = 1 / (diag[:, j] - cp[:, j - 1])``.

    Raises
    ------
    ValueError
        If ``diag`` is not 3-D, or a pivot is zero or not finite (singular system).
    """
    diag = np.asarray(diag, dtype=np.float64)
    if diag.ndim != 3:
        raise ValueError(f"diag must be 3-D (na, n, nb), got shape {diag.shape}")
    cp = np.empty_like(diag)
    with np.errstate(divide="ignore", invalid="ignore"):
        np.divide(1.0, diag[:, 0, :], out=cp[:, 0, :])
        for j in range(1, diag.shape[1]):
            np.subtract(diag[:, j, :], cp[:, j - 1, :], out=cp[:, j, :])
            np.divide(1.0, cp[:, j, :], out=cp[:, j, :])
    if not np.all(np.isfinite(cp)):
        raise ValueError("singular tridiagonal system: a pivot is zero")
    return cp


@njit(cache=True, parallel=True)
def unit_tridiagonal_solve(d, cp, scale, chunk):  # pragma: no cover - compiled
    """Solve the batched systems in place: ``d`` becomes ``x``.

    Parameters
    ----------
    d : ndarray, shape (na, n, nb), float64 or complex128, C-contiguous
        Right-hand sides, overwritten by the solutions.
    cp : ndarray, shape (na, n, nb), float64
        Reciprocal pivots from :func:`unit_tridiagonal_factor`.
    scale : float
        The right-hand side is ``scale * d`` (the squared spacing for the Poisson solver).
    chunk : int
        Number of consecutive ``b`` lines one thread sweeps together (the innermost,
        contiguous loop). The parallel loop runs over ``na * ceil(nb / chunk)`` blocks.

    Notes
    -----
    Forward sweep ``e[0] = d[0] cp[0]``, ``e[j] = (d[j] - e[j - 1]) cp[j]``; back
    substitution ``x[n-1] = scale e[n-1]``, ``x[j] = scale e[j] - cp[j] x[j + 1]``.
    """
    na, n, nb = d.shape
    nchunk = (nb + chunk - 1) // chunk
    for t in prange(na * nchunk):
        a = t // nchunk
        b0 = (t - a * nchunk) * chunk
        b1 = min(b0 + chunk, nb)
        for b in range(b0, b1):
            d[a, 0, b] = d[a, 0, b] * cp[a, 0, b]
        for j in range(1, n):
            for b in range(b0, b1):
                d[a, j, b] = (d[a, j, b] - d[a, j - 1, b]) * cp[a, j, b]
        for b in range(b0, b1):
            d[a, n - 1, b] = scale * d[a, n - 1, b]
        for j in range(n - 2, -1, -1):
            for b in range(b0, b1):
                d[a, j, b] = scale * d[a, j, b] - cp[a, j, b] * d[a, j + 1, b]


def unit_tridiagonal_reference(diag: np.ndarray, d: np.ndarray, scale: float) -> np.ndarray:
    """Plain numpy twin of :func:`unit_tridiagonal_solve` (dense solve per line).

    Parameters
    ----------
    diag : ndarray, shape (na, n, nb), float64
        Main diagonals.
    d : ndarray, shape (na, n, nb), float64 or complex128
        Right-hand sides (not modified).
    scale : float
        The right-hand side is ``scale * d``.

    Returns
    -------
    x : ndarray, same shape and dtype as ``d``
    """
    na, n, nb = d.shape
    x = np.empty_like(d)
    off = np.eye(n, k=1) + np.eye(n, k=-1)
    for a in range(na):
        for b in range(nb):
            x[a, :, b] = np.linalg.solve(off + np.diag(diag[a, :, b]), scale * d[a, :, b])
    return x
