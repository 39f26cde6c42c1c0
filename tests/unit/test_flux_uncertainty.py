"""phi(t) from particle histories over the two-phase window, with its batch-means error."""

from __future__ import annotations

import math

import numpy as np
import pytest

from saltation_cli.config.resolve import load_case
from saltation_cli.stats.report import flux_from_histories
from saltation_cli.stats.saltation import Trajectories
from saltation_cli.stats.uncertainty import batch_means
from tests.conftest import CASES


def test_phi_of_the_histories_is_the_paper_sum_over_the_window():
    rc = load_case(CASES / "demo.toml")
    case = rc.case
    n_p, n_t = 3, 200
    time = np.linspace(0.0, 1.99, n_t)
    velocity = np.zeros((n_p, n_t, 3))
    rng = np.random.default_rng(2)
    velocity[..., 0] = 0.05 + 0.01 * rng.standard_normal((n_p, n_t))
    traj = Trajectories(
        time=time,
        ids=np.arange(n_p),
        position=np.zeros((n_p, n_t, 3)),
        velocity=velocity,
        contact_force=np.zeros((n_p, n_t, 3)),
        submerged_weight=np.ones(n_p),
    )
    out = flux_from_histories(traj, rc, 1.0, 2.0)
    mat, lengths = case.particles.material, case.domain.lengths
    d, s = mat.diameter, mat.density / case.fluid.density
    g = float(np.linalg.norm(case.gravity.acceleration))
    keep = time >= 1.0
    scale = math.pi * d**3 / 6.0 / (lengths[0] * lengths[2]) / math.sqrt((s - 1.0) * g * d**3)
    phi = scale * velocity[:, keep, 0].sum(axis=0)
    assert out["samples"] == int(keep.sum()) == 100
    assert out["mean"] == pytest.approx(phi.mean(), rel=1e-12)
    assert out["stderr"] == pytest.approx(batch_means(phi, 10)["stderr"], rel=1e-12)
    assert out["batches"] == 10
    assert flux_from_histories(traj, rc, 1.95, 2.0) is None  # too few samples
