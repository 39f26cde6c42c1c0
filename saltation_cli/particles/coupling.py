"""Four-way coupling of resolved spheres and fluid: IBM forcing, Newton-Euler, DEM.

One fluid step of length dt does, in this order:

1. the fluid step (AB2 or RK3), during which the time scheme calls
   :meth:`ImmersedSpheres.force` on every predictor: iterative direct forcing towards the
   rigid-body velocity of the markers at the start of the step, the marker impulses summed;
2. :meth:`ImmersedSpheres.after_fluid_step`: the hydrodynamic load on each sphere from the
   summed IBM impulse plus the inner-fluid correction, buoyancy, then the DEM sub-steps with
   these loads frozen (contacts, walls, lubrication), and the markers moved.

Notes
-----
Newton-Euler with the inner-fluid correction (Kempe & Fröhlich 2012, Eqs. 12-13; Uhlmann
2005, Eqs. 19-20; gravity acts on the particle only, the fluid's hydrostatic part being
absorbed in the pressure):

.. math::
    m_p \\frac{d\\mathbf{u}_p}{dt} = -\\rho_f \\sum_l \\mathbf{F}_l \\Delta V_l
        + \\rho_f \\frac{d}{dt}\\int_{V_p} \\mathbf{u}\\,dV + (\\rho_p - \\rho_f) V_p \\mathbf{g}
        + \\mathbf{F}_c,\\qquad
    I_p \\frac{d\\boldsymbol{\\omega}_p}{dt} = -\\rho_f \\sum_l \\mathbf{r}_l \\times
        \\mathbf{F}_l \\Delta V_l + \\rho_f \\frac{d}{dt}\\int_{V_p} \\mathbf{r} \\times
        \\mathbf{u}\\,dV + \\mathbf{T}_c.

Discretely, over the step :math:`n \\to n+1` the IBM impulse is
:math:`-\\rho_f \\sum_k \\delta t_k \\sum_l \\mathbf{F}^k_l \\Delta V_l` (stages k) and the
inner-fluid impulse :math:`\\rho_f (J^{n+1} - J^n)` with :math:`J^{n+1} = \\int \\alpha(
\\mathbf{x}_p^n)\\,\\mathbf{u}^{n+1} dV`: the integral of the new field over the sphere
where the forcing held it (solid fraction :math:`\\alpha` of each face's control volume).
Both are exactly the momentum the fluid gives up, so the total
:math:`\\rho_f \\sum \\mathbf{u}\\,dV - \\rho_f J^n + \\sum_p m_p \\mathbf{u}_p` of a
periodic box without external force is constant to round-off. The markers, their target
velocities and the integration volume are those of the start of the step, also within the
RK3 stages (the coupling is explicit, first order in time at the interface).

References
----------
T. Kempe, J. Fröhlich, An improved immersed boundary method with direct forcing for the
simulation of particle laden flows, J. Comput. Phys. 231 (2012) 3663-3684.
M. Uhlmann, J. Comput. Phys. 209 (2005) 448-476.
"""

from __future__ import annotations

import numpy as np

from saltation_cli.domain import Domain
from saltation_cli.grid import NO_SLIP, StaggeredGrid
from saltation_cli.kernels.coupling import inner_integrals
from saltation_cli.kernels.delta import KERNELS
from saltation_cli.kernels.ibm.stencils import refresh_markers
from saltation_cli.kernels.images import copies_of
from saltation_cli.particles.ibm import (
    MarkerSet,
    MarkerStencils,
    direct_forcing,
    forcing_order,
    ghost_layers,
    hydrodynamic_load,
)
from saltation_cli.particles.markers import buried_mask
from saltation_cli.state import ParticleState

#: :meth:`ImmersedSpheres.refresh` lays the mobile markers out anew once more than this
#: share of the mobile spheres is a diameter away from where they were laid out
RELAYOUT_SHARE = 1.0 / 16.0


def inner_fluid_integrals(vel, ghosts, spheres, centres, radii, h, lengths, periodic):
    """(sum alpha u dV, sum alpha r x u dV) over each sphere ``spheres[q]``, (len, 3) each:
    :func:`~saltation_cli.kernels.coupling.inner_integrals` over the spheres and their
    periodic images (the particle set's halo; reach r + 2 h, the margin of the kernel's
    loops)."""
    n = len(spheres)
    lin = np.zeros((n, 3))
    ang = np.zeros_like(lin)
    if n:
        spheres = np.asarray(spheres, dtype=np.int64)
        h = np.asarray(h, dtype=float)
        reach = np.asarray(radii, dtype=float)[spheres] + 2.0 * float(h.max())
        first, offset = copies_of(centres, spheres, reach, lengths, periodic)
        inner_integrals(vel, ghosts, spheres, centres, radii, h, first, offset, lin, ang)
    return lin, ang


def checked_kernel(spacing, kernel: str) -> tuple[np.ndarray, int]:
    """(the cell sides as an array, the delta kernel's id) of a coupling on a grid of
    ``spacing`` with the kernel named ``kernel``; a ValueError unless the sides are equal
    (the markers are laid out for one dx) and the kernel is known."""
    h = np.asarray(spacing, dtype=float)
    if np.ptp(h) > 1e-6 * h.max():
        raise ValueError(f"the immersed boundaries need equal cell sides, got {tuple(h)}")
    if kernel not in KERNELS:
        raise ValueError(f"unknown delta kernel {kernel!r}; known: {sorted(KERNELS)}")
    return h, KERNELS[kernel]


class ImmersedSpheres:
    """The spheres as the fluid solver's immersed boundaries, and their motion.

    Parameters
    ----------
    grid : the fluid's :class:`~saltation_cli.domain.Domain` (uniform spacing: the markers
        are laid out for one dx; a periodic axis needs the immersed boundaries' ghost
        layers, ``domain.ghosts_for_kernel``), or a grid (its domain with those layers).
    particles : the spheres; ``fixed`` ones are forced to rest and never move.
    dem : a :class:`~saltation_cli.particles.dem.DEM` for the mobile spheres (None when all
        are fixed).
    rho_f : fluid density [kg/m^3]; gravity : (3,) [m/s^2], acting on the particles.
    kernel : a key of :data:`saltation_cli.kernels.delta.KERNELS`.
    sweeps : forcing sweeps per predictor (the cap when ``slip_tolerance`` is given).
    slip_tolerance : stop sweeping once the max marker slip is below this [m/s].
    retraction : inward marker retraction [cells]; markers_per_sphere : None = Uhlmann's.
    skip_buried : drop markers of fixed spheres that lie inside another fixed sphere or
        below a no-slip bed wall at y = 0 (they force fluid that is solid anyway).
    """

    def __init__(
        self,
        grid: StaggeredGrid,
        particles: ParticleState,
        dem=None,
        *,
        rho_f: float,
        gravity=(0.0, 0.0, 0.0),
        kernel: str = "roma3",
        sweeps: int = 3,
        slip_tolerance: float | None = None,
        retraction: float = 0.0,
        markers_per_sphere: int | None = None,
        skip_buried: bool = True,
    ) -> None:
        h, kernel_id = checked_kernel(grid.spacing, kernel)
        grid = Domain.of(grid, ghosts=ghost_layers(kernel_id))
        self.grid = grid
        self.particles = particles
        self.dem = dem
        self.rho_f = float(rho_f)
        self.gravity = np.asarray(gravity, dtype=float)
        self.kernel_id = KERNELS[kernel]
        self.sweeps = int(sweeps)
        self.tolerance = 0.0 if slip_tolerance is None else float(slip_tolerance)
        self.h = h
        self.lengths = np.asarray(grid.lengths, dtype=float)
        self.periodic = np.asarray(grid.periodic, dtype=np.bool_)
        self.fixed_idx = np.flatnonzero(particles.fixed)
        self.mobile_idx = np.flatnonzero(~particles.fixed).astype(np.int64)
        if len(self.mobile_idx) and dem is None:
            raise ValueError("mobile spheres need a DEM")
        span = float(particles.diameter.max(initial=0.0)) / h + 4.0
        if np.any(self.periodic & (np.asarray(grid.cells) < span)):
            raise ValueError("a periodic axis is shorter than a sphere plus 4 cells")
        self._wall_y = 0.0 if grid.faces[2] == NO_SLIP else None  # a no-slip bed at y = 0
        self._marker_options = {"retraction": retraction, "count": markers_per_sphere}
        sets = [
            self._marker_set(self.fixed_idx, skip_buried),
            self._marker_set(self.mobile_idx, False),
        ]
        self.n_fixed_markers = len(sets[0])
        self.markers = MarkerSet.concatenate(sets)
        # the positions the markers were laid out and sorted at (a checkpoint keeps them,
        # so that a coupling rebuilt from it has the same marker order)
        self.layout = particles.position.copy()
        self._target = np.zeros((len(self.markers), 3))
        self._impulse = np.zeros((len(self.markers), 3))
        n_mob = len(self.mobile_idx)
        self._inner_lin = np.zeros((n_mob, 3))
        self._inner_ang = np.zeros((n_mob, 3))
        self.max_slip = 0.0
        self.sweeps_done = 0
        # the stencils of all markers; those of the fixed spheres (first) never change
        self._stencils = MarkerStencils(grid, self.markers.positions, self.kernel_id)
        self.refresh()

    # -- marker bookkeeping --------------------------------------------------------------
    def _marker_set(self, idx: np.ndarray, skip: bool) -> MarkerSet:
        """The markers of the spheres ``idx`` at their current positions (the buried ones
        dropped when ``skip``), stored in the order the forcing visits them
        (:func:`~saltation_cli.particles.ibm.forcing_order`), so that it reads them in
        sequence."""
        pos, rad = self.particles.position, self.particles.radius
        ms = MarkerSet.from_spheres(
            pos[idx],
            rad[idx],
            float(self.h[0]),
            lengths=self.lengths,
            periodic=self.periodic,
            **self._marker_options,
        )
        if skip and len(idx):
            buried = buried_mask(
                pos[idx],
                rad[idx],
                pos[idx][ms.owner] + ms.offsets,
                ms.owner,
                self._wall_y,
                tuple(bool(p) for p in self.periodic),
                self.lengths,
            )
            ms = ms.select(~buried)
        ms.owner = idx[ms.owner].astype(np.int64)
        return ms.select(forcing_order(self.grid, ms.positions, self.kernel_id))

    def displaced_share(self) -> float:
        """The share of the mobile spheres more than a diameter (the nearest periodic image)
        from where their markers were laid out (``layout``)."""
        mob = self.mobile_idx
        if not len(mob):
            return 0.0
        d = self.particles.position[mob] - self.layout[mob]
        d -= np.where(self.periodic, self.lengths * np.round(d / self.lengths), 0.0)
        far = np.einsum("ij,ij->i", d, d) > self.particles.diameter[mob] ** 2
        return float(far.mean())

    def relayout(self) -> None:
        """Lay the mobile spheres' markers out anew at their current positions, sorted by
        cell, as a coupling built here would (:func:`~saltation_cli.model.couple` from a
        checkpoint's ``layout``): the markers are stored in the order the forcing visits
        them again. The fixed spheres' markers and their stencils stay as they are; the
        mobile ones' rows of the stencil arrays are rewritten by the refresh."""
        fixed = self.markers.select(np.arange(self.n_fixed_markers))
        self.markers = MarkerSet.concatenate([fixed, self._marker_set(self.mobile_idx, False)])
        self.layout = self.particles.position.copy()
        # the same number of mobile markers: their stencil rows are all rewritten here
        self._refresh_markers()

    def refresh(self) -> None:
        """Move the mobile spheres' markers to the spheres' current positions: positions,
        rigid-body velocities and stencils; first laid out anew (:meth:`relayout`) once
        more than ``RELAYOUT_SHARE`` of the mobile spheres have moved a diameter from
        where they were laid out. The storage order then follows the order the forcing
        visits the markers in (by cell) again: far from it, the markers' rows are read out
        of sequence and the forcing was up to twice as slow. The rule depends only on the
        positions and the layout, which a checkpoint keeps, so a restart lays them out
        alike."""
        if self.n_fixed_markers == len(self.markers):
            return
        if self.displaced_share() > RELAYOUT_SHARE:
            self.relayout()
        else:
            self._refresh_markers()

    def _refresh_markers(self) -> None:
        nf = self.n_fixed_markers
        ms = self.markers
        p = self.particles
        st = self._stencils
        refresh_markers(
            p.position, p.velocity, p.omega, ms.owner, ms.offsets, nf, st.inv_h,
            self.kernel_id, st.periodic, st.wrap, st.lengths, st._shape, st.ghosts, ms.positions,
            self._target, st.idx, st.wts, st.cnt,
        )  # fmt: skip
        st.update(ms.positions, len(ms))  # the slab sort only

    def _inner(self, vel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p = self.particles
        return inner_fluid_integrals(
            vel, self._stencils.ghosts, self.mobile_idx, p.position, p.radius, self.h,
            self.lengths, self.periodic,
        )  # fmt: skip

    def start(self, vel: np.ndarray) -> None:
        """Take the inner-fluid integrals of the initial field (call before the first step)."""
        self._inner_lin, self._inner_ang = self._inner(vel)
        if self.dem is not None:
            self.dem.initialize(self.particles)

    def saved_state(self) -> dict[str, np.ndarray]:
        """What a checkpoint keeps of the coupling: the inner-fluid integrals of the last
        step (J^n, the next step's loads need them) and the marker layout positions."""
        return {"inner_lin": self._inner_lin, "inner_ang": self._inner_ang, "layout": self.layout}

    def restore_state(self, arrays: dict[str, np.ndarray]) -> None:
        """Take back :meth:`saved_state` (after :meth:`start`, which recomputes J)."""
        self._inner_lin = np.array(arrays["inner_lin"], dtype=float)
        self._inner_ang = np.array(arrays["inner_ang"], dtype=float)

    @property
    def inner_momentum(self) -> np.ndarray:
        """(mobile, 3) rho_f J: the fluid momentum counted inside each mobile sphere [kg m/s]."""
        return self.rho_f * self._inner_lin

    # -- the hooks ---------------------------------------------------------------------------
    def force(self, vel: np.ndarray, dt: float) -> None:
        """Direct forcing of the predictor ``vel`` over ``dt`` (the fluid solver's hook)."""
        res = direct_forcing(
            vel,
            self.grid,
            self.markers,
            self._target,
            dt,
            self.sweeps,
            self.kernel_id,
            None,
            self.tolerance,
            stencils=self._stencils,
            measure_last=False,
            full_halo=False,  # the projection needs no periodic ghosts; the next rhs fills
        )
        impulse = np.multiply(res.marker_force, dt, out=res.marker_force)  # no temporary
        self._impulse += impulse
        self.max_slip = res.max_slip  # the slip before the last sweep (measure_last=False)
        self.sweeps_done = res.sweeps_done

    def after_fluid_step(self, vel: np.ndarray, dt: float) -> int:
        """Hydrodynamic loads of the step just taken, then the particles' motion over ``dt``.

        Fills ``particles.hydro_force``/``hydro_torque``; returns the DEM sub-step count.
        """
        p = self.particles
        # the impulses of the step's sweeps over dt: the mean IBM force of the step
        force, torque = hydrodynamic_load(
            self._impulse, self.markers, len(p), rho_f=self.rho_f / dt
        )
        self._impulse[...] = 0.0
        mob = self.mobile_idx
        if len(mob):
            lin, ang = self._inner(vel)
            force[mob] += self.rho_f * (lin - self._inner_lin) / dt
            torque[mob] += self.rho_f * (ang - self._inner_ang) / dt
            self._inner_lin, self._inner_ang = lin, ang
        p.hydro_force[...] = force
        p.hydro_torque[...] = torque
        if not len(mob):
            return 0
        submerged = p.mass[mob] * (1.0 - self.rho_f / p.density[mob])  # (rho_p - rho_f) V
        force[mob] += submerged[:, None] * self.gravity
        substeps = self.dem.advance(p, force, torque, dt)
        self.refresh()
        return substeps
