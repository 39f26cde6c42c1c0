"""Scalar features of the averaged profiles that Ji et al. (2014), Sec. III C-D, quote.

- the near-bed peak of a fluid rms profile (the paper: u_rms / u_tau about 2.1 single
  phase and 2.0 two phase) and its height;
- the share of the single-phase total shear stress that the two-phase fluid carries at a
  plane (the paper: 90% at the crest plane P1, 95.6% at Y / h = 0.11, where the
  two-phase fluid's total stress peaks);
- the plateau of the particles' mean spanwise angular velocity omega_z D / u_tau (the
  paper: about -2.2 below Y / h = 0.23);
- how stationary an averaging window was: the drift of the bulk velocity over it, as a
  share of the driving force.

All functions take plain arrays (the columns of the profile CSVs) and return floats.
"""

from __future__ import annotations

import numpy as np


def value_at(y, values, y0: float) -> float:
    """values(y0) by linear interpolation over increasing y (NaN outside the range)."""
    y = np.asarray(y, dtype=float)
    values = np.asarray(values, dtype=float)
    if not (y[0] <= y0 <= y[-1]):
        return float("nan")
    return float(np.interp(y0, y, values))


def profile_peak(y, values, y_low: float, y_high: float) -> tuple[float, float]:
    """The maximum of a profile between two heights and the height where it is reached.

    The maximum is refined by the parabola through the largest sample and its two
    neighbours (exact for a locally quadratic profile; the sample itself at an end of
    the range).

    Parameters
    ----------
    y, values : array_like, shape (n,)
        Heights (increasing, evenly spaced near the peak) and the profile.
    y_low, y_high : float
        The search range [y_low, y_high].

    Returns
    -------
    (peak, y_peak) : tuple of float
        NaN, NaN when no sample lies in the range.
    """
    y = np.asarray(y, dtype=float)
    v = np.asarray(values, dtype=float)
    inside = np.flatnonzero((y >= y_low) & (y <= y_high) & np.isfinite(v))
    if inside.size == 0:
        return float("nan"), float("nan")
    i = int(inside[np.argmax(v[inside])])
    if i in (inside[0], inside[-1]) or not (np.isfinite(v[i - 1]) and np.isfinite(v[i + 1])):
        return float(v[i]), float(y[i])
    # vertex of the parabola through (y[i-1], v[i-1]), (y[i], v[i]), (y[i+1], v[i+1])
    h = 0.5 * (y[i + 1] - y[i - 1])
    curvature = v[i + 1] - 2.0 * v[i] + v[i - 1]
    if curvature >= 0.0:
        return float(v[i]), float(y[i])
    shift = 0.5 * (v[i - 1] - v[i + 1]) / curvature  # in units of h, |shift| <= 1/2
    peak = v[i] - 0.25 * (v[i - 1] - v[i + 1]) * shift
    return float(peak), float(y[i] + shift * h)


def stress_share(y, two_phase_stress, single_phase_stress, y0: float) -> float:
    """tau_2(y0) / tau_1(y0): the share of the single-phase total shear stress that the
    two-phase fluid carries at the plane y = y0 (the rest is carried by the particles;
    Ji et al. 2014, Sec. III C, with their Fig. 8)."""
    return value_at(y, two_phase_stress, y0) / value_at(y, single_phase_stress, y0)


def plateau(y, values, occupancy, y_low: float, min_share: float = 0.01) -> dict:
    """The occupancy-weighted mean of a binned particle profile over its sampled bins.

    Bins are used from ``y_low`` upward while they hold at least ``min_share`` of the
    most occupied such bin's particle count; higher bins, visited by few particles, are
    the noisy top of the bed-load layer that the paper leaves out ("before it plummets
    ... owing to the insufficient sampling").

    Parameters
    ----------
    y, values, occupancy : array_like, shape (n,)
        Bin centres (increasing), the binned mean (NaN in empty bins) and the mean number
        of particles in each bin per sample.
    y_low : float
        Lowest bin centre used (e.g. the crest plane P1).
    min_share : float
        The occupancy cut, relative to the most occupied bin above ``y_low``.

    Returns
    -------
    dict
        ``value`` (the weighted mean), ``y_low`` and ``y_high`` (the first and last bin
        centres used), ``bins``; ``value`` NaN when no bin qualifies.
    """
    y = np.asarray(y, dtype=float)
    v = np.asarray(values, dtype=float)
    n = np.asarray(occupancy, dtype=float)
    above = (y >= y_low) & np.isfinite(v) & (n > 0)
    if not above.any():
        return {"value": float("nan"), "y_low": float("nan"), "y_high": float("nan"), "bins": 0}
    cut = min_share * n[above].max()
    idx = np.flatnonzero(above)
    rich = idx[n[idx] >= cut]
    # contiguous from the lowest qualifying bin: stop at the first bin below the cut
    gaps = np.flatnonzero(np.diff(rich) != 1)
    used = rich[: gaps[0] + 1] if gaps.size else rich
    value = float(np.sum(v[used] * n[used]) / np.sum(n[used]))
    return {
        "value": value,
        "y_low": float(y[used[0]]),
        "y_high": float(y[used[-1]]),
        "bins": int(used.size),
    }


def bulk_drift(time, bulk, start: float, end: float, force: float) -> dict:
    """The least-squares slope dU_b/dt of the bulk velocity over [start, end] and its ratio
    to the streamwise body force ``force`` [m/s^2].

    In a statistically steady channel the total shear stress above the roughness is
    ``f (Ly - y)``; a flow still accelerating (decelerating) at dU_b/dt carries less (more)
    stress, by about ``-(dU_b/dt) (Ly - y)`` for a uniform acceleration: the ratio is the
    relative error of the stress profile the window averages.

    Returns
    -------
    dict
        ``slope`` [m/s^2], ``over_force`` (slope / force; NaN without a force) and
        ``samples``; NaN slope with fewer than 3 samples in the window.
    """
    t = np.asarray(time, dtype=float)
    u = np.asarray(bulk, dtype=float)
    keep = (t >= start) & (t <= end) & np.isfinite(u)
    if keep.sum() < 3:
        return {"slope": float("nan"), "over_force": float("nan"), "samples": int(keep.sum())}
    slope = float(np.polyfit(t[keep], u[keep], 1)[0])
    ratio = slope / force if force else float("nan")
    return {"slope": slope, "over_force": ratio, "samples": int(keep.sum())}
