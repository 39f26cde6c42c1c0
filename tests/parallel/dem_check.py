"""Run under mpiexec: the DEM on a px x pz process grid against the one-process DEM (run on
rank 0). A bed of 192 spheres of 1 mm in a periodic channel: a fixed bottom layer, three
loose layers above falling onto it and sliding along x and z, so that spheres rest on
spheres of neighbour ranks and roll across block boundaries and the periodic faces (the
ok line counts the spheres that changed rank). After ``steps`` fluid steps of DEM
sub-steps every sphere's position, velocity, angular velocity, contact force and torque
equals the one-process run's to the bit (the acceptance asks 1e-10, and bit for bit on
the same rank count: both follow). Arguments: px pz [steps, default 100]."""

from __future__ import annotations

import sys
from types import SimpleNamespace

import numpy as np
from mpi4py import MPI
from rank_report import report, run, wait  # beside this script (its folder is on sys.path)

from saltation_cli.grid import FREE_SLIP, NO_SLIP, PERIODIC
from saltation_cli.parallel.decomposition import Decomposition
from saltation_cli.parallel.dem_mpi import DistributedDEM
from saltation_cli.parallel.particle_exchange import (
    ParticleExchange,
)
from saltation_cli.particles.dem import DEM
from saltation_cli.state import ParticleState

CHANNEL = (PERIODIC, PERIODIC, NO_SLIP, FREE_SLIP, PERIODIC, PERIODIC)
D, RHO = 1.0e-3, 2650.0
LENGTHS = (8.0e-3, 5.0e-3, 6.0e-3)
CELLS = (16, 10, 12)
COMPARED = ("position", "velocity", "omega", "contact_force", "contact_torque")


def material():
    return SimpleNamespace(
        density=RHO, diameter=D, youngs_modulus=1.0e7, poisson_ratio=0.3, friction=0.4,
        restitution=0.8, contact_law="linear", penalty_factor=10.0,
        tangential_stiffness_ratio=0.1, linear_stiffness=None, lubrication=False,
    )  # fmt: skip


def bed() -> ParticleState:
    """A fixed bottom layer on a lattice, three loose layers above it with random offsets
    and velocities (along x and z up to 0.05 m/s: they cross blocks and faces)."""
    rng = np.random.default_rng(3)
    pos, fixed = [], []
    nx, nz = 8, 6
    for layer in range(4):
        y = 0.5e-3 + layer * 1.05e-3
        for i in range(nx):
            for k in range(nz):
                jitter = rng.uniform(-0.02, 0.02, 3) * D if layer else np.zeros(3)
                pos.append(np.array([(i + 0.5 + 0.5 * (layer % 2)) * D, y, (k + 0.5) * D]) + jitter)
                fixed.append(layer == 0)
    state = ParticleState.from_arrays(np.array(pos), D, RHO, fixed=np.array(fixed))
    mobile = ~state.fixed
    state.velocity[mobile] = rng.uniform(-0.05, 0.05, (int(mobile.sum()), 3)) * [1, 0.2, 1]
    return state


def weight(state: ParticleState) -> np.ndarray:
    w = np.zeros((len(state), 3))
    w[:, 1] = -state.mass * 9.81 * (1.0 - 1.0 / 2.65)
    return w


def main(px: int, pz: int, steps: int) -> int:
    comm = MPI.COMM_WORLD
    rank = comm.Get_rank()
    failures: list[str] = []
    dt = 2.0e-4
    # one process, on rank 0 (the others wait asleep), sent to every rank
    dem = DEM(LENGTHS, CHANNEL, material(), impact_speed=0.2)
    serial = None
    if rank == 0:
        serial = bed()
        dem.initialize(serial)
        w = weight(serial)
        zero = np.zeros_like(w)
        h = dem.time_step(serial)
        for _ in range(steps):
            dem.advance(serial, w, zero, dt, dt_dem=h)
        serial = {n: getattr(serial, n) for n in (*COMPARED, "ids")}
    wait(comm)
    serial = SimpleNamespace(**comm.bcast(serial))
    h = dem.time_step(bed())
    # on the ranks
    start = bed()
    DEM(LENGTHS, CHANNEL, material(), impact_speed=0.2).initialize(start)
    exchange = ParticleExchange(Decomposition(CELLS, px, pz), LENGTHS, (True, False, True), comm)
    ddem = DistributedDEM(DEM(LENGTHS, CHANNEL, material(), impact_speed=0.2), exchange)
    owned = exchange.share(start)
    first_ids = owned.ids.copy()
    loads = weight(owned)
    ext_force, ext_torque = loads, np.zeros_like(loads)
    for _ in range(steps):
        owned, ext, _ = ddem.advance(owned, ext_force, ext_torque, dt, dt_dem=h)
        ext_force, ext_torque = ext["force"], ext["torque"]
    mine = owned
    by_id = {int(i): k for k, i in enumerate(serial.ids)}
    index = np.array([by_id[int(i)] for i in mine.ids], dtype=np.int64)
    for name in COMPARED:
        want = getattr(serial, name)
        got = getattr(mine, name)
        scale = float(np.abs(want).max()) or 1.0
        diff = float(np.abs(got - want[index]).max()) if len(index) else 0.0
        if __import__("os").environ.get("DEM_CHECK_VERBOSE"):
            print(f"rank {rank} {name}: {diff:.3g} of {scale:.3g}", flush=True)
        if diff != 0.0:  # the one-process order and frame: to the bit
            failures.append(f"rank {rank}, {name}: max diff {diff:.3g} of {scale:.3g}")
    total = comm.allreduce(len(mine))
    if total != len(serial.ids):
        failures.append(f"rank {rank}: {total} spheres owned in all, {len(serial.ids)} in the bed")
    moving = int((np.abs(serial.velocity).max(axis=1) > 1e-3).sum())
    crossed = comm.allreduce(int(np.count_nonzero(~np.isin(mine.ids, first_ids))))
    return report(
        comm,
        failures,
        f"ok {px}x{pz}: {len(serial.ids)} spheres, {moving} moving, {crossed} changed rank",
    )


if __name__ == "__main__":
    steps = int(sys.argv[3]) if len(sys.argv) > 3 else 100
    sys.exit(run(main, int(sys.argv[1]), int(sys.argv[2]), steps))
