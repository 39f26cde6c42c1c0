"""`saltate run` and `saltate restart` of a case with spheres under mpiexec: a small bed in
an open channel through the pipeline (bed, held DNS, release, two-phase statistics) on 2
ranks equals the one-process run within 1e-10 in every table, the final checkpoint (flow
and spheres) and the particle snapshots; a 2-rank run stopped mid-release continues on 1
rank within 1e-10. (The release is kept to a few steps: a bed's contacts amplify the
round-off by which the ranks' sums differ from one process's, by some 1e3 every 10
steps: ``tests/parallel/coupled_check.py``.)"""

from __future__ import annotations

import shutil

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

pytest.importorskip("mpi4py")

from saltation_cli.cli import app
from saltation_cli.phases.checkpoint_set import is_sharded, list_all, read_sharded
from tests.parallel.mpirun import MPIEXEC
from tests.parallel.run_compare import differences, worst
from tests.parallel.test_run_mpi import _saltate

pytestmark = pytest.mark.skipif(MPIEXEC is None, reason="no mpiexec")

runner = CliRunner()

CASE = """
[case]
name = "mpi_bed"

[domain]
lengths = [0.016, 0.008, 0.008]

[grid]
cells = [32, 16, 16]

[fluid]
density = 1000.0
kinematic_viscosity = 1.0e-6

[forcing]
bulk_velocity = 0.05

[initial]
kind = "channel"
perturbation = 0.1

[gravity]
acceleration = [0.0, -9.81, 0.0]

[particles.material]
density = 2650.0
diameter = 0.004

[particles.source]
kind = "generator"
count = 14
crest_height = 0.005

[particles.mobility]
rule = "fixed_below"
height = 0.0024

[numerics]
scheme = "ab2"
dt = 2.0e-4

[[phases]]
kind = "bed"

[[phases]]
kind = "dns_develop"
duration = 0.002

[[phases]]
kind = "release"
duration = 0.002

[[phases]]
kind = "statistics"
duration = 0.0016

[output]
checkpoint = { every_steps = 4 }
checkpoints_kept = 50
particles = { every_steps = 4 }
statistics = { every_steps = 2 }
diagnostics = { every_steps = 1 }

[run]
seed = 5
"""


def _spheres(run) -> dict[str, np.ndarray]:
    """The spheres of the run's newest checkpoint."""
    path = list_all(run / "checkpoints")[0]
    if is_sharded(path):
        groups, _ = read_sharded(path)
    else:
        from saltation_cli.io.checkpoint import read_checkpoint

        groups, _ = read_checkpoint(path)
    return {k: np.asarray(v) for k, v in groups["particles"].items()}


def _compare(a, b) -> dict[str, float]:
    """The tables, the final flow and spheres and the particle snapshots of two runs."""
    out = differences(a, b)
    sa, sb = _spheres(a), _spheres(b)
    for name in ("position", "velocity", "omega", "hydro_force", "contact_force"):
        scale = float(np.abs(sa[name]).max()) or 1.0
        out[f"checkpoint:particles:{name}"] = float(np.abs(sa[name] - sb[name]).max()) / scale
    snaps = sorted(p.name for p in (a / "particles").glob("particles_*.h5"))
    assert snaps and snaps == sorted(p.name for p in (b / "particles").glob("particles_*.h5"))
    for name in snaps:
        with h5py.File(a / "particles" / name) as fa, h5py.File(b / "particles" / name) as fb:
            for key in ("velocity", "hydro_force"):
                x, y = fa["spheres"][key][()], fb["spheres"][key][()]
                out[f"particles/{name}:{key}"] = float(np.abs(x - y).max()) / (
                    float(np.abs(x).max()) or 1.0
                )
    return out


@pytest.fixture(scope="module")
def laden_case(tmp_path_factory):
    path = tmp_path_factory.mktemp("case") / "mpi_bed.toml"
    path.write_text(CASE, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def one_process(laden_case, tmp_path_factory):
    out = tmp_path_factory.mktemp("one") / "run"
    result = runner.invoke(app, ["run", str(laden_case), "-o", str(out), "--threads", "1"])
    assert result.exit_code == 0, result.output
    return out


def test_a_bed_on_two_ranks_is_the_one_process_run(laden_case, one_process, tmp_path):
    out = tmp_path / "two"
    done = _saltate(2, "run", laden_case, "-o", out)
    assert done.returncode == 0, done.stderr
    key, value = worst(_compare(one_process, out))
    assert value <= 1e-10, (key, value)
    mobile = _spheres(out)["fixed"]
    assert 0 < int((~mobile).sum()) < len(mobile)  # some spheres moved, the bed held


def test_stopped_on_two_ranks_continues_on_one(laden_case, one_process, tmp_path):
    """The 2-rank run's checkpoint in the middle of the release continued on one process
    (the later checkpoints set aside) ends within 1e-10 of the one-process run."""
    out = tmp_path / "two"
    done = _saltate(2, "run", laden_case, "-o", out)
    assert done.returncode == 0, done.stderr
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    names = sorted(p.name for p in (copy / "checkpoints").glob("ckpt_*.index.json"))
    # phase 2 (the release), its first checkpoint: the number is phase * 1e12 + step
    middle = [n for n in names if int(n.split("_")[1].split(".")[0]) // 10**12 == 2]
    assert middle, names
    result = runner.invoke(app, ["restart", str(copy), "--from", middle[0], "--threads", "1"])
    assert result.exit_code == 0, result.output
    key, value = worst(_compare(one_process, copy))
    assert value <= 1e-10, (key, value)
