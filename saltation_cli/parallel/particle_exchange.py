"""Spheres over the ranks of a distributed run: ownership, migration and ghost copies.

SPEC §7: a sphere belongs to the rank whose block holds its centre (x and z, the centre
taken into the box on a periodic axis; y is whole on every rank). Each step the spheres
whose centre left the block migrate to their new owner with their whole state
(:class:`~saltation_cli.state.ParticleState`: velocities, orientation, contact history,
last loads), and every rank receives ghost copies of the spheres of other ranks that reach
into its block: those whose centre lies within ``reach`` (a sphere's radius plus what the
caller's stencils and contact range need) of the block along x and z. A copy that reaches
the block across a periodic face of the box carries the shift of that image (+L or -L per
axis, exact), so that its centre is where the block sees it. Only axes split over more
than one rank are shifted here: along a whole axis the rank holds the sphere itself and
takes its periodic images from :mod:`saltation_cli.kernels.images` as on one process.

Contact history across ranks is kept by identity, not by position in the arrays: in
:func:`partners_to_ids` form a slot's partner is the partner sphere's id (walls and empty
slots as in ``ParticleState``), which survives migration; :func:`partners_to_indices`
maps it back to positions in whatever set of spheres (owned and ghosts) a kernel runs
over. The owned spheres are kept sorted by id, so their order does not depend on where
they came from (the same sums on any rank count).

The messages go to the neighbour blocks only (the up to 8 around a rank's, itself
among them across a periodic face of a short axis), over a graph communicator:
``neighbor_alltoall`` of Python objects (a few thousand spheres a step), and
``Neighbor_alltoallv`` of packed doubles for the DEM's every sub-step; the arrays travel
as they are (no change of a bit), and arrive in rank order as an all-to-all would bring
them. A sphere may therefore reach (``reach``) less than a block width beyond its own
block, and move less than that in a step: otherwise the exchange stops with an error.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from saltation_cli.parallel.decomposition import Decomposition, split
from saltation_cli.state import PARTICLE_ARRAYS, ParticleState

#: The arrays of a sphere's state (all of them travel).
STATE_ARRAYS = PARTICLE_ARRAYS


def take(state: ParticleState, index: np.ndarray) -> ParticleState:
    """The spheres ``index`` of ``state`` (copies)."""
    return ParticleState(**{name: getattr(state, name)[index] for name in STATE_ARRAYS})


def concatenate(states: list[ParticleState]) -> ParticleState:
    """The spheres of ``states`` one after the other (at least one state)."""
    return ParticleState(
        **{name: np.concatenate([getattr(s, name) for s in states]) for name in STATE_ARRAYS}
    )


def partners_to_ids(state: ParticleState) -> np.ndarray:
    """``contact_partner`` with every sphere partner (an index into ``state``) replaced
    by that sphere's id; walls (< -1) and empty slots (-1) unchanged."""
    partner = state.contact_partner
    out = partner.copy()
    sphere = partner >= 0
    out[sphere] = state.ids[partner[sphere]]
    return out


def partners_to_indices(partner_ids: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """The inverse of :func:`partners_to_ids` over the spheres ``ids`` (distinct, e.g. a
    rank's owned spheres): each sphere partner's index in ``ids``; a partner id not among
    them (it moved beyond reach: no longer in contact) becomes an empty slot (-1; its
    spring is the caller's to clear)."""
    ids = np.asarray(ids)
    out = partner_ids.copy()
    sphere = partner_ids >= 0
    if ids.size == 0:
        out[sphere] = -1
        return out
    order = np.argsort(ids, kind="stable")
    sorted_ids = ids[order]
    if np.any(sorted_ids[1:] == sorted_ids[:-1]):
        raise ValueError("partners_to_indices: the ids are not distinct")
    wanted = partner_ids[sphere]
    where = np.minimum(np.searchsorted(sorted_ids, wanted), ids.size - 1)
    out[sphere] = np.where(sorted_ids[where] == wanted, order[where], -1)
    return out


def _displacements(counts: np.ndarray) -> np.ndarray:
    """Where each rank's part starts in a packed buffer of parts of ``counts``."""
    return np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)


def block_edges(decomposition: Decomposition, lengths) -> dict[int, np.ndarray]:
    """The block edges [m] along x (0) and z (2): block k spans ``edges[a][k]`` to
    ``edges[a][k + 1]``."""
    lengths = np.asarray(lengths, dtype=np.float64)
    out = {}
    for axis, p in ((0, decomposition.px), (2, decomposition.pz)):
        h = lengths[axis] / decomposition.cells[axis]
        out[axis] = np.array(
            [o * h for o, _ in split(decomposition.cells[axis], p)] + [lengths[axis]]
        )
    return out


def owners(position: np.ndarray, decomposition: Decomposition, lengths, periodic) -> np.ndarray:
    """The rank whose block holds each centre of ``position`` (N, 3) [m] (taken into the
    box on a periodic axis). Needs no communicator (``saltate validate --ranks`` counts
    the spheres per rank with it)."""
    edges = block_edges(decomposition, lengths)
    index = []
    for axis, count in ((0, decomposition.px), (2, decomposition.pz)):
        x = position[:, axis]
        if periodic[axis]:
            x = np.mod(x, float(np.asarray(lengths)[axis]))
        k = np.searchsorted(edges[axis], x, side="right") - 1
        index.append(np.clip(k, 0, count - 1))
    return index[0] * decomposition.pz + index[1]


class ParticleExchange:
    """Ownership, migration and ghost copies of spheres over ``decomposition``'s process
    grid (module notes). ``lengths``: the box [m]; ``periodic``: the grid's periodic
    axes; ``comm``: the communicator whose ranks are the process grid's."""

    def __init__(self, decomposition: Decomposition, lengths, periodic, comm) -> None:
        self.decomposition = decomposition
        self.lengths = np.asarray(lengths, dtype=np.float64)
        self.periodic = tuple(bool(p) for p in periodic)
        self.comm = comm
        self.edges = block_edges(decomposition, lengths)
        self.counts = {0: decomposition.px, 2: decomposition.pz}
        #: the time spent in the exchanges' messages so far [s]
        self.seconds = 0.0
        #: the ranks of the blocks around this one (itself included), ascending
        self.neighbours = neighbour_ranks(decomposition, comm.Get_rank(), self.periodic)
        #: along x and z, whether the neighbours are the whole row of blocks (then any
        #: reach is fine), and the narrowest block (the reach must stay below it)
        self._ring = {a: self.counts[a] <= (3 if self.periodic[a] else 2) for a in (0, 2)}
        self._width = {a: float(np.diff(self.edges[a]).min()) for a in (0, 2)}
        self.graph = comm.Create_dist_graph_adjacent(
            self.neighbours, self.neighbours, reorder=False
        )

    def _alltoall(self, parts: list) -> list:
        """The parts for the neighbours (aligned with ``neighbours``) sent, theirs for this
        rank returned in the same order (``neighbor_alltoall``), its time added to
        ``seconds`` (for the benchmarks)."""
        t0 = time.perf_counter()
        out = self.graph.neighbor_alltoall(parts)
        self.seconds += time.perf_counter() - t0
        return out

    def _check_reach(self, reach: np.ndarray) -> None:
        """A ValueError on every rank unless every rank's ``reach`` stays within the
        neighbour blocks (collective: no rank goes on into an exchange alone)."""
        r = max(self.comm.allgather(float(np.max(reach, initial=0.0))))
        for a, name in ((0, "x"), (2, "z")):
            if not self._ring[a] and r >= self._width[a]:
                raise ValueError(
                    f"a sphere reaches {r:.4g} m beyond its centre, a block along {name} is"
                    f" {self._width[a]:.4g} m wide: the spheres' messages go to the"
                    " neighbour blocks only (use fewer ranks along that axis)"
                )

    # -- ownership ------------------------------------------------------------------------
    def owners(self, position: np.ndarray) -> np.ndarray:
        """The rank owning a sphere at each of ``position`` (N, 3) [m]."""
        return owners(position, self.decomposition, self.lengths, self.periodic)

    def share(self, whole: ParticleState) -> ParticleState:
        """This rank's spheres of ``whole`` (every sphere, alike on every rank, partners
        as indices into it): those whose centre its block holds, in ``whole``'s order,
        their partners in id form (:func:`partners_to_ids`), as the DEM and the coupling
        on the ranks take them. No message."""
        mine = np.flatnonzero(self.owners(whole.position) == self.comm.Get_rank())
        owned = take(whole, mine)
        owned.contact_partner[...] = partners_to_ids(whole)[mine]
        return owned

    # -- migration ----------------------------------------------------------------------
    def migrate(self, state: ParticleState, extra: dict | None = None):
        """Send every sphere of ``state`` (this rank's, its ``contact_partner`` in id form:
        :func:`partners_to_ids`) to its owner; return the spheres this rank owns now,
        sorted by id, their state as it was to the bit. ``extra``: per-sphere arrays that
        travel with them (e.g. the external loads of a DEM step); with it the return is
        (spheres, extra). Collective."""
        extra = extra or {}
        owner = self.owners(state.position)
        stray = not np.isin(owner, self.neighbours).all()
        if any(self.comm.allgather(stray)):  # on every rank, or a collective would hang
            raise RuntimeError(
                "a sphere moved beyond the neighbour blocks in one step (the spheres'"
                " messages go to the neighbour blocks only)"
            )
        outgoing = []
        for r in self.neighbours:
            mask = owner == r
            part = {name: getattr(state, name)[mask] for name in STATE_ARRAYS}
            part |= {f"extra.{k}": v[mask] for k, v in extra.items()}
            outgoing.append(part)
        received = self._alltoall(outgoing)
        moved = {k: np.concatenate([part.pop(f"extra.{k}") for part in received]) for k in extra}
        mine = concatenate([ParticleState(**part) for part in received])
        order = np.argsort(mine.ids, kind="stable")
        mine = take(mine, order)
        if not extra:
            return mine
        return mine, {k: v[order] for k, v in moved.items()}

    # -- ghosts -------------------------------------------------------------------------
    def _reaches(self, x: np.ndarray, reach: np.ndarray, axis: int, k: int):
        """(shift, mask) pairs: the spheres at ``x`` whose centre is within ``reach`` of
        block ``k`` along ``axis`` when shifted by ``shift`` (0, and +-L on a periodic
        split axis)."""
        lo, hi = self.edges[axis][k], self.edges[axis][k + 1]
        big = self.lengths[axis]
        shifts = [0.0]
        if self.periodic[axis] and self.counts[axis] > 1:
            shifts += [big, -big]
        out = []
        for s in shifts:
            xs = x + s
            mask = (xs + reach > lo) & (xs - reach < hi)
            if mask.any():
                out.append((s, mask))
        return out

    def ghost_plan(self, owned: ParticleState, reach: np.ndarray) -> GhostPlan:
        """Which owned spheres go to which rank as ghosts, with which shift (module
        notes): ``reach`` per owned sphere, how far [m] beyond its centre it must be seen.
        Collective (the receivers learn their order)."""
        me = self.comm.Get_rank()
        self._check_reach(reach)
        x, z = owned.position[:, 0], owned.position[:, 2]
        send, shifts = [], []
        for r in self.neighbours:
            ix, iz = self.decomposition.coords(r)
            picks, moves = [], []
            for sx, mx in self._reaches(x, reach, 0, ix):
                for sz, mz in self._reaches(z, reach, 2, iz):
                    if r == me and sx == 0.0 and sz == 0.0:
                        continue  # the sphere itself
                    sel = np.flatnonzero(mx & mz)
                    picks.append(sel)
                    moves.append(np.tile([sx, 0.0, sz], (sel.size, 1)))
            send.append(np.concatenate(picks) if picks else np.zeros(0, np.int64))
            shifts.append(np.concatenate(moves) if moves else np.zeros((0, 3)))
        keys = self._alltoall([(owned.ids[i], sh) for i, sh in zip(send, shifts, strict=True)])
        ids = np.concatenate([k[0] for k in keys])
        shift = np.concatenate([k[1] for k in keys]).reshape(-1, 3)
        order = np.lexsort((shift[:, 2], shift[:, 0], ids))  # (id, shift) on every rank
        counts = np.array([len(k[0]) for k in keys], dtype=np.int64)
        return GhostPlan(send, shifts, order, ids[order], shift[order], counts)

    def send(self, plan: GhostPlan, arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The ghosts' values of per-owned-sphere ``arrays`` along ``plan``, in the
        ghosts' order (positions are sent as they are: add ``plan.shift``). Collective."""
        received = self._alltoall([{k: v[index] for k, v in arrays.items()} for index in plan.send])
        return {k: np.concatenate([part[k] for part in received])[plan.order] for k in arrays}

    def to_owners(self, plan: GhostPlan, own: np.ndarray, ghosts: np.ndarray) -> np.ndarray:
        """Per owned sphere, the sum of its values on every rank: ``own`` (owned, ...)
        this rank's values for its spheres, ``ghosts`` (ghosts, ...) its values for the
        ghosts of ``plan`` in their order. Each ghost's value goes back to its owner, which
        adds them to its own rank by rank (and in its send order within a rank): the same
        sums, in the same order, every run on a process grid (the reverse of
        :meth:`send`, e.g. the partial loads of spheres cut by block edges). Collective."""
        arrived = np.empty_like(ghosts)
        arrived[plan.order] = ghosts  # back in the order they came
        parts = np.split(arrived, np.cumsum(plan.counts)[:-1])
        back = self._alltoall(parts)
        total = np.array(own, dtype=ghosts.dtype, copy=True)
        for index, values in zip(plan.send, back, strict=True):
            np.add.at(total, index, values)
        return total

    def send_doubles(self, plan: GhostPlan, arrays: dict[str, np.ndarray]) -> dict:
        """:meth:`send` for float64 arrays, packed into one buffer and sent with
        ``Neighbor_alltoallv`` (no Python objects: the DEM's every sub-step); the same values to
        the bit. Collective."""
        from mpi4py import MPI

        shapes = {k: v.shape[1:] for k, v in arrays.items()}
        widths = [int(np.prod(sh, dtype=np.int64)) for sh in shapes.values()]
        width = sum(widths)
        rows = np.concatenate(
            [np.asarray(v, dtype=np.float64).reshape(len(v), w)
             for v, w in zip(arrays.values(), widths, strict=True)],
            axis=1,
        )  # fmt: skip
        out = np.ascontiguousarray(np.concatenate([rows[i] for i in plan.send]))
        send_n = np.array([len(i) * width for i in plan.send], dtype=np.int64)
        recv_n = plan.counts * width
        back = np.empty((int(plan.counts.sum()), width))
        t0 = time.perf_counter()
        self.graph.Neighbor_alltoallv(
            [out, (send_n, _displacements(send_n)), MPI.DOUBLE],
            [back, (recv_n, _displacements(recv_n)), MPI.DOUBLE],
        )
        self.seconds += time.perf_counter() - t0
        back = back[plan.order]
        got, first = {}, 0
        for (k, sh), w in zip(shapes.items(), widths, strict=True):
            got[k] = back[:, first : first + w].reshape(len(back), *sh)
            first += w
        return got

    def ghosts(self, owned: ParticleState, reach: np.ndarray) -> tuple[ParticleState, np.ndarray]:
        """Ghost copies for this rank of the other ranks' spheres (and of its own across
        a periodic face of a split axis), with the (M, 3) shift of each copy's image;
        positions are the owner's plus the shift. ``owned``: this rank's spheres (from
        :meth:`migrate`); ``reach``: per owned sphere, how far [m] beyond its centre it
        must be seen. Ordered by (id, shift) on every rank. Collective."""
        plan = self.ghost_plan(owned, reach)
        got = self.send(plan, {name: getattr(owned, name) for name in STATE_ARRAYS})
        ghosts = ParticleState(**got)
        ghosts.position += plan.shift
        return ghosts, plan.shift


def neighbour_ranks(decomposition: Decomposition, rank: int, periodic) -> list[int]:
    """The ranks whose blocks touch ``rank``'s (x and z offsets -1, 0, +1; across the box
    on a periodic axis), ``rank`` itself included, ascending and each once."""
    ix, iz = decomposition.coords(rank)
    xs = _around(ix, decomposition.px, periodic[0])
    zs = _around(iz, decomposition.pz, periodic[2])
    return sorted({jx * decomposition.pz + jz for jx in xs for jz in zs})


def _around(i: int, count: int, periodic: bool) -> list[int]:
    """Block i and its neighbours along an axis of ``count`` blocks."""
    near = (i - 1, i, i + 1)
    return [j % count for j in near] if periodic else [j for j in near if 0 <= j < count]


def marker_reach(radius, h: float):
    """How far [m] beyond its centre a sphere of ``radius`` must be seen by the ranks for
    its markers' stencils (the immersed boundaries' ghost copies): r + 3 h."""
    return radius + 3.0 * h


def contact_reach(radius, r_max: float, skin: float, lubrication_range: float):
    """How far [m] beyond its centre a sphere of ``radius`` must be seen for contacts (the
    DEM's ghost copies): every partner a neighbour list can hold, r + r_max + skin, plus
    the lubrication range (``lubrication_range`` r_max; 0 without lubrication)."""
    return radius + r_max + skin + lubrication_range * r_max


@dataclass
class GhostPlan:
    """Where an owned sphere's ghost copies go (``send[i]``: the owned indices for the
    neighbour ``ParticleExchange.neighbours[i]``; ``shifts[i]`` their image shifts) and,
    on the receiving side, the order of the ghosts (``order`` of what arrives, neighbour
    by neighbour; ``ids`` and ``shift`` of each ghost in that order). Kept between
    neighbour-list builds: the same ghosts are refreshed."""

    send: list[np.ndarray]
    shifts: list[np.ndarray]
    order: np.ndarray
    ids: np.ndarray
    shift: np.ndarray
    counts: np.ndarray  # ghosts that came from each neighbour
