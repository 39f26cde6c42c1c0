"""Operator kernels against their numpy twins, and the discrete identities they must keep."""

from __future__ import annotations

import numpy as np
import pytest

from saltation_cli.grid import FREE_SLIP, NO_SLIP, PERIODIC, StaggeredGrid
from saltation_cli.kernels import operators as op
from saltation_cli.kernels import reference as ref
from saltation_cli.kernels.halo import WALL_ZERO_SIGNS, fill_scalar_halo, fill_velocity_halo

GRIDS = {
    "periodic": (PERIODIC,) * 6,
    "open_channel": (PERIODIC, PERIODIC, NO_SLIP, FREE_SLIP, PERIODIC, PERIODIC),
    "closed_box": (NO_SLIP, FREE_SLIP, NO_SLIP, NO_SLIP, FREE_SLIP, NO_SLIP),
}


def make(kind: str, cells=(8, 6, 5), lengths=(1.0, 0.7, 0.9), seed=0):
    grid = StaggeredGrid(cells, lengths, GRIDS[kind])
    rng = np.random.default_rng(seed)
    vel = rng.standard_normal((3, *grid.shape))
    fill_velocity_halo(vel, grid.faces)
    return grid, vel


def interior_mask(grid: StaggeredGrid, c: int) -> tuple[slice, ...]:
    """Slices of the unknowns of component c inside the interior block 1..n."""
    return tuple(slice(lo - 1, hi - 1) for lo, hi in grid.unknown_ranges(c))


def close(got, expect, rel=1e-12):
    """Equal to round-off relative to the field's magnitude."""
    np.testing.assert_allclose(got, expect, rtol=0, atol=rel * np.abs(expect).max())


def inv_h(grid):
    return 1.0 / np.asarray(grid.spacing)


@pytest.mark.parametrize("kind", GRIDS)
def test_momentum_rhs_matches_twin(kind):
    grid, vel = make(kind)
    nu = 0.37
    out = np.zeros_like(vel)
    op.momentum_rhs(vel, nu, inv_h(grid), grid.ranges(), out)
    expect = nu * ref.laplacian_reference(vel, grid.spacing) - ref.convection_reference(
        vel, grid.spacing
    )
    for c in range(3):
        m = interior_mask(grid, c)
        got = out[c][1:-1, 1:-1, 1:-1][m]
        close(got, expect[c][m])


@pytest.mark.parametrize("kind", GRIDS)
def test_les_rhs_matches_twin(kind):
    grid, vel = make(kind)
    nu = 0.21
    nu_t = np.random.default_rng(5).random(grid.shape)
    fill_scalar_halo(nu_t, grid.faces, WALL_ZERO_SIGNS)
    out = np.zeros_like(vel)
    rng = grid.ranges()
    op.momentum_rhs_les(vel, nu, nu_t, inv_h(grid), rng, out)
    expect = ref.stress_divergence_reference(vel, nu + nu_t, grid.spacing)
    expect -= ref.convection_reference(vel, grid.spacing)
    for c in range(3):
        m = interior_mask(grid, c)
        close(out[c][1:-1, 1:-1, 1:-1][m], expect[c][m])


@pytest.mark.parametrize("kind", GRIDS)
def test_divergence_and_gradient_match_twins(kind):
    grid, vel = make(kind)
    div = np.zeros(grid.shape)
    op.divergence_f2c(vel, inv_h(grid), 2.0, 1, div)
    assert not div[0].any() and not div[-1].any()  # ghosts not written
    close(div[1:-1, 1:-1, 1:-1], 2.0 * ref.divergence_reference(vel, grid.spacing))
    phi = np.random.default_rng(3).standard_normal(grid.shape)
    fill_scalar_halo(phi, grid.faces, (1.0, 1.0, 1.0))
    before = vel.copy()
    rng = grid.ranges()
    op.subtract_gradient_c2f(vel, phi, 0.5, inv_h(grid), rng)
    grad = ref.gradient_reference(phi, grid.spacing)
    for c in range(3):
        m = interior_mask(grid, c)
        change = (before[c] - vel[c])[1:-1, 1:-1, 1:-1][m]
        close(change, 0.5 * grad[c][m])


@pytest.mark.parametrize("where", [(1, 1, 1), (4, 3, 2), (8, 6, 5)])
def test_cfl_rate_is_nan_for_a_nan_anywhere(where):
    grid, vel = make("periodic")
    h = inv_h(grid)
    uc = 0.5 * np.abs(vel[0][1:-1, 1:-1, 1:-1] + vel[0][:-2, 1:-1, 1:-1]) * h[0]
    vc = 0.5 * np.abs(vel[1][1:-1, 1:-1, 1:-1] + vel[1][1:-1, :-2, 1:-1]) * h[1]
    wc = 0.5 * np.abs(vel[2][1:-1, 1:-1, 1:-1] + vel[2][1:-1, 1:-1, :-2]) * h[2]
    assert op.centre_cfl_rate(vel, h) == pytest.approx(float((uc + vc + wc).max()), rel=1e-14)
    vel[(1, *where)] = np.nan
    assert np.isnan(op.centre_cfl_rate(vel, h))


@pytest.mark.parametrize("kind", sorted(GRIDS))
def test_max_abs_components_over_the_unknowns_and_nan_sticky(kind):
    grid, vel = make(kind)
    rng = grid.ranges()
    expect = [
        np.abs(vel[c][tuple(slice(lo, hi) for lo, hi in grid.unknown_ranges(c))]).max()
        for c in range(3)
    ]
    assert list(op.max_abs_components(vel, rng)) == expect
    lo = grid.unknown_ranges(2)
    vel[2, lo[0][1] - 1, lo[1][0], lo[2][0]] = np.nan  # one NaN in w, not the last cell
    got = op.max_abs_components(vel, rng)
    assert np.isnan(got[2]) and list(got[:2]) == expect[:2]
