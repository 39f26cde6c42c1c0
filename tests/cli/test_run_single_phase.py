"""`saltate run` on a single-phase case: run directory, manifest, diagnostics; failures."""

from __future__ import annotations

import csv
import json

import pytest
from typer.testing import CliRunner

from saltation_cli.cli import app

runner = CliRunner()

LAMINAR = """\
[case]
name = "lam"

[domain]
lengths = [0.004, 0.002, 0.002]

[grid]
cells = [4, 16, 4]

[fluid]
density = 1000.0
kinematic_viscosity = 1.0e-4

[forcing]
body_force = [1.0, 0.0, 0.0]

[initial]
kind = "laminar"

[numerics]
scheme = "ab2"
cfl = 0.5

[[phases]]
kind = "simulate"
duration = 0.002

[output]
diagnostics = { every_steps = 5 }
"""


def test_run_writes_the_run_directory(make_case, tmp_path):
    out = tmp_path / "run"
    result = runner.invoke(
        app, ["run", str(make_case(text=LAMINAR)), "-o", str(out), "--threads", "1"]
    )
    assert result.exit_code == 0, result.output
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "finished" and manifest["case"] == "lam"
    (phase,) = manifest["phases"]
    assert phase["end_time"] == 0.002 and phase["steps"] > 0
    # numba's compilation in the phase (none when the kernels come from the cache)
    assert phase["compile_seconds"] >= 0.0 and phase["numba_compilations"] >= 0
    assert manifest["compile_seconds"] == phase["compile_seconds"]
    rows = list(csv.DictReader(open(out / "diagnostics.csv")))
    assert len(rows) == phase["steps"] // 5
    # started on the exact laminar profile: the wall stress is f h throughout (u_tau^2)
    assert abs(float(rows[-1]["wall_shear_low"]) - 1.0 * 0.002) < 2e-5
    assert float(rows[-1]["max_divergence"]) < 1e-12
    assert (out / "case.toml").read_text() == LAMINAR


def test_run_refuses_a_directory_that_holds_a_run(make_case, tmp_path):
    out = tmp_path / "run"
    args = ["run", str(make_case(text=LAMINAR)), "-o", str(out), "--threads", "1"]
    assert runner.invoke(app, args).exit_code == 0
    before = (out / "manifest.json").read_text()
    result = runner.invoke(app, args)
    assert result.exit_code == 2 and "already holds a run" in result.output
    assert (out / "manifest.json").read_text() == before  # nothing lost


def test_blow_up_stops_with_a_clear_message(make_case, tmp_path):
    text = LAMINAR.replace("cfl = 0.5", "dt = 0.05").replace("duration = 0.002", "duration = 1.0")
    out = tmp_path / "run"
    result = runner.invoke(
        app, ["run", str(make_case(text=text)), "-o", str(out), "--threads", "1"]
    )
    assert result.exit_code == 1
    assert "blow-up at step" in result.output
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "failed" and "blow-up" in manifest["failure"]


def test_the_tiny_particle_case_runs(tmp_path):
    from ..conftest import CASES

    result = runner.invoke(app, ["run", str(CASES / "tiny.toml"), "-o", str(tmp_path / "r")])
    assert result.exit_code == 0, result.output
    manifest = json.loads((tmp_path / "r" / "manifest.json").read_text())
    assert manifest["status"] == "finished" and manifest["phases"][0]["steps"] == 10


def test_verify_lists_its_cases():
    result = runner.invoke(app, ["verify", "--list", "--json"])
    assert result.exit_code == 0
    assert {"channel180", "laminar_open_channel"} <= set(json.loads(result.stdout))


def test_verify_unknown_case_is_bad_input():
    assert runner.invoke(app, ["verify", "nonesuch"]).exit_code == 2


def test_bench_fluid_json():
    result = runner.invoke(
        app, ["bench", "fluid", "--grid", "16x8x8", "--steps", "2", "--threads", "1", "--json"]
    )
    assert result.exit_code == 0, result.output
    obj = json.loads(result.stdout)
    assert obj["grid"] == [16, 8, 8] and obj["threads"] == 1
    assert obj["ns_per_cell_step"] > 0 and obj["bytes_per_cell"] > 0
    host = obj["machine"]
    assert host["threads"] == 1 and host["triad_gb_s"] > 0
    assert min(host["copy_ns"], host["indexed_ns"], host["random_ns"]) > 0
    assert obj["bytes_per_cell_step_floor"] == 356
    assert obj["floor_ns_per_cell_step"] == pytest.approx(356 / host["triad_gb_s"])


def test_bench_fluid_prints_the_host_line():
    result = runner.invoke(app, ["bench", "fluid", "--grid", "16x8x8", "--steps", "1"])
    assert result.exit_code == 0, result.output
    host = [line for line in result.stdout.splitlines() if line.startswith("host: ")]
    assert len(host) == 1
    assert "GB/s" in host[0] and "ns per element" in host[0]
    assert "ns/cell/step (356 B/cell) -> measured" in host[0]


def test_bench_bad_grid_is_bad_input():
    assert runner.invoke(app, ["bench", "fluid", "--grid", "12x3"]).exit_code == 2


def test_bench_case_is_for_ibm_and_must_exist(tmp_path):
    """``--case`` names the case of ``bench ibm``: elsewhere, or a missing file, exit 2
    naming the option (nothing measured)."""
    other = runner.invoke(app, ["bench", "fluid", "--case", str(tmp_path / "c.toml")])
    assert other.exit_code == 2 and "--case" in other.output
    pytest.importorskip("mpi4py")
    missing = runner.invoke(app, ["bench", "ibm", "--case", str(tmp_path / "none.toml")])
    assert missing.exit_code == 2 and "--case: no file" in missing.output


def test_verify_text_output_keeps_the_units_in_brackets(tmp_path, monkeypatch):
    """Quantities such as 'speed [m/s]' are printed as written (not taken for markup)."""
    from saltation_cli.verify import cases

    def check(case, out_dir, threads):
        return [cases.VerifyResult(case.name, "speed [m/s]", 1.0, 1.0, 0.0, 0.05, True)]

    fake = cases.VerifyCase("fake", "none.toml", "a fake case", check, 0.0)
    monkeypatch.setitem(cases.VERIFY_CASES, "fake", fake)
    result = runner.invoke(app, ["verify", "fake", "-o", str(tmp_path / "v")])
    assert result.exit_code == 0, result.output
    assert "fake: speed [m/s]: measured 1" in result.output
