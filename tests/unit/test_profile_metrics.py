"""The scalar profile features of saltation_cli.stats.profile_metrics on analytic
profiles."""

import numpy as np
import pytest

from saltation_cli.stats.profile_metrics import (
    bulk_drift,
    plateau,
    profile_peak,
    stress_share,
    value_at,
)


def test_peak_of_a_parabola_is_exact_between_samples():
    # v = 2.1 - 40 (y - 0.137)^2 sampled every 0.01: the vertex lies between samples
    y = np.arange(0.0, 1.0, 0.01)
    v = 2.1 - 40.0 * (y - 0.137) ** 2
    peak, at = profile_peak(y, v, 0.0, 0.5)
    assert peak == pytest.approx(2.1, abs=1e-12)
    assert at == pytest.approx(0.137, abs=1e-12)


def test_peak_of_a_smooth_profile_converges_at_second_order():
    # u_rms-like bump y exp(-y / 0.1) peaks at y = 0.1 with value 0.1 / e
    errors = []
    for n in (50, 100, 200):
        y = np.linspace(0.0, 1.0, n + 1)
        peak, at = profile_peak(y, y * np.exp(-y / 0.1), 0.0, 0.5)
        errors.append(abs(at - 0.1))
        assert peak == pytest.approx(0.1 / np.e, rel=1e-3)
    assert errors[0] / errors[1] > 3.0 and errors[1] / errors[2] > 3.0


def test_peak_searches_only_its_range_and_takes_an_end_sample():
    y = np.linspace(0.0, 1.0, 11)
    v = y.copy()  # increasing: the maximum in [0, 0.5] is the end sample
    assert profile_peak(y, v, 0.0, 0.5) == (0.5, 0.5)
    assert np.isnan(profile_peak(y, v, 2.0, 3.0)[0])


def test_stress_share_is_the_ratio_at_the_plane():
    # linear stresses 1 - y and 0.9 (1 - y): 90% everywhere, read between samples
    y = np.linspace(0.0, 1.0, 21)
    assert stress_share(y, 0.9 * (1.0 - y), 1.0 - y, 0.333) == pytest.approx(0.9, rel=1e-12)
    assert value_at(y, 1.0 - y, 0.333) == pytest.approx(0.667, rel=1e-12)
    assert np.isnan(value_at(y, 1.0 - y, 1.5))


def test_plateau_weights_by_occupancy_and_stops_at_the_sparse_top():
    y = np.arange(0.05, 3.0, 0.1)
    values = np.full(y.shape, -2.2)
    occupancy = np.exp(-y)  # exponentially thinning with height
    values[y > 2.0] = 15.0  # a few noisy samples at the top
    occupancy[y > 2.0] = 1e-4
    occupancy[y < 0.5] = 0.0  # nothing below the crest bin
    values[y < 0.5] = np.nan
    values[(y > 0.5) & (y < 0.7)] = -1.0  # one bin of -1 at weight e^-0.55
    out = plateau(y, values, occupancy, y_low=0.3, min_share=0.01)
    w = occupancy[(y > 0.5) & (y < 2.0)]
    v = values[(y > 0.5) & (y < 2.0)]
    assert out["value"] == pytest.approx(np.sum(w * v) / np.sum(w), rel=1e-12)
    assert out["y_low"] == pytest.approx(0.55) and out["y_high"] == pytest.approx(1.95)
    assert out["bins"] == 15


def test_plateau_without_samples_is_nan():
    y = np.linspace(0.0, 1.0, 5)
    out = plateau(y, np.full(5, np.nan), np.zeros(5), 0.0)
    assert np.isnan(out["value"]) and out["bins"] == 0


def test_bulk_drift_is_the_least_squares_slope_over_the_window():
    t = np.linspace(0.0, 10.0, 201)
    u = 0.7 - 0.0375 * t + 0.001 * np.sin(40.0 * t)  # a decelerating flow, with noise
    u[t < 2.0] = 5.0  # outside the window: ignored
    out = bulk_drift(t, u, 2.0, 10.0, force=1.25)
    assert out["slope"] == pytest.approx(-0.0375, rel=2e-3)
    assert out["over_force"] == pytest.approx(-0.03, rel=2e-3)
    assert out["samples"] == 161
    assert np.isnan(bulk_drift(t, u, 20.0, 30.0, 1.0)["slope"])
