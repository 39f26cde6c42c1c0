"""Plain numpy twins of the operator kernels, for tests (whole-array slicing, no loops).

Each returns the operator on the full interior block 1..n of every axis; tests compare on
the unknown ranges.
"""

from __future__ import annotations

import numpy as np


def _s(f: np.ndarray, di: int = 0, dj: int = 0, dk: int = 0) -> np.ndarray:
    """Interior block of ``f`` shifted by (di, dj, dk)."""
    nx, ny, nz = (m - 2 for m in f.shape)
    return f[1 + di : nx + 1 + di, 1 + dj : ny + 1 + dj, 1 + dk : nz + 1 + dk]


def _unit(a: int) -> tuple[int, int, int]:
    return tuple(1 if b == a else 0 for b in range(3))


def _add(*offsets: tuple[int, int, int]) -> tuple[int, int, int]:
    return tuple(sum(o[a] for o in offsets) for a in range(3))


def _neg(o: tuple[int, int, int]) -> tuple[int, int, int]:
    return tuple(-x for x in o)


def convection_reference(vel: np.ndarray, h: tuple[float, float, float]) -> np.ndarray:
    """div(u_c u) in divergence form with midpoint interpolation, interior block."""
    out = []
    for c in range(3):
        ec = _unit(c)
        uc = vel[c]
        total = 0.0
        for d in range(3):
            ed = _unit(d)
            ud = vel[d]
            flux_p = 0.5 * (_s(ud) + _s(ud, *ec)) * 0.5 * (_s(uc) + _s(uc, *ed))
            flux_m = (
                0.5
                * (_s(ud, *_neg(ed)) + _s(ud, *_add(ec, _neg(ed))))
                * 0.5
                * (_s(uc, *_neg(ed)) + _s(uc))
            )
            total = total + (flux_p - flux_m) / h[d]
        out.append(total)
    return np.stack(out)


def laplacian_reference(vel: np.ndarray, h: tuple[float, float, float]) -> np.ndarray:
    """The 7-point Laplacian of each component, interior block."""
    out = []
    for c in range(3):
        f = vel[c]
        total = 0.0
        for d in range(3):
            e = _unit(d)
            total = total + (_s(f, *e) - 2 * _s(f) + _s(f, *_neg(e))) / h[d] ** 2
        out.append(total)
    return np.stack(out)


def stress_divergence_reference(
    vel: np.ndarray, nu_e: np.ndarray, h: tuple[float, float, float]
) -> np.ndarray:
    """div(nu_e (grad u + grad u^T)) with centre nu_e (ghosts filled), interior block."""
    out = []
    for c in range(3):
        ec = _unit(c)
        uc = vel[c]
        total = 0.0
        for d in range(3):
            ed = _unit(d)
            md = _neg(ed)
            if d == c:
                fp = 2 * _s(nu_e, *ec) * (_s(uc, *ec) - _s(uc)) / h[c]
                fm = 2 * _s(nu_e) * (_s(uc) - _s(uc, *md)) / h[c]
            else:
                ud = vel[d]
                n_p = 0.25 * (_s(nu_e) + _s(nu_e, *ec) + _s(nu_e, *ed) + _s(nu_e, *_add(ec, ed)))
                n_m = 0.25 * (_s(nu_e, *md) + _s(nu_e, *_add(ec, md)) + _s(nu_e) + _s(nu_e, *ec))
                fp = n_p * ((_s(uc, *ed) - _s(uc)) / h[d] + (_s(ud, *ec) - _s(ud)) / h[c])
                fm = n_m * (
                    (_s(uc) - _s(uc, *md)) / h[d] + (_s(ud, *_add(ec, md)) - _s(ud, *md)) / h[c]
                )
            total = total + (fp - fm) / h[d]
        out.append(total)
    return np.stack(out)


def divergence_reference(vel: np.ndarray, h: tuple[float, float, float]) -> np.ndarray:
    """div(u) at interior centres."""
    return sum((_s(vel[a]) - _s(vel[a], *_neg(_unit(a)))) / h[a] for a in range(3))


def gradient_reference(phi: np.ndarray, h: tuple[float, float, float]) -> np.ndarray:
    """grad(phi) on the faces of the interior block (phi with ghosts)."""
    return np.stack([(_s(phi, *_unit(c)) - _s(phi)) / h[c] for c in range(3)])
