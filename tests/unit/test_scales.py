"""Derived scales against their closed forms."""

from __future__ import annotations

import math

import pytest

from saltation_cli import cost
from saltation_cli.config.resolve import load_case
from saltation_cli.config.scales import flow_scales
from saltation_cli.derived import derive, markers_per_sphere

from ..conftest import CASES


def test_markers_per_sphere_is_uhlmanns_count():
    # pi/3 (12 (R/dx)^2 + 1): 805 at D/dx = 16, 202 at D/dx = 8
    assert markers_per_sphere(1.0, 1 / 16) == round(math.pi / 3 * (12 * 64 + 1))
    assert markers_per_sphere(1.0, 1 / 16) == 805
    assert markers_per_sphere(1.0, 1 / 8) == 202


def test_open_channel_force_balance():
    case = load_case(CASES / "verify" / "laminar_open_channel.toml").case
    s = flow_scales(case)
    assert s.h == pytest.approx(0.002)
    assert s.u_tau == pytest.approx(math.sqrt(1.0 * 0.002))


def test_closed_channel_halves_the_depth():
    case = load_case(CASES / "verify" / "channel180.toml").case
    s = flow_scales(case)
    assert s.h == pytest.approx(0.001)
    assert s.u_tau == pytest.approx(0.18)
    assert s.u_tau * s.h / case.fluid.kinematic_viscosity == pytest.approx(180.0)


def test_laminar_bulk_velocity_gives_the_parabola_wall_stress():
    case = load_case(CASES / "verify" / "laminar_closed_channel.toml").case
    s = flow_scales(case)
    # Poiseuille: tau_w = 3 mu U_b / h, so u_tau = sqrt(3 nu U_b / h)
    assert s.u_tau == pytest.approx(math.sqrt(3 * 1.0e-4 * 0.01 / 0.001))


def test_turbulent_bulk_velocity_uses_deans_correlation():
    case = load_case(CASES / "verify" / "laminar_closed_channel.toml").case
    case.forcing.bulk_velocity = 2.8  # Re_b = 2 h U_b / nu = 56 000 at nu = 1e-4
    case.fluid.kinematic_viscosity = 1.0e-7
    s = flow_scales(case)
    re_b = 2 * 0.001 * 2.8 / 1.0e-7
    assert s.u_tau == pytest.approx(2.8 * math.sqrt(0.073 * re_b**-0.25 / 2))
    assert "Dean" in s.basis


def test_undriven_box_has_no_friction_velocity():
    rc = load_case(CASES / "verify" / "ten_cate_e2.toml")
    d = derive(rc)
    assert d["u_tau"] is None and d["T"] is None and d["re_h_plus"] is None
    assert d["particles"] == {"total": 1, "fixed": 0, "mobile": 1}
    # solid fraction of one 15 mm sphere in the 100 x 160 x 100 mm box
    assert d["solid_fraction"] == pytest.approx(math.pi / 6 * 0.015**3 / 1.6e-3)


def test_memory_model_counts_ghost_cells():
    cells = (10, 10, 10)
    assert cost.ghost_factor(cells) == pytest.approx(1.728)
    expected = 8 * cost.FLOAT64_ARRAYS_PER_CELL * 12**3
    assert cost.memory_bytes(cells) == expected
