"""Cost model behind ``saltate validate``: memory and core-hours a case will take.

The figures are per-unit costs measured by ``saltate bench`` and recorded in
``benchmarks/README.md``. Until saltate has measured its own, the time figures are the
compiled reference solvers' (SPEC §6: CP3d ``channel2nd`` 59 ns/cell/step single phase and
``channelACM`` 139 ns/cell/step with resolved spheres, one core, this 2-core machine), which
saltate aims to match; ``basis`` says which figures are in use.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

# float64 arrays per cell: u, v, w, p; AB2 right-hand sides now and before (6); IBM force (3);
# eddy viscosity; solid fraction; pressure right-hand side; the FFT work array (about 2
# real arrays for the half-spectrum complex field).
FLOAT64_ARRAYS_PER_CELL = 4 + 6 + 3 + 1 + 1 + 1 + 2
BYTES_PER_MARKER = 8 * 16  # position, velocity, force, slip, weights of one marker
BYTES_PER_PARTICLE = 8 * 40  # state, loads, history (contact pairs counted apart)
BYTES_PER_CONTACT = 8 * 8  # pair ids, tangential spring, age


@dataclass(frozen=True)
class CostFigures:
    """Core-nanoseconds per unit of work, and where the figures come from."""

    fluid_ns_per_cell_step: float
    laden_ns_per_cell_step: float
    basis: str
    label: str


REFERENCE_FIGURES = CostFigures(
    fluid_ns_per_cell_step=59.0,
    laden_ns_per_cell_step=139.0,
    basis=(
        "compiled reference solvers on this class of machine (CP3d: 59 core-ns/cell/step"
        " single phase, 139 with resolved spheres; SPEC §6); no saltate benchmark recorded yet"
    ),
    label="CP3d reference figures; no saltate benchmark yet",
)


def ghost_factor(cells: tuple[int, int, int], ghosts: int = 1) -> float:
    """Stored cells over interior cells for ``ghosts`` ghost layers on every face."""
    inner = math.prod(cells)
    return math.prod(n + 2 * ghosts for n in cells) / inner


def memory_bytes(
    cells: tuple[int, int, int], markers: int = 0, particles: int = 0, contacts: int = 0
) -> int:
    """Estimated peak memory of the DNS phase [bytes]."""
    fluid = 8 * FLOAT64_ARRAYS_PER_CELL * math.prod(cells) * ghost_factor(cells)
    solid = BYTES_PER_MARKER * markers + BYTES_PER_PARTICLE * particles
    return int(fluid + solid + BYTES_PER_CONTACT * contacts)


def core_hours(cell_steps: float, laden: bool, figures: CostFigures = REFERENCE_FIGURES) -> float:
    """Core-hours of ``cell_steps`` (cells x steps), single phase or with resolved spheres."""
    ns = figures.laden_ns_per_cell_step if laden else figures.fluid_ns_per_cell_step
    return cell_steps * ns * 1e-9 / 3600.0
