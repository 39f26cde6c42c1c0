"""The moving markers of a rank's block (kernels/ibm/layout.py) against the numpy layout
of the bed (parallel/ibm_mpi.py: markers_in_block, sorted_by_cell): the same markers, to
the bit, in the same order, with the rigid-body targets of np.cross."""

from __future__ import annotations

import numpy as np
import pytest

from saltation_cli.kernels.ibm.layout import place_markers, sorted_markers
from saltation_cli.parallel.ibm_mpi import markers_in_block, sorted_by_cell
from saltation_cli.particles.markers import sphere_markers

H = 0.1
CELLS = np.array([40, 20, 30])
LENGTHS = CELLS * H


@pytest.mark.parametrize("split", [(True, False, True), (True, False, False), (False,) * 3])
def test_kernel_layout_equals_the_numpy_layout(split):
    rng = np.random.default_rng(11)
    n = 25
    radii = np.where(rng.random(n) < 0.5, 0.4, 0.55)
    centres = rng.random((n, 3)) * LENGTHS
    centres[:4, 0] = [0.02, LENGTHS[0] - 0.03, 1.0, 2.0]  # across the periodic x seam
    centres[4, 0] = 1.0 + 1e-12  # on the block edge
    velocity = rng.standard_normal((n, 3))
    omega = rng.standard_normal((n, 3))
    ids = np.arange(n, dtype=np.int64) * 3 + 1
    periodic = np.array([True, False, True])
    split = np.array(split)
    low = np.where(split, [1.0, 0.0, 0.9], 0.0)
    high = np.where(split, [3.1, LENGTHS[1], 2.3], LENGTHS)
    stencil_lengths = np.where(split, high - low, LENGTHS)
    spheres = np.flatnonzero(rng.random(n) < 0.8).astype(np.int64)
    spheres = np.unique(np.concatenate([spheres, [0, 1, 4]]))
    # the numpy layout, sorted, and the targets as the coupling forms them
    radii_set = sorted(set(radii.tolist()))
    patterns = {r: sphere_markers(r, H) for r in radii_set}
    parts = [patterns[float(radii[s])] for s in spheres]
    ref = sorted_by_cell(
        markers_in_block(
            spheres, parts, centres, ids, periodic, LENGTHS, split, low, high, stencil_lengths
        ),
        np.full(3, H),
        CELLS,
    )
    owner_ref = np.searchsorted(ids, ref["ids"])
    target_ref = velocity[owner_ref] + np.cross(omega[owner_ref], ref["offsets"])
    # the kernels
    first = np.cumsum([0] + [len(patterns[r][1]) for r in radii_set]).astype(np.int64)
    offsets = np.ascontiguousarray(np.concatenate([patterns[r][0] for r in radii_set]))
    weights = np.concatenate([patterns[r][1] for r in radii_set])
    pattern = np.searchsorted(radii_set, radii).astype(np.int64)
    room = int(np.diff(first)[pattern[spheres]].sum())
    scratch = [np.empty((room, 3)), np.empty(room), np.empty((room, 3)),
               np.empty(room, np.int64), np.empty((room, 3)), np.empty(room, np.int64)]  # fmt: skip
    keys = CELLS.astype(np.int64) + 2
    m = place_markers(
        spheres, pattern, first, offsets, weights, centres, velocity, omega, periodic,
        LENGTHS.astype(float), split, low, high, np.nextafter(stencil_lengths, 0.0),
        np.full(3, H), keys, *scratch,
    )  # fmt: skip
    at = 7  # after some rows that stay as they are (the bed's)
    dst = [np.full((at + m, 3), -1.0), np.full(at + m, -1.0), np.full((at + m, 3), -1.0),
           np.full(at + m, -1, np.int64), np.full((at + m, 3), -1.0)]  # fmt: skip
    sorted_markers(m, scratch[5], *scratch[:5], at, *dst)
    assert m == len(ref["ids"]) and 0 < m < room if split.any() else m == room
    np.testing.assert_array_equal(dst[0][at:], ref["local"])
    np.testing.assert_array_equal(dst[1][at:], ref["weights"])
    np.testing.assert_array_equal(dst[2][at:], ref["offsets"])
    np.testing.assert_array_equal(dst[3][at:], owner_ref)
    np.testing.assert_array_equal(dst[4][at:], target_ref)
    assert np.all(dst[1][:at] == -1.0)


@pytest.mark.parametrize(
    "n, span", [(0, 5), (1, 5), (1000, 7), (5000, 10**9), (300, 2**40), (4000, 2**22)]
)
def test_stable_argsort_is_numpys(n, span):
    """The radix sort's permutation is numpy's stable one (ties in order, negative keys,
    one to three digits)."""
    from saltation_cli.kernels.ibm.layout import stable_argsort

    key = np.random.default_rng(n).integers(-span // 3, span, n).astype(np.int64)
    np.testing.assert_array_equal(stable_argsort(key), np.argsort(key, kind="stable"))
