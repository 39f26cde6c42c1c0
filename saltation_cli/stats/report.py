"""``saltate stats``: the paper's Section III from a run directory.

Reads what the statistics phases wrote (``stats/profiles_phaseN.csv``: fluid-phase plane
profiles; ``stats/particles_phaseN.csv``: binned particle profiles; the manifest's sediment
fluxes) and the particle histories (``particles.csv``), and derives:

- the rough-wall log-law fit U+ = (1/kappa) ln((y - yb)/ks) + 8.5 of the single-phase
  (and the two-phase) mean velocity (:mod:`saltation_cli.stats.loglaw`), over a y-range
  from the bed crest k to k + 0.6 (Ly - k) unless given;
- the velocity lags U1 - U2 (single- minus two-phase fluid) and U2 - Up (fluid minus
  particles) over Y = y - yb;
- the bed-load layer height: from P2 (y = yb) to the highest centre a moving sphere
  (faster than u_tau / 10) reached;
- the sediment flux phi both ways (integral of the flux density; sum of mean particle
  velocities), and phi(t) of the particle histories over the two-phase window with its
  batch-means standard error (:mod:`saltation_cli.stats.uncertainty`);
- the near-bed u_rms peaks, the two-phase fluid's share of the single-phase total
  shear stress at P1 and at its stress peak, and the omega_z D / u_tau plateau of the
  particles, and how stationary each window was (the bulk velocity's drift over it as a
  share of the body force) (:mod:`saltation_cli.stats.profile_metrics`);
- saltations (:mod:`saltation_cli.stats.saltation`) and their statistics beside the
  paper's Table II: the paper's rule (vertical velocity from - to +, upward contact
  force above ``threshold`` x the submerged weight at the start), and a hop height above
  ``min_height`` x D (default 0.1; 0 for the paper's rule alone), which keeps out grains
  rocking in their pockets (reported: the count under the paper's rule alone).

The statistics phase before the first ``release`` (or ``simulate``) phase is the
single-phase window, the last one after it the two-phase window. Wall units use the case's
friction velocity u_tau and viscosity nu; h = Ly - yb is the effective depth.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from saltation_cli.config.resolve import ResolvedCase
from saltation_cli.stats.loglaw import bed_shear_stress, fit_rough_log_law
from saltation_cli.stats.particle_profiles import sediment_flux_particles
from saltation_cli.stats.profile_metrics import bulk_drift, plateau, profile_peak, stress_share
from saltation_cli.stats.saltation import (
    HOP_QUANTITIES,
    Trajectories,
    detect_hops,
    hop_statistics,
    table_ii_rows,
)
from saltation_cli.stats.uncertainty import batch_means


class StatsError(ValueError):
    """The run directory has nothing to analyse (bad input: exit 2)."""


@dataclass
class RunAnalysis:
    """Everything ``saltate stats`` reports; ``summary`` is the JSON object."""

    summary: dict
    fluid_single: dict[str, np.ndarray] | None
    fluid_two: dict[str, np.ndarray] | None
    particles: dict[str, np.ndarray] | None
    trajectories: Trajectories | None
    hydro_force: np.ndarray | None
    hops: list = field(default_factory=list)
    table: list[dict] = field(default_factory=list)


def read_columns(path: Path) -> dict[str, np.ndarray]:
    """A CSV table of named float columns."""
    data = np.genfromtxt(path, delimiter=",", names=True)
    return {name: np.atleast_1d(data[name]).astype(float) for name in data.dtype.names}


def _windows(manifest: dict) -> tuple[dict | None, dict | None]:
    """(single-phase, two-phase) statistics entries of the manifest."""
    phases = manifest.get("phases", [])
    release = next((p["index"] for p in phases if p["kind"] in ("release", "simulate")), None)
    stats = [p for p in phases if "profiles" in p]
    single = [p for p in stats if release is None or p["index"] < release]
    two = [p for p in stats if release is not None and p["index"] >= release]
    return (single[-1] if single else None), (two[-1] if two else None)


def trajectories_from_csv(path: Path, rc: ResolvedCase, phase_min: int = 0):
    """The mobile spheres' histories of ``particles.csv`` (rows of phases >= phase_min)
    as :class:`Trajectories` plus the hydrodynamic force (P, T, 3); None without rows.
    Positions are unwrapped on periodic axes (a path crossing the box stays continuous).

    Samples repeated at a phase boundary (the same time twice) are kept once; only the
    times at which every sphere of the first sample has a row are used.
    """
    if not path.exists():
        return None, None
    cols = read_columns(path)
    keep = cols["phase"] >= phase_min
    if not keep.any():
        return None, None
    cols = {k: v[keep] for k, v in cols.items()}
    ids = np.unique(cols["id"]).astype(np.int64)

    n_p = len(ids)
    # rows by time, then id; a (time, id) repeated at a phase boundary kept once
    order = np.lexsort((cols["id"], cols["time"]))
    t_all, id_all = cols["time"][order], cols["id"][order]
    first = np.ones(len(order), bool)
    first[1:] = (t_all[1:] != t_all[:-1]) | (id_all[1:] != id_all[:-1])
    order, t_all = order[first], t_all[first]
    times, start, count = np.unique(t_all, return_index=True, return_counts=True)
    full = count == n_p  # every sphere has a row at that time
    if full.sum() < 2:
        return None, None
    index = order[start[full][None, :] + np.arange(n_p)[:, None]]  # (P, T), by id
    time = times[full]

    def stack(name):
        return np.stack([cols[f"{name}_{a}"][index] for a in "xyz"], axis=-1)

    position = stack("position")
    # continuous paths: undo the wrap into [0, L) on periodic axes
    names = rc.case.domain.boundaries.names()
    for axis in range(3):
        if names[2 * axis] == "periodic":
            length = float(rc.case.domain.lengths[axis])
            jumps = np.round(np.diff(position[:, :, axis], axis=1) / length)
            position[:, 1:, axis] -= length * np.cumsum(jumps, axis=1)
    mat = rc.case.particles.material
    g = float(np.linalg.norm(rc.case.gravity.acceleration))
    volume = np.pi * mat.diameter**3 / 6.0
    weight = abs(mat.density - rc.case.fluid.density) * volume * g
    traj = Trajectories(
        time=time,
        ids=ids,
        position=position,
        velocity=stack("velocity"),
        contact_force=stack("contact_force"),
        submerged_weight=np.full(n_p, weight),
    )
    return traj, stack("hydro_force")


def bed_crest(run_path: Path, rc: ResolvedCase) -> float | None:
    """The highest sphere top of the bed (``particles/bed.h5``) [m], or None."""
    path = run_path / "particles" / "bed.h5"
    if not path.exists():
        return None
    from saltation_cli.bed.sphere_file import read_sphere_file

    spheres = read_sphere_file(path)
    return float((spheres.position[:, 1] + 0.5 * spheres.diameter).max())


def analyse_run(
    run_path: Path,
    rc: ResolvedCase,
    *,
    loglaw_range: tuple[float, float] | None = None,
    threshold: float = 1.5,
    min_height: float = 0.1,
) -> RunAnalysis:
    """The statistics of a run directory (see the module notes)."""
    run_path = Path(run_path)
    manifest = json.loads((run_path / "manifest.json").read_text(encoding="utf-8"))
    single, two = _windows(manifest)
    if single is None and two is None:
        raise StatsError(
            f"{run_path}: no statistics phase has written profiles yet (a 'statistics'"
            " phase with output.statistics)"
        )
    case = rc.case
    u_tau = rc.scales.u_tau
    if not u_tau:
        raise StatsError("the case has no friction velocity (a driven channel is needed)")
    height = float(case.domain.lengths[1])
    mat = case.particles.material if case.particles is not None else None
    diameter = mat.diameter if mat is not None else None
    fluid1 = read_columns(run_path / single["profiles"]) if single else None
    fluid2 = read_columns(run_path / two["profiles"]) if two else None
    parts = None
    if two and "particle_profiles" in two:
        parts = read_columns(run_path / two["particle_profiles"])
    crest = bed_crest(run_path, rc)
    k = crest if crest is not None else 0.0
    if loglaw_range is None:
        loglaw_range = (k, k + 0.6 * (height - k))
    summary: dict = {"run": str(run_path), "u_tau": u_tau, "crest_height": crest}

    def fit(prof):
        f = fit_rough_log_law(
            prof["y"], prof["U"], u_tau, y_min=loglaw_range[0], y_max=loglaw_range[1]
        )
        return f

    base = fluid1 if fluid1 is not None else fluid2
    law = fit(base)
    yb = law.yb
    summary["loglaw"] = {**law.as_dict(), "u_tau": u_tau, "fitted_on": "single-phase"
                         if fluid1 is not None else "two-phase"}  # fmt: skip
    if fluid1 is not None and fluid2 is not None:
        law2 = fit(fluid2)
        summary["loglaw_two_phase"] = {**law2.as_dict(), "u_tau": u_tau}
        summary["velocity_lag_max_over_u_tau"] = float(
            np.max(np.abs(fluid1["U"] - fluid2["U"])) / u_tau
        )
    summary["effective_depth"] = height - yb
    # the bed shear stress: the fluid's total shear stress at the effective bed
    tau_b = bed_shear_stress(base["total_stress"], base["y"], yb)
    summary["bed_shear_stress"] = case.fluid.density * tau_b  # [Pa]
    summary["u_tau_at_yb"] = float(np.sqrt(max(tau_b, 0.0)))
    summary.update(_profile_features(fluid1, fluid2, parts, u_tau, yb, k, height - yb, diameter))
    summary["stationarity"] = _stationarity(run_path, case, single, two)
    traj, hydro = (None, None)
    hops, table = [], []
    if mat is not None:
        release = next(
            (p["index"] for p in manifest["phases"] if p["kind"] in ("release", "simulate")),
            0,
        )
        traj, hydro = trajectories_from_csv(run_path / "particles.csv", rc, release)
    if two is not None:
        summary["flux"] = {
            "phi_profile": two.get("phi_profile"),
            "phi_particles": two.get("phi_particles"),
        }
    if traj is not None:
        speed = np.linalg.norm(traj.velocity, axis=-1)
        moving = speed > 0.1 * u_tau
        top = float(traj.position[..., 1][moving].max()) if moving.any() else None
        summary["bedload_layer_height"] = None if top is None else top - yb
        summary["bedload_layer_height_over_D"] = None if top is None else (top - yb) / diameter
        summary["bedload_layer_height_over_h"] = None if top is None else (top - yb) / (height - yb)
        candidates = detect_hops(traj, threshold=threshold)
        hops = [h for h in candidates if h.height > min_height * diameter]
        stats = hop_statistics(hops, diameter, u_tau)
        summary["saltation"] = saltation_summary(stats, len(candidates), threshold, min_height)
        if two is not None:
            phi = flux_from_histories(traj, rc, two.get("start_time"), two.get("end_time"))
            if phi is not None:
                summary.setdefault("flux", {})["phi_particles_histories"] = phi
        table = table_ii_rows(stats)
    return RunAnalysis(summary, fluid1, fluid2, parts, traj, hydro, hops, table)


def saltation_summary(
    stats: dict,
    candidates: int,
    threshold: float,
    min_height: float,
    keys: tuple[str, ...] = ("mean", "std", "stderr"),
) -> dict:
    """The ``saltation`` entry of a summary: the count, the candidates of the paper's rule
    alone, the criteria, and ``keys`` of every hop quantity of ``stats``
    (:func:`~saltation_cli.stats.saltation.hop_statistics`)."""
    return {
        "count": stats["count"],
        "candidates_paper_rule": candidates,
        "threshold": threshold,
        "min_height_over_D": min_height,
        **{q: {k: stats[q][k] for k in keys} for q in HOP_QUANTITIES},
    }


def _stationarity(run_path: Path, case, single: dict | None, two: dict | None) -> dict:
    """The bulk-velocity drift over each statistics window (``diagnostics.csv``), as a
    share of the streamwise body force (:func:`~saltation_cli.stats.profile_metrics.bulk_drift`)."""
    path = run_path / "diagnostics.csv"
    out: dict = {}
    if not path.exists():
        return out
    diag = read_columns(path)
    force = float((case.forcing.body_force or (0.0, 0.0, 0.0))[0])
    for tag, window in (("single_phase", single), ("two_phase", two)):
        if window is not None and window.get("start_time") is not None:
            out[tag] = bulk_drift(
                diag["time"], diag["bulk_velocity"], window["start_time"], window["end_time"], force
            )
    return out


def _profile_features(fluid1, fluid2, parts, u_tau, yb, k, depth, diameter) -> dict:
    """The paper's scalar profile features (:mod:`saltation_cli.stats.profile_metrics`):
    near-bed u_rms peaks, the two-phase fluid's share of the shear stress at P1 and at
    its stress peak, and the omega_z plateau; heights as Y / h = (y - yb) / h."""
    out: dict = {}
    top = yb + 0.5 * depth  # the near-bed half of the flow
    peaks = {}
    for tag, prof in (("single_phase", fluid1), ("two_phase", fluid2)):
        if prof is not None:
            value, y_peak = profile_peak(prof["y"], prof["u_rms"] / u_tau, 0.0, top)
            peaks[tag] = {"value": value, "Y_over_h": (y_peak - yb) / depth}
    if peaks:
        out["u_rms_peak"] = peaks
    if fluid1 is not None and fluid2 is not None:
        y = fluid1["y"]
        _, y_peak = profile_peak(y, fluid2["total_stress"], yb, top)
        out["fluid_stress_share"] = {
            "at_crest": stress_share(y, fluid2["total_stress"], fluid1["total_stress"], k),
            "crest_Y_over_h": (k - yb) / depth,
            "at_two_phase_peak": stress_share(
                y, fluid2["total_stress"], fluid1["total_stress"], y_peak
            ),
            "two_phase_peak_Y_over_h": (y_peak - yb) / depth,
        }
    if parts is not None and diameter is not None:
        p = plateau(parts["y"], parts["Oz"] * diameter / u_tau, parts["n"], k)
        out["omega_z_plateau"] = {
            "value": p["value"],
            "Y_over_h_range": [(p["y_low"] - yb) / depth, (p["y_high"] - yb) / depth],
            "bins": p["bins"],
        }
    return out


def flux_from_histories(
    traj: Trajectories, rc: ResolvedCase, start: float | None, end: float | None
) -> dict | None:
    """phi(t) of the history samples in [start, end] and its batch-means uncertainty.

    .. math::
        \\phi(t) = \frac{\\pi D^3}{6 A} \\sum_p u_p(t) \\Big/ \\sqrt{(s - 1) g D^3}

    over the mobile spheres' streamwise velocities (the second way of Sec. III D; its
    time mean is ``phi_particles`` of the same samples), A = Lx Lz. Returns ``mean``,
    ``stderr`` (batch means, :func:`~saltation_cli.stats.uncertainty.batch_means`, 10
    batches), ``batches`` and ``samples``; None with fewer than 20 samples in the window.
    """
    t = traj.time
    keep = np.ones(t.shape, bool)
    if start is not None:
        keep &= t >= start
    if end is not None:
        keep &= t <= end
    if keep.sum() < 20:
        return None
    case = rc.case
    mat = case.particles.material
    lengths = case.domain.lengths
    g = float(np.linalg.norm(case.gravity.acceleration))
    s = mat.density / case.fluid.density
    area = lengths[0] * lengths[2]
    phi = [
        sediment_flux_particles(u, mat.diameter, area, s, g)
        for u in traj.velocity[:, keep, 0].T  # one sample at a time
    ]
    return {**batch_means(phi, 10), "samples": int(keep.sum())}


def write_outputs(result: RunAnalysis, out_dir: Path) -> list[Path]:
    """``summary.json``, ``table_ii.csv`` and ``statistics.h5`` (every profile) into
    ``out_dir``; returns the paths."""
    from saltation_cli.io.atomic import atomic_h5, atomic_write_text

    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    path = out_dir / "summary.json"
    atomic_write_text(path, json.dumps(result.summary, indent=2, default=float) + "\n")
    written.append(path)
    if result.table:
        keys = list(result.table[0])
        lines = [",".join(keys)]
        lines += [",".join(f'"{row[k]}"' for k in keys) for row in result.table]
        path = out_dir / "table_ii.csv"
        atomic_write_text(path, "\n".join(lines) + "\n")
        written.append(path)
    path = out_dir / "statistics.h5"
    with atomic_h5(path) as f:
        for name, cols in (
            ("fluid_single_phase", result.fluid_single),
            ("fluid_two_phase", result.fluid_two),
            ("particles", result.particles),
        ):
            if cols is not None:
                group = f.create_group(name)
                for key, value in cols.items():
                    group[key] = value
    written.append(path)
    return written
