"""The uniform staggered (MAC) grid: sizes, spacings, coordinates, per-face conditions.

Index conventions are those of ``saltation_cli/kernels/README.md``: one ghost layer, cell
centres at ``(i - 1/2) dx``, face velocities on the high face of the cell of equal index.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from saltation_cli.kernels.halo import FREE_SLIP, NO_SLIP, PERIODIC

_CODES = {"periodic": PERIODIC, "no_slip": NO_SLIP, "free_slip": FREE_SLIP}
GHOSTS = 1


@dataclass(frozen=True)
class StaggeredGrid:
    """A uniform MAC grid over ``[0, Lx] x [0, Ly] x [0, Lz]``.

    Parameters
    ----------
    cells : (nx, ny, nz) interior cells.
    lengths : (Lx, Ly, Lz) [m].
    faces : six boundary codes (x_low, x_high, y_low, y_high, z_low, z_high), each one of
        ``PERIODIC``, ``NO_SLIP``, ``FREE_SLIP``; periodic faces come in pairs.
    """

    cells: tuple[int, int, int]
    lengths: tuple[float, float, float]
    faces: tuple[int, int, int, int, int, int]

    def __post_init__(self) -> None:
        if any(n < 1 for n in self.cells) or any(L <= 0 for L in self.lengths):
            raise ValueError(f"bad grid: cells {self.cells}, lengths {self.lengths}")
        for axis in range(3):
            low, high = self.faces[2 * axis], self.faces[2 * axis + 1]
            if (low == PERIODIC) != (high == PERIODIC):
                raise ValueError(f"axis {axis}: periodic faces come in pairs")

    @classmethod
    def from_names(
        cls, cells: tuple[int, int, int], lengths: tuple[float, float, float], names: list[str]
    ) -> StaggeredGrid:
        """Build from face condition names ('periodic', 'no_slip', 'free_slip')."""
        return cls(tuple(cells), tuple(float(L) for L in lengths), tuple(_CODES[n] for n in names))

    @property
    def ghosts(self) -> int:
        """Ghost layers of its fields (one; a :class:`~saltation_cli.domain.Domain` may
        have more)."""
        return GHOSTS

    @property
    def spacing(self) -> tuple[float, float, float]:
        """(dx, dy, dz) [m]."""
        return tuple(L / n for L, n in zip(self.lengths, self.cells, strict=True))

    @property
    def shape(self) -> tuple[int, int, int]:
        """Stored shape of a field with its ghost layers."""
        return tuple(n + 2 * GHOSTS for n in self.cells)

    @property
    def periodic(self) -> tuple[bool, bool, bool]:
        """Whether each axis is periodic."""
        return tuple(self.faces[2 * a] == PERIODIC for a in range(3))

    @property
    def cell_volume(self) -> float:
        dx, dy, dz = self.spacing
        return dx * dy * dz

    @property
    def n_cells(self) -> int:
        nx, ny, nz = self.cells
        return nx * ny * nz

    def centres(self, axis: int) -> np.ndarray:
        """Cell-centre coordinates along ``axis`` for stored indices 0..n+1 (ghosts included)."""
        n, h = self.cells[axis], self.spacing[axis]
        return (np.arange(n + 2) - 0.5) * h

    def faces_at(self, axis: int) -> np.ndarray:
        """Face coordinates along ``axis`` for stored indices 0..n+1."""
        n, h = self.cells[axis], self.spacing[axis]
        return np.arange(n + 2) * h

    def unknown_range(self, component: int, axis: int) -> tuple[int, int]:
        """Stored index range [lo, hi) of the unknowns of ``component`` along ``axis``.

        Centres: 1..n. Faces normal to ``axis``: 1..n on a periodic axis (face n is face 0),
        1..n-1 between walls (faces 0 and n are the walls, where the velocity is zero).
        """
        n = self.cells[axis]
        if component == axis and not self.periodic[axis]:
            return 1, n
        return 1, n + 1

    def unknown_ranges(self, component: int) -> np.ndarray:
        """The three [lo, hi) ranges of ``component`` as a (3, 2) int64 array."""
        return np.array([self.unknown_range(component, a) for a in range(3)], dtype=np.int64)

    def ranges(self) -> np.ndarray:
        """Unknown ranges of all components, (3, 3, 2) int64: [component, axis, lo/hi]."""
        return np.stack([self.unknown_ranges(c) for c in range(3)])

    def new_field(self) -> np.ndarray:
        """A zeroed cell-centred field with ghosts."""
        return np.zeros(self.shape)

    def new_velocity(self) -> np.ndarray:
        """A zeroed velocity array (3, nx+2, ny+2, nz+2)."""
        return np.zeros((3, *self.shape))
