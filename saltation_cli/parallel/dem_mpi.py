"""The DEM on the ranks of a distributed run: each rank advances the spheres it owns, with
ghost copies of the others' that can touch them.

Rule for a pair across ranks: each sphere's loads are computed by its owner, from its
own contact history, against the partner's ghost copy (the one-process DEM computes them
per sphere too, each sphere holding its own spring of the pair), so no force is sent: a
pair across a boundary is evaluated on both ranks, each for its own sphere.

One fluid step (:meth:`DistributedDEM.advance`) is the one-process velocity-Verlet
sub-stepping (:mod:`saltation_cli.kernels.dem.integrate`) on the rank's owned spheres
followed by its ghosts, the ghosts frozen in the kicks and drifts (their owners move
them): after each drift the ghosts are refreshed from their owners (position, velocity,
angular velocity and the loads of the last sub-step, so that their velocities at the end
of the sub-step are predicted as the owner predicts them); when any sphere on any rank
has moved half the skin (or been wrapped across a periodic face) every rank migrates its
spheres, selects its ghosts anew and rebuilds its neighbour lists, as the one-process DEM
rebuilds its lists. Ghosts are every sphere whose centre lies within ``r + r_max + skin``
(+ the lubrication reach) of the block: every partner a neighbour list can hold.

A rank's working set holds every sphere once, at its owner's position, sorted by id: the
one-process DEM's frame and order. Its neighbour lists take the periodic images as the
one-process lists do (a partner across a periodic face is an image, its separation
``(x_j - x_i) + L``), and each sphere sums its contacts in the order of its partners'
ids, as there. The partners of the contact history are kept by id between the builds
(:func:`~saltation_cli.parallel.particle_exchange.partners_to_ids`). So the result is the
one-process DEM's to the bit, on any rank count (``tests/parallel/dem_check.py``), for
spheres numbered by their ids as a run numbers them.

A sub-step's messages are one ``Neighbor_alltoallv`` of the ghosts' doubles, packed
(:meth:`~saltation_cli.parallel.particle_exchange.ParticleExchange.send_doubles`), and
one ``Allreduce`` of a flag; migration and the ghost plan, at the list rebuilds, travel
as Python objects.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from saltation_cli.kernels.dem.integrate import drift, kick, predict
from saltation_cli.kernels.dem.loads import contact_loads
from saltation_cli.kernels.images import image_capacity
from saltation_cli.kernels.neighbours import build_neighbour_list
from saltation_cli.parallel.particle_exchange import (
    ParticleExchange,
    concatenate,
    contact_reach,
    partners_to_ids,
    partners_to_indices,
    take,
)
from saltation_cli.particles.dem import DEM
from saltation_cli.state import ParticleState


class DistributedDEM:
    """``dem``'s physics on this rank's spheres (module notes); ``exchange`` the
    ownership and ghosts over the process grid."""

    def __init__(self, dem: DEM, exchange: ParticleExchange) -> None:
        self.dem = dem
        self.exchange = exchange
        self.comm = exchange.comm
        self._cap = 32

    # -- the set a rank works on --------------------------------------------------------
    def _reach(self, owned: ParticleState) -> np.ndarray:
        rmax = self.comm.allreduce(float(owned.radius.max()) if len(owned) else 0.0, op=_max())
        lub = self.dem.lub_eps_out if self.dem.lub_mu > 0.0 else 0.0
        return contact_reach(owned.radius, rmax, self._skin(), lub)

    def _skin(self) -> float:
        if self.dem.skin is not None:
            return self.dem.skin
        dmin = self.comm.allreduce(self._dmin, op=_min())
        return 0.1 * dmin

    def _combine(self, owned: ParticleState, ext: dict):
        """The set this rank works on: its spheres and the ghosts, each sphere once, at its
        owner's position, in one order by id: the one-process DEM's order and frame, so
        that the neighbour lists take the periodic images as there (a partner's separation
        is ``(x_j - x_i) + L`` to the bit) and every sphere sums its contacts in the same
        order. Returns it with the ghost plan, which of the plan's ghosts are kept (a
        sphere reaching the block twice, or a rank's own sphere reaching it across a
        periodic face, is one entry), the external loads in that order and where the
        owned spheres and the kept ghosts sit in it; the owned spheres' partners as
        indices into it."""
        plan = self.exchange.ghost_plan(owned, self._reach(owned))
        got = self.exchange.send(
            plan,
            {**{n: getattr(owned, n) for n in _ARRAYS}, "ext_force": ext["force"],
             "ext_torque": ext["torque"]},
        )  # fmt: skip
        _, first = np.unique(plan.ids, return_index=True)
        keep = first[~np.isin(plan.ids[first], owned.ids)]
        ghosts = ParticleState(**{n: got[n][keep] for n in _ARRAYS})
        ghosts.contact_partner[...] = -1  # their histories are their owners'; not read here
        both = concatenate([owned, ghosts])
        order = np.argsort(both.ids, kind="stable")
        c = take(both, order)
        where = np.empty(len(order), np.int64)
        where[order] = np.arange(len(order))
        own_idx, ghost_idx = where[: len(owned)], where[len(owned) :]
        force = np.concatenate([ext["force"], got["ext_force"][keep]])[order]
        torque = np.concatenate([ext["torque"], got["ext_torque"][keep]])[order]
        c.contact_partner[own_idx] = partners_to_indices(owned.contact_partner, c.ids)
        return c, plan, keep, force, torque, own_idx, ghost_idx

    def _lists(self, c: ParticleState):
        n = len(c)
        cap = image_capacity(n, self.dem.periodic)
        origin, offset = np.zeros(cap, np.int64), np.zeros((cap, 3))
        count = np.zeros(n, np.int64)
        while True:
            nbr = np.zeros((n, self._cap), np.int64)
            worst, _ = build_neighbour_list(
                c.position, c.radius, c.fixed, self.dem.lengths, self.dem.periodic,
                self._skin(), nbr, count, origin, offset,
            )  # fmt: skip
            if worst + 8 <= self._cap:
                return nbr, count, origin, offset
            self._cap = int(worst) + 16

    # -- the step -------------------------------------------------------------------------
    def time_step(self, owned: ParticleState) -> float:
        """The one-process DEM step of the whole set (its lightest sphere)."""
        mine = self.dem.time_step(owned) if len(owned) else math.inf
        return self.comm.allreduce(mine, op=_min())

    def advance(
        self,
        owned: ParticleState,
        ext_force: np.ndarray,
        ext_torque: np.ndarray,
        dt_outer: float,
        dt_dem: float | None = None,
        extra: dict[str, np.ndarray] | None = None,
    ) -> tuple[ParticleState, dict, int]:
        """Advance this rank's spheres (``contact_partner`` in id form) by ``dt_outer``
        [s] with the external loads held fixed; return (the spheres it owns after the
        step, sorted by id, partners in id form; their external loads {"force",
        "torque"} and the per-sphere arrays of ``extra``, which travel with the spheres
        that change rank; the sub-step count). Collective."""
        dem = self.dem
        self._dmin = float(owned.diameter.min()) if len(owned) else math.inf
        if dt_dem is None:
            dt_dem = self.time_step(owned)
        n_sub = max(1, math.ceil(dt_outer / dt_dem * (1.0 - 1e-12)))
        h = dt_outer / n_sub
        rmax = self.comm.allreduce(float(owned.radius.max()) if len(owned) else 0.0, op=_max())
        reach = dem.lub_eps_out * rmax if dem.lub_mu > 0.0 else 0.0
        trigger = 0.5 * (self._skin() - reach)
        w = self._setup(owned, {**(extra or {}), "force": ext_force, "torque": ext_torque})
        for _ in range(n_sub):
            c = w.c
            kick(c.velocity, c.omega, c.contact_force, c.contact_torque, w.f_ext, w.t_ext,
                 w.mass, w.inertia, w.frozen, 0.5 * h)  # fmt: skip
            drift(c.position, c.quaternion, c.velocity, c.omega, w.frozen, dem.lengths,
                  dem.periodic, h, w.moved)  # fmt: skip
            mine = bool(w.moved[w.own].max() > trigger) if w.own.size else False
            if self._any(mine):
                # as the one-process DEM rebuilds its lists: here the spheres migrate,
                # the ghosts are chosen anew, then the lists
                w = self._setup(*self._owned(w))
                c = w.c
            else:
                self._refresh(w)
            predict(c.velocity, c.omega, c.contact_force, c.contact_torque, w.f_ext, w.t_ext,
                    w.mass, w.inertia, c.fixed, 0.5 * h, w.v_pred, w.w_pred)  # fmt: skip
            over = contact_loads(
                c.position, w.v_pred, w.w_pred, c.radius, c.mass, c.fixed, w.nbr, w.count,
                w.origin, w.offset, dem.lengths, dem.walls, dem.contact, h, w.a_p, w.a_s,
                w.b_p, w.b_s, c.contact_force, c.contact_torque,
            )  # fmt: skip
            if over:
                raise RuntimeError("a sphere has more contacts than history slots")
            w.a_p, w.b_p = w.b_p, w.a_p  # the new history becomes the current one
            w.a_s, w.b_s = w.b_s, w.a_s
            kick(c.velocity, c.omega, c.contact_force, c.contact_torque, w.f_ext, w.t_ext,
                 w.mass, w.inertia, w.frozen, 0.5 * h)  # fmt: skip
        owned, ext = self._owned(w)
        return owned, ext, n_sub

    def _setup(self, owned: ParticleState, ext: dict) -> SimpleNamespace:
        """Migrate, take the ghosts, build the lists: the working set of the sub-steps."""
        owned, ext = self.exchange.migrate(owned, ext)
        c, plan, keep, f_ext, t_ext, own, ghost = self._combine(owned, ext)
        nbr, count, origin, offset = self._lists(c)
        frozen = np.ones(len(c), bool)
        frozen[own] = c.fixed[own]  # ghosts: their owners move them
        carried = {k: v for k, v in ext.items() if k not in ("force", "torque")}
        return SimpleNamespace(
            mass=c.mass, inertia=c.inertia,  # formed once, not every kick
            carried=carried, c=c, plan=plan, keep=keep, f_ext=f_ext, t_ext=t_ext, own=own,
            ghost=ghost, nbr=nbr, count=count, origin=origin, offset=offset, moved=np.zeros(len(c)),
            frozen=frozen, a_p=c.contact_partner, a_s=c.contact_spring,
            b_p=np.empty_like(c.contact_partner), b_s=np.empty_like(c.contact_spring),
            v_pred=np.empty_like(c.velocity), w_pred=np.empty_like(c.omega),
        )  # fmt: skip

    @staticmethod
    def _owned(w: SimpleNamespace) -> tuple[ParticleState, dict]:
        """The owned spheres of the working set with their current history (partners by
        id) and their external loads."""
        w.c.contact_partner, w.c.contact_spring = w.a_p, w.a_s
        partners = partners_to_ids(w.c)
        owned = take(w.c, w.own)
        owned.contact_partner[...] = partners[w.own]
        return owned, {**w.carried, "force": w.f_ext[w.own], "torque": w.t_ext[w.own]}

    def _refresh(self, w: SimpleNamespace) -> None:
        """The ghosts' state from their owners (after a drift): one packed exchange of
        doubles (every sub-step: no Python objects)."""
        names = ("position", "velocity", "omega", "quaternion", "contact_force", "contact_torque")
        c = w.c
        got = self.exchange.send_doubles(w.plan, {n: getattr(c, n)[w.own] for n in names})
        for n in names:
            getattr(c, n)[w.ghost] = got[n][w.keep]

    def _any(self, mine: bool) -> bool:
        """Whether any rank's ``mine`` is true (a buffer reduction: every sub-step)."""
        from mpi4py import MPI

        flag = np.array([1 if mine else 0], dtype=np.int32)
        self.comm.Allreduce(MPI.IN_PLACE, flag, op=MPI.MAX)
        return bool(flag[0])


_ARRAYS = tuple(
    n
    for n in ParticleState.__dataclass_fields__  # every array of the state
)


def _max():
    from mpi4py import MPI

    return MPI.MAX


def _min():
    from mpi4py import MPI

    return MPI.MIN
