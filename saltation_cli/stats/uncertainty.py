"""Statistical uncertainty of time averages: batch means.

A time series of a turbulent quantity is correlated over many samples, so the naive
standard error sigma / sqrt(N) of its mean is too small. Batch means cut the averaging
window into B contiguous batches of equal length; when each batch is longer than the
correlation time the batch means are nearly independent and

.. math::
    \\bar x = \\frac1B \\sum_b \\bar x_b, \\qquad
    \\varepsilon = \\sqrt{\\frac{1}{B (B - 1)} \\sum_b (\\bar x_b - \\bar x)^2}

is the standard error of :math:`\\bar x` (Flyvbjerg & Petersen 1989; Law & Kelton,
*Simulation Modeling and Analysis*, Sec. 9.5.3). With too few or too short batches the
estimate is itself uncertain (relative error about 1/sqrt(2 (B - 1))): report B beside it.

References
----------
H. Flyvbjerg, H. G. Petersen, Error estimates on averages of correlated data, J. Chem.
Phys. 91 (1989) 461-466.
"""

from __future__ import annotations

import math

import numpy as np


def batch_means(samples, batches: int = 10) -> dict[str, float]:
    """Mean and batch-means standard error of an evenly sampled series.

    Parameters
    ----------
    samples : array_like, shape (N,)
        The series, in time order, at equal intervals.
    batches : int
        Number B >= 2 of contiguous batches; the last N mod B samples are left out of the
        batches (not of the mean).

    Returns
    -------
    dict
        ``mean`` (of all samples), ``stderr`` (the batch-means standard error; NaN with
        fewer than B samples) and ``batches`` (B).
    """
    x = np.asarray(samples, dtype=float).ravel()
    if batches < 2:
        raise ValueError(f"need at least 2 batches, got {batches}")
    mean = float(x.mean()) if x.size else math.nan
    size = x.size // batches
    if size == 0:
        return {"mean": mean, "stderr": math.nan, "batches": int(batches)}
    means = x[: size * batches].reshape(batches, size).mean(axis=1)
    stderr = float(means.std(ddof=1) / math.sqrt(batches))
    return {"mean": mean, "stderr": stderr, "batches": int(batches)}


def standard_error(values) -> float:
    """sigma / sqrt(n) (sample sigma, ddof = 1) of independent values, e.g. the saltations
    of Table II (each hop one event); NaN with fewer than two finite values."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return float(v.std(ddof=1) / math.sqrt(v.size)) if v.size > 1 else math.nan
