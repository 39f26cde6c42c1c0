"""The flow solver on a Domain of any ghost width gives the same flow, to the last bit.

The kernels read ghosts and never wrap a periodic index; the halo fills g layers. A
periodic case stepped with one, two and three ghost layers must then agree exactly: the
same arithmetic on the same values, only the storage differs.
"""

from __future__ import annotations

import numpy as np
import pytest

from saltation_cli.domain import Domain
from saltation_cli.fluid.diagnostics import diagnose
from saltation_cli.fluid.les import get_closure
from saltation_cli.fluid.navier_stokes import FluidSolver
from saltation_cli.grid import FREE_SLIP, NO_SLIP, PERIODIC, StaggeredGrid
from saltation_cli.state import FlowState

OPEN_CHANNEL = (PERIODIC, PERIODIC, NO_SLIP, FREE_SLIP, PERIODIC, PERIODIC)
PERIODIC_BOX = (PERIODIC,) * 6
CASES = {
    "open channel, AB2, WALE": (OPEN_CHANNEL, "ab2", "wale"),
    "open channel, RK3, DNS": (OPEN_CHANNEL, "rk3", None),
    "open channel, AB2, Smagorinsky": (OPEN_CHANNEL, "ab2", "smagorinsky"),
    "periodic box, AB2, DNS": (PERIODIC_BOX, "ab2", None),
}
CELLS = (12, 8, 10)


def _run(faces, scheme, closure, ghosts: int, steps: int = 4):
    """``steps`` steps of a perturbed flow at a constant flow rate; the interior fields."""
    grid = StaggeredGrid(CELLS, (1.2, 0.5, 0.9), faces)
    dom = Domain(grid, ghosts=ghosts)
    solver = FluidSolver(
        dom,
        2e-3,
        body_force=(0.5, 0.0, 0.0),
        bulk_velocity=1.0,
        scheme=scheme,
        closure=get_closure(closure) if closure else None,
        u_tau=0.06,
    )
    state = FlowState.zeros(dom)
    noise = np.random.default_rng(7).standard_normal((3, *CELLS))  # one noise for every g
    dom.interior_of(state.vel)[...] = 0.2 * noise
    dom.interior_of(state.vel)[0] += 1.0
    solver.project(state.vel, 1.0)
    solver.halo.fill_velocity(state.vel)
    rows = []
    for _ in range(steps):
        dt = solver.stable_dt(state.vel, 0.4, 0.5)
        solver.step(state, dt)
        rows.append(diagnose(solver, state, dt, dom.new_field()).as_dict())
    return dom.interior_of(state.vel).copy(), dom.interior_of(state.p).copy(), rows


@pytest.mark.parametrize("case", CASES)
def test_ghost_widths_one_two_three_give_the_same_flow(case):
    faces, scheme, closure = CASES[case]
    vel1, p1, rows1 = _run(faces, scheme, closure, ghosts=1)
    assert np.abs(vel1[1]).max() > 1e-3  # the flow moved (not a trivial agreement)
    for g in (2, 3):
        vel, p, rows = _run(faces, scheme, closure, ghosts=g)
        np.testing.assert_array_equal(vel, vel1, err_msg=f"velocity, ghosts {g}")
        np.testing.assert_array_equal(p, p1, err_msg=f"pressure, ghosts {g}")
        assert rows == rows1, f"diagnostics, ghosts {g}"


def test_a_bare_grid_is_the_one_ghost_domain():
    grid = StaggeredGrid(CELLS, (1.2, 0.5, 0.9), OPEN_CHANNEL)
    solver = FluidSolver(grid, 1e-3)
    assert solver.domain.ghosts == 1 and solver.domain.grid is grid
    np.testing.assert_array_equal(solver.ranges, grid.ranges())
