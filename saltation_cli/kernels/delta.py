"""Regularized delta functions of the immersed boundary method (numba, 1-D factors).

The 3-D kernel is the tensor product ``delta_h(x) = prod_a phi(x_a / h_a) / h_a`` of the
1-D functions ``phi(r)`` here, with ``r`` the distance in grid spacings.

- ``roma3``: the 3-point kernel of Roma, Peskin & Berger (1999), support |r| < 3/2; it
  satisfies ``sum_j phi(r - j) = 1``, ``sum_j (r - j) phi(r - j) = 0`` and
  ``sum_j phi(r - j)^2 = 1/2`` for every shift r. Used by Uhlmann (2005).
- ``peskin4``: the standard 4-point kernel of Peskin (2002), support |r| < 2; same zeroth
  and first moments, ``sum_j phi(r - j)^2 = 3/8``.

Kernels are selected by integer id (``KERNEL_ROMA3``, ``KERNEL_PESKIN4``) so that numba
kernels can take the choice as a plain argument; ``KERNELS`` maps names to ids and
``HALF_WIDTH[id]`` is the support half-width in grid spacings. ``roma3_np``/``peskin4_np``
are the vectorised numpy twins.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

KERNEL_ROMA3 = 0
KERNEL_PESKIN4 = 1

KERNELS = {"roma3": KERNEL_ROMA3, "peskin4": KERNEL_PESKIN4}
HALF_WIDTH = np.array([1.5, 2.0])


@njit(cache=True)
def roma3(r):
    """Roma et al. (1999) 3-point function of the distance r in grid spacings."""
    a = abs(r)
    if a <= 0.5:
        return (1.0 + math.sqrt(max(0.0, 1.0 - 3.0 * a * a))) / 3.0
    if a <= 1.5:
        b = 1.0 - a
        return (5.0 - 3.0 * a - math.sqrt(max(0.0, 1.0 - 3.0 * b * b))) / 6.0
    return 0.0


@njit(cache=True)
def peskin4(r):
    """Peskin (2002) standard 4-point function of the distance r in grid spacings."""
    a = abs(r)
    if a <= 1.0:
        return (3.0 - 2.0 * a + math.sqrt(max(0.0, 1.0 + 4.0 * a - 4.0 * a * a))) / 8.0
    if a <= 2.0:
        return (5.0 - 2.0 * a - math.sqrt(max(0.0, -7.0 + 12.0 * a - 4.0 * a * a))) / 8.0
    return 0.0


@njit(cache=True)
def delta1d(kernel_id, r):
    """The 1-D function of kernel ``kernel_id`` at r (grid spacings); 0 for unknown ids."""
    if kernel_id == KERNEL_ROMA3:
        return roma3(r)
    if kernel_id == KERNEL_PESKIN4:
        return peskin4(r)
    return 0.0


@njit(cache=True)
def half_width(kernel_id):
    """Support half-width in grid spacings (phi(r) = 0 for |r| >= half_width)."""
    if kernel_id == KERNEL_ROMA3:
        return 1.5
    return 2.0


def roma3_np(r: np.ndarray) -> np.ndarray:
    """numpy twin of :func:`roma3`."""
    a = np.abs(np.asarray(r, dtype=float))
    inner = (1.0 + np.sqrt(np.clip(1.0 - 3.0 * a * a, 0.0, None))) / 3.0
    b = 1.0 - a
    outer = (5.0 - 3.0 * a - np.sqrt(np.clip(1.0 - 3.0 * b * b, 0.0, None))) / 6.0
    return np.where(a <= 0.5, inner, np.where(a <= 1.5, outer, 0.0))


def peskin4_np(r: np.ndarray) -> np.ndarray:
    """numpy twin of :func:`peskin4`."""
    a = np.abs(np.asarray(r, dtype=float))
    inner = (3.0 - 2.0 * a + np.sqrt(np.clip(1.0 + 4.0 * a - 4.0 * a * a, 0.0, None))) / 8.0
    outer = (5.0 - 2.0 * a - np.sqrt(np.clip(-7.0 + 12.0 * a - 4.0 * a * a, 0.0, None))) / 8.0
    return np.where(a <= 1.0, inner, np.where(a <= 2.0, outer, 0.0))


def delta1d_np(kernel_id: int, r: np.ndarray) -> np.ndarray:
    """numpy twin of :func:`delta1d`."""
    if kernel_id == KERNEL_ROMA3:
        return roma3_np(r)
    if kernel_id == KERNEL_PESKIN4:
        return peskin4_np(r)
    raise ValueError(f"unknown delta kernel id {kernel_id}")
