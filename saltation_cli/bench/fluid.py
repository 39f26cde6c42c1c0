"""``saltate bench fluid``: ns per cell per step of the single-phase solver.

A closed channel (periodic x and z, no-slip y walls) driven by a body force, started from
a laminar profile with random perturbations, timed over a number of steps after a warm-up
step that also compiles the kernels. Peak RSS is read from the operating system. The
host's triad bandwidth and gather costs are measured after (so that their arrays stay out
of the peak RSS), and the step is set against its bandwidth floor: the bytes per cell of
:func:`~saltation_cli.bench.machine.fluid_step_bytes_per_cell` at the triad bandwidth.
"""

from __future__ import annotations

import resource
import sys
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from saltation_cli.bench.machine import (
    floor_ns_per_cell,
    fluid_step_bytes_per_cell,
    measure_machine,
)
from saltation_cli.grid import NO_SLIP, PERIODIC, StaggeredGrid


@dataclass
class FluidBenchResult:
    """Measured figures of one benchmark run."""

    grid: tuple[int, int, int]
    scheme: str
    threads: int
    steps: int
    ns_per_cell_step: float
    ns_per_cell_pressure_solve: float
    ns_per_cell_rhs: float
    bytes_per_cell: float
    bytes_per_cell_above_runtime: float
    runtime_bytes: int
    seconds_per_step: float
    profile_ns_per_cell: dict[str, float]
    bytes_per_cell_step_floor: float = 0.0
    floor_ns_per_cell_step: float = 0.0
    machine: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        return asdict(self)


def peak_rss_bytes() -> int:
    """Peak resident memory of this process [bytes]."""
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return rss if sys.platform == "darwin" else rss * 1024


def run_fluid_bench(
    cells: tuple[int, int, int], steps: int, scheme: str, threads: int, repeats: int = 3
) -> FluidBenchResult:
    """Time ``steps`` steps of ``scheme`` on a closed channel of ``cells`` cells."""
    import numba

    numba.set_num_threads(threads)
    faces, lengths = CHANNEL_FACES, CHANNEL_LENGTHS
    tiny, tiny_state = _setup(StaggeredGrid((16, 8, 8), lengths, faces), scheme, threads)
    tiny.step(tiny_state, 1e-3)  # compiles every kernel: what stays is the fixed runtime
    runtime = peak_rss_bytes()
    grid = StaggeredGrid(tuple(cells), lengths, faces)
    solver, state = _setup(grid, scheme, threads)
    dt = perturbed_channel(solver, state, np.random.default_rng(0))

    solver.step(state, dt)  # compile and warm up
    best = _time(lambda: solver.step(state, dt), steps, rounds=repeats)

    n = grid.n_cells
    parts = _profile(solver, state, dt, steps)
    rhs_time = parts["right-hand side (halo + kernel)"] * n * 1e-9
    solve_time = parts["pressure solve"] * n * 1e-9
    peak = peak_rss_bytes()
    machine = measure_machine(threads).as_dict()
    floor_bytes = fluid_step_bytes_per_cell(scheme)
    return FluidBenchResult(
        grid=tuple(cells),
        scheme=scheme,
        threads=threads,
        steps=steps,
        ns_per_cell_step=best / n * 1e9,
        ns_per_cell_pressure_solve=solve_time / n * 1e9,
        ns_per_cell_rhs=rhs_time / n * 1e9,
        bytes_per_cell=peak / n,
        bytes_per_cell_above_runtime=(peak - runtime) / n,
        runtime_bytes=runtime,
        seconds_per_step=best,
        profile_ns_per_cell=parts,
        bytes_per_cell_step_floor=float(floor_bytes),
        floor_ns_per_cell_step=floor_ns_per_cell(floor_bytes, machine["triad_gb_s"]),
        machine=machine,
    )


#: The bench's closed channel: periodic x and z, no-slip walls in y.
CHANNEL_FACES = (PERIODIC, PERIODIC, NO_SLIP, NO_SLIP, PERIODIC, PERIODIC)
CHANNEL_LENGTHS = (2.0 * np.pi, 2.0, np.pi)


def perturbed_channel(solver, state, rng) -> float:
    """Start ``state`` (on the solver's domain, any block of the channel) from the
    laminar profile with 5 % random perturbations, projected; return the bench's dt."""
    dom = solver.domain
    yc = dom.centres(1)
    state.vel[0] = (1.5 * yc * (2.0 - yc))[None, :, None]
    for c in range(3):  # component by component: no full-size temporaries
        state.vel[c] += 0.05 * rng.standard_normal(dom.shape)
    solver.project(state.vel, 1.0)
    return 0.2 * min(dom.spacing)


def _setup(grid: StaggeredGrid, scheme: str, threads: int):
    from saltation_cli.fluid.navier_stokes import FluidSolver
    from saltation_cli.state import FlowState

    solver = FluidSolver(
        grid, 1.0 / 3000.0, body_force=(1.0e-3, 0.0, 0.0), scheme=scheme, workers=threads
    )
    return solver, FlowState.zeros(grid)


def _profile(solver, state, dt: float, repeats: int) -> dict[str, float]:
    """ns per cell of each part of an AB2 step, timed one by one."""
    from saltation_cli.kernels import operators as op

    vel, n = state.vel, solver.grid.n_cells
    dom = solver.domain
    phi = dom.new_field()
    work = dom.new_field()
    work_in, phi_in = dom.interior_of(work), dom.interior_of(phi)
    rhs, rhs_old = solver.scheme.rhs, solver.scheme.rhs_old
    parts = {
        "right-hand side (halo + kernel)": lambda: solver.rhs(vel, rhs),
        "  halo fill": lambda: solver.halo.fill_velocity(vel),
        "AB2 update": lambda: op.axpy_update(
            vel, 0.0, 1.5, rhs, -0.5, rhs_old, solver.body_force, solver.ranges
        ),
        "divergence": lambda: op.divergence_f2c(vel, solver.inv_h, 1.0, dom.ghosts, work),
        "pressure solve": lambda: solver.pressure.solve(work_in, out=phi_in),
        "gradient correction": lambda: op.subtract_gradient_c2f(
            vel, phi, 0.0, solver.inv_h, solver.ranges
        ),
        "pressure update": lambda: op.combine_pressure(state.p, phi, 1.0, 0.0, dom.ghosts),
    }
    return {name: _time(fn, repeats) / n * 1e9 for name, fn in parts.items()}


def _time(fn, repeats: int, rounds: int = 3) -> float:
    """Best over ``rounds`` of the mean time of ``repeats`` calls [s]."""
    fn()
    best = np.inf
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(repeats):
            fn()
        best = min(best, (time.perf_counter() - t0) / repeats)
    return best
