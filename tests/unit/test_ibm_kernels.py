"""IBM pieces: delta moment conditions, interpolation/spreading kernels against their numpy
twins and the identities they must keep, and the Lagrangian sphere markers.

The fields have ``G`` ghost layers (enough for every kernel of the registry): on a periodic
axis the interpolation reads the ghosts (:func:`_images` fills them with the periodic
images first) and the spreading writes into them (:func:`_fold` adds them to their owners,
as ``Halo.accumulate`` does in a run)."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest
from scipy.spatial import cKDTree

from saltation_cli.kernels import delta as dl
from saltation_cli.kernels.ibm import reference, slabs, stencils, transfer
from saltation_cli.particles.markers import buried_mask, default_marker_count, sphere_markers

KERNEL_IDS = [dl.KERNEL_ROMA3, dl.KERNEL_PESKIN4]
SQUARE_SUM = {dl.KERNEL_ROMA3: 0.5, dl.KERNEL_PESKIN4: 3.0 / 8.0}

CELLS = (10, 9, 8)
LENGTHS = np.array([1.0, 0.9, 1.2])
H = LENGTHS / np.array(CELLS)
INV_H = 1.0 / H
G = 3  # ghost layers: ghosts_for_kernel of the widest kernel (peskin4)
SHAPE = tuple(n + 2 * G for n in CELLS)
ALL_PERIODIC = np.array([True, True, True])
CHANNEL = np.array([True, False, True])


def _owner(n: int) -> np.ndarray:
    """The stored index each stored index of a periodic axis of n cells is the image of."""
    return (np.arange(n + 2 * G) - G) % n + G


def _images(field, periodic):
    """A copy of ``field`` (3-D, G ghosts) with the ghosts of its periodic axes filled."""
    out = np.array(field, dtype=float)
    for a in range(3):
        if periodic[a]:
            out = np.take(out, _owner(out.shape[a] - 2 * G), axis=a)
    return out


def _fold(field, periodic):
    """A copy of ``field`` with the ghosts of its periodic axes added to their owners and
    zeroed (the numpy twin of ``Halo.accumulate``)."""
    out = np.array(field, dtype=float)
    for a in range(3):
        if periodic[a]:
            n = out.shape[a] - 2 * G
            moved = np.moveaxis(out, a, 0)
            folded = np.zeros_like(moved)
            np.add.at(folded, _owner(n), moved)
            ghosts = np.r_[0:G, G + n : n + 2 * G]
            folded[ghosts] = 0.0
            out = np.moveaxis(folded, 0, a)
    return out


def _unknowns(periodic):
    """The grid inner product's entries: the unknowns on periodic axes, all else."""
    return tuple(slice(G, -G) if p else slice(None) for p in periodic)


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
    field = _images(field, periodic)
    reference.interpolate_face(field, c, x, INV_H, H, kid, periodic, LENGTHS, out)
    return out


def _spread(values, weights, c, x, kid, periodic):
    out = np.zeros(SHAPE)
    reference.spread_face(values, weights, c, x, INV_H, H, kid, periodic, LENGTHS, out)
    return out


def _position(c, a):
    """Coordinates of the stored indices of component c along axis a."""
    s = 0.0 if a == c else 0.5
    return (np.arange(SHAPE[a]) - (G - 1) - s) * H[a]


@pytest.mark.parametrize("kid", KERNEL_IDS)
@pytest.mark.parametrize("c", [0, 1, 2])
@pytest.mark.parametrize("periodic", [ALL_PERIODIC, CHANNEL], ids=["periodic", "channel"])
def test_numba_equals_numpy_twins(kid, c, periodic):
    rng = np.random.default_rng(2 + c)
    field = _images(rng.standard_normal(SHAPE), periodic)
    x = _markers(rng, 40, periodic)
    np.testing.assert_allclose(
        _interp(field, c, x, kid, periodic),
        reference.interpolate_face_ref(field, c, x, H, kid, periodic, LENGTHS),
        rtol=1e-13,
        atol=1e-13,
    )
    f, w = rng.standard_normal(len(x)), rng.uniform(0.5, 1.5, len(x)) * H.prod()
    ref = reference.spread_face_ref(f, w, c, x, H, kid, periodic, LENGTHS, np.zeros(SHAPE))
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
    raw = _spread(f, w, c, x, kid, ALL_PERIODIC)
    out = _fold(raw, ALL_PERIODIC)
    assert np.abs(raw[:G]).max() > 0.0  # markers at the seam reached into the ghosts
    interior = out[G:-G, G:-G, G:-G]
    assert interior.sum() == pytest.approx(out.sum(), rel=1e-14)  # ghosts folded away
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
    s = _fold(_spread(f, w, c, x, kid, periodic), periodic)
    # grid inner product: the unknowns on periodic axes, every stored entry otherwise
    sl = _unknowns(periodic)
    rhs = (u[sl] * s[sl]).sum() * H.prod()
    assert lhs == pytest.approx(rhs, rel=1e-12, abs=1e-12)


# --------------------------------------------------------- parallel (coloured) spreading
# Grids with x long enough for several x-slabs (slab width >= 2 * slab_reach = 6 cells);
# CELLS above (nx = 10) has a single slab and takes the serial fallback.

REGISTRY = sorted(dl.KERNELS.values())
WALL_X = np.array([False, True, True])
AXES = {"periodic": ALL_PERIODIC, "channel": CHANNEL, "wall-x": WALL_X}


class Box:
    """A grid of ``cells`` over ``lengths`` with the helpers of the tests above."""

    def __init__(self, cells, lengths=(2.0, 0.9, 0.8)):
        self.lengths = np.array(lengths, dtype=float)
        self.cells = tuple(cells)
        self.h = self.lengths / np.array(cells)
        self.inv_h = 1.0 / self.h
        self.shape = tuple(n + 2 * G for n in cells)

    def markers(self, rng, m, periodic, clustered=0):
        """Random markers (beyond the box on periodic axes, to wrap), a fifth of them within
        two cells of the x seam/ends, and ``clustered`` more in one narrow x band."""
        lo = np.where(periodic, -0.5 * self.lengths, 0.0)
        hi = np.where(periodic, 1.5 * self.lengths, self.lengths)
        x = rng.uniform(lo, hi, size=(m, 3))
        seam = rng.uniform(-2.0, 2.0, m // 5) * self.h[0]
        x[: m // 5, 0] = np.where(
            seam < 0.0, seam + (self.lengths[0] if not periodic[0] else 0.0), seam
        )
        if clustered:
            band = rng.uniform(0.40, 0.43, clustered) * self.lengths[0]
            y = rng.uniform(lo, hi, size=(clustered, 3))
            y[:, 0] = band
            x = np.concatenate([x, y])
            x = x[rng.permutation(len(x))]  # markers of one slab interleaved with others
        return x

    def spread(self, fn, f, w, c, x, kid, periodic, out=None):
        out = np.zeros(self.shape) if out is None else out.copy()
        fn(f, w, c, x, self.inv_h, self.h, kid, periodic, self.lengths, out)
        return out

    def interp(self, field, c, x, kid, periodic):
        out = np.empty(len(x))
        field = _images(field, periodic)
        reference.interpolate_face(
            field, c, x, self.inv_h, self.h, kid, periodic, self.lengths, out
        )
        return out


def _close(a, ref, rel=1e-12):
    scale = max(float(np.abs(ref).max()), 1e-300)
    np.testing.assert_allclose(a, ref, rtol=rel, atol=rel * scale)


@pytest.mark.parametrize("kid", REGISTRY)
def test_slab_layout(kid):
    reach = slabs.slab_reach(kid)
    assert reach >= math.ceil(dl.HALF_WIDTH[kid]) + 1
    for n in range(1, 200):
        for periodic in (True, False):
            nslab, span = slabs.slab_layout(n + 2, periodic, kid)
            assert span == (n if periodic else n + 2)
            if nslab < 2:  # serial fallback: too short for two slabs
                assert span < 4 * reach
                continue
            if periodic:
                assert nslab % 2 == 0  # slab 0 and the last one get different colours
            cell_slab = np.arange(span) * nslab // span
            widths = np.bincount(cell_slab, minlength=nslab)
            assert widths.min() >= 2 * reach and widths.max() - widths.min() <= 1


@pytest.mark.parametrize("axes", AXES)
def test_slab_sort_by_cell_or_in_storage_order(axes):
    """stencil_slabs: the same slabs either way; with by_cell each slab's markers by cell
    (x, then y, then z; ties in storage order), without it in storage order."""
    periodic = AXES[axes]
    box = Box((37, 7, 6))
    x = box.markers(np.random.default_rng(3), 400, periodic, clustered=200)
    kid = dl.KERNEL_ROMA3
    args = (np.ascontiguousarray(x), box.inv_h, kid, periodic, box.lengths)
    got = {}
    for by_cell in (True, False):
        order = np.empty(len(x), np.int64)
        start = np.zeros(box.shape[0] + 1, np.int64)
        nslab = slabs.stencil_slabs(*args, box.cells[0] + 2, order, start, by_cell)
        got[by_cell] = order, start[: nslab + 1].copy()
    (by_cell, start), (stored, start_s) = got[True], got[False]
    np.testing.assert_array_equal(start, start_s)
    assert len(start) > 3 and start[-1] == len(x)
    span = box.cells[0] + (0 if periodic[0] else 2)  # the slabs' x cells, as the kernel
    top = np.array([span + 1, *(np.floor(box.lengths[1:] / box.h[1:]) + 1)])
    cell = np.clip(np.floor(x / box.h), 0, top).astype(np.int64)
    for s in range(len(start) - 1):
        a, b = by_cell[start[s] : start[s + 1]], stored[start[s] : start[s + 1]]
        np.testing.assert_array_equal(np.sort(a), b)  # the same markers, b in storage order
        want = a[np.lexsort((a, cell[a, 2], cell[a, 1], cell[a, 0]))]
        np.testing.assert_array_equal(a, want)


@pytest.mark.parametrize("kid", REGISTRY)
@pytest.mark.parametrize("c", [0, 1, 2])
@pytest.mark.parametrize("axes", AXES)
def test_stencil_stays_within_the_slab_reach(kid, c, axes):
    """Every x-index a marker touches lies within slab_reach of its base cell (in the
    0-based unknowns on a periodic axis, continued into the ghosts; in the one-ghost stored
    indices on a wall axis): the colouring argument."""
    periodic = AXES[axes]
    box = Box((37, 9, 8))
    rng = np.random.default_rng(5 + c)
    x = box.markers(rng, 400, periodic)
    x[:20, 0] = np.arange(-10, 10) * 0.5 * box.h[0]  # exact faces and centres
    reach = slabs.slab_reach(kid)
    nslab, span = slabs.slab_layout(box.cells[0] + 2, bool(periodic[0]), kid)
    cell_slab = np.arange(span) * nslab // span
    idx, wts = np.empty(6, np.uint64), np.empty(6)
    stag = 0.0 if c == 0 else 0.5
    for xp in x[:, 0]:
        k = slabs.marker_cell(xp, stag, box.inv_h[0], periodic[0], box.lengths[0], span)
        assert 0 <= k < span
        cnt = stencils._axis_stencil(
            xp, stag, box.inv_h[0], kid, periodic[0], box.lengths[0], box.shape[0], G - 1,
            idx, wts,
        )  # fmt: skip
        touched = idx[:cnt].astype(np.int64)
        if periodic[0]:  # 0-based unknown index k + d, ghosts beyond the ends
            d = touched - G - k
            d[d > span // 2] -= span  # a base cell taken mod n at the high seam
            d[d < -(span // 2)] += span
        else:
            d = touched - (G - 1) - k
        assert np.all(np.abs(d) <= reach), (xp, k, touched)
        cells = np.flatnonzero(cell_slab == cell_slab[k])  # the marker's slab
        assert np.all((k + d >= cells[0] - reach) & (k + d <= cells[-1] + reach))


@pytest.mark.parametrize("kid", REGISTRY)
def test_axis_weights_equal_the_delta_function(kid):
    """The closed-form weights (one square root per axis) equal delta1d point by point."""
    rng = np.random.default_rng(9)
    n = 20
    q = np.concatenate([rng.uniform(2.0, 18.0, 300), np.arange(4.0, 16.0, 0.5)])
    idx, wts = np.empty(6, np.uint64), np.empty(6)
    for qq in q:
        cnt = stencils._axis_stencil(qq, 0.0, 1.0, kid, False, 1.0, n + 2, 0, idx, wts)
        dense = np.zeros(n + 2)
        dense[idx[:cnt].astype(np.int64)] = wts[:cnt]
        expected = np.array([dl.delta1d(kid, i - qq) for i in range(n + 2)])
        np.testing.assert_allclose(dense, expected, rtol=0.0, atol=2e-16)
        assert dense.sum() == pytest.approx(1.0, abs=1e-14)


@pytest.mark.parametrize("kid", REGISTRY)
@pytest.mark.parametrize("c", [0, 1, 2])
@pytest.mark.parametrize("axes", AXES)
@pytest.mark.parametrize("nx", [12, 18, 30, 37, 64])
def test_parallel_spread_equals_numpy_twin(kid, c, axes, nx):
    """Two slabs (nx = 12), odd counts cut to even (18, 30), uneven widths (37), many slabs;
    markers near the x seam/ends and one crowded slab."""
    periodic = AXES[axes]
    box = Box((nx, 7, 6))
    assert slabs.slab_layout(box.cells[0] + 2, bool(periodic[0]), kid)[0] >= 2  # not serial
    rng = np.random.default_rng(nx + 10 * c + 100 * kid)
    x = box.markers(rng, 60, periodic, clustered=120)
    f, w = rng.standard_normal(len(x)), rng.uniform(0.5, 1.5, len(x)) * box.h.prod()
    base = rng.standard_normal(box.shape)  # spreading adds into what is there
    ref = reference.spread_face_ref(f, w, c, x, box.h, kid, periodic, box.lengths, base.copy())
    _close(box.spread(reference.spread_face, f, w, c, x, kid, periodic, base), ref)
    _close(box.spread(reference.spread_face_serial, f, w, c, x, kid, periodic, base), ref)


@pytest.mark.parametrize("kid", REGISTRY)
@pytest.mark.parametrize("axes", AXES)
def test_parallel_spread_independent_of_thread_count(kid, axes):
    """Bit for bit the same sums with 1 and 2 threads (and from one call to the next)."""
    periodic = AXES[axes]
    box = Box((96, 12, 10), lengths=(3.0, 0.4, 0.3))
    rng = np.random.default_rng(31 + kid)
    x = box.markers(rng, 4000, periodic, clustered=3000)
    f, w = rng.standard_normal(len(x)), rng.uniform(0.5, 1.5, len(x)) * box.h.prod()
    base = rng.standard_normal(box.shape)
    threads = numba.get_num_threads()
    try:
        results = {}
        for n in (1, 2, 2):
            numba.set_num_threads(min(n, numba.config.NUMBA_NUM_THREADS))
            for c in range(3):
                out = box.spread(reference.spread_face, f, w, c, x, kid, periodic, base)
                if (c, n) in results:
                    np.testing.assert_array_equal(out, results[c, n])
                results[c, n] = out
    finally:
        numba.set_num_threads(threads)
    for c in range(3):
        np.testing.assert_array_equal(results[c, 1], results[c, 2])
        serial = box.spread(reference.spread_face_serial, f, w, c, x, kid, periodic, base)
        _close(results[c, 1] - base, serial - base)


@pytest.mark.parametrize("kid", REGISTRY)
@pytest.mark.parametrize("c", [0, 1, 2])
@pytest.mark.parametrize("axes", AXES)
def test_parallel_spread_is_adjoint_to_interpolation(kid, c, axes):
    periodic = AXES[axes]
    box = Box((40, 9, 8))
    rng = np.random.default_rng(41 + c)
    u = _images(rng.standard_normal(box.shape), periodic)
    x = box.markers(rng, 300, periodic, clustered=200)
    f, w = rng.standard_normal(len(x)), rng.uniform(0.5, 1.5, len(x)) * box.h.prod()
    np.testing.assert_allclose(
        box.interp(u, c, x, kid, periodic),
        reference.interpolate_face_ref(u, c, x, box.h, kid, periodic, box.lengths),
        rtol=1e-13,
        atol=1e-13,
    )
    lhs = (box.interp(u, c, x, kid, periodic) * f * w).sum()
    s = _fold(box.spread(reference.spread_face, f, w, c, x, kid, periodic), periodic)
    sl = _unknowns(periodic)
    rhs = (u[sl] * s[sl]).sum() * box.h.prod()
    assert lhs == pytest.approx(rhs, rel=1e-12, abs=1e-12)


def test_spread_without_markers_and_with_a_non_finite_one():
    box = Box((40, 9, 8))
    kid = dl.KERNEL_ROMA3
    base = np.random.default_rng(3).standard_normal(box.shape)
    none = np.zeros((0, 3))
    out = box.spread(reference.spread_face, np.zeros(0), np.zeros(0), 0, none, kid, CHANNEL, base)
    np.testing.assert_array_equal(out, base)
    x = np.array([[0.5, 0.4, 0.3], [np.nan, 0.4, 0.3], [0.7, np.inf, 0.3]])
    f, w = np.ones(3), np.full(3, box.h.prod())
    for periodic in (CHANNEL, WALL_X):
        out = box.spread(reference.spread_face, f, w, 0, x, kid, periodic)
        ref = reference.spread_face_ref(
            f[:1], w[:1], 0, x[:1], box.h, kid, periodic, box.lengths, 0 * out
        )
        _close(out, ref)  # the non-finite markers touch nothing
        assert np.all(box.interp(out, 0, x, kid, periodic)[1:] == 0.0)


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


# ----------------------------------------------------- precomputed stencils, fused kernels


def _stencils(box, x, kid, periodic, wrap=False):
    """Stencils and slab sort of markers x; ``wrap``: the periodic axes' indices wrapped
    into the unknowns (else they reach into the ghosts)."""
    m = len(x)
    w = stencils.stencil_width(kid)
    idx = np.zeros((m, 6, w), np.uint32)
    wts = np.zeros((m, 6, w))
    cnt = np.zeros((m, 6), np.uint8)
    shape = np.array(box.shape, np.int64)
    args = (np.ascontiguousarray(x), box.inv_h, kid, periodic, box.lengths)
    stencils.build_stencils(
        *args[:4], periodic & wrap, box.lengths, shape, G, idx, wts, cnt, 0
    )  # fmt: skip
    order = np.empty(m, np.int64)
    start = np.zeros(box.shape[0] + 1, np.int64)
    nslab = slabs.stencil_slabs(*args, box.cells[0] + 2, order, start, True)
    return idx, wts, cnt, order, start, nslab


@pytest.mark.parametrize("kid", REGISTRY)
@pytest.mark.parametrize("axes", AXES)
def test_built_stencils_equal_the_axis_stencils(kid, axes):
    """Rows 2a (face) and 2a + 1 (centre) hold the stencils of _axis_stencil (also the
    inline roma3 path, seams and walls)."""
    periodic = AXES[axes]
    box = Box((20, 9, 8))
    rng = np.random.default_rng(5 + kid)
    x = box.markers(rng, 200, periodic)
    idx, wts, cnt, *_ = _stencils(box, x, kid, periodic)
    ii = np.empty(stencils.MAXW, np.uint64)
    ww = np.empty(stencils.MAXW)
    for p in range(len(x)):
        for a in range(3):
            for s in range(2):
                n = stencils._axis_stencil(
                    x[p, a], 0.5 * s, box.inv_h[a], kid, periodic[a], box.lengths[a],
                    box.shape[a], G - 1, ii, ww,
                )  # fmt: skip
                dense = np.zeros(box.shape[a])
                np.add.at(dense, ii[:n].astype(np.int64), ww[:n])
                got = np.zeros(box.shape[a])
                r = 2 * a + s
                np.add.at(got, idx[p, r, : cnt[p, r]].astype(np.int64), wts[p, r, : cnt[p, r]])
                np.testing.assert_allclose(got, dense, rtol=1e-14, atol=1e-15)


@pytest.mark.parametrize("kid", REGISTRY)
@pytest.mark.parametrize("axes", AXES)
@pytest.mark.parametrize("nx", [6, 12, 37])
def test_fused_kernels_equal_the_numpy_twins(kid, axes, nx):
    """interpolate_slip: slip force and max slip of the three components; spread_stencils:
    the three components (and force_out, and the summed force), serial (nx = 6) or by slabs."""
    periodic = AXES[axes]
    box = Box((nx, 7, 6))
    rng = np.random.default_rng(nx + 7 * kid)
    x = box.markers(rng, 150, periodic, clustered=100)
    m = len(x)
    idx, wts, cnt, order, start, nslab = _stencils(box, x, kid, periodic)
    assert (nslab >= 2) == (nx >= 12)
    assert sorted(order) == list(range(m))
    vel = np.stack([_images(v, periodic) for v in rng.standard_normal((3, *box.shape))])
    target = rng.standard_normal((m, 3))
    inv_dt = 7.0
    force = np.empty((m, 3))
    chunk_max = np.zeros(-(-m // stencils.CHUNK))
    transfer.interpolate_slip(vel, idx, wts, cnt, target, inv_dt, force, chunk_max, order)
    u = np.stack(
        [
            reference.interpolate_face_ref(vel[c], c, x, box.h, kid, periodic, box.lengths)
            for c in range(3)
        ],
        axis=1,
    )
    _close(force, (target - u) * inv_dt)
    assert chunk_max.max() == pytest.approx(
        np.sqrt(((target - u) ** 2).sum(axis=1)).max(), rel=1e-12
    )
    w = rng.uniform(0.5, 1.5, m) * box.h.prod()
    dt = 0.3
    out = rng.standard_normal(vel.shape)
    total = rng.standard_normal((m, 3))
    v1, o1, t1 = vel.copy(), out.copy(), total.copy()
    transfer.spread_stencils(
        force, w, dt, idx, wts, cnt, box.inv_h, v1, o1, True, t1, order, start, nslab
    )
    _close(t1, total + force)
    for c in range(3):
        ref = reference.spread_face_ref(
            force[:, c] * dt, w, c, x, box.h, kid, periodic, box.lengths, vel[c].copy()
        )
        _close(v1[c], ref)
        ref = reference.spread_face_ref(
            force[:, c], w, c, x, box.h, kid, periodic, box.lengths, out[c].copy()
        )
        _close(o1[c], ref)
    # without force_out
    v2 = vel.copy()
    transfer.spread_stencils(
        force, w, dt, idx, wts, cnt, box.inv_h, v2, np.zeros((3, 1, 1, 1)), False, total.copy(),
        order, start, nslab,
    )  # fmt: skip
    np.testing.assert_array_equal(v2, v1)
    # adjoint: sum_l U_c F_c dV_l = sum_i u_c f_c dx dy dz
    s = np.zeros_like(vel)
    transfer.spread_stencils(
        force, w, 1.0, idx, wts, cnt, box.inv_h, s, np.zeros((3, 1, 1, 1)), False, total.copy(),
        order, start, nslab,
    )  # fmt: skip
    s = np.stack([_fold(sc, periodic) for sc in s])
    sl = (slice(None), *_unknowns(periodic))
    lhs = (u * force * w[:, None]).sum()
    rhs = (vel[sl] * s[sl]).sum() * box.h.prod()
    assert lhs == pytest.approx(rhs, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("kid", REGISTRY)
@pytest.mark.parametrize("axes", AXES)
@pytest.mark.parametrize("nx", [6, 12, 37])
def test_wrapped_stencils_touch_no_periodic_ghost(kid, axes, nx):
    """With the periodic axes wrapped, every index is an unknown's on those axes (the
    image's owner, with the same weights), the interpolation reads no ghost (nan there)
    and gives what the ghost stencils give on the filled images, and the spreading
    leaves the ghosts alone and equals the ghost stencils' folded into their owners (to
    rounding: the sums' order differs)."""
    periodic = AXES[axes]
    box = Box((nx, 7, 6))
    rng = np.random.default_rng(nx + 11 * kid)
    x = box.markers(rng, 150, periodic, clustered=100)
    m = len(x)
    ghost = _stencils(box, x, kid, periodic)
    wrapped = _stencils(box, x, kid, periodic, wrap=True)
    idx, wts, cnt, order, start, nslab = wrapped
    np.testing.assert_array_equal(wts, ghost[1])
    np.testing.assert_array_equal(cnt, ghost[2])
    for a in range(3):
        n = box.cells[a]
        for row in (2 * a, 2 * a + 1):
            used = np.arange(idx.shape[2])[None, :] < cnt[:, row, None]
            got, was = idx[:, row][used].astype(np.int64), ghost[0][:, row][used]
            if periodic[a]:
                assert np.all((got >= G) & (got < G + n))
                np.testing.assert_array_equal(got, _owner(n)[was])
            else:
                np.testing.assert_array_equal(got, was)
    vel = rng.standard_normal((3, *box.shape))
    holes = np.stack([_images(v, periodic) for v in vel])  # the images filled
    nan_ghosts = holes.copy()
    for a in range(3):
        if periodic[a]:
            sl = [slice(None)] * 4
            for ghosts in (slice(0, G), slice(G + box.cells[a], None)):
                sl[a + 1] = ghosts
                nan_ghosts[tuple(sl)] = np.nan
    target = rng.standard_normal((m, 3))
    f_w, f_g = np.empty((m, 3)), np.empty((m, 3))
    cm = np.zeros(-(-m // stencils.CHUNK))
    transfer.interpolate_slip(nan_ghosts, idx, wts, cnt, target, 7.0, f_w, cm, order)
    transfer.interpolate_slip(holes, *ghost[:3], target, 7.0, f_g, cm.copy(), ghost[3])
    _close(f_w, f_g)  # to rounding: a z row across the seam takes the general path's sum
    w = rng.uniform(0.5, 1.5, m) * box.h.prod()
    none = np.zeros((3, 1, 1, 1))
    v_w, g_part = nan_ghosts.copy(), np.zeros_like(holes)
    transfer.spread_stencils(
        f_w, w, 0.3, idx, wts, cnt, box.inv_h, v_w, none, False, np.zeros((m, 3)), order,
        start, nslab,
    )  # fmt: skip
    transfer.spread_stencils(
        f_w, w, 0.3, *ghost[:3], box.inv_h, g_part, none, False, np.zeros((m, 3)), *ghost[3:]
    )  # fmt: skip
    ghost_cells = np.isnan(nan_ghosts)
    assert np.all(np.isnan(v_w[ghost_cells]))  # untouched
    want = np.where(ghost_cells, 0.0, holes) + np.stack([_fold(g, periodic) for g in g_part])
    _close(np.where(ghost_cells, 0.0, v_w), want)


@pytest.mark.parametrize("kid", REGISTRY)
@pytest.mark.parametrize("axes", AXES)
@pytest.mark.parametrize("wrap", [False, True])
def test_fused_kernels_independent_of_thread_count(kid, axes, wrap):
    periodic = AXES[axes]
    box = Box((96, 12, 10), lengths=(3.0, 0.4, 0.3))
    rng = np.random.default_rng(77 + kid)
    x = box.markers(rng, 4000, periodic, clustered=3000)
    m = len(x)
    idx, wts, cnt, order, start, nslab = _stencils(box, x, kid, periodic, wrap)
    vel = rng.standard_normal((3, *box.shape))
    target = rng.standard_normal((m, 3))
    w = rng.uniform(0.5, 1.5, m) * box.h.prod()
    threads = numba.get_num_threads()
    results = []
    try:
        for n in (1, 2, 2):
            numba.set_num_threads(min(n, numba.config.NUMBA_NUM_THREADS))
            st = _stencils(box, x, kid, periodic, wrap)
            for a, b in zip(st, (idx, wts, cnt, order, start, nslab), strict=True):
                np.testing.assert_array_equal(a, b)
            force = np.empty((m, 3))
            cm = np.zeros(-(-m // stencils.CHUNK))
            transfer.interpolate_slip(vel, idx, wts, cnt, target, 3.0, force, cm, order)
            v, o, t = vel.copy(), np.zeros_like(vel), np.zeros((m, 3))
            transfer.spread_stencils(
                force, w, 0.1, idx, wts, cnt, box.inv_h, v, o, True, t, order, start, nslab
            )
            results.append((force, cm, v, o, t))
    finally:
        numba.set_num_threads(threads)
    for r in results[1:]:
        for a, b in zip(r, results[0], strict=True):
            np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("kid", REGISTRY)
@pytest.mark.parametrize("wrap", [False, True])
def test_refresh_markers_equals_positions_targets_and_stencils(kid, wrap):
    from saltation_cli.particles.ibm import MarkerSet, _wrap

    periodic = CHANNEL
    box = Box((24, 10, 12), lengths=(1.2, 0.5, 0.6))
    rng = np.random.default_rng(9)
    centres = rng.uniform([-0.1, 0.15, -0.1], [1.3, 0.35, 0.7], size=(5, 3))
    ms = MarkerSet.from_spheres(centres, np.full(5, 0.08), box.h[0])
    vel_p, om_p = rng.standard_normal((5, 3)), rng.standard_normal((5, 3))
    m, w = len(ms), stencils.stencil_width(kid)
    first = 37
    pos = np.zeros((m, 3))
    target = np.zeros((m, 3))
    idx, wts, cnt = np.zeros((m, 6, w), np.uint32), np.zeros((m, 6, w)), np.zeros((m, 6), np.uint8)
    stencils.refresh_markers(
        centres, vel_p, om_p, ms.owner, ms.offsets, first, box.inv_h, kid, periodic,
        periodic & wrap, box.lengths, np.array(box.shape, np.int64), G, pos, target, idx, wts,
        cnt,
    )  # fmt: skip
    want = _wrap(centres[ms.owner] + ms.offsets, box.lengths, periodic)
    np.testing.assert_allclose(pos[first:], want[first:], rtol=0, atol=1e-15)
    assert np.all(pos[:first] == 0.0)
    np.testing.assert_allclose(target[first:], ms.rigid_velocity(vel_p, om_p)[first:], atol=1e-14)
    ref = _stencils(box, pos, kid, periodic, wrap)
    np.testing.assert_array_equal(idx[first:], ref[0][first:])
    np.testing.assert_array_equal(wts[first:], ref[1][first:])
    np.testing.assert_array_equal(cnt[first:], ref[2][first:])
