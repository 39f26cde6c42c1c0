"""Batch-means standard errors against series with a known standard error of the mean."""

from __future__ import annotations

import math

import numpy as np
import pytest

from saltation_cli.stats.uncertainty import batch_means, standard_error


def ar1(n, rho, rng):
    """x_t = rho x_{t-1} + e_t, unit innovation variance, started stationary."""
    e = rng.standard_normal(n)
    x = np.empty(n)
    x[0] = e[0] / math.sqrt(1.0 - rho * rho)
    for t in range(1, n):
        x[t] = rho * x[t - 1] + e[t]
    return x


def test_independent_samples_give_sigma_over_root_n():
    rng = np.random.default_rng(0)
    errors = [batch_means(rng.normal(3.0, 2.0, 10_000), 20)["stderr"] for _ in range(200)]
    # the standard error of the mean of 10 000 samples of sigma 2 is 0.02; the average of
    # 200 batch estimates (each with ~16 % scatter from 19 degrees of freedom) within 3 %
    assert np.mean(errors) == pytest.approx(0.02, rel=0.03)


def test_correlated_samples_get_the_larger_ar1_error():
    """AR(1) with rho = 0.9: var(mean) -> sigma_x^2 (1 + rho) / ((1 - rho) N); the naive
    sigma / sqrt(N) is sqrt(19) = 4.4 times too small."""
    rho, n = 0.9, 40_000
    rng = np.random.default_rng(1)
    sigma_x = 1.0 / math.sqrt(1.0 - rho * rho)
    exact = sigma_x * math.sqrt((1.0 + rho) / ((1.0 - rho) * n))
    runs = [ar1(n, rho, rng) for _ in range(40)]
    batch = np.mean([batch_means(x, 20)["stderr"] for x in runs])
    naive = np.mean([x.std() / math.sqrt(n) for x in runs])
    assert batch == pytest.approx(exact, rel=0.06)
    assert naive == pytest.approx(exact / math.sqrt(19.0), rel=0.06)


def test_mean_of_all_samples_and_edge_cases():
    out = batch_means(np.arange(25.0), 4)
    assert out["mean"] == 12.0 and out["batches"] == 4
    # batches of 6 (samples 0..23): batch means 2.5, 8.5, 14.5, 20.5 -> std 6 x sqrt(5/3)
    assert out["stderr"] == pytest.approx(np.std([2.5, 8.5, 14.5, 20.5], ddof=1) / 2.0)
    assert batch_means(np.full(100, 7.0))["stderr"] == 0.0
    assert math.isnan(batch_means(np.ones(5), 10)["stderr"])
    with pytest.raises(ValueError, match="at least 2 batches"):
        batch_means(np.ones(10), 1)


def test_standard_error_of_independent_values():
    assert standard_error([1.0, 3.0]) == pytest.approx(math.sqrt(2.0) / math.sqrt(2.0))
    assert standard_error([1.0, np.nan, 3.0, 5.0]) == pytest.approx(2.0 / math.sqrt(3.0))
    assert math.isnan(standard_error([4.0]))
