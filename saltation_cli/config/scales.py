"""Characteristic scales a case implies before it runs: u_tau, h, T.

Notes
-----
With a streamwise body force f on an open channel (no-slip bed, free-slip lid) the force
balance over the fluid above the effective bed y_b gives the bed shear stress
tau_w = rho f (Ly - y_b), so u_tau = sqrt(f h) with h = Ly - y_b (Ji et al. 2014,
Sec. III.A). For a closed channel (no-slip on both y faces) each wall carries half:
h = (Ly - y_b) / 2. With a target bulk velocity U_b, u_tau is estimated: laminar,
u_tau = sqrt(3 nu U_b / h) from the parabola U_b = f h^2 / (3 nu); turbulent
(Re_b = 2 h U_b / nu > 2000), Dean's correlation C_f = 0.073 Re_b^(-1/4),
u_tau = U_b sqrt(C_f / 2) (Dean 1978). The depth used for T = d / u_tau is the box height Ly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from saltation_cli.config.case import Case
from saltation_cli.config.domain import FaceBC

LAMINAR_RE_B = 2000.0


@dataclass(frozen=True)
class FlowScales:
    """u_tau [m/s], h [m], depth d [m], T = d/u_tau [s] and how u_tau was found."""

    u_tau: float | None
    h: float | None
    depth: float
    basis: str

    @property
    def big_t(self) -> float | None:
        """T = d / u_tau [s], or None without a friction velocity."""
        return None if not self.u_tau else self.depth / self.u_tau


def channel_half_height(case: Case) -> float | None:
    """h for a channel bounded in y (open: Ly - y_b; closed: (Ly - y_b) / 2), else None."""
    low, high = case.domain.boundaries.pair("y")
    height = case.domain.lengths[1] - case.domain.bed_level
    if low is FaceBC.no_slip and high is FaceBC.free_slip:
        return height
    if low is FaceBC.no_slip and high is FaceBC.no_slip:
        return height / 2.0
    return None


def flow_scales(case: Case) -> FlowScales:
    """Derive u_tau and h from the forcing, the geometry and the fluid."""
    depth = case.domain.lengths[1]
    h = channel_half_height(case)
    nu = case.fluid.kinematic_viscosity
    forcing = case.forcing
    if h is None or h <= 0:
        return FlowScales(None, None, depth, "no channel in y: no friction velocity")
    if forcing.body_force is not None:
        fx = forcing.body_force[0]
        if fx <= 0:
            return FlowScales(None, h, depth, "no positive streamwise body force")
        return FlowScales(math.sqrt(fx * h), h, depth, "force balance sqrt(f_x h)")
    if forcing.bulk_velocity is not None:
        ub = forcing.bulk_velocity
        re_b = 2.0 * h * ub / nu
        if re_b <= LAMINAR_RE_B:
            return FlowScales(math.sqrt(3.0 * nu * ub / h), h, depth, "laminar, sqrt(3 nu U_b / h)")
        cf = 0.073 * re_b**-0.25
        return FlowScales(ub * math.sqrt(cf / 2.0), h, depth, "Dean's correlation from U_b")
    return FlowScales(None, h, depth, "undriven flow: no friction velocity")


def velocity_scale(case: Case, scales: FlowScales) -> tuple[float | None, str]:
    """An estimate of the largest fluid velocity [m/s] and its basis, for the CFL number,
    dt and the DEM's impact speed."""
    u_tau, h = scales.u_tau, scales.h
    nu = case.fluid.kinematic_viscosity
    if case.forcing.bulk_velocity is not None:
        return 1.5 * case.forcing.bulk_velocity, "1.5 U_b"
    if u_tau is not None and h is not None:
        re_h = u_tau * h / nu
        laminar = 0.5 * re_h  # parabola: u_max = f h^2 / (2 nu), the bound for a given force
        turbulent = math.log(re_h) / 0.41 + 5.5 if re_h > 1.0 else laminar
        return u_tau * min(laminar, turbulent), "u_tau min(Re_h+/2, ln(Re_h+)/0.41 + 5.5)"
    if case.particles is not None:
        m = case.particles.material
        g = math.hypot(*case.gravity.acceleration)
        s = m.density / case.fluid.density
        if g > 0 and s != 1.0:
            stokes = abs(s - 1.0) * g * m.diameter**2 / (18.0 * nu)
            newton = math.sqrt(4.0 / 3.0 * abs(s - 1.0) * g * m.diameter / 0.44)
            return min(stokes, newton), "sphere terminal velocity (Stokes or Newton drag)"
        speeds = []
        source = case.particles.source
        for sphere in getattr(source, "spheres", []):
            speeds.append(math.hypot(*sphere.velocity))
        if speeds and max(speeds) > 0:
            return max(speeds), "largest initial sphere speed"
    return None, "no velocity scale"
