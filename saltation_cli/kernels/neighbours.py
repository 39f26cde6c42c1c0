"""Verlet neighbour lists built with cell lists, periodic along flagged axes (numba).

A pair (i, j) is listed when the centre distance (minimum image) is below r_i + r_j + skin.
Each mobile sphere lists all its neighbours (fixed ones included), sorted by index, so
that force sums run in the same order whenever the list is rebuilt.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def _axis_cells(c, n, periodic, out):
    """Neighbour cell indices of cell ``c`` along an axis of ``n`` cells; returns the count."""
    if periodic:
        if n >= 3:
            out[0] = (c - 1) % n
            out[1] = c
            out[2] = (c + 1) % n
            return 3
        for m in range(n):
            out[m] = m
        return n
    k = 0
    for m in range(c - 1, c + 2):
        if 0 <= m < n:
            out[k] = m
            k += 1
    return k


@njit(cache=True, inline="always")
def _cell_of(x, size, n, length, periodic):
    if periodic:
        x = x - length * np.floor(x / length)
    c = int(x / size)
    if c < 0:
        c = 0
    if c >= n:
        c = n - 1
    return c


@njit(cache=True)
def build_neighbour_list(pos, radius, fixed, lengths, periodic, skin, nbr, nbr_count):
    """Fill ``nbr[i, :nbr_count[i]]`` for every mobile sphere; return the largest count.

    A count above ``nbr.shape[1]`` means the list overflowed (the caller enlarges it).
    """
    n = pos.shape[0]
    rmax = 0.0
    for i in range(n):
        if radius[i] > rmax:
            rmax = radius[i]
    size = 2.0 * rmax + skin
    nc = np.empty(3, np.int64)
    csize = np.empty(3)
    for a in range(3):
        nc[a] = max(1, int(lengths[a] / size))
        csize[a] = lengths[a] / nc[a]
    head = np.full(nc[0] * nc[1] * nc[2], -1, np.int64)
    nxt = np.full(n, -1, np.int64)
    for i in range(n):  # serial binning: a linked list per cell
        ci = _cell_of(pos[i, 0], csize[0], nc[0], lengths[0], periodic[0])
        cj = _cell_of(pos[i, 1], csize[1], nc[1], lengths[1], periodic[1])
        ck = _cell_of(pos[i, 2], csize[2], nc[2], lengths[2], periodic[2])
        cell = (ci * nc[1] + cj) * nc[2] + ck
        nxt[i] = head[cell]
        head[cell] = i
    cap = nbr.shape[1]
    worst = 0
    for i in range(n):
        nbr_count[i] = 0
        if not fixed[i]:
            ax = np.empty(3, np.int64)
            ay = np.empty(3, np.int64)
            az = np.empty(3, np.int64)
            ci = _cell_of(pos[i, 0], csize[0], nc[0], lengths[0], periodic[0])
            cj = _cell_of(pos[i, 1], csize[1], nc[1], lengths[1], periodic[1])
            ck = _cell_of(pos[i, 2], csize[2], nc[2], lengths[2], periodic[2])
            mx = _axis_cells(ci, nc[0], periodic[0], ax)
            my = _axis_cells(cj, nc[1], periodic[1], ay)
            mz = _axis_cells(ck, nc[2], periodic[2], az)
            count = 0
            for a in range(mx):
                for b in range(my):
                    for c in range(mz):
                        j = head[(ax[a] * nc[1] + ay[b]) * nc[2] + az[c]]
                        while j >= 0:
                            if j != i:
                                d2 = 0.0
                                for d in range(3):
                                    dd = pos[j, d] - pos[i, d]
                                    if periodic[d]:
                                        dd -= lengths[d] * np.round(dd / lengths[d])
                                    d2 += dd * dd
                                reach = radius[i] + radius[j] + skin
                                if d2 < reach * reach:
                                    if count < cap:
                                        nbr[i, count] = j
                                    count += 1
                            j = nxt[j]
            nbr_count[i] = count
            if count <= cap:  # insertion sort: the canonical order (few entries)
                for p in range(1, count):
                    v = nbr[i, p]
                    q = p - 1
                    while q >= 0 and nbr[i, q] > v:
                        nbr[i, q + 1] = nbr[i, q]
                        q -= 1
                    nbr[i, q + 1] = v
    for i in range(n):
        if nbr_count[i] > worst:
            worst = nbr_count[i]
    return worst


def neighbour_pairs_reference(pos, radius, fixed, lengths, periodic, skin):
    """All listed pairs by brute force (numpy), as a set of (i, j), for tests."""
    n = pos.shape[0]
    delta = pos[None, :, :] - pos[:, None, :]
    for d in range(3):
        if periodic[d]:
            delta[..., d] -= lengths[d] * np.round(delta[..., d] / lengths[d])
    dist = np.sqrt((delta**2).sum(-1))
    reach = radius[:, None] + radius[None, :] + skin
    close = (dist < reach) & ~np.eye(n, dtype=bool) & ~fixed[:, None]
    return {(int(i), int(j)) for i, j in zip(*np.nonzero(close), strict=True)}
