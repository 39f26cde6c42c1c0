"""Ghost-layer fill of the grid's one-ghost layout (``StaggeredGrid``), and the face codes.

The fields a run steps live on a :class:`~saltation_cli.domain.Domain` and are filled by
:class:`saltation_cli.halo.Halo` (any ghost width; the routine a distributed run
replaces); these two functions serve the one-off work done on the grid's layout (initial
and refined fields, field output) and equal ``Halo`` at one ghost layer.

Not a numba kernel on purpose: it touches only the six boundary planes (O(n^2) of the O(n^3)
work of a step), and numpy slice copies do that at memory speed, except along the last
(z) axis, whose ghosts are a few entries at the end of every row: numpy copies those at a
tenth of that speed, so :func:`periodic_rows` does them (the Halo's z axis).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from numba import njit, prange

if TYPE_CHECKING:
    import numpy as np

PERIODIC, NO_SLIP, FREE_SLIP = 0, 1, 2  # face codes
NEUMANN_SIGNS = (1.0, 1.0, 1.0)  # pressure: zero normal gradient on every wall
WALL_ZERO_SIGNS = (1.0, -1.0, 1.0)  # eddy viscosity: zero on no-slip walls


def _plane(axis: int, index: int) -> tuple:
    """Index tuple selecting plane ``index`` along ``axis`` of a 3-D field."""
    sel = [slice(None)] * 3
    sel[axis] = index
    return tuple(sel)


def fill_scalar_halo(field: np.ndarray, faces: tuple[int, ...], wall_sign: tuple[float, ...]):
    """Fill the ghosts of a cell-centred field (shape n + 2 along every axis).

    Periodic axis: ghost 0 = cell n, ghost n+1 = cell 1. Wall face: ghost = sign x interior,
    where ``wall_sign[code]`` gives the sign for each face code (e.g. +1 for a Neumann
    pressure, -1 for a quantity that vanishes on a no-slip wall).
    """
    for axis in range(3):
        n = field.shape[axis] - 2
        low, high = faces[2 * axis], faces[2 * axis + 1]
        if low == PERIODIC:
            field[_plane(axis, 0)] = field[_plane(axis, n)]
            field[_plane(axis, n + 1)] = field[_plane(axis, 1)]
            continue
        field[_plane(axis, 0)] = wall_sign[low] * field[_plane(axis, 1)]
        field[_plane(axis, n + 1)] = wall_sign[high] * field[_plane(axis, n)]


_TANGENTIAL_SIGN = WALL_ZERO_SIGNS  # no-slip: -interior, free-slip: +interior


def fill_velocity_halo(
    vel: np.ndarray, faces: tuple[int, ...], axes: tuple[int, ...] = (0, 1, 2)
) -> None:
    """Fill the ghosts of the staggered velocity ``vel`` (3, nx+2, ny+2, nz+2) in place.

    Periodic axis: copies (face n is face 0). Wall, normal component: zero on the wall faces
    0 and n, ghost n+1 = -(face n-1). Wall, tangential components: mirrored ghosts, -interior
    (no-slip: zero at the wall) or +interior (free-slip: zero normal gradient).
    Axes are filled in order x, y, z over the whole extent of the others, so edge and corner
    ghosts are consistent. ``axes`` limits the fill to some axes.
    """
    for axis in axes:
        low, high = faces[2 * axis], faces[2 * axis + 1]
        for c in range(3):
            f = vel[c]
            n = f.shape[axis] - 2
            if low == PERIODIC:
                f[_plane(axis, 0)] = f[_plane(axis, n)]
                f[_plane(axis, n + 1)] = f[_plane(axis, 1)]
            elif c == axis:
                f[_plane(axis, 0)] = 0.0
                f[_plane(axis, n)] = 0.0
                f[_plane(axis, n + 1)] = -f[_plane(axis, n - 1)]
            else:
                f[_plane(axis, 0)] = _TANGENTIAL_SIGN[low] * f[_plane(axis, 1)]
                f[_plane(axis, n + 1)] = _TANGENTIAL_SIGN[high] * f[_plane(axis, n)]


#: :func:`periodic_rows` modes (ACCUMULATE_FILL: ACCUMULATE, then FILL, in one pass).
FILL, ZERO, ACCUMULATE, ACCUMULATE_FILL = 0, 1, 2, 3


@njit(cache=True, parallel=True)
def periodic_rows(planes, g, mode, j0, j1):  # pragma: no cover - compiled
    """The periodic ghosts of the last axis of ``planes`` (P, ny, n + 2 g), row by row,
    over the rows ``j0 <= j < j1`` of every plane (in parallel over the planes).

    FILL: ghost j < g = entry j + n, ghost g + n + j = entry g + j (the images); ZERO: the
    ghosts set to 0; ACCUMULATE: entry n + j += ghost j, entry g + j += ghost g + n + j,
    then the ghosts 0 (the adjoint of FILL); ACCUMULATE_FILL: ACCUMULATE, then FILL, row
    by row (one pass over the ghost entries instead of two). The same arithmetic as the
    numpy slices of :class:`saltation_cli.halo.Halo` on the other axes.
    """
    n = planes.shape[2] - 2 * g
    for r in prange(planes.shape[0]):
        rows = planes[r]
        for i in range(j0, j1):
            if mode == ACCUMULATE or mode == ACCUMULATE_FILL:
                for j in range(g):
                    rows[i, n + j] += rows[i, j]
                    rows[i, g + j] += rows[i, g + n + j]
            if mode == FILL or mode == ACCUMULATE_FILL:
                for j in range(g):
                    rows[i, j] = rows[i, j + n]
                    rows[i, g + n + j] = rows[i, g + j]
            else:  # ZERO, ACCUMULATE
                for j in range(g):
                    rows[i, j] = 0.0
                    rows[i, g + n + j] = 0.0
