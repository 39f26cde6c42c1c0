"""The distributed halo on 1, 2 and 4 ranks (mpiexec; 4 oversubscribed on 2 cores): every
rank's ghosts as the one-process halo's, to the last bit, and the reverse accumulation.
The other process grids (1x2, 3x1, two layers on 2x2) with ``pytest -m slow``."""

from __future__ import annotations

import pytest

pytest.importorskip("mpi4py")

from tests.parallel.mpirun import MPIEXEC, mpirun


@pytest.mark.skipif(MPIEXEC is None, reason="no mpiexec")
@pytest.mark.parametrize(
    ("px", "pz", "ghosts"),
    [
        (1, 1, 2),
        (2, 1, 2),
        (2, 2, 3),
        pytest.param(1, 2, 2, marks=pytest.mark.slow),
        pytest.param(2, 2, 2, marks=pytest.mark.slow),
        pytest.param(3, 1, 1, marks=pytest.mark.slow),
    ],
)
def test_the_distributed_halo_is_the_one_process_halo(px, pz, ghosts):
    done = mpirun("halo_check.py", px * pz, px, pz, ghosts)
    assert done.returncode == 0, done.stdout + done.stderr
    assert f"ok {px}x{pz} g={ghosts}" in done.stdout
