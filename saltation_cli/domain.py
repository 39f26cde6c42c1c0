"""The block of the grid one process holds: global and local extents, ghosts, namespace.

A :class:`Domain` is what every field and work array is allocated through, and what the
halo (:mod:`saltation_cli.halo`) fills. On one process the local block is the whole grid;
a distributed run (SPEC §7) gives each rank the block of its place in a process grid over
x and z (``offset``, ``local_cells``) and a communicator, and a GPU run another array
namespace (``xp``). Kernels see a local block with ``ghosts`` ghost layers on every side
and never wrap a periodic index: the halo provides the periodic images.

Index convention (``kernels/README.md`` with one ghost layer generalised to g): along each
axis the stored indices run 0 .. n + 2 g - 1, the interior cells g .. g + n - 1; cell i
is centred at ``(i - g + 1/2) h`` and a face velocity of index i sits on the high face of
cell i, at ``(i - g + 1) h``; so face g - 1 is the low boundary and face g + n - 1 the high
one (coordinates of the local block; add ``offset * h`` for the global ones).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import ModuleType

import numpy as np

from saltation_cli.grid import StaggeredGrid

#: The smallest ghost width: the flow solver's stencils reach one cell beyond the interior.
MIN_GHOSTS = 1

#: The ghost width the immersed boundaries' 3-point kernel needs once it reads ghosts
#: (:func:`ghosts_for_kernel`): it reaches two cells beyond the interior for a marker in
#: the first cell of a periodic axis (face staggering).
IBM_GHOSTS = 2


def ghosts_for_kernel(half_width: float) -> int:
    """Ghost layers an immersed-boundary stencil of ``half_width`` cells needs.

    A marker at X in the first cell (X >= 0) touches the faces k h with
    |k h - X| <= half_width h, the lowest k = -floor(half_width), which is stored index
    ``g - 1 + k`` (the low boundary face is g - 1): ``floor(half_width) + 1`` ghosts; the
    centre staggering and the high side reach no farther. 2 for the 3-point kernel
    (half-width 1.5), 3 for the 4-point one (2: its end points carry zero weight).
    """
    import math

    return max(IBM_GHOSTS, math.floor(half_width) + 1)


@dataclass(frozen=True)
class Domain:
    """The local block of ``grid`` that this process holds.

    Parameters
    ----------
    grid : the global grid (cells, lengths, face conditions).
    ghosts : ghost layers on every side (>= :data:`MIN_GHOSTS`).
    offset : global index (interior numbering, from 0) of the first local cell per axis.
    local_cells : local interior cells per axis (default: the whole grid).
    comm : the communicator of a distributed run (None on one process).
    xp : the array namespace (numpy; CuPy on a GPU later).
    """

    grid: StaggeredGrid
    ghosts: int = MIN_GHOSTS
    offset: tuple[int, int, int] = (0, 0, 0)
    local_cells: tuple[int, int, int] | None = None
    comm: object | None = None
    xp: ModuleType = field(default=np, repr=False)

    def __post_init__(self) -> None:
        if self.ghosts < MIN_GHOSTS:
            raise ValueError(f"ghosts must be >= {MIN_GHOSTS}, got {self.ghosts}")
        if self.local_cells is None:
            object.__setattr__(self, "local_cells", tuple(self.grid.cells))
        for a in range(3):
            lo, n, total = self.offset[a], self.local_cells[a], self.grid.cells[a]
            if n < 1 or lo < 0 or lo + n > total:
                raise ValueError(
                    f"axis {a}: local cells {lo}..{lo + n - 1} outside the grid's 0..{total - 1}"
                )
            if n < self.ghosts and self.is_whole(a) and self.grid.periodic[a]:
                raise ValueError(
                    f"axis {a}: {n} periodic cells cannot fill {self.ghosts} ghost layers"
                )

    @classmethod
    def of(cls, grid_or_domain, ghosts: int = MIN_GHOSTS) -> Domain:
        """``grid_or_domain`` itself if it is a Domain, else the whole of that grid with
        ``ghosts`` ghost layers (the one-process domain)."""
        if isinstance(grid_or_domain, Domain):
            return grid_or_domain
        return cls(grid_or_domain, ghosts=ghosts)

    # -- extents ------------------------------------------------------------------------
    def is_whole(self, axis: int) -> bool:
        """Whether the local block spans the whole grid along ``axis``."""
        return self.local_cells[axis] == self.grid.cells[axis]

    @property
    def shape(self) -> tuple[int, int, int]:
        """Stored shape of a local field with its ghosts."""
        return tuple(n + 2 * self.ghosts for n in self.local_cells)

    @property
    def interior(self) -> tuple[slice, slice, slice]:
        """The slices of the interior cells in a stored field."""
        g = self.ghosts
        return tuple(slice(g, g + n) for n in self.local_cells)

    @property
    def spacing(self) -> tuple[float, float, float]:
        return self.grid.spacing

    @property
    def cells(self) -> tuple[int, int, int]:
        """Local interior cells per axis (the grid's cells on one process)."""
        return self.local_cells

    @property
    def faces(self) -> tuple[int, ...]:
        """The grid's six face codes (x_low, x_high, y_low, ...)."""
        return self.grid.faces

    @property
    def periodic(self) -> tuple[bool, bool, bool]:
        return self.grid.periodic

    @property
    def lengths(self) -> tuple[float, float, float]:
        return self.grid.lengths

    @property
    def cell_volume(self) -> float:
        return self.grid.cell_volume

    @property
    def n_cells(self) -> int:
        """Local interior cells in all."""
        nx, ny, nz = self.local_cells
        return nx * ny * nz

    def unknown_range(self, component: int, axis: int) -> tuple[int, int]:
        """Stored index range [lo, hi) of the unknowns of ``component`` along ``axis``.

        Centres: g .. g + n - 1. Faces normal to ``axis``: the same on a periodic axis
        (face g + n - 1 is face g - 1), g .. g + n - 2 between walls (faces g - 1 and
        g + n - 1 are the walls, where the velocity is zero). With g = 1 these are
        :meth:`StaggeredGrid.unknown_range`'s.
        """
        n, g = self.local_cells[axis], self.ghosts
        if component == axis and not self.periodic[axis]:
            return g, g + n - 1
        return g, g + n

    def unknown_ranges(self, component: int) -> np.ndarray:
        """The three [lo, hi) ranges of ``component`` as a (3, 2) int64 array."""
        return np.array([self.unknown_range(component, a) for a in range(3)], dtype=np.int64)

    def ranges(self) -> np.ndarray:
        """Unknown ranges of all components, (3, 3, 2) int64: [component, axis, lo/hi]."""
        return np.stack([self.unknown_ranges(c) for c in range(3)])

    def centres(self, axis: int) -> np.ndarray:
        """Global centre coordinates of the stored indices along ``axis`` (ghosts included)."""
        n, h, g = self.local_cells[axis], self.spacing[axis], self.ghosts
        return (np.arange(n + 2 * g) - g + 0.5 + self.offset[axis]) * h

    def faces_at(self, axis: int) -> np.ndarray:
        """Global coordinates of the faces of the stored indices along ``axis``."""
        n, h, g = self.local_cells[axis], self.spacing[axis], self.ghosts
        return (np.arange(n + 2 * g) - g + 1 + self.offset[axis]) * h

    # -- reductions over the ranks --------------------------------------------------------
    # Scalars only (a step's dt, a bulk velocity, a diagnostic); gathered to every rank and
    # combined there in a fixed way, so every rank gets the same value and the same
    # process grid the same value each run. On one process the value itself.
    def max_over_ranks(self, value: float) -> float:
        """The largest of every rank's ``value``; NaN if any rank's is NaN (a blow-up on
        one rank must stop all: Python's ``max`` would drop a NaN that is not first)."""
        if self.comm is None:
            return value
        values = self.comm.allgather(value)
        return float("nan") if any(v != v for v in values) else max(values)

    def sum_over_ranks(self, value: float) -> float:
        """The sum of every rank's ``value``, correctly rounded (``math.fsum``: it does not
        depend on the order of the ranks)."""
        if self.comm is None:
            return value
        import math

        return math.fsum(self.comm.allgather(value))

    def sum_arrays_over_ranks(self, values: np.ndarray) -> np.ndarray:
        """Every rank's ``values`` (an array, e.g. the plane sums of one statistics
        sample) added up in the order of the ranks, on every rank: the same process grid
        gives the same sums to the bit each run. On one process ``values`` itself."""
        if self.comm is None:
            return values
        parts = self.comm.allgather(np.ascontiguousarray(values))
        total = parts[0].copy()
        for part in parts[1:]:
            total += part
        return total

    # -- allocation ---------------------------------------------------------------------
    def new_field(self, dtype=np.float64):
        """A zeroed cell-centred field with ghosts."""
        return self.xp.zeros(self.shape, dtype=dtype)

    def new_velocity(self, dtype=np.float64):
        """A zeroed staggered velocity (3, *shape)."""
        return self.xp.zeros((3, *self.shape), dtype=dtype)

    def new_interior(self, dtype=np.float64):
        """A zeroed interior-only field (no ghosts), e.g. the pressure solver's."""
        return self.xp.zeros(self.local_cells, dtype=dtype)

    def interior_of(self, field):
        """The interior view of a stored field (3-D, or (3, ...) for a velocity)."""
        return field[(..., *self.interior)]

    # -- the one-ghost layout of the grid --------------------------------------------------
    # One-off work (initial fields, the LES-to-DNS refinement, velocity files) is done in
    # the layout of StaggeredGrid (one ghost layer) and moved in and out here; the per-step
    # kernels work on the domain's own layout.
    def adopt(self, field):
        """A field of the grid's one-ghost layout (shape N + 2 of the whole grid, or
        (3, ...)) in this domain's: the interior of the local block copied, ghosts zero
        (fill them with the halo). On one process with one ghost layer ``field`` itself.
        A rank of a distributed run takes its block's window of the global field."""
        if self.ghosts == 1 and self.is_whole_grid:
            return field
        out = self.xp.zeros((*field.shape[:-3], *self.shape), dtype=field.dtype)
        window = tuple(
            slice(1 + o, 1 + o + n) for o, n in zip(self.offset, self.local_cells, strict=True)
        )
        out[(..., *self.interior)] = field[(..., *window)]
        return out

    def one_ghost(self, field):
        """The inverse of :meth:`adopt` on one process: this domain's field in the
        one-ghost layout of its block (the interior copied, ghosts zero). With one ghost
        layer ``field`` itself."""
        if self.ghosts == 1:
            return field
        shape = tuple(n + 2 for n in self.local_cells)
        out = self.xp.zeros((*field.shape[:-3], *shape), dtype=field.dtype)
        out[..., 1:-1, 1:-1, 1:-1] = field[(..., *self.interior)]
        return out

    @property
    def is_whole_grid(self) -> bool:
        """Whether this block is the whole grid (one process)."""
        return tuple(self.local_cells) == tuple(self.grid.cells)

    def gather_global(self, field):
        """The global field in the grid's one-ghost layout on every rank: every rank's
        interior put in place, the ghosts zero (:meth:`one_ghost` on one process). For
        one-off work on the whole grid (the LES-to-DNS refinement); it holds the whole
        field on every rank."""
        if self.comm is None:
            return self.one_ghost(field)
        pieces = self.comm.allgather((self.offset, np.ascontiguousarray(self.interior_of(field))))
        out = self.xp.zeros((*field.shape[:-3], *(n + 2 for n in self.grid.cells)), field.dtype)
        for offset, piece in pieces:
            window = tuple(
                slice(1 + o, 1 + o + n) for o, n in zip(offset, piece.shape[-3:], strict=True)
            )
            out[(..., *window)] = piece
        return out


def _one_ghost_window(offset, cells) -> tuple[slice, slice, slice]:
    """The slices of a block (``offset``, ``cells``) in a whole-grid field of the
    one-ghost layout."""
    return tuple(slice(1 + o, 1 + o + n) for o, n in zip(offset, cells, strict=True))
