"""The forcing's sweeps fused into a wavefront over x-slabs (kernels/ibm/pipeline.py): the
schedule keeps every dependency of the sweeps one after the other, and the fused forcing
gives their field, forces and slips (to rounding), independently of the thread count."""

from __future__ import annotations

import numba
import numpy as np
import pytest

import saltation_cli.particles.ibm as ibm
from saltation_cli.domain import Domain
from saltation_cli.grid import StaggeredGrid
from saltation_cli.kernels import delta as dl
from saltation_cli.kernels.halo import FREE_SLIP, NO_SLIP, PERIODIC
from saltation_cli.kernels.ibm.pipeline import INTERP, SPREAD, fused_regions, fused_schedule
from saltation_cli.particles.ibm import MarkerSet, MarkerStencils, direct_forcing

H = 1.0 / 16
DT = 1e-3


def _ring(a: int, b: int, n: int) -> int:
    """Distance of slabs a and b on the periodic ring of n slabs."""
    d = abs(a - b) % n
    return min(d, n - d)


@pytest.mark.parametrize("nslab", [25, 26, 27, 32, 40, 53, 90])
@pytest.mark.parametrize("sweeps", [1, 2, 3, 5])
@pytest.mark.parametrize("last", [False, True])
def test_schedule_keeps_the_dependencies_of_the_sweeps(nslab, sweeps, last):
    """Every interpolation I_k(s) and spreading S_k(s) once; operations of different
    regions (or zones) of one phase on slabs at least 2 apart (they touch no common
    x-plane), but for interpolations of the first sweep (they only read); and, in the
    order the schedule runs them (phase 1, then phase 2; a region's list in order), for
    slabs at most 1 apart: I_k(s) after S_j(s') for j < k and before S_j(s') for j >= k:
    the sweeps one after the other (Jacobi), whatever the order within a sweep."""
    stages = sweeps + int(last)
    ops, first, nreg = fused_schedule(nslab, sweeps, stages)
    assert nreg == fused_regions(nslab, stages)
    most = nslab // (4 * stages + 1)  # regions of at least 4 S + 1 slabs
    assert nreg == (0 if most < 2 else 2 ** int(np.log2(most)))  # the largest power of 2
    if nreg == 0:
        assert len(ops) == 0
        return
    want = {(INTERP, k, s) for k in range(stages) for s in range(nslab)}
    want |= {(SPREAD, k, s) for k in range(sweeps) for s in range(nslab)}
    got = [tuple(int(v) for v in op) for op in ops]
    assert len(got) == len(want) and set(got) == want and first[-1] == len(ops)
    # (phase, list, position) of every operation
    where = {}
    for q in range(2 * nreg):
        for pos in range(first[q], first[q + 1]):
            where[got[pos]] = (q // nreg, q, pos)
    for a in got:
        for b in got:
            (pa, qa, ia), (pb, qb, ib) = where[a], where[b]
            near = _ring(a[2], b[2], nslab)
            if pa == pb and qa != qb:  # run concurrently: only reads may meet
                reads = a[0] == b[0] == INTERP and a[1] == b[1] == 0  # no wall refill
                assert near >= 2 or reads, (a, b)
                continue
            if a[0] == INTERP and b[0] == SPREAD and near <= 1:
                before = (pa, ia) < (pb, ib)
                assert before == (b[1] >= a[1]), (a, b)


def _channel(z_walls: bool) -> Domain:
    """A long channel (x periodic, walls in y: no-slip below, free-slip lid; z periodic or
    walled) with 34 x-slabs: two regions for 3 sweeps and the slip measured after them."""
    faces = (PERIODIC, PERIODIC, NO_SLIP, FREE_SLIP)
    faces += (NO_SLIP, FREE_SLIP) if z_walls else (PERIODIC, PERIODIC)
    cells = (208, 20, 16)
    grid = StaggeredGrid(cells, tuple(n * H for n in cells), faces)
    return Domain(grid, ghosts=ibm.ghost_layers(dl.KERNEL_PESKIN4))


def _spheres(grid: Domain, rng) -> MarkerSet:
    """Spheres on the bottom wall, under the lid, across the x seam and (a periodic z)
    across the z seam, their stencils into the wall ghosts."""
    lx, ly, lz = grid.lengths
    x = rng.uniform(0.0, lx, 14)
    x[:2] = (0.02 * lx, 0.99 * lx)
    y = np.where(np.arange(14) % 3 == 0, ly - 3.2 * H, 3.1 * H)
    z = rng.uniform(4 * H, lz - 4 * H, 14)
    z[3] = 0.01 * lz
    return MarkerSet.from_spheres(
        np.stack([x, y, z], axis=1), np.full(14, 3.0 * H), H,
        lengths=grid.lengths, periodic=grid.periodic,
    )  # fmt: skip


def _forcing(grid, ms, vel0, target, kid, sweeps, measure_last, full_halo, fused, **kw):
    fusable = ibm._fusable
    if not fused:
        ibm._fusable = lambda *a: False
    try:
        st = MarkerStencils(grid, ms.positions, kid)
        assert ibm._fusable(grid, st, sweeps, 0.0, measure_last, False) == fused
        v, fo = vel0.copy(), np.zeros_like(vel0)
        res = direct_forcing(
            v, grid, ms, target, DT, sweeps, kid, fo, stencils=st,
            measure_last=measure_last, full_halo=full_halo, **kw,
        )  # fmt: skip
    finally:
        ibm._fusable = fusable
    return v, fo, res


@pytest.mark.parametrize("kid", sorted(dl.KERNELS.values()))
@pytest.mark.parametrize("z_walls", [False, True])
@pytest.mark.parametrize("measure_last", [False, True])
def test_fused_forcing_equals_the_sweeps_one_after_the_other(kid, z_walls, measure_last):
    grid = _channel(z_walls)
    rng = np.random.default_rng(3 + kid + 2 * z_walls)
    ms = _spheres(grid, rng)
    vel0 = rng.standard_normal((3, *grid.shape))
    ibm.Halo(grid).fill_velocity(vel0)
    target = 0.3 * rng.standard_normal((len(ms), 3))
    runs = [
        _forcing(grid, ms, vel0, target, kid, 3, measure_last, measure_last, fused)
        for fused in (False, True)
    ]
    (v0, f0, r0), (v1, f1, r1) = runs
    scale = np.abs(v0).max()
    np.testing.assert_allclose(v1, v0, rtol=0, atol=1e-14 * scale)
    np.testing.assert_allclose(f1, f0, rtol=0, atol=1e-14 * np.abs(f0).max())
    np.testing.assert_allclose(
        r1.marker_force, r0.marker_force, rtol=0, atol=1e-14 * np.abs(r0.marker_force).max()
    )
    np.testing.assert_allclose(r1.history, r0.history, rtol=1e-13)
    assert r1.sweeps_done == r0.sweeps_done == 3 and len(r1.history) == 3 + measure_last
    assert r1.history[-1] < r1.history[0]  # the sweeps reduce the slip
    # the wall ghosts are filled as the halo fills them (the lid's and the z walls' too)
    w = v1.copy()
    ibm.Halo(grid).fill_velocity(w, (1, 2) if z_walls else (1,))
    np.testing.assert_array_equal(w, v1)


def test_fused_forcing_stops_where_the_slip_is_zero():
    """A field that already has the markers' velocities: no sweep is counted, as the
    sweeps one after the other stop at a zero slip."""
    grid = _channel(False)
    ms = _spheres(grid, np.random.default_rng(1))
    vel0 = np.zeros((3, *grid.shape))
    target = np.zeros((len(ms), 3))
    for fused in (False, True):
        v, _, res = _forcing(grid, ms, vel0, target, dl.KERNEL_ROMA3, 3, True, True, fused)
        assert res.sweeps_done == 0 and list(res.history) == [0.0]
        assert np.abs(v).max() == 0.0 and np.abs(res.marker_force).max() == 0.0


def test_fused_forcing_independent_of_thread_count():
    grid = _channel(False)
    rng = np.random.default_rng(9)
    ms = _spheres(grid, rng)
    vel0 = rng.standard_normal((3, *grid.shape))
    target = 0.3 * rng.standard_normal((len(ms), 3))
    threads = numba.get_num_threads()
    out = []
    try:
        for n in (1, 2):
            numba.set_num_threads(min(n, numba.config.NUMBA_NUM_THREADS))
            v, fo, res = _forcing(grid, ms, vel0, target, dl.KERNEL_ROMA3, 3, False, False, True)
            out.append((v, fo, res.marker_force, res.history))
    finally:
        numba.set_num_threads(threads)
    for a, b in zip(out[0], out[1], strict=True):
        np.testing.assert_array_equal(a, b)


def test_fused_forcing_taken_only_where_it_applies():
    """Not with a slip tolerance (the stop needs every marker's slip before any spreads),
    nor with too few slabs for two regions."""
    grid = _channel(False)
    ms = _spheres(grid, np.random.default_rng(2))
    st = MarkerStencils(grid, ms.positions, dl.KERNEL_ROMA3)
    assert st.nslab == 34
    assert ibm._fusable(grid, st, 3, 0.0, True, False)
    assert not ibm._fusable(grid, st, 3, 1e-3, False, False)
    assert not ibm._fusable(grid, st, 4, 0.0, True, False)  # 5 stages: 21 slabs a region
    assert not ibm._fusable(grid, st, 0, 0.0, True, False)
