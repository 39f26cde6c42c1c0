"""The Domain and its halo: ghosts of any width, the conditions of kernels/halo.py at
width 1, and the reverse accumulation as the exact adjoint of the periodic fill."""

import itertools

import numpy as np
import pytest

from saltation_cli.domain import MIN_GHOSTS, Domain, ghosts_for_kernel
from saltation_cli.grid import FREE_SLIP, NO_SLIP, PERIODIC, StaggeredGrid
from saltation_cli.halo import Halo
from saltation_cli.kernels.delta import KERNELS, half_width
from saltation_cli.kernels.halo import (
    NEUMANN_SIGNS,
    WALL_ZERO_SIGNS,
    fill_scalar_halo,
    fill_velocity_halo,
)

CELLS = (6, 5, 4)
LENGTHS = (1.2, 1.0, 0.8)
FACES = [
    (PERIODIC,) * 6,
    (PERIODIC, PERIODIC, NO_SLIP, FREE_SLIP, PERIODIC, PERIODIC),
    (NO_SLIP, FREE_SLIP, NO_SLIP, NO_SLIP, PERIODIC, PERIODIC),
]


def _halo(faces, g):
    grid = StaggeredGrid(CELLS, LENGTHS, faces)
    dom = Domain(grid, ghosts=g) if g >= MIN_GHOSTS else None
    return grid, dom


@pytest.mark.parametrize("faces", FACES)
def test_width_one_is_the_kernels_halo(faces):
    grid = StaggeredGrid(CELLS, LENGTHS, faces)
    rng = np.random.default_rng(1)
    vel = rng.standard_normal((3, *grid.shape))
    p = rng.standard_normal(grid.shape)
    ref_vel, ref_p = vel.copy(), p.copy()
    fill_velocity_halo(ref_vel, faces)
    fill_scalar_halo(ref_p, faces, NEUMANN_SIGNS)
    halo = Halo(Domain(grid, ghosts=1))
    halo.fill_velocity(vel)
    halo.fill_scalar(p, NEUMANN_SIGNS)
    np.testing.assert_array_equal(vel, ref_vel)
    np.testing.assert_array_equal(p, ref_p)


@pytest.mark.parametrize("g", [2, 3])
@pytest.mark.parametrize("faces", FACES)
def test_ghosts_are_periodic_images_and_wall_mirrors(faces, g):
    _, dom = _halo(faces, g)
    rng = np.random.default_rng(2)
    vel = rng.standard_normal((3, *dom.shape))
    Halo(dom).fill_velocity(vel)
    nu_t = rng.standard_normal(dom.shape)
    Halo(dom).fill_scalar(nu_t, WALL_ZERO_SIGNS)
    for axis in range(3):
        n = CELLS[axis]
        stored = np.arange(n + 2 * g)
        low, high = faces[2 * axis], faces[2 * axis + 1]
        for c, f in [*enumerate(vel), (None, nu_t)]:
            f = np.moveaxis(f, axis, 0)
            if low == PERIODIC:
                owner = (stored - g) % n + g
                np.testing.assert_array_equal(f, f[owner])
            elif c == axis:  # normal velocity: zero on the wall faces, odd about them
                lo, hi = g - 1, g + n - 1
                assert not f[lo].any() and not f[hi].any()
                for k in range(1, g):
                    np.testing.assert_array_equal(f[lo - k], -f[lo + k])
                for k in range(1, g + 1):
                    np.testing.assert_array_equal(f[hi + k], -f[hi - k])
            else:  # mirrored: -interior on a no-slip wall, +interior on a free-slip one
                s_lo, s_hi = WALL_ZERO_SIGNS[low], WALL_ZERO_SIGNS[high]
                for k in range(g):
                    np.testing.assert_array_equal(f[g - 1 - k], s_lo * f[g + k])
                    np.testing.assert_array_equal(f[g + n + k], s_hi * f[g + n - 1 - k])


@pytest.mark.parametrize("g", [2, 3])
def test_accumulate_is_the_adjoint_of_the_periodic_fill(g):
    """sum over stored cells of fill(x) y == sum over the interior of x accumulate(y): what
    is spread into a ghost lands, once, on the cell that ghost stands for."""
    _, dom = _halo((PERIODIC,) * 6, g)
    halo = Halo(dom)
    rng = np.random.default_rng(3)
    x = np.zeros(dom.shape)
    x[dom.interior] = rng.standard_normal(CELLS)
    y = rng.standard_normal(dom.shape)
    fx = x.copy()
    halo.fill_scalar(fx, NEUMANN_SIGNS)
    ay = y.copy()
    halo.accumulate(ay)
    left = float(np.sum(fx * y))
    right = float(np.sum(x[dom.interior] * ay[dom.interior]))
    assert left == pytest.approx(right, rel=1e-13)
    assert not ay[:g].any() and not ay[-g:].any()  # ghosts zeroed
    assert float(ay.sum()) == pytest.approx(float(y.sum()), rel=1e-13)  # nothing lost


def test_a_ghost_corner_lands_on_its_owner():
    g = 2
    _, dom = _halo((PERIODIC,) * 6, g)
    f = dom.new_field()
    f[0, 1, g + CELLS[2] + 1] = 1.0  # x ghost 0, y ghost 1, z high ghost 1
    Halo(dom).accumulate(f)
    n = CELLS
    owner = (0 + n[0], 1 + n[1], g + 1)
    assert f[owner] == 1.0 and float(f.sum()) == 1.0


def test_domain_extents_and_coordinates():
    grid = StaggeredGrid(CELLS, LENGTHS, FACES[1])
    dom = Domain(grid, ghosts=3)
    assert dom.shape == tuple(n + 6 for n in CELLS)
    h = grid.spacing[0]
    np.testing.assert_allclose(dom.centres(0)[3], 0.5 * h)  # the first interior cell
    np.testing.assert_allclose(dom.faces_at(0)[2], 0.0)  # the low boundary face g - 1
    assert dom.interior_of(dom.new_velocity()).shape == (3, *CELLS)
    with pytest.raises(ValueError, match="ghosts"):
        Domain(grid, ghosts=0)
    with pytest.raises(ValueError, match="outside"):
        Domain(grid, offset=(4, 0, 0), local_cells=(3, 5, 4))


@pytest.mark.parametrize("name", sorted(KERNELS))
def test_ghost_width_covers_every_delta_kernel_stencil(name):
    """The stored faces a marker anywhere in the first or last cell touches (weight > 0)
    lie within the ghosts of ghosts_for_kernel."""
    kid = KERNELS[name]
    hw = half_width(kid)
    g = ghosts_for_kernel(hw)
    n = 8
    for x in itertools.chain(np.linspace(0.0, 1.0, 41)[:-1], np.linspace(n - 1, n, 41)[:-1]):
        for stag in (0.0, 0.5):  # faces at k, centres at k + 1/2 (cells of unit size)
            k = np.arange(-10, n + 10)
            touched = k[np.abs(k + stag - x) < hw]
            stored = touched + (g - 1 if stag == 0.0 else g)
            assert stored.min() >= 0 and stored.max() <= n + 2 * g - 1, (name, x, stag)


@pytest.mark.parametrize("faces", ["channel", "periodic"])
@pytest.mark.parametrize("band", [None, (1, 5)])
def test_accumulate_fill_is_accumulate_then_fill(faces, band):
    """Halo.accumulate_fill (the z axis's reverse and fill in one pass, z filled first)
    equals accumulate, then fill_velocity, to the bit; with a band, the rows outside it
    are left as they were (those the wall fill does not touch: 5..7 of 0..10)."""
    from saltation_cli.halo import Halo

    codes = (
        (PERIODIC, PERIODIC, NO_SLIP, FREE_SLIP, PERIODIC, PERIODIC)
        if faces == "channel"
        else (PERIODIC,) * 6
    )
    dom = Domain(StaggeredGrid((6, 7, 8), (1.0, 1.0, 1.0), codes), ghosts=2)
    halo = Halo(dom)
    rng = np.random.default_rng(3)
    vel = rng.standard_normal((3, *dom.shape))
    a, b = vel.copy(), vel.copy()
    halo.accumulate(a, band)
    halo.fill_velocity(a, band=band)
    halo.accumulate_fill(b, band)
    np.testing.assert_array_equal(a, b)
    if band is not None and faces == "channel":
        np.testing.assert_array_equal(b[:, :, 5:8], vel[:, :, 5:8])


@pytest.mark.parametrize("g", [1, 2, 3])
def test_walls_band_fills_only_the_walls_it_reaches(g):
    """fill_velocity(walls_band=...): a y wall whose ghosts or mirrored rows the band
    comes within a row of is refilled as a whole fill does, the other left as the x
    walls' fill (always whole) left it."""
    codes = (NO_SLIP, NO_SLIP, NO_SLIP, FREE_SLIP, PERIODIC, PERIODIC)
    dom = Domain(StaggeredGrid((6, 12, 5), (1.0, 1.0, 1.0), codes), ghosts=g)
    halo = Halo(dom)
    ny = dom.shape[1]
    rng = np.random.default_rng(4)
    vel = rng.standard_normal((3, *dom.shape))
    whole, x_only = vel.copy(), vel.copy()
    halo.fill_velocity(whole, (0, 1))
    halo.fill_velocity(x_only, (0,))
    low_rows = slice(0, 2 * g)  # the low wall's ghosts and mirrored rows
    high_rows = slice(ny - 2 * g - 1, ny)
    for band, low, high in (
        ((2 * g + 1, ny - 2 * g - 2), False, False),
        ((2 * g, 2 * g + 1), True, False),
        ((ny - 2 * g - 2, ny - 2 * g - 1), False, True),
        ((0, ny), True, True),
    ):
        got = vel.copy()
        halo.fill_velocity(got, (0, 1), walls_band=band)
        for rows, filled in ((low_rows, low), (high_rows, high)):
            ref = whole if filled else x_only
            np.testing.assert_array_equal(got[:, :, rows], ref[:, :, rows])
        middle = slice(2 * g, ny - 2 * g - 1)
        np.testing.assert_array_equal(got[:, :, middle], whole[:, :, middle])
