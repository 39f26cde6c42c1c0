"""The host's own figures, measured beside every ``saltate bench`` figure.

A STREAM-like triad gives the memory bandwidth on the bench's threads, and a gather test
(one core, cache-resident arrays) gives the cost of the indexed loads the IBM and DEM
kernels are made of. With them a bench figure from one host can be read against another's:
the fluid step is also reported against its bandwidth floor, the bytes it must move per
cell (:data:`AB2_PASSES`) divided by the triad bandwidth.

Conventions
-----------
Bytes are counted as STREAM counts them: every array a loop reads once and every array it
writes once, 8 B per float64, and no write-allocate traffic (a store to a line not in
cache costs a read of the line as well on hosts without non-temporal stores; neither the
triad's 24 B/element nor the step's bytes per cell count it, so the ratio stays fair).
"""

from __future__ import annotations

import platform
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numba
import numpy as np
from numba import njit, prange

# -- kernels ------------------------------------------------------------------------------


@njit(cache=True, parallel=True)
def fill_constant(a, value):  # pragma: no cover - compiled
    """Write a[:] = value (in parallel: the first touch places the pages)."""
    for i in prange(a.size):
        a[i] = value


@njit(cache=True, parallel=True)
def triad(a, b, c, s):  # pragma: no cover - compiled
    """Write a[i] = b[i] + s c[i] (STREAM triad; 24 B per element counted)."""
    for i in prange(a.size):
        a[i] = b[i] + s * c[i]


@njit(cache=True, parallel=True)
def copy_into(out, x):  # pragma: no cover - compiled
    """Write out[i] = x[i] (the plain copy the gathers are measured against)."""
    for i in prange(out.size):
        out[i] = x[i]


@njit(cache=True, parallel=True)
def gather_into(out, x, idx):  # pragma: no cover - compiled
    """Write out[i] = x[idx[i]].

    LLVM vectorizes this loop with vector gathers only as a ``prange`` loop: on the
    AVX-512 host (Xeon, Ice Lake) where it was written,
    ``numba.njit(sig, parallel=True)(gather_into.py_func).inspect_asm(sig)`` for
    (float64[::1], float64[::1], int64[::1]) shows ``vgatherqpd`` on ymm registers
    (4 lanes, LLVM's 256-bit preference), while the same loop under ``range`` without
    ``parallel`` compiles to scalar loads, unrolled by 4 (presumably because the store to
    ``out`` might alias ``x`` there). So the sequential-index figure measures the vector
    gather instruction, which an indexed load in a ``prange`` loop can compile to.
    """
    for i in prange(out.size):
        out[i] = x[idx[i]]


# -- the figures --------------------------------------------------------------------------

TRIAD_ELEMENTS = 2**24  # 3 arrays of 128 MiB: several times a server's last-level cache
GATHER_ELEMENTS = 2**17  # 1 MiB of float64 gathered from, 3 MiB with index and output


@dataclass
class MachineFigures:
    """Bandwidth and gather figures of this host, measured in this process.

    Attributes
    ----------
    threads : numba threads of the triad (the bench's).
    triad_gb_s : best triad bandwidth [GB/s = 1e9 B/s], 24 B per element.
    copy_ns, indexed_ns, random_ns : ns per element, one core, of ``out[i] = x[i]``,
        ``out[i] = x[idx[i]]`` with ``idx[i] = i`` and with ``idx`` a random permutation,
        ``x`` of ``gather_bytes`` (cache resident).
    triad_bytes, gather_bytes : sizes measured over [B] (the three triad arrays; ``x``).
    cpu : model name from /proc/cpuinfo (else ``platform.processor()``).
    threading_layer, numba, numpy : numba's threading layer and the library versions.
    seconds : wall time of the whole measurement, compilation included [s].
    """

    threads: int
    triad_gb_s: float
    copy_ns: float
    indexed_ns: float
    random_ns: float
    triad_bytes: int
    gather_bytes: int
    cpu: str
    threading_layer: str
    numba: str
    numpy: str
    seconds: float

    def as_dict(self) -> dict:
        return asdict(self)


def cpu_model() -> str:
    """The CPU's model name (first ``model name`` of /proc/cpuinfo, else the platform's)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            if key.strip() == "model name" and value.strip():
                return value.strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def _best(fn, repeats: int) -> float:
    """Best wall time of ``repeats`` calls of ``fn`` after one warm-up call [s]."""
    fn()  # compiles (or loads from the cache) and warms the caches
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _time_triad(n: int, repeats: int) -> float:
    """Best time of one triad over arrays of ``n`` float64 [s]."""
    a, b, c = np.empty(n), np.empty(n), np.empty(n)
    for arr, value in ((a, 0.0), (b, 1.0), (c, 2.0)):
        fill_constant(arr, value)
    return _best(lambda: triad(a, b, c, 3.0), repeats)


def _time_gathers(n: int, repeats: int) -> tuple[float, float, float]:
    """ns per element of the copy, the sequential-index and the random-index gather."""
    rng = np.random.default_rng(0)
    x = rng.standard_normal(n)
    out = np.empty_like(x)
    sequential = np.arange(n, dtype=np.int64)
    shuffled = rng.permutation(n).astype(np.int64)
    inner = max(1, 2**20 // n)  # at least ~1e6 elements a timed call

    def repeated(fn, *args):
        def run():
            for _ in range(inner):
                fn(*args)

        return run

    per_element = 1e9 / (inner * n)
    return (
        _best(repeated(copy_into, out, x), repeats) * per_element,
        _best(repeated(gather_into, out, x, sequential), repeats) * per_element,
        _best(repeated(gather_into, out, x, shuffled), repeats) * per_element,
    )


def measure_machine(
    threads: int,
    triad_elements: int = TRIAD_ELEMENTS,
    gather_elements: int = GATHER_ELEMENTS,
    repeats: int = 5,
) -> MachineFigures:
    """Measure the triad bandwidth on ``threads`` threads and the one-core gather costs.

    Each figure is the best of ``repeats`` timed calls after a warm-up call, so neither
    compilation nor first-touch page faults are counted. The triad counts 24 B per
    element (two reads, one write; STREAM's convention, no write-allocate). Numba's
    thread count is restored afterwards. About 1 s with the default sizes (384 MiB for the
    triad, freed before it returns), once the kernels are in numba's cache.
    """
    t_start = time.perf_counter()
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(threads)
        t_triad = _time_triad(triad_elements, repeats)
        layer = numba.threading_layer()
        numba.set_num_threads(1)  # the gathers: one core's figure
        t_copy, t_indexed, t_random = _time_gathers(gather_elements, repeats)
    finally:
        numba.set_num_threads(before)
    return MachineFigures(
        threads=threads,
        triad_gb_s=24.0 * triad_elements / t_triad * 1e-9,
        copy_ns=t_copy,
        indexed_ns=t_indexed,
        random_ns=t_random,
        triad_bytes=3 * 8 * triad_elements,
        gather_bytes=8 * gather_elements,
        cpu=cpu_model(),
        threading_layer=str(layer),
        numba=numba.__version__,
        numpy=np.__version__,
        seconds=time.perf_counter() - t_start,
    )


# -- the fluid step's bandwidth floor ------------------------------------------------------

#: Bytes per cell each pass of one AB2 step must move (single phase, no LES; periodic x and
#: z, walls in y; the pressure solver's default ``wall_method="tridiagonal"``), as
#: (pass, arrays read, arrays written, bytes per cell). A float64 field is 8 B per cell; a
#: complex half-spectrum array (nz/2 + 1 of nz modes, 16 B each) is 8 B per cell on large
#: grids, and the real Thomas pivots on the half spectrum 4 B. Each pass streams each array
#: once (stencil neighbours from cache; the Thomas back substitution finds its block of
#: lines, tens of kB, still in cache); the ghost fills touch only boundary planes and count
#: 0 per cell.
AB2_PASSES: tuple[tuple[str, str, str, int], ...] = (
    ("halo fill (x2)", "boundary planes", "boundary planes", 0),
    ("right-hand side", "u v w", "h_x h_y h_z", 6 * 8),
    ("AB2 update", "u v w, h_now, h_old", "u v w", 12 * 8),
    ("divergence", "u v w", "div", 4 * 8),
    ("rFFT along z", "div", "half spectrum", 8 + 8),
    ("FFT along x (in place)", "half spectrum", "half spectrum", 8 + 8),
    ("Thomas sweep along y", "half spectrum, pivots", "half spectrum", 8 + 4 + 8),
    ("inverse FFT along x (in place)", "half spectrum", "half spectrum", 8 + 8),
    ("inverse rFFT along z", "half spectrum", "real result", 8 + 8),
    ("copy into phi", "real result", "phi", 8 + 8),
    ("gradient correction", "u v w, phi", "u v w", 7 * 8),
    ("pressure update", "p, phi", "p", 3 * 8),
)

#: The passes repeated by each of the three RK3 stages: all of AB2's but the pressure update,
#: which RK3 makes once, after the last stage.
_RK3_STAGE = tuple(p for p in AB2_PASSES if p[0] != "pressure update")


def fluid_step_bytes_per_cell(scheme: str) -> int:
    """Bytes one step of ``scheme`` ("ab2" or "rk3") must move per cell.

    AB2: the sum of :data:`AB2_PASSES`, 356 B (48 + 96 + 32 + 100 for the pressure solve +
    56 + 24). RK3: three stages of everything but the pressure update (332 B each), and one
    pressure update: 1020 B. Kernels that sweep the grid once per velocity component (the
    right-hand side reads u, v, w three times) move more; this is the floor of the passes
    as they are split, not of the kernels as written.
    """
    if scheme == "ab2":
        return sum(p[3] for p in AB2_PASSES)
    if scheme == "rk3":
        pressure = sum(p[3] for p in AB2_PASSES if p[0] == "pressure update")
        return 3 * sum(p[3] for p in _RK3_STAGE) + pressure
    raise ValueError(f"unknown time scheme {scheme!r}; known: ['ab2', 'rk3']")


def floor_ns_per_cell(bytes_per_cell: float, triad_gb_s: float) -> float:
    """The time to move ``bytes_per_cell`` at the triad bandwidth [ns per cell]."""
    return bytes_per_cell / triad_gb_s  # B / (1e9 B/s) = ns


def host_line(
    machine: dict,
    floor_ns: float | None = None,
    bytes_per_cell: float | None = None,
    measured_ns: float | None = None,
) -> str:
    """One line of the host's figures (and the step against its floor) for ``saltate bench``."""
    text = (
        f"host: {machine['cpu']}, triad {machine['triad_gb_s']:.1f} GB/s"
        f" ({machine['threads']} thread(s)), copy {machine['copy_ns']:.2f} /"
        f" indexed {machine['indexed_ns']:.2f} / random {machine['random_ns']:.2f}"
        f" ns per element (1 core)"
    )
    if floor_ns is not None and bytes_per_cell is not None:
        text += f"; floor {floor_ns:.1f} ns/cell/step ({bytes_per_cell:.0f} B/cell)"
        if measured_ns is not None:
            text += f" -> measured {measured_ns / floor_ns:.1f}x the floor"
    return text
