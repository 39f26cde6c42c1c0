"""The host figures of ``saltate bench``: the kernels against numpy, the step's byte count."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest

from saltation_cli.bench import machine as m


def test_triad_writes_b_plus_s_c_exactly():
    rng = np.random.default_rng(1)
    b, c = rng.standard_normal(1003), rng.standard_normal(1003)
    a = np.zeros_like(b)
    m.triad(a, b, c, 3.0)
    np.testing.assert_array_equal(a, b + 3.0 * c)


def test_fill_constant_fills_every_element():
    a = np.zeros(517)
    m.fill_constant(a, 2.5)
    np.testing.assert_array_equal(a, np.full(517, 2.5))


@pytest.mark.parametrize("pattern", ["sequential", "permutation", "repeated"])
def test_gather_gives_x_at_idx(pattern):
    rng = np.random.default_rng(2)
    x = rng.standard_normal(777)
    idx = {
        "sequential": np.arange(777),
        "permutation": rng.permutation(777),
        "repeated": rng.integers(0, 777, 500),
    }[pattern].astype(np.int64)
    out = np.empty(idx.size)
    m.gather_into(out, x, idx)
    np.testing.assert_array_equal(out, x[idx])


def test_copy_gives_x():
    x = np.random.default_rng(3).standard_normal(333)
    out = np.empty_like(x)
    m.copy_into(out, x)
    np.testing.assert_array_equal(out, x)


def test_ab2_bytes_per_cell_is_the_documented_sum():
    # rhs 48 + AB2 update 96 + divergence 32 + pressure solve (16 + 16 + 20 + 16 + 16 + 16)
    # + gradient 56 + pressure update 24
    assert sum(p[3] for p in m.AB2_PASSES) == 356
    assert m.fluid_step_bytes_per_cell("ab2") == 48 + 96 + 32 + 100 + 56 + 24 == 356


def test_rk3_bytes_per_cell_is_three_stages_and_one_pressure_update():
    assert m.fluid_step_bytes_per_cell("rk3") == 3 * (356 - 24) + 24 == 1020


def test_unknown_scheme_is_refused():
    with pytest.raises(ValueError, match="unknown time scheme"):
        m.fluid_step_bytes_per_cell("euler")


def test_floor_is_bytes_over_bandwidth():
    # 356 B at 29 GB/s: 12.28 ns
    assert m.floor_ns_per_cell(356.0, 29.0) == pytest.approx(356.0 / 29.0, rel=1e-15)
    assert m.floor_ns_per_cell(290.0, 29.0) == pytest.approx(10.0, rel=1e-15)


def test_measure_machine_on_small_sizes_gives_positive_finite_figures():
    before = numba.get_num_threads()
    fig = m.measure_machine(1, triad_elements=4096, gather_elements=1024, repeats=2)
    assert numba.get_num_threads() == before  # restored
    assert fig.threads == 1
    assert fig.triad_bytes == 3 * 8 * 4096 and fig.gather_bytes == 8 * 1024
    for value in (fig.triad_gb_s, fig.copy_ns, fig.indexed_ns, fig.random_ns, fig.seconds):
        assert math.isfinite(value) and value > 0.0
    assert fig.cpu and fig.numba == numba.__version__ and fig.numpy == np.__version__
    assert set(fig.as_dict()) >= {"triad_gb_s", "copy_ns", "indexed_ns", "random_ns", "cpu"}


def test_host_line_states_the_floor_and_the_ratio():
    machine = {
        "cpu": "X",
        "triad_gb_s": 29.0,
        "threads": 2,
        "copy_ns": 0.5,
        "indexed_ns": 2.9,
        "random_ns": 3.1,
    }
    line = m.host_line(machine, m.floor_ns_per_cell(356.0, 29.0), 356.0, 2.0 * 356.0 / 29.0)
    assert line == (
        "host: X, triad 29.0 GB/s (2 thread(s)), copy 0.50 / indexed 2.90 / random 3.10 ns"
        " per element (1 core); floor 12.3 ns/cell/step (356 B/cell) -> measured 2.0x the"
        " floor"
    )
    assert "floor" not in m.host_line(machine)
