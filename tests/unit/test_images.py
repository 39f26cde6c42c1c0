"""The particle set's halo: periodic images of the spheres (kernels/images.py), and the
kernels that use them give the same result for spheres across a periodic seam as for the
same spheres moved into the box."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from saltation_cli.grid import PERIODIC
from saltation_cli.kernels.images import image_capacity, periodic_images, sphere_copies
from saltation_cli.particles.dem import DEM
from saltation_cli.state import ParticleState
from tests.verification.test_dem import material

D, RHO = 1.0e-3, 2650.0


def images(centres, reach, lengths, periodic, with_self):
    n = len(centres)
    first = np.empty(n + 1, np.int64)
    offset = np.empty((image_capacity(n, periodic, with_self), 3))
    kernel = sphere_copies if with_self else periodic_images
    m = kernel(
        centres, np.arange(n), reach, np.asarray(lengths, float), np.asarray(periodic), first,
        offset,
    )  # fmt: skip
    assert m == first[-1] <= len(offset)
    return [{tuple(o) for o in offset[first[p] : first[p + 1]]} for p in range(n)]


@pytest.mark.parametrize("with_self", [False, True])
def test_images_are_the_shifts_whose_reach_crosses_a_periodic_face(with_self):
    """Brute force over every shift in {-L, 0, L} per periodic axis: an image exists
    exactly where the shifted sphere's reach overlaps the box on every shifted axis."""
    rng = np.random.default_rng(2)
    lengths, periodic = np.array([3.0, 1.0, 2.0]), np.array([True, False, True])
    centres = rng.random((300, 3)) * lengths
    centres[:4] = [[0.05, 0.5, 0.05], [2.99, 0.5, 1.99], [0.05, 0.02, 1.0], [1.5, 0.5, 1.0]]
    reach = rng.uniform(0.1, 0.3, 300)
    got = images(centres, reach, lengths, periodic, with_self)
    for p in range(300):
        want = set()
        for s in itertools.product(*[(0.0, 1.0, -1.0) if per else (0.0,) for per in periodic]):
            if not with_self and not any(s):
                continue
            x = centres[p] + np.array(s) * lengths
            near = all(
                s[a] == 0.0 or (x[a] - reach[p] < lengths[a] and x[a] + reach[p] >= 0.0)
                for a in range(3)
            )
            if near:
                want.add(tuple(np.array(s) * lengths))
        assert got[p] == want, p
    assert got[0] >= {(3.0, 0.0, 0.0), (0.0, 0.0, 2.0), (3.0, 0.0, 2.0)}  # a corner: three
    assert got[3] == ({(0.0, 0.0, 0.0)} if with_self else set())  # inside: none


def _collision(shift: float, steps: int = 400):
    """A sphere running at 0.5 m/s into one at rest along x, their centres at
    0.3 D +- 0.55 D + ``shift`` in a box periodic along x: at shift 0 they collide across
    the x seam (through the images), and the first is wrapped across it afterwards."""
    lengths = (8 * D, 4 * D, 4 * D)
    faces = (PERIODIC,) * 6
    x0 = 0.3 * D + shift
    state = ParticleState.from_arrays(
        [[x0 - 0.55 * D, 2 * D, 2 * D], [x0 + 0.55 * D, 2.2 * D, 2 * D]],
        D,
        RHO,
        velocity=[[0.5, 0.0, 0.01], [0.0, 0.0, 0.0]],
    )
    state.position[:, 0] %= lengths[0]
    dem = DEM(lengths, faces, material("linear", 0.7, 0.4), impact_speed=0.5)
    dem.initialize(state)
    h = dem.time_step(state)
    zero = np.zeros((2, 3))
    peak = 0.0
    for _ in range(steps):
        dem.advance(state, zero, zero, 4 * h, dt_dem=h)
        peak = max(peak, float(np.abs(state.contact_force).max()))
    return state, peak


def test_a_collision_across_the_seam_is_the_collision_inside_the_box():
    """The pair across the x seam (images, a wrap during the run) moves as the same pair
    moved by half the box into its middle, to round-off of the positions' offset."""
    seam, peak = _collision(0.0)
    inside, peak_inside = _collision(4 * D)
    assert peak > 0.0 and peak == pytest.approx(peak_inside, rel=1e-9)  # they collided
    dx = (seam.position[:, 0] + 4 * D - inside.position[:, 0] + 4 * D) % (8 * D) - 4 * D
    assert np.abs(dx).max() < 1e-14  # the seam pair + 4 D is the inside pair (1e-11 D)
    np.testing.assert_allclose(seam.position[:, 1:], inside.position[:, 1:], rtol=1e-12)
    for name in ("velocity", "omega", "contact_force", "contact_torque"):
        a, b = getattr(seam, name), getattr(inside, name)
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9 * np.abs(b).max(), err_msg=name)
    assert abs(seam.velocity[0, 0] - 0.5) > 0.3  # the collision changed the velocities
    assert seam.position[0, 0] < D  # wrapped from the far end of the box
