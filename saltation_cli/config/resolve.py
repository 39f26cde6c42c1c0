"""From a schema-valid :class:`Case` to a :class:`ResolvedCase`: grids, spheres, scales.

All cross-section checks run here, before anything large is allocated: periodic faces in
pairs, whole cell counts, divisibility by the LES factor, particle resolution D/dx, spheres
inside the box and not overlapping, a sane phase order, and units in T only where a
friction velocity exists. Every finding is a :class:`Problem` with its TOML key path.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from saltation_cli.bed.case_spheres import check_case_spheres, load_case_spheres
from saltation_cli.bed.sphere_file import SphereSet
from saltation_cli.config.case import Case
from saltation_cli.config.domain import AXES, FaceBC
from saltation_cli.config.particles import (
    GeneratorSource,
)
from saltation_cli.config.phases import TIMED_KINDS
from saltation_cli.config.problems import CaseError, Problem, Severity
from saltation_cli.config.scales import FlowScales, flow_scales

MIN_CELLS_PER_DIAMETER = 8.0
WARN_CELLS_PER_DIAMETER = 12.0
_WHOLE_TOL = 1e-6


@dataclass
class ResolvedCase:
    """A checked case with what follows from it; plain values, no large arrays yet."""

    case: Case
    base_dir: Path
    scales: FlowScales
    dns_cells: tuple[int, int, int] | None = None
    les_cells: tuple[int, int, int] | None = None
    spheres: SphereSet | None = None
    fixed: np.ndarray | None = None
    warnings: list[Problem] = field(default_factory=list)

    @property
    def spacing(self) -> tuple[float, float, float] | None:
        """DNS cell size (dx, dy, dz) [m]."""
        if self.dns_cells is None:
            return None
        return tuple(L / n for L, n in zip(self.case.domain.lengths, self.dns_cells, strict=True))

    @property
    def phase_kinds(self) -> list[str]:
        """The phase kinds in order."""
        return [p.kind for p in self.case.phases]


class _Findings:
    """Collects problems; ``error``/``warn`` record one with its key path."""

    def __init__(self) -> None:
        self.items: list[Problem] = []

    def error(self, path: str, message: str) -> None:
        self.items.append(Problem(path, message, Severity.error))

    def warn(self, path: str, message: str) -> None:
        self.items.append(Problem(path, message, Severity.warning))

    @property
    def has_errors(self) -> bool:
        return any(p.severity is Severity.error for p in self.items)


def resolve_case(case: Case, base_dir: Path) -> ResolvedCase:
    """Run every cross-section check; raise :class:`CaseError` listing all errors found."""
    out = ResolvedCase(case=case, base_dir=base_dir, scales=flow_scales(case))
    found = _Findings()
    _check_boundaries(case, found)
    _check_forcing(case, out.scales, found)
    out.spheres = load_case_spheres(case, base_dir, found)
    _resolve_grid(case, out, found)
    if out.spheres is not None:
        out.fixed = check_case_spheres(case, out.spheres, found)
    _check_phases(case, out, found)
    _check_units_of_T(case, out.scales, found)
    _check_ibm_and_numerics(case, out, found)
    _check_history_spheres(case, out, found)
    _check_bed_source(case, found)
    _check_buoyancy(case, found)
    if not found.has_errors:
        _check_memory(out, found)
    out.warnings = [p for p in found.items if p.severity is Severity.warning]
    if found.has_errors:
        raise CaseError(found.items)
    return out


def _check_history_spheres(case: Case, out: ResolvedCase, found: _Findings) -> None:
    """output.history_spheres: ids of mobile spheres of the bed (when the bed is known)."""
    ids = case.output.history_spheres
    if ids is None:
        return
    if case.particles is None:
        found.error("output.history_spheres", "the case has no spheres")
        return
    count = None
    if out.spheres is not None:
        count = len(out.spheres)
    elif hasattr(case.particles.source, "count"):
        count = case.particles.source.count
    for k, i in enumerate(ids):
        if i < 0 or (count is not None and i >= count):
            found.error(
                f"output.history_spheres[{k}]", f"no sphere {i}: the bed has ids 0..{count - 1}"
            )
        elif out.fixed is not None and out.fixed[i]:
            found.warn(f"output.history_spheres[{k}]", f"sphere {i} is fixed: it has no history")


def _check_boundaries(case: Case, found: _Findings) -> None:
    bcs = case.domain.boundaries
    for axis in AXES:
        low, high = bcs.pair(axis)
        if (low is FaceBC.periodic) != (high is FaceBC.periodic):
            odd = f"{axis}_high" if low is FaceBC.periodic else f"{axis}_low"
            other = f"{axis}_low" if odd.endswith("high") else f"{axis}_high"
            found.error(
                f"domain.boundaries.{odd}",
                f"periodic faces come in pairs: {other} is periodic but {odd} is"
                f" '{getattr(bcs, odd)}'",
            )
    if case.domain.bed_level >= case.domain.lengths[1]:
        found.error(
            "domain.bed_level",
            f"must lie below the box top Ly = {case.domain.lengths[1]:g} m,"
            f" got {case.domain.bed_level:g}",
        )


def _check_forcing(case: Case, scales: FlowScales, found: _Findings) -> None:
    forcing = case.forcing
    if forcing.bulk_velocity is not None and not case.domain.boundaries.periodic("x"):
        found.error("forcing.bulk_velocity", "a constant flow rate needs periodic x faces")
    if forcing.bulk_velocity is not None and scales.h is None:
        found.error("forcing.bulk_velocity", "a constant flow rate needs walls on the y faces")


def _resolve_grid(case: Case, out: ResolvedCase, found: _Findings) -> None:
    grid = case.grid
    lengths = case.domain.lengths
    particles = case.particles
    if grid.cells is not None:
        cells = tuple(grid.cells)
    else:
        if particles is None:
            found.error("grid.cells_per_diameter", "needs [particles] to know the diameter D")
            return
        dx = particles.material.diameter / grid.cells_per_diameter
        raw = [L / dx for L in lengths]
        bad = [
            f"L{a}/dx = {n:.6g}"
            for a, n in zip(AXES, raw, strict=True)
            if abs(n - round(n)) > _WHOLE_TOL * n
        ]
        if bad:
            found.error(
                "grid.cells_per_diameter",
                f"cell counts must come out whole with dx = D/{grid.cells_per_diameter:g}:"
                f" {', '.join(bad)}",
            )
            return
        cells = tuple(round(n) for n in raw)
    out.dns_cells = cells
    spacing = [L / n for L, n in zip(lengths, cells, strict=True)]
    if particles is not None:
        if max(spacing) - min(spacing) > 1e-9 * max(spacing):
            found.error(
                "grid.cells",
                "spheres need cubic cells (dx = dy = dz); got "
                + ", ".join(f"d{a} = {d:.4g} m" for a, d in zip(AXES, spacing, strict=True)),
            )
        diameters = out.spheres.diameter if out.spheres is not None else None
        d_min = float(diameters.min()) if diameters is not None else particles.material.diameter
        ratio = d_min / max(spacing)
        key = "grid.cells" if grid.cells is not None else "grid.cells_per_diameter"
        if ratio < MIN_CELLS_PER_DIAMETER:
            found.error(key, f"D/dx must be >= {MIN_CELLS_PER_DIAMETER:g}, got {ratio:.3g}")
        elif ratio < WARN_CELLS_PER_DIAMETER:
            found.warn(
                key,
                f"D/dx = {ratio:.3g} is below {WARN_CELLS_PER_DIAMETER:g}: the near-sphere flow"
                " is under-resolved",
            )
    if "les_spinup" in [p.kind for p in case.phases]:
        factor = grid.les_coarsening
        odd = [f"{a} ({n})" for a, n in zip(AXES, cells, strict=True) if n % factor]
        if odd:
            found.error(
                "grid.les_coarsening",
                f"the grid {'x'.join(map(str, cells))} is not divisible by {factor} along"
                f" {', '.join(odd)}",
            )
        else:
            out.les_cells = tuple(n // factor for n in cells)


def _check_phases(case: Case, out: ResolvedCase, found: _Findings) -> None:
    kinds = out.phase_kinds
    once = ("bed", "les_spinup", "interpolate", "release")
    for kind in once:
        where = [i for i, k in enumerate(kinds) if k == kind]
        for i in where[1:]:
            found.error(f"phases[{i}].kind", f"'{kind}' may appear only once")
    if "bed" in kinds and kinds.index("bed") != 0:
        found.error(f"phases[{kinds.index('bed')}].kind", "'bed' must be the first phase")
    for i, kind in enumerate(kinds):
        if kind in ("bed", "release") and case.particles is None:
            found.error(f"phases[{i}].kind", f"'{kind}' needs a [particles] section")
        if kind == "les_spinup" and (i + 1 >= len(kinds) or kinds[i + 1] != "interpolate"):
            found.error(
                f"phases[{i}].kind",
                "'les_spinup' must be followed directly by 'interpolate' (to reach the DNS grid)",
            )
        if kind == "interpolate" and (i == 0 or kinds[i - 1] != "les_spinup"):
            found.error(f"phases[{i}].kind", "'interpolate' must follow 'les_spinup' directly")
    if "les_spinup" in kinds:
        start = kinds.index("les_spinup")
        for i, kind in enumerate(kinds[:start]):
            if kind in ("dns_develop", "statistics", "release"):
                found.error(
                    f"phases[{i}].kind",
                    f"'{kind}' comes before 'les_spinup'; the LES spin-up starts the flow",
                )
    if "release" in kinds and out.fixed is not None and out.fixed.all():
        found.error(
            f"phases[{kinds.index('release')}].kind",
            "'release' frees no sphere: the mobility rule fixes every sphere",
        )
    if not any(k in TIMED_KINDS for k in kinds):
        found.error("phases", "no phase advances time: the run would have no stop criterion")
    if "les_spinup" in kinds and case.les.closure == "none":
        found.warn("les.closure", "the LES spin-up runs without a subgrid closure")


def _check_units_of_T(case: Case, scales: FlowScales, found: _Findings) -> None:
    if scales.u_tau is not None:
        return
    why = f"T = d/u_tau is undefined here ({scales.basis}); give it in seconds"
    for i, phase in enumerate(case.phases):
        if getattr(phase, "duration_T", None) is not None:
            found.error(f"phases[{i}].duration_T", why)
    for name in ("checkpoint", "fields", "particles", "statistics", "diagnostics"):
        schedule = getattr(case.output, name)
        if schedule is not None and schedule.uses_T:
            found.error(f"output.{name}.every_T", why)


def _check_ibm_and_numerics(case: Case, out: ResolvedCase, found: _Findings) -> None:
    ibm = case.ibm
    if (
        case.particles is not None
        and ibm.slip_tolerance is not None
        and ibm.velocity_scale is None
        and out.scales.u_tau is None
    ):
        found.error(
            "ibm.velocity_scale",
            "slip_tolerance needs a reference velocity: give ibm.velocity_scale [m/s]",
        )
    dt = case.numerics.dt
    if dt is not None and out.dns_cells is not None:
        nu = case.fluid.kinematic_viscosity
        limit = 1.0 / (2.0 * nu * sum(1.0 / h**2 for h in out.spacing))
        if dt > case.numerics.viscous_limit * limit:
            found.warn(
                "numerics.dt",
                f"dt = {dt:g} s exceeds {case.numerics.viscous_limit:g} x the explicit viscous"
                f" limit 1/(2 nu sum 1/h^2) = {limit:.3g} s: diffusion may be unstable",
            )


def _check_bed_source(case: Case, found: _Findings) -> None:
    """A generated bed must fit under the domain top (y is the vertical axis)."""
    particles = case.particles
    if particles is None or not isinstance(particles.source, GeneratorSource):
        return
    crest, top = particles.source.crest_height, case.domain.lengths[1]
    if crest >= top:
        found.error(
            "particles.source.crest_height",
            f"the bed crest {crest:g} m is at or above the domain top (domain.lengths[1] ="
            f" {top:g} m): no flow above the bed",
        )


def _check_buoyancy(case: Case, found: _Findings) -> None:
    """Spheres not heavier than the fluid make the Shields number zero or negative."""
    particles = case.particles
    if particles is None:
        return
    rho_p, rho_f = particles.material.density, case.fluid.density
    if rho_p < rho_f:
        found.warn(
            "particles.material.density",
            f"the spheres ({rho_p:g} kg/m^3) are lighter than the fluid ({rho_f:g} kg/m^3):"
            " the mobile ones rise, the Shields number is negative",
        )
    elif rho_p == rho_f:
        found.warn(
            "particles.material.density",
            "the spheres are as dense as the fluid: neutrally buoyant, no Shields number",
        )


def machine_memory_bytes() -> int | None:
    """Physical memory of this machine [bytes], or None where the OS does not say."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, OSError, ValueError):
        return None


def _check_memory(out: ResolvedCase, found: _Findings) -> None:
    """Warn when the DNS phase's estimated memory exceeds this machine's (the case may be
    meant for a larger one)."""
    from saltation_cli.cost import format_bytes
    from saltation_cli.derived import derive  # the memory model needs the derived counts

    if out.dns_cells is None:
        return
    need, have = derive(out).get("memory_bytes"), machine_memory_bytes()
    if need is None or have is None or need <= have:
        return
    key = "grid.cells" if out.case.grid.cells is not None else "grid.cells_per_diameter"
    found.warn(
        key,
        f"the DNS phase needs about {format_bytes(need)} of memory, more than this machine's"
        f" {format_bytes(have)}",
    )


def load_case(path: Path) -> ResolvedCase:
    """Read, schema-validate and cross-check a case file; raise :class:`CaseError`."""
    from saltation_cli.config.loading import read_case_file

    path = Path(path)
    return resolve_case(read_case_file(path), path.resolve().parent)
