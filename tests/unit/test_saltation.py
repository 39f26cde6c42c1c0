"""Saltation-hop detection and statistics (saltation_cli.stats.saltation).

The synthetic trajectories are a particle bouncing on the floor y = 0: each flight is a
parabola with take-off velocity (u_i, v0_i) under gravity g at constant streamwise
velocity u_i, with v0_i = g N_i dt / 2 and N_i even, so that every bounce (y = 0) and every
apex falls exactly on a sample. Sample B_i (a bounce) holds the take-off state of flight i,
sample B_i - 1 the last descent state of the flight before, where the vertical velocity is
-v0 + g dt. Expected values follow analytically: λ = u_i N_i dt, t_s = N_i dt,
h = v0_i² / (2g), θ_out = atan2(v0_i, u_i), θ_in = atan2(v0_i - g dt, u_i) and
μ_d = -(u_i - u_{i-1}) / (v0_i + v0_{i-1} - g dt).
"""

from __future__ import annotations

import math

import h5py
import numpy as np
import pytest

from saltation_cli.stats.saltation import (
    HOP_QUANTITIES,
    PAPER_SOURCES,
    PAPER_TABLE_II,
    PAPER_TS_U_TAU_OVER_D,
    Hop,
    Trajectories,
    detect_hops,
    hop_statistics,
    read_trajectories,
    table_ii_rows,
    write_trajectories,
)

G = 9.81
DT = 1.0e-3
D = 1.0e-3
U_TAU = 0.02
WEIGHT = (2650.0 - 1000.0) * math.pi / 6.0 * D**3 * G


def bouncing(
    flights: list[tuple[int, float]],
    *,
    pre: tuple[int, float] = (40, 0.17),
    post: int = 10,
    force_levels: list[float] | None = None,
    force_before: list[bool] | None = None,
) -> tuple[Trajectories, list[int]]:
    """One particle bouncing on y = 0; returns the trajectories and the bounce samples.

    ``flights`` are (N_i, u_i) of the full flights; a descending half of a ``pre`` flight
    precedes the first bounce and ``post`` samples of a last flight (same as the final one)
    follow the last bounce. ``force_levels[j]`` (in submerged weights, default 3) is the
    vertical contact force at bounce j, sampled at B_j - 1 if ``force_before[j]`` else B_j.
    """
    n_pre, u_pre = pre
    segments = [(n_pre, u_pre), *flights, flights[-1]]
    bounces = [n_pre // 2]
    for n, _ in flights:
        bounces.append(bounces[-1] + n)
    n_samples = bounces[-1] + post + 1
    starts = [bounces[0] - n_pre, *bounces]  # take-off sample of every segment
    pos = np.zeros((n_samples, 3))
    vel = np.zeros((n_samples, 3))
    # streamwise position at each segment's take-off; x = 0 at the first bounce
    x_start = [-u_pre * n_pre * DT, 0.0]
    for n, u in flights:
        x_start.append(x_start[-1] + u * n * DT)
    seg = 0
    for i in range(n_samples):
        while seg + 1 < len(starts) and i >= starts[seg + 1]:
            seg += 1
        n, u = segments[seg]
        v0 = G * n * DT / 2.0
        t = (i - starts[seg]) * DT
        pos[i] = (x_start[seg] + u * t, v0 * t - 0.5 * G * t * t, 0.0)
        vel[i] = (u, v0 - G * t, 0.0)
    force = np.zeros((n_samples, 3))
    levels = force_levels or [3.0] * len(bounces)
    before = force_before or [False] * len(bounces)
    for b, level, side in zip(bounces, levels, before, strict=True):
        force[b - 1 if side else b, 1] = level * WEIGHT
    traj = Trajectories(
        time=np.arange(n_samples) * DT,
        ids=np.array([7]),
        position=pos[None],
        velocity=vel[None],
        contact_force=force[None],
        submerged_weight=np.array([WEIGHT]),
    )
    return traj, bounces


FLIGHTS = [(40, 0.15), (36, 0.14), (44, 0.12)]


def expected(flights: list[tuple[int, float]], pre: tuple[int, float]) -> list[dict]:
    out = []
    previous = pre
    for n, u in flights:
        v0 = G * n * DT / 2.0
        v0_prev = G * previous[0] * DT / 2.0
        out.append(
            {
                "length": u * n * DT,
                "duration": n * DT,
                "height": v0 * v0 / (2.0 * G),
                "velocity": u,
                "takeoff": math.degrees(math.atan2(v0, u)),
                "incidence": math.degrees(math.atan2(v0 - G * DT, u)),
                "mu_d": -(u - previous[1]) / (v0 + v0_prev - G * DT),
            }
        )
        previous = (n, u)
    return out


def test_ballistic_hops_exact():
    """Noise-free bounces: every hop quantity to 1e-9 relative."""
    pre = (40, 0.17)
    traj, bounces = bouncing(FLIGHTS, pre=pre, force_before=[False, True, False, True])
    hops = detect_hops(traj)
    assert len(hops) == len(FLIGHTS)
    for hop, exp, b0, b1 in zip(
        hops, expected(FLIGHTS, pre), bounces[:-1], bounces[1:], strict=True
    ):
        assert hop.particle_id == 7
        assert (hop.start_index, hop.end_index) == (b0, b1)
        assert hop.start_time == pytest.approx(b0 * DT, rel=1e-12)
        assert hop.end_time == pytest.approx(b1 * DT, rel=1e-12)
        assert hop.length == pytest.approx(exp["length"], rel=1e-9)
        assert hop.duration == pytest.approx(exp["duration"], rel=1e-9)
        assert hop.height == pytest.approx(exp["height"], rel=1e-9)
        assert hop.velocity == pytest.approx(exp["velocity"], rel=1e-9)
        assert hop.takeoff_angle_deg == pytest.approx(exp["takeoff"], rel=1e-9)
        assert hop.incidence_angle_deg == pytest.approx(exp["incidence"], rel=1e-9)
        assert hop.mu_d == pytest.approx(exp["mu_d"], rel=1e-9)
    assert all(h.mu_d > 0 for h in hops)  # the streamwise velocity drops at each bounce


def test_other_axes():
    """z up, x streamwise: the same hops after permuting the components."""
    traj, _ = bouncing(FLIGHTS)
    perm = [0, 2, 1]
    swapped = Trajectories(
        time=traj.time,
        ids=traj.ids,
        position=traj.position[..., perm],
        velocity=traj.velocity[..., perm],
        contact_force=traj.contact_force[..., perm],
        submerged_weight=traj.submerged_weight,
        vertical_axis=2,
        streamwise_axis=0,
    )
    assert detect_hops(swapped) == detect_hops(traj)


def test_noisy_statistics():
    """Gaussian noise (seed 1234) of 1e-5 m on positions and 1e-3 m/s on velocities.

    Thirty identical flights (N = 40, u = 0.15 m/s: λ = 6 mm, h = 1.96 mm, v0 = 0.196 m/s).
    Tolerances on the means: 2 % on λ/D and t_s u_τ/D, 5 % on h/D, 2 % on u_s/u_τ and
    2 degrees on θ_out and θ_in.
    """
    flights = [(40, 0.15)] * 30
    traj, _ = bouncing(flights, pre=(40, 0.15))
    rng = np.random.default_rng(1234)
    traj.position += rng.normal(0.0, 1e-5, traj.position.shape)
    traj.velocity += rng.normal(0.0, 1e-3, traj.velocity.shape)
    hops = detect_hops(traj)
    assert len(hops) == 30
    stats = hop_statistics(hops, D, U_TAU)
    exp = expected(flights[:1], (40, 0.15))[0]
    assert stats["count"] == 30
    assert stats["length_over_D"]["mean"] == pytest.approx(exp["length"] / D, rel=0.02)
    assert stats["duration_u_tau_over_D"]["mean"] == pytest.approx(
        exp["duration"] * U_TAU / D, rel=0.02
    )
    assert stats["height_over_D"]["mean"] == pytest.approx(exp["height"] / D, rel=0.05)
    assert stats["velocity_over_u_tau"]["mean"] == pytest.approx(exp["velocity"] / U_TAU, rel=0.02)
    assert stats["takeoff_angle_deg"]["mean"] == pytest.approx(exp["takeoff"], abs=2.0)
    assert stats["incidence_angle_deg"]["mean"] == pytest.approx(exp["incidence"], abs=2.0)


def test_force_threshold():
    """A bounce at 1.2 W starts no hop at threshold 1.5; without the criterion it does."""
    traj, bounces = bouncing(FLIGHTS, force_levels=[3.0, 1.2, 3.0, 3.0])
    hops = detect_hops(traj)
    assert [h.start_index for h in hops] == [bounces[0], bounces[2]]
    assert hops[0].end_index == bounces[1]  # the hop still ends at the weak bounce
    assert len(detect_hops(traj, threshold=1.1)) == 3
    assert len(detect_hops(traj, force_criterion=False)) == 3
    traj.contact_force[:] = np.nan
    with pytest.raises(ValueError, match="force_criterion=False"):
        detect_hops(traj)
    assert len(detect_hops(traj, force_criterion=False)) == 3


def test_round_trip(tmp_path):
    traj, _ = bouncing(FLIGHTS)
    traj.contact_force[0, :5] = np.nan
    path = write_trajectories(tmp_path / "traj.h5", traj)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["traj.h5"]
    back = read_trajectories(path)
    for name in ("time", "ids", "position", "velocity", "contact_force", "submerged_weight"):
        np.testing.assert_array_equal(getattr(back, name), getattr(traj, name))
    assert (back.vertical_axis, back.streamwise_axis) == (1, 0)
    with h5py.File(path, "r") as f:
        assert f["trajectories"].attrs["units"] == "SI"


def test_read_errors(tmp_path):
    traj, _ = bouncing(FLIGHTS)
    path = write_trajectories(tmp_path / "traj.h5", traj)
    with h5py.File(path, "a") as f:
        del f["trajectories/velocity"]
    with pytest.raises(ValueError, match="trajectories/velocity"):
        read_trajectories(path)
    path = write_trajectories(tmp_path / "traj.h5", traj)
    with h5py.File(path, "a") as f:
        del f["trajectories/submerged_weight"]
        f["trajectories/submerged_weight"] = np.ones(3)
    with pytest.raises(ValueError, match="submerged_weight"):
        read_trajectories(path)


def _hop(**kw) -> Hop:
    base = dict(particle_id=1, start_index=0, end_index=1, start_time=0.0, end_time=1.0)
    return Hop(**{**base, **kw})


def test_hop_statistics_known():
    hops = [
        _hop(
            length=4e-3,
            height=1e-3,
            duration=0.05,
            velocity=0.08,
            takeoff_angle_deg=30.0,
            incidence_angle_deg=20.0,
            mu_d=0.1,
        ),
        _hop(
            length=8e-3,
            height=2e-3,
            duration=0.15,
            velocity=0.04,
            takeoff_angle_deg=50.0,
            incidence_angle_deg=10.0,
            mu_d=math.nan,
        ),
    ]
    stats = hop_statistics(hops, D, U_TAU)
    assert stats["count"] == 2
    assert stats["length_over_D"] == pytest.approx({"mean": 6.0, "std": 2.0, "n": 2, "stderr": 2.0})
    assert stats["height_over_D"] == pytest.approx({"mean": 1.5, "std": 0.5, "n": 2, "stderr": 0.5})
    assert stats["velocity_over_u_tau"] == pytest.approx(
        {"mean": 3.0, "std": 1.0, "n": 2, "stderr": 1.0}
    )
    assert stats["duration_u_tau_over_D"] == pytest.approx(
        {"mean": 2.0, "std": 1.0, "n": 2, "stderr": 1.0}
    )
    assert stats["takeoff_angle_deg"] == pytest.approx(
        {"mean": 40.0, "std": 10.0, "n": 2, "stderr": 10.0}
    )
    assert stats["incidence_angle_deg"] == pytest.approx(
        {"mean": 15.0, "std": 5.0, "n": 2, "stderr": 5.0}
    )
    assert stats["mu_d"] == pytest.approx(
        {"mean": 0.1, "std": 0.0, "n": 1, "stderr": np.nan}, nan_ok=True
    )

    empty = hop_statistics([], D, U_TAU)
    assert empty["count"] == 0
    for name in HOP_QUANTITIES:
        assert math.isnan(empty[name]["mean"]) and math.isnan(empty[name]["std"])
        assert empty[name]["n"] == 0


def test_paper_table_and_rows():
    present = PAPER_TABLE_II["Ji et al. 2014"]
    assert present["lambda_s/D"] == (6.59, 2.71)
    assert present["theta_out_deg"] == (40.5, 24.1)
    assert present["theta_in_deg"] == (25.2, 9.19)
    assert PAPER_TABLE_II["Nino and Garcia 1998"]["theta_out_deg"] == (27.0, 14.5)
    assert PAPER_TS_U_TAU_OVER_D == 1.8
    traj, _ = bouncing(FLIGHTS)
    rows = table_ii_rows(hop_statistics(detect_hops(traj), D, U_TAU))
    by_quantity = {row["quantity"]: row for row in rows}
    assert set(by_quantity) == set(HOP_QUANTITIES)
    for row in rows:
        assert set(PAPER_SOURCES) <= set(row)
    ji = {q: by_quantity[q]["Ji et al. 2014"] for q in by_quantity}
    assert ji == {
        "length_over_D": "6.59 ± 2.71",
        "height_over_D": "0.86 ± 0.24",
        "velocity_over_u_tau": "3.61 ± 1.26",
        "duration_u_tau_over_D": "≈1.8",
        "takeoff_angle_deg": "40.5 ± 24.1",
        "incidence_angle_deg": "25.2 ± 9.19",
        "mu_d": "0.158 ± 0.148",
    }
    assert by_quantity["takeoff_angle_deg"]["Nino and Garcia 1998"] == "27.0 ± 14.5"
    assert by_quantity["length_over_D"]["Abbott and Francis 1977"] == "5.93"
    assert by_quantity["mu_d"]["Nino et al. 1994"] == "–"
    assert "4.26 (D = 0.9 mm)" in by_quantity["velocity_over_u_tau"]["Luque and van Beek 1976"]
    assert by_quantity["length_over_D"]["this_run_n"] == 3
