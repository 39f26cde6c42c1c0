"""Prognostic state: the flow fields and the clock (structures of arrays, no methods of physics)."""

from __future__ import annotations

from dataclasses import dataclass, field, fields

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
    [m^2/s^2] at centres. ``pressure_gradient`` the uniform streamwise forcing added to
    hold a constant flow rate [m/s^2]. The time scheme's history (the explicit right-hand
    sides it keeps) belongs to the scheme (:mod:`saltation_cli.fluid.timesteppers`).
    """

    vel: np.ndarray
    p: np.ndarray
    pressure_gradient: float = 0.0
    clock: Clock = field(default_factory=Clock)

    @classmethod
    def zeros(cls, grid: StaggeredGrid) -> FlowState:
        """A fluid at rest."""
        return cls(grid.new_velocity(), grid.new_field())


MAX_CONTACTS = 16  # contact-history slots per sphere: 12 touching neighbours + walls + spare


@dataclass
class ParticleState:
    """Spheres as a structure of arrays (SI units).

    ``position``, ``velocity``, ``omega`` (N, 3); ``quaternion`` (N, 4) orientation
    (w, x, y, z); ``diameter``, ``density`` (N,); ``fixed`` (N,) bool; ``ids`` (N,) int64.
    The contact history of the tangential springs: ``contact_partner`` (N, K) holds the
    partner of each slot (a sphere index >= 0, a wall as -2 - wall index, -1 empty) and
    ``contact_spring`` (N, K, 3) the tangential spring displacement of that contact.
    ``contact_force``, ``contact_torque`` (N, 3): the contact loads of the last DEM step
    (the velocity-Verlet scheme starts the next step from them). ``hydro_force``,
    ``hydro_torque`` (N, 3): the hydrodynamic loads of the last fluid step (IBM force plus
    the inner-fluid correction; zero without a fluid), kept for time histories.
    """

    position: np.ndarray
    velocity: np.ndarray
    omega: np.ndarray
    quaternion: np.ndarray
    diameter: np.ndarray
    density: np.ndarray
    fixed: np.ndarray
    ids: np.ndarray
    contact_partner: np.ndarray
    contact_spring: np.ndarray
    contact_force: np.ndarray
    contact_torque: np.ndarray
    hydro_force: np.ndarray
    hydro_torque: np.ndarray

    @classmethod
    def from_arrays(
        cls,
        position: np.ndarray,
        diameter: np.ndarray,
        density: float | np.ndarray,
        fixed: np.ndarray | None = None,
        velocity: np.ndarray | None = None,
        omega: np.ndarray | None = None,
    ) -> ParticleState:
        """Spheres at rest (unless velocities are given), identity orientation."""
        pos = np.ascontiguousarray(position, dtype=np.float64).reshape(-1, 3).copy()
        n = pos.shape[0]
        quat = np.zeros((n, 4))
        quat[:, 0] = 1.0
        return cls(
            position=pos,
            velocity=np.zeros((n, 3)) if velocity is None else np.array(velocity, float),
            omega=np.zeros((n, 3)) if omega is None else np.array(omega, float),
            quaternion=quat,
            diameter=np.broadcast_to(np.asarray(diameter, float), (n,)).copy(),
            density=np.broadcast_to(np.asarray(density, float), (n,)).copy(),
            fixed=np.zeros(n, bool) if fixed is None else np.asarray(fixed, bool).copy(),
            ids=np.arange(n, dtype=np.int64),
            contact_partner=np.full((n, MAX_CONTACTS), -1, dtype=np.int64),
            contact_spring=np.zeros((n, MAX_CONTACTS, 3)),
            contact_force=np.zeros((n, 3)),
            contact_torque=np.zeros((n, 3)),
            hydro_force=np.zeros((n, 3)),
            hydro_torque=np.zeros((n, 3)),
        )

    def __len__(self) -> int:
        return self.position.shape[0]

    @property
    def radius(self) -> np.ndarray:
        return 0.5 * self.diameter

    @property
    def mass(self) -> np.ndarray:
        """m = rho pi D^3 / 6 [kg]."""
        return self.density * np.pi * self.diameter**3 / 6.0

    @property
    def inertia(self) -> np.ndarray:
        """Moment of inertia of a solid sphere, 2/5 m R^2 [kg m^2]."""
        return 0.4 * self.mass * self.radius**2


#: Every array of a sphere's state, in :class:`ParticleState`'s order (what a checkpoint
#: keeps and what a sphere migrating between ranks carries).
PARTICLE_ARRAYS = tuple(f.name for f in fields(ParticleState))
