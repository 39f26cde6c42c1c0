"""Is the box long and wide enough? Two-point correlations of u' in a field snapshot.

Usage::

    python benchmarks/validation/box_correlation.py RUN_DIR/fields/fields_STEP.h5 [y/d ...]

For wall-parallel planes at the given heights (y / Ly; default 0.35, 0.5, 0.7) prints the
streamwise and spanwise autocorrelation of the streamwise velocity fluctuation,

    R_uu(r) = <u'(x) u'(x + r)> / <u'^2>,

averaged over the plane (periodic, by FFT), at half the box length and width. In a box
that holds the flow's large structures R_uu decays to about zero within half the box; a
correlation far from zero there means the box constrains them (Ji et al.'s box is 3 times
longer and 4 times wider than the campaign's).
"""

from __future__ import annotations

import sys

import h5py
import numpy as np


def correlations(u: np.ndarray, j: int) -> tuple[np.ndarray, np.ndarray]:
    """(R_x, R_z) of the plane ``j`` of ``u`` stored (z, y, x), as in the fields files."""
    up = u[:, j, :] - u[:, j, :].mean()
    fx = np.fft.rfft(up, axis=1)
    rx = np.fft.irfft(fx * np.conj(fx), n=up.shape[1], axis=1).mean(axis=0)
    fz = np.fft.rfft(up, axis=0)
    rz = np.fft.irfft(fz * np.conj(fz), n=up.shape[0], axis=0).mean(axis=1)
    return rx / rx[0], rz / rz[0]


def main(argv: list[str]) -> int:
    with h5py.File(argv[1], "r") as f:
        u = f["fields/u"][..., 0]
        time = float(f.attrs["time"])
    heights = [float(a) for a in argv[2:]] or [0.35, 0.5, 0.7]
    ny = u.shape[1]
    print(f"{argv[1]}: t = {time:.6g} s")
    print("| y / Ly | R_uu(Lx/2) | R_uu(Lz/2) |")
    print("|---|---|---|")
    for yd in heights:
        rx, rz = correlations(u, min(int(yd * ny), ny - 1))
        print(f"| {yd:g} | {rx[len(rx) // 2]:+.2f} | {rz[len(rz) // 2]:+.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
