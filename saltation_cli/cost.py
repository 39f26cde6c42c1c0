"""Cost model behind ``saltate validate``: memory and core-hours a case will take.

The time figures are per-unit costs measured by ``saltate bench`` and recorded in
``benchmarks/README.md``: the single-phase step by scheme (``bench fluid``); for phases with
resolved spheres the laden/single-phase ratio of ``bench ibm`` (a 192 x 96 x 128 subdomain
of the paper's bed, D/dx = 16, 0.068 markers per cell against the paper's 0.052).
``basis`` says which figures are in use.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

# float64 arrays per cell: u, v, w, p; AB2 right-hand sides now and before (6); eddy
# viscosity; solid fraction; pressure right-hand side; the FFT work array (about 2 real
# arrays for the half-spectrum complex field). The IBM forces the velocity in place and
# keeps its forces on the markers: no Eulerian force field.
FLOAT64_ARRAYS_PER_CELL = 4 + 6 + 1 + 1 + 1 + 2
# one marker: position, offset, weight, owner (64 B); target velocity and summed impulse
# (48); its precomputed stencils - 6 rows of 3 uint32 indices and 3 float64 weights, 6
# counts, the slab order (230, roma3); the sweep's marker force and its sum (48)
BYTES_PER_MARKER = 64 + 48 + 230 + 48
BYTES_PER_PARTICLE = 8 * 40  # state, loads, history (contact pairs counted apart)
BYTES_PER_CONTACT = 8 * 8  # pair ids, tangential spring, age


@dataclass(frozen=True)
class CostFigures:
    """Core-nanoseconds per cell per step, by scheme, and where the figures come from."""

    fluid_ns_per_cell_step: dict[str, float]
    laden_factor: float
    basis: str
    label: str


MEASURED_FIGURES = CostFigures(
    # saltate bench fluid, 256x128x128, 1 thread (benchmarks/README.md, 2026-12-13)
    fluid_ns_per_cell_step={"ab2": 61.2, "rk3": 176.8},
    # resolved spheres: saltate bench ibm, 1 thread, laden 107.9 over single-phase 54.9
    laden_factor=107.9 / 54.9,
    basis=(
        "saltate bench fluid on this 2-core machine (256x128x128, 1 thread: AB2 61.2,"
        " RK3 176.8 core-ns/cell/step; benchmarks/README.md); phases with resolved spheres"
        " scaled by saltate bench ibm's laden/single-phase ratio 107.9/54.9 (paper-bed"
        " subdomain, D/dx 16, 1 thread); the bed phase's DEM settling is not counted"
    ),
    label="saltate bench fluid and bench ibm figures",
)


def ghost_factor(cells: tuple[int, int, int], ghosts: int = 1) -> float:
    """Stored cells over interior cells for ``ghosts`` ghost layers on every face."""
    inner = math.prod(cells)
    return math.prod(n + 2 * ghosts for n in cells) / inner


def memory_bytes(
    cells: tuple[int, int, int],
    markers: int = 0,
    particles: int = 0,
    contacts: int = 0,
    ghosts: int = 1,
) -> int:
    """Estimated peak memory of the DNS phase [bytes] (of a block of ``cells`` with
    ``ghosts`` ghost layers: the whole grid, or one rank's block)."""
    fluid = 8 * FLOAT64_ARRAYS_PER_CELL * math.prod(cells) * ghost_factor(cells, ghosts)
    solid = BYTES_PER_MARKER * markers + BYTES_PER_PARTICLE * particles
    return int(fluid + solid + BYTES_PER_CONTACT * contacts)


def core_hours(
    cell_steps: float, laden: bool, scheme: str = "ab2", figures: CostFigures = MEASURED_FIGURES
) -> float:
    """Core-hours of ``cell_steps`` (cells x steps), single phase or with resolved spheres."""
    ns = figures.fluid_ns_per_cell_step[scheme] * (figures.laden_factor if laden else 1.0)
    return cell_steps * ns * 1e-9 / 3600.0


def format_bytes(n: float | None) -> str:
    """A byte count in binary units, 3 significant digits ("1.5 GiB"); "—" for None."""
    if n is None:
        return "—"
    size = float(n)
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if size < 1024 or unit == "TiB":
            return f"{size:.3g} {unit}"
        size /= 1024
    return f"{n} B"
