"""Prototype, not a feature: fixed-sphere direct forcing inside the AB2 step, checked
against Zick & Homsy (1982).

One sphere in a periodic cube (side L, solid fraction phi), driven by a body force f in
Stokes-like flow (nu = 1, L = 1, U << nu / L). Each step: explicit AB2 update, then the
iterative direct forcing on the markers (fixed sphere: V = 0), then the projection. At
steady state the drag balances the body force on the whole box, so
K = F / (6 pi mu a U) = f L^3 / (6 pi nu a U), U the superficial (box-mean) velocity.

    python benchmarks/prototypes/zick_homsy_forcing.py CELLS PHI RETRACTION SWEEPS

Measured 2026-12-13 (roma3, 3 sweeps; K_ZH = 2.810 at phi = 0.064, 4.292 at 0.125):

| cells | D/dx  | phi   | retraction | K      | error  |
|-------|-------|-------|------------|--------|--------|
| 16^3  | 7.94  | 0.064 | 0          | 3.541  | +26 %  |
| 16^3  | 7.94  | 0.064 | 0.3 dx     | 2.942  | +4.7 % |
| 16^3  | 7.94  | 0.064 | 0.5 dx     | 2.600  | -7.5 % |
| 32^3  | 15.88 | 0.064 | 0.3 dx     | 2.829  | +0.7 % |
| 16^3  | 9.93  | 0.125 | 0.3 dx     | 4.452  | +3.7 % |

The shipped version (issue 5) puts this forcing inside both time schemes and runs it as
``saltate verify``; this script stays as the record of the first measurement.
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np

from saltation_cli.fluid.navier_stokes import FluidSolver, bulk_velocity
from saltation_cli.grid import PERIODIC, StaggeredGrid
from saltation_cli.kernels.delta import KERNEL_ROMA3
from saltation_cli.kernels.operators import axpy_update
from saltation_cli.particles.ibm import MarkerSet, direct_forcing
from saltation_cli.state import FlowState


def main(n: int, phi: float, retraction: float, sweeps: int) -> float:
    length, nu, f = 1.0, 1.0, 1.0
    grid = StaggeredGrid((n, n, n), (length,) * 3, (PERIODIC,) * 6)
    radius = 0.5 * length * (6 * phi / math.pi) ** (1 / 3)
    solver = FluidSolver(grid, nu, body_force=(f, 0.0, 0.0))
    state = FlowState.zeros(grid)
    markers = MarkerSet.from_spheres(
        np.array([[0.5, 0.5, 0.5]]),
        np.array([radius]),
        grid.spacing[0],
        retraction=retraction,
        lengths=np.array([length] * 3),
        periodic=np.array([True] * 3),
    )
    target = np.zeros((len(markers.weights), 3))
    force = np.zeros_like(state.vel)
    dt = 0.4 / (2 * nu * 3 / grid.spacing[0] ** 2)
    t0, previous = time.time(), 0.0
    for step in range(1, 400_001):
        history = solver.scheme
        h = solver.rhs(state.vel, history.rhs)
        a, b = (1.5, -0.5) if history.has_history else (1.0, 0.0)
        axpy_update(state.vel, dt, a, h, b, history.rhs_old, solver.body_force, solver.ranges)
        force[...] = 0.0
        direct_forcing(state.vel, grid, markers, target, dt, sweeps, KERNEL_ROMA3, force)
        solver.project(state.vel, dt)
        history.rhs, history.rhs_old = history.rhs_old, history.rhs
        history.has_history = True
        if step % 500 == 0:
            u = bulk_velocity(grid, state.vel)
            if abs(u - previous) < 1e-7 * abs(u):
                break
            previous = u
    k = f * length**3 / (6 * math.pi * nu * radius * u)
    print(
        f"cells {n}^3, D/dx {2 * radius / grid.spacing[0]:.2f}, phi {phi}, retraction"
        f" {retraction} dx, {sweeps} sweeps: {step} steps, U {u:.6g}, K {k:.4f}"
        f" ({time.time() - t0:.0f} s)"
    )
    return k


if __name__ == "__main__":
    main(int(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4]))
