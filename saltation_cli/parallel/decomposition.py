"""How a grid is split over the ranks of a distributed run: a 2-D process grid over x and z.

SPEC §7: the ranks form a ``px x pz`` grid over the periodic directions, the wall-normal
direction y stays whole on every rank (the bed fills the bottom of every column, so every
rank gets the same share of it, and the pressure solver's tridiagonal sweeps run along y
without communication). Rank ``r`` sits at ``(r // pz, r % pz)`` of the process grid; along
each axis the cells are split as evenly as they go, the first ``n mod p`` blocks one cell
longer.

The pressure solver transposes the y-pencils of the flow solver into x-pencils (x whole,
y split over px) and z-pencils (z whole, y split over pz) for its FFTs, as CaNS and
2DECOMP&FFT do; so y must hold at least ``max(px, pz)`` cells, and each block at least the
ghost width along x and z (a ghost layer comes from one neighbour's interior).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: The case-file key of the process grid, named by every error here.
KEY = "run.decomposition"


class DecompositionError(ValueError):
    """A process grid that does not fit the grid or the rank count: ``key`` (the TOML key)
    and ``reason``."""

    def __init__(self, reason: str, key: str = KEY):
        self.key, self.reason = key, reason
        super().__init__(f"{key}: {reason}")


def split(n: int, p: int) -> list[tuple[int, int]]:
    """(offset, count) of ``p`` near-equal blocks of ``n`` cells, the longer ones first."""
    base, extra = divmod(n, p)
    out = []
    start = 0
    for k in range(p):
        count = base + (1 if k < extra else 0)
        out.append((start, count))
        start += count
    return out


@dataclass(frozen=True)
class Decomposition:
    """A ``px x pz`` process grid over the global ``cells`` (y whole)."""

    cells: tuple[int, int, int]
    px: int
    pz: int

    @property
    def ranks(self) -> int:
        return self.px * self.pz

    def coords(self, rank: int) -> tuple[int, int]:
        """The rank's place (ix, iz) in the process grid."""
        if not 0 <= rank < self.ranks:
            raise ValueError(f"rank {rank} outside 0..{self.ranks - 1}")
        return divmod(rank, self.pz)

    def block(self, rank: int) -> tuple[tuple[int, int, int], tuple[int, int, int]]:
        """(offset, local cells) of the rank's block, per axis, in interior numbering."""
        ix, iz = self.coords(rank)
        ox, nx = split(self.cells[0], self.px)[ix]
        oz, nz = split(self.cells[2], self.pz)[iz]
        return (ox, 0, oz), (nx, self.cells[1], nz)

    def largest_block(self) -> tuple[int, int, int]:
        """The local cells of rank 0, whose block is the largest along every axis."""
        return self.block(0)[1]

    def check(self, ghosts: int) -> None:
        """Raise :class:`DecompositionError` where the blocks cannot hold the ghost width
        or the pressure solver's pencils."""
        nx, ny, nz = self.cells
        if self.px < 1 or self.pz < 1:
            raise DecompositionError(f"[px, pz] must be positive, got {list(self.grid)}")
        smallest = (nx // self.px, nz // self.pz)
        if min(smallest) < ghosts:
            raise DecompositionError(
                f"{self.px} x {self.pz} ranks over {nx} x {nz} cells (x, z) leaves"
                f" blocks of {smallest[0]} x {smallest[1]} cells, fewer than the {ghosts} ghost"
                " layers they must give their neighbours"
            )
        if nz // 2 + 1 < self.pz:
            raise DecompositionError(
                f"the pressure solver splits the {nz // 2 + 1} Fourier modes of z over"
                f" pz = {self.pz} ranks; use fewer ranks along z"
            )
        if ny < max(self.px, self.pz):
            raise DecompositionError(
                f"the pressure solver's pencils split y ({ny} cells) over"
                f" max(px, pz) = {max(self.px, self.pz)} ranks; use fewer ranks along x or z"
            )

    @property
    def grid(self) -> tuple[int, int]:
        return (self.px, self.pz)

    def halo_cells(self, ghosts: int) -> int:
        """Cells of the largest block's ghost layers that come from other ranks per field
        (x and z faces with their edges; a single rank along an axis fills its own)."""
        nx, ny, nz = self.largest_block()
        gx = 2 * ghosts if self.px > 1 else 0
        gz = 2 * ghosts if self.pz > 1 else 0
        return ny * ((nx + gx) * (nz + gz) - nx * nz)


def process_grid(cells: tuple[int, int, int], ranks: int) -> Decomposition:
    """The default ``px x pz`` for ``ranks``: of the factorisations whose blocks and
    pencils fit, the one with the least halo surface per rank, ``nz / pz + nx / px``
    (proportional to the ghost cells exchanged); on a tie the one with more ranks
    along x (the longer axis of a channel)."""
    if ranks < 1:
        raise DecompositionError(f"the rank count must be at least 1, got {ranks}", "--ranks")
    nx, ny, nz = cells
    best = None
    for px in range(1, ranks + 1):
        if ranks % px:
            continue
        pz = ranks // px
        if px > nx or pz > nz or max(px, pz) > ny:
            continue
        score = (nz / pz + nx / px, -px)
        if best is None or score < best[0]:
            best = (score, px, pz)
    if best is None:
        raise DecompositionError(
            f"{ranks} ranks do not fit {nx} x {ny} x {nz} cells as a px x pz process grid"
            " (px <= nx, pz <= nz, max(px, pz) <= ny); use fewer ranks"
        )
    return Decomposition(tuple(cells), best[1], best[2])


def decomposition_for(
    cells: tuple[int, int, int], ranks: int, requested: tuple[int, int] | None, ghosts: int
) -> Decomposition:
    """The case's ``[run] decomposition`` for ``ranks`` (automatic when None), checked."""
    if requested is None:
        d = process_grid(cells, ranks)
    else:
        px, pz = requested
        if px * pz != ranks:
            raise DecompositionError(f"[{px}, {pz}] is {px * pz} ranks, but the run has {ranks}")
        d = Decomposition(tuple(cells), px, pz)
    d.check(ghosts)
    return d


def describe(d: Decomposition, ghosts: int) -> dict:
    """The decomposition as plain numbers (for ``saltate validate --ranks``)."""
    nx, ny, nz = d.largest_block()
    small = d.block(d.ranks - 1)[1]
    local = math.prod(d.largest_block())
    return {
        "ranks": d.ranks,
        "process_grid": [d.px, d.pz],
        "largest_block": [nx, ny, nz],
        "smallest_block": list(small),
        "cells_per_rank": local,
        "ghosts": ghosts,
        "halo_cells_per_field": d.halo_cells(ghosts),
    }
