"""Pencil transposes of a distributed run (mpi4py ``Alltoallv``).

A block array of one rank holds a range of two split axes. Within a sub-communicator of
``p`` ranks (one row or column of the process grid), :class:`Transpose` turns an array
whose axis ``whole`` is split over the ``p`` ranks and whose axis ``split`` is whole
into one where ``whole`` is whole and ``split`` is split (its :func:`~saltation_cli.
parallel.decomposition.split` blocks): the exchange of 2DECOMP&FFT's ``transpose_x_to_y``
(Li & Laizet 2010), with the array's axis order kept (no reordering in memory).

References
----------
Li, N. & Laizet, S. 2010 2DECOMP&FFT - a highly scalable 2D decomposition library and FFT
interface. Cray User Group 2010 conference.
"""

from __future__ import annotations

import time

import numpy as np

from saltation_cli.parallel.decomposition import split


def _index(axis: int, lo: int, hi: int) -> tuple[slice, ...]:
    out = [slice(None)] * 3
    out[axis] = slice(lo, hi)
    return tuple(out)


class Transpose:
    """Redistribute 3-D arrays between two pencil orientations over ``comm``.

    Parameters
    ----------
    comm : mpi4py communicator of the ``p`` ranks that share the other split axis.
    shape_in : the local shape before (axis ``whole`` holds this rank's block of it).
    whole : the axis split before and whole after.
    split_axis : the axis whole before and split after.
    n_whole : the global length of axis ``whole``.

    The blocks of both axes follow :func:`~saltation_cli.parallel.decomposition.split`
    over the ranks of ``comm`` in rank order. :meth:`forward` goes from the first
    orientation to the second, :meth:`backward` back; both are exact copies.
    """

    def __init__(self, comm, shape_in, whole: int, split_axis: int, n_whole: int) -> None:
        self.comm = comm
        p, me = comm.Get_size(), comm.Get_rank()
        self.whole, self.split = whole, split_axis
        self.shape_in = tuple(shape_in)
        self.a_blocks = split(n_whole, p)  # the blocks of ``whole`` (before: mine is a_blocks[me])
        self.b_blocks = split(self.shape_in[split_axis], p)
        if self.shape_in[whole] != self.a_blocks[me][1]:
            raise ValueError(
                f"axis {whole}: {self.shape_in[whole]} local cells, the block is"
                f" {self.a_blocks[me]}"
            )
        out = list(self.shape_in)
        out[whole] = n_whole
        out[split_axis] = self.b_blocks[me][1]
        self.shape_out = tuple(out)
        # counts of the pieces: before, piece q is my block of ``whole`` x q's of ``split``
        rest_in = int(np.prod(self.shape_in)) // (self.shape_in[whole] * self.shape_in[split_axis])
        na, nb = self.shape_in[whole], self.b_blocks[me][1]
        self._send = np.array([na * b[1] * rest_in for b in self.b_blocks], np.int64)
        self._recv = np.array([a[1] * nb * rest_in for a in self.a_blocks], np.int64)
        self._send[me] = self._recv[me] = 0  # my own piece is copied, not sent
        #: what the transposes cost so far (packing included) and what they sent to
        #: other ranks, for the benchmarks
        self.seconds = 0.0
        self.bytes_sent = 0
        self._kept: dict = {}
        # the pieces, as index tuples: of ``split`` (before) and of ``whole`` (after)
        self._split_pieces = [_index(split_axis, lo, lo + n) for lo, n in self.b_blocks]
        self._whole_pieces = [_index(whole, lo, lo + n) for lo, n in self.a_blocks]

    def _buffers(self, dtype, n_send: int, n_recv: int):
        """Send and receive buffers kept from call to call (fresh ones of several MiB
        cost their page faults on every transpose)."""
        key = (np.dtype(dtype).str, n_send, n_recv)
        if key not in self._kept:
            self._kept[key] = (np.empty(n_send, dtype), np.empty(n_recv, dtype))
        return self._kept[key]

    @staticmethod
    def _displacements(counts: np.ndarray) -> np.ndarray:
        return np.concatenate(([0], np.cumsum(counts)[:-1])).astype(np.int64)

    def _exchange(self, src, dst, pieces_from, pieces_to, send_counts, recv_counts):
        """Piece q of ``src`` (``pieces_from[q]``) to rank q, which puts it at its
        ``pieces_to[me]``. My own piece is copied directly, not through MPI."""
        from mpi4py import MPI

        t0 = time.perf_counter()
        me = self.comm.Get_rank()
        send, recv = self._buffers(src.dtype, int(send_counts.sum()), int(recv_counts.sum()))
        sd, rd = self._displacements(send_counts), self._displacements(recv_counts)
        for q, index in enumerate(pieces_from):
            if q != me:
                piece = src[index]
                send[sd[q] : sd[q] + send_counts[q]].reshape(piece.shape)[...] = piece
        kind = MPI.DOUBLE if src.dtype == np.float64 else MPI.C_DOUBLE_COMPLEX
        request = self.comm.Ialltoallv(
            [send, (send_counts, sd), kind], [recv, (recv_counts, rd), kind]
        )
        dst[pieces_to[me]] = src[pieces_from[me]]  # while the others' pieces travel
        request.Wait()
        for q, index in enumerate(pieces_to):
            if q != me:
                view = dst[index]
                view[...] = recv[rd[q] : rd[q] + recv_counts[q]].reshape(view.shape)
        self.bytes_sent += int(send_counts.sum()) * src.itemsize
        self.seconds += time.perf_counter() - t0
        return dst

    def forward(self, a: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """``a`` (``shape_in``) in the second orientation (``shape_out``); on one rank
        ``a`` itself (or copied into ``out``)."""
        return self._move(a, out, self.shape_out, self._split_pieces, self._whole_pieces,
                          self._send, self._recv)  # fmt: skip

    def backward(self, b: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """``b`` (``shape_out``) back in the first orientation (``shape_in``); on one rank
        ``b`` itself (or copied into ``out``)."""
        return self._move(b, out, self.shape_in, self._whole_pieces, self._split_pieces,
                          self._recv, self._send)  # fmt: skip

    def _move(self, src, out, shape, pieces_from, pieces_to, send_counts, recv_counts):
        if self.comm.Get_size() == 1:
            return src if out is None else np.copyto(out, src) or out
        if out is None:
            out = np.empty(shape, src.dtype)
        return self._exchange(src, out, pieces_from, pieces_to, send_counts, recv_counts)
