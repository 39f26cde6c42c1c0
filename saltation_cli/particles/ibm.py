"""Direct-forcing immersed boundary coupling of the resolved spheres (Uhlmann 2005).

Pieces: the Lagrangian marker set of all spheres (:class:`MarkerSet`), the iterative
(multi-)direct forcing that drives the fluid velocity at the markers towards the rigid-body
velocity (:func:`direct_forcing`), and the IBM force and torque on each sphere
(:func:`hydrodynamic_load`). The interpolation/spreading kernels and their conventions are
in ``saltation_cli/kernels/ibm/``.

Sign convention (used throughout): the marker force ``F_l`` [m/s^2] is the force per unit
fluid mass exerted BY the particle ON the fluid, ``F_l = (V_l - U_l) / dt``. The force of
the fluid on the particle is therefore ``-rho_f sum_l F_l dV_l``: a fixed sphere in a flow
along +x has ``U_l > V_l = 0``, so ``F_l`` points along -x and the drag along +x.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from saltation_cli.domain import Domain, ghosts_for_kernel
from saltation_cli.halo import Halo
from saltation_cli.kernels.coupling import marker_loads
from saltation_cli.kernels.delta import half_width
from saltation_cli.kernels.halo import WALL_ZERO_SIGNS
from saltation_cli.kernels.ibm.pipeline import fused_regions, fused_schedule, fused_sweeps
from saltation_cli.kernels.ibm.slabs import slab_reach, stencil_slabs
from saltation_cli.kernels.ibm.stencils import (
    CHUNK,
    build_stencils,
    stencil_band,
    stencil_width,
)
from saltation_cli.kernels.ibm.transfer import interpolate_slip, spread_stencils
from saltation_cli.particles.markers import sphere_markers


def ghost_layers(kernel_id: int) -> int:
    """The ghost layers a velocity needs for the stencils of delta kernel ``kernel_id``
    (:func:`~saltation_cli.domain.ghosts_for_kernel` of its half-width)."""
    return ghosts_for_kernel(float(half_width(int(kernel_id))))


def _wrap(positions: np.ndarray, lengths, periodic) -> np.ndarray:
    """Wrap positions into [0, L) on the periodic axes (in place; returned)."""
    if lengths is None or periodic is None:
        return positions
    per = np.asarray(periodic, dtype=bool)
    length = np.asarray(lengths, dtype=float)
    for a in np.flatnonzero(per):
        positions[:, a] = np.mod(positions[:, a], length[a])
        positions[positions[:, a] >= length[a], a] = 0.0  # mod rounding up to L
    return positions


def forcing_order(grid: Domain, positions: np.ndarray, kernel_id: int) -> np.ndarray:
    """The order :func:`direct_forcing` visits markers at ``positions`` in on ``grid``: the
    slab sort of :class:`MarkerStencils` (x-slab, then cell x, y, z;
    :func:`~saltation_cli.kernels.ibm.slabs.stencil_slabs`).

    Markers stored in this order are read in sequence by the forcing's kernels: their
    stencil rows, which the grid loads' addresses wait on, come in by the hardware's
    prefetch (on the ``bench ibm`` bed, 0.75-0.8x the kernels' time against a cell sort
    of their own).
    """
    pos = np.ascontiguousarray(positions, dtype=float)
    order = np.empty(len(pos), np.int64)
    start = np.zeros(max(2, int(grid.shape[0]) + 1), np.int64)
    stencil_slabs(
        pos, 1.0 / np.asarray(grid.spacing, dtype=float), int(kernel_id),
        np.asarray(grid.periodic, dtype=np.bool_), np.asarray(grid.lengths, dtype=float),
        int(grid.cells[0]) + 2, order, start, True,
    )  # fmt: skip
    return order


@dataclass
class MarkerSet:
    """The Lagrangian markers of all resolved spheres.

    Attributes
    ----------
    positions : (M, 3) absolute marker positions X_l [m] (wrapped into the box on periodic
        axes when built with ``lengths``/``periodic``).
    weights : (M,) volume weights dV_l [m^3].
    owner : (M,) int64, the index of the sphere each marker belongs to.
    offsets : (M, 3) X_l - x_p, the marker position relative to its sphere centre (not
        wrapped); used for rigid-body marker velocities.
    """

    positions: np.ndarray
    weights: np.ndarray
    owner: np.ndarray
    offsets: np.ndarray

    def __len__(self) -> int:
        return len(self.weights)

    @classmethod
    def from_spheres(
        cls,
        centres: np.ndarray,
        radii: np.ndarray,
        dx: float,
        *,
        retraction: float = 0.0,
        count: int | None = None,
        skip: np.ndarray | None = None,
        lengths=None,
        periodic=None,
    ) -> MarkerSet:
        """Markers of every sphere (:func:`~saltation_cli.particles.markers.sphere_markers`).

        Parameters
        ----------
        centres : (P, 3) sphere centres [m]; radii : (P,) [m]; dx : grid spacing [m].
        retraction, count : passed to ``sphere_markers`` (``count=None``: Uhlmann's count).
        skip : optional (M,) bool over the full marker list (spheres in order); markers where
            it is True are dropped (e.g. :func:`~saltation_cli.particles.markers.buried_mask`
            of an unfiltered set).
        lengths, periodic : (3,) box lengths and periodic flags; when both are given the
            positions are wrapped into [0, L) on periodic axes.
        """
        centres = np.asarray(centres, dtype=float).reshape(-1, 3)
        radii = np.asarray(radii, dtype=float).reshape(-1)
        if len(radii) != len(centres):
            raise ValueError("centres and radii differ in length")
        offs, wts, own = [], [], []
        for p, r in enumerate(radii):
            o, w = sphere_markers(float(r), dx, count=count, retraction=retraction)
            offs.append(o)
            wts.append(w)
            own.append(np.full(len(w), p, dtype=np.int64))
        if offs:
            offsets = np.concatenate(offs)
            weights = np.concatenate(wts)
            owner = np.concatenate(own)
        else:
            offsets, weights, owner = np.zeros((0, 3)), np.zeros(0), np.zeros(0, np.int64)
        positions = centres[owner] + offsets
        out = cls(_wrap(positions, lengths, periodic), weights, owner, offsets)
        if skip is not None:
            skip = np.asarray(skip, dtype=bool)
            if skip.shape != (len(out),):
                raise ValueError(f"skip has shape {skip.shape}, expected ({len(out)},)")
            out = out.select(~skip)
        return out

    def select(self, keep: np.ndarray) -> MarkerSet:
        """A new set of the markers ``keep`` picks: a bool mask, or indices in the order
        wanted."""
        keep = np.asarray(keep)
        return MarkerSet(
            np.ascontiguousarray(self.positions[keep]),
            self.weights[keep].copy(),
            self.owner[keep].copy(),
            np.ascontiguousarray(self.offsets[keep]),
        )

    @classmethod
    def concatenate(cls, sets: list[MarkerSet]) -> MarkerSet:
        """One set holding the markers of ``sets`` in order."""
        return cls(
            np.ascontiguousarray(np.concatenate([s.positions for s in sets])),
            np.concatenate([s.weights for s in sets]),
            np.concatenate([s.owner for s in sets]),
            np.concatenate([s.offsets for s in sets]),
        )

    def rigid_velocity(self, velocity: np.ndarray, omega: np.ndarray) -> np.ndarray:
        """(M, 3) marker velocities ``V_l = u_p + omega_p x (X_l - x_p)`` of rigid spheres."""
        velocity = np.asarray(velocity, dtype=float).reshape(-1, 3)
        omega = np.asarray(omega, dtype=float).reshape(-1, 3)
        return velocity[self.owner] + np.cross(omega[self.owner], self.offsets)


class MarkerStencils:
    """The interpolation/spreading stencils of a marker set, computed once for many sweeps.

    Six 1-D stencils per marker (face and centre staggering along each axis) serve the three
    velocity components (see ``saltation_cli/kernels/ibm/stencils.py``), with the x-slab sort of the
    deterministic parallel spreading. Build once per set of positions; markers that move
    (e.g. those of mobile spheres, stored after the fixed ones) are refreshed with
    :meth:`update`. :func:`direct_forcing` takes it as ``stencils``.

    Parameters
    ----------
    grid : the :class:`~saltation_cli.domain.Domain` of the velocity (a periodic axis needs
        :func:`~saltation_cli.domain.ghosts_for_kernel` ghost layers); positions : (M, 3)
        marker positions; kernel_id : delta kernel id
        (``saltation_cli.kernels.delta.KERNELS``). On one process (``grid.comm`` None,
        no ``lengths``) the periodic axes' indices are wrapped into the unknowns
        (``wrap``): the stencils read and write no periodic ghost, and
        :func:`direct_forcing` does no periodic halo work; a rank's block keeps them in
        its ghosts, which the distributed halo exchanges.
    halo : the halo the forcing fills and accumulates with (default ``Halo(grid)``; a
        rank's block takes the distributed one).
    lengths : the lengths of the stencils' periodic axes (default the grid's). A rank's
        block gives its markers in block coordinates and a split axis its own length:
        markers inside the block are not wrapped, and their stencils reach into the
        ghosts unclipped, as across a periodic face.
    known, first : stencils whose first ``first`` markers are these' first ones (at the
        same positions): their rows are kept, the others computed. These stencils take
        over ``known``'s arrays when they have room (``known`` is then not to be used).
    """

    def __init__(
        self,
        grid: Domain,
        positions: np.ndarray,
        kernel_id: int,
        *,
        halo: Halo | None = None,
        lengths=None,
        known: MarkerStencils | None = None,
        first: int = 0,
    ) -> None:
        self.kernel_id = int(kernel_id)
        need = ghost_layers(self.kernel_id)
        if any(grid.periodic) and grid.ghosts < need:
            raise ValueError(
                f"the immersed boundaries on a periodic axis need {need} ghost layers,"
                f" the domain has {grid.ghosts}"
            )
        self.ghosts = int(grid.ghosts)
        self.halo = Halo(grid) if halo is None else halo  # built once: runs every stage
        self.grid_shape = tuple(int(n) for n in grid.shape)
        self._cells_x = int(grid.cells[0])
        self.inv_h = 1.0 / np.asarray(grid.spacing, dtype=float)
        self.periodic = np.asarray(grid.periodic, dtype=np.bool_)
        #: the periodic axes whose stencil indices are wrapped into the unknowns
        self.wrap = self.periodic & (grid.comm is None and lengths is None)
        self.lengths = np.asarray(grid.lengths if lengths is None else lengths, dtype=float)
        self._shape = np.asarray(self.grid_shape, dtype=np.int64)
        m = len(positions)
        w = stencil_width(self.kernel_id)
        if known is not None and known._capacity >= m and known.idx.shape[2] == w:
            # the known markers' rows stay where they are (nothing copied)
            self._capacity, buffers = known._capacity, known._buffers
        else:
            # a set that changes size every step (a rank's share of the moving markers)
            # gets room to grow
            self._capacity = m if known is None else m + m // 8 + 64
            c = self._capacity
            buffers = (
                np.zeros((c, 6, w), np.uint32),
                np.zeros((c, 6, w)),
                np.zeros((c, 6), np.uint8),  # points per row (<= 6)
                np.empty((c, 3)),  # the sweeps' marker forces (scratch)
            )
            if known is not None:
                for new, old in zip(buffers[:3], (known.idx, known.wts, known.cnt), strict=True):
                    new[:first] = old[:first]
        self._buffers = buffers
        self.idx, self.wts, self.cnt, self.slip_force = (b[:m] for b in buffers)
        self.order = np.arange(m, dtype=np.int64)
        self.start = np.zeros(max(2, self.grid_shape[0] + 1), np.int64)
        self.nslab = 1
        self.update(positions, 0 if known is None else first)

    def __len__(self) -> int:
        return len(self.cnt)

    def update(self, positions: np.ndarray, first: int = 0) -> None:
        """Recompute the stencils of the markers ``first:`` from ``positions`` (the full
        (M, 3) array) and the slab sort of all markers."""
        pos = np.ascontiguousarray(positions, dtype=float)
        if pos.shape != (len(self), 3):
            raise ValueError(f"positions shaped {pos.shape}, expected ({len(self)}, 3)")
        args = (pos, self.inv_h, self.kernel_id, self.periodic, self.lengths)
        if first < len(self):
            build_stencils(
                pos, self.inv_h, self.kernel_id, self.periodic, self.wrap, self.lengths,
                self._shape, self.ghosts, self.idx, self.wts, self.cnt, int(first),
            )  # fmt: skip
        # the slabs are laid out on the one-ghost layout's n + 2 stored x indices
        # the markers in storage order per slab: see forcing_order
        self.nslab = int(stencil_slabs(*args, self._cells_x + 2, self.order, self.start, False))
        #: the stored y rows the stencils reach (the forcing's halo band)
        self.band = tuple(int(j) for j in stencil_band(self.idx, self.cnt))


class ForcingResult(NamedTuple):
    """Outcome of :func:`direct_forcing`.

    max_slip : max_l |V_l - U_l| after the last sweep (Euclidean norm over components).
    history : (sweeps done + 1,) max slip before the first sweep (index 0) and after each
        sweep s (index s); ``history[-1] == max_slip``. With ``measure_last=False`` the
        slip after the last sweep is not measured: history then ends with the slip before
        it (one entry fewer) and max_slip is that value.
    marker_force : (M, 3) the marker forces F_l [m/s^2] summed over the sweeps.
    sweeps_done : the number of forcing sweeps done.
    """

    max_slip: float
    history: np.ndarray
    marker_force: np.ndarray
    sweeps_done: int = 0


def direct_forcing(
    vel: np.ndarray,
    grid,
    markers: MarkerSet,
    marker_velocity: np.ndarray,
    dt: float,
    sweeps: int,
    kernel_id: int,
    force_out: np.ndarray | None = None,
    tolerance: float = 0.0,
    *,
    stencils: MarkerStencils | None = None,
    measure_last: bool = True,
    full_halo: bool = True,
) -> ForcingResult:
    r"""Iterative (multi-)direct forcing of the velocity at the markers, in place.

    Each sweep :math:`s = 1..K` and each component :math:`c` does (Uhlmann 2005, made
    iterative as in Breugem 2012 and the multi-direct forcing of Kempe & Fröhlich 2012):

    .. math::

        U_{l,c} &= \sum_{\mathbf{x}} u_c(\mathbf{x})\,
                   \delta_h(\mathbf{x} - \mathbf{X}_l)\,\Delta x\,\Delta y\,\Delta z, \\
        F_{l,c} &= (V_{l,c} - U_{l,c}) / \Delta t, \\
        f_c(\mathbf{x}) &= \sum_l F_{l,c}\,\delta_h(\mathbf{x} - \mathbf{X}_l)\,\Delta V_l, \\
        u_c &\leftarrow u_c + \Delta t\, f_c, \qquad
        f^{\mathrm{tot}}_c \leftarrow f^{\mathrm{tot}}_c + f_c,

    with the wall ghosts refilled after every sweep. Neighbouring markers share grid
    points, so one sweep leaves a slip; the sweeps reduce it towards zero.

    With a fixed number of sweeps (no ``tolerance``) on one process, x periodic and
    x-slabs enough (:func:`_fusable`: 2 (4 K + 1) of them, 156 x-cells for K = 3), the
    sweeps run fused in a wavefront over the x-slabs
    (:mod:`~saltation_cli.kernels.ibm.pipeline`): every interpolation still sees every
    spreading of the sweep before and none of its own, so the result is the same to
    rounding (the spreadings of neighbouring slabs add in another order), while a slab's
    rows stay in cache through its sweeps (0.74x the sweeps' time on one thread, 0.83x on
    two, the ``bench ibm`` bed).

    Parameters
    ----------
    vel : (3, nx+2g, ny+2g, nz+2g) C-contiguous staggered velocity of ``grid`` (the
        predictor); updated in place, all ghosts refilled on return unless ``full_halo`` is
        False (then only the wall ghosts are, and the periodic ones are not valid; the
        projection fills them).
    grid : the :class:`~saltation_cli.domain.Domain` of ``vel``. Each sweep fills the wall
        ghosts and spreads into the velocity. Where the stencils keep a periodic axis in
        its ghosts (a rank's block: :class:`MarkerStencils`' ``wrap`` unset), each sweep
        also fills them (the interpolation reads the periodic images), spreads with them
        zeroed and adds what landed in them to their owners
        (:meth:`~saltation_cli.halo.Halo.accumulate`).
    markers : the markers (positions, weights dV_l).
    marker_velocity : (M, 3) the desired velocities V_l (e.g. ``markers.rigid_velocity``).
    dt : the time step (or sub-step) [s] the forcing acts over.
    sweeps : the number K of forcing sweeps (K = 0 only measures the slip), or the cap
        on them with a ``tolerance``.
    kernel_id : delta kernel id (``saltation_cli.kernels.delta.KERNELS``).
    force_out : None, or an array shaped like ``vel`` with zero periodic ghosts; the
        Eulerian force density :math:`\sum_s f_c` [m/s^2] is then ADDED into it (the
        periodic ghosts accumulated into their owners and left zero; on wall axes the
        clipped stencil may write ghost/wall entries, which the halo fill then overrides in
        ``vel``: keep markers a kernel half-width from walls).
    tolerance : stop before a sweep once the max slip is at or below this [m/s] (0: always
        do ``sweeps`` sweeps).
    stencils : the markers' :class:`MarkerStencils` (for these positions, this grid and
        kernel); None builds them for this call.
    measure_last : False skips the interpolation after the last sweep that only measures
        the remaining slip: ``max_slip`` is then the slip before the last sweep (which the
        sweeps normally reduce, so in practice an upper bound) and ``history`` has no entry
        after the last sweep. The forcing itself is the same.

    Returns
    -------
    ForcingResult
        ``(max_slip, history, marker_force)``; ``marker_force`` is what
        :func:`hydrodynamic_load` takes.

    References
    ----------
    M. Uhlmann, An immersed boundary method with direct forcing for the simulation of
    particulate flows, J. Comput. Phys. 209 (2005) 448-476.
    W.-P. Breugem, A second-order accurate immersed boundary method for fully resolved
    simulations of particle-laden flows, J. Comput. Phys. 231 (2012) 4469-4498.
    T. Kempe, J. Fröhlich, An improved immersed boundary method with direct forcing for the
    simulation of particle laden flows, J. Comput. Phys. 231 (2012) 3663-3684.
    """
    grid = Domain.of(grid)
    if vel.shape != (3, *grid.shape) or (force_out is not None and force_out.shape != vel.shape):
        raise ValueError("vel and force_out must be shaped (3, *grid.shape)")
    if not vel.flags.c_contiguous or (force_out is not None and not force_out.flags.c_contiguous):
        raise ValueError("vel and force_out must be C-contiguous (the kernels use flat views)")
    if dt <= 0.0 or sweeps < 0:
        raise ValueError("need dt > 0 and sweeps >= 0")
    pos = np.ascontiguousarray(markers.positions, dtype=float)
    dv = np.ascontiguousarray(markers.weights, dtype=float)
    m = len(dv)
    target = np.ascontiguousarray(marker_velocity, dtype=float).reshape(m, 3)
    if stencils is None:
        stencils = MarkerStencils(grid, pos, kernel_id)
    elif (
        len(stencils) != m
        or stencils.kernel_id != kernel_id
        or stencils.grid_shape != tuple(grid.shape)
    ):
        raise ValueError("stencils built for another marker set, grid or kernel")
    st = stencils
    f_l = st.slip_force
    marker_force = np.zeros((m, 3))
    chunk_max = np.zeros(max(1, -(-m // CHUNK)))
    history = np.empty(sweeps + 1)
    with_out = force_out is not None
    out = force_out if with_out else np.zeros((3, 1, 1, 1))
    inv_dt = 1.0 / dt

    halo = st.halo
    walls = tuple(a for a in range(3) if not grid.periodic[a])
    # the periodic ghosts' zeroing, reverse and refill around every spreading; none when
    # the stencils wrap every periodic axis (they then touch no periodic ghost)
    periodic = any(grid.periodic[a] and not st.wrap[a] for a in range(3))
    # after the first fill, only the rows the stencils reach change: the periodic
    # ghosts' zeroing, reverse and refill are limited to them (the same values); on
    # ranks, the rows of every rank's (a neighbour's exchange must match in shape)
    band = st.band
    if grid.comm is not None:
        band = (-int(grid.max_over_ranks(-band[0])), int(grid.max_over_ranks(band[1])))
    halo.fill_velocity(vel, (0, 1, 2) if periodic else walls)
    if _fusable(grid, st, sweeps, tolerance, measure_last, periodic):
        history, done = _fused_forcing(
            vel, grid, st, target, dv, dt, sweeps, measure_last, out, with_out, marker_force
        )
        halo.fill_velocity(vel, walls, walls_band=band)
        if full_halo:
            halo.fill_velocity(vel)
        return ForcingResult(float(history[-1]), history, marker_force, done)
    done = 0
    n = 0  # entries of history
    for s in range(sweeps + 1):
        if s == sweeps and not measure_last and s > 0:
            break
        # all three components at once (separate arrays: the same as one after the other)
        interpolate_slip(vel, st.idx, st.wts, st.cnt, target, inv_dt, f_l, chunk_max, st.order)
        # on the ranks of a distributed run: the largest slip of all (every rank stops
        # at the same sweep)
        history[s] = grid.max_over_ranks(float(chunk_max.max()) if m else 0.0)
        n = s + 1
        if s == sweeps or history[s] <= tolerance:
            break
        if periodic:  # the ghosts receive the increments of their owners
            halo.zero_periodic(vel, band)
        spread_stencils(
            f_l, dv, dt, st.idx, st.wts, st.cnt, st.inv_h, vel, out, with_out, marker_force,
            st.order, st.start, st.nslab,
        )  # fmt: skip
        done += 1
        if s + 1 < sweeps or measure_last:
            # the next interpolation reads every ghost (of the band; the walls' alone
            # with wrapped stencils)
            if periodic:
                halo.accumulate_fill(vel, band)
            else:  # the walls the spreading reached (the others' ghosts are as filled)
                halo.fill_velocity(vel, walls, walls_band=band)
        else:
            if periodic:
                halo.accumulate(vel, band)
            halo.fill_velocity(vel, walls, walls_band=band)
    if with_out and periodic:
        halo.accumulate(force_out, band)
    if full_halo:
        halo.fill_velocity(vel)
    history = history[:n]
    return ForcingResult(float(history[-1]), history, marker_force, done)


def _fusable(grid: Domain, st: MarkerStencils, sweeps, tolerance, measure_last, periodic):
    """True if :func:`direct_forcing` takes the fused sweeps
    (:mod:`~saltation_cli.kernels.ibm.pipeline`): a fixed number of sweeps (no tolerance:
    the stop after a sweep needs the slip of all markers before any spreads), x periodic
    and wrapped on one process (no periodic halo work between the sweeps), and slabs
    enough for two regions of the schedule."""
    stages = sweeps + (1 if measure_last else 0)
    return (
        sweeps > 0
        and tolerance <= 0.0
        and not periodic
        and grid.comm is None
        and bool(st.wrap[0])
        and fused_regions(st.nslab, stages) > 0
    )


def _fused_forcing(vel, grid, st, target, dv, dt, sweeps, measure_last, out, with_out, total):
    """The sweeps of :func:`direct_forcing` by :func:`~saltation_cli.kernels.ibm.pipeline.
    fused_sweeps`; returns (history, sweeps done) as the sweeps one after the other would:
    the history stops at the first sweep whose slip is zero (:func:`direct_forcing`'s stop
    at ``tolerance`` 0; the sweeps after it added zeros)."""
    stages = sweeps + (1 if measure_last else 0)
    ops, first, nreg = fused_schedule(st.nslab, sweeps, stages)
    walls = np.zeros((2, 4))
    sides = (st.halo.wall_sides(1, st.band), (True, True))
    for w, axis in enumerate((1, 2)):
        if not grid.periodic[axis]:
            low, high = st.halo.faces[2 * axis], st.halo.faces[2 * axis + 1]
            on = [1.0 if f else 0.0 for f in sides[w]]
            walls[w] = (on[0], on[1], WALL_ZERO_SIGNS[low], WALL_ZERO_SIGNS[high])
    smax = np.zeros((stages, st.nslab))
    fused_sweeps(
        vel, st.idx, st.wts, st.cnt, target, 1.0 / dt, st.slip_force, st.order, st.start,
        st.nslab, int(grid.cells[0]), slab_reach(st.kernel_id), int(grid.ghosts), walls, dv,
        dt, float(np.prod(st.inv_h)), out, with_out, total, ops, first, nreg, smax,
    )  # fmt: skip
    history = smax.max(axis=1)  # NaN if any slab's is
    stop = np.flatnonzero(history <= 0.0)
    if len(stop) and stop[0] < sweeps:
        return history[: stop[0] + 1].copy(), int(stop[0])
    return history, sweeps


def hydrodynamic_load(
    marker_force: np.ndarray,
    markers: MarkerSet,
    n_spheres: int,
    *,
    rho_f: float = 1.0,
) -> tuple[np.ndarray, np.ndarray]:
    r"""IBM force and torque of the fluid on each sphere.

    .. math::

        \mathbf{F}_p = -\rho_f \sum_{l \in p} \mathbf{F}_l\,\Delta V_l, \qquad
        \mathbf{T}_p = -\rho_f \sum_{l \in p} (\mathbf{X}_l - \mathbf{x}_p)
                       \times \mathbf{F}_l\,\Delta V_l,

    with :math:`\mathbf{F}_l` the marker forces summed over the sweeps
    (``ForcingResult.marker_force``; a marker impulse gives the impulses) and
    :math:`\mathbf{X}_l - \mathbf{x}_p` the markers' ``offsets`` (never wrapped, so no
    image question on periodic axes); summed by :func:`saltation_cli.kernels.coupling.
    marker_loads`. Sign: a fixed sphere in a flow along +x gets a force along +x.
    This is the IBM part only: the rate of change of the fluid momentum inside the particle
    (:math:`\rho_f\,\mathrm{d}/\mathrm{d}t \int_{V_p} \mathbf{u}\,\mathrm{d}V`, Uhlmann 2005
    eq. 19-20; Kempe & Fröhlich 2012) is the caller's to add.

    Returns
    -------
    force, torque : (n_spheres, 3) arrays [N] and [N m].
    """
    force = np.zeros((n_spheres, 3))
    torque = np.zeros((n_spheres, 3))
    marker_loads(
        np.ascontiguousarray(marker_force, dtype=float).reshape(-1, 3),
        markers.weights,
        markers.offsets,
        markers.owner,
        force,
        torque,
    )
    force *= -rho_f
    torque *= -rho_f
    return force, torque
