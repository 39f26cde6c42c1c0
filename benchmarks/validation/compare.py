"""The campaign's numbers beside the paper's, as the Markdown tables of README.md.

Usage (from the repository root)::

    python benchmarks/validation/compare.py benchmarks/validation/paper_reduced.json

reads the JSON of ``saltate stats RUN --json`` and prints two tables: the flow and
transport quantities of Ji et al. (2014), Sec. III C-D, and Table II. The paper's values
are quoted from its text (the line of the extracted text in ``PAPER`` below), the
experiments' from Table II (``saltation_cli.stats.saltation.PAPER_TABLE_II``). Nothing
here computes physics: every number of the run comes from the JSON.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

# quantity -> (the paper's value as printed, the range of experiments or formulas it quotes)
PAPER = {
    "yb/d": ("0.252", "—"),
    "ks/d": ("0.242", "—"),
    "log-law fit range": ("not stated (two phase: log law above Y/h = 0.29)", "—"),
    "h+ = u_tau h / nu": ("647", "—"),
    "ks+": ("209", "—"),
    "u_tau from the total stress at yb [m/s]": ("0.0865 (Re_D+ = 86.5)", "—"),
    "bed-load layer height / h": ("≈ 0.29 (2.1 D)", "—"),
    "u_rms+ near-bed peak, single phase": (
        "≈ 2.1",
        "2.7 (Kidanemariam et al., DNS, smaller grains)",
    ),
    "u_rms+ near-bed peak, two phase": ("≈ 2.0", "2.7 (Kidanemariam et al., DNS, smaller grains)"),
    "fluid share of the total shear stress at P1": ("90 %", "—"),
    "fluid share at the two-phase stress peak (Y/h)": ("95.6 % (Y/h = 0.11)", "—"),
    "phi, flux profile": ("0.0327", "0.01–0.04 at Θ = 0.065 (Wiberg & Smith's compilation)"),
    "phi, mean particle velocities": ("0.0335", "0.01–0.04"),
    "omega_z D / u_tau plateau": ("≈ −2.2 (up to Y/h ≈ 0.23)", "—"),
    "bulk-velocity drift / body force, single-phase window": ("— (not reported)", "—"),
    "bulk-velocity drift / body force, two-phase window": ("— (not reported)", "—"),
}


def _f(value, spec=".3g"):
    return "—" if value is None else format(value, spec)


def _pm(value, err, spec=".3g"):
    if value is None:
        return "—"
    return f"{value:{spec}} ± {err:.2g}" if err is not None else f"{value:{spec}}"


def flow_rows(s: dict, d: float, nu: float) -> list[tuple[str, str]]:
    """(quantity, this run) for the flow and transport table."""
    law = s["loglaw"]
    u_tau = s["u_tau"]
    h = s["effective_depth"]
    lo, hi = law["y_range"]
    yb = law["yb"]
    peaks = s.get("u_rms_peak", {})
    share = s.get("fluid_stress_share") or {}
    flux = s.get("flux") or {}
    hist = flux.get("phi_particles_histories") or {}
    om = s.get("omega_z_plateau") or {}

    def peak(tag):
        p = peaks.get(tag)
        return "—" if p is None else f"{p['value']:.3g} (Y/h = {p['Y_over_h']:.2f})"

    rows = [
        ("yb/d", _pm(yb / d, law["yb_std"] / d)),
        ("ks/d", _pm(law["ks"] / d, law["ks_std"] / d)),
        ("log-law fit range", f"y/d = {lo / d:.3f}–{hi / d:.3f} (Y/h = {(lo - yb) / h:.2f}–"
                              f"{(hi - yb) / h:.2f}), rms residual {law['rms_residual']:.2g}"),
        ("h+ = u_tau h / nu", _f(u_tau * h / nu, ".0f")),
        ("ks+", _f(u_tau * law["ks"] / nu, ".0f")),
        ("u_tau from the total stress at yb [m/s]", _f(s.get("u_tau_at_yb"), ".4f")),
        ("bed-load layer height / h", _f(s.get("bedload_layer_height_over_h"), ".2f")
         + f" ({_f(s.get('bedload_layer_height_over_D'), '.2f')} D)"),
        ("u_rms+ near-bed peak, single phase", peak("single_phase")),
        ("u_rms+ near-bed peak, two phase", peak("two_phase")),
        ("fluid share of the total shear stress at P1",
         "—" if not share else f"{100 * share['at_crest']:.1f} %"),
        ("fluid share at the two-phase stress peak (Y/h)",
         "—" if not share else f"{100 * share['at_two_phase_peak']:.1f} %"
         f" (Y/h = {share['two_phase_peak_Y_over_h']:.2f})"),
        ("phi, flux profile", _f(flux.get("phi_profile"), ".4f")),
        ("phi, mean particle velocities",
         _f(flux.get("phi_particles"), ".4f")
         + (f"; histories {hist['mean']:.4f} ± {hist['stderr']:.1g}"
            f" ({hist['batches']} batch means, {hist['samples']} samples)" if hist else "")),
        ("omega_z D / u_tau plateau",
         "—" if not om else f"{om['value']:.2f} (Y/h = {om['Y_over_h_range'][0]:.2f}–"
         f"{om['Y_over_h_range'][1]:.2f}, {om['bins']} bins)"),
    ]  # fmt: skip
    drift = s.get("stationarity") or {}
    for tag, name in (("single_phase", "single-phase"), ("two_phase", "two-phase")):
        d = drift.get(tag)
        rows.append((
            f"bulk-velocity drift / body force, {name} window",
            "—" if d is None else f"{d['over_force']:+.3f} (dU_b/dt = {d['slope']:.3g} m/s²)",
        ))  # fmt: skip
    return rows


def markdown(s: dict, d: float, nu: float) -> str:
    lines = [
        "| quantity | this run | Ji et al. 2014 | experiments / formulas quoted there |",
        "|---|---|---|---|",
    ]
    for name, value in flow_rows(s, d, nu):
        paper, exp = PAPER[name]
        lines.append(f"| {name} | {value} | {paper} | {exp} |")
    table = s.get("table_ii") or []
    if table:
        sal = s["saltation"]
        lines += [
            "",
            f"Table II: {sal['count']} saltations (the paper's rule alone:"
            f" {sal['candidates_paper_rule']} candidates); this run mean ± std [standard error"
            " of the mean]",
            "",
        ]
        sources = [k for k in table[0] if k.endswith(("1998", "1977", "1976", "1994", "2014"))]
        lines.append("| quantity | this run | " + " | ".join(sources) + " |")
        lines.append("|---|---" + "|---" * len(sources) + "|")
        for row in table:
            this = f"{row['this_run']} [{row['this_run_stderr']:.2g}]"
            lines.append(
                f"| {row['label']} | {this} | " + " | ".join(str(row[k]) for k in sources) + " |"
            )
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    summary = json.loads(Path(argv[1]).read_text(encoding="utf-8"))
    d = float(argv[2]) if len(argv) > 2 else 0.01  # channel depth [m]
    nu = float(argv[3]) if len(argv) > 3 else 1.0e-6
    print(markdown(summary, d, nu))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
