"""The moving markers of a rank's block laid out anew every step (numba).

A distributed run's rank forces the markers that lie in its block
(:mod:`saltation_cli.parallel.ibm_mpi`). After every step the mobile spheres have moved,
so their markers are placed again: each sphere's marker pattern (offsets ``r_l`` and
weights ``dV_l`` of :func:`~saltation_cli.particles.markers.sphere_markers`) at its
centre, the position taken into the box on a periodic axis (numpy's ``mod``: into
[0, L), L itself to 0), kept if it lies in the block along the split axes
(``low <= x < high``), in block coordinates (``x - low``, clipped below the block
length against rounding), with the rigid-body target velocity
``u_p + omega_p x r_l``; then sorted by cell (x, then y, then z: the forcing walks the
field in memory order), stably. :func:`place_markers` and :func:`sorted_markers` do in
two passes what the numpy of the one-off bed layout does in a dozen: the same
arithmetic, so the same markers, to the bit, in the same order.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy", inline="always")
def _numpy_mod(x, length):
    """``np.mod(x, length)`` for length > 0 (fmod, then into [0, length))."""
    m = np.fmod(x, length)
    if m != 0.0:
        if m < 0.0:
            m += length
    else:
        m = 0.0  # numpy's +0 for a zero remainder
    return m


@njit(cache=True, error_model="numpy")
def place_markers(
    entries, pattern, first, offsets, weights, centres, velocity, omega, periodic, lengths,
    split, low, high, top, h, keys, out_local, out_weight, out_offset, out_owner, out_target,
    out_key,
):  # fmt: skip
    """The markers of the spheres ``entries`` that lie in the block, unsorted; returns
    their count.

    Sphere ``s = entries[q]`` takes the pattern ``pattern[s]``: markers
    ``first[k] .. first[k + 1] - 1`` of ``offsets`` (L, 3) and ``weights`` (L,).
    ``periodic``, ``split`` (3,) bool; ``lengths`` the box's; ``low``, ``high`` the block's
    edges; ``top`` the largest block coordinate of a split axis (below its length);
    ``h`` the cell sides and ``keys`` (3,) int64 the cell counts of the sort key
    ``(i keys[1] + j) keys[2] + k``. Writes each kept marker's block position, weight,
    offset, sphere (``out_owner``), target velocity and key.
    """
    m = 0
    box = np.empty(3)
    for q in range(entries.shape[0]):
        s = entries[q]
        k = pattern[s]
        cx, cy, cz = centres[s, 0], centres[s, 1], centres[s, 2]
        ux, uy, uz = velocity[s, 0], velocity[s, 1], velocity[s, 2]
        wx, wy, wz = omega[s, 0], omega[s, 1], omega[s, 2]
        for lm in range(first[k], first[k + 1]):
            rx, ry, rz = offsets[lm, 0], offsets[lm, 1], offsets[lm, 2]
            box[0], box[1], box[2] = cx + rx, cy + ry, cz + rz
            inside = True
            for a in range(3):
                if periodic[a]:
                    b = _numpy_mod(box[a], lengths[a])
                    if b >= lengths[a]:
                        b = 0.0
                    box[a] = b
                if split[a] and not (box[a] >= low[a] and box[a] < high[a]):
                    inside = False
            if not inside:
                continue
            key = np.int64(0)
            for a in range(3):
                x = box[a] - (low[a] if split[a] else 0.0)
                if split[a]:
                    x = min(max(x, 0.0), top[a])
                out_local[m, a] = x
                key = key * keys[a] + np.int64(math.floor(x / h[a]))
            out_weight[m] = weights[lm]
            out_offset[m, 0], out_offset[m, 1], out_offset[m, 2] = rx, ry, rz
            out_owner[m] = s
            # np.cross's terms: (w_y r_z - w_z r_y, w_z r_x - w_x r_z, w_x r_y - w_y r_x)
            out_target[m, 0] = ux + (wy * rz - wz * ry)
            out_target[m, 1] = uy + (wz * rx - wx * rz)
            out_target[m, 2] = uz + (wx * ry - wy * rx)
            out_key[m] = key
            m += 1
    return m


@njit(cache=True)
def stable_argsort(key):
    """The permutation that sorts the int64 ``key`` stably (as ``np.argsort(key,
    kind="stable")``): a least-significant-digit radix sort on 16-bit digits of
    ``key - key.min()``, O(n) per digit: 1.7e6 keys of 27 bits in 0.09 s, where a merge
    sort took 0.4 s and 11-bit digits (three passes) 0.13 s."""
    n = key.shape[0]
    order = np.arange(n)
    if n < 2:
        return order
    lo = key.min()
    span = key.max() - lo
    tmp = np.empty(n, np.int64)
    count = np.empty(65536, np.int64)
    shift = 0
    while True:
        count[:] = 0
        for j in range(n):
            count[((key[order[j]] - lo) >> shift) & 0xFFFF] += 1
        total = 0
        for b in range(65536):  # the first slot of each digit
            c = count[b]
            count[b] = total
            total += c
        for j in range(n):
            p = order[j]
            d = ((key[p] - lo) >> shift) & 0xFFFF
            tmp[count[d]] = p
            count[d] += 1
        order, tmp = tmp, order
        shift += 16
        if (span >> shift) == 0:
            return order


@njit(cache=True, error_model="numpy")
def sorted_markers(
    count, key, local, weight, offset, owner, target, at, dst_local, dst_weight, dst_offset,
    dst_owner, dst_target,
):  # fmt: skip
    """The first ``count`` markers of :func:`place_markers` stably sorted by ``key``,
    written from index ``at`` on into the ``dst_*`` arrays."""
    order = stable_argsort(key[:count])
    for j in range(count):
        p = order[j]
        d = at + j
        for a in range(3):
            dst_local[d, a] = local[p, a]
            dst_offset[d, a] = offset[p, a]
            dst_target[d, a] = target[p, a]
        dst_weight[d] = weight[p]
        dst_owner[d] = owner[p]
