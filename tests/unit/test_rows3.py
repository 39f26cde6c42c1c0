"""The 4-lane row intrinsics of the fused IBM kernels against their plain twins."""

from __future__ import annotations

import numpy as np
from numba import njit

from saltation_cli.kernels.rows3 import add_rows, add_rows_ref, dot_rows, dot_rows_ref


@njit
def _dot(flat, o, w, z):
    return dot_rows(flat, (o[0], o[1], o[2], o[3], o[4]), (w[0], w[1], w[2], w[3], w[4]), z)


@njit
def _add(flat, o, w, z):
    add_rows(flat, (o[0], o[1], o[2], o[3], o[4]), (w[0], w[1], w[2], w[3], w[4]), z)


def _rows(rng):
    flat = rng.standard_normal(64)
    offsets = np.array([0, 9, 20, 33, 60], np.uint64)  # 60 + 3 is the last entry
    weights = rng.uniform(-1.0, 1.0, 5)
    z = tuple(rng.uniform(0.0, 1.0, 3))
    return flat, offsets, weights, z


def test_dot_rows_equals_its_twin_and_ignores_the_fourth_entry():
    flat, o, w, z = _rows(np.random.default_rng(0))
    got = _dot(flat, o, w, z)
    assert got == dot_rows_ref(flat, o, w, z)  # the same sums in the same order
    exact = sum(w[r] * z[q] * flat[int(o[r]) + q] for r in range(5) for q in range(3))
    assert abs(got - exact) < 1e-14
    flat[o + 3] = np.nan  # the entry after each row is loaded but never summed
    assert _dot(flat, o, w, z) == got


def test_add_rows_equals_its_twin_and_keeps_the_fourth_entry():
    flat, o, w, z = _rows(np.random.default_rng(1))
    flat[o + 3] = [np.nan, -0.0, np.inf, 1.5, -2.0]
    ref = flat.copy()
    add_rows_ref(ref, o, w, z)
    got = flat.copy()
    _add(got, o, w, z)
    np.testing.assert_array_equal(got, ref)  # bit for bit, nan and -0.0 kept
    assert np.signbit(got[int(o[1]) + 3])
