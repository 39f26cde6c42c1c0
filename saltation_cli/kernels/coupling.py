"""Sums of the particle-fluid coupling (numba): IBM loads per sphere, fluid inside a sphere.

Conventions of ``README.md``: staggered velocity ``vel`` (3, nx+2, ny+2, nz+2) with one
ghost layer; component c of face index (i, j, k) sits at ``(i - s_0) h_0, (j - s_1) h_1,
(k - s_2) h_2`` with ``s_a = 0`` for a == c and 1/2 otherwise. The unknowns are indices
1..n on every axis (on a wall axis the face 0 is the wall, zero normal velocity).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from saltation_cli.kernels.prefetch import prefetch
from saltation_cli.kernels.volume_fraction import box_fraction_ref

#: rows of a sphere's box the inner-fluid integrals prefetch ahead of the one they sum
#: (0.72-0.75x the kernel's time for 1 to 12 rows on the ``bench ibm`` bed, the field
#: fresh from memory; 3 in the middle)
PREFETCH_ROWS = 3


@njit(cache=True)
def marker_loads(marker_force, weights, offsets, owner, force, torque):
    """force[p] += sum_l F_l dV_l and torque[p] += sum_l r_l x F_l dV_l over p's markers."""
    for m in range(marker_force.shape[0]):
        p = owner[m]
        fx = marker_force[m, 0] * weights[m]
        fy = marker_force[m, 1] * weights[m]
        fz = marker_force[m, 2] * weights[m]
        rx, ry, rz = offsets[m, 0], offsets[m, 1], offsets[m, 2]
        force[p, 0] += fx
        force[p, 1] += fy
        force[p, 2] += fz
        torque[p, 0] += ry * fz - rz * fy
        torque[p, 1] += rz * fx - rx * fz
        torque[p, 2] += rx * fy - ry * fx


@njit(cache=True, inline="always")
def _corner_plane(q00, q01, q10, q11, ez2, r):
    """(sum -phi H(-phi), sum |phi|) over the four corners of one z plane of a face: the
    corner distances ``phi = sqrt(q_ab + ez^2) - r`` (q_ab the corner columns' squared
    in-plane distances). The level set of a face is (n_lo + n_hi) / (t_lo + t_hi) of its
    two planes, and the upper plane of face k is the lower one of face k + 1: its sums
    are carried, not its four distances."""
    p0 = math.sqrt(q00 + ez2) - r
    p1 = math.sqrt(q01 + ez2) - r
    p2 = math.sqrt(q10 + ez2) - r
    p3 = math.sqrt(q11 + ez2) - r
    tot = (abs(p0) + abs(p1)) + (abs(p2) + abs(p3))
    neg = (max(-p0, 0.0) + max(-p1, 0.0)) + (max(-p2, 0.0) + max(-p3, 0.0))
    return neg, tot


@njit(cache=True)
def _image_inner(vel, cx, cy, cz, r, h, n, dvol, half_diag, acc, flat, strides):
    """Add sum alpha u dV and sum alpha r x u dV over the unknowns of one image (centre
    cx, cy, cz) of a sphere of radius r into ``acc[0:3]`` and ``acc[3:6]``: the loop body
    of :func:`inner_integrals`, a function of its own (numba's parallel lowering of it
    inlined took seconds longer to compile on a first run). The loops are clipped to the
    unknowns 1..n of every axis; the periodic images do the rest. ``flat`` is the
    velocity's flat view and ``strides`` = (offset of vel[0, 0, 0, 0], component, x, y
    strides) in it: each row prefetches the one :data:`PREFETCH_ROWS` ahead."""
    base, sc, sx, sy = strides
    # control volumes with centre distance d >= r + half_diag are outside (alpha = 0),
    # those with d <= r - half_diag inside (alpha = 1): distance tests on squares, the
    # level set only in the shell between, and each y-z row only over its k-range
    ro2 = (r + half_diag) * (r + half_diag)
    ri2 = (r - half_diag) * (r - half_diag) if r > half_diag else -1.0
    lx, ly, lz, ax, ay, az = acc[0], acc[1], acc[2], acc[3], acc[4], acc[5]
    for c in range(3):
        s0 = 0.0 if c == 0 else 0.5
        s1 = 0.0 if c == 1 else 0.5
        s2 = 0.0 if c == 2 else 0.5
        lo0 = max(math.floor((cx - r) / h[0] + s0) - 1, 1)
        hi0 = min(math.floor((cx + r) / h[0] + s0) + 2, n[0])
        lo1 = max(math.floor((cy - r) / h[1] + s1) - 1, 1)
        hi1 = min(math.floor((cy + r) / h[1] + s1) + 2, n[1])
        lo2 = max(math.floor((cz - r) / h[2] + s2) - 1, 1)
        hi2 = min(math.floor((cz + r) / h[2] + s2) + 2, n[2])
        for i in range(lo0, hi0 + 1):
            x = (i - s0) * h[0]
            for j in range(lo1, hi1 + 1):
                y = (j - s1) * h[1]
                # the row PREFETCH_ROWS ahead (into the next x-plane near its end): its
                # box's z extent, a cache line (8 values) at a time
                jn, inx = j + PREFETCH_ROWS, i
                if jn > hi1:
                    jn, inx = lo1 + (jn - hi1 - 1), i + 1
                if inx <= hi0:
                    o = base + c * sc + inx * sx + jn * sy + lo2
                    for t in range(0, hi2 - lo2 + 1, 8):
                        prefetch(flat, o + t)
                rho2 = (x - cx) * (x - cx) + (y - cy) * (y - cy)
                if rho2 >= ro2:  # the row misses the sphere's reach
                    continue
                # only the k whose control volumes can reach the sphere (and a spare
                # one at each end: the distance test below decides)
                zr = math.sqrt(ro2 - rho2)
                k0 = max(lo2, math.floor((cz - zr) / h[2] + s2))
                k1 = min(hi2, math.floor((cz + zr) / h[2] + s2) + 1)
                rx, ry = x - cx, y - cy
                # squared in-plane distances of the four corner columns (a, b)
                exm, exp_ = rx - 0.5 * h[0], rx + 0.5 * h[0]
                eym, eyp = ry - 0.5 * h[1], ry + 0.5 * h[1]
                q00, q01 = exm * exm + eym * eym, exm * exm + eyp * eyp
                q10, q11 = exp_ * exp_ + eym * eym, exp_ * exp_ + eyp * eyp
                n_lo = t_lo = n_hi = t_hi = 0.0  # the corner planes' sums (_corner_plane)
                # the faces ka..kb lie inside by a cell's margin (alpha = 1 by the
                # test below too): summed in a loop without tests, in the same order
                ka, kb = k1 + 1, k1
                if rho2 < ri2:
                    zi = math.sqrt(ri2 - rho2)
                    ka = max(k0, math.floor((cz - zi) / h[2] + s2) + 2)
                    kb = min(k1, math.floor((cz + zi) / h[2] + s2) - 1)
                    if ka > kb:
                        ka = k1 + 1  # none
                cached = k0 - 2  # the face whose upper corner plane is in n_hi, t_hi
                k = k0 - 1
                while k < k1:
                    k += 1
                    if k == ka:
                        while True:
                            z = (k - s2) * h[2]
                            rz = z - cz
                            u = 1.0 * vel[c, i, j, k] * dvol
                            if c == 0:
                                lx += u
                                ay += rz * u
                                az -= ry * u
                            elif c == 1:
                                ly += u
                                az += rx * u
                                ax -= rz * u
                            else:
                                lz += u
                                ax += ry * u
                                ay -= rx * u
                            if k == kb:
                                break
                            k += 1
                        continue
                    z = (k - s2) * h[2]
                    rz = z - cz
                    d2 = rho2 + rz * rz
                    if d2 >= ro2:  # outside (alpha = 0)
                        continue
                    if d2 <= ri2:  # inside: the corner level set would give 1
                        alpha = 1.0
                    else:
                        if cached == k - 1:
                            n_lo, t_lo = n_hi, t_hi
                        else:
                            ez = rz - 0.5 * h[2]
                            n_lo, t_lo = _corner_plane(q00, q01, q10, q11, ez * ez, r)
                        ez = rz + 0.5 * h[2]
                        n_hi, t_hi = _corner_plane(q00, q01, q10, q11, ez * ez, r)
                        cached = k
                        tot = t_lo + t_hi
                        alpha = (n_lo + n_hi) / tot if tot > 0.0 else 0.0
                        if alpha == 0.0:
                            continue
                    u = alpha * vel[c, i, j, k] * dvol
                    if c == 0:
                        lx += u
                        ay += rz * u
                        az -= ry * u
                    elif c == 1:
                        ly += u
                        az += rx * u
                        ax -= rz * u
                    else:
                        lz += u
                        ax += ry * u
                        ay -= rx * u
    acc[0], acc[1], acc[2], acc[3], acc[4], acc[5] = lx, ly, lz, ax, ay, az


@njit(cache=True, parallel=True)
def inner_integrals(vel, ghosts, spheres, centres, radii, h, first, offset, linear, angular):
    """linear[q] = sum alpha u dV, angular[q] = sum alpha r x u dV over sphere spheres[q].

    ``vel`` (C-contiguous) has ``ghosts`` ghost layers; the sums run over the unknowns
    of the block, for each of the sphere's images ``offset[first[q]:first[q + 1]]`` (its
    own centre among them: :func:`~saltation_cli.kernels.images.sphere_copies`, reach
    r + 2 h; a sphere across a periodic seam takes its faces at the other end through its
    image there, and no index is wrapped).

    ``alpha`` is the solid fraction of each face's control volume (``box_fraction`` of
    ``volume_fraction.py``, the level set of the solid-fraction field), ``r`` the face
    position minus the image's centre, ``dV = hx hy hz``. The 0/1 cases are found by
    squared distances and the rows of the bounding box are cut to the sphere's reach
    (equal to evaluating every face of the box, to rounding at the 0/1 thresholds). Along
    a row the level set's corners are shared: the upper four corners of face k are the
    lower four of face k + 1, so a cut face costs four square roots, not eight, and their
    two sums are carried (:func:`_corner_plane`; the level set of ``box_fraction`` to
    rounding, its corners summed in another order). The box's rows are a kilobyte and
    more apart, which the hardware prefetchers do not follow: each row prefetches the one
    :data:`PREFETCH_ROWS` ahead (:func:`~saltation_cli.kernels.prefetch.prefetch`).
    """
    g = ghosts
    n = (vel.shape[1] - 2 * g, vel.shape[2] - 2 * g, vel.shape[3] - 2 * g)
    one = vel[:, g - 1 :, g - 1 :, g - 1 :]  # unknown i (1..n) at one[c, i]
    flat = vel.reshape(-1)
    sy = vel.shape[3]
    sx = vel.shape[2] * sy
    sc = vel.shape[1] * sx
    strides = ((g - 1) * (sx + sy + 1), sc, sx, sy)  # of one[c, i, j, k] in flat
    dvol = h[0] * h[1] * h[2]
    half_diag = 0.5 * math.sqrt(h[0] * h[0] + h[1] * h[1] + h[2] * h[2])
    for q in prange(spheres.shape[0]):
        p = spheres[q]
        acc = np.zeros(6)
        for m in range(first[q], first[q + 1]):
            _image_inner(
                one, centres[p, 0] + offset[m, 0], centres[p, 1] + offset[m, 1],
                centres[p, 2] + offset[m, 2], radii[p], h, n, dvol, half_diag, acc, flat,
                strides,
            )  # fmt: skip
        linear[q, 0] = acc[0]
        linear[q, 1] = acc[1]
        linear[q, 2] = acc[2]
        angular[q, 0] = acc[3]
        angular[q, 1] = acc[4]
        angular[q, 2] = acc[5]


def inner_integrals_ref(vel, spheres, centres, radii, h, periodic):
    """numpy twin of :func:`inner_integrals` (loops over every unknown; small grids only)."""
    n = np.array(vel.shape[1:]) - 2
    dvol = float(np.prod(h))
    linear = np.zeros((len(spheres), 3))
    angular = np.zeros((len(spheres), 3))
    for q, p in enumerate(spheres):
        for c in range(3):
            s = np.where(np.arange(3) == c, 0.0, 0.5)
            idx = [np.arange(1, n[a] + 1) for a in range(3)]
            coords = [(idx[a] - s[a]) * h[a] for a in range(3)]
            # nearest periodic image of each coordinate relative to the centre
            rel = []
            for a in range(3):
                d = coords[a] - centres[p, a]
                if periodic[a]:
                    length = n[a] * h[a]
                    d = d - length * np.round(d / length)
                rel.append(d)
            rx, ry, rz = np.meshgrid(*rel, indexing="ij")
            alpha = np.vectorize(box_fraction_ref)(rx, ry, rz, h[0], h[1], h[2], radii[p])
            u = alpha * vel[c, 1:-1, 1:-1, 1:-1] * dvol
            linear[q, c] = u.sum()
            r = (rx, ry, rz)
            e = np.zeros(3)
            e[c] = 1.0
            for a in range(3):  # (r x e_c)_a u
                b, d = (a + 1) % 3, (a + 2) % 3
                angular[q, a] += ((r[b] * e[d] - r[d] * e[b]) * u).sum()
    return linear, angular
