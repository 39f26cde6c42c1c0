"""Verification of the resolved particles: Stokes drag of a sphere array (Zick & Homsy
1982), a sphere settling in a box (ten Cate et al. 2002), a sphere bouncing on a wall in
viscous fluid (Legendre et al. 2005).

Each check returns :class:`~saltation_cli.verify.result.VerifyResult` rows and writes its
measurements (CSV) and, where there is a time history, a PNG plot into the output folder.
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path

import numpy as np

from saltation_cli.config.base import Schedule
from saltation_cli.config.resolve import ResolvedCase, load_case
from saltation_cli.embedded import cases_dir
from saltation_cli.fluid.navier_stokes import FluidSolver, bulk_velocity
from saltation_cli.grid import StaggeredGrid
from saltation_cli.io.run_directory import atomic_write_text
from saltation_cli.model import ParticleFluidModel
from saltation_cli.particles.coupling import ImmersedSpheres
from saltation_cli.simulation import Callback, advance
from saltation_cli.state import FlowState, ParticleState
from saltation_cli.verify.result import VerifyResult, run_shipped_case

# ----------------------------------------------------------------------------------------
# Zick & Homsy (1982): simple-cubic array of fixed spheres in Stokes flow

ZICK_HOMSY_K = {0.064: 2.810, 0.125: 4.292}  # K = F / (6 pi mu a U), U superficial
# box cells giving D/dx ~ 8, 12, 16 at each solid fraction
ZICK_HOMSY_CELLS = {0.064: (16, 24, 32), 0.125: (13, 19, 26)}


def zick_homsy_drag(rc: ResolvedCase, phi: float, n: int, threads: int = 1) -> dict:
    """Steady drag coefficient K of one fixed sphere in a periodic cube of n^3 cells.

    The cube, fluid, body force and IBM settings are the case's; the sphere diameter is
    set by ``phi``. The run stops when the box-mean velocity changes by less than 2e-6 of
    itself over 250 steps. At steady state the drag balances the body force on the box:
    K = f L^3 / (6 pi nu a U).
    """
    case = rc.case
    length = case.domain.lengths[0]
    nu = case.fluid.kinematic_viscosity
    f = case.forcing.body_force[0]
    grid = StaggeredGrid.from_names((n, n, n), (length,) * 3, case.domain.boundaries.names())
    radius = 0.5 * length * (6.0 * phi / math.pi) ** (1.0 / 3.0)
    spheres = ParticleState.from_arrays(
        [[0.5 * length] * 3], 2.0 * radius, case.particles.material.density, fixed=[True]
    )
    ibm = case.ibm
    coupling = ImmersedSpheres(
        grid,
        spheres,
        rho_f=case.fluid.density,
        kernel=str(ibm.kernel),
        sweeps=ibm.forcing_sweeps,
        retraction=ibm.retraction,
    )
    dom = coupling.grid  # the domain with the immersed boundaries' ghost layers
    state = FlowState.zeros(dom)
    solver = FluidSolver(dom, nu, body_force=(f, 0.0, 0.0), workers=threads, immersed=coupling)
    coupling.start(state.vel)
    dt = case.numerics.viscous_limit * 0.8 / (2.0 * nu * 3.0 / grid.spacing[0] ** 2)
    wall0, previous, u = time.perf_counter(), 0.0, 0.0
    for step in range(1, 1_000_001):
        solver.step(state, dt)
        coupling.after_fluid_step(state.vel, dt)
        if step % 250 == 0:
            u = bulk_velocity(dom, state.vel)
            if abs(u - previous) < 2e-6 * abs(u):
                break
            previous = u
    k = f * length**3 / (6.0 * math.pi * nu * radius * u)
    drag = float(spheres.hydro_force[0, 0])
    return {
        "phi": phi,
        "cells": n,
        "d_over_dx": 2.0 * radius / grid.spacing[0],
        "retraction_cells": ibm.retraction,
        "steps": step,
        "superficial_velocity": u,
        "K": k,
        # the drag from the IBM force itself, a check on the bookkeeping
        "K_from_ibm_force": drag / (6.0 * math.pi * nu * case.fluid.density * radius * u),
        "wall_seconds": time.perf_counter() - wall0,
    }


def check_zick_homsy(case, out_dir: Path, threads: int) -> list:
    rc = load_case(cases_dir() / "verify" / case.case_file)
    out_dir.mkdir(parents=True, exist_ok=True)
    rows, results = [], []
    for phi, cells in ZICK_HOMSY_CELLS.items():
        ref = ZICK_HOMSY_K[phi]
        for n in cells:
            r = zick_homsy_drag(rc, phi, n, threads)
            err = abs(r["K"] - ref) / ref
            r["K_reference"], r["error"] = ref, err
            rows.append(r)
            finest = n == cells[-1]
            tol = 0.03 if finest else 0.10  # acceptance at D/dx = 16; coarser: a sanity bound
            results.append(
                VerifyResult(
                    case.name,
                    f"K at phi = {phi}, D/dx = {r['d_over_dx']:.2f}",
                    r["K"],
                    ref,
                    err,
                    tol,
                    err <= tol,
                    {k: v for k, v in r.items() if k not in ("K", "K_reference", "error")},
                )
            )
    _write_csv(out_dir / "zick_homsy.csv", rows)
    return results


# ----------------------------------------------------------------------------------------
# ten Cate et al. (2002): a sphere settling in a closed box

# u_inf of ten Cate's Table 1 [m/s]: the terminal velocity in an unbounded fluid, which
# Abraham's (1970) drag correlation gives for every one of their cases (0.0383, 0.0599,
# 0.0906, 0.1284 m/s for E1-E4)
TEN_CATE_TERMINAL = {"ten_cate_e2": 0.060, "ten_cate_e4": 0.128}
PLATEAU_BAND = 0.01  # a terminal plateau: settling speeds within 1 % of the largest
PLATEAU_MIN_SECONDS = 0.5  # ... for at least this long


def settling_history(run) -> tuple[np.ndarray, np.ndarray]:
    """Time [s] and settling speed -v_p [m/s] of the sphere in a run's particles.csv."""
    data = np.genfromtxt(run.path / "particles.csv", delimiter=",", names=True)
    return data["time"], -data["velocity_y"]


def terminal_plateau(t: np.ndarray, speed: np.ndarray) -> tuple[float, float, float]:
    """Terminal velocity of a settling history: the mean speed over its plateau.

    The plateau is the longest run of consecutive samples whose speed is within
    ``PLATEAU_BAND`` of the largest speed. Returns (mean speed there, plateau duration
    [s], relative spread (max - min) / mean over it); (nan, 0, nan) for a history without
    a positive finite speed (a blown-up or empty run then fails the check).
    """
    finite = np.isfinite(speed)
    if not finite.any() or np.max(speed[finite]) <= 0.0:
        return math.nan, 0.0, math.nan
    top = np.max(speed[finite])
    on = np.concatenate(([0], (finite & (speed >= (1.0 - PLATEAU_BAND) * top)).astype(int), [0]))
    starts, ends = np.flatnonzero(np.diff(on) == 1), np.flatnonzero(np.diff(on) == -1)
    spans = t[ends - 1] - t[starts]
    k = int(np.argmax(spans))
    window = speed[starts[k] : ends[k]]
    mean = float(window.mean())
    return mean, float(spans[k]), float((window.max() - window.min()) / mean)


def check_ten_cate(case, out_dir: Path, threads: int) -> list:
    """A sphere settling from rest in ten Cate's closed box; velocity against time.

    In the 100 x 160 x 100 mm box of the experiments the sphere accelerates until the
    floor slows it and never reaches a terminal state; its largest speed is below the
    unbounded u_inf by the box's confinement as well as the solver's error. Where the
    case ships a companion ``<case>_wide.toml`` (E4: a 200 x 400 x 200 mm box, run into
    ``wide/`` inside the case's run directory), the
    terminal velocity compared with u_inf is the plateau speed there (``terminal_plateau``;
    no plateau of ``PLATEAU_MIN_SECONDS`` fails the check) and the box's largest speed is
    reported beside it; otherwise (E2) the largest speed in the box is compared.
    """
    t, speed, details, label = _settling_run(case, out_dir, threads)
    ref = TEN_CATE_TERMINAL[case.name]
    details.update(
        {
            "box_largest_speed": float(speed.max()),
            "box_largest_speed_error": float(speed.max() - ref) / ref,
            "time_of_max_speed": float(t[np.argmax(speed)]),
        }
    )
    curves = [(t, speed, label)]
    wide_file = case.case_file.replace(".toml", "_wide.toml")
    measured, quantity, passed_plateau = float(speed.max()), "largest settling speed", True
    if (cases_dir() / "verify" / wide_file).exists():
        wide = dataclasses.replace(case, case_file=wide_file)
        t_w, speed_w, wide_details, label_w = _settling_run(wide, out_dir / "wide", threads)
        measured, span, spread = terminal_plateau(t_w, speed_w)
        passed_plateau = span >= PLATEAU_MIN_SECONDS
        quantity = "terminal velocity (plateau speed in the wide box)"
        details.update({f"wide_{key}": value for key, value in wide_details.items()})
        details.update(
            {
                "wide_plateau_seconds": span,
                "wide_plateau_spread": spread,
                "wide_largest_speed": float(speed_w.max()),
            }
        )
        curves.append((t_w, speed_w, label_w))
    err = abs(measured - ref) / ref
    _plot_curves(
        out_dir / f"{case.name}_velocity.png",
        curves,
        ref,
        "t [s]",
        "settling velocity -v_p [m/s]",
        f"{case.name}: u_inf = {ref:g} m/s (dashed)",
    )
    passed = err <= 0.05 and passed_plateau
    return [VerifyResult(case.name, f"{quantity} [m/s]", measured, ref, err, 0.05, passed, details)]


def _settling_run(case, out_dir: Path, threads: int):
    """Run a settling case; its history, the run's facts and the plot label."""
    rc, run, _model = run_shipped_case(case.case_file, out_dir, threads)
    t, speed = settling_history(run)
    d_over_dx = rc.case.particles.material.diameter / rc.spacing[0]
    details = {
        "d_over_dx": d_over_dx,
        "steps": run.manifest["phases"][-1]["steps"],
        "wall_seconds": run.manifest["phases"][-1]["wall_seconds"],
        "history": str(run.path / "particles.csv"),
    }
    return t, speed, details, f"{_box_label(rc)}, D/dx = {d_over_dx:.1f}"


def _box_label(rc: ResolvedCase) -> str:
    mm = [f"{1000 * x:g}" for x in rc.case.domain.lengths]
    return " x ".join(mm) + " mm box"


# ----------------------------------------------------------------------------------------
# Legendre et al. (2005): a sphere bouncing on a wall in viscous fluid

BOUNCE_STOKES = (5.0, 10.0, 30.0, 40.0, 60.0, 100.0, 200.0)


def legendre_ratio(stokes: float) -> float:
    """e / e_dry = exp(-35 / St) (Legendre, Zenit, Daniel & Guiraud 2005)."""
    return math.exp(-35.0 / stokes)


def rebound_speeds(gap: np.ndarray, velocity: np.ndarray, reach: float) -> tuple[float, float]:
    """Rebound speed of a sphere's wall-normal history, and its speed as the contact ends.

    ``gap`` [m] and ``velocity`` [m/s, positive away from the wall] are samples in time.
    After the first sample in contact (gap <= 0), the rebound speed is the largest
    upward speed among the samples with gap > ``reach`` (the sphere has left the wall's
    contact and lubrication range), 0 when it never gets there; the second value is the
    speed at the first sample with gap > 0 after the contact (0 when moving down).
    Both are 0 without a contact.
    """
    in_contact = gap <= 0.0
    if not in_contact.any():
        return 0.0, 0.0
    later = np.arange(len(gap)) > int(np.argmax(in_contact))
    left = later & (gap > reach)
    u_out = float(max(velocity[left].max(), 0.0)) if left.any() else 0.0
    ended = later & (gap > 0.0)
    u_end = float(max(velocity[int(np.argmax(ended))], 0.0)) if ended.any() else 0.0
    return u_out, u_end


def bounce(rc: ResolvedCase, stokes: float, threads: int = 1) -> dict:
    """One bounce: the viscosity set so that the approach speed gives ``stokes``.

    St = (rho_p + rho_f / 2) U D / (9 mu) with U the sphere's initial speed, kept up by a
    gravity whose buoyant weight balances the steady drag at U (Schiller-Naumann), as for
    a sphere arriving at its terminal velocity in the experiments. The measured St uses
    the speed when the gap is half a diameter (the approach speed before the wall's
    influence); the effective restitution is the rebound speed over that speed, the
    rebound speed being the largest upward speed once the sphere has left the wall's
    range after the contact: a gap of at least ``lubrication_range`` x R with the
    lubrication correction on (beyond it only the resolved flow acts), any positive gap
    without. While the contact lasts (stretched to several fluid steps) and inside the
    squeeze film the sphere is still colliding: its upward speed there is not a rebound,
    and a sphere that never leaves the film has not rebounded (e = 0). The speed at the
    end of the contact is reported beside it (``e_contact_end``).
    """
    case = rc.case
    mat = case.particles.material
    rho_p, rho_f, d = mat.density, case.fluid.density, mat.diameter
    u0 = math.hypot(*case.particles.source.spheres[0].velocity)
    mu = (rho_p + 0.5 * rho_f) * u0 * d / (9.0 * stokes)
    nu = mu / rho_f
    fluid = case.fluid.model_copy(update={"kinematic_viscosity": nu})
    # a steady approach as in the experiments: the buoyant weight balances the drag at u0
    # (Schiller-Naumann), so the sphere keeps its speed up to the wall's influence
    re = u0 * d / nu
    drag = 3.0 * math.pi * mu * d * u0 * (1.0 + 0.15 * re**0.687)
    g = drag / ((rho_p - rho_f) * math.pi * d**3 / 6.0)
    gravity = case.gravity.model_copy(update={"acceleration": (0.0, -g, 0.0)})
    update = {"fluid": fluid, "gravity": gravity}
    rc_st = dataclasses.replace(rc, case=case.model_copy(update=update))
    model = ParticleFluidModel.from_case(rc_st, workers=threads)
    p = model.particles
    radius = 0.5 * d
    times, gaps, speeds = [], [], []

    def watch(_n, t, _dt):
        times.append(t)
        gaps.append(float(p.position[0, 1]) - radius)
        speeds.append(float(p.velocity[0, 1]))

    watch(0, 0.0, 0.0)
    duration = 3.0 * (p.position[0, 1] - radius) / u0
    numerics = case.numerics
    advance(model, duration, numerics, [Callback(Schedule(every_steps=1), watch)])
    gaps_a, v = np.array(gaps), np.array(speeds)
    approach = int(np.argmax(gaps_a < 0.5 * d)) if np.any(gaps_a < 0.5 * d) else len(v) - 1
    u_in = float(-v[approach])
    touched = bool(np.any(gaps_a <= 0.0))
    reach = mat.lubrication_range * radius if mat.lubrication else 0.0
    u_out, u_end = rebound_speeds(gaps_a, v, reach)
    st_in = (rho_p + 0.5 * rho_f) * u_in * d / (9.0 * mu)
    return {
        "stokes_nominal": stokes,
        "stokes": st_in,
        "mu": mu,
        "u_in": u_in,
        "u_out": u_out,
        "touched": touched,
        "e_over_e_dry": u_out / u_in / mat.restitution,
        "e_contact_end": u_end / u_in / mat.restitution,
        "legendre": legendre_ratio(st_in),
        "time": times,
        "velocity": speeds,
        "gap": gaps,
    }


def check_bounce(case, out_dir: Path, threads: int) -> list:
    rc = load_case(cases_dir() / "verify" / case.case_file)
    out_dir.mkdir(parents=True, exist_ok=True)
    rows, results = [], []
    for st in BOUNCE_STOKES:
        r = bounce(rc, st, threads)
        rows.append({k: v for k, v in r.items() if k not in ("time", "velocity", "gap")})
        _plot(
            out_dir / f"bounce_st{st:g}.png",
            np.array(r["time"]),
            np.array(r["velocity"]),
            None,
            "t [s]",
            "v_p [m/s]",
            f"St = {r['stokes']:.1f}: e/e_dry = {r['e_over_e_dry']:.3f}",
        )
        details = {k: v for k, v in rows[-1].items() if k != "e_over_e_dry"}
        if r["stokes"] < 10.0:  # no rebound below St ~ 10
            results.append(
                VerifyResult(
                    case.name,
                    f"e/e_dry at St = {r['stokes']:.1f} (no rebound expected)",
                    r["e_over_e_dry"],
                    0.0,
                    r["e_over_e_dry"],
                    0.1,
                    r["e_over_e_dry"] <= 0.1,
                    details,
                )
            )
        elif r["stokes"] >= 30.0:
            err = abs(r["e_over_e_dry"] - r["legendre"])
            results.append(
                VerifyResult(
                    case.name,
                    f"e/e_dry at St = {r['stokes']:.1f}",
                    r["e_over_e_dry"],
                    r["legendre"],
                    err,
                    0.1,
                    err <= 0.1,
                    details,
                )
            )
    _write_csv(out_dir / "bounce.csv", rows)
    return results


# ----------------------------------------------------------------------------------------


def _write_csv(path: Path, rows: list[dict]) -> None:
    keys = list(rows[0])
    lines = [",".join(keys)] + [",".join(f"{r[k]}" for k in keys) for r in rows]
    atomic_write_text(path, "\n".join(lines) + "\n")


def _plot(path: Path, x, y, reference, xlabel: str, ylabel: str, title: str) -> None:
    _plot_curves(path, [(x, y, "saltate")], reference, xlabel, ylabel, title)


def _plot_curves(path: Path, curves, reference, xlabel: str, ylabel: str, title: str) -> None:
    """Curves ``(x, y, label)`` on one axis, a dashed reference line, written atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for x, y, label in curves:
        ax.plot(x, y, lw=1.5, label=label)
    if reference is not None:
        ax.axhline(reference, color="k", ls="--", lw=1, label="reference")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend()
    fig.tight_layout()
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=120)
    plt.close(fig)
    tmp.replace(path)
