"""Periodic images of spheres: the particle set's halo in one process (numba).

A sphere whose reach (its radius and whatever margin the caller's stencil needs) crosses a
periodic face of the box has an image on the far side: the same sphere with its centre
moved by the box length, ``offset`` = +L or -L per axis, exact. Kernels that run over the
cells or the partners of a sphere take its images from here and clip their loops to the
local block, so that no kernel maps an index or a separation back into the box. A
distributed run adds the images and the neighbour ranks' spheres from the halo exchange
of the particle set; the kernels stay as they are.
"""

from __future__ import annotations

import numpy as np
from numba import njit


def image_capacity(n: int, periodic, with_self: bool = False) -> int:
    """The most entries :func:`periodic_images` can write for ``n`` spheres: 2^p - 1 images
    each on p periodic axes (a sphere in a corner of the box is near every periodic face
    at once); one more each ``with_self`` (:func:`sphere_copies`)."""
    per = 2 ** int(np.count_nonzero(periodic))
    return n * (per if with_self else per - 1)


@njit(cache=True, inline="always")
def _images(centres, spheres, reach, lengths, periodic, with_self, first, offset):
    """The images of spheres ``centres[spheres[q]]``; return how many were written.

    Per axis a sphere whose centre is nearer than its ``reach[q]`` to the face at 0 has an
    image at ``x + L``, one nearer to the face at L an image at ``x - L``; its images are
    every combination of these shifts (none shifted, first, only ``with_self``). Sphere q's
    offsets are ``offset[first[q]:first[q + 1]]`` (``first`` holds len(spheres) + 1
    entries; ``offset`` :func:`image_capacity` rows).
    """
    m = 0
    shifts = np.zeros((3, 3))  # per axis: 0, then the shifts that apply
    count = np.empty(3, np.int64)
    for q in range(spheres.shape[0]):
        p = spheres[q]
        first[q] = m
        for a in range(3):
            count[a] = 1
            if periodic[a]:
                x = centres[p, a]
                if x < reach[q]:
                    shifts[a, count[a]] = lengths[a]
                    count[a] += 1
                if x >= lengths[a] - reach[q]:
                    shifts[a, count[a]] = -lengths[a]
                    count[a] += 1
        for u in range(count[0]):
            for v in range(count[1]):
                for w in range(count[2]):
                    if u == 0 and v == 0 and w == 0 and not with_self:
                        continue
                    offset[m, 0] = shifts[0, u]
                    offset[m, 1] = shifts[1, v]
                    offset[m, 2] = shifts[2, w]
                    m += 1
    first[spheres.shape[0]] = m
    return m


@njit(cache=True)
def periodic_images(centres, spheres, reach, lengths, periodic, first, offset):
    """The periodic images of spheres ``centres[spheres[q]]`` (not the spheres): the
    neighbour lists' halo. See :func:`_images`; returns the count."""
    return _images(centres, spheres, reach, lengths, periodic, False, first, offset)


@njit(cache=True)
def sphere_copies(centres, spheres, reach, lengths, periodic, first, offset):
    """Each sphere ``centres[spheres[q]]`` (offset 0, first) and its periodic images: all
    the copies of it that a block's cells can see. See :func:`_images`; returns the count."""
    return _images(centres, spheres, reach, lengths, periodic, True, first, offset)


def copies_of(centres, spheres, reach, lengths, periodic) -> tuple[np.ndarray, np.ndarray]:
    """(first, offset) of :func:`sphere_copies` on arrays of their own: every copy of each
    sphere ``centres[spheres[q]]`` whose ``reach[q]`` a block's cells can see."""
    spheres = np.asarray(spheres, dtype=np.int64)
    periodic = np.asarray(periodic, dtype=np.bool_)
    first = np.empty(len(spheres) + 1, np.int64)
    offset = np.empty((image_capacity(len(spheres), periodic, with_self=True), 3))
    sphere_copies(
        centres, spheres, np.asarray(reach, dtype=float), np.asarray(lengths, dtype=float),
        periodic, first, offset,
    )  # fmt: skip
    return first, offset
