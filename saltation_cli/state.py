"""Prognostic state: the flow fields and the clock (structures of arrays, no methods of physics)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from saltation_cli.grid import StaggeredGrid


@dataclass
class Clock:
    """Simulated time [s], steps taken, and the previous step size (for variable-dt AB2)."""

    time: float = 0.0
    step: int = 0
    dt_prev: float = 0.0


@dataclass
class FlowState:
    """Fluid fields on the MAC grid, ghosts included.

    ``vel`` (3, nx+2, ny+2, nz+2): u, v, w on their faces. ``p`` the pressure over rho_f
    [m^2/s^2] at centres. ``rhs_old`` the explicit right-hand side of the previous step
    (AB2) or stage (RK3); ``has_history`` is False until one exists, so AB2 starts with an
    Euler step. ``pressure_gradient`` the uniform streamwise forcing added to hold a
    constant flow rate [m/s^2].
    """

    vel: np.ndarray
    p: np.ndarray
    rhs_old: np.ndarray
    has_history: bool = False
    pressure_gradient: float = 0.0
    clock: Clock = field(default_factory=Clock)

    @classmethod
    def zeros(cls, grid: StaggeredGrid) -> FlowState:
        """A fluid at rest."""
        return cls(grid.new_velocity(), grid.new_field(), grid.new_velocity())
