"""Checkpoints and restarts of the run pipeline: bit for bit, signals, damage, bad input.

One small case runs every phase kind (bed, LES spin-up, interpolation, DNS develop,
single-phase statistics, release with contacts, two-phase statistics); a run stopped in any
phase and continued from its checkpoint must end with arrays equal at atol = 0 and the same
appended files as the uninterrupted run.
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from saltation_cli.cli import app
from saltation_cli.compile_time import dispatcher_signatures
from saltation_cli.config.resolve import load_case
from saltation_cli.io.checkpoint import list_checkpoints, newest_valid, read_checkpoint
from saltation_cli.io.run_directory import RunDirectory, physics_hash
from saltation_cli.phases.model_state import PARTICLE_ARRAYS
from saltation_cli.phases.pipeline import Interrupted, Pipeline, StopRequest
from tests.vtk_xdmf import check_fields_series, read_series

runner = CliRunner()

CASE = """
[case]
name = "pipeline_restart"

[domain]
lengths = [0.008, 0.005, 0.004]
bed_level = 0.002

[grid]
cells_per_diameter = 8
les_coarsening = 2

[fluid]
density = 1000.0
kinematic_viscosity = 1.0e-6

[forcing]
body_force = [0.5333, 0.0, 0.0]

[gravity]
acceleration = [0.0, -14.92, 0.0]

[particles.material]
density = 2650.0
diameter = 0.001
contact_law = "potential"

[particles.source]
kind = "generator"
count = 80
crest_height = 0.0025

[particles.mobility]
rule = "fixed_below"
height = 0.001

[numerics]
scheme = "ab2"
cfl = 0.3

[[phases]]
kind = "bed"

[[phases]]
kind = "les_spinup"
duration_T = 0.03

[[phases]]
kind = "interpolate"

[[phases]]
kind = "dns_develop"
duration_T = 0.01

[[phases]]
kind = "statistics"
duration_T = 0.01

[[phases]]
kind = "release"
duration_T = 0.02

[[phases]]
kind = "statistics"
duration_T = 0.01

[output]
checkpoint = { every_steps = 15 }
fields = { every_steps = 60 }
particles = { every_steps = 20 }
statistics = { every_steps = 2 }

[run]
seed = 7
"""

APPENDED = ("diagnostics.csv", "particles.csv", "stats/profiles_phase4.csv",
            "stats/profiles_phase6.csv", "stats/particles_phase6.csv")  # fmt: skip


@pytest.fixture(scope="module")
def generator_case(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("case") / "pipeline_restart.toml"
    path.write_text(CASE, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def case_file(reference, tmp_path_factory) -> Path:
    """The same case on the bed the reference generated (read back from its
    ``particles/bed.h5``: the same spheres bit for bit, without generating them again)."""
    _, ref_path, _ = reference
    path = tmp_path_factory.mktemp("file_case") / "pipeline_restart.toml"
    source = f'kind = "file"\npath = "{ref_path / "particles" / "bed.h5"}"'
    text = CASE.replace('kind = "generator"\ncount = 80\ncrest_height = 0.0025', source)
    assert text != CASE
    path.write_text(text, encoding="utf-8")
    return path


def new_run(case_file: Path, target: Path) -> tuple:
    rc = load_case(case_file)
    run = RunDirectory.create(
        target,
        case_file.read_text(encoding="utf-8"),
        rc.case.case.name,
        2,
        case_physics=physics_hash(rc.case),
        case_dir=case_file.parent,
    )
    return rc, run


def final_arrays(model) -> dict[str, np.ndarray]:
    s = model.state
    rhs_old = model.solver.scheme.saved_state()[0]["rhs_old"]
    out = {"vel": s.vel, "p": s.p, "rhs_old": rhs_old, "time": np.array(s.clock.time)}
    out |= {name: getattr(model.particles, name) for name in PARTICLE_ARRAYS}
    return {k: np.array(v) for k, v in out.items()}


@pytest.fixture(scope="module")
def signatures_before():
    """The numba signatures of the package's kernels before the reference run."""
    return dispatcher_signatures()


@pytest.fixture(scope="module")
def reference(generator_case, tmp_path_factory, signatures_before):
    """The uninterrupted run (bed generated): final arrays, run directory, step labels."""
    rc, run = new_run(generator_case, tmp_path_factory.mktemp("ref") / "run")
    labels = []

    def progress(label, n, t, dt, cfl, t0, t1, extras=None):
        labels.append(label)

    model = Pipeline(rc, run, 2, progress).run()
    return final_arrays(model), run.path, labels


def stopped_run(case_file, target, stop_at):
    """A run stopped (as by SIGTERM) after its ``stop_at``-th step; returns the run."""
    rc, run = new_run(case_file, target)
    stop = StopRequest()
    count = [0]

    def progress(label, n, t, dt, cfl, t0, t1, extras=None):
        count[0] += 1
        if count[0] == stop_at:
            stop(signal.SIGTERM)

    with pytest.raises(Interrupted) as info:
        Pipeline(rc, run, 2, progress, stop).run()
    assert info.value.signum == signal.SIGTERM
    return run


def continued(run_path: Path):
    rc = load_case(run_path / "case.toml")
    run = RunDirectory.open(run_path)
    _, groups, meta, skipped = newest_valid(run_path / "checkpoints")
    model = Pipeline(rc, run, 2).run((groups, meta))
    return final_arrays(model), meta, skipped


def assert_same_run(ref_arrays, ref_path, arrays, path):
    for name, value in ref_arrays.items():
        np.testing.assert_array_equal(arrays[name], value, err_msg=name, strict=True)
    for name in APPENDED:  # the profile tables hold every digit (repr of the floats)
        assert (path / name).read_bytes() == (ref_path / name).read_bytes(), name
    fluxes = [
        [(p.get("phi_profile"), p.get("phi_particles")) for p in json.loads(
            (run / "manifest.json").read_text())["phases"]]
        for run in (ref_path, path)
    ]  # fmt: skip
    assert fluxes[0] == fluxes[1]


@pytest.mark.parametrize(
    "phase_label", ["1:les_spinup", "3:dns_develop", "4:statistics", "5:release", "6:statistics"]
)
def test_a_run_stopped_in_any_phase_continues_bit_for_bit(
    case_file, reference, tmp_path, phase_label
):
    ref_arrays, ref_path, labels = reference
    steps = [k for k, label in enumerate(labels, start=1) if label == phase_label]
    stop_at = steps[len(steps) // 2 + 1]  # inside the phase, off the checkpoint schedule
    run = stopped_run(case_file, tmp_path / "run", stop_at)
    groups, meta = read_checkpoint(list_checkpoints(run.path / "checkpoints")[0])
    assert meta["phase_done"] is False
    assert f"{meta['phase']}:" + labels[stop_at - 1].split(":")[1] == phase_label
    if phase_label == "1:les_spinup":  # the eddy viscosity the next dt limit reads
        assert np.abs(groups["flow"]["nu_t"]).max() > 0.0
    if phase_label == "5:release":  # the release stops with spheres in contact
        partners = groups["particles"]["contact_partner"]
        mobile = ~groups["particles"]["fixed"]
        assert (partners[mobile] >= 0).sum() > 0
    arrays, _, _ = continued(run.path)
    assert_same_run(ref_arrays, ref_path, arrays, run.path)
    # the continued phase's entry covers both segments: its first start, the wall seconds
    # of the stopped segment (kept in the checkpoint) plus those of the continuation
    entry = next(
        p for p in json.loads((run.path / "manifest.json").read_text())["phases"]
        if p["index"] == meta["phase"]
    )  # fmt: skip
    before = meta["within"]
    assert before["wall_seconds"] > 0.0
    assert entry["start"] == before["start"]
    assert entry["wall_seconds"] > before["wall_seconds"]


def test_a_run_continued_from_a_phase_end_checkpoint(case_file, reference, tmp_path):
    """The first step after the interpolation: the newest checkpoint is the phase end."""
    ref_arrays, ref_path, labels = reference
    stop_at = labels.index("3:dns_develop") + 1
    run = stopped_run(case_file, tmp_path / "run", stop_at)
    ckpts = list_checkpoints(run.path / "checkpoints")
    ckpts[0].unlink()  # the interruption's own: continue from the interpolation's end
    _, meta = read_checkpoint(ckpts[1])
    assert meta["phase"] == 2 and meta["phase_done"] is True
    arrays, meta, _ = continued(run.path)
    assert_same_run(ref_arrays, ref_path, arrays, run.path)


def test_a_corrupt_newest_checkpoint_is_reported_and_the_previous_one_used(
    case_file, reference, tmp_path
):
    ref_arrays, ref_path, labels = reference
    run = stopped_run(case_file, tmp_path / "run", labels.index("5:release") + 30)
    newest = list_checkpoints(run.path / "checkpoints")[0]
    data = newest.read_bytes()
    newest.write_bytes(data[: len(data) // 2])  # truncated, as by a crash during a copy
    result = runner.invoke(app, ["restart", str(run.path), "--threads", "2"])
    assert result.exit_code == 0, result.output
    assert f"skipping checkpoint {newest.name}" in result.output
    assert "truncated" in result.output
    model_path = list_checkpoints(run.path / "checkpoints")[0]
    groups, meta = read_checkpoint(model_path)
    assert meta["phase"] == 6 and meta["phase_done"] is True
    np.testing.assert_array_equal(groups["flow"]["vel"], ref_arrays["vel"], strict=True)
    np.testing.assert_array_equal(groups["particles"]["position"], ref_arrays["position"])
    for name in APPENDED:
        assert (run.path / name).read_bytes() == (ref_path / name).read_bytes(), name


def test_sigterm_at_a_random_step_then_restart_matches_the_uninterrupted_run(
    case_file, reference, tmp_path
):
    """`saltate run` killed by SIGTERM (exit 143, a checkpoint written), then `saltate
    restart`: the final checkpoint equals the uninterrupted run's arrays."""
    ref_arrays, ref_path, _ = reference
    target = tmp_path / "run"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    cmd = [sys.executable, "-m", "saltation_cli", "run", str(case_file), "-o", str(target)]
    proc = subprocess.Popen([*cmd, "--threads", "2"], env=env, stderr=subprocess.PIPE)
    rng = np.random.default_rng()
    deadline = time.monotonic() + 120.0
    # wait for the time stepping (the bed and the LES have started), then a random delay
    while not (target / "diagnostics.csv").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(float(rng.uniform(0.0, 2.0)))
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    if proc.returncode == 0:
        pytest.skip("the run finished before the signal arrived")
    assert proc.returncode == 128 + signal.SIGTERM, err.decode()
    assert b"interrupted" in err
    manifest = json.loads((target / "manifest.json").read_text())
    assert manifest["status"] == "interrupted"
    assert not (target / ".lock").exists()
    out = subprocess.run(
        [sys.executable, "-m", "saltation_cli", "restart", str(target), "--threads", "2"],
        env=env,
        capture_output=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr.decode()
    groups, meta = read_checkpoint(list_checkpoints(target / "checkpoints")[0])
    assert meta["phase"] == 6 and meta["phase_done"]
    np.testing.assert_array_equal(groups["flow"]["vel"], ref_arrays["vel"], strict=True)
    for name in PARTICLE_ARRAYS:
        np.testing.assert_array_equal(groups["particles"][name], ref_arrays[name], err_msg=name)
    for name in APPENDED:
        assert (target / name).read_bytes() == (ref_path / name).read_bytes(), name


def test_the_run_directory_holds_fields_and_particles_paraview_reads(reference):
    _, ref_path, _ = reference
    collection = ET.parse(ref_path / "fields" / "fields.xmf").getroot()
    grids = collection.findall(".//Grid[@GridType='Uniform']")
    assert grids
    for grid in grids:
        for item in grid.iter("DataItem"):
            if item.get("Format") != "HDF":
                continue
            name, dataset = item.text.strip().split(":", 1)
            with h5py.File(ref_path / "fields" / name, "r") as f:
                assert f[dataset].shape == tuple(int(v) for v in item.get("Dimensions").split())
    assert (ref_path / "particles" / "bed.xdmf").exists()
    assert list((ref_path / "particles").glob("particles_*.xdmf"))


def test_vtk_reads_every_step_of_the_runs_field_series(reference):
    """Through VTK's XDMF reader (ParaView's default): one series per grid (the LES
    spin-up and the DNS), every step with its own grid's cells, bounds and values, and
    ``fields.xmf`` the DNS series; a particle snapshot with one point per sphere."""
    _, ref_path, _ = reference
    fields = ref_path / "fields"
    series = sorted(fields.glob("fields_*x*x*.xmf"))
    assert len(series) == 2, [p.name for p in series]  # the LES and the DNS grid
    steps = {p.name: check_fields_series(p) for p in series}
    assert all(n >= 1 for n in steps.values()), steps
    dns = max(series, key=lambda p: np.prod([int(v) for v in p.stem.split("_")[1].split("x")]))
    assert check_fields_series(fields / "fields.xmf") == steps[dns.name]
    assert (fields / "fields.xmf").read_text() == dns.read_text()
    snapshot = sorted((ref_path / "particles").glob("particles_*.xdmf"))[-1]
    (step,) = read_series(snapshot)
    with h5py.File(snapshot.with_suffix(".h5"), "r") as f:
        position, diameter = f["spheres/position"][()], f["spheres/diameter"][()]
    assert step["points"] == len(position) > 0
    np.testing.assert_array_equal(step["coordinates"], position)
    np.testing.assert_array_equal(step["point_arrays"]["diameter"], diameter)


def test_every_kernel_compiles_one_signature_and_the_manifest_has_the_compile_time(
    reference, signatures_before
):
    """Consistent argument types (int64 scalars, C-contiguous float64 arrays) at the call
    sites: no kernel gets a second signature from the run of every phase kind (nor from
    the restarts run before this test), which would be a second compilation."""
    _, ref_path, _ = reference
    after = dispatcher_signatures()
    assert after["saltation_cli.kernels.dem.loads.contact_loads"]  # the run's kernels are seen
    added = {name: sigs - signatures_before.get(name, set()) for name, sigs in after.items()}
    assert {name: sigs for name, sigs in added.items() if len(sigs) > 1} == {}
    manifest = json.loads((ref_path / "manifest.json").read_text())
    phases = manifest["phases"]
    assert all(p["compile_seconds"] >= 0.0 and p["numba_compilations"] >= 0 for p in phases)
    assert manifest["compile_seconds"] == pytest.approx(sum(p["compile_seconds"] for p in phases))


# -- bad input on restart ------------------------------------------------------------------
def tree_digest(path: Path) -> str:
    h = hashlib.sha256()
    for f in sorted(path.rglob("*")):
        if f.is_file():
            h.update(str(f.relative_to(path)).encode())
            h.update(f.read_bytes())
    return h.hexdigest()


def test_restart_of_a_missing_directory_is_bad_input(tmp_path):
    result = runner.invoke(app, ["restart", str(tmp_path / "nowhere")])
    assert result.exit_code == 2
    assert "no such run directory" in result.output


def test_restart_of_a_directory_that_is_not_a_run_is_bad_input(tmp_path):
    (tmp_path / "notes.txt").write_text("hello")
    result = runner.invoke(app, ["restart", str(tmp_path)])
    assert result.exit_code == 2
    assert "not a run directory" in result.output


@pytest.fixture
def interrupted_run(case_file, reference, tmp_path):
    _, _, labels = reference
    return stopped_run(case_file, tmp_path / "run", labels.index("3:dns_develop") + 5)


def test_restart_refuses_a_changed_physics_and_touches_nothing(interrupted_run):
    path = interrupted_run.path
    case = path / "case.toml"
    case.write_text(case.read_text().replace("1.0e-6", "2.0e-6"))
    before = tree_digest(path)
    result = runner.invoke(app, ["restart", str(path)])
    assert result.exit_code == 2
    assert "alters the physics" in result.output and "--allow-changes" in result.output
    assert tree_digest(path) == before


def test_restart_allows_an_output_only_change(interrupted_run):
    path = interrupted_run.path
    case = path / "case.toml"
    case.write_text(case.read_text().replace("every_steps = 60", "every_steps = 70"))
    result = runner.invoke(app, ["restart", str(path), "--threads", "2"])
    assert result.exit_code == 0, result.output
    assert json.loads((path / "manifest.json").read_text())["status"] == "finished"


def test_restart_refuses_a_run_that_is_in_use(interrupted_run):
    path = interrupted_run.path
    (path / ".lock").write_text(f"{os.getpid()} {os.uname().nodename}\n")  # a live process
    before = tree_digest(path)
    result = runner.invoke(app, ["restart", str(path)])
    assert result.exit_code == 2
    assert "in use" in result.output
    assert tree_digest(path) == before


def test_a_second_run_into_a_used_directory_is_refused(case_file, interrupted_run):
    result = runner.invoke(app, ["run", str(case_file), "-o", str(interrupted_run.path)])
    assert result.exit_code == 2
    assert "already holds a run" in result.output


def test_a_blow_up_names_step_time_and_field_and_keeps_the_last_checkpoint(tmp_path):
    case = tmp_path / "blows_up.toml"
    case.write_text(CASE.replace("cfl = 0.3", "dt = 1.0e-3"), encoding="utf-8")  # CFL ~ 3
    target = tmp_path / "run"
    result = runner.invoke(app, ["run", str(case), "-o", str(target), "--threads", "2"])
    assert result.exit_code == 1
    assert "blow-up at step 1, t = 0.001 s" in result.output
    assert "velocity field" in result.output
    manifest = json.loads((target / "manifest.json").read_text())
    assert manifest["status"] == "failed" and "blow-up" in manifest["failure"]
    (kept,) = list_checkpoints(target / "checkpoints")  # the bed's, readable
    _, meta = read_checkpoint(kept)
    assert meta["phase"] == 0 and meta["phase_done"]
    assert manifest["last_checkpoint"] == f"checkpoints/{kept.name}"
    assert not (target / ".lock").exists()


def test_restart_from_a_chosen_older_checkpoint(case_file, reference, tmp_path):
    ref_arrays, ref_path, labels = reference
    run = stopped_run(case_file, tmp_path / "run", labels.index("5:release") + 20)
    older = list_checkpoints(run.path / "checkpoints")[-1]
    result = runner.invoke(app, ["restart", str(run.path), "--from", older.name, "--threads", "2"])
    assert result.exit_code == 0, result.output
    assert f"from {older.name}" in result.output
    # the abandoned branch's newer checkpoints are set aside, not taken for newer
    assert len(list((run.path / "checkpoints" / "superseded").glob("ckpt_*.h5"))) >= 1
    groups, _ = read_checkpoint(list_checkpoints(run.path / "checkpoints")[0])
    np.testing.assert_array_equal(groups["flow"]["vel"], ref_arrays["vel"], strict=True)
    for name in APPENDED:
        assert (run.path / name).read_bytes() == (ref_path / name).read_bytes(), name


def test_stats_of_a_run_writes_tables_profiles_and_figures(reference, tmp_path):
    import shutil

    _, ref_path, _ = reference
    run = tmp_path / "run"
    shutil.copytree(ref_path, run)
    result = runner.invoke(app, ["stats", str(run), "--plots", "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    for key in ("yb", "ks", "u_tau"):
        assert np.isfinite(summary["loglaw"][key])
    assert summary["flux"]["phi_profile"] == pytest.approx(summary["flux"]["phi_particles"])
    assert "bedload_layer_height" in summary and "count" in summary["saltation"]
    assert len(summary["table_ii"]) == 7  # every Table II row, also in the JSON
    assert np.isfinite(summary["u_rms_peak"]["two_phase"]["value"])
    assert "omega_z_plateau" in summary
    out = run / "stats"
    for name in ("summary.json", "table_ii.csv", "statistics.h5"):
        assert (out / name).exists()
    figures = sorted(p.name for p in (out / "figures").glob("*.png"))
    for fig in ("fig03", "fig04", "fig07", "fig08", "fig09", "fig10", "fig11", "fig12"):
        assert any(f.startswith(fig) for f in figures), fig


def test_diagnostics_on_every_step_change_nothing(case_file, reference, tmp_path):
    """An output-only change (diagnostics every step instead of every 10) leaves the
    physics bit for bit: the steps read no ghost that an output fills."""
    ref_arrays, _, _ = reference
    case = tmp_path / "every_step.toml"
    text = case_file.read_text().replace(
        "[output]\n", "[output]\ndiagnostics = { every_steps = 1 }\n"
    )
    case.write_text(text, encoding="utf-8")
    rc, run = new_run(case, tmp_path / "run")
    arrays = final_arrays(Pipeline(rc, run, 2).run())
    for name, value in ref_arrays.items():
        np.testing.assert_array_equal(arrays[name], value, err_msg=name, strict=True)
