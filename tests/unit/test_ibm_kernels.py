"""IBM pieces: delta moment conditions, interpolation/spreading kernels against their numpy
twins and the identities they must keep, and the Lagrangian sphere markers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from saltation_cli.kernels import delta as dl
from saltation_cli.kernels import ibm
from saltation_cli.particles.markers import buried_mask, default_marker_count, sphere_markers

KERNEL_IDS = [dl.KERNEL_ROMA3, dl.KERNEL_PESKIN4]
SQUARE_SUM = {dl.KERNEL_ROMA3: 0.5, dl.KERNEL_PESKIN4: 3.0 / 8.0}

CELLS = (10, 9, 8)
LENGTHS = np.array([1.0, 0.9, 1.2])
H = LENGTHS / np.array(CELLS)
INV_H = 1.0 / H
SHAPE = tuple(n + 2 for n in CELLS)
ALL_PERIODIC = np.array([True, True, True])
CHANNEL = np.array([True, False, True])


# ------------------------------------------------------------------------- delta functions


@pytest.mark.parametrize("kid", KERNEL_IDS)
def test_delta_moments(kid):
    rng = np.random.default_rng(1)
    j = np.arange(-4, 5)
    for r in rng.uniform(-1.0, 1.0, 50):
        phi = np.array([dl.delta1d(kid, r - jj) for jj in j])
        assert phi.sum() == pytest.approx(1.0, abs=1e-14)
        assert ((r - j) * phi).sum() == pytest.approx(0.0, abs=1e-14)
        assert (phi * phi).sum() == pytest.approx(SQUARE_SUM[kid], abs=1e-14)


@pytest.mark.parametrize("kid", KERNEL_IDS)
def test_delta_support_continuity_and_twin(kid):
    hw = dl.HALF_WIDTH[kid]
    r = np.linspace(-3.0, 3.0, 1201)
    vals = np.array([dl.delta1d(kid, x) for x in r])
    np.testing.assert_allclose(vals, dl.delta1d_np(kid, r), atol=1e-15)
    assert np.all(vals[np.abs(r) >= hw] == 0.0)
    assert np.all(vals >= 0.0)
    # continuous at the branch points and at the edge of the support
    for b in (0.5, 1.0, 1.5, 2.0):
        if b <= hw:
            assert dl.delta1d(kid, b - 1e-12) == pytest.approx(dl.delta1d(kid, b + 1e-12), abs=1e-6)
    assert dl.half_width(kid) == hw


def test_delta_named_kernels():
    assert dl.roma3(0.0) == pytest.approx(2.0 / 3.0)
    assert dl.peskin4(0.0) == pytest.approx(0.5)
    assert dl.KERNELS == {"roma3": 0, "peskin4": 1}
    assert dl.delta1d(99, 0.0) == 0.0


# ------------------------------------------------------------------------ interp / spread


def _markers(rng, m, periodic, margin=0.0):
    """Random marker positions; on non-periodic axes kept `margin` away from the ends."""
    lo = np.where(periodic, -0.5 * LENGTHS, margin)  # periodic: include positions to wrap
    hi = np.where(periodic, 1.5 * LENGTHS, LENGTHS - margin)
    return rng.uniform(lo, hi, size=(m, 3))


def _interp(field, c, x, kid, periodic):
    out = np.empty(len(x))
    ibm.interpolate_face(field, c, x, INV_H, H, kid, periodic, LENGTHS, out)
    return out


def _spread(values, weights, c, x, kid, periodic):
    out = np.zeros(SHAPE)
    ibm.spread_face(values, weights, c, x, INV_H, H, kid, periodic, LENGTHS, out)
    return out


def _position(c, a):
    """Coordinates of the stored indices of component c along axis a."""
    s = 0.0 if a == c else 0.5
    return (np.arange(SHAPE[a]) - s) * H[a]


@pytest.mark.parametrize("kid", KERNEL_IDS)
@pytest.mark.parametrize("c", [0, 1, 2])
@pytest.mark.parametrize("periodic", [ALL_PERIODIC, CHANNEL], ids=["periodic", "channel"])
def test_numba_equals_numpy_twins(kid, c, periodic):
    rng = np.random.default_rng(2 + c)
    field = rng.standard_normal(SHAPE)
    x = _markers(rng, 40, periodic)
    np.testing.assert_allclose(
        _interp(field, c, x, kid, periodic),
        ibm.interpolate_face_ref(field, c, x, H, kid, periodic, LENGTHS),
        rtol=1e-13,
        atol=1e-13,
    )
    f, w = rng.standard_normal(len(x)), rng.uniform(0.5, 1.5, len(x)) * H.prod()
    ref = ibm.spread_face_ref(f, w, c, x, H, kid, periodic, LENGTHS, np.zeros(SHAPE))
    np.testing.assert_allclose(_spread(f, w, c, x, kid, periodic), ref, rtol=1e-13, atol=1e-12)


@pytest.mark.parametrize("kid", KERNEL_IDS)
@pytest.mark.parametrize("c", [0, 1, 2])
def test_interpolation_reproduces_linear_field(kid, c):
    """Exact for linear fields (first moment condition), stencils away from the ends."""
    g = np.array([0.7, -1.3, 2.1])
    xs = [_position(c, a) for a in range(3)]
    field = 0.4 + g[0] * xs[0][:, None, None] + g[1] * xs[1][None, :, None]
    field = field + g[2] * xs[2][None, None, :]
    rng = np.random.default_rng(7)
    margin = 2.5 * H  # stencil stays inside 1..n on every axis: no wrap, no clipping
    x = rng.uniform(margin, LENGTHS - margin, size=(30, 3))
    exact = 0.4 + x @ g
    for periodic in (ALL_PERIODIC, np.zeros(3, dtype=bool)):
        np.testing.assert_allclose(_interp(field, c, x, kid, periodic), exact, atol=1e-12)


@pytest.mark.parametrize("kid", KERNEL_IDS)
@pytest.mark.parametrize("c", [0, 1, 2])
def test_periodic_wraparound(kid, c):
    """A periodic field interpolates the same at X and X + L, also across the seam."""
    xs = [_position(c, a) for a in range(3)]
    k = 2.0 * np.pi / LENGTHS
    field = (
        np.sin(k[0] * xs[0])[:, None, None]
        * np.cos(k[1] * xs[1])[None, :, None]
        * np.cos(k[2] * xs[2] + 0.3)[None, None, :]
    )
    rng = np.random.default_rng(3)
    x = rng.uniform(0.0, 1.0, (20, 3)) * LENGTHS
    x[:5] = rng.uniform(-0.5, 0.5, (5, 3)) * H  # right at the seam
    shift = np.array([1.0, -2.0, 3.0]) * LENGTHS
    a = _interp(field, c, x, kid, ALL_PERIODIC)
    b = _interp(field, c, x + shift, kid, ALL_PERIODIC)
    np.testing.assert_allclose(a, b, atol=1e-12)
    # and approximates the smooth field (the delta smooths it by ~20 % on this grid)
    exact = np.sin(k[0] * x[:, 0]) * np.cos(k[1] * x[:, 1]) * np.cos(k[2] * x[:, 2] + 0.3)
    np.testing.assert_allclose(a, exact, atol=0.25)


@pytest.mark.parametrize("kid", KERNEL_IDS)
@pytest.mark.parametrize("c", [0, 1, 2])
def test_spreading_conserves_total_force(kid, c):
    rng = np.random.default_rng(11 + c)
    x = _markers(rng, 60, ALL_PERIODIC)
    f, w = rng.standard_normal(len(x)), rng.uniform(0.5, 1.5, len(x)) * H.prod()
    out = _spread(f, w, c, x, kid, ALL_PERIODIC)
    interior = out[1:-1, 1:-1, 1:-1]
    assert np.all(out[0] == 0.0) and np.all(out[:, -1] == 0.0)  # ghosts untouched
    assert interior.sum() * H.prod() == pytest.approx((f * w).sum(), rel=1e-12, abs=1e-14)


@pytest.mark.parametrize("kid", KERNEL_IDS)
@pytest.mark.parametrize("c", [0, 1, 2])
@pytest.mark.parametrize("periodic", [ALL_PERIODIC, CHANNEL], ids=["periodic", "channel"])
def test_interpolation_and_spreading_are_adjoint(kid, c, periodic):
    """<interp(u), F>_{dV_l} == <u, spread(F)>_{dx dy dz}, incl. markers near the walls."""
    rng = np.random.default_rng(21 + c)
    u = rng.standard_normal(SHAPE)
    x = _markers(rng, 50, periodic)
    f, w = rng.standard_normal(len(x)), rng.uniform(0.5, 1.5, len(x)) * H.prod()
    lhs = (_interp(u, c, x, kid, periodic) * f * w).sum()
    s = _spread(f, w, c, x, kid, periodic)
    # grid inner product: unknowns 1..n on periodic axes, every stored entry otherwise
    sl = tuple(slice(1, -1) if p else slice(None) for p in periodic)
    rhs = (u[sl] * s[sl]).sum() * H.prod()
    assert lhs == pytest.approx(rhs, rel=1e-12, abs=1e-12)


# --------------------------------------------------------------------------------- markers


def test_marker_count_default():
    assert default_marker_count(8.0, 1.0) == 805
    pts, w = sphere_markers(0.008, 0.001)
    assert pts.shape == (805, 3) and w.shape == (805,)
    assert sphere_markers(1.0, 0.1, count=100)[0].shape == (100, 3)


@pytest.mark.parametrize("retraction", [0.0, 0.3])
def test_markers_on_retracted_sphere_and_uniform(retraction):
    radius, dx = 0.8, 0.1
    pts, w = sphere_markers(radius, dx, retraction=retraction)
    r_m = radius - retraction * dx
    np.testing.assert_allclose(np.linalg.norm(pts, axis=1), r_m, rtol=1e-13)
    np.testing.assert_allclose(w, 4.0 * math.pi * r_m**2 * dx / len(pts), rtol=1e-13)
    d, _ = cKDTree(pts).query(pts, k=2)
    nn = d[:, 1]
    assert np.all(np.abs(nn / nn.mean() - 1.0) < 0.2)
    assert np.linalg.norm(pts.mean(axis=0)) < 1e-2 * r_m  # no bias to a hemisphere
    shell = sphere_markers(radius, dx, retraction=retraction, weight="shell")[1]
    assert shell.sum() == pytest.approx(math.pi * dx / 3.0 * (12.0 * r_m**2 + dx**2))


def test_sphere_markers_rejects_bad_input():
    with pytest.raises(ValueError):
        sphere_markers(0.1, 0.1, retraction=1.0)
    with pytest.raises(ValueError):
        sphere_markers(1.0, 0.1, weight="volume")


def test_buried_mask_neighbour_and_wall():
    lengths = np.array([4.0, 4.0, 4.0])
    radius, dx = 0.5, 0.1
    offs, _ = sphere_markers(radius, dx)
    # sphere 0 overlaps sphere 1 across the periodic x seam; sphere 2 cut by the bed
    centres = np.array([[0.1, 2.0, 2.0], [3.3, 2.0, 2.0], [2.0, 0.2, 2.0]])
    pos = np.concatenate([c + offs for c in centres])
    owner = np.repeat(np.arange(3), len(offs))
    mask = buried_mask(centres, np.full(3, radius), pos, owner, 0.0, (True, False, True), lengths)

    def inside_other(p, o):
        for q, cq in enumerate(centres):
            if q == o:
                continue
            d = p - cq
            d -= np.array([1, 0, 1]) * lengths * np.round(d / lengths)
            if d @ d < radius**2:
                return True
        return False

    expected = np.array([inside_other(p, o) or p[1] < 0.0 for p, o in zip(pos, owner, strict=True)])
    np.testing.assert_array_equal(mask, expected)
    assert mask[owner == 0].any() and mask[owner == 1].any()  # periodic overlap found
    assert mask[owner == 2].any() and not mask[owner == 2].all()  # bed cut found
    # without periodicity the spheres 0 and 1 are far apart
    far = buried_mask(centres, np.full(3, radius), pos, owner, None, (False,) * 3)
    assert not far[owner < 2].any()
