"""Time one pressure solve per FFT backend and wall method (x, z periodic, y walls).

Usage::

    python benchmarks/poisson_backends.py [--grid 256x128x128 128x64x64] [--repeat 5]

Backends: ``numpy.fft`` (no cosine transform, so tridiagonal wall method only, one thread),
``scipy.fft`` with ``workers=1`` and ``2``, and ``pyfftw`` through its ``scipy.fft``
backend (``scipy.fft.set_backend``) when it is importable. For each it prints the best and
the median wall time of ``--repeat`` solves (after one warm-up solve) as ns per cell per
solve, and the relative residual ``max|L phi - rhs| / max|rhs|`` as a correctness check.
Results are recorded in ``benchmarks/POISSON.md``.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import platform
import statistics
import time

import numba
import numpy as np
import scipy
import scipy.fft

from saltation_cli.fluid.poisson import PoissonSolver, laplacian_reference

try:  # measurement only; pyfftw is not a dependency of saltate
    import pyfftw
    import pyfftw.interfaces.cache
    import pyfftw.interfaces.scipy_fft
except ImportError:  # pragma: no cover - optional
    pyfftw = None

PERIODIC = (True, False, True)


class NumpyFFTPoissonSolver(PoissonSolver):
    """The solver with ``numpy.fft`` for the periodic axes (no workers, no cosine transform)."""

    def _rfftn(self, x):
        return np.fft.rfftn(x, axes=self._fft_axes)

    def _irfftn(self, x):
        if len(self._fft_axes) > 1:
            x = np.fft.ifftn(x, axes=self._fft_axes[:-1])
        return np.fft.irfft(x, n=self._fft_sizes[-1], axis=self._fft_axes[-1])


class PyfftwPoissonSolver(PoissonSolver):
    """The solver with FFTW's own multi-axis inverse (faster there than the split one)."""

    def _irfftn(self, x):
        return scipy.fft.irfftn(x, s=self._fft_sizes, axes=self._fft_axes, workers=self.workers)


def parse_grid(text: str) -> tuple[int, int, int]:
    parts = text.lower().split("x")
    if len(parts) != 3 or not all(p.isdigit() and int(p) > 0 for p in parts):
        raise argparse.ArgumentTypeError(f"grid must look like 256x128x128, got {text!r}")
    return tuple(int(p) for p in parts)


def time_solver(solver: PoissonSolver, rhs: np.ndarray, repeat: int, backend) -> tuple:
    ctx = scipy.fft.set_backend(backend) if backend is not None else contextlib.nullcontext()
    out = np.empty_like(rhs)
    with ctx:
        solver.solve(rhs, out=out)  # warm-up: plans, numba compile/cache load
        times = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            solver.solve(rhs, out=out)
            times.append(time.perf_counter() - t0)
    residual = np.abs(laplacian_reference(out, solver.spacing, solver.periodic) - rhs).max()
    return min(times), statistics.median(times), residual / np.abs(rhs).max()


def cases():
    yield "numpy.fft", NumpyFFTPoissonSolver, None, "tridiagonal", 1
    for method in ("dct", "tridiagonal"):
        for workers in (1, 2):
            yield "scipy.fft", PoissonSolver, None, method, workers
    if pyfftw is not None:
        for method in ("dct", "tridiagonal"):
            for workers in (1, 2):
                yield "pyfftw", PyfftwPoissonSolver, pyfftw.interfaces.scipy_fft, method, workers


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--grid", type=parse_grid, nargs="+", default=[(256, 128, 128), (128, 64, 64)]
    )
    parser.add_argument("--repeat", type=int, default=5, help="timed solves per case")
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error("--repeat must be >= 1")

    if pyfftw is not None:
        pyfftw.interfaces.cache.enable()
        pyfftw.interfaces.cache.set_keepalive_time(600.0)
        pyfftw.config.PLANNER_EFFORT = "FFTW_MEASURE"
    print(
        f"# {platform.processor() or platform.machine()}, {os.cpu_count()} cores,"
        f" numpy {np.__version__}, scipy {scipy.__version__}, numba {numba.__version__}"
        f" ({numba.config.NUMBA_NUM_THREADS} threads)"
        + (f", pyfftw {pyfftw.__version__} (FFTW_MEASURE)" if pyfftw is not None else "")
    )
    print(f"# periodic {PERIODIC}; best / median of {args.repeat} solves after one warm-up")
    rng = np.random.default_rng(1)
    for cells in args.grid:
        ncell = int(np.prod(cells))
        spacing = (2.0 / cells[0], 1.0 / cells[1], 1.0 / cells[2])
        rhs = rng.standard_normal(cells)
        rhs -= rhs.mean()
        print(f"\ngrid {cells[0]}x{cells[1]}x{cells[2]} ({ncell} cells)")
        print(
            f"{'backend':<10} {'wall':<12} {'workers':>7} {'best ns/cell':>13} "
            f"{'median ns/cell':>15} {'residual':>9}"
        )
        for name, cls, backend, method, workers in cases():
            solver = cls(cells, spacing, PERIODIC, wall_method=method, workers=workers)
            best, median, res = time_solver(solver, rhs, args.repeat, backend)
            print(
                f"{name:<10} {method:<12} {workers:>7} {best / ncell * 1e9:>13.1f} "
                f"{median / ncell * 1e9:>15.1f} {res:>9.1e}",
                flush=True,
            )


if __name__ == "__main__":
    main()
