"""The discrete element method: contact loads, sub-stepping, velocity-Verlet integration.

Notes
-----
Soft spheres (Cundall & Strack 1979). Normal force from a law of
:data:`saltation_cli.particles.contact_laws.CONTACT_LAWS`; tangential force of the paper's
Eqs. (6)-(7): a spring :math:`F_t = -k_t \\xi - \\eta_t v_t` whose displacement
:math:`\\xi` is carried per contact pair across steps, turned into the current tangent
plane (magnitude kept), integrated with the tangential velocity of the contact point, and
capped by Coulomb, :math:`|F_t| \\le \\mu |F_n|` (while sliding the spring is reset to
match the cap, Luding 2008). :math:`k_t` is ``tangential_stiffness_ratio`` times the normal
stiffness :math:`dF_n/d\\delta` at the current overlap (the paper's :math:`k_t = k_p/10`),
:math:`\\eta_t = 2\\zeta\\sqrt{m^* k_t}` with the damping ratio :math:`\\zeta` of the dry
restitution of a linear oscillator. Translation and rotation by velocity Verlet
(kick-drift-kick), orientation quaternions by exact rotation over the step. The DEM step
resolves a head-on contact at ``impact_speed`` in at least ``steps_per_contact`` steps;
hydrodynamic loads are frozen over the sub-steps of one fluid step.

Optionally (``material.lubrication`` and a ``fluid_viscosity``) the contact force of a
sphere near, not in, contact includes the normal lubrication correction of Costa et al.
(2015), see :mod:`saltation_cli.kernels.lubrication`: the unresolved part of the squeeze
force below the gap ``lubrication_range`` x R, saturated below ``lubrication_roughness``
x R or, with ``lubrication_elastic_modulus``, below the larger elastohydrodynamic gap
where the film flattens the surfaces (Davis et al. 1986). It depends on the normal
velocity, so it is evaluated every sub-step with the velocity the damping sees (the
full-step velocity extrapolated from the half step). Pairs come from the Verlet lists:
their skin must reach ``lubrication_range`` x the largest radius (the default 0.1 D does
for equal spheres and ranges below 0.2), and they are rebuilt once a sphere has moved
half of the skin less that reach. The correction is integrated explicitly, so with it
the DEM step also keeps ``k h <= 0.25`` for the damping rate ``k = c / m^*`` of the
saturated force of the lightest sphere against its like and a wall (explicit stability
needs ``k h < 1``; in water this rarely binds with the default roughness, but it scales
as 1 / roughness: 1e-5 R makes the DEM step about 100 times shorter).

References
----------
Costa, P., Boersma, B. J., Westerweel, J. & Breugem, W.-P. 2015 Collision model for fully
resolved simulations of flows laden with finite-size particles. Phys. Rev. E 92, 053012.
"""

from __future__ import annotations

import math

import numpy as np

from saltation_cli.grid import PERIODIC
from saltation_cli.kernels.dem.integrate import substeps
from saltation_cli.kernels.dem.loads import contact_loads
from saltation_cli.kernels.dem.parameters import ContactParameters
from saltation_cli.kernels.images import image_capacity
from saltation_cli.kernels.lubrication import (
    elastic_compliance,
    lambda_pair_reference,
    lambda_wall_reference,
)
from saltation_cli.kernels.neighbours import build_neighbour_list
from saltation_cli.particles.contact_laws import CONTACT_LAWS, contact_duration
from saltation_cli.particles.material import ContactMaterial
from saltation_cli.state import ParticleState


def damping_ratio(restitution: float) -> float:
    """zeta with e = exp(-pi zeta / sqrt(1 - zeta^2)) (linear oscillator)."""
    if restitution >= 1.0:
        return 0.0
    ln = math.log(restitution)
    return -ln / math.sqrt(math.pi**2 + ln * ln)


class DEM:
    """Advance a :class:`ParticleState` under contact, external loads and nothing else.

    Parameters
    ----------
    lengths : box (Lx, Ly, Lz) [m].
    faces : six face codes; every non-periodic face is a rigid wall for the spheres.
    material : the contact parameters, a
        :class:`~saltation_cli.particles.material.ContactMaterial` (an object with the
        attribute names of ``[particles.material]`` is read into one).
    impact_speed : the largest relative speed of a contact that must be resolved [m/s].
    steps_per_contact : sub-steps per contact duration (>= 20; 40 keeps elastic impacts
        energy-conserving to 1e-4).
    skin : extra reach of the neighbour lists [m] (default 0.1 x the smallest diameter).
        With lubrication it must be at least ``lubrication_range`` x the largest radius.
    fluid_viscosity : the fluid's dynamic viscosity mu [Pa s], for the lubrication
        correction; required when ``material.lubrication`` is true, unused otherwise.
        (``material.lubrication_range`` and ``material.lubrication_roughness`` give
        eps_delta and eps_sigma; 0.05 and 0.001 when the material lacks them.)

    Raises
    ------
    ValueError
        ``material.lubrication`` without a (non-negative) ``fluid_viscosity``, a roughness
        not below the range, or (at the first step) a skin shorter than the lubrication
        range.
    """

    def __init__(
        self,
        lengths: tuple[float, float, float],
        faces: tuple[int, ...],
        material,
        *,
        impact_speed: float,
        steps_per_contact: int = 40,
        skin: float | None = None,
        fluid_viscosity: float | None = None,
    ) -> None:
        self.lengths = np.asarray(lengths, dtype=np.float64)
        self.periodic = np.array([faces[2 * a] == PERIODIC for a in range(3)])
        walls = [(a, side) for a in range(3) if not self.periodic[a] for side in (0, 1)]
        self.walls = np.array(walls, dtype=np.int64).reshape(-1, 2)
        material = ContactMaterial.from_config(material)
        self.material = material
        law = CONTACT_LAWS[material.contact_law]
        self.law_id = law.law_id
        self.params = law.parameters(material)
        self.kt_ratio = float(material.tangential_stiffness_ratio)
        self.mu = float(material.friction)
        self.zeta_t = damping_ratio(float(material.restitution))
        self.impact_speed = float(impact_speed)
        self.steps_per_contact = int(steps_per_contact)
        self.skin = skin
        self.lubrication = bool(material.lubrication)
        self.lub_eps_out = float(material.lubrication_range)
        self.lub_eps_in = float(material.lubrication_roughness)
        self.lub_mu = 0.0  # 0: no lubrication correction
        modulus = material.lubrication_elastic_modulus
        # 4 theta of Davis et al.'s elastic cut-off (0: the roughness alone)
        self.lub_compliance = (
            0.0 if modulus is None else elastic_compliance(modulus, material.poisson_ratio)
        )
        if self.lubrication:
            if fluid_viscosity is None:
                raise ValueError(
                    "particles.material.lubrication needs the fluid's dynamic viscosity"
                    " (DEM(..., fluid_viscosity=mu))"
                )
            if not fluid_viscosity >= 0.0:
                raise ValueError(f"fluid_viscosity must be >= 0 Pa s, got {fluid_viscosity}")
            if not 0.0 < self.lub_eps_in < self.lub_eps_out:
                raise ValueError(
                    "need 0 < lubrication_roughness < lubrication_range; got"
                    f" {self.lub_eps_in:g} and {self.lub_eps_out:g}"
                )
            self.lub_mu = float(fluid_viscosity)
        #: the contact parameters as the kernels take them (one record, built once)
        self.contact = ContactParameters.of(
            self.law_id, self.params, self.kt_ratio, self.zeta_t, self.mu, self.lub_mu,
            self.lub_eps_in, self.lub_eps_out, self.lub_compliance,
        )  # fmt: skip
        self._cap = 32
        self._nbr = np.zeros((0, self._cap), np.int64)
        self._count = np.zeros(0, np.int64)
        self._moved = np.zeros(0)
        self._origin = np.zeros(0, np.int64)  # the lists' periodic images (neighbours.py)
        self._offset = np.zeros((0, 3))
        self._fresh = False  # whether the lists match the positions (see invalidate)

    def invalidate(self) -> None:
        """Say that positions or the sphere set changed outside ``advance``: the next step
        rebuilds the neighbour lists (they are sorted, so when they are rebuilt never
        changes a result)."""
        self._fresh = False

    def _ensure_lists(self, state: ParticleState) -> None:
        if self.lub_mu > 0.0 and len(state):
            reach = self.lub_eps_out * float(state.radius.max())
            if self._skin(state) < reach:
                raise ValueError(
                    f"the neighbour-list skin {self._skin(state):g} m is shorter than the"
                    f" lubrication reach lubrication_range x R_max = {reach:g} m"
                )
        if not self._fresh or self._nbr.shape[0] != len(state):
            self._moved = np.zeros(len(state))
            self._rebuild(state, self._moved)
            self._fresh = True

    # -- time step ------------------------------------------------------------------------
    def time_step(self, state: ParticleState) -> float:
        """The DEM step: the shortest head-on contact duration over ``steps_per_contact``.

        Checked for the lightest sphere against its like and against a wall. With the
        lubrication correction also no longer than 0.25 / k, k the damping rate of the
        saturated lubrication force of that sphere against its like and a wall.
        """
        i = int(np.argmin(state.mass))
        r, m = float(state.radius[i]), float(state.mass[i])
        pair = contact_duration(self.law_id, self.params, r, r, 0.5 * m, self.impact_speed)
        wall = contact_duration(self.law_id, self.params, r, 0.0, m, self.impact_speed)
        # one step more than asked: a contact then spans at least steps_per_contact steps
        dt = min(pair, wall) / (self.steps_per_contact + 1)
        if self.lub_mu > 0.0:
            eps_in, eps_out = self.lub_eps_in, self.lub_eps_out
            c = 6.0 * math.pi * self.lub_mu * r
            lam_p = float(lambda_pair_reference(eps_in) - lambda_pair_reference(eps_out))
            lam_w = float(lambda_wall_reference(eps_in) - lambda_wall_reference(eps_out))
            rate = max(c * lam_p / (0.5 * m), c * lam_w / m)
            dt = min(dt, 0.25 / rate)
        return dt

    # -- neighbour lists ------------------------------------------------------------------
    def _skin(self, state: ParticleState) -> float:
        return self.skin if self.skin is not None else 0.1 * float(state.diameter.min())

    def _rebuild(self, state: ParticleState, moved: np.ndarray) -> None:
        n = len(state)
        if self._nbr.shape[0] != n:
            self._nbr = np.zeros((n, self._cap), np.int64)
            self._count = np.zeros(n, np.int64)
            cap = image_capacity(n, self.periodic)
            self._origin = np.zeros(cap, np.int64)
            self._offset = np.zeros((cap, 3))
        while True:
            worst, _ = build_neighbour_list(
                state.position,
                state.radius,
                state.fixed,
                self.lengths,
                self.periodic,
                self._skin(state),
                self._nbr,
                self._count,
                self._origin,
                self._offset,
            )
            if worst + 8 <= self._cap:  # room for the rebuilds inside the sub-steps
                break
            self._cap = int(worst) + 16
            self._nbr = np.zeros((n, self._cap), np.int64)
        moved[:] = 0.0

    # -- loads ----------------------------------------------------------------------------
    def _loads(self, state, dt, old_p, old_s, new_p, new_s, vel=None, omega=None) -> None:
        overflow = contact_loads(
            state.position,
            state.velocity if vel is None else vel,
            state.omega if omega is None else omega,
            state.radius,
            state.mass,
            state.fixed,
            self._nbr,
            self._count,
            self._origin,
            self._offset,
            self.lengths,
            self.walls,
            self.contact,
            dt,
            old_p,
            old_s,
            new_p,
            new_s,
            state.contact_force,
            state.contact_torque,
        )
        if overflow:
            raise RuntimeError(f"{overflow} spheres have more contacts than history slots")

    def initialize(self, state: ParticleState) -> None:
        """Contact loads of a fresh state (springs start at zero), before the first step."""
        self.invalidate()
        self._ensure_lists(state)
        new_p = np.empty_like(state.contact_partner)
        new_s = np.empty_like(state.contact_spring)
        self._loads(state, 0.0, state.contact_partner, state.contact_spring, new_p, new_s)
        state.contact_partner[...] = new_p
        state.contact_spring[...] = new_s

    # -- the step -------------------------------------------------------------------------
    def advance(
        self,
        state: ParticleState,
        ext_force: np.ndarray,
        ext_torque: np.ndarray,
        dt_outer: float,
        dt_dem: float | None = None,
    ) -> int:
        """Advance by ``dt_outer`` [s] in equal sub-steps no longer than the DEM step,
        with ``ext_force``/``ext_torque`` (N, 3) held fixed; return the sub-step count."""
        if dt_dem is None:
            dt_dem = self.time_step(state)
        n_sub = max(1, math.ceil(dt_outer / dt_dem * (1.0 - 1e-12)))
        h = dt_outer / n_sub
        self._ensure_lists(state)
        buffers = (
            np.empty_like(state.contact_partner),
            np.empty_like(state.contact_spring),
            np.empty_like(state.velocity),
            np.empty_like(state.omega),
        )
        code = substeps(
            n_sub,
            h,
            state.position,
            state.velocity,
            state.omega,
            state.quaternion,
            state.radius,
            state.mass,
            state.inertia,
            state.fixed,
            self.lengths,
            self.periodic,
            self.walls,
            self.contact,
            np.ascontiguousarray(ext_force, dtype=np.float64),
            np.ascontiguousarray(ext_torque, dtype=np.float64),
            state.contact_force,
            state.contact_torque,
            state.contact_partner,
            state.contact_spring,
            *buffers,
            self._nbr,
            self._count,
            self._origin,
            self._offset,
            self._moved,
            self._skin(state),
        )
        if code == -1:
            raise RuntimeError("a neighbour list overflowed: spheres packed beyond reason")
        if code == -2:
            raise RuntimeError("a sphere has more contacts than history slots")
        return n_sub
