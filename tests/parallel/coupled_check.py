"""Run under mpiexec: the particle-laden step (IBM forcing, loads, DEM) on a px x pz
process grid against the one-process coupling (run on rank 0).

An open channel of 6 x 4 x 4 mm (48 x 32 x 32 cells, D/dx = 8) in a shear flow over a
fixed layer of 24 spheres of 1 mm cut by the block edges; 12 mobile spheres in its
pockets, one of them resting on spheres of two ranks; one thrown along x across a block
edge, and one falling onto the bed at a corner of four blocks (the bouncing sphere on a
boundary). After ``steps`` steps every sphere's position, velocity, angular velocity,
hydrodynamic and contact loads and the velocity field equal the one-process run's within
1e-10 of their largest value, and a second run on the same process grid equals the first
to the bit. (The sums of the forcing and the loads are taken in another order than on one
process: a difference of round-off, which the bed's contacts amplify as they amplify any:
the one-process run itself, its initial field changed by 1e-15, differs from itself by
3e-12 after 20 steps, 2e-10 after 25 and 3e-5 after 60 (``python coupled_check.py
sensitivity``); a new contact turns a position's round-off into a force's times the
stiffness. Hence 15 steps.)

Then a free sphere crossing a block corner in a periodic box of fluid at rest: the total
momentum (fluid, minus the fluid counted inside the sphere, plus the sphere's) stays
constant to 1e-10 of the sphere's. Arguments: px pz [steps, default 15]."""

from __future__ import annotations

import os
import sys
from types import SimpleNamespace

import numpy as np
from dem_check import material  # beside this script (its folder is on sys.path)
from mpi4py import MPI
from rank_report import report, run, wait

from saltation_cli.domain import Domain
from saltation_cli.fluid.navier_stokes import FluidSolver
from saltation_cli.grid import FREE_SLIP, NO_SLIP, PERIODIC, StaggeredGrid
from saltation_cli.parallel.decomposition import Decomposition
from saltation_cli.parallel.dem_mpi import DistributedDEM
from saltation_cli.parallel.ibm_mpi import DistributedImmersedSpheres
from saltation_cli.parallel.particle_exchange import ParticleExchange
from saltation_cli.parallel.rank_block import rank_domain, solver_parts
from saltation_cli.particles.coupling import ImmersedSpheres
from saltation_cli.particles.dem import DEM
from saltation_cli.state import FlowState, ParticleState

OPEN = (PERIODIC, PERIODIC, NO_SLIP, FREE_SLIP, PERIODIC, PERIODIC)
BOX = (PERIODIC,) * 6
D, RHO, RHO_F, NU = 1.0e-3, 2650.0, 1000.0, 1.0e-6
GRAVITY = (0.0, -9.81, 0.0)
DT = 2.0e-4
COMPARED = ("position", "velocity", "omega", "hydro_force", "hydro_torque", "contact_force")


def channel() -> StaggeredGrid:
    return StaggeredGrid((48, 32, 32), (6.0e-3, 4.0e-3, 4.0e-3), OPEN)


def bed() -> ParticleState:
    """The fixed layer (shifted by D/4 so that the block edges cut its spheres), mobile
    spheres in every other pocket, the thrown one and the falling one."""
    rng = np.random.default_rng(5)
    pos, fixed = [], []
    for i in range(6):
        for k in range(4):
            pos.append([(i + 0.75) * D, 0.5 * D, (k + 0.75) * D])
            fixed.append(True)
    lift = 0.5 * D + D / np.sqrt(2.0) + 0.02 * D
    for i in range(6):
        for k in range(4):
            if (i + k) % 2 == 0:  # the pocket at (3.25, 1.25) mm rests on both x blocks
                pos.append([(i + 1.25) * D, lift, (k + 1.25) * D])
                fixed.append(False)
    pos.append([2.9 * D, 2.3 * D, 1.0 * D])  # thrown along x across the edge at 3 mm
    pos.append([3.0 * D, 2.6 * D, 2.0 * D])  # falls onto the bed at a corner of blocks
    fixed += [False, False]
    state = ParticleState.from_arrays(np.array(pos), D, RHO, fixed=np.array(fixed))
    mobile = np.flatnonzero(~state.fixed)
    state.velocity[mobile[:-2]] = rng.uniform(-0.01, 0.01, (len(mobile) - 2, 3))
    state.velocity[mobile[-2]] = (0.1, 0.0, 0.02)
    state.velocity[mobile[-1]] = (0.0, -0.05, 0.0)
    return state


def shear_flow(grid: StaggeredGrid) -> np.ndarray:
    """A shear flow u = U y / H (divergence-free), its ghosts filled."""
    whole = Domain(grid, ghosts=2)
    vel = whole.new_velocity()
    y = whole.centres(1)
    vel[0] = (0.03 * y / grid.lengths[1])[None, :, None]
    FluidSolver(whole, NU).halo.fill_velocity(vel)
    return vel


def coupling_keywords() -> dict:
    return {"rho_f": RHO_F, "gravity": GRAVITY, "kernel": "roma3", "sweeps": 3}


def serial_run(steps: int, change: float = 0.0) -> dict:
    """The one-process run (its initial field times ``1 + change``)."""
    grid = channel()
    dom = Domain(grid, ghosts=2)
    state = FlowState.zeros(dom)
    state.vel[...] = shear_flow(grid) * (1.0 + change)
    spheres = bed()
    dem = DEM(grid.lengths, grid.faces, material(), impact_speed=0.2)
    coupling = ImmersedSpheres(dom, spheres, dem, **coupling_keywords())
    solver = FluidSolver(dom, NU, body_force=(0.05, 0.0, 0.0)).with_immersed(coupling)
    coupling.start(state.vel)
    for _ in range(steps):
        solver.step(state, DT)
        coupling.after_fluid_step(state.vel, DT)
    return {"vel": state.vel, **{n: getattr(spheres, n) for n in (*COMPARED, "ids")}}


def window(dom: Domain) -> tuple[slice, ...]:
    o, n, g = dom.offset, dom.local_cells, dom.ghosts
    return (slice(None), *(slice(o[a], o[a] + n[a] + 2 * g) for a in range(3)))


def distributed_start(grid, comm, px, pz, spheres, dem_lengths):
    """The rank's block, solver parts, exchange and owned spheres (initialised as on one
    process, then distributed)."""
    d = Decomposition(grid.cells, px, pz)
    dom = rank_domain(grid, d, comm, 2)
    parts = solver_parts(dom, d)
    exchange = ParticleExchange(d, grid.lengths, grid.periodic, comm)
    DEM(dem_lengths, grid.faces, material(), impact_speed=0.2).initialize(spheres)
    owned = exchange.share(spheres)
    ddem = DistributedDEM(DEM(dem_lengths, grid.faces, material(), impact_speed=0.2), exchange)
    return dom, parts, exchange, owned, ddem


def distributed_run(comm, px: int, pz: int, steps: int):
    grid = channel()
    dom, parts, exchange, owned, ddem = distributed_start(grid, comm, px, pz, bed(), grid.lengths)
    state = FlowState.zeros(dom)
    state.vel[...] = shear_flow(grid)[window(dom)]
    coupling = DistributedImmersedSpheres(
        dom, parts["halo"], owned, exchange, ddem, **coupling_keywords()
    )
    solver = FluidSolver(dom, NU, body_force=(0.05, 0.0, 0.0), **parts).with_immersed(coupling)
    coupling.start(state.vel)
    first = owned.ids.copy()
    for _ in range(steps):
        solver.step(state, DT)
        coupling.after_fluid_step(state.vel, DT)
    return state, coupling.particles, first, dom


def compare_channel(comm, px, pz, steps, failures) -> tuple[float, int]:
    rank = comm.Get_rank()
    serial = serial_run(steps) if rank == 0 else None
    wait(comm)
    serial = SimpleNamespace(**comm.bcast(serial))
    runs = [distributed_run(comm, px, pz, steps) for _ in range(2)]
    state, mine, first, dom = runs[0]
    worst = 0.0
    by_id = {int(i): k for k, i in enumerate(serial.ids)}
    index = np.array([by_id[int(i)] for i in mine.ids], dtype=np.int64)
    for name in COMPARED:
        want, got = getattr(serial, name), getattr(mine, name)
        scale = float(np.abs(want).max()) or 1.0
        diff = float(np.abs(got - want[index]).max()) if len(index) else 0.0
        worst = max(worst, diff / scale)
        if os.environ.get("COUPLED_CHECK_VERBOSE"):
            print(f"rank {rank} {name}: {diff:.3g} of {scale:.3g}", flush=True)
        if not diff <= 1e-10 * scale:
            failures.append(f"rank {rank}, {name}: max diff {diff:.3g} of {scale:.3g}")
        if not np.array_equal(got, getattr(runs[1][1], name)):
            failures.append(f"rank {rank}, {name}: two runs differ")
    inner = (slice(None), *dom.interior)
    want = serial.vel[window(dom)][inner]
    diff = float(np.abs(state.vel[inner] - want).max())
    scale = float(np.abs(want).max())
    worst = max(worst, diff / scale)
    if not diff <= 1e-10 * scale:
        failures.append(f"rank {rank}, velocity: max diff {diff:.3g} of {scale:.3g}")
    if not np.array_equal(state.vel, runs[1][0].vel):
        failures.append(f"rank {rank}, velocity: two runs differ")
    if comm.allreduce(len(mine)) != len(serial.ids):
        failures.append(f"rank {rank}: the spheres owned do not add up to the bed")
    crossed = comm.allreduce(int(np.count_nonzero(~np.isin(mine.ids, first))))
    return worst, crossed


def momentum_in_a_box(comm, px, pz, failures) -> float:
    """The free sphere's box: the largest change of the total momentum over 12 steps,
    relative to the sphere's momentum."""
    grid = StaggeredGrid((48, 32, 32), (6.0e-3, 4.0e-3, 4.0e-3), BOX)
    sphere = ParticleState.from_arrays(
        np.array([[5.95e-3, 2.0e-3, 3.96e-3]]), D, RHO, velocity=[[0.1, 0.02, 0.08]]
    )
    dom, parts, exchange, owned, ddem = distributed_start(grid, comm, px, pz, sphere, grid.lengths)
    state = FlowState.zeros(dom)
    coupling = DistributedImmersedSpheres(
        dom, parts["halo"], owned, exchange, ddem, rho_f=RHO_F, kernel="roma3", sweeps=3
    )
    solver = FluidSolver(dom, NU, **parts).with_immersed(coupling)
    coupling.start(state.vel)
    inner = (slice(None), *dom.interior)
    dv = dom.cell_volume

    def momentum() -> np.ndarray:
        p = coupling.particles
        mine = RHO_F * dv * state.vel[inner].sum(axis=(1, 2, 3))
        mine += (p.mass[:, None] * p.velocity).sum(axis=0) - coupling.inner_momentum.sum(axis=0)
        return dom.sum_arrays_over_ranks(mine)

    def owner() -> int:
        return comm.allreduce(comm.Get_rank() if len(coupling.particles) else -1, op=MPI.MAX)

    start, first = momentum(), owner()
    worst = 0.0
    for _ in range(12):
        solver.step(state, DT)
        coupling.after_fluid_step(state.vel, DT)
        worst = max(worst, float(np.abs(momentum() - start).max()))
    scale = float(np.abs(start).max())
    if not worst <= 1e-10 * scale:
        failures.append(f"rank {comm.Get_rank()}: momentum changed by {worst:.3g} of {scale:.3g}")
    if comm.Get_size() > 1 and owner() == first:
        failures.append("the free sphere did not change rank")
    return worst / scale


def main(px: int, pz: int, steps: int) -> int:
    comm = MPI.COMM_WORLD
    failures: list[str] = []
    worst, crossed = compare_channel(comm, px, pz, steps, failures)
    drift = momentum_in_a_box(comm, px, pz, failures)
    return report(
        comm,
        failures,
        f"ok {px}x{pz}: largest difference {worst:.2g}, {crossed} spheres changed rank;"
        f" momentum of the free sphere's box constant to {drift:.2g}",
    )


def sensitivity(steps: int = 60) -> int:
    """Print how far the one-process run moves from itself when its initial field is
    changed by 1e-15 (the largest difference of the compared quantities, relative)."""
    for n in range(5, steps + 1, 5):
        a, b = serial_run(n), serial_run(n, 1e-15)
        worst = max(float(np.abs(a[k] - b[k]).max() / np.abs(a[k]).max()) for k in COMPARED)
        print(f"{n} steps: {worst:.2g}", flush=True)
    return 0


if __name__ == "__main__":
    if sys.argv[1:2] == ["sensitivity"]:
        sys.exit(sensitivity())
    steps = int(sys.argv[3]) if len(sys.argv) > 3 else 15
    sys.exit(run(main, int(sys.argv[1]), int(sys.argv[2]), steps))
