"""Verification cases: run a shipped case, compare with an analytic or reference value.

Each case returns :class:`VerifyResult` rows with the measured value, the reference, the
relative error and whether it is within the tolerance stated here.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from saltation_cli.embedded import cases_dir
from saltation_cli.verify.particles import check_bounce, check_ten_cate, check_zick_homsy
from saltation_cli.verify.result import VerifyResult, run_shipped_case


@dataclass(frozen=True)
class VerifyCase:
    """A named verification: its case file, what it checks, and the check."""

    name: str
    case_file: str
    summary: str
    check: Callable[[VerifyCase, Path, int], list[VerifyResult]]
    minutes: float  # rough wall time on 2 cores

    def run(self, out_dir: Path, threads: int) -> list[VerifyResult]:
        return self.check(self, out_dir, threads)


def _check_laminar(case: VerifyCase, out_dir: Path, threads: int) -> list[VerifyResult]:
    rc, _run_dir, model = run_shipped_case(case.case_file, out_dir, threads)
    grid = model.grid
    dom = model.solver.domain
    y = dom.centres(1)[dom.interior[1]]
    nu = rc.case.fluid.kinematic_viscosity
    height = grid.lengths[1]
    if rc.case.forcing.bulk_velocity is not None:  # closed, constant flow rate
        exact = 6.0 * rc.case.forcing.bulk_velocity * y * (height - y) / height**2
    else:  # open channel under a body force
        f = rc.case.forcing.body_force[0]
        exact = f * y * (2 * height - y) / (2 * nu)
    u = dom.interior_of(model.state.vel[0]).mean(axis=(0, 2))
    err = float(np.abs(u - exact).max() / np.abs(exact).max())
    # second order: the discrete steady profile differs from the parabola by O(dy^2)
    return [
        VerifyResult(
            case.name,
            "max |u - u_exact| / max u_exact",
            err,
            0.0,
            err,
            2.0 / grid.cells[1] ** 2,
            err <= 2.0 / grid.cells[1] ** 2,
            {"ny": grid.cells[1]},
        )
    ]


def read_mkm(name: str) -> np.ndarray:
    """A Moser-Kim-Mansour table shipped in cases/verify/reference/."""
    return np.loadtxt(cases_dir() / "verify" / "reference" / name, comments="#")


def _check_channel180(case: VerifyCase, out_dir: Path, threads: int) -> list[VerifyResult]:
    rc, run, _model = run_shipped_case(case.case_file, out_dir, threads)
    stats = run.manifest["phases"][-1]
    return compare_channel180(rc, out_dir / stats["profiles"], stats)


def compare_channel180(rc, profiles_csv: Path, phase: dict | None = None) -> list[VerifyResult]:
    """Mean U+ (y+ >= 30) and bulk velocity of a channel run against Moser, Kim & Mansour."""
    name = "channel180"
    data = np.genfromtxt(profiles_csv, delimiter=",", names=True)
    nu = rc.case.fluid.kinematic_viscosity
    u_tau = rc.scales.u_tau
    h = rc.scales.h
    y = data["y"]
    half = len(y) // 2
    # fold the two halves of the closed channel onto the distance from the nearest wall
    yw = y[:half]
    U = 0.5 * (data["U"][:half] + data["U"][::-1][:half])
    u_rms = 0.5 * (data["u_rms"][:half] + data["u_rms"][::-1][:half])
    y_plus = yw * u_tau / nu
    u_plus = U / u_tau
    mkm = read_mkm("mkm_chan180_means.dat")
    mkm_re = read_mkm("mkm_chan180_reystress.dat")
    ref = np.interp(y_plus, mkm[:, 1], mkm[:, 2])
    mask = y_plus >= 30.0
    rel = np.abs(u_plus[mask] - ref[mask]) / ref[mask]
    # bulk velocity: mean of U over the channel; MKM's by the trapezoid rule over y/h
    ub_plus = float(np.mean(data["U"])) / u_tau
    ub_ref = float(np.trapezoid(mkm[:, 2], mkm[:, 0]))
    peak = int(np.argmax(u_rms))
    details = {
        "y_plus": y_plus.round(3).tolist(),
        "u_plus": u_plus.round(4).tolist(),
        "u_plus_mkm": ref.round(4).tolist(),
        "u_rms_plus_peak": float(u_rms[peak] / u_tau),
        "u_rms_plus_peak_y_plus": float(y_plus[peak]),
        "mkm_u_rms_plus_peak": float(np.sqrt(mkm_re[:, 2].max())),
        "mkm_u_rms_plus_peak_y_plus": float(mkm_re[np.argmax(mkm_re[:, 2]), 1]),
        "re_tau": u_tau * h / nu,
    }
    if phase:
        details["samples"] = phase.get("samples")
        details["statistics_window_s"] = phase["end_time"] - phase["start_time"]
    worst = int(np.argmax(rel))
    return [
        VerifyResult(
            name,
            "max |U+ - U+_MKM| / U+_MKM for y+ >= 30",
            float(rel[worst]),
            0.0,
            float(rel[worst]),
            0.05,
            bool(rel.max() <= 0.05),
            {**details, "worst_y_plus": float(y_plus[mask][worst])},
        ),
        VerifyResult(
            name,
            "bulk velocity U_b+",
            ub_plus,
            ub_ref,
            abs(ub_plus - ub_ref) / ub_ref,
            0.05,
            abs(ub_plus - ub_ref) / ub_ref <= 0.05,
            {},
        ),
    ]


VERIFY_CASES: dict[str, VerifyCase] = {
    c.name: c
    for c in (
        VerifyCase(
            "laminar_open_channel",
            "laminar_open_channel.toml",
            "steady open channel against the half-Poiseuille parabola",
            _check_laminar,
            0.3,
        ),
        VerifyCase(
            "laminar_closed_channel",
            "laminar_closed_channel.toml",
            "constant-flow-rate closed channel against the Poiseuille parabola",
            _check_laminar,
            0.3,
        ),
        VerifyCase(
            "channel180",
            "channel180.toml",
            "LES of the closed channel at Re_tau = 180 against Moser, Kim & Mansour",
            _check_channel180,
            20.0,
        ),
        VerifyCase(
            "zick_homsy",
            "zick_homsy_064.toml",
            "Stokes drag of simple-cubic sphere arrays (phi = 0.064, 0.125; D/dx = 8, 12, 16)"
            " against Zick & Homsy (1982)",
            check_zick_homsy,
            4.0,
        ),
        VerifyCase(
            "ten_cate_e2",
            "ten_cate_e2.toml",
            "terminal velocity of a sphere settling in a box, ten Cate et al. (2002) E2",
            check_ten_cate,
            8.0,
        ),
        VerifyCase(
            "ten_cate_e4",
            "ten_cate_e4.toml",
            "terminal velocity of a sphere settling in a box, ten Cate et al. (2002) E4:"
            " the 100 x 160 x 100 mm box and a 200 x 400 x 200 mm box for the terminal state",
            check_ten_cate,
            10.0,
        ),
        VerifyCase(
            "bouncing_sphere",
            "bouncing_sphere.toml",
            "restitution of a sphere bouncing on a wall in viscous fluid against"
            " e/e_dry = exp(-35/St) (Legendre et al. 2005)",
            check_bounce,
            2.0,
        ),
    )
}
