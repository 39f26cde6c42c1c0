"""`saltate bed`: the paper's bed imported, reported, written as HDF5 + XDMF."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import pytest
from typer.testing import CliRunner

from saltation_cli.bed.sphere_file import read_sphere_file
from saltation_cli.cli import app

from ..conftest import CASES

runner = CliRunner()


def test_paper_bed_is_imported_reported_and_written(tmp_path):
    out = tmp_path / "bed.h5"
    result = runner.invoke(
        app, ["bed", str(CASES / "paper.toml"), "--out", str(out), "--json", "--threads", "1"]
    )
    assert result.exit_code == 0, result.output
    obj = json.loads(result.stdout)
    assert obj["count"] == 6355 and obj["fixed"] == 2137 and obj["mobile"] == 4218
    assert obj["crest_height"] == pytest.approx(0.003, abs=2e-6)  # k = 0.3 d
    assert 0.55 <= obj["bed_solid_fraction"] <= 0.64
    assert 4.0 < obj["coordination"] < 7.0
    phi = obj["profile"]["solid_fraction"]
    width = obj["profile"]["bin_upper"][0] - obj["profile"]["bin_lower"][0]
    assert width == pytest.approx(1e-4)  # D / 10
    # the profile integrates to the total sphere volume over the bed area
    volume = sum(phi) * width * 0.06 * 0.04
    assert volume == pytest.approx(6355 * 3.141592653589793 / 6 * 1e-9, rel=1e-6)
    back = read_sphere_file(out)
    assert len(back) == 6355 and int(back.fixed.sum()) == 2137
    tree = ET.parse(obj["xdmf"])
    items = [e.text for e in tree.iter("DataItem")]
    assert "bed.h5:/spheres/position" in items


def test_bed_needs_particles(make_case, tmp_path):
    text = (CASES / "verify" / "laminar_open_channel.toml").read_text()
    result = runner.invoke(app, ["bed", str(make_case(text=text)), "--out", str(tmp_path / "b.h5")])
    assert result.exit_code == 2 and "no spheres" in result.output
