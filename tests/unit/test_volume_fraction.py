"""Solid volume fraction: sphere volume recovered, inside 1 and outside 0, periodic wrap."""

from __future__ import annotations

import math

import numpy as np
import pytest

from saltation_cli.grid import FREE_SLIP, NO_SLIP, PERIODIC, StaggeredGrid
from saltation_cli.particles.volume_fraction import solid_fraction

CHANNEL = (PERIODIC, PERIODIC, NO_SLIP, FREE_SLIP, PERIODIC, PERIODIC)


def volume_error(d_over_dx: int, seed: int = 0) -> float:
    """Relative error of the integrated fraction of a D = 1 sphere, off-grid centre."""
    n = 3 * d_over_dx
    grid = StaggeredGrid((n, n, n), (3.0, 3.0, 3.0), CHANNEL)
    centre = 1.5 + np.random.default_rng(seed).uniform(-0.3, 0.3, 3)
    alpha = solid_fraction(grid, centre[None, :], np.array([0.5]))
    inner = alpha[1:-1, 1:-1, 1:-1]
    assert inner.max() == 1.0 and inner.min() == 0.0
    assert np.all((inner >= 0) & (inner <= 1))
    return alpha.sum() * grid.cell_volume / (math.pi / 6) - 1.0


def test_sphere_volume_converges_at_second_order():
    errors = [abs(volume_error(d)) for d in (8, 16, 32)]
    assert errors[1] < 0.006  # 0.5 % at the paper's D/dx = 16
    assert errors[0] / errors[1] >= 3.6 and errors[1] / errors[2] >= 3.6


def test_centre_cells_are_solid_and_far_cells_fluid():
    grid = StaggeredGrid((32, 32, 32), (2.0, 2.0, 2.0), CHANNEL)
    alpha = solid_fraction(grid, np.array([[1.0, 1.0, 1.0]]), np.array([0.5]))
    assert alpha[16, 16, 16] == 1.0 and alpha[17, 17, 17] == 1.0
    assert alpha[2, 2, 2] == 0.0


def test_periodic_wrap_keeps_the_volume():
    grid = StaggeredGrid((32, 32, 32), (2.0, 2.0, 2.0), CHANNEL)
    inside = solid_fraction(grid, np.array([[1.0, 1.0, 1.0]]), np.array([0.5]))
    wrapped = solid_fraction(grid, np.array([[0.1, 1.0, 1.9]]), np.array([0.5]))
    assert wrapped.sum() == pytest.approx(inside.sum(), rel=1e-3)
    # a sphere cut by the bed wall keeps only its part inside the box
    cut = solid_fraction(grid, np.array([[1.0, 0.0, 1.0]]), np.array([0.5]))
    assert cut.sum() == pytest.approx(0.5 * inside.sum(), rel=0.02)


def test_sampled_overlap_recovers_the_sphere_volume():
    """Sub-sampled cut cells: measured |error| <= 3.7e-4 at 8^3 samples and D/dx = 8,
    <= 2.4e-5 at 16^3 (three off-grid centres), against 2 % for the level set."""
    grid = StaggeredGrid((24, 24, 24), (3.0, 3.0, 3.0), CHANNEL)
    for seed in range(3):
        centre = 1.5 + np.random.default_rng(seed).uniform(-0.3, 0.3, 3)
        errors = []
        for samples in (8, 16):
            alpha = solid_fraction(
                grid, centre[None, :], np.array([0.5]), method="sampled", samples=samples
            )
            assert np.all((alpha >= 0.0) & (alpha <= 1.0))
            errors.append(abs(alpha.sum() * grid.cell_volume / (math.pi / 6) - 1.0))
        assert errors[0] < 5e-4 and errors[1] < 5e-5
    with pytest.raises(ValueError, match="method"):
        solid_fraction(grid, centre[None, :], np.array([0.5]), method="exact")


@pytest.mark.parametrize("method", ["level_set", "sampled"])
def test_block_is_its_window_of_the_whole_grid(method):
    """A rank's block (``block=(offset, cells)``) holds its window of the whole grid's
    solid fraction, to the bit: touching spheres (the clip at 1), spheres across the
    periodic seams and across the block edges."""
    grid = StaggeredGrid((24, 12, 20), (2.4, 1.2, 2.0), CHANNEL)
    rng = np.random.default_rng(2)
    centres = rng.random((30, 3)) * [2.4, 1.2, 2.0]
    centres[:3] = [[0.05, 0.3, 1.0], [1.2, 0.6, 1.95], [1.25, 0.62, 1.9]]
    radii = rng.uniform(0.15, 0.3, 30)
    whole = solid_fraction(grid, centres, radii, method=method, samples=4)
    for offset, cells in (
        ((0, 0, 0), (24, 12, 20)),
        ((8, 0, 5), (7, 12, 9)),
        ((20, 0, 15), (4, 12, 5)),
    ):
        part = solid_fraction(grid, centres, radii, method=method, samples=4, block=(offset, cells))
        assert part.shape == tuple(n + 2 for n in cells)
        window = tuple(slice(1 + o, 1 + o + n) for o, n in zip(offset, cells, strict=True))
        np.testing.assert_array_equal(part[1:-1, 1:-1, 1:-1], whole[window])
        assert not part[0].any() and not part[-1].any()
