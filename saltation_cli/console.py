"""Terminal output: rich consoles for results (stdout) and diagnostics (stderr).

Configured from :mod:`saltation_cli.cli` only; numerics never print.
"""

from __future__ import annotations

from typing import Any

from rich.console import Console
from rich.table import Table

from saltation_cli.config.problems import Problem, Severity
from saltation_cli.cost import format_bytes

out = Console(highlight=False, soft_wrap=True)
err = Console(stderr=True, highlight=False, soft_wrap=True)


def print_problems(problems: list[Problem], console: Console = err) -> None:
    """List errors and warnings, each with its TOML key path."""
    for p in problems:
        if p.severity is Severity.error:
            console.print(f"[bold red]error[/]: {_escape(str(p))}")
        else:
            console.print(f"[yellow]warning[/]: {_escape(str(p))}")


def _escape(text: str) -> str:
    from rich.markup import escape

    return escape(text)


def _fmt(value: Any, spec: str = ".4g", unit: str = "") -> str:
    if value is None:
        return "—"
    if isinstance(value, float):
        text = format(value, spec)
    else:
        text = str(value)
    return f"{text} {unit}".rstrip()


def derived_table(name: str, d: dict[str, Any]) -> Table:
    """The derived quantities of a case as one rich table."""
    t = Table(title=f"saltate case '{name}'", show_header=True, header_style="bold")
    t.add_column("quantity")
    t.add_column("value", justify="right")
    t.add_column("note", style="dim")
    cells = d["cells"]
    parts = d["particles"]
    rows = [
        ("flow", None, None),
        ("friction velocity u_tau", _fmt(d["u_tau"], unit="m/s"), d["u_tau_basis"]),
        ("flow depth h", _fmt(d["h"], unit="m"), "above the effective bed"),
        ("time unit T = d/u_tau", _fmt(d["T"], unit="s"), None),
        ("Re_h+ = u_tau h / nu", _fmt(d["re_h_plus"], ".4g"), None),
        ("dx+ = dx u_tau / nu", _fmt(d["dx_plus"], ".3g"), None),
        ("grid", None, None),
        *[
            (f"{k} cells", " x ".join(map(str, v)), f"{_fmt(float(_prod(v)), '.3g')} cells")
            for k, v in cells.items()
        ],
        ("dx", _fmt(d["dx"], unit="m"), None),
        ("particles", None, None),
        (
            "spheres total / fixed / mobile",
            f"{parts['total']} / {_fmt(parts['fixed'])} / {_fmt(parts['mobile'])}",
            None,
        ),
        ("diameter D", _fmt(d["D"], unit="m"), None),
        ("density ratio s", _fmt(d["s"], ".4g"), None),
        ("Re_D+ = u_tau D / nu", _fmt(d["re_d_plus"], ".4g"), None),
        ("Shields number", _fmt(d["shields"], ".4g"), "u_tau² / ((s-1) |g_y| D)"),
        ("D/dx", _fmt(d["D_over_dx"], ".4g"), None),
        ("crest height k", _fmt(d["crest_height"], unit="m"), None),
        ("solid fraction of the box", _fmt(d["solid_fraction"], ".3g"), None),
        (
            "markers (per sphere)",
            f"{d['markers']} ({d['markers_per_sphere']})",
            "before buried markers are skipped",
        ),
        ("time", None, None),
        ("dt", _fmt(d["dt"], unit="s"), d["dt_basis"]),
        ("CFL estimate", _fmt(d["cfl_estimate"], ".3g"), d["velocity_scale_basis"]),
        ("steps per T", _fmt(d["steps_per_T"], ".5g"), None),
        ("total steps", str(d["total_steps"]), None),
        ("cost", None, None),
        (
            "memory (DNS phase)",
            format_bytes(d["memory_bytes"]),
            f"{_fmt(d['bytes_per_cell'], '.4g')} B/cell",
        ),
        ("run time", _fmt(d["cost_core_hours"], ".4g", "core-hours"), d["cost_basis_short"]),
    ]
    for label, value, note in rows:
        if value is None and note is None:
            t.add_section()
            t.add_row(f"[bold cyan]{label}[/]", "", "")
        else:
            t.add_row(label, value, _escape(note or ""))
    return t


def phases_table(d: dict[str, Any]) -> Table:
    """The phase list with durations and step counts."""
    t = Table(title="phases", header_style="bold")
    for col in ("#", "kind", "name", "grid", "duration", "T", "steps"):
        t.add_column(col, justify="right" if col in ("#", "duration", "T", "steps") else "left")
    for i, p in enumerate(d["phases"]):
        t.add_row(
            str(i),
            p["kind"],
            p.get("name") or "",
            " x ".join(map(str, p["grid"])) if "grid" in p else "",
            _fmt(p.get("duration_s"), ".4g", "s") if "duration_s" in p else "",
            _fmt(p.get("duration_T"), ".4g") if "duration_s" in p else "",
            str(p.get("steps", "")),
        )
    return t


def _sphere_rows(p: dict[str, Any]) -> list[tuple]:
    """The spheres and markers per rank (none without spheres)."""
    spheres = p.get("spheres_per_rank")
    if not spheres:
        return []
    if spheres["estimate"]:
        count, note = f"~{spheres['max']}", "the largest block's share of a generated bed"
    else:
        count = f"{spheres['min']} - {spheres['max']}"
        note = f"the bed's centres counted; largest / mean {spheres['imbalance']:.2f}"
    return [
        ("spheres per rank", count, note),
        ("markers per rank", _fmt(float(p["markers_per_rank"]), ".3g"), "the most loaded rank"),
    ]


def ranks_table(p: dict[str, Any]) -> Table:
    """A distributed run's decomposition, block, memory and ideal wall time per rank."""
    t = Table(title=f"on {p['ranks']} ranks", show_header=True, header_style="bold")
    t.add_column("quantity")
    t.add_column("value", justify="right")
    t.add_column("note", style="dim")
    if "process_grid" not in p:
        t.add_row("decomposition", "—", p.get("note"))
        return t
    px, pz = p["process_grid"]
    rows = [
        (
            "process grid px x pz",
            f"{px} x {pz}",
            "run.decomposition" if p["requested"] else "automatic: least halo surface",
        ),
        ("largest block (DNS)", " x ".join(map(str, p["largest_block"])), "x, y (whole), z"),
        ("smallest block", " x ".join(map(str, p["smallest_block"])), None),
        ("cells per rank", _fmt(float(p["cells_per_rank"]), ".3g"), "the largest block"),
        (
            "halo cells per field",
            _fmt(float(p["halo_cells_per_field"]), ".3g"),
            f"{p['ghosts']} ghost layers from the neighbours",
        ),
        *_sphere_rows(p),
        ("memory per rank (DNS phase)", format_bytes(p["memory_bytes_per_rank"]), "estimate"),
        (
            "wall time of the pipeline",
            _fmt(p["wall_hours_ideal"], ".4g", "h"),
            "core-hours / ranks: ideal scaling, communication not counted",
        ),
    ]
    for q, v, note in rows:
        t.add_row(q, v, note or "")
    return t


def _prod(v: list[int]) -> int:
    n = 1
    for x in v:
        n *= x
    return n


COMPILING = "compiling numba kernels (first run only)…"


class ProgressLines:
    """Progress of a long run as plain lines, at most one every ``interval`` seconds.

    Shows phase, t/T (or t), step, steps/s, ETA of the phase, CFL, the relative divergence
    of the last diagnostics sample and, with spheres, how many are moving (faster than a
    tenth of the friction velocity). Called as ``(label, n, t, dt, cfl, t0, t_end,
    extras)``, ``extras`` a callable returning ``{"divergence": ..., "moving": ...}``.
    :meth:`compiling` says when numba compiles kernels (a first run on a fresh install).
    """

    def __init__(self, big_t: float | None, interval: float = 2.0, console: Console = err):
        import time

        self._clock = time.monotonic
        self.big_t = big_t
        self.interval = interval
        self.console = console
        self._last = self._clock()
        self._phase = None
        self._phase_wall = self._last
        self._phase_n0 = 0
        self._phase_t = None  # simulated time when this process began the phase
        self._compile_label = None  # the phase whose compilation was announced

    def line(self, label, n, t, dt, cfl, t0, t_end, extras=None) -> str:
        now = self._clock()
        elapsed = now - self._phase_wall
        done = n - self._phase_n0
        rate = done / elapsed if elapsed > 0 else 0.0
        # the rate of this process: after a restart the phase began before it did
        start = t0 if self._phase_t is None else max(t0, self._phase_t)
        frac = (t - start) / (t_end - start) if t_end > start else 1.0
        eta = elapsed * (1 - frac) / frac if frac > 0 else float("nan")
        when = f"t/T {t / self.big_t:8.3f}" if self.big_t else f"t {t:10.4g} s"
        text = (
            f"[cyan]{label}[/] {when}  step {n:7d}  {rate:7.1f} steps/s  ETA {eta:6.0f} s"
            f"  dt {dt:.3g}  CFL {cfl:.3f}"
        )
        info = extras() if extras is not None else {}
        if info.get("divergence") is not None:
            text += f"  div {info['divergence']:.1e}"
        if info.get("moving") is not None:
            text += f"  moving {info['moving']}"
        return text

    def _phase_change(self, label, n, t=None) -> bool:
        if label == self._phase:
            return False
        self._phase, self._phase_wall, self._phase_n0 = label, self._clock(), n - 1
        self._phase_t = t
        return True

    def __call__(self, label, n, t, dt, cfl, t0, t_end, extras=None) -> None:
        self._phase_change(label, n, t)
        now = self._clock()
        if now - self._last < self.interval and t < t_end:
            return
        self._last = now
        self.console.print(self.line(label, n, t, dt, cfl, t0, t_end, extras))

    def compiling(self, label: str, active: bool, seconds: float) -> None:
        """numba started (``active``) or ended compiling kernels in phase ``label``,
        ``seconds`` so far in the phase: one line per phase, at its first compilation."""
        if active and label != self._compile_label:
            self._compile_label = label
            self.console.print(f"[cyan]{label}[/] {COMPILING}")

    def close(self) -> None:
        """Nothing to tidy for plain lines."""


class LiveProgress(ProgressLines):
    """On a terminal: one live line (rich), refreshed a few times a second; the last line
    of each phase stays on screen."""

    def __init__(self, big_t: float | None, console: Console = err):
        from rich.live import Live

        super().__init__(big_t, interval=0.25, console=console)
        self._live = Live("", console=console, refresh_per_second=4, transient=False)
        self._live.start()
        self._text = ""
        self._text_label = None  # the phase of the progress line in _text
        self._status = False  # whether the live line is a compilation status

    def _keep_last_line(self, label) -> None:
        """Print the finished phase's last progress line before ``label``'s replaces it."""
        from rich.text import Text

        if self._text and not self._status and self._text_label != label:
            self.console.print(Text.from_markup(self._text))
            self._text = ""

    def __call__(self, label, n, t, dt, cfl, t0, t_end, extras=None) -> None:
        from rich.text import Text

        self._phase_change(label, n, t)
        self._keep_last_line(label)
        now = self._clock()
        if now - self._last < self.interval and t < t_end:
            return
        self._last = now
        self._text = self.line(label, n, t, dt, cfl, t0, t_end, extras)
        self._text_label, self._status = label, False
        self._live.update(Text.from_markup(self._text))

    def compiling(self, label: str, active: bool, seconds: float) -> None:
        """The live line says that numba compiles (``active``) or has compiled kernels in
        phase ``label`` (``seconds`` so far in it) until the phase's next progress line."""
        from rich.text import Text

        self._keep_last_line(label)
        if active:
            text = f"[cyan]{label}[/] {COMPILING} {seconds:.0f} s"
        else:
            text = f"[cyan]{label}[/] compiled numba kernels: {seconds:.0f} s"
        self._text, self._text_label, self._status = text, label, True
        self._live.update(Text.from_markup(text))

    def close(self) -> None:
        self._live.stop()


def run_progress(big_t: float | None) -> ProgressLines:
    """A live line on a terminal, plain lines otherwise (logs, pipes, CI)."""
    return LiveProgress(big_t) if err.is_terminal else ProgressLines(big_t)


def stats_tables(summary: dict, table: list[dict]):
    """The log-law fit, fluxes, bed-load layer and Table II of ``saltate stats``."""
    from rich.console import Group

    law = summary["loglaw"]
    t1 = Table(title="Flow and sediment transport")
    t1.add_column("quantity")
    t1.add_column("value", justify="right")
    t1.add_row("u_tau [m/s]", _fmt(summary["u_tau"]))
    t1.add_row(
        f"log-law fit ({law['fitted_on']}): yb [m]", f"{law['yb']:.4g} ± {law['yb_std']:.2g}"
    )
    t1.add_row("ks [m]", f"{law['ks']:.4g} ± {law['ks_std']:.2g}")
    t1.add_row("fit range y [m]", f"{law['y_range'][0]:.4g} – {law['y_range'][1]:.4g}")
    t1.add_row("effective depth h = Ly - yb [m]", _fmt(summary["effective_depth"]))
    t1.add_row("bed shear stress at yb [Pa]", _fmt(summary.get("bed_shear_stress")))
    t1.add_row("u_tau from it [m/s]", _fmt(summary.get("u_tau_at_yb")))
    flux = summary.get("flux") or {}
    t1.add_row("phi (flux profile)", _fmt(flux.get("phi_profile")))
    t1.add_row("phi (mean particle velocities)", _fmt(flux.get("phi_particles")))
    hist = flux.get("phi_particles_histories")
    if hist:
        t1.add_row("phi (particle histories)", f"{hist['mean']:.4g} ± {hist['stderr']:.2g}")
    t1.add_row("bed-load layer height / D", _fmt(summary.get("bedload_layer_height_over_D")))
    t1.add_row("bed-load layer height / h", _fmt(summary.get("bedload_layer_height_over_h")))
    for tag, peak in (summary.get("u_rms_peak") or {}).items():
        t1.add_row(
            f"u_rms / u_tau near-bed peak ({tag.replace('_', ' ')})",
            f"{peak['value']:.3g} at Y/h {peak['Y_over_h']:.3g}",
        )
    share = summary.get("fluid_stress_share")
    if share:
        t1.add_row("fluid share of the shear stress at P1", _fmt(share["at_crest"]))
        t1.add_row(
            "  at the two-phase stress peak",
            f"{share['at_two_phase_peak']:.3g} at Y/h {share['two_phase_peak_Y_over_h']:.3g}",
        )
    for tag, drift in (summary.get("stationarity") or {}).items():
        t1.add_row(
            f"bulk-velocity drift over the {tag.replace('_', '-')} window / body force",
            _fmt(drift["over_force"], ".2g"),
        )
    om = summary.get("omega_z_plateau")
    if om:
        lo, hi = om["Y_over_h_range"]
        t1.add_row("omega_z D / u_tau plateau", f"{om['value']:.3g} (Y/h {lo:.2g} – {hi:.2g})")
    parts = [t1]
    if table:
        parts.append(saltation_table(summary, table))
    return Group(*parts)


_HIDDEN = ("quantity", "this_run_mean", "this_run_std", "this_run_n")


def saltation_table(summary: dict, table: list[dict]) -> Table:
    """Table II: this run's saltation statistics beside the paper's sources."""
    sal = summary.get("saltation", {})
    t = Table(title=f"Saltation (Table II), {sal.get('count', 0)} saltations")
    for key in table[0]:
        if key not in _HIDDEN:
            t.add_column(key)
    for row in table:
        t.add_row(*[str(v) for k, v in row.items() if k not in _HIDDEN])
    return t
