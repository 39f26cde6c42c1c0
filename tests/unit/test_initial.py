"""Initial fields: the laminar parabola, a divergence-free perturbed channel, a velocity file."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from saltation_cli.fluid import initial
from saltation_cli.fluid.navier_stokes import FluidSolver, bulk_velocity
from saltation_cli.grid import FREE_SLIP, NO_SLIP, PERIODIC, StaggeredGrid
from saltation_cli.kernels.operators import divergence_f2c

OPEN = (PERIODIC, PERIODIC, NO_SLIP, FREE_SLIP, PERIODIC, PERIODIC)
CLOSED = (PERIODIC, PERIODIC, NO_SLIP, NO_SLIP, PERIODIC, PERIODIC)


@pytest.mark.parametrize("faces", [OPEN, CLOSED])
def test_parabola_has_the_requested_bulk_velocity(faces):
    grid = StaggeredGrid((4, 64, 4), (1.0, 1.0, 1.0), faces)
    profile = initial.parabola(grid, 2.0)[1:-1]
    assert profile.mean() == pytest.approx(2.0, rel=1e-3)  # midpoint rule, O(dy^2)


def test_laminar_bulk_of_open_and_closed_channels():
    nu, f = 1e-3, 0.5
    open_ = StaggeredGrid((4, 8, 4), (1.0, 0.2, 1.0), OPEN)
    closed = StaggeredGrid((4, 8, 4), (1.0, 0.2, 1.0), CLOSED)
    assert initial.laminar_bulk(open_, nu, f) == pytest.approx(f * 0.2**2 / (3 * nu))
    assert initial.laminar_bulk(closed, nu, f) == pytest.approx(f * 0.2**2 / (12 * nu))


def test_turbulent_bulk_matches_moser_kim_mansour_at_re_tau_180():
    # MKM (1999): U_b+ = 15.7 at Re_tau = 178; the integrated log law gives 15.5
    assert initial.turbulent_bulk(1.0, 180.0, 1.0) == pytest.approx(15.7, rel=0.02)


def test_perturbed_channel_is_divergence_free_with_the_bulk_velocity():
    grid = StaggeredGrid((16, 16, 8), (2.0, 1.0, 1.0), CLOSED)
    solver = FluidSolver(grid, 1e-3)
    vel = initial.perturbed_channel(solver, 1.5, 0.1, np.random.default_rng(0))
    solver.halo.fill_velocity(vel)
    div = np.zeros(grid.shape)
    divergence_f2c(vel, solver.inv_h, 1.0, 1, div)
    assert np.abs(div).max() * min(grid.spacing) / np.abs(vel).max() < 1e-12
    assert bulk_velocity(grid, vel) == pytest.approx(1.5, rel=0.02)
    fluct = vel[1, 1:-1, 1:-1, 1:-1]
    assert 0.05 * 1.5 < fluct.std() < 0.2 * 1.5


def test_velocity_file_round_trip_and_shape_check(tmp_path):
    grid = StaggeredGrid((4, 6, 4), (1.0, 1.0, 1.0), CLOSED)
    vel = np.random.default_rng(1).random((3, *grid.shape))
    with h5py.File(tmp_path / "v.h5", "w") as f:
        f["fluid/velocity"] = vel
    np.testing.assert_array_equal(initial.read_velocity_file(tmp_path / "v.h5", grid), vel)
    other = StaggeredGrid((4, 8, 4), (1.0, 1.0, 1.0), CLOSED)
    with pytest.raises(ValueError, match="velocity shape"):
        initial.read_velocity_file(tmp_path / "v.h5", other)
