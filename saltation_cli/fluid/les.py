"""Subgrid-scale eddy-viscosity closures of the LES phases, in a small registry.

:data:`CLOSURES` maps the names of ``[les] closure`` (``"wale"``, ``"smagorinsky"``,
``"none"``) to closure objects. Each has a ``default_constant`` and the method::

    eddy_viscosity(vel, spacing, out, *, u_tau, nu, constant, walls, solid=None, ghosts=1)

that writes ``nu_t`` at the interior cell centres of ``out`` with the numba kernels of
:mod:`saltation_cli.kernels.sgs`, and a ``reference`` method with the same arguments (less
``out``) that returns the plain numpy twin. Grid and index conventions are those of
``saltation_cli/kernels/README.md``: ``vel`` has shape ``(3, nx + 2, ny + 2, nz + 2)``
(``u``, ``v``, ``w`` on the x-, y-, z-faces, ghosts filled by the caller), ``out`` and
``solid`` have the cell-centred shape ``(nx + 2, ny + 2, nz + 2)``; the ghost layer of
``out`` is never written. With ``ghosts=g`` every shape is n + 2 g instead (the
:class:`~saltation_cli.domain.Domain`'s fields). y (axis 1) is the wall-normal direction.
"""

from __future__ import annotations

import math
import numbers
from typing import ClassVar

import numpy as np

from saltation_cli.kernels.sgs import (
    NO_SOLID,
    smagorinsky_kernel_for,
    smagorinsky_reference,
    wale_kernel_for,
    wale_reference,
)

__all__ = ["CLOSURES", "EddyViscosityClosure", "NoClosure", "Smagorinsky", "Wale", "get_closure"]


def _real(name: str, value, *, positive: bool) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    value = float(value)
    ok = math.isfinite(value) and (value > 0.0 if positive else value >= 0.0)
    if not ok:
        raise ValueError(f"{name} must be finite and {'>' if positive else '>='} 0, got {value!r}")
    return value


def _spacing(spacing) -> tuple[float, float, float]:
    try:
        items = tuple(spacing)
    except TypeError:
        raise ValueError(f"spacing must be a sequence (dx, dy, dz), got {spacing!r}") from None
    if len(items) != 3:
        raise ValueError(f"spacing must have 3 entries (dx, dy, dz), got {len(items)}")
    return tuple(_real(f"spacing {a}", d, positive=True) for a, d in zip("xyz", items, strict=True))


def _walls(walls) -> tuple[bool, bool]:
    try:
        items = tuple(walls)
    except TypeError:
        raise ValueError(f"walls must be a pair (y=0, y=Ly) of bools, got {walls!r}") from None
    if len(items) != 2 or not all(isinstance(w, bool | np.bool_) for w in items):
        raise ValueError(f"walls must be a pair (y=0, y=Ly) of bools, got {walls!r}")
    return bool(items[0]), bool(items[1])


def _velocity(vel) -> np.ndarray:
    vel = np.asarray(vel, dtype=np.float64)
    if vel.ndim != 4 or vel.shape[0] != 3 or min(vel.shape[1:]) < 3:
        raise ValueError(
            f"vel must have shape (3, nx + 2, ny + 2, nz + 2) with n >= 1, got {vel.shape}"
        )
    return vel


def _solid(solid, shape) -> np.ndarray | None:
    if solid is None:
        return None
    solid = np.ascontiguousarray(solid, dtype=np.float64)
    if solid.shape != shape:
        raise ValueError(f"solid must have the cell-centred shape {shape}, got {solid.shape}")
    return solid


def _output(out, vel: np.ndarray) -> np.ndarray:
    shape = vel.shape[1:]
    if not isinstance(out, np.ndarray) or out.dtype != np.float64 or out.shape != shape:
        got = (getattr(out, "shape", None), getattr(out, "dtype", None))
        raise ValueError(f"out must be a float64 array of shape {shape}, got {got}")
    if not out.flags.writeable:
        raise ValueError("out must be writeable")
    if np.may_share_memory(out, vel):
        raise ValueError("out must not share memory with vel")
    return out


class EddyViscosityClosure:
    """Base of the closures: input checks and the common call signature.

    Subclasses set :attr:`name` and :attr:`default_constant` and implement ``_write``
    (numba kernel) and ``_reference`` (numpy twin).
    """

    name: ClassVar[str]
    default_constant: ClassVar[float]

    def constant_or_default(self, constant) -> float:
        """The model constant: ``constant`` if given (finite, > 0), else the default."""
        if constant is None:
            return self.default_constant
        return _real("constant", constant, positive=True)

    def _checked(self, vel, spacing, *, u_tau, nu, constant, walls, solid):
        vel = _velocity(vel)
        return dict(
            vel=vel,
            spacing=_spacing(spacing),
            u_tau=_real("u_tau", u_tau, positive=False),
            nu=_real("nu", nu, positive=True),
            constant=self.constant_or_default(constant),
            walls=_walls(walls),
            solid=_solid(solid, vel.shape[1:]),
        )

    def eddy_viscosity(
        self, vel, spacing, out, *, u_tau, nu, constant, walls, solid=None, ghosts=1
    ) -> np.ndarray:
        """Write the eddy viscosity ``nu_t`` at the interior cell centres of ``out``.

        Parameters
        ----------
        vel : ndarray, shape (3, nx + 2, ny + 2, nz + 2), float64
            Face velocities ``u, v, w`` with the ghosts filled (periodic copies or wall
            mirrors).
        spacing : tuple of 3 float
            Cell sizes ``(dx, dy, dz)`` [m].
        out : ndarray, shape (nx + 2, ny + 2, nz + 2), float64
            Output, written at the interior cells ``1..n``; its ghosts are left untouched.
        u_tau : float
            Friction velocity [m/s] (>= 0; used by the wall damping only).
        nu : float
            Kinematic viscosity [m^2/s] (> 0; used by the wall damping only).
        constant : float or None
            Model constant; ``None`` takes :attr:`default_constant`.
        walls : tuple of 2 bool
            Whether the y faces ``y = 0`` and ``y = Ly`` are no-slip walls.
        solid : ndarray, shape (nx + 2, ny + 2, nz + 2), optional
            Cell-centred solid volume fraction; ``nu_t = 0`` where it is ``>= 0.5``.
        ghosts : int, default 1
            Ghost layers g of every array (shapes n + 2 g; interior cells g .. g + n - 1).

        Returns
        -------
        ndarray
            ``out``.

        Raises
        ------
        ValueError
            On a bad shape, dtype or value.
        """
        args = self._checked(
            vel, spacing, u_tau=u_tau, nu=nu, constant=constant, walls=walls, solid=solid
        )
        out = _output(out, args["vel"])
        self._write(out=out, ghosts=int(ghosts), **args)
        return out

    def reference(self, vel, spacing, *, u_tau, nu, constant, walls, solid=None) -> np.ndarray:
        """Plain numpy twin of :meth:`eddy_viscosity`: ``nu_t`` of shape ``(nx, ny, nz)``.

        Same parameters as :meth:`eddy_viscosity`, less ``out``; returns the interior only.
        """
        args = self._checked(
            vel, spacing, u_tau=u_tau, nu=nu, constant=constant, walls=walls, solid=solid
        )
        return self._reference(**args)

    def _write(self, *, out, vel, spacing, u_tau, nu, constant, walls, solid, ghosts) -> None:
        raise NotImplementedError

    def _reference(self, *, vel, spacing, u_tau, nu, constant, walls, solid) -> np.ndarray:
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"


class Wale(EddyViscosityClosure):
    r"""Wall-adapting local eddy viscosity (WALE) of Nicoud & Ducros (1999).

    Notes
    -----
    With the resolved velocity gradient ``g_ij = du_i/dx_j``, the strain rate
    ``S_ij = (g_ij + g_ji) / 2`` and the traceless symmetric part of the squared gradient

    .. math:: S^d_{ij} = \tfrac12 (g_{ik} g_{kj} + g_{jk} g_{ki})
              - \tfrac13 \delta_{ij} g_{kl} g_{lk},

    the eddy viscosity is

    .. math:: \nu_t = (C_w \Delta)^2 \frac{(S^d_{ij} S^d_{ij})^{3/2}}
              {(S_{ij} S_{ij})^{5/2} + (S^d_{ij} S^d_{ij})^{5/4}},
              \qquad \Delta = (\Delta x \Delta y \Delta z)^{1/3},

    with ``nu_t = 0`` where the denominator vanishes. ``S^d`` vanishes for pure shear, so
    ``nu_t`` goes to zero at a wall as ``y^3`` without any damping function; ``u_tau``,
    ``nu`` and ``walls`` are not used. Default ``C_w = 0.5``.

    References
    ----------
    .. [1] F. Nicoud and F. Ducros, "Subgrid-scale stress modelling based on the square of
       the velocity gradient tensor", Flow, Turbulence and Combustion 62, 183-200 (1999).
    """

    name: ClassVar[str] = "wale"
    default_constant: ClassVar[float] = 0.5

    def _write(self, *, out, vel, spacing, u_tau, nu, constant, walls, solid, ghosts) -> None:
        use = solid is not None
        wale_kernel_for(ghosts)(vel, *spacing, constant, solid if use else NO_SOLID, use, out)

    def _reference(self, *, vel, spacing, u_tau, nu, constant, walls, solid) -> np.ndarray:
        return wale_reference(vel, spacing, constant, solid)


class Smagorinsky(EddyViscosityClosure):
    r"""Smagorinsky (1963) eddy viscosity with Van Driest (1956) wall damping.

    Parameters
    ----------
    a_plus : float, default 25.0
        Van Driest constant ``A+`` (``[les] van_driest_a_plus``).

    Notes
    -----
    .. math:: \nu_t = (C_s \Delta f)^2 |S|, \qquad |S| = \sqrt{2 S_{ij} S_{ij}},
              \qquad f = 1 - \exp(-y^+ / A^+), \qquad y^+ = y_w u_\tau / \nu,

    ``Delta = (dx dy dz)^(1/3)`` and ``y_w`` the distance of the cell centre to the nearest
    no-slip y wall (``walls``); ``f = 1`` when there is none. Default ``C_s = 0.17``.

    References
    ----------
    .. [1] J. Smagorinsky, "General circulation experiments with the primitive equations:
       I. The basic experiment", Monthly Weather Review 91, 99-164 (1963).
    .. [2] E. R. Van Driest, "On turbulent flow near a wall", Journal of the Aeronautical
       Sciences 23, 1007-1011 (1956).
    """

    name: ClassVar[str] = "smagorinsky"
    default_constant: ClassVar[float] = 0.17

    def __init__(self, a_plus: float = 25.0) -> None:
        self.a_plus = _real("a_plus", a_plus, positive=True)

    def _write(self, *, out, vel, spacing, u_tau, nu, constant, walls, solid, ghosts) -> None:
        use = solid is not None
        smagorinsky_kernel_for(ghosts)(
            vel,
            *spacing,
            constant,
            self.a_plus,
            u_tau,
            nu,
            walls[0],
            walls[1],
            solid if use else NO_SOLID,
            use,
            out,
        )

    def _reference(self, *, vel, spacing, u_tau, nu, constant, walls, solid) -> np.ndarray:
        return smagorinsky_reference(
            vel, spacing, constant, a_plus=self.a_plus, u_tau=u_tau, nu=nu, walls=walls, solid=solid
        )

    def __repr__(self) -> str:
        return f"Smagorinsky(a_plus={self.a_plus!r})"


class NoClosure(EddyViscosityClosure):
    """No subgrid model: ``nu_t = 0`` (the interior of ``out`` is zeroed).

    Notes
    -----
    ``nu_t = 0`` everywhere; the constant is ignored (``default_constant = 0``).
    """

    name: ClassVar[str] = "none"
    default_constant: ClassVar[float] = 0.0

    def _write(self, *, out, vel, spacing, u_tau, nu, constant, walls, solid, ghosts) -> None:
        g = ghosts
        out[g:-g, g:-g, g:-g] = 0.0

    def _reference(self, *, vel, spacing, u_tau, nu, constant, walls, solid) -> np.ndarray:
        return np.zeros(tuple(s - 2 for s in vel.shape[1:]))


#: The closures by ``[les] closure`` name. ``Smagorinsky(a_plus=...)`` gives another ``A+``.
CLOSURES: dict[str, EddyViscosityClosure] = {
    "wale": Wale(),
    "smagorinsky": Smagorinsky(),
    "none": NoClosure(),
}


def get_closure(name: str, *, a_plus: float = 25.0) -> EddyViscosityClosure:
    """The closure called ``name`` (``[les] closure``), with Van Driest ``A+`` for Smagorinsky.

    Raises
    ------
    ValueError
        If ``name`` is not a key of :data:`CLOSURES`.
    """
    key = str(name)
    if key not in CLOSURES:
        raise ValueError(f"unknown LES closure {name!r}; known: {', '.join(CLOSURES)}")
    if key == "smagorinsky" and a_plus != CLOSURES[key].a_plus:
        return Smagorinsky(a_plus=a_plus)
    return CLOSURES[key]
