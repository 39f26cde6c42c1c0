"""The one halo of a :class:`~saltation_cli.domain.Domain`: ghosts filled, ghosts added back.

:meth:`Halo.fill_scalar` and :meth:`Halo.fill_velocity` fill the ``g`` ghost layers of a
local field: periodic images on a periodic axis (on one process a copy from the other end
of the block; a distributed run exchanges them with the neighbour ranks instead) and the
wall conditions on a wall. :meth:`Halo.accumulate` is the reverse: what a kernel wrote
into the ghosts of a periodic axis (the immersed-boundary spreading near the block's
edge) is added to the cells it stands for, and the ghosts are zeroed.

Conditions (index convention of :mod:`saltation_cli.domain`; n interior cells, g ghosts):

- periodic: ghost j < g is cell j + n, ghost j >= g + n is cell j - n (all components;
  the face g + n - 1 is the face g - 1);
- wall, cell-centred field or a tangential velocity component: ghost g - 1 - k =
  s * cell g + k and ghost g + n + k = s * cell g + n - 1 - k (k = 0 .. g - 1), with s the
  sign of the face code (no-slip -1, free-slip +1 for a velocity; ``wall_sign`` for a
  scalar);
- wall, normal velocity component: zero on the wall faces g - 1 and g + n - 1, odd about
  them: face g - 1 - k = -face g - 1 + k (k = 1 .. g - 1), face g + n - 1 + k =
  -face g + n - 1 - k (k = 1 .. g).

With g = 1 these are the conditions of ``kernels/halo.py``. Axes are filled in the order
x, y, z, each over the whole stored extent of the others, so edges and corners are
consistent; the reverse runs in the same order (a corner's contribution travels along x,
then z). The fills of different axes commute exactly (copies and sign changes), so
:meth:`Halo.accumulate_fill` may fill z first, in the same pass as its reverse.

A ``band`` (j0, j1) of stored y indices limits the periodic axes' work to the rows
j0 <= j < j1 (the immersed boundaries' forcing: what its stencils read and write lies in
the band, the rest of the ghosts stays as the last whole fill left it); None: all rows.
A periodic y axis takes no band.
"""

from __future__ import annotations

import numpy as np

from saltation_cli.domain import Domain
from saltation_cli.kernels.halo import (
    ACCUMULATE,
    ACCUMULATE_FILL,
    FILL,
    PERIODIC,
    WALL_ZERO_SIGNS,
    ZERO,
    periodic_rows,
)

_TANGENTIAL_SIGN = WALL_ZERO_SIGNS  # no-slip: -interior, free-slip: +interior


def _plane(axis: int, index, ndim: int = 3) -> tuple:
    """Index tuple selecting plane(s) ``index`` (an int or a slice) along ``axis``."""
    sel = [slice(None)] * ndim
    sel[axis] = index
    return tuple(sel)


class Halo:
    """Ghost fill and reverse accumulation for the fields of ``domain`` (one process:
    every axis whole; a distributed halo replaces the periodic copies by exchanges)."""

    def __init__(self, domain: Domain) -> None:
        self._check_axes(domain)
        self.domain = domain
        self.faces = domain.grid.faces
        self.g = domain.ghosts
        # per axis, the periodic copies as (low ghosts, their source, high ghosts, theirs),
        # index tuples of the last three axes (a field, or every component of a velocity):
        # built once, as the fills run several times a step
        g = self.g
        self._copies = []
        for axis, n in enumerate(domain.local_cells):
            planes = (slice(0, g), slice(n, n + g), slice(g + n, 2 * g + n), slice(g, 2 * g))
            self._copies.append(tuple((Ellipsis, *_plane(axis, s)) for s in planes))

    def _check_axes(self, domain: Domain) -> None:
        for a in range(3):
            if not domain.is_whole(a):
                raise NotImplementedError(
                    "a split axis needs the distributed halo (parallel.halo_mpi)"
                )

    def _band(self, band) -> tuple[int, int] | None:
        """``band`` as (j0, j1), or None for every row (also on a periodic y axis). A band
        that reaches the rows a wall's ghosts are mirrored from takes in those ghosts
        too: their periodic images are then refilled with them, in any order of axes."""
        if band is None or self.faces[2] == PERIODIC:
            return None
        g, ny = self.g, self.domain.shape[1]
        j0, j1 = int(band[0]), int(band[1])
        return (0 if j0 < 2 * g else j0), (ny if j1 > ny - 2 * g else j1)

    def _planes(self, axis: int, band) -> tuple:
        """The (low ghosts, their source, high ghosts, theirs) index tuples of ``axis``,
        limited to the y rows of ``band`` (x and z only; :meth:`_band`'s form)."""
        copies = self._copies[axis]
        if band is None or axis == 1:
            return copies
        ys = slice(band[0], band[1])
        return tuple((*t[:2], ys, *t[3:]) for t in copies)

    def _whole(self, axis: int) -> bool:
        """True if ``axis``'s images come from this block itself (not exchanged)."""
        return True

    # -- fill -----------------------------------------------------------------------------
    def _rows(self, f, mode: int, band=None) -> bool:
        """The z axis of a C-contiguous ``f`` by rows (:func:`periodic_rows`; numpy's
        strided copies of a few entries per row are slow); False if ``f`` is not."""
        if not f.flags.c_contiguous:
            return False
        j0, j1 = (0, f.shape[-2]) if band is None else band
        periodic_rows(f.reshape(-1, f.shape[-2], f.shape[-1]), self.g, mode, j0, j1)
        return True

    def _periodic(self, f, axis: int, band=None) -> None:
        """The periodic images along ``axis`` of ``f`` (a field, or all components)."""
        if axis == 2 and self._rows(f, FILL, band):
            return
        lo, lo_src, hi, hi_src = self._planes(axis, band)
        f[lo] = f[lo_src]
        f[hi] = f[hi_src]

    def _mirror(self, f, axis: int, low_sign: float, high_sign: float, sides=(True, True)):
        """Ghost planes = sign x their mirror images (in place: no temporary planes), at
        the low and/or high wall (``sides``)."""
        g, n = self.g, f.shape[axis] - 2 * self.g
        for k in range(g):
            if sides[0]:
                np.multiply(f[_plane(axis, g + k)], low_sign, out=f[_plane(axis, g - 1 - k)])
            if sides[1]:
                np.multiply(
                    f[_plane(axis, g + n - 1 - k)], high_sign, out=f[_plane(axis, g + n + k)]
                )  # fmt: skip

    def _odd_normal(self, f, axis: int, sides=(True, True)) -> None:
        """The wall-normal component at the walls (``sides``): zero on the wall face, odd
        about it in the ghosts."""
        g, n = self.g, f.shape[axis] - 2 * self.g
        lo, hi = g - 1, g + n - 1  # the wall faces
        if sides[0]:
            f[_plane(axis, lo)] = 0.0
        if sides[1]:
            f[_plane(axis, hi)] = 0.0
        if sides[0]:
            for k in range(1, g):
                np.negative(f[_plane(axis, lo + k)], out=f[_plane(axis, lo - k)])
        if sides[1]:
            for k in range(1, g + 1):
                np.negative(f[_plane(axis, hi - k)], out=f[_plane(axis, hi + k)])

    def fill_scalar(self, field, wall_sign: tuple[float, ...]) -> None:
        """Fill the ghosts of a cell-centred field; ``wall_sign[code]`` is the mirror sign
        of each wall face code (e.g. +1 for a Neumann pressure)."""
        for axis in range(3):
            low, high = self.faces[2 * axis], self.faces[2 * axis + 1]
            if low == PERIODIC:
                self._periodic(field, axis)
            else:
                self._mirror(field, axis, wall_sign[low], wall_sign[high])

    def fill_velocity(
        self, vel, axes: tuple[int, ...] = (0, 1, 2), band=None, walls_band=None
    ) -> None:
        """Fill the ghosts of the staggered velocity (3, *shape) along ``axes`` (the
        periodic ones over the rows of ``band``; the walls' whole). With ``walls_band``
        (j0, j1), of the y walls only those whose ghosts or mirrored rows these rows meet
        (:meth:`wall_sides`): for a caller that wrote only there since a whole fill, the
        others' ghosts still hold their values."""
        band = self._band(band)
        for axis in axes:
            low, high = self.faces[2 * axis], self.faces[2 * axis + 1]
            if low == PERIODIC:  # the three components alike, in one copy
                self._periodic(vel, axis, band)
                continue
            sides = self.wall_sides(axis, walls_band)
            for c in range(3):
                f = vel[c]
                if c == axis:
                    self._odd_normal(f, axis, sides)
                else:
                    self._mirror(f, axis, _TANGENTIAL_SIGN[low], _TANGENTIAL_SIGN[high], sides)

    def wall_sides(self, axis: int, walls_band) -> tuple[bool, bool]:
        """(low, high): the walls of ``axis`` to fill; with ``walls_band`` (y rows j0..j1-1)
        on the y axis, those whose rows (0 .. 2g - 1 at the low wall, ny - 2g - 1 .. ny - 1
        at the high one, ny the stored rows) come within a row of it."""
        if walls_band is None or axis != 1:
            return True, True
        g, ny = self.g, self.domain.shape[1]
        return int(walls_band[0]) <= 2 * g, int(walls_band[1]) >= ny - 2 * g - 1

    # -- reverse ----------------------------------------------------------------------------
    def zero_periodic(self, field, band=None) -> None:
        """Zero the ghosts of every periodic axis (a 3-D field or a (3, ...) velocity; the
        rows of ``band``), so that what a kernel then writes there is its contribution
        alone, for :meth:`accumulate`."""
        band = self._band(band)
        for axis in range(3):
            if self.faces[2 * axis] == PERIODIC:
                self._zero_ghosts(field, axis, band)

    def _zero_ghosts(self, field, axis: int, band=None) -> None:
        if axis == 2 and self._rows(field, ZERO, band):
            return
        lo, _, hi, _ = self._planes(axis, band)
        field[lo] = 0.0
        field[hi] = 0.0

    def accumulate(self, field, band=None) -> None:
        """Add the ghosts of every periodic axis to the cells they stand for and zero them
        (a 3-D field, or a (3, ...) velocity: each component alike; the rows of
        ``band``). Wall ghosts are left as they are (a stencil clipped at a wall writes
        there; the next fill overwrites)."""
        band = self._band(band)
        for axis in range(3):
            if self.faces[2 * axis] == PERIODIC:
                self._accumulate_axis(field, axis, band)

    def accumulate_fill(self, vel, band=None) -> None:
        """:meth:`accumulate`, then :meth:`fill_velocity`, of a velocity: the same values
        (the fills of different axes commute exactly), with the z axis's reverse and fill
        done in one pass over its ghosts when its images are this block's own."""
        band = self._band(band)
        fused = self.faces[4] == PERIODIC and self._whole(2) and vel.flags.c_contiguous
        for axis in range(3):
            if self.faces[2 * axis] != PERIODIC:
                continue
            if axis == 2 and fused:
                self._rows(vel, ACCUMULATE_FILL, band)
            else:
                self._accumulate_axis(vel, axis, band)
        self.fill_velocity(vel, (0, 1) if fused else (0, 1, 2), band)

    def _accumulate_axis(self, field, axis: int, band=None) -> None:
        """The periodic ghosts along ``axis`` added to their owners, then zeroed."""
        if axis == 2 and self._rows(field, ACCUMULATE, band):
            return
        lo, lo_owner, hi, hi_owner = self._planes(axis, band)
        field[lo_owner] += field[lo]
        field[hi_owner] += field[hi]
        field[lo] = 0.0
        field[hi] = 0.0
