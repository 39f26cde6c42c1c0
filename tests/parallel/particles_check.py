"""Run under mpiexec: spheres over a px x pz process grid. 300 spheres start dealt out
round-robin; migration gives each to the rank holding its centre, every sphere on exactly
one rank with its whole state to the bit (contact partners kept by id); after a random
displacement (some across the periodic faces) a second migration again; the ghost copies
of every rank are exactly the spheres (and periodic images of split axes) that reach its
block, found by brute force over all spheres, at the owner's position plus their shift.
Exits 1 with a message on any difference. Arguments: px pz."""

from __future__ import annotations

import sys

import numpy as np
from mpi4py import MPI
from rank_report import report, run  # beside this script (its folder is on sys.path)

from saltation_cli.parallel.decomposition import Decomposition
from saltation_cli.parallel.particle_exchange import (
    STATE_ARRAYS,
    ParticleExchange,
    partners_to_ids,
    partners_to_indices,
    take,
)
from saltation_cli.state import ParticleState

CELLS = (20, 8, 12)
LENGTHS = (1.0, 0.4, 0.6)
PERIODIC = (True, False, True)
N = 300


def global_spheres(seed: int) -> ParticleState:
    """N spheres with every array random (partners: random other spheres or walls)."""
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0.0, 1.0, (N, 3)) * np.asarray(LENGTHS)
    s = ParticleState.from_arrays(pos, rng.uniform(0.02, 0.06, N), 2650.0)
    for name in ("velocity", "omega", "contact_force", "contact_torque", "hydro_force"):
        getattr(s, name)[...] = rng.standard_normal(getattr(s, name).shape)
    s.quaternion[...] = rng.standard_normal((N, 4))
    s.contact_spring[...] = rng.standard_normal(s.contact_spring.shape)
    s.fixed[...] = rng.uniform(size=N) < 0.3
    s.ids[...] = rng.permutation(N) * 3 + 7  # ids are not positions
    slots = rng.integers(-3, N, s.contact_partner.shape)  # -3, -2 walls, -1 empty
    s.contact_partner[...] = slots
    s.contact_partner[...] = partners_to_ids(s)  # id form: survives migration
    return s


def check_owned(exchange, owned, want, rank, label, failures):
    owners = exchange.owners(owned.position)
    if np.any(owners != rank):
        failures.append(f"rank {rank}, {label}: holds spheres of ranks {set(owners) - {rank}}")
    if np.any(np.diff(owned.ids) <= 0):
        failures.append(f"rank {rank}, {label}: owned spheres not sorted by id")
    by_id = {int(i): k for k, i in enumerate(want.ids)}
    index = np.array([by_id[int(i)] for i in owned.ids], dtype=np.int64)
    for name in STATE_ARRAYS:
        if not np.array_equal(getattr(owned, name), getattr(want, name)[index]):
            failures.append(f"rank {rank}, {label}: {name} changed")
    everyone = np.sort(np.concatenate(exchange.comm.allgather(owned.ids)))
    if not np.array_equal(everyone, np.sort(want.ids)):
        failures.append(f"rank {rank}, {label}: spheres lost or doubled")


def expected_ghosts(exchange, spheres, reach, rank):
    """(id, shift x, shift z) of every copy rank ``rank`` must see, by brute force."""
    d = exchange.decomposition
    (ox, _, oz), (nx, _, nz) = d.block(rank)  # the block's edges from its cells
    dx, dz = LENGTHS[0] / CELLS[0], LENGTHS[2] / CELLS[2]
    lo_x, hi_x, lo_z, hi_z = ox * dx, (ox + nx) * dx, oz * dz, (oz + nz) * dz
    out = []
    for k in range(len(spheres)):
        x, z = spheres.position[k, 0], spheres.position[k, 2]
        cx, cz = x % LENGTHS[0], z % LENGTHS[2]  # the owner: the block holding the centre
        owner = next(r for r in range(d.ranks) if _holds(d, r, cx, cz))
        sxs = [0.0] + ([LENGTHS[0], -LENGTHS[0]] if d.px > 1 else [])
        szs = [0.0] + ([LENGTHS[2], -LENGTHS[2]] if d.pz > 1 else [])
        for sx in sxs:
            for sz in szs:
                r = reach[k]
                inside = (x + sx + r > lo_x) and (x + sx - r < hi_x)
                inside = inside and (z + sz + r > lo_z) and (z + sz - r < hi_z)
                if inside and not (owner == rank and sx == 0.0 and sz == 0.0):
                    out.append((int(spheres.ids[k]), sx, sz))
    return sorted(out)


def _holds(d, r, x, z) -> bool:
    (ox, _, oz), (nx, _, nz) = d.block(r)
    dx, dz = LENGTHS[0] / CELLS[0], LENGTHS[2] / CELLS[2]
    return ox * dx <= x < (ox + nx) * dx and oz * dz <= z < (oz + nz) * dz


def main(px: int, pz: int) -> int:
    comm = MPI.COMM_WORLD
    rank, size = comm.Get_rank(), comm.Get_size()
    d = Decomposition(CELLS, px, pz)
    exchange = ParticleExchange(d, LENGTHS, PERIODIC, comm)
    failures: list[str] = []
    spheres = global_spheres(11)
    mine = take(spheres, np.arange(rank, N, size))  # dealt out round-robin
    owned = exchange.migrate(mine)
    check_owned(exchange, owned, spheres, rank, "first migration", failures)
    # a step: every sphere moves, some across the periodic faces (centres leave [0, L))
    rng = np.random.default_rng(5)
    step = rng.normal(0.0, 0.15, (N, 3)) * np.array([1.0, 0.0, 1.0])
    moved = take(spheres, np.arange(N))
    moved.position += step
    by_id = {int(i): k for k, i in enumerate(spheres.ids)}
    owned.position += step[[by_id[int(i)] for i in owned.ids]]
    owned = exchange.migrate(owned)
    check_owned(exchange, owned, moved, rank, "second migration", failures)
    # ghosts: reach = radius + a stencil's margin
    reach_all = 0.5 * moved.diameter + 0.04
    reach = reach_all[[by_id[int(i)] for i in owned.ids]]
    ghosts, shift = exchange.ghosts(owned, reach)
    got = sorted(zip(ghosts.ids.tolist(), shift[:, 0].tolist(), shift[:, 2].tolist(), strict=True))
    want = expected_ghosts(exchange, moved, reach_all, rank)
    if got != want:
        failures.append(f"rank {rank}: ghosts {len(got)} copies, brute force {len(want)}")
    for q in range(len(ghosts)):
        k = by_id[int(ghosts.ids[q])]
        if not np.array_equal(ghosts.position[q], moved.position[k] + shift[q]):
            failures.append(f"rank {rank}: ghost {ghosts.ids[q]} not at its image")
            break
        if not np.array_equal(ghosts.velocity[q], moved.velocity[k]):
            failures.append(f"rank {rank}: ghost {ghosts.ids[q]} state changed")
            break
    # contact partners back to positions among the owned spheres, and to ids again
    local = partners_to_indices(owned.contact_partner, owned.ids)
    sphere = local >= 0
    back = local.copy()
    back[sphere] = owned.ids[local[sphere]]
    if not np.array_equal(back[sphere], owned.contact_partner[sphere]):
        failures.append(f"rank {rank}: partner ids do not come back")
    gone = (owned.contact_partner >= 0) & ~np.isin(owned.contact_partner, owned.ids)
    walls = owned.contact_partner < 0
    if not np.all(local[gone] == -1) or np.any(local[walls] != owned.contact_partner[walls]):
        failures.append(f"rank {rank}: partners off this rank or walls mapped wrongly")
    total = comm.allreduce(len(ghosts))
    return report(comm, failures, f"ok {px}x{pz}: {N} spheres, {total} ghost copies")


if __name__ == "__main__":
    sys.exit(run(main, int(sys.argv[1]), int(sys.argv[2])))
