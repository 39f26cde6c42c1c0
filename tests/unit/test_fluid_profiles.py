"""Fluid-phase plane profiles: fluid-fraction weights, second moments, shear stresses."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from saltation_cli.domain import Domain
from saltation_cli.grid import StaggeredGrid
from saltation_cli.kernels.plane_sums import NSUMS, plane_sums, plane_sums_ref
from saltation_cli.stats.profiles import SUMS, PlaneProfiles

NAMES = ["periodic", "periodic", "no_slip", "free_slip", "periodic", "periodic"]


def channel(cells=(6, 8, 4), lengths=(1.0, 2.0, 1.0)):
    return StaggeredGrid.from_names(cells, lengths, NAMES)


def test_solid_cells_do_not_count():
    """u = 1 in the fluid and 5 where the fraction of fluid is 0: the mean is 1 exactly;
    half-fluid cells count half."""
    grid = channel()
    vel = grid.new_velocity()
    vel[0] = 1.0
    fluid = np.ones(grid.cells)
    vel[0, 1:4, 1:3, 1:-1] = 5.0  # faces 1..3: their cell centres 2..3 see u = 5 only
    fluid[1:3, 0:2, :] = 0.0  # cells 2..3 (x) of the two lowest planes are solid
    prof = PlaneProfiles(grid.cells[1])
    prof.sample(grid, vel, fluid)
    m = prof.means()
    np.testing.assert_allclose(m["U"][2:], 1.0, rtol=0, atol=1e-15)
    u_c = 0.5 * (vel[0, 1:-1, 1:-1, 1:-1] + vel[0, :-2, 1:-1, 1:-1])
    expect = (fluid * u_c).sum(axis=(0, 2)) / fluid.sum(axis=(0, 2))
    np.testing.assert_allclose(m["U"], expect, rtol=1e-15)
    np.testing.assert_allclose(m["fluid_fraction"][:2], 4 / 6)
    np.testing.assert_allclose(m["fluid_fraction"][2:], 1.0)


def test_moments_and_stresses_of_known_fields():
    """U = a y plus fluctuations u' = +-0.2, v' = +-0.1 of the same sign in two samples:
    the rms, -u'v' = -0.02 and nu dU/dy = nu a are exact."""
    grid = channel(cells=(16, 8, 4))
    vel = grid.new_velocity()
    yc = grid.centres(1)
    a, nu = 3.0, 1.0e-3
    vel[0] = a * yc[None, :, None]  # u on its faces: uniform in x and z
    prof = PlaneProfiles(grid.cells[1])
    for sign in (1.0, -1.0):  # two samples with opposite u' and v': <u'v'> = +c
        v2 = vel.copy()
        v2[0, :, 1:-1, :] += sign * 0.2
        v2[1, :, :, :] += sign * 0.1
        prof.sample(grid, v2)
    m = prof.means(nu, grid.spacing[1])
    np.testing.assert_allclose(m["U"], a * yc[1:-1], rtol=1e-13)
    np.testing.assert_allclose(m["u_rms"], 0.2, rtol=1e-9)
    np.testing.assert_allclose(m["v_rms"], 0.1, rtol=1e-9)
    np.testing.assert_allclose(m["uv"], -0.02, rtol=1e-9)  # -<u'v'> = -(0.2 * 0.1)
    np.testing.assert_allclose(m["viscous_stress"], nu * a, rtol=1e-12)
    np.testing.assert_allclose(m["total_stress"], -0.02 + nu * a, rtol=1e-9)
    assert prof.samples == 2 and np.all(m["les_stress"] == 0.0)


@pytest.mark.parametrize("ghosts", [1, 2])
@pytest.mark.parametrize("weighted", [False, True])
@pytest.mark.parametrize("les", [False, True])
def test_plane_sums_kernel_equals_its_numpy_twin(ghosts, weighted, les):
    """The one-pass kernel's nine sums equal the whole-array formulation to rounding (the
    du/dy row with numpy.gradient's one-sided end rows included), and are the same to the
    bit on one thread and on two."""
    grid = channel(cells=(7, 9, 5))
    dom = Domain(grid, ghosts=ghosts)
    rng = np.random.default_rng(ghosts + 2 * weighted + 4 * les)
    vel = rng.standard_normal((3, *dom.shape)) + np.array([1.0, 0.0, 0.2])[:, None, None, None]
    weight = rng.uniform(0.0, 1.0, grid.cells) if weighted else None
    nu_t = rng.uniform(0.0, 2.0, dom.shape) if les else None
    dy = grid.spacing[1]
    want = plane_sums_ref(vel, ghosts, weight, nu_t, dy)
    dummy = np.zeros((1, 1, 1))
    threads = numba.get_num_threads()
    got = []
    try:
        for n in (1, 2):
            numba.set_num_threads(min(n, numba.config.NUMBA_NUM_THREADS))
            out = np.full((NSUMS, grid.cells[1]), np.nan)
            plane_sums(
                vel, ghosts, dummy if weight is None else weight, weighted,
                dummy if nu_t is None else nu_t, les, 1.0 / dy, out,
            )  # fmt: skip
            got.append(out)
    finally:
        numba.set_num_threads(threads)
    np.testing.assert_array_equal(got[0], got[1])
    scale = np.abs(want).max(axis=1, keepdims=True) + 1e-300
    assert np.all(np.abs(got[0] - want) <= 1e-13 * scale * 7 * 5)  # 35 terms a sum
    if not les:
        assert np.all(got[0][8] == 0.0)
    if not weighted:
        assert np.all(got[0][0] == 7 * 5)


def test_a_sample_adds_the_kernel_sums_of_the_domain():
    """PlaneProfiles.sample on a two-ghost domain adds the twin's sums (ghost width and
    the LES row taken from the domain and nu_t)."""
    grid = channel(cells=(6, 8, 4))
    dom = Domain(grid, ghosts=2)
    rng = np.random.default_rng(5)
    vel = rng.standard_normal((3, *dom.shape))
    nu_t = rng.uniform(0.0, 1.0, dom.shape)
    fluid = rng.uniform(0.0, 1.0, grid.cells)
    prof = PlaneProfiles(grid.cells[1])
    prof.sample(dom, vel, fluid, nu_t)
    prof.sample(dom, vel, fluid, nu_t)
    want = 2.0 * plane_sums_ref(vel, 2, fluid, nu_t, grid.spacing[1])
    for row, name in enumerate(SUMS):
        np.testing.assert_allclose(prof.sums[name], want[row], rtol=1e-13, atol=1e-13)
    assert prof.samples == 2 and prof.plane_cells == 6 * 4
