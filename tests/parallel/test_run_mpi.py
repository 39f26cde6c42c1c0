"""`saltate run` and `saltate restart` under mpiexec: a turbulent open channel through the
single-phase pipeline (LES spin-up, interpolation onto the DNS grid, DNS, statistics) on
4 ranks equals the one-process run within 1e-12 in every field, table and checkpoint; a
4-rank run stopped by SIGTERM continues on 2 ranks and on 1 within 1e-12 and on 4 to the
last bit; a damaged shard makes the restart fall back to the checkpoint before (exit 0),
none left exits 2; rank 0 alone writes the run directory; bad input exits 2 writing
nothing."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import time

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

pytest.importorskip("mpi4py")

from saltation_cli.cli import app
from saltation_cli.io.fields import read_fields
from tests.parallel.mpirun import MPIEXEC, mpiexec
from tests.parallel.run_compare import differences, worst
from tests.vtk_xdmf import check_fields_series

pytestmark = pytest.mark.skipif(MPIEXEC is None, reason="no mpiexec")

runner = CliRunner()

CASE = """
[case]
name = "mpi_channel"

[domain]
lengths = [0.016, 0.008, 0.008]

[grid]
cells = [16, 16, 12]
les_coarsening = 2

[fluid]
density = 1000.0
kinematic_viscosity = 1.0e-6

[forcing]
bulk_velocity = 0.1

[initial]
kind = "channel"
perturbation = 0.2

[numerics]
scheme = "ab2"
cfl = 0.3

[[phases]]
kind = "les_spinup"
duration = 0.06

[[phases]]
kind = "interpolate"

[[phases]]
kind = "dns_develop"
duration = 0.16

[[phases]]
kind = "statistics"
duration = 0.02

[output]
checkpoint = { every_steps = 10 }
fields = { every_steps = 10 }
statistics = { every_steps = 2 }
diagnostics = { every_steps = 1 }

[run]
seed = 3
"""

SALTATE = ("-m", "saltation_cli")


def _saltate(ranks: int, *args) -> subprocess.CompletedProcess:
    import sys

    return mpiexec(ranks, sys.executable, *SALTATE, *map(str, args))


@pytest.fixture(scope="module")
def case_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("case") / "mpi_channel.toml"
    path.write_text(CASE, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def one_rank(case_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("one") / "run"
    result = runner.invoke(app, ["run", str(case_file), "-o", str(out), "--threads", "1"])
    assert result.exit_code == 0, result.output
    return out


@pytest.fixture(scope="module")
def four_ranks(case_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("four") / "run"
    done = _saltate(4, "run", case_file, "-o", out)
    assert done.returncode == 0, done.stderr
    return out, done


@pytest.fixture(scope="module")
def stopped(case_file, tmp_path_factory):
    """A 4-rank run stopped by SIGTERM to mpiexec in its DNS phase."""
    import sys

    env = dict(os.environ, NUMBA_NUM_THREADS="1", OMP_NUM_THREADS="1", PYTHONUNBUFFERED="1")
    for _ in range(3):  # a run that finished before the signal landed is run again
        out = tmp_path_factory.mktemp("stopped") / "run"
        cmd = [MPIEXEC, "-n", "4", sys.executable, *SALTATE, "run", str(case_file), "-o", str(out)]
        proc = subprocess.Popen(cmd, env=env, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 120.0
        rows = out / "diagnostics.csv"
        while time.monotonic() < deadline and proc.poll() is None:
            # a few steps into the DNS (the LES takes 22): over a second of it left
            if rows.exists() and len(rows.read_text().splitlines()) > 26:
                break
            time.sleep(0.02)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=120)
        if proc.returncode != 0:
            break
    assert proc.returncode == 128 + signal.SIGTERM, err
    return out, err


def _close(a, b, tol: float = 1e-12) -> None:
    key, value = worst(differences(a, b))
    assert value <= tol, f"{key}: relative difference {value:.3g}"


def test_four_ranks_equal_one_rank_within_1e_12(one_rank, four_ranks):
    run, done = four_ranks
    _close(one_rank, run)
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["status"] == "finished" and manifest["ranks"] == 4
    les, _, dns, _ = manifest["phases"]
    assert les["decomposition"] == [2, 2] and dns["decomposition"] == [2, 2]
    assert len(dns["rank_wall_seconds"]) == 4 and min(dns["rank_wall_seconds"]) > 0
    assert "on 4 ranks" in done.stderr and done.stderr.count("finished") == 1  # rank 0 prints
    assert not (run / ".lock").exists()


def test_the_snapshots_of_four_ranks_are_one_global_field(one_rank, four_ranks):
    """Per-rank pieces, one file of virtual datasets that reads as the global field (h5py
    and VTK's XDMF reader, ParaView's), the one-process snapshot's values."""
    run, _ = four_ranks
    pieces = sorted((run / "fields").glob("fields_000000010.rank_*.h5"))
    assert len(pieces) == 4
    got = read_fields(run / "fields" / "fields_000000010.h5")
    want = read_fields(one_rank / "fields" / "fields_000000010.h5")
    assert got["cells"] == want["cells"] == (8, 8, 6)  # the LES grid's
    for name in ("u", "p"):
        np.testing.assert_allclose(got["fields"][name], want["fields"][name], rtol=0, atol=1e-13)
    with h5py.File(run / "fields" / "fields_000000010.h5") as f:
        assert f["fields/u"].is_virtual
    assert check_fields_series(run / "fields" / "fields.xmf") >= 5  # the DNS grid
    assert check_fields_series(run / "fields" / "fields_8x8x6.xmf") >= 2  # the LES one


def test_sigterm_on_four_ranks_then_restart_on_two_and_on_one(one_rank, stopped, tmp_path):
    run, err = stopped
    assert "interrupted" in err
    assert json.loads((run / "manifest.json").read_text())["status"] == "interrupted"
    assert not (run / ".lock").exists()
    on_two, on_one = tmp_path / "two", tmp_path / "one"
    shutil.copytree(run, on_two)
    shutil.copytree(run, on_one)
    done = _saltate(2, "restart", on_two)
    assert done.returncode == 0, done.stderr
    assert "on 2 ranks" in done.stderr
    _close(one_rank, on_two)
    result = runner.invoke(app, ["restart", str(on_one), "--threads", "1"])
    assert result.exit_code == 0, result.output
    _close(one_rank, on_one)


def test_restart_on_the_same_rank_count_is_bit_for_bit(four_ranks, stopped, tmp_path):
    run, _ = stopped
    again = tmp_path / "again"
    shutil.copytree(run, again)
    done = _saltate(4, "restart", again)
    assert done.returncode == 0, done.stderr
    _close(four_ranks[0], again, tol=0.0)


def test_a_damaged_shard_falls_back_to_the_checkpoint_before(one_rank, stopped, tmp_path):
    run, _ = stopped
    damaged = tmp_path / "damaged"
    shutil.copytree(run, damaged)
    folder = damaged / "checkpoints"
    newest = sorted(folder.glob("*.index.json"))[-1]
    shard = folder / newest.name.replace("index.json", "rank_00002.h5")
    shard.write_bytes(shard.read_bytes()[:3000])  # truncated
    result = runner.invoke(app, ["restart", str(damaged), "--threads", "1"])
    assert result.exit_code == 0, result.output
    assert f"skipping checkpoint {newest.name}" in result.output and shard.name in result.output
    _close(one_rank, damaged)


def test_no_complete_checkpoint_left_exits_2(stopped, tmp_path):
    run, _ = stopped
    broken = tmp_path / "broken"
    shutil.copytree(run, broken)
    for shard in (broken / "checkpoints").glob("*.rank_00003.h5"):
        shard.unlink()
    done = _saltate(2, "restart", broken)
    assert done.returncode == 2, done.stderr
    assert "no valid checkpoint" in done.stderr and "rank_00003.h5: missing" in done.stderr
    assert done.stderr.count("error") == 1  # rank 0 alone says it
    assert not (broken / ".lock").exists()


def test_bad_input_on_ranks_exits_2_writing_nothing(case_file, tmp_path):
    key = "run.decomposition"  # 2 ranks asked as [3, 1]
    text = CASE.replace("[run]\nseed = 3", "[run]\nseed = 3\ndecomposition = [3, 1]")
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    out = tmp_path / "run"
    done = _saltate(2, "run", path, "-o", out)
    assert done.returncode == 2, done.stderr
    assert key in done.stderr
    assert not out.exists()


def test_a_one_process_checkpoint_continues_on_four_ranks(one_rank, tmp_path):
    """1 -> 4: the oldest checkpoint the one-process run kept, continued on 4 ranks (the
    later ones set aside), ends within 1e-12 of the one-process run."""
    copy = tmp_path / "copy"
    shutil.copytree(one_rank, copy)
    oldest = sorted((copy / "checkpoints").glob("ckpt_*.h5"))[0]
    done = _saltate(4, "restart", copy, "--from", oldest.name)
    assert done.returncode == 0, done.stderr
    assert "set aside" in done.stderr
    _close(one_rank, copy)


def test_a_blow_up_stops_every_rank_with_exit_1(tmp_path):
    """Too large a fixed dt: the velocity blows up; the check is global (a NaN or a CFL
    number over the limit on any rank is every rank's), so all stop after the same
    step; rank 0 says so once and records it, the last good checkpoint kept."""
    text = CASE.replace("cfl = 0.3", "dt = 0.02")
    path = tmp_path / "blow.toml"
    path.write_text(text, encoding="utf-8")
    out = tmp_path / "run"
    done = _saltate(2, "run", path, "-o", out)
    assert done.returncode == 1, done.stderr
    assert done.stderr.count("run failed") == 1 and "blow-up" in done.stderr
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "failed" and "blow-up" in manifest["failure"]
    assert not (out / ".lock").exists()
