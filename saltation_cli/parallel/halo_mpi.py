"""The halo of a distributed run: periodic images from the neighbour ranks (mpi4py).

The same conditions and order as :class:`saltation_cli.halo.Halo` (axes x, y, z, each over
the whole stored extent of the others, so edges and corners come along the second axis's
exchange); along an axis split over several ranks the periodic copies become exchanges
with the two neighbours of the process grid (non-blocking, both directions at once), and
:meth:`DistributedHalo.accumulate` sends the ghosts to the ranks that own those cells,
which add them. An axis held whole by every rank (y, or x or z on a process grid of one
along it) is filled locally as on one process. The same values are added in the same
order as on one process, so a field filled or accumulated on any process grid equals the
one-process field to the last bit.

Rank ``r`` is at ``(r // pz, r % pz)`` (:class:`~saltation_cli.parallel.decomposition.
Decomposition`); its neighbours along x are ``(ix -+ 1) mod px`` and along z
``(iz -+ 1) mod pz``.
"""

from __future__ import annotations

import time

import numpy as np

from saltation_cli.domain import Domain
from saltation_cli.halo import Halo
from saltation_cli.parallel.decomposition import Decomposition

# message tags: axis and direction (towards the low or the high neighbour)
_TAG = {(0, -1): 10, (0, 1): 11, (2, -1): 30, (2, 1): 31}


class DistributedHalo(Halo):
    """:class:`~saltation_cli.halo.Halo` of one rank's block of ``decomposition``, with
    the periodic images of split axes exchanged over ``comm`` (an mpi4py communicator)."""

    def __init__(self, domain: Domain, decomposition: Decomposition, comm) -> None:
        self.decomposition = decomposition
        self.comm = comm
        rank = comm.Get_rank()
        if comm.Get_size() != decomposition.ranks:
            raise ValueError(
                f"{comm.Get_size()} ranks for a {decomposition.px} x {decomposition.pz} grid"
            )
        offset, cells = decomposition.block(rank)
        if tuple(domain.offset) != offset or tuple(domain.local_cells) != cells:
            raise ValueError(f"rank {rank}: the domain is not its block {offset}, {cells}")
        super().__init__(domain)
        ix, iz = decomposition.coords(rank)
        px, pz = decomposition.px, decomposition.pz
        #: what the exchanges cost so far and what they sent, for the benchmarks
        self.seconds = 0.0
        self.bytes_sent = 0
        #: per split axis, the (low, high) neighbour ranks
        self.neighbours = {}
        if px > 1:
            self.neighbours[0] = (((ix - 1) % px) * pz + iz, ((ix + 1) % px) * pz + iz)
        if pz > 1:
            self.neighbours[2] = (ix * pz + (iz - 1) % pz, ix * pz + (iz + 1) % pz)

    def _check_axes(self, domain: Domain) -> None:
        if not domain.is_whole(1):
            raise ValueError("the wall-normal axis y must be whole on every rank")

    def _exchange(self, f, axis: int, send: tuple, recv: tuple) -> list[np.ndarray]:
        """Send ``f[send[0]]`` to the low neighbour and ``f[send[1]]`` to the high one;
        return what came from the low and the high neighbour (shaped as ``f[recv[i]]``)."""
        t0 = time.perf_counter()
        low, high = self.neighbours[axis]
        out = [np.empty_like(f[recv[0]]), np.empty_like(f[recv[1]])]
        sends = [np.ascontiguousarray(f[send[0]]), np.ascontiguousarray(f[send[1]])]
        # what goes to the high neighbour arrives there from its low one: tag by direction
        reqs = [
            self.comm.Irecv(out[0], source=low, tag=_TAG[(axis, 1)]),
            self.comm.Irecv(out[1], source=high, tag=_TAG[(axis, -1)]),
            self.comm.Isend(sends[0], dest=low, tag=_TAG[(axis, -1)]),
            self.comm.Isend(sends[1], dest=high, tag=_TAG[(axis, 1)]),
        ]
        from mpi4py import MPI

        MPI.Request.Waitall(reqs)
        self.bytes_sent += sends[0].nbytes + sends[1].nbytes
        self.seconds += time.perf_counter() - t0
        return out

    def _whole(self, axis: int) -> bool:
        return axis not in self.neighbours

    def _periodic(self, f, axis: int, band=None) -> None:
        if axis not in self.neighbours:
            super()._periodic(f, axis, band)
            return
        lo, lo_src, hi, hi_src = self._planes(axis, band)
        # my low ghosts are my low neighbour's last interior planes (its lo_src), my high
        # ghosts my high neighbour's first (its hi_src): I send mine the other way
        from_low, from_high = self._exchange(f, axis, (hi_src, lo_src), (lo, hi))
        f[lo] = from_low
        f[hi] = from_high

    def _accumulate_axis(self, field, axis: int, band=None) -> None:
        if axis not in self.neighbours:
            super()._accumulate_axis(field, axis, band)
            return
        lo, lo_owner, hi, hi_owner = self._planes(axis, band)
        # my low ghosts belong to my low neighbour's last planes, my high ghosts to my
        # high neighbour's first: what arrives from the low neighbour (its high ghosts)
        # is added to my first planes, from the high one to my last
        from_low, from_high = self._exchange(field, axis, (lo, hi), (hi_owner, lo_owner))
        field[hi_owner] += from_low
        field[lo_owner] += from_high
        field[lo] = 0.0
        field[hi] = 0.0
