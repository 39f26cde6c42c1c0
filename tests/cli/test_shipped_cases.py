"""Every shipped case validates, and the JSON carries every derived key users rely on."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from saltation_cli.cli import app

from ..conftest import CASES

runner = CliRunner()
SHIPPED = sorted(CASES.glob("*.toml")) + sorted((CASES / "verify").glob("*.toml"))
SHIPPED += sorted((CASES / "validation").glob("*.toml"))
REQUIRED = (
    "u_tau",
    "nu",
    "g",
    "re_d_plus",
    "re_h_plus",
    "shields",
    "dx_plus",
    "T",
    "cells",
    "markers",
    "particles",
    "memory_bytes",
    "dt",
    "steps_per_T",
    "total_steps",
    "cost_core_hours",
)


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_case_validates(path):
    result = runner.invoke(app, ["validate", str(path), "--json"])
    assert result.exit_code == 0, result.output
    obj = json.loads(result.stdout)
    assert obj["valid"] is True and obj["errors"] == []
    derived = obj["derived"]
    assert set(REQUIRED) <= set(derived)
    assert set(derived["particles"]) == {"total", "fixed", "mobile"}
    assert derived["total_steps"] > 0 and derived["memory_bytes"] > 0


def test_the_schema_describes_every_kind_of_case():
    kinds = {p.stem: p for p in SHIPPED}
    # a channel with a bed, a closed settling box, a fixed periodic array, a bouncing sphere,
    # laminar and turbulent channels without particles
    for name in (
        "paper",
        "ten_cate_e2",
        "zick_homsy_064",
        "bouncing_sphere",
        "laminar_open_channel",
        "laminar_closed_channel",
        "channel180",
    ):
        assert name in kinds


def test_text_table_shows_the_groups():
    result = runner.invoke(app, ["validate", str(CASES / "paper.toml")])
    assert result.exit_code == 0
    for label in ("Re_h+", "Re_D+", "Shields", "dx+", "960 x 160 x 640", "6355 / 2137 / 4218"):
        assert label in result.output
