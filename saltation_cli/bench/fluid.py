"""``saltate bench fluid``: ns per cell per step of the single-phase solver.

A closed channel (periodic x and z, no-slip y walls) driven by a body force, started from
a laminar profile with random perturbations, timed over a number of steps after a warm-up
step that also compiles the kernels. Peak RSS is read from the operating system.
"""

from __future__ import annotations

import resource
import sys
import time
from dataclasses import asdict, dataclass

import numpy as np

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
    seconds_per_step: float

    def as_dict(self) -> dict:
        return asdict(self)


def peak_rss_bytes() -> int:
    """Peak resident memory of this process [bytes]."""
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return rss if sys.platform == "darwin" else rss * 1024


def run_fluid_bench(
    cells: tuple[int, int, int], steps: int, scheme: str, threads: int, repeats: int = 1
) -> FluidBenchResult:
    """Time ``steps`` steps of ``scheme`` on a closed channel of ``cells`` cells."""
    import numba

    from saltation_cli.fluid.navier_stokes import FluidSolver
    from saltation_cli.state import FlowState

    numba.set_num_threads(threads)
    faces = (PERIODIC, PERIODIC, NO_SLIP, NO_SLIP, PERIODIC, PERIODIC)
    lengths = (2.0 * np.pi, 2.0, np.pi)
    grid = StaggeredGrid(tuple(cells), lengths, faces)
    solver = FluidSolver(
        grid, 1.0 / 3000.0, body_force=(1.0e-3, 0.0, 0.0), scheme=scheme, workers=threads
    )
    state = FlowState.zeros(grid)
    yc = grid.centres(1)
    state.vel[0] = (1.5 * yc * (2.0 - yc))[None, :, None]
    noise = np.random.default_rng(0)
    for c in range(3):  # component by component: no full-size temporaries
        state.vel[c] += 0.05 * noise.standard_normal(grid.shape)
    solver.project(state.vel, 1.0)
    dt = 0.2 * min(grid.spacing)

    solver.step(state, dt)  # compile and warm up
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(steps):
            solver.step(state, dt)
        best = min(best, (time.perf_counter() - t0) / steps)

    rhs_time = _time(lambda: solver.rhs(state.vel), steps)
    work = solver._phi.copy()
    solve_time = _time(lambda: solver.poisson.solve(work, out=solver._phi), steps)
    n = grid.n_cells
    return FluidBenchResult(
        grid=tuple(cells),
        scheme=scheme,
        threads=threads,
        steps=steps,
        ns_per_cell_step=best / n * 1e9,
        ns_per_cell_pressure_solve=solve_time / n * 1e9,
        ns_per_cell_rhs=rhs_time / n * 1e9,
        bytes_per_cell=peak_rss_bytes() / n,
        seconds_per_step=best,
    )


def _time(fn, repeats: int) -> float:
    fn()
    t0 = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - t0) / repeats
