"""Coarse-to-fine refinement of the staggered velocity (LES spin-up field onto the DNS grid)."""

from __future__ import annotations

import numpy as np
import pytest

from saltation_cli.fluid.interpolate import (
    interpolate_velocity,
    refine_velocity,
    stencil_1d,
    tricubic_velocity,
    trilinear_refine,
    trilinear_refine_ref,
)
from saltation_cli.fluid.navier_stokes import FluidSolver
from saltation_cli.grid import StaggeredGrid
from saltation_cli.kernels.halo import fill_velocity_halo
from saltation_cli.kernels.operators import divergence_f2c

NAMES = {
    "periodic": ["periodic"] * 6,
    "open_channel": ["periodic", "periodic", "no_slip", "free_slip", "periodic", "periodic"],
    "closed_box": ["no_slip", "free_slip", "no_slip", "no_slip", "free_slip", "no_slip"],
}
LENGTHS = (1.0, 0.7, 0.9)


def grids(kind, coarse=(8, 6, 4), ratio=(2, 2, 2), lengths=LENGTHS):
    fine = tuple(n * r for n, r in zip(coarse, ratio, strict=True))
    return (
        StaggeredGrid.from_names(coarse, lengths, NAMES[kind]),
        StaggeredGrid.from_names(fine, lengths, NAMES[kind]),
    )


def random_velocity(grid, seed=0):
    vel = np.random.default_rng(seed).standard_normal((3, *grid.shape))
    fill_velocity_halo(vel, grid.faces)
    return vel


def positions(grid, c):
    """Stored coordinates of component c along the three axes (ghosts included)."""
    return [grid.faces_at(a) if a == c else grid.centres(a) for a in range(3)]


def unknowns(grid, vel, c):
    r = grid.unknown_ranges(c)
    return vel[c, r[0, 0] : r[0, 1], r[1, 0] : r[1, 1], r[2, 0] : r[2, 1]]


def divergence(grid, vel):
    vel = vel.copy()
    fill_velocity_halo(vel, grid.faces)  # the periodic images of the first cells' low faces
    out = np.zeros(grid.shape)
    divergence_f2c(vel, 1.0 / np.asarray(grid.spacing), 1.0, 1, out)
    return out[1:-1, 1:-1, 1:-1]


def relative_divergence(grid, vel):
    """max |div u| relative to max |u| / h."""
    return np.abs(divergence(grid, vel)).max() * min(grid.spacing) / np.abs(vel).max()


def kinetic_energy(grid, vel):
    return sum(float((unknowns(grid, vel, c) ** 2).sum()) * grid.cell_volume for c in range(3))


def pointwise_reference(coarse_grid, coarse_vel, fine_grid):
    """Independent per-point trilinear interpolation from the physical coordinates."""
    src = coarse_vel.copy()
    fill_velocity_halo(src, coarse_grid.faces)
    out = fine_grid.new_velocity()
    for c in range(3):
        xs = positions(coarse_grid, c)
        xf = positions(fine_grid, c)
        r = fine_grid.unknown_ranges(c)
        for i in range(r[0, 0], r[0, 1]):
            for j in range(r[1, 0], r[1, 1]):
                for k in range(r[2, 0], r[2, 1]):
                    base, wts = [], []
                    for a, idx in enumerate((i, j, k)):
                        x = xf[a][idx]
                        lo = min(int(np.searchsorted(xs[a], x, side="right")) - 1, len(xs[a]) - 2)
                        base.append(lo)
                        wts.append((x - xs[a][lo]) / (xs[a][lo + 1] - xs[a][lo]))
                    val = 0.0
                    for di in (0, 1):
                        for dj in (0, 1):
                            for dk in (0, 1):
                                w = (
                                    (wts[0] if di else 1 - wts[0])
                                    * (wts[1] if dj else 1 - wts[1])
                                    * (wts[2] if dk else 1 - wts[2])
                                )
                                val += w * src[c, base[0] + di, base[1] + dj, base[2] + dk]
                    out[c, i, j, k] = val
    return out


# -- 1. the trilinear step -----------------------------------------------------------------
@pytest.mark.parametrize("kind", sorted(NAMES))
@pytest.mark.parametrize("ratio", [(2, 2, 2), (3, 1, 2)])
def test_trilinear_reproduces_linear_fields(kind, ratio):
    coarse, fine = grids(kind, ratio=ratio)
    rng = np.random.default_rng(1)
    coef = rng.standard_normal((3, 4))  # per component: a + b x + c y + d z

    def linear(grid, c):
        x, y, z = np.meshgrid(*positions(grid, c), indexing="ij")
        return coef[c, 0] + coef[c, 1] * x + coef[c, 2] * y + coef[c, 3] * z

    vel = np.stack([linear(coarse, c) for c in range(3)])  # ghosts included, no halo fill
    got = interpolate_velocity(coarse, vel, fine, fill_coarse_halo=False)
    for c in range(3):
        expect = unknowns(fine, np.stack([linear(fine, d) for d in range(3)]), c)
        np.testing.assert_allclose(unknowns(fine, got, c), expect, rtol=0, atol=1e-13)


@pytest.mark.parametrize("kind", sorted(NAMES))
def test_trilinear_matches_pointwise_reference(kind):
    coarse, fine = grids(kind, coarse=(4, 3, 2), ratio=(2, 3, 1))
    vel = random_velocity(coarse, seed=2)
    got = interpolate_velocity(coarse, vel, fine)
    expect = pointwise_reference(coarse, vel, fine)
    for c in range(3):
        np.testing.assert_allclose(
            unknowns(fine, got, c), unknowns(fine, expect, c), rtol=0, atol=1e-13
        )


def test_stencil_1d_integer_positions():
    index, weight = stencil_1d(4, 2, staggered=True, lo=0, hi=9)  # faces 0..8 -> 0..4
    np.testing.assert_array_equal(index, [0, 0, 1, 1, 2, 2, 3, 3, 4])
    np.testing.assert_array_equal(weight, [0, 0.5, 0, 0.5, 0, 0.5, 0, 0.5, 0])
    index, weight = stencil_1d(4, 2, staggered=False, lo=1, hi=9)  # centres 1/4, 3/4, ...
    np.testing.assert_array_equal(index, [0, 1, 1, 2, 2, 3, 3, 4])
    np.testing.assert_array_equal(weight, [0.75, 0.25] * 4)
    index, weight = stencil_1d(4, 1, staggered=False, lo=1, hi=5)  # ratio 1: the identity
    np.testing.assert_array_equal(index, [1, 2, 3, 4])
    np.testing.assert_array_equal(weight, 0.0)


# -- 2. divergence-free after the projection -----------------------------------------------
@pytest.mark.parametrize("kind", ["periodic", "open_channel", "closed_box"])
def test_refined_field_is_divergence_free(kind):
    coarse, fine = grids(kind)
    vel = random_velocity(coarse, seed=3)
    assert relative_divergence(fine, interpolate_velocity(coarse, vel, fine)) > 1e-2
    out = refine_velocity(coarse, vel, fine)
    assert relative_divergence(fine, out) < 1e-10


def test_refine_with_given_solver_and_ratio_one_axis():
    coarse, fine = grids("open_channel", ratio=(2, 3, 1))
    solver = FluidSolver(fine, 1e-5)
    vel = random_velocity(coarse, seed=4)
    out = refine_velocity(coarse, vel, fine, solver=solver)
    assert relative_divergence(fine, out) < 1e-10
    with pytest.raises(ValueError, match="solver"):
        refine_velocity(coarse, vel, fine, solver=FluidSolver(coarse, 1.0))


# -- 3. kinetic energy of a resolved field -------------------------------------------------
def taylor_green_2d(grid, amplitude=1.0):
    vel = grid.new_velocity()
    kx, ky = 2 * np.pi / grid.lengths[0], 2 * np.pi / grid.lengths[1]
    x, y, _ = np.meshgrid(*positions(grid, 0), indexing="ij")
    vel[0] = amplitude * np.sin(kx * x) * np.cos(ky * y)
    x, y, _ = np.meshgrid(*positions(grid, 1), indexing="ij")
    vel[1] = -amplitude * kx / ky * np.cos(kx * x) * np.sin(ky * y)
    x, _, _ = np.meshgrid(*positions(grid, 2), indexing="ij")
    vel[2] = 0.1 * amplitude * np.sin(kx * x)  # uniform in z: divergence-free
    return vel


def test_energy_preserved_periodic():
    coarse, fine = grids("periodic", coarse=(48, 48, 4), lengths=(1.0, 1.0, 0.5))
    vel = taylor_green_2d(coarse)
    out = refine_velocity(coarse, vel, fine)
    ratio = kinetic_energy(fine, out) / kinetic_energy(coarse, vel)
    assert 0.99 < ratio <= 1.0 + 1e-12, ratio
    assert relative_divergence(fine, out) < 1e-10


def test_energy_preserved_open_channel():
    coarse, fine = grids("open_channel", coarse=(16, 16, 8), lengths=(2.0, 1.0, 1.0))
    vel = coarse.new_velocity()
    x, y, z = np.meshgrid(*positions(coarse, 0), indexing="ij")
    # no-slip at y = 0, zero gradient at y = 1; a weak x-z modulation
    vel[0] = np.sin(0.5 * np.pi * y) * (1.0 + 0.05 * np.cos(np.pi * x) * np.cos(2 * np.pi * z))
    out = refine_velocity(coarse, vel, fine)
    ratio = kinetic_energy(fine, out) / kinetic_energy(coarse, vel)
    assert 0.99 < ratio <= 1.0 + 1e-12, ratio
    assert relative_divergence(fine, out) < 1e-10


# -- 4. numba kernel against its numpy twin ------------------------------------------------
@pytest.mark.parametrize("kind", sorted(NAMES))
def test_kernel_matches_numpy_twin(kind):
    coarse, fine = grids(kind, ratio=(2, 1, 3))
    vel = random_velocity(coarse, seed=5)
    fast = interpolate_velocity(coarse, vel, fine, kernel=trilinear_refine)
    slow = interpolate_velocity(coarse, vel, fine, kernel=trilinear_refine_ref)
    np.testing.assert_allclose(fast, slow, rtol=0, atol=1e-14)


# -- 5. walls and uniform directions -------------------------------------------------------
@pytest.mark.parametrize("kind", ["open_channel", "closed_box"])
def test_wall_normal_faces_are_zero(kind):
    coarse, fine = grids(kind)
    vel = random_velocity(coarse, seed=6) + 1.0  # nonzero on the wall faces too
    out = refine_velocity(coarse, vel, fine)
    for axis in range(3):
        if fine.periodic[axis]:
            continue
        n = fine.cells[axis]
        for face in (0, n):
            assert np.all(np.take(out[axis], face, axis=axis) == 0.0)


def test_profile_uniform_in_periodic_directions_stays_uniform():
    coarse, fine = grids("open_channel")
    vel = coarse.new_velocity()
    y = coarse.centres(1)
    vel[0] = (y * (2.0 * coarse.lengths[1] - y))[None, :, None]  # parabolic, free-slip top
    vel[2] = (0.3 * y)[None, :, None]
    out = refine_velocity(coarse, vel, fine, method="linear")
    filled = vel.copy()
    fill_velocity_halo(filled, coarse.faces)
    for c in (0, 2):
        block = unknowns(fine, out, c)
        spread = np.abs(block - block[:1, :, :1]).max()
        assert spread < 1e-13 * np.abs(block).max()
        # the profile is the 1-D linear interpolation (with the wall ghosts) of the coarse one
        expect = np.interp(fine.centres(1)[1:-1], coarse.centres(1), filled[c, 1, :, 1])
        np.testing.assert_allclose(block[0, :, 0], expect, rtol=0, atol=1e-13)
    assert np.abs(out[1]).max() < 1e-13


def test_rejects_mismatched_grids():
    coarse, _ = grids("periodic")
    vel = coarse.new_velocity()
    with pytest.raises(ValueError, match="multiple"):
        refine_velocity(
            coarse, vel, StaggeredGrid.from_names((12, 12, 8), LENGTHS, NAMES["periodic"])
        )
    with pytest.raises(ValueError, match="faces"):
        refine_velocity(coarse, vel, grids("open_channel")[1])
    with pytest.raises(ValueError, match="lengths"):
        refine_velocity(coarse, vel, grids("periodic", lengths=(1.0, 1.0, 1.0))[1])


# -- 6. the tricubic default -----------------------------------------------------------------
def test_tricubic_reproduces_cubic_polynomials_away_from_walls():
    coarse, fine = grids("closed_box", coarse=(12, 12, 12), lengths=(1.0, 1.0, 1.0))
    vel = coarse.new_velocity()
    for c in range(3):
        x, y, z = np.meshgrid(*positions(coarse, c), indexing="ij")
        vel[c] = 1.0 + x**3 - 2.0 * x * y * z + 0.5 * y**2 * z + z**3 * (1 + c)
    out = tricubic_velocity(coarse, vel, fine)
    for c in range(3):
        x, y, z = np.meshgrid(*positions(fine, c), indexing="ij")
        exact = 1.0 + x**3 - 2.0 * x * y * z + 0.5 * y**2 * z + z**3 * (1 + c)
        inner = (slice(5, -5),) * 3  # stencils two coarse cells clear of the walls
        np.testing.assert_allclose(out[c][inner], exact[inner], rtol=0, atol=1e-12)


def test_tricubic_keeps_more_energy_of_a_marginal_mode_than_trilinear():
    """A Taylor-Green mode at 8 coarse cells per wavelength, refined 2x: the 4-point
    stencil damps it far less than the 2-point one (measured below)."""
    coarse, fine = grids("periodic", coarse=(8, 8, 4), lengths=(1.0, 1.0, 0.5))
    vel = taylor_green_2d(coarse)
    e0 = kinetic_energy(coarse, vel)
    linear = kinetic_energy(fine, refine_velocity(coarse, vel, fine, method="linear")) / e0
    cubic = kinetic_energy(fine, refine_velocity(coarse, vel, fine, method="cubic")) / e0
    assert cubic > 0.97 and cubic - linear > 0.03, (linear, cubic)


def test_tricubic_walls_and_divergence():
    for kind in ("open_channel", "closed_box"):
        coarse, fine = grids(kind)
        vel = random_velocity(coarse, seed=8) + 1.0
        out = refine_velocity(coarse, vel, fine, method="cubic")
        assert relative_divergence(fine, out) < 1e-10
        for axis in range(3):
            if not fine.periodic[axis]:
                for face in (0, fine.cells[axis]):
                    assert np.all(np.take(out[axis], face, axis=axis) == 0.0)


def test_unknown_method_is_refused():
    coarse, fine = grids("periodic")
    with pytest.raises(ValueError, match="cubic"):
        refine_velocity(coarse, coarse.new_velocity(), fine, method="spline")


@pytest.mark.parametrize("kind", ["open_channel", "closed_box"])
@pytest.mark.parametrize("g", [1, 2])
def test_tricubic_on_a_block_is_the_whole_grids_to_the_bit(kind, g):
    """A rank's block of the fine grid interpolated alone (the distributed LES-to-DNS
    step) holds the whole-grid interpolation's values at its unknowns, to the bit."""
    from saltation_cli.domain import Domain

    coarse, fine = grids(kind)
    vel = random_velocity(coarse, seed=3)
    whole = tricubic_velocity(coarse, vel, fine)
    for offset, cells in (
        ((0, 0, 0), (7, 12, 5)),
        ((7, 0, 5), (9, 12, 3)),
        ((3, 0, 2), (4, 12, 4)),
    ):
        dom = Domain(fine, ghosts=g, offset=offset, local_cells=cells)
        block = tricubic_velocity(coarse, vel, fine, domain=dom)
        assert block.shape == (3, *dom.shape)
        for c in range(3):
            lo, hi = dom.unknown_ranges(c).T
            if not fine.periodic[c] and offset[c] + cells[c] < fine.cells[c]:
                hi = hi.copy()
                hi[c] += 1  # a block's last face is an unknown unless it is the wall
            got = block[c, lo[0] : hi[0], lo[1] : hi[1], lo[2] : hi[2]]
            src = [
                slice(a - g + 1 + o, b - g + 1 + o) for a, b, o in zip(lo, hi, offset, strict=True)
            ]
            assert np.array_equal(got, whole[(c, *src)]), (c, offset)
