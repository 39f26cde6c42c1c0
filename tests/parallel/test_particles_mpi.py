"""Spheres over the ranks (mpiexec): ownership by centre, migration with the whole state
(contact partners by id) and ghost copies with their periodic shifts, against a brute-force
count over every sphere, on 2 x 2, 2 x 1 and 1 x 2 ranks (3 x 1 with ``pytest -m slow``);
the DEM on the ranks against the one-process DEM, to the bit; the particle-laden step
(IBM, loads, DEM) on the ranks against the one-process coupling, and the momentum of a free
sphere crossing the ranks' edges (longer runs on more process grids with ``pytest -m
slow``)."""

from __future__ import annotations

import pytest

pytest.importorskip("mpi4py")

from tests.parallel.mpirun import MPIEXEC, mpirun

pytestmark = pytest.mark.skipif(MPIEXEC is None, reason="no mpiexec")


@pytest.mark.parametrize(
    ("px", "pz"), [(2, 2), (2, 1), (1, 2), pytest.param(3, 1, marks=pytest.mark.slow)]
)
def test_spheres_migrate_and_ghost_across_ranks(px, pz):
    done = mpirun("particles_check.py", px * pz, px, pz)
    assert done.returncode == 0, done.stdout + done.stderr
    assert f"ok {px}x{pz}" in done.stdout


@pytest.mark.parametrize(
    ("px", "pz", "steps"),
    [
        # the default run's DEM on ranks is the coupled check's below
        pytest.param(2, 2, 10, marks=pytest.mark.slow),
        pytest.param(2, 1, 100, marks=pytest.mark.slow),
        pytest.param(1, 2, 100, marks=pytest.mark.slow),
        pytest.param(2, 2, 100, marks=pytest.mark.slow),
        pytest.param(3, 1, 100, marks=pytest.mark.slow),
    ],
)
def test_the_dem_on_ranks_is_the_one_process_dem_to_the_bit(px, pz, steps):
    """A settling, sliding bed of 192 spheres: spheres resting on and rolling across
    neighbour ranks' spheres, some changing rank."""
    done = mpirun("dem_check.py", px * pz, px, pz, steps)
    assert done.returncode == 0, done.stdout + done.stderr
    assert f"ok {px}x{pz}" in done.stdout
    assert int(done.stdout.split("moving, ")[1].split()[0]) > 0  # spheres changed rank


@pytest.mark.parametrize(
    ("px", "pz"),
    [
        (2, 1),
        pytest.param(1, 2, marks=pytest.mark.slow),
        pytest.param(2, 2, marks=pytest.mark.slow),
        pytest.param(3, 1, marks=pytest.mark.slow),
    ],
)
def test_the_laden_step_on_ranks_is_the_one_process_step(px, pz):
    """A bed cut by the block edges in a shear flow, with a sphere resting on spheres of
    two ranks, one thrown across an edge and one falling onto a corner of blocks: 15
    steps within 1e-10 of one process (the sums differ in order only; this bed itself
    amplifies a 1e-15 change of its initial field to 2e-10 in 25 steps), bit for
    bit on the same ranks; the momentum of a free sphere crossing the periodic faces
    between ranks constant to 1e-10."""
    done = mpirun("coupled_check.py", px * pz, px, pz, 15)
    assert done.returncode == 0, done.stdout + done.stderr
    assert f"ok {px}x{pz}" in done.stdout
