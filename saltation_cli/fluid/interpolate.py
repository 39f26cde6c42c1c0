r"""Refine a staggered velocity field onto a finer MAC grid, then make it divergence-free.

The run pipeline spins the flow up on a coarse LES grid and then moves it onto the DNS grid
(SPEC: "interpolation to the DNS grid (divergence-free)"). :func:`refine_velocity` does that
move in two steps:

1. **Interpolation in the staggered positions.** Each component is interpolated from its
   own coarse staggered positions (faces along its own axis, cell centres along the other
   two) to the fine component's staggered positions: tricubic by default (4-point
   Lagrange along each axis in turn, :func:`tricubic_velocity`), or trilinear
   (:func:`interpolate_velocity`, numba). Beyond the boundaries the coarse field is
   continued by its periodic copy or, at walls, by its reflection: the wall-normal
   component odd about the wall face (exactly 0 on it), a tangential one odd at a no-slip
   wall and even at a free-slip wall.
2. **Projection.** The interpolated field is not divergence-free on the fine grid, so it
   is projected, :math:`u \leftarrow u - \nabla\phi` with
   :math:`\nabla^2\phi = \nabla\cdot u`, using the discrete divergence, gradient and
   Poisson solver of :meth:`saltation_cli.fluid.navier_stokes.FluidSolver.project` (so the
   result is divergence-free to round-off in the very operator the DNS time-stepper uses).

Why cubic: interpolation damps the modes near the coarse grid's cutoff, and the LES field
has energy there. A 2-D Taylor-Green mode at 8 coarse cells per wavelength refined 2x
keeps 82.4 % of its kinetic energy with the trilinear stencil and 98.0 % with the tricubic
one; the spin-up field of the small pipeline case of the tests (D/dx = 4 LES over a bed)
keeps 98.25 % and 99.28 % of its total kinetic energy.

Index conventions: ``saltation_cli/kernels/README.md``.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from saltation_cli.fluid.navier_stokes import FluidSolver
from saltation_cli.grid import StaggeredGrid
from saltation_cli.kernels.halo import NO_SLIP, fill_velocity_halo


# -- 1-D stencils ---------------------------------------------------------------------------
def _ratios(coarse: StaggeredGrid, fine: StaggeredGrid) -> tuple[int, int, int]:
    """Per-axis refinement ratios, after checking the two grids describe the same box."""
    if tuple(coarse.faces) != tuple(fine.faces):
        raise ValueError(f"boundary faces differ: {coarse.faces} vs {fine.faces}")
    if not np.allclose(coarse.lengths, fine.lengths, rtol=1e-12, atol=0.0):
        raise ValueError(f"box lengths differ: {coarse.lengths} vs {fine.lengths}")
    ratios = []
    for axis, (nc, nf) in enumerate(zip(coarse.cells, fine.cells, strict=True)):
        if nf % nc != 0:
            raise ValueError(
                f"axis {axis}: fine cells {nf} are not an integer multiple of coarse cells {nc}"
            )
        ratios.append(nf // nc)
    return tuple(ratios)


def stencil_1d(
    n_coarse: int, ratio: int, staggered: bool, lo: int, hi: int
) -> tuple[np.ndarray, np.ndarray]:
    """Coarse low index and weight of the linear interpolation at fine stored indices lo..hi-1.

    Parameters
    ----------
    n_coarse : coarse interior cells along the axis.
    ratio : fine cells per coarse cell along the axis.
    staggered : True for face positions (the component's own axis), False for centres.
    lo, hi : the fine stored index range [lo, hi).

    Returns
    -------
    index : int64 coarse stored index ``I`` with the fine point between ``I`` and ``I + 1``.
    weight : float64 weight ``t`` of ``I + 1`` (``1 - t`` goes to ``I``).

    Notes
    -----
    In units of the coarse spacing ``H``, the stored coarse index of a position ``x`` is
    ``s = x / H`` for faces and ``s = x / H + 1/2`` for centres. With ``h = H / ratio`` the
    fine face ``i`` gives ``s = i / ratio`` and the fine centre ``i`` gives
    ``s = (2 i - 1 + ratio) / (2 ratio)``; both are split into integer and fractional parts
    in integer arithmetic, so coincident points get weight exactly 0. The fine range stays
    within coarse stored indices 0..n_coarse+1 (ghosts included).
    """
    i = np.arange(lo, hi, dtype=np.int64)
    if staggered:
        num, den = i, ratio
    else:
        num, den = 2 * i - 1 + ratio, 2 * ratio
    index = num // den
    weight = (num % den) / den
    if index.size and (index.min() < 0 or index.max() > n_coarse):
        raise ValueError("fine points outside the coarse stored range")  # pragma: no cover
    return index, weight.astype(np.float64)


def _stencils(coarse: StaggeredGrid, fine: StaggeredGrid, component: int):
    """The three (index, weight) stencils and the fine unknown ranges of ``component``."""
    ratios = _ratios(coarse, fine)
    rng = fine.unknown_ranges(component)
    st = [
        stencil_1d(coarse.cells[a], ratios[a], component == a, int(rng[a, 0]), int(rng[a, 1]))
        for a in range(3)
    ]
    return st, rng


# -- the hot loop and its numpy twin --------------------------------------------------------
@njit(cache=True, parallel=True)
def trilinear_refine(src, ix, wx, iy, wy, iz, wz, lo, out):
    """out[lo0 + a, lo1 + b, lo2 + c] = trilinear interpolation of ``src`` (one component).

    ``src`` is the coarse component with ghosts filled; ``ix, wx`` (and y, z) are the 1-D
    stencils of :func:`stencil_1d` (coarse low index, weight of the high neighbour) for the
    fine points a = 0..len(ix)-1; ``lo`` is the (3,) int64 first fine stored index per axis.
    """
    na, nb, nc = ix.shape[0], iy.shape[0], iz.shape[0]
    for a in prange(na):
        i = ix[a]
        tx = wx[a]
        sx = 1.0 - tx
        for b in range(nb):
            j = iy[b]
            ty = wy[b]
            sy = 1.0 - ty
            for c in range(nc):
                k = iz[c]
                tz = wz[c]
                sz = 1.0 - tz
                low_x = sy * (sz * src[i, j, k] + tz * src[i, j, k + 1]) + ty * (
                    sz * src[i, j + 1, k] + tz * src[i, j + 1, k + 1]
                )
                high_x = sy * (sz * src[i + 1, j, k] + tz * src[i + 1, j, k + 1]) + ty * (
                    sz * src[i + 1, j + 1, k] + tz * src[i + 1, j + 1, k + 1]
                )
                out[lo[0] + a, lo[1] + b, lo[2] + c] = sx * low_x + tx * high_x


def trilinear_refine_ref(src, ix, wx, iy, wy, iz, wz, lo, out):
    """Plain-numpy twin of :func:`trilinear_refine` (same operation order)."""
    tx, ty, tz = wx[:, None, None], wy[None, :, None], wz[None, None, :]
    sx, sy, sz = 1.0 - tx, 1.0 - ty, 1.0 - tz

    def at(di, dj, dk):
        return src[np.ix_(ix + di, iy + dj, iz + dk)]

    low_x = sy * (sz * at(0, 0, 0) + tz * at(0, 0, 1)) + ty * (sz * at(0, 1, 0) + tz * at(0, 1, 1))
    high_x = sy * (sz * at(1, 0, 0) + tz * at(1, 0, 1)) + ty * (sz * at(1, 1, 0) + tz * at(1, 1, 1))
    out[
        lo[0] : lo[0] + ix.size,
        lo[1] : lo[1] + iy.size,
        lo[2] : lo[2] + iz.size,
    ] = sx * low_x + tx * high_x


# -- tricubic: 4-point Lagrange along each axis in turn -------------------------------------
def _pad_component(grid: StaggeredGrid, vel: np.ndarray, c: int) -> np.ndarray:
    """Component ``c`` with two ghost layers per axis (array index = stored index + 1),
    built from the unknowns: periodic axes wrap; at a wall the wall-normal component is
    odd about the wall face (0 on it), a tangential one odd (no-slip) or even (free-slip)
    about the wall."""
    comp = np.asarray(vel[c], dtype=np.float64)
    for axis in range(3):
        n = grid.cells[axis]
        idx = np.arange(-1, n + 3)  # the stored indices of the padded axis
        sign = np.ones(n + 4)
        if grid.periodic[axis]:
            src = (idx - 1) % n + 1
        elif c == axis:  # faces 0 and n are walls: odd about both
            src = np.where(idx < 0, -idx, np.where(idx > n, 2 * n - idx, idx))
            sign[(idx < 0) | (idx > n)] = -1.0
        else:  # centres 1..n; the wall lies half a cell beyond the first and the last
            src = np.where(idx < 1, 1 - idx, np.where(idx > n, 2 * n + 1 - idx, idx))
            for side, outside in ((0, idx < 1), (1, idx > n)):
                if grid.faces[2 * axis + side] == NO_SLIP:
                    sign[outside] = -1.0
        shape = [1, 1, 1]
        shape[axis] = n + 4
        comp = np.take(comp, src, axis=axis) * sign.reshape(shape)
        if c == axis and not grid.periodic[axis]:  # exactly zero on the walls
            sel = [slice(None)] * 3
            for face in (1, n + 1):
                sel[axis] = face
                comp[tuple(sel)] = 0.0
    return comp


def _cubic_axis(padded: np.ndarray, axis: int, s: np.ndarray) -> np.ndarray:
    """4-point Lagrange interpolation along ``axis`` at fractional stored indices ``s``
    (a padded axis: array index = stored index + 1)."""
    base = np.floor(s).astype(np.int64)
    t = s - base
    w = (
        -t * (t - 1.0) * (t - 2.0) / 6.0,
        (t + 1.0) * (t - 1.0) * (t - 2.0) / 2.0,
        -(t + 1.0) * t * (t - 2.0) / 2.0,
        (t + 1.0) * t * (t - 1.0) / 6.0,
    )
    shape = [1, 1, 1]
    shape[axis] = len(s)
    out = 0.0
    for j in range(4):  # points base - 1 .. base + 2, array indices base .. base + 3
        out = out + np.take(padded, base + j, axis=axis) * w[j].reshape(shape)
    return out


def tricubic_velocity(
    coarse_grid: StaggeredGrid,
    coarse_vel: np.ndarray,
    fine_grid: StaggeredGrid,
    domain=None,
) -> np.ndarray:
    """Tricubic (4-point Lagrange per axis) interpolation of a staggered velocity onto a
    finer grid (no projection); the layout of :func:`interpolate_velocity`.

    Exact for cubic polynomials away from walls; at walls the coarse field is continued
    by its reflection (see :func:`_pad_component`). One-off work per run (numpy, no
    kernel): three passes of four weighted gathers per component.

    ``domain``: a rank's block of ``fine_grid``
    (:class:`~saltation_cli.domain.Domain`): only its fine unknowns are interpolated, from
    the whole coarse field, and returned in the domain's layout (ghosts zero), the values
    of the whole-grid interpolation to the bit (every point's arithmetic is its own).
    """
    coarse_vel = np.asarray(coarse_vel, dtype=np.float64)
    if coarse_vel.shape != (3, *coarse_grid.shape):
        raise ValueError(
            f"coarse velocity shape {coarse_vel.shape}, grid wants {(3, *coarse_grid.shape)}"
        )
    out = fine_grid.new_velocity() if domain is None else domain.new_velocity()
    for c in range(3):
        stencils, rng = _stencils(coarse_grid, fine_grid, c)
        arr = _pad_component(coarse_grid, coarse_vel, c)
        target = []
        for axis in range(3):
            index, weight = stencils[axis]
            lo, hi = int(rng[axis, 0]), int(rng[axis, 1])
            if domain is not None:  # the block's unknowns: one-ghost stored 1 + o .. o + n
                o, n, g = domain.offset[axis], domain.local_cells[axis], domain.ghosts
                first, last = max(lo, 1 + o), min(hi, 1 + o + n)
                index, weight = index[first - lo : last - lo], weight[first - lo : last - lo]
                lo, hi = first - 1 - o + g, last - 1 - o + g  # the domain's stored indices
            arr = _cubic_axis(arr, axis, index + weight)
            target.append(slice(lo, hi))
        out[(c, *target)] = arr
    return out


# -- public API -----------------------------------------------------------------------------
def interpolate_velocity(
    coarse_grid: StaggeredGrid,
    coarse_vel: np.ndarray,
    fine_grid: StaggeredGrid,
    *,
    fill_coarse_halo: bool = True,
    kernel=trilinear_refine,
) -> np.ndarray:
    """Trilinear interpolation of a staggered velocity onto a finer grid (no projection).

    Parameters
    ----------
    coarse_grid, fine_grid : grids of the same box and boundary faces; the fine cells are an
        integer multiple (1 allowed) of the coarse cells on each axis.
    coarse_vel : (3, Nx+2, Ny+2, Nz+2) coarse velocity; it is not modified.
    fill_coarse_halo : fill the ghosts of (a copy of) ``coarse_vel`` with
        :func:`~saltation_cli.kernels.halo.fill_velocity_halo` first. Switch off only to
        interpolate the stored values as they are (tests of the stencil).
    kernel : :func:`trilinear_refine` (numba) or :func:`trilinear_refine_ref` (numpy).

    Returns
    -------
    (3, nx+2, ny+2, nz+2) fine velocity: every component trilinear in its coarse staggered
    positions, evaluated at its fine staggered positions, at the fine unknowns; the
    wall-normal faces on walls are exactly 0; the other ghosts are left 0 (not filled).
    """
    coarse_vel = np.asarray(coarse_vel, dtype=np.float64)
    if coarse_vel.shape != (3, *coarse_grid.shape):
        raise ValueError(
            f"coarse velocity shape {coarse_vel.shape}, grid wants {(3, *coarse_grid.shape)}"
        )
    src = coarse_vel.copy()
    if fill_coarse_halo:
        fill_velocity_halo(src, coarse_grid.faces)
    out = fine_grid.new_velocity()
    for c in range(3):
        (sx_, sy_, sz_), rng = _stencils(coarse_grid, fine_grid, c)
        lo = np.ascontiguousarray(rng[:, 0])
        kernel(np.ascontiguousarray(src[c]), *sx_, *sy_, *sz_, lo, out[c])
    for axis in range(3):  # wall faces: the normal velocity is zero (already 0 here)
        if not fine_grid.periodic[axis]:
            n = fine_grid.cells[axis]
            sel = [slice(None)] * 3
            for face in (0, n):
                sel[axis] = face
                out[axis][tuple(sel)] = 0.0
    return out


def refine_velocity(
    coarse_grid: StaggeredGrid,
    coarse_vel: np.ndarray,
    fine_grid: StaggeredGrid,
    solver=None,
    method: str = "cubic",
) -> np.ndarray:
    r"""Map a coarse staggered velocity onto a finer grid and make it divergence-free there.

    Used to move the LES spin-up field onto the DNS grid of the run pipeline (SPEC:
    "interpolation to the DNS grid (divergence-free)").

    Parameters
    ----------
    coarse_grid : the grid of ``coarse_vel``.
    coarse_vel : (3, Nx+2, Ny+2, Nz+2) velocity; not modified (its ghosts need not be filled).
    fine_grid : a grid of the same box and the same boundary faces, with an integer multiple
        (1 allowed) of the coarse cells on each axis.
    solver : a :class:`~saltation_cli.fluid.navier_stokes.FluidSolver` on ``fine_grid`` whose
        :meth:`project` is used; None builds one with ``nu = 1.0`` and default options (the
        projection does not depend on the viscosity).

    Returns
    -------
    (3, nx+2, ny+2, nz+2) fine velocity, discretely divergence-free (to round-off) at every
    interior cell, wall-normal faces on walls exactly 0, ghosts filled; in the layout of the
    solver's domain (its ghost width; the interpolation itself is done on one ghost layer).

    Notes
    -----
    Discretization (``method="linear"``; the cubic one continues the field the same way
    with two ghost layers): each component is interpolated trilinearly in its own
    staggered coarse positions, with the coarse ghosts filled first (periodic copies;
    no-slip tangential ghost = -interior, free-slip = +interior; wall-normal velocity 0
    on the walls); see
    :func:`interpolate_velocity`. The result is then projected,
    :math:`u \leftarrow u - \nabla\phi` with :math:`\nabla^2\phi = \nabla\cdot u`, by the
    fine solver's ``project(vel, 1.0)`` (discrete divergence faces-to-centres, direct
    Poisson solve with homogeneous Neumann conditions on walls, gradient centres-to-faces),
    and the fine ghosts are filled by the solver's halo.

    ``method``: ``"cubic"`` (default, :func:`tricubic_velocity`) or ``"linear"``
    (:func:`interpolate_velocity`). Linear interpolation damps modes that are
    under-resolved on the coarse grid: a 3-D Taylor-Green vortex refined 2x keeps 73 % of
    its kinetic energy at 8 coarse cells per wavelength, 93 % at 16 and 98 % at 32 (the
    projection itself removes < 0.2 %); the cubic stencil keeps far more (module notes).
    """
    if solver is None:
        solver = FluidSolver(fine_grid, 1.0)
    elif solver.grid != fine_grid:
        raise ValueError("the solver's grid is not the fine grid")
    dom = solver.domain
    if method == "cubic" and not dom.is_whole_grid:  # a rank's block of the fine grid
        fine = tricubic_velocity(coarse_grid, coarse_vel, fine_grid, domain=dom)
    elif method == "cubic":
        fine = dom.adopt(tricubic_velocity(coarse_grid, coarse_vel, fine_grid))
    elif method == "linear":
        fine = dom.adopt(interpolate_velocity(coarse_grid, coarse_vel, fine_grid))
    else:
        raise ValueError(f"unknown interpolation method {method!r}: 'cubic' or 'linear'")
    solver.project(fine, 1.0)
    solver.halo.fill_velocity(fine)
    return fine
