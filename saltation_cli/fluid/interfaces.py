"""The parts a :class:`~saltation_cli.fluid.navier_stokes.FluidSolver` is given.

The solver advances the flow; what may be replaced — a distributed or GPU pressure solver,
the immersed boundaries of the particles, another time scheme — comes in through these
protocols (structural types: any object with the methods fits).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    import numpy as np

    from saltation_cli.fluid.navier_stokes import FluidSolver
    from saltation_cli.state import FlowState


class PressureSolver(Protocol):
    """Solves the discrete pressure Poisson equation ``L phi = rhs`` on the interior cells
    (e.g. :class:`saltation_cli.fluid.poisson.PoissonSolver`)."""

    def solve(self, rhs: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """phi with zero mean; ``out`` may be ``rhs`` (in place)."""
        ...


class ImmersedForcing(Protocol):
    """Forces the predictor velocity towards the immersed bodies' velocities (e.g.
    :class:`saltation_cli.particles.coupling.ImmersedSpheres`)."""

    def force(self, vel: np.ndarray, dt: float) -> None:
        """Update ``vel`` in place over ``dt`` [s]."""
        ...


class TimeScheme(Protocol):
    """What every entry of :data:`saltation_cli.fluid.timesteppers.TIME_SCHEMES` builds:
    a scheme that owns its history (the explicit right-hand sides it still needs)."""

    name: str
    pressure_solves: int

    def step(self, solver: FluidSolver, state: FlowState, dt: float) -> None:
        """Advance ``state`` by ``dt``."""
        ...

    def saved_state(self) -> tuple[dict[str, np.ndarray], dict]:
        """(arrays, meta) of the history, for a checkpoint (arrays are not copied)."""
        ...

    def restore_state(self, arrays: dict[str, np.ndarray], meta: dict) -> None:
        """Take back what :meth:`saved_state` gave."""
        ...
