"""Initial velocity fields: rest, the laminar parabola, a perturbed channel, or a file.

Notes
-----
Laminar profiles under a streamwise body force f: open channel (no-slip bed, free-slip lid
at y = H) :math:`u = f y (2H - y) / (2\\nu)`, bulk :math:`f H^2 / (3\\nu)`; closed channel
:math:`u = f y (H - y) / (2\\nu)`, bulk :math:`f H^2 / (12\\nu)`. The expected turbulent
bulk velocity follows the integrated log law, :math:`U_b^+ = \\ln(Re_\\tau)/\\kappa + B -
1/\\kappa` with :math:`\\kappa = 0.41`, :math:`B = 5.2` (Pope 2000, Sec. 7.1). Perturbations
are white noise smoothed by box filters, then projected to be divergence-free.
"""

from __future__ import annotations

import math

import numpy as np

from saltation_cli.fluid.navier_stokes import FluidSolver
from saltation_cli.grid import FREE_SLIP, NO_SLIP, StaggeredGrid

KAPPA, LOG_B = 0.41, 5.2


def channel_kind(grid: StaggeredGrid) -> str | None:
    """'open' or 'closed' for a channel bounded by y walls (no-slip bed), else None."""
    if grid.periodic[1] or grid.faces[2] != NO_SLIP:
        return None
    return "open" if grid.faces[3] == FREE_SLIP else "closed"


def parabola(grid: StaggeredGrid, bulk: float) -> np.ndarray:
    """The laminar profile shape at cell centres (ghosts included) with bulk velocity ``bulk``."""
    kind = channel_kind(grid)
    height = grid.lengths[1]
    y = grid.centres(1)
    if kind == "open":
        shape = y * (2 * height - y) / height**2 * 1.5  # bulk 1
    elif kind == "closed":
        shape = y * (height - y) / height**2 * 6.0
    else:
        raise ValueError("a channel profile needs a no-slip wall at y = 0")
    return bulk * shape


def laminar_bulk(grid: StaggeredGrid, nu: float, fx: float) -> float:
    """Bulk velocity of the laminar channel under body force ``fx`` [m/s]."""
    height = grid.lengths[1]
    factor = 3.0 if channel_kind(grid) == "open" else 12.0
    return fx * height**2 / (factor * nu)


def turbulent_bulk(u_tau: float, h: float, nu: float) -> float:
    """Bulk velocity of a turbulent channel from the integrated log law [m/s]."""
    re_tau = u_tau * h / nu
    if re_tau <= 1.0:
        return 0.0
    return u_tau * (math.log(re_tau) / KAPPA + LOG_B - 1.0 / KAPPA)


def smooth_noise(grid: StaggeredGrid, rng: np.random.Generator, passes: int = 4) -> np.ndarray:
    """Unit-rms random velocity, zero plane means, smoothed by ``passes`` 3-point box filters
    along each axis."""
    vel = grid.new_velocity()
    for c in range(3):
        f = rng.standard_normal(grid.shape)
        for _ in range(passes):
            for axis in range(3):
                f = (np.roll(f, 1, axis) + f + np.roll(f, -1, axis)) / 3.0
        f -= f.mean(axis=(0, 2), keepdims=True)  # leave the mean profile alone
        vel[c] = f / f.std()
    return vel


def perturbed_channel(
    solver: FluidSolver, bulk: float, amplitude: float, rng: np.random.Generator
) -> np.ndarray:
    """A channel parabola with bulk ``bulk`` plus divergence-free perturbations of rms
    ``amplitude * bulk``, as a velocity array of the solver's domain, ghosts filled.

    The noise is drawn on the grid's one-ghost layout, so the field is the same whatever
    the domain's ghost width."""
    grid = solver.grid
    vel = smooth_noise(grid, rng) * (amplitude * bulk) if amplitude > 0 else grid.new_velocity()
    vel[0] += parabola(grid, bulk)[None, :, None]
    vel = solver.domain.adopt(vel)
    solver.halo.fill_velocity(vel)  # zero wall-normal velocity on the walls
    solver.project(vel, 1.0)
    solver.halo.fill_velocity(vel)
    return vel


def read_velocity_file(path, grid: StaggeredGrid) -> np.ndarray:
    """The velocity of an HDF5 file (``fluid/velocity``), checked against the grid."""
    import h5py

    with h5py.File(path, "r") as f:
        if "fluid/velocity" not in f:
            raise ValueError(f"{path}: no dataset fluid/velocity")
        vel = np.asarray(f["fluid/velocity"], dtype=np.float64)
    if vel.shape != (3, *grid.shape):
        raise ValueError(f"{path}: velocity shape {vel.shape}, the grid needs {(3, *grid.shape)}")
    return vel
