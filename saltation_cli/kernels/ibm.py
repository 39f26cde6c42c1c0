"""Interpolation and spreading of the immersed boundary method (numba). See ``README.md``.

Uhlmann (2005): the velocity at a Lagrangian marker X_l is
``U_c(X_l) = sum_i u_c[i] delta_h(x_i - X_l) dx dy dz`` and a marker force F_l with volume
weight dV_l is spread as ``f_c[i] += F_l delta_h(x_i - X_l) dV_l``, with the tensor-product
delta ``delta_h(x) = prod_a phi(x_a / h_a) / h_a`` of ``kernels/delta.py``. The two maps are
adjoint: ``sum_l U_c(X_l) F_l dV_l == sum_i u_c[i] f_c[i] dx dy dz``.

Arguments shared by both kernels:

- ``field`` is ONE velocity component ``vel[c]``, shape (nx+2, ny+2, nz+2) with ghosts;
  ``component`` is c, which fixes the staggering: along axis a the stored index i sits at
  ``(i - s_a) h_a`` with ``s_a = 0`` for a == c (faces) and 1/2 otherwise (centres).
- ``markers`` (M, 3) absolute positions; ``inv_h``, ``h`` (3,) spacings and inverses;
  ``kernel_id`` from ``delta.KERNELS``; ``periodic`` (3,) bool; ``lengths`` (3,) domain
  lengths (used to wrap markers on periodic axes).
- Periodic axis: stencil indices are mapped onto the unknowns 1..n by
  ``((i - 1) mod n) + 1`` (face n is face 0), so ghosts are neither read nor written; a
  halo fill is needed after spreading only if the ghosts are used.
- Non-periodic axis: the stencil is clipped to the stored range 0..n+1 (ghosts included).
  Markers should stay at least a half-width from the wall for the moment conditions to
  hold; near a wall the clipped stencil reads/writes ghost and wall entries. Clipping keeps
  the two maps exact adjoints over all stored entries of that axis.

``interpolate_face`` runs in parallel over markers; ``spread_face`` is serial (markers of
one sphere share cells). The ``*_ref`` functions are the plain numpy twins.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from saltation_cli.kernels.delta import delta1d, delta1d_np, half_width

_MAXW = 6  # stencil points per axis (4 needed for peskin4, +slack at integer offsets)


@njit(cache=True)
def _axis_stencil(x, a, component, inv_h, kernel_id, periodic, lengths, n_stored, idx, wts):
    """Fill idx/wts with the stored indices and 1-D weights along axis a; return the count."""
    if periodic[a]:
        x = x - lengths[a] * math.floor(x / lengths[a])
    s = 0.0 if a == component else 0.5
    q = x * inv_h[a] + s  # fractional stored index of the marker
    hw = half_width(kernel_id)
    lo = math.floor(q - hw) + 1
    hi = math.floor(q + hw)
    n = n_stored - 2
    cnt = 0
    for i in range(lo, hi + 1):
        w = delta1d(kernel_id, i - q)
        if w == 0.0:
            continue
        if periodic[a]:
            m = (i - 1) % n + 1
        else:
            if i < 0 or i >= n_stored:
                continue
            m = i
        idx[cnt] = m
        wts[cnt] = w
        cnt += 1
    return cnt


@njit(cache=True)
def _stencil3(
    markers, p, component, inv_h, kernel_id, periodic, lengths, shape, ix, iy, iz, wx, wy, wz
):
    """The three 1-D stencils of marker ``p``; returns their lengths (nx, ny, nz)."""
    nx = _axis_stencil(
        markers[p, 0], 0, component, inv_h, kernel_id, periodic, lengths, shape[0], ix, wx
    )
    ny = _axis_stencil(
        markers[p, 1], 1, component, inv_h, kernel_id, periodic, lengths, shape[1], iy, wy
    )
    nz = _axis_stencil(
        markers[p, 2], 2, component, inv_h, kernel_id, periodic, lengths, shape[2], iz, wz
    )
    return nx, ny, nz


@njit(cache=True, parallel=True)
def interpolate_face(field, component, markers, inv_h, h, kernel_id, periodic, lengths, out):
    """out[l] = sum_i field[i] delta_h(x_i - X_l) dx dy dz for each marker l."""
    nm = markers.shape[0]
    for p in prange(nm):
        ix = np.empty(_MAXW, np.int64)
        iy = np.empty(_MAXW, np.int64)
        iz = np.empty(_MAXW, np.int64)
        wx = np.empty(_MAXW)
        wy = np.empty(_MAXW)
        wz = np.empty(_MAXW)
        nx, ny, nz = _stencil3(
            markers,
            p,
            component,
            inv_h,
            kernel_id,
            periodic,
            lengths,
            field.shape,
            ix,
            iy,
            iz,
            wx,
            wy,
            wz,
        )
        acc = 0.0
        for a in range(nx):
            for b in range(ny):
                wab = wx[a] * wy[b]
                for c in range(nz):
                    acc += wab * wz[c] * field[ix[a], iy[b], iz[c]]
        out[p] = acc


@njit(cache=True)
def spread_face(values, weights, component, markers, inv_h, h, kernel_id, periodic, lengths, out):
    """out[i] += sum_l values[l] weights[l] delta_h(x_i - X_l) (serial over markers)."""
    ix = np.empty(_MAXW, np.int64)
    iy = np.empty(_MAXW, np.int64)
    iz = np.empty(_MAXW, np.int64)
    wx = np.empty(_MAXW)
    wy = np.empty(_MAXW)
    wz = np.empty(_MAXW)
    inv_vol = inv_h[0] * inv_h[1] * inv_h[2]
    for p in range(markers.shape[0]):
        nx, ny, nz = _stencil3(
            markers,
            p,
            component,
            inv_h,
            kernel_id,
            periodic,
            lengths,
            out.shape,
            ix,
            iy,
            iz,
            wx,
            wy,
            wz,
        )
        f = values[p] * weights[p] * inv_vol
        for a in range(nx):
            for b in range(ny):
                fab = f * wx[a] * wy[b]
                for c in range(nz):
                    out[ix[a], iy[b], iz[c]] += fab * wz[c]


# ----------------------------------------------------------------------------------------
# numpy reference twins: full-axis weight vectors, minimum-image distance on periodic axes


def _axis_weights_ref(x, a, component, h, kernel_id, periodic, lengths, n_stored):
    """1-D weights over ALL stored indices 0..n_stored-1 along axis a (zeros on ghosts of
    periodic axes)."""
    n = n_stored - 2
    s = 0.0 if a == component else 0.5
    i = np.arange(n_stored, dtype=float)
    r = i - (x / h[a] + s)
    if periodic[a]:
        r = r - n * np.round(r / n)
        w = delta1d_np(kernel_id, r)
        w[0] = 0.0
        w[-1] = 0.0
        return w
    return delta1d_np(kernel_id, r)


def interpolate_face_ref(field, component, markers, h, kernel_id, periodic, lengths):
    """numpy twin of :func:`interpolate_face`; returns the (M,) marker values."""
    out = np.empty(len(markers))
    for p, x in enumerate(np.asarray(markers, dtype=float)):
        w = [
            _axis_weights_ref(x[a], a, component, h, kernel_id, periodic, lengths, field.shape[a])
            for a in range(3)
        ]
        out[p] = np.einsum("i,j,k,ijk->", w[0], w[1], w[2], field)
    return out


def spread_face_ref(values, weights, component, markers, h, kernel_id, periodic, lengths, out):
    """numpy twin of :func:`spread_face`; adds into ``out`` in place."""
    vol = float(h[0] * h[1] * h[2])
    for p, x in enumerate(np.asarray(markers, dtype=float)):
        w = [
            _axis_weights_ref(x[a], a, component, h, kernel_id, periodic, lengths, out.shape[a])
            for a in range(3)
        ]
        out += (values[p] * weights[p] / vol) * np.einsum("i,j,k->ijk", w[0], w[1], w[2])
    return out
