"""The distributed pressure solver and flow solver (mpiexec; 4 ranks oversubscribed on 2
cores) against one process: the pressure solution to the last bit with walls in y; a
laminar channel, a Taylor-Green box and 200 steps of a turbulent open channel with LES on
2 x 1, 1 x 2 and 2 x 2 ranks within 1e-12 of one process in every field, and bit for bit
from one run to the next on the same process grid. 3 x 1 with ``pytest -m slow``."""

from __future__ import annotations

import sys

import pytest

pytest.importorskip("mpi4py")

from tests.parallel.mpirun import MPIEXEC, mpiexec, mpirun

pytestmark = pytest.mark.skipif(MPIEXEC is None, reason="no mpiexec")


@pytest.mark.parametrize(
    ("px", "pz"), [(2, 2), pytest.param(2, 1, marks=pytest.mark.slow),
                   pytest.param(1, 2, marks=pytest.mark.slow),
                   pytest.param(3, 1, marks=pytest.mark.slow)],
)  # fmt: skip
def test_the_distributed_pressure_solver_is_the_one_process_solver(px, pz):
    done = mpirun("pressure_check.py", px * pz, px, pz)
    assert done.returncode == 0, done.stdout + done.stderr
    assert f"ok {px}x{pz}" in done.stdout


@pytest.mark.parametrize(
    ("px", "pz"), [(2, 1), (1, 2), (2, 2), pytest.param(3, 1, marks=pytest.mark.slow)]
)
def test_the_flow_on_ranks_is_the_flow_on_one_process(px, pz):
    done = mpirun("flow_check.py", px * pz, px, pz, 200)
    assert done.returncode == 0, done.stdout + done.stderr
    assert f"ok {px}x{pz}" in done.stdout


def test_bench_fluid_under_mpiexec_reports_once_for_all_ranks():
    import json
    import shutil
    from pathlib import Path

    saltate = shutil.which("saltate", path=str(Path(sys.executable).parent))
    done = mpiexec(2, saltate, "bench", "fluid", "--grid", "16x8x8", "--steps", "1", "--json")
    assert done.returncode == 0, done.stdout + done.stderr
    res = json.loads(done.stdout)  # one object: rank 0 alone prints (two would not parse)
    assert res["ranks"] == 2 and tuple(res["process_grid"]) == (2, 1)
    assert res["ns_per_cell_step"] > 0 and res["halo_bytes_per_step"] > 0
    # one AB2 pressure solve: on 2 x 1 ranks the z transposes are no-ops and the x ones
    # (4 of them) send the other rank half of my block of the z modes, complex
    assert res["transpose_bytes_per_step"] == 4 * 8 * 4 * (8 // 2 + 1) * 16
