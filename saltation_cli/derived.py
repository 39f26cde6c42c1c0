"""The numbers a case implies, computed before anything runs (``saltate validate``).

Dimensionless groups follow Ji et al. (2014), Sec. III.A: Re_D+ = u_tau D / nu,
Re_h+ = u_tau h / nu, Shields theta = u_tau^2 / ((s - 1) |g_y| D), dx+ = dx u_tau / nu,
with u_tau from :mod:`saltation_cli.config.scales`. Markers per sphere follow Uhlmann (2005):
N_L = pi/3 (12 (R/dx)^2 + 1), spacing about one cell over the surface.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from saltation_cli import cost
from saltation_cli.config.particles import AllFixed, AllMobile
from saltation_cli.config.phases import TIMED_KINDS
from saltation_cli.config.resolve import ResolvedCase
from saltation_cli.config.scales import velocity_scale

CONTACTS_PER_PARTICLE = 6  # a dense bed: coordination number about 6


def markers_per_sphere(diameter: float, dx: float) -> int:
    """Uhlmann's marker count pi/3 (12 (R/dx)^2 + 1), rounded."""
    r = 0.5 * diameter / dx
    return round(math.pi / 3.0 * (12.0 * r * r + 1.0))


def viscous_dt_limit(spacing, nu: float) -> float:
    """The explicit (Euler) diffusion limit 1 / (2 nu sum 1/h^2) [s]."""
    return 1.0 / (2.0 * nu * sum(1.0 / h**2 for h in spacing))


def _time_step(rc: ResolvedCase, cells: tuple[int, int, int], u_max: float | None) -> float | None:
    num = rc.case.numerics
    if num.dt is not None:
        return num.dt
    spacing = [L / n for L, n in zip(rc.case.domain.lengths, cells, strict=True)]
    dx = min(spacing)
    viscous = num.viscous_limit * viscous_dt_limit(spacing, rc.case.fluid.kinematic_viscosity)
    if u_max is None:
        return viscous
    return min(num.cfl * dx / u_max, viscous)


def derive(rc: ResolvedCase) -> dict[str, Any]:
    """Every derived quantity of a resolved case, as plain JSON-ready values."""
    case = rc.case
    nu = case.fluid.kinematic_viscosity
    u_tau, h, big_t = rc.scales.u_tau, rc.scales.h, rc.scales.big_t
    gvec = case.gravity.acceleration
    out: dict[str, Any] = {
        "u_tau": u_tau,
        "u_tau_basis": rc.scales.basis,
        "h": h,
        "depth": rc.scales.depth,
        "T": big_t,
        "nu": nu,
        "rho_f": case.fluid.density,
        "g": math.hypot(*gvec),
        "re_h_plus": u_tau * h / nu if u_tau and h else None,
    }
    dx = min(rc.spacing) if rc.spacing else None
    out["dx"] = dx
    out["dx_plus"] = dx * u_tau / nu if dx and u_tau else None
    out["cells"] = {}
    if rc.les_cells is not None:
        out["cells"]["les"] = list(rc.les_cells)
    if rc.dns_cells is not None:
        out["cells"]["dns"] = list(rc.dns_cells)
    _particles(rc, out, dx)
    _time_and_cost(rc, out)
    return out


def _particles(rc: ResolvedCase, out: dict[str, Any], dx: float | None) -> None:
    case = rc.case
    p = case.particles
    keys = ("D", "s", "re_d_plus", "shields", "D_over_dx", "crest_height", "solid_fraction")
    out.update(dict.fromkeys(keys))
    out["markers_per_sphere"] = 0
    out["markers"] = 0
    out["particles"] = {"total": 0, "fixed": 0, "mobile": 0}
    if p is None:
        return
    nu = case.fluid.kinematic_viscosity
    u_tau = rc.scales.u_tau
    diameter = p.material.diameter
    s = p.material.density / case.fluid.density
    gy = abs(case.gravity.acceleration[1])
    out["D"] = diameter
    out["s"] = s
    out["re_d_plus"] = u_tau * diameter / nu if u_tau else None
    out["shields"] = u_tau**2 / ((s - 1.0) * gy * diameter) if u_tau and gy and s != 1 else None
    spheres = rc.spheres
    if spheres is not None:
        total = len(spheres)
        volume = float((math.pi / 6.0 * spheres.diameter**3).sum())
        out["crest_height"] = float((spheres.position[:, 1] + spheres.diameter / 2).max())
    else:  # the generator builds them later
        total = p.source.count
        volume = total * math.pi / 6.0 * diameter**3
        out["crest_height"] = p.source.crest_height
    out["solid_fraction"] = volume / math.prod(case.domain.lengths)
    if rc.fixed is not None:
        fixed = int(rc.fixed.sum())
    elif isinstance(p.mobility, AllFixed):
        fixed = total
    elif isinstance(p.mobility, AllMobile):
        fixed = 0
    else:
        fixed = None  # decided once the generator has built the bed
    out["particles"] = {
        "total": total,
        "fixed": fixed,
        "mobile": None if fixed is None else total - fixed,
    }
    if dx:
        out["D_over_dx"] = diameter / dx
        per = case.ibm.markers_per_sphere or markers_per_sphere(diameter, dx)
        out["markers_per_sphere"] = per
        out["markers"] = per * total


def _time_and_cost(rc: ResolvedCase, out: dict[str, Any]) -> None:
    case = rc.case
    u_max, basis = velocity_scale(rc.case, rc.scales)
    dns = rc.dns_cells
    dt = _time_step(rc, dns, u_max) if dns else None
    out["velocity_scale"] = u_max
    out["velocity_scale_basis"] = basis
    out["dt"] = dt
    out["dt_basis"] = (
        "fixed" if case.numerics.dt is not None else f"CFL {case.numerics.cfl:g} on {basis}"
    )
    out["cfl_estimate"] = u_max * dt / out["dx"] if (u_max and dt and out["dx"]) else None
    big_t = rc.scales.big_t
    out["steps_per_T"] = big_t / dt if (big_t and dt) else None
    laden = case.particles is not None
    phases = []
    total_steps = 0
    core_hours = 0.0
    for phase in case.phases:
        entry: dict[str, Any] = {"kind": phase.kind, "name": phase.name}
        if phase.kind in TIMED_KINDS and dns is not None:
            cells = rc.les_cells if phase.kind == "les_spinup" else dns
            step = _time_step(rc, cells, u_max)
            seconds = phase.seconds(big_t)
            steps = math.ceil(seconds / step * (1 - 1e-12))
            entry.update(grid=list(cells), duration_s=seconds, dt=step, steps=steps)
            entry["duration_T"] = seconds / big_t if big_t else None
            total_steps += steps
            core_hours += cost.core_hours(
                steps * math.prod(cells), laden, str(case.numerics.scheme)
            )
        phases.append(entry)
    out["phases"] = phases
    out["total_steps"] = total_steps
    out["cost_core_hours"] = core_hours
    out["cost_basis"] = cost.MEASURED_FIGURES.basis
    out["cost_basis_short"] = cost.MEASURED_FIGURES.label
    particles = out["particles"]["total"]
    out["memory_bytes"] = (
        cost.memory_bytes(
            dns,
            markers=out["markers"],
            particles=particles,
            contacts=CONTACTS_PER_PARTICLE * particles,
        )
        if dns
        else None
    )
    out["bytes_per_cell"] = out["memory_bytes"] / math.prod(dns) if dns else None


def derive_ranks(rc: ResolvedCase, ranks: int, derived: dict[str, Any]) -> dict[str, Any]:
    """What a run of the case on ``ranks`` ranks implies: its process grid
    (``[run] decomposition`` or the automatic one), the DNS block, ghost layers and memory
    of the largest rank, and the wall time of the whole pipeline at ideal scaling of the
    core-hours of :func:`derive` (communication not counted).

    Raises :class:`~saltation_cli.parallel.decomposition.DecompositionError` (naming
    ``run.decomposition``) where the process grid does not fit.
    """
    from saltation_cli.model import ghost_width
    from saltation_cli.parallel.decomposition import decomposition_for, describe

    dns = rc.dns_cells
    if dns is None:
        return {"ranks": ranks, "note": "no DNS grid: nothing to decompose"}
    ghosts = ghost_width(rc)
    requested = rc.case.run.decomposition
    d = decomposition_for(dns, ranks, tuple(requested) if requested else None, ghosts)
    out = describe(d, ghosts)
    out["requested"] = list(requested) if requested else None
    share = math.prod(d.largest_block()) / math.prod(dns)  # the largest rank's share
    particles = derived["particles"]["total"]
    most = round(particles * share)
    if particles and rc.spheres is not None:  # the bed is known: count it per rank
        from saltation_cli.parallel.particle_exchange import owners

        periodic = tuple(rc.case.domain.boundaries.periodic(a) for a in "xyz")
        per_rank = np.bincount(
            owners(rc.spheres.position, d, rc.case.domain.lengths, periodic),
            minlength=ranks,
        )
        most = int(per_rank.max())
        out["spheres_per_rank"] = {"min": int(per_rank.min()), "max": most, "estimate": False}
    elif particles:  # a generated bed fills every column alike
        out["spheres_per_rank"] = {"min": None, "max": most, "estimate": True}
    if particles:
        out["spheres_per_rank"]["imbalance"] = most * ranks / particles
        out["markers_per_rank"] = round(derived["markers"] * most / particles)
    out["memory_bytes_per_rank"] = cost.memory_bytes(
        d.largest_block(),
        markers=round(derived["markers"] * most / particles) if particles else 0,
        particles=most,
        contacts=round(CONTACTS_PER_PARTICLE * most),
        ghosts=ghosts,
    )
    hours = derived["cost_core_hours"]
    out["wall_hours_ideal"] = hours / ranks if hours is not None else None
    return out
