"""The immersed spheres on the ranks of a distributed run: the IBM forcing of each rank's
block, the loads summed on the spheres' owners, the DEM on the ranks.

The one-process coupling (:class:`~saltation_cli.particles.coupling.ImmersedSpheres`,
its step and conventions) with the work shared by blocks:

- **Markers by position.** A marker is forced by the rank whose block holds it (its
  position taken into the box on a periodic axis, against the block edges along x and z:
  every marker on exactly one rank). A rank lays out the markers of its own spheres and of
  the ghost copies of those that reach it (centre within ``r + 3 h`` of the block), and
  keeps the ones in its block, in block coordinates. Their stencils reach into the ghost
  layers (the same width as across a periodic face): the interpolation reads the
  neighbours' cells that the halo filled, the spreading writes into the ghosts and the
  reverse halo (:meth:`~saltation_cli.parallel.halo_mpi.DistributedHalo.accumulate`) adds
  them to the ranks that own those cells. The bed's markers never move: laid out once;
  the mobile spheres' every step.
- **Loads on the owner.** Each rank sums the marker impulses of its markers per sphere,
  and the inner-fluid integrals over its block's cells per sphere image; the partial sums
  go to the spheres' owners, which add them rank by rank
  (:meth:`~saltation_cli.parallel.particle_exchange.ParticleExchange.to_owners`): the
  same sums in the same order every run on a process grid, whatever the message timing.
- **The slip.** Every forcing sweep's largest slip is reduced over the ranks, so that a
  slip tolerance stops every rank at the same sweep.
- **The motion.** :class:`~saltation_cli.parallel.dem_mpi.DistributedDEM` with the
  hydrodynamic loads held fixed; the inner-fluid integrals of the last step (``J^n``)
  travel with a sphere that changes rank.

Against one process the sums differ only in their order (a grid point near a block edge
receives the increments of both ranks' markers in two parts; a sphere cut by an edge sums
its loads in two parts): round-off (``tests/parallel/coupled_check.py``).
"""

from __future__ import annotations

import numpy as np

from saltation_cli.domain import Domain
from saltation_cli.grid import NO_SLIP
from saltation_cli.kernels.ibm.layout import place_markers, sorted_markers
from saltation_cli.parallel.dem_mpi import DistributedDEM
from saltation_cli.parallel.particle_exchange import (
    ParticleExchange,
    marker_reach,
    partners_to_indices,
)
from saltation_cli.particles.coupling import checked_kernel, inner_fluid_integrals
from saltation_cli.particles.ibm import (
    MarkerSet,
    MarkerStencils,
    direct_forcing,
    ghost_layers,
    hydrodynamic_load,
)
from saltation_cli.particles.markers import buried_mask, sphere_markers
from saltation_cli.state import PARTICLE_ARRAYS, ParticleState

#: What a ghost copy of a sphere carries for the forcing and the integrals.
_GHOST = ("position", "velocity", "omega", "diameter", "fixed")


class DistributedImmersedSpheres:
    """The spheres of one rank as the flow solver's immersed boundaries, and their motion.

    Parameters
    ----------
    domain : the rank's block (:func:`~saltation_cli.parallel.rank_block.rank_domain`,
        with the immersed boundaries' ghost layers).
    halo : the block's distributed halo (the flow solver's).
    owned : the spheres this rank owns (centre in its block), sorted by id, their
        ``contact_partner`` in id form (``partners_to_ids``) and their contact loads
        initialised (``DEM.initialize`` of the whole set).
    exchange : the spheres' ownership and ghosts over the process grid.
    dem : the :class:`~saltation_cli.parallel.dem_mpi.DistributedDEM` of the mobile
        spheres (None when every sphere is fixed).
    rho_f, gravity, kernel, sweeps, slip_tolerance, retraction, markers_per_sphere,
    skip_buried : as for :class:`~saltation_cli.particles.coupling.ImmersedSpheres`.
    view : the whole set of spheres (ids 0..N-1 in order, the same on every rank: the
        model's), refreshed after every step from the owners (None: not kept).
    """

    def __init__(
        self,
        domain: Domain,
        halo,
        owned: ParticleState,
        exchange: ParticleExchange,
        dem: DistributedDEM | None = None,
        *,
        rho_f: float,
        gravity=(0.0, 0.0, 0.0),
        kernel: str = "roma3",
        sweeps: int = 3,
        slip_tolerance: float | None = None,
        retraction: float = 0.0,
        markers_per_sphere: int | None = None,
        skip_buried: bool = True,
        view: ParticleState | None = None,
    ) -> None:
        h, self.kernel_id = checked_kernel(domain.spacing, kernel)
        if domain.ghosts < ghost_layers(self.kernel_id):
            raise ValueError(
                f"the {kernel} kernel needs {ghost_layers(self.kernel_id)} ghost layers"
            )
        self.grid = domain
        self.halo = halo
        self.exchange = exchange
        self.comm = exchange.comm
        self.dem = dem
        self.particles = owned
        # whether any rank has a mobile sphere: the fixed mask holds for the coupling's
        # life (a release builds a new one)
        self._mobile = bool(self.comm.allreduce(bool((~owned.fixed).any()), op=_lor()))
        if self._mobile and dem is None:
            raise ValueError("mobile spheres need a DEM")
        self.rho_f = float(rho_f)
        self.gravity = np.asarray(gravity, dtype=float)
        self.sweeps = int(sweeps)
        self.tolerance = 0.0 if slip_tolerance is None else float(slip_tolerance)
        self.h = h
        self.lengths = np.asarray(domain.lengths, dtype=float)
        self.periodic = np.asarray(domain.periodic, dtype=np.bool_)
        self._retraction = float(retraction)
        self._count = markers_per_sphere
        self._layouts: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        d = exchange.decomposition
        ix, iz = d.coords(self.comm.Get_rank())
        edges = exchange.edges
        self.split = np.array([d.px > 1, False, d.pz > 1])
        self.low = np.array([edges[0][ix], 0.0, edges[2][iz]])
        self.high = np.array([edges[0][ix + 1], self.lengths[1], edges[2][iz + 1]])
        # the stencils' geometry in block coordinates: a split axis is a periodic axis of
        # the block's length (its markers lie inside: nothing is wrapped, and nothing
        # clipped: their stencils reach into the ghosts the halo fills)
        self._stencil_lengths = np.where(self.split, self.high - self.low, self.lengths)
        self._wall_y = 0.0 if domain.faces[2] == NO_SLIP else None
        self.max_slip = 0.0
        self.sweeps_done = 0
        self._take_ghosts()
        self._bed = self._bed_markers(bool(skip_buried))
        self._pattern_key = None  # the radii of the marker patterns (_patterns)
        self._buffers = None  # the markers' arrays, kept from step to step
        self._lay_out_markers(None)
        self._impulse = np.zeros((len(self._markers), 3))
        self._inner_lin = np.zeros((len(owned), 3))
        self._inner_ang = np.zeros((len(owned), 3))
        self.view = view
        self.layout = None if view is None else view.position.copy()

    # -- the whole set, alike on every rank ------------------------------------------------
    def _gather(self, arrays: dict[str, np.ndarray]) -> tuple[np.ndarray, dict]:
        """Every rank's owned ``arrays`` (per sphere), in the order of the ids: (ids,
        arrays), alike on every rank. Collective."""
        parts = self.comm.allgather({"ids": self.particles.ids, **arrays})
        ids = np.concatenate([part["ids"] for part in parts])
        order = np.argsort(ids, kind="stable")
        return ids[order], {k: np.concatenate([part[k] for part in parts])[order] for k in arrays}

    def refresh_view(self, names=PARTICLE_ARRAYS) -> None:
        """The arrays ``names`` of the whole set (``view``, the model's spheres: outputs,
        statistics, checkpoints read it) from every rank's owned spheres, partners as
        indices into it. Collective."""
        v = self.view
        if v is None:
            return
        ids, got = self._gather({n: getattr(self.particles, n) for n in names})
        if not np.array_equal(ids, v.ids):
            raise RuntimeError("the spheres of the ranks are not the whole set")
        if "contact_partner" in got:
            got["contact_partner"] = partners_to_indices(got["contact_partner"], v.ids)
        for name in names:
            getattr(v, name)[...] = got[name]

    def saved_state(self) -> dict[str, np.ndarray]:
        """What a checkpoint keeps, in the one-process coupling's form
        (:meth:`~saltation_cli.particles.coupling.ImmersedSpheres.saved_state`: the
        mobile spheres' inner-fluid integrals in id order, the marker layout), so that
        any rank count (one process too) continues from it. Collective."""
        _, got = self._gather({"lin": self._inner_lin, "ang": self._inner_ang})
        mobile = ~self.view.fixed
        return {"inner_lin": got["lin"][mobile], "inner_ang": got["ang"][mobile],
                "layout": self.layout}  # fmt: skip

    def restore_state(self, arrays: dict[str, np.ndarray]) -> None:
        """Continue from a checkpoint: the spheres of ``view`` (set by the caller to the
        checkpoint's) taken anew by their owners, and :meth:`saved_state`'s integrals.
        Collective."""
        v = self.view
        self.particles = self.exchange.share(v)
        lin, ang = np.zeros((len(v), 3)), np.zeros((len(v), 3))
        lin[~v.fixed] = np.asarray(arrays["inner_lin"], dtype=float)
        ang[~v.fixed] = np.asarray(arrays["inner_ang"], dtype=float)
        where = np.searchsorted(v.ids, self.particles.ids)
        self._inner_lin, self._inner_ang = lin[where], ang[where]
        self._take_ghosts()
        self._lay_out_markers(None)
        self._impulse = np.zeros((len(self._markers), 3))

    # -- the spheres a rank sees ----------------------------------------------------------
    def _take_ghosts(self) -> None:
        """The owned spheres and the ghost copies of those reaching the block (every image
        with its shift): ``self._entries``, the owned first (collective)."""
        own = self.particles
        reach = marker_reach(own.radius, float(self.h.max()))
        self._plan = self.exchange.ghost_plan(own, reach)
        got = self.exchange.send(self._plan, {n: getattr(own, n) for n in _GHOST})
        e = {n: np.concatenate([getattr(own, n), got[n]]) for n in _GHOST}
        e["ids"] = np.concatenate([own.ids, self._plan.ids])
        e["shift"] = np.concatenate([np.zeros((len(own), 3)), self._plan.shift])
        e["radius"] = 0.5 * e["diameter"]
        ids, first = np.unique(e["ids"], return_index=True)  # the owned entry comes first
        self._entries = e
        self._sphere_ids, self._sphere_entry = ids, first
        self._entry_table = np.full(int(ids.max(initial=-1)) + 1, -1, np.int64)
        self._entry_table[ids] = first

    def _entry_of(self, ids: np.ndarray) -> np.ndarray:
        """The entry standing for each sphere id (its first: the owned one if owned)."""
        return self._entry_table[ids]

    def _layout(self, radius: float) -> tuple[np.ndarray, np.ndarray]:
        """(offsets, weights) of a sphere's markers (by radius: the same for all alike)."""
        if radius not in self._layouts:
            offsets, weights = sphere_markers(
                radius, float(self.h[0]), count=self._count, retraction=self._retraction
            )
            self._layouts[radius] = (offsets, weights)
        return self._layouts[radius]

    def _markers_of(self, spheres: np.ndarray) -> dict[str, np.ndarray]:
        """The markers in this block of the entries ``spheres`` (each sphere once, at its
        owner's position): :func:`markers_in_block`."""
        e = self._entries
        parts = [self._layout(float(e["radius"][s])) for s in spheres]
        return markers_in_block(
            spheres, parts, e["position"], e["ids"], self.periodic, self.lengths,
            self.split, self.low, self.high, self._stencil_lengths,
        )  # fmt: skip

    def _bed_markers(self, skip_buried: bool) -> dict[str, np.ndarray]:
        """The fixed spheres' markers in this block, laid out once (sorted by cell), those
        inside another fixed sphere or below the bed wall left out when asked."""
        e = self._entries
        fixed = self._sphere_entry[e["fixed"][self._sphere_entry]]
        m = self._markers_of(fixed)
        if skip_buried and len(m["ids"]):
            owner = np.searchsorted(e["ids"][fixed], m["ids"])
            buried = buried_mask(
                e["position"][fixed], e["radius"][fixed], m["absolute"], owner,
                self._wall_y, tuple(bool(p) for p in self.periodic), self.lengths,
            )  # fmt: skip
            m = {k: v[~buried] for k, v in m.items()}
        return self._by_cell(m)

    def _by_cell(self, m: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The markers ``m`` sorted by cell (:func:`sorted_by_cell`)."""
        return sorted_by_cell(m, self.h, self.grid.cells)

    def _lay_out_markers(self, known: MarkerStencils | None) -> None:
        """The markers of this step: the bed's (laid out once) and the mobile spheres' at
        their current positions (:func:`~saltation_cli.kernels.ibm.layout.place_markers`,
        sorted by cell), their target velocities ``u_p + omega_p x r_l`` and stencils.
        ``known``: the last step's stencils (None: the bed's rows are set up anew)."""
        e = self._entries
        mobile = self._sphere_entry[~e["fixed"][self._sphere_entry]].astype(np.int64)
        bed = self._bed
        nf = len(bed["ids"])
        self.n_fixed_markers = nf
        pattern = self._patterns(e["radius"])
        room = nf + int(np.diff(self._pattern_first)[pattern[mobile]].sum())
        buf = self._marker_buffers(room, nf, known is None)
        scratch = [np.empty((room - nf, 3)), np.empty(room - nf), np.empty((room - nf, 3)),
                   np.empty(room - nf, np.int64), np.empty((room - nf, 3)),
                   np.empty(room - nf, np.int64)]  # fmt: skip
        keys = np.asarray(self.grid.cells, dtype=np.int64) + 2  # a marker may round to n
        top = np.nextafter(self._stencil_lengths, 0.0)
        m = place_markers(
            mobile, pattern, self._pattern_first, self._pattern_offsets,
            self._pattern_weights, e["position"], e["velocity"], e["omega"], self.periodic,
            self.lengths, self.split, self.low, self.high, top, self.h, keys, *scratch,
        )  # fmt: skip
        local, weight, offset, owner, target = buf
        sorted_markers(m, scratch[5], *scratch[:5], nf, *buf)
        owner[:nf] = self._entry_of(bed["ids"])
        n = nf + m
        self._markers = MarkerSet(local[:n], weight[:n], owner[:n], offset[:n])
        self._target = target[:n]
        ms = self._markers
        self._stencils = MarkerStencils(
            self.grid, ms.positions, self.kernel_id, halo=self.halo,
            lengths=self._stencil_lengths, known=known, first=nf,
        )  # fmt: skip

    def _patterns(self, radius: np.ndarray) -> np.ndarray:
        """Per entry, the index of its marker pattern (by radius) in the concatenated
        ``_pattern_*`` arrays, which are rebuilt when a radius is new."""
        radii, index = np.unique(radius, return_inverse=True)
        key = tuple(float(r) for r in radii)
        if key != self._pattern_key:
            parts = [self._layout(r) for r in key]
            self._pattern_first = np.cumsum([0] + [len(p[1]) for p in parts]).astype(np.int64)
            self._pattern_offsets = np.ascontiguousarray(
                np.concatenate([p[0] for p in parts]) if parts else np.zeros((0, 3))
            )
            self._pattern_weights = np.concatenate([p[1] for p in parts]) if parts else np.zeros(0)
            self._pattern_key = key
        return index.astype(np.int64).reshape(-1)

    def _marker_buffers(self, room: int, nf: int, anew: bool) -> tuple[np.ndarray, ...]:
        """(positions, weights, offsets, owners, targets) with room for ``room`` markers,
        the bed's ``nf`` first (their positions, weights, offsets and targets, which do
        not change): kept from step to step, grown with a margin when short."""
        buf = self._buffers
        if anew or buf is None or len(buf[1]) < room:
            size = room + room // 8 + 64
            buf = (np.empty((size, 3)), np.empty(size), np.empty((size, 3)),
                   np.empty(size, np.int64), np.empty((size, 3)))  # fmt: skip
            bed = self._bed
            e = self._entries
            owner = self._entry_of(bed["ids"])
            buf[0][:nf], buf[1][:nf], buf[2][:nf] = bed["local"], bed["weights"], bed["offsets"]
            buf[4][:nf] = e["velocity"][owner] + np.cross(e["omega"][owner], bed["offsets"])
            self._buffers = buf
        return buf

    # -- the loads ------------------------------------------------------------------------
    def _inner_partials(self, vel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per entry, the inner-fluid integrals over this block's cells (zero for the
        fixed): each image at its shifted centre in block coordinates."""
        e = self._entries
        mobile = np.flatnonzero(~e["fixed"]).astype(np.int64)
        centres = e["position"] + e["shift"] - np.where(self.split, self.low, 0.0)
        lin, ang = inner_fluid_integrals(
            vel, self.grid.ghosts, mobile, centres, e["radius"], self.h, self.lengths,
            self.periodic & ~self.split,
        )  # fmt: skip
        out_lin = np.zeros((len(e["ids"]), 3))
        out_ang = np.zeros_like(out_lin)
        out_lin[mobile], out_ang[mobile] = lin, ang
        return out_lin, out_ang

    def _summed(self, *per_entry: np.ndarray) -> list[np.ndarray]:
        """Per owned sphere, the sums over the ranks of per-entry (E, 3) arrays."""
        n = len(self.particles)
        values = np.concatenate(per_entry, axis=1)
        total = self.exchange.to_owners(self._plan, values[:n], values[n:])
        return [total[:, 3 * k : 3 * k + 3] for k in range(len(per_entry))]

    def _inner(self, vel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        lin, ang = self._summed(*self._inner_partials(vel))
        return lin, ang

    # -- the hooks ------------------------------------------------------------------------
    def start(self, vel: np.ndarray) -> None:
        """Take the inner-fluid integrals of the initial field (before the first step;
        collective)."""
        self._inner_lin, self._inner_ang = self._inner(vel)

    def force(self, vel: np.ndarray, dt: float) -> None:
        """Direct forcing of the block's predictor ``vel`` over ``dt`` (collective)."""
        res = direct_forcing(
            vel, self.grid, self._markers, self._target, dt, self.sweeps, self.kernel_id,
            None, self.tolerance, stencils=self._stencils, measure_last=False,
            full_halo=False,
        )  # fmt: skip
        self._impulse += np.multiply(res.marker_force, dt, out=res.marker_force)
        self.max_slip = res.max_slip
        self.sweeps_done = res.sweeps_done

    def after_fluid_step(self, vel: np.ndarray, dt: float) -> int:
        """The loads of the step just taken on this rank's spheres, then their motion over
        ``dt`` (their owners may change); returns the DEM sub-step count. Collective."""
        p = self.particles
        e = self._entries
        force, torque = hydrodynamic_load(
            self._impulse, self._markers, len(e["ids"]), rho_f=self.rho_f / dt
        )
        mobile = self._mobile
        parts = [force, torque]
        if mobile:
            parts += list(self._inner_partials(vel))
        sums = self._summed(*parts)
        force, torque = sums[0], sums[1]
        if mobile:
            lin, ang = sums[2], sums[3]
            mob = ~p.fixed
            force[mob] += self.rho_f * (lin[mob] - self._inner_lin[mob]) / dt
            torque[mob] += self.rho_f * (ang[mob] - self._inner_ang[mob]) / dt
            self._inner_lin, self._inner_ang = lin, ang
        p.hydro_force[...] = force
        p.hydro_torque[...] = torque
        if not mobile:
            self._impulse[...] = 0.0
            self.refresh_view(("hydro_force", "hydro_torque"))  # nothing else changed
            return 0
        submerged = p.mass * (1.0 - self.rho_f / p.density)  # (rho_p - rho_f) V
        force = force + np.where(p.fixed, 0.0, submerged)[:, None] * self.gravity
        owned, carried, substeps = self.dem.advance(
            p, force, torque, dt, extra={"inner_lin": self._inner_lin, "inner_ang": self._inner_ang}
        )  # fmt: skip
        self.particles = owned
        self._inner_lin, self._inner_ang = carried["inner_lin"], carried["inner_ang"]
        self._take_ghosts()
        known = self._stencils
        self._lay_out_markers(known)
        self._impulse = np.zeros((len(self._markers), 3))
        self.refresh_view()
        return substeps

    # -- what the owner sums -------------------------------------------------------------
    @property
    def inner_momentum(self) -> np.ndarray:
        """(owned, 3) rho_f J: the fluid momentum counted inside each owned sphere [kg m/s]
        (zero for the fixed)."""
        return self.rho_f * self._inner_lin


def _lor():
    from mpi4py import MPI

    return MPI.LOR


def markers_in_block(
    spheres, parts, centres, ids, periodic, lengths, split, low, high, stencil_lengths
) -> dict[str, np.ndarray]:
    """The markers in a block of the spheres ``spheres`` (indices into ``centres`` and
    ``ids``), sphere ``spheres[q]`` with the pattern ``parts[q]`` (offsets, weights): block
    positions (``local``), weights, offsets, sphere ids and the unwrapped absolute
    positions. A position is taken into the box on a periodic axis and kept if in
    ``low <= x < high`` along the split axes. The numpy form (the bed, laid out once) of
    :func:`~saltation_cli.kernels.ibm.layout.place_markers`."""
    if not len(parts):
        z3 = np.zeros((0, 3))
        return {"local": z3, "weights": np.zeros(0), "offsets": z3,
                "ids": np.zeros(0, np.int64), "absolute": z3}  # fmt: skip
    offsets = np.concatenate([p[0] for p in parts])
    weights = np.concatenate([p[1] for p in parts])
    sphere = np.repeat(spheres, [len(p[1]) for p in parts])
    absolute = centres[sphere] + offsets
    box = absolute.copy()
    for a in np.flatnonzero(periodic):  # into the box, as on one process
        box[:, a] = np.mod(box[:, a], lengths[a])
        box[box[:, a] >= lengths[a], a] = 0.0
    inside = np.ones(len(box), bool)
    for a in np.flatnonzero(split):
        inside &= (box[:, a] >= low[a]) & (box[:, a] < high[a])
    local = box[inside] - np.where(split, low, 0.0)
    for a in np.flatnonzero(split):  # rounding must not take one outside
        np.clip(local[:, a], 0.0, np.nextafter(stencil_lengths[a], 0.0), local[:, a])
    return {
        "local": local, "weights": weights[inside], "offsets": offsets[inside],
        "ids": ids[sphere[inside]], "absolute": absolute[inside],
    }  # fmt: skip


def sorted_by_cell(m: dict[str, np.ndarray], h, cells) -> dict[str, np.ndarray]:
    """The markers ``m`` stably sorted by cell (x, then y, then z): the forcing's loops
    then walk the field in its memory order."""
    cell = np.floor(m["local"] / h).astype(np.int64)
    n = np.asarray(cells, dtype=np.int64) + 2  # a marker may round to n
    order = np.argsort((cell[:, 0] * n[1] + cell[:, 1]) * n[2] + cell[:, 2], kind="stable")
    return {k: v[order] for k, v in m.items()}
