"""The model: grid + flow state + solver, built from a resolved case (``from_case``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from saltation_cli.config.resolve import ResolvedCase
from saltation_cli.fluid import initial
from saltation_cli.fluid.les import CLOSURES, get_closure
from saltation_cli.fluid.navier_stokes import FluidSolver
from saltation_cli.grid import StaggeredGrid
from saltation_cli.state import FlowState


@dataclass
class FluidModel:
    """What a single-phase run advances: grid, solver and state."""

    grid: StaggeredGrid
    solver: FluidSolver
    state: FlowState

    def step(self, dt: float) -> None:
        """Advance by ``dt`` [s]."""
        self.solver.step(self.state, dt)

    @classmethod
    def from_case(
        cls,
        rc: ResolvedCase,
        *,
        cells: tuple[int, int, int] | None = None,
        les: bool = False,
        workers: int = 1,
    ) -> FluidModel:
        """Grid, solver and initial state of ``rc`` on ``cells`` (the DNS grid by default)."""
        case = rc.case
        names = case.domain.boundaries.names()
        grid = StaggeredGrid.from_names(cells or rc.dns_cells, case.domain.lengths, names)
        closure = None
        if les and case.les.closure != "none":
            closure = (
                get_closure("smagorinsky", a_plus=case.les.van_driest_a_plus)
                if case.les.closure == "smagorinsky"
                else CLOSURES[str(case.les.closure)]
            )
        solver = FluidSolver(
            grid,
            case.fluid.kinematic_viscosity,
            body_force=case.forcing.body_force or (0.0, 0.0, 0.0),
            bulk_velocity=case.forcing.bulk_velocity,
            closure=closure,
            closure_constant=case.les.constant,
            u_tau=rc.scales.u_tau,
            scheme=str(case.numerics.scheme),
            workers=workers,
        )
        state = FlowState.zeros(grid)
        state.vel[...] = initial_velocity(rc, solver)
        return cls(grid, solver, state)


def initial_velocity(rc: ResolvedCase, solver: FluidSolver) -> np.ndarray:
    """The velocity the case starts from (``[initial]``)."""
    case = rc.case
    grid = solver.grid
    init = case.initial
    kind = init.kind
    channel = initial.channel_kind(grid) is not None and grid.periodic[0]
    driven = case.forcing.driven
    if kind == "auto":
        kind = "channel" if (channel and driven) else "rest"
    if kind == "rest":
        return grid.new_velocity()
    if kind == "file":
        path = rc.base_dir / init.path
        return initial.read_velocity_file(path, grid)
    if not channel:
        raise ValueError(f"initial kind '{kind}' needs a channel (periodic x, no-slip y = 0)")
    nu = case.fluid.kinematic_viscosity
    if case.forcing.bulk_velocity is not None:
        laminar = case.forcing.bulk_velocity
    else:
        laminar = initial.laminar_bulk(grid, nu, (case.forcing.body_force or (0, 0, 0))[0])
    if kind == "laminar":
        bulk = laminar
        amplitude = init.perturbation or 0.0
    else:  # channel
        turbulent = (
            initial.turbulent_bulk(rc.scales.u_tau, rc.scales.h, nu) if rc.scales.u_tau else 0.0
        )
        bulk = init.bulk_velocity or (min(laminar, turbulent) if turbulent > 0 else laminar)
        amplitude = 0.1 if init.perturbation is None else init.perturbation
    rng = np.random.default_rng(case.run.seed)
    return initial.perturbed_channel(solver, bulk, amplitude, rng)
