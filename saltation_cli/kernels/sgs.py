"""Subgrid-scale eddy viscosity at cell centres: WALE and Van Driest damped Smagorinsky.

Layout (see ``saltation_cli/kernels/README.md``): ``vel`` has shape
``(3, nx + 2, ny + 2, nz + 2)`` with ``vel[0] = u`` on x-faces, ``vel[1] = v`` on y-faces,
``vel[2] = w`` on z-faces, ghosts already filled by the caller. The kernels write the
eddy viscosity ``nu_t`` at the interior cell centres ``out[1:-1, 1:-1, 1:-1]`` of an array
of shape ``(nx + 2, ny + 2, nz + 2)``; its ghost layer is left untouched.

The velocity-gradient tensor ``g[a, b] = du_a/dx_b`` at the centre of cell ``(i, j, k)`` is
second order:

- diagonal terms from the two faces of the cell, ``du/dx = (u[i] - u[i-1]) / dx``;
- off-diagonal terms by central differences of the velocity interpolated to the cell
  centres, ``du/dy = (ubar[j+1] - ubar[j-1]) / (2 dy)`` with
  ``ubar[i, j, k] = (u[i, j, k] + u[i-1, j, k]) / 2``, evaluated as
  ``((u[i, j+1] + u[i-1, j+1]) - (u[i, j-1] + u[i-1, j-1])) / (4 dy)``; they read the ghosts.

For a linear velocity field the discrete gradient is the analytic one (up to round-off),
so both closures then give their exact values.

The kernels take a solid volume fraction array ``solid`` (same shape as ``out``) and a flag
``use_solid``: where ``use_solid`` and ``solid >= 0.5`` they write ``nu_t = 0``. Without a
mask pass ``use_solid=False`` and any float64 3-D array (:data:`NO_SOLID`), so the numba
signature never sees ``None``.

Each kernel has a plain numpy twin (vectorized, no loops over cells):
:func:`velocity_gradient_reference`, :func:`wale_reference`, :func:`smagorinsky_reference`.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np
from numba import njit, prange

__all__ = [
    "NO_SOLID",
    "SOLID_THRESHOLD",
    "filter_width",
    "smagorinsky_kernel",
    "smagorinsky_reference",
    "van_driest_damping",
    "velocity_gradient_kernel",
    "velocity_gradient_reference",
    "wale_kernel",
    "wale_reference",
    "wall_distance",
]

#: Cells whose solid volume fraction is at least this get zero eddy viscosity.
SOLID_THRESHOLD = 0.5

#: Placeholder ``solid`` argument for the kernels when there is no mask (``use_solid=False``).
#: Never written; left writeable so that it has the same numba type as a real mask.
NO_SOLID = np.zeros((1, 1, 1), dtype=np.float64)

# The kernels are built per ghost width g (``*_for(g)``; interior cells g .. g + n - 1);
# their innermost loops run from 0 with k = kk + g, as in kernels/operators.py (a loop
# from g > 1 compiled to gathers).


def filter_width(dx: float, dy: float, dz: float) -> float:
    """Filter width ``Delta = (dx dy dz)^(1/3)`` of the closures."""
    return (dx * dy * dz) ** (1.0 / 3.0)


# ----------------------------------------------------------------------------- numba kernels


@njit(cache=True, inline="always")
def _strain_squared(g00, g01, g02, g10, g11, g12, g20, g21, g22):  # pragma: no cover
    """S:S with S = (g + g^T) / 2."""
    s01 = 0.5 * (g01 + g10)
    s02 = 0.5 * (g02 + g20)
    s12 = 0.5 * (g12 + g21)
    return g00 * g00 + g11 * g11 + g22 * g22 + 2.0 * (s01 * s01 + s02 * s02 + s12 * s12)


@njit(cache=True, inline="always", fastmath=False)
def _gradient_at(vel, i, j, k, rdx, rdy, rdz, qdx, qdy, qdz):  # pragma: no cover - compiled
    """The nine ``g[a, b] = du_a/dx_b`` at the centre of cell ``(i, j, k)``, row major.

    ``rdx = 1 / dx``, ``qdx = 1 / (4 dx)`` (and so on for y, z).
    """
    # u: x-faces, u[i] and u[i-1] bound the cell in x
    g00 = (vel[0, i, j, k] - vel[0, i - 1, j, k]) * rdx
    g01 = (
        (vel[0, i, j + 1, k] + vel[0, i - 1, j + 1, k])
        - (vel[0, i, j - 1, k] + vel[0, i - 1, j - 1, k])
    ) * qdy
    g02 = (
        (vel[0, i, j, k + 1] + vel[0, i - 1, j, k + 1])
        - (vel[0, i, j, k - 1] + vel[0, i - 1, j, k - 1])
    ) * qdz
    # v: y-faces, v[j] and v[j-1] bound the cell in y
    g10 = (
        (vel[1, i + 1, j, k] + vel[1, i + 1, j - 1, k])
        - (vel[1, i - 1, j, k] + vel[1, i - 1, j - 1, k])
    ) * qdx
    g11 = (vel[1, i, j, k] - vel[1, i, j - 1, k]) * rdy
    g12 = (
        (vel[1, i, j, k + 1] + vel[1, i, j - 1, k + 1])
        - (vel[1, i, j, k - 1] + vel[1, i, j - 1, k - 1])
    ) * qdz
    # w: z-faces, w[k] and w[k-1] bound the cell in z
    g20 = (
        (vel[2, i + 1, j, k] + vel[2, i + 1, j, k - 1])
        - (vel[2, i - 1, j, k] + vel[2, i - 1, j, k - 1])
    ) * qdx
    g21 = (
        (vel[2, i, j + 1, k] + vel[2, i, j + 1, k - 1])
        - (vel[2, i, j - 1, k] + vel[2, i, j - 1, k - 1])
    ) * qdy
    g22 = (vel[2, i, j, k] - vel[2, i, j, k - 1]) * rdz
    return g00, g01, g02, g10, g11, g12, g20, g21, g22


@cache
def velocity_gradient_kernel_for(g: int):
    """:func:`velocity_gradient_kernel` on ``g`` ghost layers (shapes n + 2 g)."""

    @njit(cache=True, parallel=True, fastmath=False)
    def velocity_gradient_kernel(vel, dx, dy, dz, grad):  # pragma: no cover - compiled
        """Velocity-gradient tensor at the interior cell centres, written in place.

        Parameters
        ----------
        vel : ndarray, shape (3, nx + 2, ny + 2, nz + 2), float64
            Face velocities with filled ghosts.
        dx, dy, dz : float
            Cell sizes.
        grad : ndarray, shape (3, 3, nx + 2, ny + 2, nz + 2), float64
            Output: ``grad[a, b, i, j, k] = du_a/dx_b`` at the interior centres; ghosts untouched.
        """
        nx = vel.shape[1] - 2 * g
        ny = vel.shape[2] - 2 * g
        nz = vel.shape[3] - 2 * g
        rdx = 1.0 / dx
        rdy = 1.0 / dy
        rdz = 1.0 / dz
        qdx = 0.25 / dx
        qdy = 0.25 / dy
        qdz = 0.25 / dz
        for i in prange(g, nx + g):
            for j in range(g, ny + g):
                for kk in range(nz):
                    k = kk + g
                    g00, g01, g02, g10, g11, g12, g20, g21, g22 = _gradient_at(
                        vel, i, j, k, rdx, rdy, rdz, qdx, qdy, qdz
                    )
                    grad[0, 0, i, j, k] = g00
                    grad[0, 1, i, j, k] = g01
                    grad[0, 2, i, j, k] = g02
                    grad[1, 0, i, j, k] = g10
                    grad[1, 1, i, j, k] = g11
                    grad[1, 2, i, j, k] = g12
                    grad[2, 0, i, j, k] = g20
                    grad[2, 1, i, j, k] = g21
                    grad[2, 2, i, j, k] = g22

    return velocity_gradient_kernel


@cache
def wale_kernel_for(g: int):
    """:func:`wale_kernel` on ``g`` ghost layers (shapes n + 2 g)."""

    @njit(cache=True, parallel=True, fastmath=False)
    def wale_kernel(vel, dx, dy, dz, c_w, solid, use_solid, out):  # pragma: no cover
        """WALE eddy viscosity (Nicoud & Ducros 1999) at the interior cell centres, in place.

        Parameters
        ----------
        vel : ndarray, shape (3, nx + 2, ny + 2, nz + 2), float64
            Face velocities with filled ghosts.
        dx, dy, dz : float
            Cell sizes.
        c_w : float
            Model constant ``C_w``.
        solid : ndarray, shape (nx + 2, ny + 2, nz + 2) (any 3-D float64 if unused)
            Cell-centred solid volume fraction.
        use_solid : bool
            Apply the mask: ``nu_t = 0`` where ``solid >= 0.5``.
        out : ndarray, shape (nx + 2, ny + 2, nz + 2), float64
            Output ``nu_t`` at the interior centres; ghosts untouched.

        Notes
        -----
        With ``S = (g + g^T)/2``, ``g2 = g g`` and ``Sd = (g2 + g2^T)/2 - tr(g2) I / 3``::

            nu_t = (C_w Delta)^2 (Sd:Sd)^(3/2) / ((S:S)^(5/2) + (Sd:Sd)^(5/4)),

        ``Delta = (dx dy dz)^(1/3)``, and ``nu_t = 0`` where the denominator vanishes (which
        implies ``Sd = 0``). The powers are formed with ``sqrt`` only.
        """
        nx = vel.shape[1] - 2 * g
        ny = vel.shape[2] - 2 * g
        nz = vel.shape[3] - 2 * g
        rdx = 1.0 / dx
        rdy = 1.0 / dy
        rdz = 1.0 / dz
        qdx = 0.25 / dx
        qdy = 0.25 / dy
        qdz = 0.25 / dz
        cd = c_w * (dx * dy * dz) ** (1.0 / 3.0)
        coef = cd * cd
        third = 1.0 / 3.0
        for i in prange(g, nx + g):
            for j in range(g, ny + g):
                for kk in range(nz):
                    k = kk + g
                    if use_solid and solid[i, j, k] >= 0.5:
                        out[i, j, k] = 0.0
                        continue
                    g00, g01, g02, g10, g11, g12, g20, g21, g22 = _gradient_at(
                        vel, i, j, k, rdx, rdy, rdz, qdx, qdy, qdz
                    )
                    ss = _strain_squared(g00, g01, g02, g10, g11, g12, g20, g21, g22)
                    # g2 = g . g
                    h00 = g00 * g00 + g01 * g10 + g02 * g20
                    h01 = g00 * g01 + g01 * g11 + g02 * g21
                    h02 = g00 * g02 + g01 * g12 + g02 * g22
                    h10 = g10 * g00 + g11 * g10 + g12 * g20
                    h11 = g10 * g01 + g11 * g11 + g12 * g21
                    h12 = g10 * g02 + g11 * g12 + g12 * g22
                    h20 = g20 * g00 + g21 * g10 + g22 * g20
                    h21 = g20 * g01 + g21 * g11 + g22 * g21
                    h22 = g20 * g02 + g21 * g12 + g22 * g22
                    tr = third * (h00 + h11 + h22)
                    d00 = h00 - tr
                    d11 = h11 - tr
                    d22 = h22 - tr
                    d01 = 0.5 * (h01 + h10)
                    d02 = 0.5 * (h02 + h20)
                    d12 = 0.5 * (h12 + h21)
                    sdsd = (
                        d00 * d00
                        + d11 * d11
                        + d22 * d22
                        + 2.0 * (d01 * d01 + d02 * d02 + d12 * d12)
                    )
                    root_sd = math.sqrt(sdsd)
                    den = ss * ss * math.sqrt(ss) + sdsd * math.sqrt(root_sd)
                    if den > 0.0:
                        out[i, j, k] = coef * sdsd * root_sd / den
                    else:
                        out[i, j, k] = 0.0

    return wale_kernel


@cache
def smagorinsky_kernel_for(g: int):
    """:func:`smagorinsky_kernel` on ``g`` ghost layers (shapes n + 2 g)."""

    @njit(cache=True, parallel=True, fastmath=False)
    def smagorinsky_kernel(
        vel, dx, dy, dz, c_s, a_plus, u_tau, nu, wall_lo, wall_hi, solid, use_solid, out
    ):  # pragma: no cover - compiled
        """Van Driest damped Smagorinsky eddy viscosity at the interior cell centres, in
        place.

        Parameters
        ----------
        vel : ndarray, shape (3, nx + 2, ny + 2, nz + 2), float64
            Face velocities with filled ghosts.
        dx, dy, dz : float
            Cell sizes.
        c_s : float
            Smagorinsky constant ``C_s``.
        a_plus : float
            Van Driest constant ``A+``.
        u_tau : float
            Friction velocity of the damping.
        nu : float
            Kinematic viscosity of the damping.
        wall_lo, wall_hi : bool
            No-slip wall at ``y = 0`` / at ``y = Ly = ny dy``.
        solid : ndarray, shape (nx + 2, ny + 2, nz + 2) (any 3-D float64 if unused)
            Cell-centred solid volume fraction.
        use_solid : bool
            Apply the mask: ``nu_t = 0`` where ``solid >= 0.5``.
        out : ndarray, shape (nx + 2, ny + 2, nz + 2), float64
            Output ``nu_t`` at the interior centres; ghosts untouched.

        Notes
        -----
        ``nu_t = (C_s Delta f)^2 |S|``, ``|S| = sqrt(2 S:S)``, ``f = 1 - exp(-y+ / A+)``
        (evaluated as ``-expm1(-y+ / A+)``), ``y+ = y_wall u_tau / nu`` with ``y_wall`` the
        distance of the cell centre ``(j - 1/2) dy`` to the nearest no-slip y wall; ``f = 1``
        without one.
        """
        nx = vel.shape[1] - 2 * g
        ny = vel.shape[2] - 2 * g
        nz = vel.shape[3] - 2 * g
        rdx = 1.0 / dx
        rdy = 1.0 / dy
        rdz = 1.0 / dz
        qdx = 0.25 / dx
        qdy = 0.25 / dy
        qdz = 0.25 / dz
        delta = (dx * dy * dz) ** (1.0 / 3.0)
        ly = ny * dy
        for i in prange(g, nx + g):
            for j in range(g, ny + g):
                if wall_lo or wall_hi:
                    yc = (j - g + 0.5) * dy
                    if wall_lo and wall_hi:
                        yw = min(yc, ly - yc)
                    elif wall_lo:
                        yw = yc
                    else:
                        yw = ly - yc
                    f = -math.expm1(-(yw * u_tau / nu) / a_plus)
                else:
                    f = 1.0
                cdf = c_s * delta * f
                coef = cdf * cdf
                for kk in range(nz):
                    k = kk + g
                    if use_solid and solid[i, j, k] >= 0.5:
                        out[i, j, k] = 0.0
                        continue
                    g00, g01, g02, g10, g11, g12, g20, g21, g22 = _gradient_at(
                        vel, i, j, k, rdx, rdy, rdz, qdx, qdy, qdz
                    )
                    ss = _strain_squared(g00, g01, g02, g10, g11, g12, g20, g21, g22)
                    out[i, j, k] = coef * math.sqrt(2.0 * ss)

    return smagorinsky_kernel


#: The one-process kernels (one ghost layer).
velocity_gradient_kernel = velocity_gradient_kernel_for(1)
wale_kernel = wale_kernel_for(1)
smagorinsky_kernel = smagorinsky_kernel_for(1)


# ------------------------------------------------------------------------ numpy reference twins


def _face_views(vel: np.ndarray):
    """``shift(c, (di, dj, dk))``: the interior block of component ``c`` shifted by offsets."""
    nx, ny, nz = (s - 2 for s in vel.shape[1:])

    def shift(c: int, di: int = 0, dj: int = 0, dk: int = 0) -> np.ndarray:
        return vel[c, 1 + di : 1 + di + nx, 1 + dj : 1 + dj + ny, 1 + dk : 1 + dk + nz]

    return shift


def velocity_gradient_reference(vel: np.ndarray, spacing) -> np.ndarray:
    """Plain numpy twin of :func:`velocity_gradient_kernel`.

    Parameters
    ----------
    vel : ndarray, shape (3, nx + 2, ny + 2, nz + 2), float64
        Face velocities with filled ghosts.
    spacing : tuple of 3 float
        Cell sizes ``(dx, dy, dz)``.

    Returns
    -------
    ndarray, shape (3, 3, nx, ny, nz)
        ``g[a, b] = du_a/dx_b`` at the interior cell centres (no ghosts).
    """
    vel = np.asarray(vel, dtype=np.float64)
    shift = _face_views(vel)
    g = np.empty((3, 3, *(s - 2 for s in vel.shape[1:])))
    unit = ((1, 0, 0), (0, 1, 0), (0, 0, 1))
    for a in range(3):
        back = tuple(-e for e in unit[a])  # the low face of the cell along axis a
        for b in range(3):
            d = float(spacing[b])
            if a == b:
                g[a, b] = (shift(a) - shift(a, *back)) / d
            else:
                plus, minus = unit[b], tuple(-e for e in unit[b])
                bar_plus = 0.5 * (shift(a, *plus) + shift(a, *np.add(plus, back)))
                bar_minus = 0.5 * (shift(a, *minus) + shift(a, *np.add(minus, back)))
                g[a, b] = (bar_plus - bar_minus) / (2.0 * d)
    return g


def _mask(nu_t: np.ndarray, solid) -> np.ndarray:
    if solid is not None:
        nu_t[np.asarray(solid)[1:-1, 1:-1, 1:-1] >= SOLID_THRESHOLD] = 0.0
    return nu_t


def wale_reference(vel: np.ndarray, spacing, c_w: float, solid=None) -> np.ndarray:
    """Plain numpy twin of :func:`wale_kernel`.

    Parameters
    ----------
    vel : ndarray, shape (3, nx + 2, ny + 2, nz + 2), float64
        Face velocities with filled ghosts.
    spacing : tuple of 3 float
        Cell sizes ``(dx, dy, dz)``.
    c_w : float
        Model constant ``C_w``.
    solid : ndarray, shape (nx + 2, ny + 2, nz + 2), optional
        Solid volume fraction; ``nu_t = 0`` where it is ``>= 0.5``.

    Returns
    -------
    ndarray, shape (nx, ny, nz)
        ``nu_t`` at the interior cell centres (formula in :func:`wale_kernel`).
    """
    g = velocity_gradient_reference(vel, spacing)
    gt = np.swapaxes(g, 0, 1)
    s = 0.5 * (g + gt)
    g2 = np.einsum("ik...,kj...->ij...", g, g)
    eye = np.eye(3).reshape(3, 3, 1, 1, 1)
    sd = 0.5 * (g2 + np.swapaxes(g2, 0, 1)) - eye * np.trace(g2) / 3.0
    ss = np.sum(s * s, axis=(0, 1))
    sdsd = np.sum(sd * sd, axis=(0, 1))
    num = (c_w * filter_width(*spacing)) ** 2 * sdsd**1.5
    den = ss**2.5 + sdsd**1.25
    nu_t = np.divide(num, den, out=np.zeros_like(den), where=den > 0.0)
    return _mask(nu_t, solid)


def wall_distance(ny: int, dy: float, walls) -> np.ndarray:
    """Distance of the cell centres ``(j - 1/2) dy``, ``j = 1..ny``, to the nearest wall.

    Parameters
    ----------
    ny : int
        Interior cells along y.
    dy : float
        Cell size along y.
    walls : tuple of 2 bool
        No-slip wall at ``y = 0`` and at ``y = ny dy``.

    Returns
    -------
    ndarray, shape (ny,)
        ``inf`` everywhere when there is no wall.
    """
    yc = (np.arange(1, ny + 1) - 0.5) * dy
    dist = np.full(ny, np.inf)
    if walls[0]:
        dist = np.minimum(dist, yc)
    if walls[1]:
        dist = np.minimum(dist, ny * dy - yc)
    return dist


def van_driest_damping(y_plus, a_plus: float = 25.0):
    """Van Driest damping ``f = 1 - exp(-y+ / A+)`` (``1`` at ``y+ = inf``).

    Parameters
    ----------
    y_plus : float or ndarray
        Wall distance in wall units, ``y_wall u_tau / nu``.
    a_plus : float
        Van Driest constant ``A+``.

    Returns
    -------
    float or ndarray
        The damping factor, computed as ``-expm1(-y+ / A+)``.
    """
    return -np.expm1(-np.asarray(y_plus, dtype=np.float64) / a_plus)


def smagorinsky_reference(
    vel: np.ndarray,
    spacing,
    c_s: float,
    *,
    a_plus: float,
    u_tau: float,
    nu: float,
    walls,
    solid=None,
) -> np.ndarray:
    """Plain numpy twin of :func:`smagorinsky_kernel`.

    Parameters
    ----------
    vel : ndarray, shape (3, nx + 2, ny + 2, nz + 2), float64
        Face velocities with filled ghosts.
    spacing : tuple of 3 float
        Cell sizes ``(dx, dy, dz)``.
    c_s : float
        Smagorinsky constant ``C_s``.
    a_plus, u_tau, nu : float
        Van Driest constant, friction velocity and kinematic viscosity.
    walls : tuple of 2 bool
        No-slip wall at ``y = 0`` and at ``y = Ly``.
    solid : ndarray, shape (nx + 2, ny + 2, nz + 2), optional
        Solid volume fraction; ``nu_t = 0`` where it is ``>= 0.5``.

    Returns
    -------
    ndarray, shape (nx, ny, nz)
        ``nu_t`` at the interior cell centres (formula in :func:`smagorinsky_kernel`).
    """
    g = velocity_gradient_reference(vel, spacing)
    s = 0.5 * (g + np.swapaxes(g, 0, 1))
    s_mag = np.sqrt(2.0 * np.sum(s * s, axis=(0, 1)))
    ny = vel.shape[2] - 2
    if walls[0] or walls[1]:
        f = van_driest_damping(wall_distance(ny, spacing[1], walls) * u_tau / nu, a_plus)
    else:
        f = np.ones(ny)
    nu_t = (c_s * filter_width(*spacing) * f[None, :, None]) ** 2 * s_mag
    return _mask(nu_t, solid)
