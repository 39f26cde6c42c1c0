"""Verlet neighbour lists over the spheres and their periodic images (numba).

The particle set's halo: a sphere within one list reach ``size = 2 R_max + skin`` of a
periodic face has an image on the far side of the box, an entry ``(origin, offset)``
whose centre is the origin's plus ``offset`` (a multiple of the box length, exact). The
lists are built in the local frame over the spheres and these images, with cell lists
that do not wrap, and no kernel takes a minimum image: a partner's separation is
``(x_origin - x_i) + offset`` (bit for bit the minimum image ``d - L round(d / L)`` of a
box longer than two reaches, where ``round`` gives -1, 0 or 1 and ``L`` times it is exact).

Entry ``e`` of a list is a sphere for ``e < n`` (its own origin, offset 0) and image
``e - n`` otherwise. A pair (i, e) is listed when the centre distance is below
``r_i + r_e + skin``. Each mobile sphere lists all its neighbours (fixed ones included),
sorted by origin, so that force sums run in the same order whenever the lists are rebuilt.
A distributed run adds the neighbour ranks' spheres as further entries of the same table.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from saltation_cli.kernels.images import periodic_images


@njit(cache=True, inline="always")
def entry_origin(e, n, origin):
    """The sphere an entry of the lists stands for (itself, or an image's origin)."""
    return e if e < n else origin[e - n]


@njit(cache=True, inline="always")
def separation(i, e, pos, origin, offset):
    """(origin of entry e, the separation x_e - x_i as three floats): the image's offset
    added to the difference of the origins' positions."""
    n = pos.shape[0]
    if e < n:
        return e, pos[e, 0] - pos[i, 0], pos[e, 1] - pos[i, 1], pos[e, 2] - pos[i, 2]
    m = e - n
    o = origin[m]
    return (
        o,
        (pos[o, 0] - pos[i, 0]) + offset[m, 0],
        (pos[o, 1] - pos[i, 1]) + offset[m, 1],
        (pos[o, 2] - pos[i, 2]) + offset[m, 2],
    )


@njit(cache=True, inline="always")
def _cell_of(x, lo, size, n):
    c = int((x - lo) / size)
    if c < 0:
        c = 0
    if c >= n:
        c = n - 1
    return c


@njit(cache=True)
def build_neighbour_list(
    pos, radius, fixed, lengths, periodic, skin, nbr, nbr_count, origin, offset
):
    """Build the images (``origin``, ``offset``, of
    :func:`~saltation_cli.kernels.images.image_capacity` entries), then fill
    ``nbr[i, :nbr_count[i]]`` for every mobile sphere; return (largest count, images).

    A count above ``nbr.shape[1]`` means the list overflowed (the caller enlarges it). The
    cells cover the box and, on periodic axes, one reach beyond each face, where the
    images lie; nothing wraps.
    """
    n = pos.shape[0]
    rmax = 0.0
    for i in range(n):
        if radius[i] > rmax:
            rmax = radius[i]
    size = 2.0 * rmax + skin
    first = np.empty(n + 1, np.int64)
    m = periodic_images(pos, np.arange(n), np.full(n, size), lengths, periodic, first, offset)
    for p in range(n):
        for e in range(first[p], first[p + 1]):
            origin[e] = p
    total = n + m
    nc = np.empty(3, np.int64)
    csize = np.empty(3)
    lo = np.empty(3)
    for a in range(3):
        lo[a] = -size if periodic[a] else 0.0
        extent = lengths[a] - 2.0 * lo[a]
        nc[a] = max(1, int(extent / size))
        csize[a] = extent / nc[a]
    head = np.full(nc[0] * nc[1] * nc[2], -1, np.int64)
    nxt = np.full(total, -1, np.int64)
    for e in range(total - 1, -1, -1):  # serial binning: a linked list per cell
        o = entry_origin(e, n, origin)
        x0, x1, x2 = pos[o, 0], pos[o, 1], pos[o, 2]
        if e >= n:
            x0, x1, x2 = x0 + offset[e - n, 0], x1 + offset[e - n, 1], x2 + offset[e - n, 2]
        cell = (
            _cell_of(x0, lo[0], csize[0], nc[0]) * nc[1] + _cell_of(x1, lo[1], csize[1], nc[1])
        ) * nc[2] + _cell_of(x2, lo[2], csize[2], nc[2])
        nxt[e] = head[cell]
        head[cell] = e
    cap = nbr.shape[1]
    worst = 0
    for i in range(n):
        nbr_count[i] = 0
        if fixed[i]:
            continue
        ci = _cell_of(pos[i, 0], lo[0], csize[0], nc[0])
        cj = _cell_of(pos[i, 1], lo[1], csize[1], nc[1])
        ck = _cell_of(pos[i, 2], lo[2], csize[2], nc[2])
        count = 0
        for a in range(max(ci - 1, 0), min(ci + 2, nc[0])):
            for b in range(max(cj - 1, 0), min(cj + 2, nc[1])):
                for c in range(max(ck - 1, 0), min(ck + 2, nc[2])):
                    e = head[(a * nc[1] + b) * nc[2] + c]
                    while e >= 0:
                        o, d0, d1, d2 = separation(i, e, pos, origin, offset)
                        if o != i:
                            d2sum = d0 * d0 + d1 * d1 + d2 * d2
                            reach = radius[i] + radius[o] + skin
                            if d2sum < reach * reach:
                                if count < cap:
                                    nbr[i, count] = e
                                count += 1
                        e = nxt[e]
        nbr_count[i] = count
        if count <= cap:  # insertion sort by origin: the canonical order (few entries)
            for p in range(1, count):
                v = nbr[i, p]
                key = entry_origin(v, n, origin)
                q = p - 1
                while q >= 0 and entry_origin(nbr[i, q], n, origin) > key:
                    nbr[i, q + 1] = nbr[i, q]
                    q -= 1
                nbr[i, q + 1] = v
        if count > worst:
            worst = count
    return worst, m


def neighbour_pairs_reference(pos, radius, fixed, lengths, periodic, skin):
    """All listed pairs by brute force with minimum images (numpy), as a set of (i, j) of
    sphere indices, for tests."""
    n = pos.shape[0]
    delta = pos[None, :, :] - pos[:, None, :]
    for d in range(3):
        if periodic[d]:
            delta[..., d] -= lengths[d] * np.round(delta[..., d] / lengths[d])
    dist = np.sqrt((delta**2).sum(-1))
    reach = radius[:, None] + radius[None, :] + skin
    close = (dist < reach) & ~np.eye(n, dtype=bool) & ~fixed[:, None]
    return {(int(i), int(j)) for i, j in zip(*np.nonzero(close), strict=True)}
