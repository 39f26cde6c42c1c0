"""Time the IBM interpolation and spreading kernels on a bed-like set of sphere markers.

222 random non-overlapping spheres of D/dx = 16 (805 markers each, 178 710 in all) with
centres between 0.5 D + 3 dx and 4.5 D above the bed y = 0 of a 192 x 96 x 128 grid
(12 D x 6 D x 8 D), periodic in x and z, walls in y. Times, per marker per component (each
repeat spreads or interpolates the three components once), with 1 and 2 numba threads:

- ``interpolate_face old`` / ``spread_face old (serial)``: the kernels as they were before
  the parallel spreading (a verbatim local copy: per-point ``delta1d`` calls, geometry
  arrays passed into the per-marker helpers, stencil scratch allocated per marker in the
  interpolation);
- ``interpolate_face new``, ``spread_face_serial new`` (the new stencils, one thread, the
  markers in their order) and ``spread_face new (coloured)``, the parallel x-slab
  colouring of ``saltation_cli.kernels.ibm.slabs``.

Each figure is the minimum and the median of ``--repeats`` repeats (default 5) after a
warm-up call that also compiles; the speed-up is against the old kernel on 1 thread. The
machine is shared with other jobs: a second thread only pays when no other process holds
a core (the printed load average is a hint; repeat the run when the serial rows, which do
not depend on the thread count, differ between the 1- and 2-thread blocks). The new and
old results are also compared (max relative difference, rounding only).

Usage: ``python benchmarks/ibm_spreading.py [--kernel roma3|peskin4] [--repeats 5]
[--threads 1 2] [--seed S] [--json]``
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time
from pathlib import Path

import numba
import numpy as np
from numba import njit, prange

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from saltation_cli.kernels import delta as dl  # noqa: E402
from saltation_cli.kernels.delta import delta1d, half_width  # noqa: E402
from saltation_cli.kernels.ibm import reference, slabs  # noqa: E402
from saltation_cli.particles.ibm import MarkerSet  # noqa: E402

CELLS = (192, 96, 128)
_MAXW = 6
D_CELLS = 16
N_SPHERES = 222


# ---------------------------------------------------------------------------------------
# The kernels as they were before the parallel spreading (a verbatim copy of the old
# saltation_cli/kernels/ibm/reference.py, for the speed-up)


@njit(cache=True)
def _axis_stencil_old(x, a, component, inv_h, kernel_id, periodic, lengths, n_stored, idx, wts):
    if periodic[a]:
        x = x - lengths[a] * math.floor(x / lengths[a])
    s = 0.0 if a == component else 0.5
    q = x * inv_h[a] + s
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
def _stencil3_old(
    markers, p, component, inv_h, kernel_id, periodic, lengths, shape, ix, iy, iz, wx, wy, wz
):
    nx = _axis_stencil_old(
        markers[p, 0], 0, component, inv_h, kernel_id, periodic, lengths, shape[0], ix, wx
    )
    ny = _axis_stencil_old(
        markers[p, 1], 1, component, inv_h, kernel_id, periodic, lengths, shape[1], iy, wy
    )
    nz = _axis_stencil_old(
        markers[p, 2], 2, component, inv_h, kernel_id, periodic, lengths, shape[2], iz, wz
    )
    return nx, ny, nz


@njit(cache=True, parallel=True)
def interpolate_face_old(field, component, markers, inv_h, h, kernel_id, periodic, lengths, out):
    for p in prange(markers.shape[0]):
        ix = np.empty(_MAXW, np.int64)
        iy = np.empty(_MAXW, np.int64)
        iz = np.empty(_MAXW, np.int64)
        wx = np.empty(_MAXW)
        wy = np.empty(_MAXW)
        wz = np.empty(_MAXW)
        nx, ny, nz = _stencil3_old(
            markers, p, component, inv_h, kernel_id, periodic, lengths, field.shape,
            ix, iy, iz, wx, wy, wz,
        )  # fmt: skip
        acc = 0.0
        for a in range(nx):
            for b in range(ny):
                wab = wx[a] * wy[b]
                for c in range(nz):
                    acc += wab * wz[c] * field[ix[a], iy[b], iz[c]]
        out[p] = acc


@njit(cache=True)
def spread_face_old(
    values, weights, component, markers, inv_h, h, kernel_id, periodic, lengths, out
):
    ix = np.empty(_MAXW, np.int64)
    iy = np.empty(_MAXW, np.int64)
    iz = np.empty(_MAXW, np.int64)
    wx = np.empty(_MAXW)
    wy = np.empty(_MAXW)
    wz = np.empty(_MAXW)
    inv_vol = inv_h[0] * inv_h[1] * inv_h[2]
    for p in range(markers.shape[0]):
        nx, ny, nz = _stencil3_old(
            markers, p, component, inv_h, kernel_id, periodic, lengths, out.shape,
            ix, iy, iz, wx, wy, wz,
        )  # fmt: skip
        f = values[p] * weights[p] * inv_vol
        for a in range(nx):
            for b in range(ny):
                fab = f * wx[a] * wy[b]
                for c in range(nz):
                    out[ix[a], iy[b], iz[c]] += fab * wz[c]


# ---------------------------------------------------------------------------------------


def random_bed(rng, lengths, diameter, count, y_range):
    """Centres of ``count`` non-overlapping spheres (random sequential addition), periodic
    in x and z, with centres in ``y_range``."""
    centres = np.empty((count, 3))
    n = 0
    tries = 0
    while n < count:
        tries += 1
        if tries > 200 * count:
            raise RuntimeError("could not place the spheres")
        c = rng.uniform((0.0, y_range[0], 0.0), (lengths[0], y_range[1], lengths[2]))
        d = centres[:n] - c
        for a in (0, 2):
            d[:, a] -= lengths[a] * np.round(d[:, a] / lengths[a])
        if n and (d * d).sum(axis=1).min() < diameter * diameter:
            continue
        centres[n] = c
        n += 1
    return centres


def _rel(new, old):
    return float(np.abs(new - old).max() / np.abs(old).max())


def timings(fn, repeats):
    """(min, median) wall time of fn() over ``repeats`` calls after one warm-up call."""
    fn()
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return min(ts), statistics.median(ts)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kernel", choices=sorted(dl.KERNELS), default="roma3")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--seed", type=int, default=2014)
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = ap.parse_args()

    kid = dl.KERNELS[args.kernel]
    diameter = 1.0
    dx = diameter / D_CELLS
    h = np.full(3, dx)
    inv_h = 1.0 / h
    lengths = np.array(CELLS) * dx
    periodic = np.array([True, False, True])
    rng = np.random.default_rng(args.seed)
    centres = random_bed(rng, lengths, diameter, N_SPHERES, (0.5 * diameter + 3 * dx, 4.5))
    ms = MarkerSet.from_spheres(
        centres, np.full(N_SPHERES, 0.5 * diameter), dx, lengths=lengths, periodic=periodic
    )
    pos = np.ascontiguousarray(ms.positions)
    dv = np.ascontiguousarray(ms.weights)
    m = len(dv)
    shape = tuple(n + 2 for n in CELLS)
    fields = [rng.standard_normal(shape) for _ in range(3)]
    outs = [np.zeros(shape) for _ in range(3)]
    values = rng.standard_normal(m)
    res = np.empty(m)

    def interp(fn):
        def run():
            for c in range(3):
                fn(fields[c], c, pos, inv_h, h, kid, periodic, lengths, res)

        return run

    def spread(fn):
        def run():
            for c in range(3):
                fn(values, dv, c, pos, inv_h, h, kid, periodic, lengths, outs[c])

        return run

    cases = {
        "interpolate_face old": interp(interpolate_face_old),
        "interpolate_face new": interp(reference.interpolate_face),
        "spread_face old (serial)": spread(spread_face_old),
        "spread_face_serial new": spread(reference.spread_face_serial),
        "spread_face new (coloured)": spread(reference.spread_face),
    }
    # the new kernels reproduce the old ones (to rounding: other summation order/formulas)
    check = {}
    for c in range(3):
        a, b = np.empty(m), np.empty(m)
        interpolate_face_old(fields[c], c, pos, inv_h, h, kid, periodic, lengths, a)
        reference.interpolate_face(fields[c], c, pos, inv_h, h, kid, periodic, lengths, b)
        check["interpolate"] = max(check.get("interpolate", 0.0), _rel(b, a))
        a, b = np.zeros(shape), np.zeros(shape)
        spread_face_old(values, dv, c, pos, inv_h, h, kid, periodic, lengths, a)
        reference.spread_face(values, dv, c, pos, inv_h, h, kid, periodic, lengths, b)
        check["spread"] = max(check.get("spread", 0.0), _rel(b, a))
    del a, b

    rows = []
    for threads in args.threads:
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
        for name, fn in cases.items():
            t_min, t_med = timings(fn, args.repeats)
            per = 1e9 / (3 * m)
            rows.append(
                {
                    "kernel": name,
                    "threads": numba.get_num_threads(),
                    "ns_per_marker_component_min": t_min * per,
                    "ns_per_marker_component_median": t_med * per,
                }
            )
    nslab, span = slabs.slab_layout(shape[0], True, kid)
    info = {
        "grid": CELLS,
        "spheres": N_SPHERES,
        "markers": m,
        "delta": args.kernel,
        "x_slabs": int(nslab),
        "slab_width_cells": span / nslab if nslab else math.nan,
        "repeats": args.repeats,
        "max_rel_diff_new_vs_old": check,
        "load_average": os.getloadavg(),
        "rows": rows,
    }
    if args.json:
        print(json.dumps(info, indent=2))
        return
    print(
        f"{m} markers ({N_SPHERES} spheres, D/dx = {D_CELLS}), grid {CELLS}, delta "
        f"{args.kernel}, {nslab} x-slabs; ns per marker per component, min / median of "
        f"{args.repeats}; new vs old max rel. diff: interpolate {check['interpolate']:.1e}, "
        f"spread {check['spread']:.1e}; load average {os.getloadavg()[0]:.2f}"
    )

    def family(r):
        return r["kernel"].split("_")[0]  # interpolate / spread

    base = {family(r): r for r in rows if "old" in r["kernel"] and r["threads"] == 1}
    for r in rows:
        old = base.get(family(r))
        ref = old["ns_per_marker_component_min"] if old else math.nan
        print(
            f"  {r['kernel']:<30s} threads {r['threads']}: "
            f"{r['ns_per_marker_component_min']:7.1f} / {r['ns_per_marker_component_median']:7.1f}"
            f"   (x{ref / r['ns_per_marker_component_min']:.2f} vs old, 1 thread)"
        )


if __name__ == "__main__":
    main()
