"""Iterative direct forcing (particles/ibm.py): slip reduction over the sweeps, momentum
bookkeeping of the spread force, zero forcing for a sphere moving with the flow, and the
sign/symmetry of the IBM force and torque on the sphere. The fields live on domains of
``G`` ghost layers (enough for every delta kernel: the stencils reach into them)."""

from __future__ import annotations

import numpy as np
import pytest

from saltation_cli.domain import Domain
from saltation_cli.grid import StaggeredGrid
from saltation_cli.kernels import delta as dl
from saltation_cli.kernels.halo import NO_SLIP, PERIODIC
from saltation_cli.particles.ibm import MarkerSet, direct_forcing, hydrodynamic_load
from saltation_cli.particles.markers import buried_mask

N = 24
DX = 1.0 / N
DT = 1e-3
G = 3
GRID = Domain(StaggeredGrid((N, N, N), (1.0, 1.0, 1.0), (PERIODIC,) * 6), ghosts=G)
CENTRE = np.array([[0.5, 0.5, 0.5]])
#: walls at y = 0 and 1, periodic along x and z
CHANNEL = Domain(
    StaggeredGrid(
        (N, N, N), (1.0, 1.0, 1.0), (PERIODIC, PERIODIC, NO_SLIP, NO_SLIP, PERIODIC, PERIODIC)
    ),
    ghosts=G,
)  # on an x-face, a y- and z-centre of the u grid


def uniform_flow(u=(1.0, 0.0, 0.0), grid=GRID):
    vel = grid.new_velocity()
    for c in range(3):
        vel[c] = u[c]
    return vel


def fixed_sphere(diameter_cells, grid=GRID, centre=CENTRE):
    return MarkerSet.from_spheres(
        centre, [0.5 * diameter_cells * DX], DX, lengths=grid.lengths, periodic=grid.periodic
    )


@pytest.mark.parametrize("kid", sorted(dl.KERNELS.values()))
@pytest.mark.parametrize("diameter", [8, 12])
def test_slip_falls_over_sweeps(diameter, kid):
    ms = fixed_sphere(diameter)
    vel = uniform_flow()
    fo = np.zeros_like(vel)
    res = direct_forcing(vel, GRID, ms, np.zeros((len(ms), 3)), DT, 5, kid, fo)
    h = res.history
    assert h[0] == pytest.approx(1.0, abs=1e-12)  # partition of unity: U_l = 1
    assert h[1] < 0.7  # one sweep (Uhlmann 2005): roma3 ~0.51, peskin4 ~0.63
    assert np.all(np.diff(h) < 0.0)  # monotone over 1..5 sweeps
    # measured h[1]/h[5]: roma3 ~10.7 (D=8), ~9.9 (D=12); peskin4 ~6.1
    assert h[1] / h[5] > 5.0
    assert res.max_slip == h[-1]
    # the returned slip is that of the updated field
    res0 = direct_forcing(vel, GRID, ms, np.zeros((len(ms), 3)), DT, 0, kid, np.zeros_like(vel))
    assert res0.max_slip == pytest.approx(res.max_slip, rel=1e-12)


def test_marker_force_matches_fluid_change():
    """u_new - u_old == dt * force_out, and the per-marker forces add up over the sweeps."""
    ms = fixed_sphere(8)
    vel = uniform_flow()
    fo = np.zeros_like(vel)
    res = direct_forcing(vel, GRID, ms, np.zeros((len(ms), 3)), DT, 3, dl.KERNEL_ROMA3, fo)
    np.testing.assert_allclose(
        vel - 1.0 * (np.arange(3) == 0)[:, None, None, None], DT * fo, atol=1e-12
    )
    assert np.abs(res.marker_force[:, 1:]).max() == 0.0  # v = w = 0 = V: nothing to force


@pytest.mark.parametrize("kid", sorted(dl.KERNELS.values()))
def test_spread_momentum_bookkeeping(kid):
    rng = np.random.default_rng(3)
    ms = fixed_sphere(8, centre=np.array([[0.43, 0.61, 0.02]]))  # straddles a periodic edge
    vel = GRID.new_velocity()
    vel[:, G:-G, G:-G, G:-G] = rng.normal(size=(3, N, N, N))
    target = rng.normal(size=(len(ms), 3))
    fo = np.zeros_like(vel)
    res = direct_forcing(vel, GRID, ms, target, DT, 4, kid, fo)
    total_grid = fo[:, G:-G, G:-G, G:-G].sum(axis=(1, 2, 3)) * GRID.cell_volume
    total_markers = (res.marker_force * ms.weights[:, None]).sum(axis=0)
    np.testing.assert_allclose(total_grid, total_markers, rtol=1e-12)
    np.testing.assert_allclose(fo[:, :G], 0.0)  # periodic ghosts: accumulated, zero
    force, _ = hydrodynamic_load(res.marker_force, ms, len(CENTRE))
    np.testing.assert_allclose(force[0], -total_markers, rtol=1e-12)


def test_sphere_moving_with_the_flow_is_not_forced():
    u = (1.0, 0.3, -0.2)
    ms = fixed_sphere(12)
    vel = uniform_flow(u)
    fo = np.zeros_like(vel)
    target = np.tile(u, (len(ms), 1))
    res = direct_forcing(vel, GRID, ms, target, DT, 5, dl.KERNEL_ROMA3, fo)
    assert res.history.max() < 1e-13
    assert np.abs(fo).max() * DT < 1e-13
    np.testing.assert_allclose(
        vel[:, G:-G, G:-G, G:-G], uniform_flow(u)[:, G:-G, G:-G, G:-G], atol=1e-14
    )


def test_rigid_velocity_translation_and_rotation():
    ms = fixed_sphere(8)
    omega = np.array([[0.0, 0.0, 2.0]])
    v = ms.rigid_velocity([[1.0, 0.0, 0.0]], omega)
    np.testing.assert_allclose(v, np.array([1.0, 0.0, 0.0]) + np.cross(omega[0], ms.offsets))


def test_drag_sign_and_symmetric_torque():
    """Fixed sphere, fluid at +x: the force of the fluid on the sphere points along +x."""
    ms = fixed_sphere(8)
    vel = uniform_flow()
    res = direct_forcing(
        vel, GRID, ms, np.zeros((len(ms), 3)), DT, 5, dl.KERNEL_ROMA3, np.zeros_like(vel)
    )
    force, torque = hydrodynamic_load(res.marker_force, ms, len(CENTRE))
    r = 4 * DX
    assert force[0, 0] > 0.0
    assert np.abs(force[0, 1:]).max() < 1e-12 * force[0, 0]
    # Fibonacci lattice: symmetric only approximately
    assert np.abs(torque).max() < 1e-3 * force[0, 0] * r

    # exactly point-symmetric marker set (X, -X) about a symmetry point of the u grid
    half = ms.select(np.arange(len(ms)) < len(ms) // 2)
    offsets = np.concatenate([half.offsets, -half.offsets])
    sym = MarkerSet(
        CENTRE + offsets,
        np.concatenate([half.weights, half.weights]),
        np.zeros(len(offsets), np.int64),
        offsets,
    )
    vel = uniform_flow()
    res = direct_forcing(
        vel, GRID, sym, np.zeros((len(sym), 3)), DT, 5, dl.KERNEL_ROMA3, np.zeros_like(vel)
    )
    force, torque = hydrodynamic_load(res.marker_force, sym, len(CENTRE))
    assert force[0, 0] > 0.0
    assert np.abs(torque).max() < 1e-10 * force[0, 0] * r


def test_load_uses_the_minimum_image():
    """A sphere across the periodic x edge carries the same force and torque as inside."""
    inside = np.array([[0.5, 0.5, 0.5]])
    edge = np.array([[0.0, 0.5, 0.5]])  # same grid alignment, shifted by half the box
    loads = []
    for c in (inside, edge):
        ms = fixed_sphere(8, centre=c)
        vel = uniform_flow((1.0, 0.2, 0.0))
        target = ms.rigid_velocity([[0.0, 0.0, 0.0]], [[0.0, 0.0, 3.0]])
        res = direct_forcing(vel, GRID, ms, target, DT, 3, dl.KERNEL_ROMA3, np.zeros_like(vel))
        loads.append(hydrodynamic_load(res.marker_force, ms, len(c)))
    for a, b in zip(loads[0], loads[1], strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9 * np.abs(a).max())
    assert loads[0][1][0, 2] < 0.0  # spinning about +z in fluid: the fluid resists


def test_from_spheres_wrap_and_skip():
    grid = StaggeredGrid(
        (N, N, N), (1.0, 1.0, 1.0), (PERIODIC, PERIODIC, NO_SLIP, NO_SLIP, PERIODIC, PERIODIC)
    )
    centres = np.array([[0.02, 0.3, 0.5], [0.12, 0.3, 0.5]])
    radii = np.array([0.1, 0.1])
    full = MarkerSet.from_spheres(centres, radii, DX, lengths=grid.lengths, periodic=grid.periodic)
    assert full.positions[:, 0].min() >= 0.0 and full.positions[:, 0].max() < 1.0
    assert np.bincount(full.owner).tolist() == [len(full) // 2] * 2
    np.testing.assert_allclose(
        full.offsets,
        full.positions
        - centres[full.owner]
        - np.array([1.0, 0.0, 0.0]) * (full.positions[:, :1] > 0.5),
    )
    mask = buried_mask(
        centres,
        radii,
        full.positions,
        full.owner,
        wall_y=None,
        periodic=grid.periodic,
        lengths=grid.lengths,
    )
    assert 0 < mask.sum() < len(full)
    kept = MarkerSet.from_spheres(
        centres, radii, DX, skip=mask, lengths=grid.lengths, periodic=grid.periodic
    )
    assert len(kept) == len(full) - mask.sum()
    np.testing.assert_array_equal(kept.positions, full.positions[~mask])
    np.testing.assert_array_equal(kept.owner, full.owner[~mask])
    with pytest.raises(ValueError, match="skip"):
        MarkerSet.from_spheres(centres, radii, DX, skip=mask[:-1])


def test_slip_tolerance_stops_the_sweeps_early():
    ms = fixed_sphere(8)
    full = direct_forcing(uniform_flow(), GRID, ms, np.zeros((len(ms), 3)), DT, 8, dl.KERNEL_ROMA3)
    # a tolerance between the slips after sweeps 2 and 3 stops after exactly 3 sweeps
    tol = 0.5 * (full.history[2] + full.history[3])
    res = direct_forcing(
        uniform_flow(), GRID, ms, np.zeros((len(ms), 3)), DT, 8, dl.KERNEL_ROMA3, None, tol
    )
    assert len(res.history) == 4 and res.max_slip <= tol < res.history[2]
    np.testing.assert_array_equal(res.history, full.history[:4])


def _direct_forcing_by_components(vel, grid, ms, target, dt, sweeps, kid, force_out):
    """The forcing one component at a time with the single-component kernels (the
    algorithm before the fused kernels): the reference of the fused direct_forcing. The
    spreading goes into zeroed periodic ghosts, added to their owners after each sweep."""
    from saltation_cli.halo import Halo
    from saltation_cli.kernels.ibm.reference import interpolate_face, spread_face

    halo = Halo(grid)
    h = np.asarray(grid.spacing, dtype=float)
    per = np.asarray(grid.periodic, dtype=np.bool_)
    lengths = np.asarray(grid.lengths, dtype=float)
    pos = np.ascontiguousarray(ms.positions)
    u_l = np.empty((len(ms), 3))
    total = np.zeros((len(ms), 3))
    history = []
    halo.fill_velocity(vel)
    u_c = np.empty(len(ms))  # contiguous: the signature the other tests compile
    for s in range(sweeps + 1):
        for c in range(3):
            interpolate_face(vel[c], c, pos, 1.0 / h, h, kid, per, lengths, u_c)
            u_l[:, c] = u_c
        slip = target - u_l
        history.append(np.sqrt((slip * slip).sum(axis=1)).max())
        if s == sweeps:
            break
        halo.zero_periodic(vel)
        for c in range(3):
            f = slip[:, c] / dt
            total[:, c] += f
            spread_face(f, ms.weights, c, pos, 1.0 / h, h, kid, per, lengths, force_out[c])
            spread_face(f * dt, ms.weights, c, pos, 1.0 / h, h, kid, per, lengths, vel[c])
        halo.accumulate(vel)
        halo.fill_velocity(vel)
    halo.accumulate(force_out)
    return np.array(history), total


@pytest.mark.parametrize("kid", sorted(dl.KERNELS.values()))
def test_fused_forcing_equals_the_component_kernels(kid):
    """direct_forcing (precomputed stencils, fused kernels) against the per-component maps;
    with given stencils; measure_last=False: the same forcing, one history entry fewer."""
    from saltation_cli.particles.ibm import MarkerStencils

    grid = CHANNEL
    centres = np.array([[0.43, 0.5, 0.02], [0.8, 0.3, 0.6]])  # one across the z seam
    ms = MarkerSet.from_spheres(
        centres, [4 * DX, 3 * DX], DX, lengths=grid.lengths, periodic=grid.periodic
    )
    rng = np.random.default_rng(4)
    vel0 = grid.new_velocity()
    vel0[...] = rng.standard_normal(vel0.shape)
    target = 0.1 * rng.standard_normal((len(ms), 3))
    v_ref, fo_ref = vel0.copy(), np.zeros_like(vel0)
    hist, total = _direct_forcing_by_components(v_ref, grid, ms, target, DT, 3, kid, fo_ref)
    v, fo = vel0.copy(), np.zeros_like(vel0)
    res = direct_forcing(v, grid, ms, target, DT, 3, kid, fo)
    scale = np.abs(v_ref).max()
    np.testing.assert_allclose(v, v_ref, rtol=1e-12, atol=1e-12 * scale)
    np.testing.assert_allclose(fo, fo_ref, rtol=1e-12, atol=1e-12 * np.abs(fo_ref).max())
    np.testing.assert_allclose(
        res.marker_force, total, rtol=1e-12, atol=1e-12 * np.abs(total).max()
    )
    np.testing.assert_allclose(res.history, hist, rtol=1e-12)
    assert res.sweeps_done == 3
    st = MarkerStencils(grid, ms.positions, kid)
    v2 = vel0.copy()
    res2 = direct_forcing(v2, grid, ms, target, DT, 3, kid, stencils=st, measure_last=False)
    np.testing.assert_array_equal(v2, v)
    np.testing.assert_array_equal(res2.marker_force, res.marker_force)
    np.testing.assert_array_equal(res2.history, res.history[:-1])
    assert res2.max_slip == res.history[-2] and res2.sweeps_done == 3
    with pytest.raises(ValueError, match="stencils"):
        direct_forcing(v2, grid, ms, target, DT, 3, 1 - kid, stencils=st)


def test_forcing_independent_of_thread_count():
    import numba

    ms = fixed_sphere(12, centre=np.array([[0.43, 0.61, 0.02]]))
    rng = np.random.default_rng(8)
    vel0 = uniform_flow()
    vel0 += 0.1 * rng.standard_normal(vel0.shape)
    threads = numba.get_num_threads()
    out = []
    try:
        for n in (1, 2):
            numba.set_num_threads(min(n, numba.config.NUMBA_NUM_THREADS))
            v, fo = vel0.copy(), np.zeros_like(vel0)
            res = direct_forcing(v, GRID, ms, np.zeros((len(ms), 3)), DT, 3, dl.KERNEL_ROMA3, fo)
            out.append((v, fo, res.marker_force, res.history))
    finally:
        numba.set_num_threads(threads)
    for a, b in zip(out[0], out[1], strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("measure_last", [True, False])
def test_halo_band_gives_the_same_forcing(measure_last):
    """The forcing's halo work limited to the rows its stencils reach (``band``) gives
    the same field, forces and slips, to the bit, as the halo over every row."""
    from saltation_cli.particles.ibm import MarkerStencils

    grid = CHANNEL
    # low in the box, across the x and z seams: the band is the lower rows
    centres = np.array([[0.02, 0.15, 0.97], [0.5, 0.2, 0.5]])
    ms = MarkerSet.from_spheres(
        centres, [4 * DX, 3 * DX], DX, lengths=grid.lengths, periodic=grid.periodic
    )
    rng = np.random.default_rng(5)
    vel0 = grid.new_velocity()
    vel0[...] = rng.standard_normal(vel0.shape)
    target = 0.1 * rng.standard_normal((len(ms), 3))
    out = []
    for whole in (False, True):
        st = MarkerStencils(grid, ms.positions, dl.KERNEL_ROMA3)
        assert 0 < st.band[1] < grid.shape[1] // 2
        if whole:
            st.band = (0, grid.shape[1])
        v, fo = vel0.copy(), np.zeros_like(vel0)
        res = direct_forcing(
            v, grid, ms, target, DT, 3, dl.KERNEL_ROMA3, fo, stencils=st,
            measure_last=measure_last, full_halo=measure_last,
        )  # fmt: skip
        inner = grid.interior_of(v) if not measure_last else v
        out.append((inner, fo, res.marker_force, res.history))
    for a, b in zip(out[0], out[1], strict=True):
        np.testing.assert_array_equal(a, b)
