r"""The bed generator: rain spheres into the box, settle them with the DEM, water-work the bed.

Notes
-----
Three stages (:func:`generate_bed`), every one deterministic for a given seed:

1. **Rain.** ``deposit_count`` spheres of the material diameter are placed without overlap
   by random sequential addition in a column above the bed wall: candidate centres are
   drawn uniformly from ``numpy.random.default_rng(seed)`` and kept when they clear every
   sphere placed before (a cell list finds the neighbours). The column starts 0.05 D
   above the wall and is tall enough to hold the deposit at solid fraction
   :data:`RAIN_SOLID_FRACTION`. The DEM of the generator uses a box as tall as the column
   needs (the top face is never reached), so the case box need not hold the deposit.
2. **Settle.** The spheres fall under gravity with the DEM of
   :mod:`saltation_cli.particles.dem`, with the case's contact law and stiffness but a
   heavily damped *settling material*: restitution :data:`SETTLE_RESTITUTION` (friction as
   given). A linear drag on translation and rotation, :math:`F = -c\,m\,v`,
   :math:`T = -c\,I\,\omega` at the rate :math:`c` = :data:`DRAG_RATE`
   :math:`\sqrt{g/D}` (as if the spheres settled through a viscous fluid, terminal speed
   :math:`\sqrt{g D} / 0.7`), takes out the energy of spheres that roll freely on the flat
   wall, which friction alone never stops. The DEM resolves a contact at the terminal
   speed in :data:`STEPS_PER_CONTACT` steps. Settling ends when the kinetic energy
   (translation and rotation) per sphere falls below ``settle_energy_tolerance``
   :math:`\times\, m g D` while every sphere touches something, or at the latest after
   the fall time of the column at the terminal speed plus :data:`SETTLE_TIMES`
   :math:`\sqrt{D/g}`.
3. **Water-work.** The most exposed spheres are removed until ``count`` spheres remain or
   the crest height :math:`k = \max(y + R)` is at or below ``crest_height``, then the bed
   re-settles for at most :data:`RESETTLE_TIMES` :math:`\sqrt{D/g}`. Only *free surface
   spheres* may go: no sphere rests on them (a contact whose partner centre lies higher by
   more than :data:`RESTING_ELEVATION` :math:`(R_i + R_j)`) and no sphere above covers
   their top point (a higher centre at horizontal distance below its radius). Their
   exposure is

   .. math:: E_i = \frac{1}{2}\,\frac{t_i - \bar t_i}{D} + \frac{t_i - k}{D}
             + \tfrac12\,[c_i < 3],

   with :math:`t_i = y_i + R_i` the top of the sphere, :math:`\bar t_i` the local crest
   envelope, the mean top of the free surface spheres within 2 D horizontally (the mean
   over all free surface spheres if none is that close), :math:`k` the target crest
   height and :math:`c_i` the coordination number (contacts within 2 %, walls included):
   a sphere held by fewer than three contacts is loose. The elevation term makes the
   crest target reachable (on the paper's box, 6355 spheres and k = 3 mm with the default
   deposit, the count stops the removal with the crest 0.08 D above its target), the
   protrusion term takes first the grains that stick out of their neighbourhood, the
   loose term those the flow would dislodge first. Removal runs in rounds: each round
   ranks the free surface spheres by exposure (ties: the higher top, then the lower
   index) and removes the best of them that lie more than 2 D apart horizontally, about a
   twentieth of the free surface spheres per round; the crest and count targets are
   checked after every single removal.

Contact histories start from zero after the water-working (the sphere indices change);
the re-settling lets the springs build up again.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from types import SimpleNamespace

import numpy as np
from numba import njit

from saltation_cli.bed.pairs import close_pairs
from saltation_cli.bed.sphere_file import SphereSet
from saltation_cli.bed.statistics import contact_pairs, wall_contacts
from saltation_cli.grid import PERIODIC
from saltation_cli.particles.dem import DEM
from saltation_cli.state import ParticleState

RAIN_SOLID_FRACTION = 0.3  # solid fraction of the rain column [-]
RAIN_GAP = 0.05  # the column starts this many D above the wall [-]
SETTLE_RESTITUTION = 0.3  # restitution of the settling material [-]
DRAG_RATE = 0.7  # settling drag rate in units of sqrt(g / D) [-]
SETTLE_TIMES = 60.0  # settling bound beyond the fall time, in sqrt(D / g) [-]
RESETTLE_TIMES = 20.0  # re-settling bound after water-working, in sqrt(D / g) [-]
STEPS_PER_CONTACT = 20  # DEM sub-steps per contact while settling [-]
RESTING_ELEVATION = 0.2  # j rests on i when y_j - y_i > this x (Ri + Rj) [-]
LOOSE_COORDINATION = 3  # fewer contacts than this: a loose sphere [-]
PROTRUSION_WEIGHT = 0.5  # weight of the protrusion term of the exposure [-]
ROUND_FRACTION = 1.0 / 20.0  # removals per round over the free surface spheres [-]

_MATERIAL_FIELDS = (
    "density",
    "diameter",
    "youngs_modulus",
    "poisson_ratio",
    "friction",
    "restitution",
    "contact_law",
    "penalty_factor",
    "tangential_stiffness_ratio",
    "linear_stiffness",
    "lubrication",
)

Progress = Callable[[str, float], None]


def settling_material(material) -> SimpleNamespace:
    """The material the generator settles with: ``material`` with restitution 0.3."""
    out = SimpleNamespace(**{f: getattr(material, f, None) for f in _MATERIAL_FIELDS})
    out.contact_law = str(out.contact_law)
    out.restitution = SETTLE_RESTITUTION
    out.lubrication = False
    return out


# -- rain ---------------------------------------------------------------------------------
@njit(cache=True)
def _rsa_place(cand, radius, lo, size, periodic, ncell, csize, head, nxt, out, count, target):
    """Random sequential addition of equal spheres: accept each candidate (in order) that
    clears all placed spheres; returns the new count. ``cand`` are unit-cube samples."""
    d2min = (2.0 * radius) ** 2
    for c in range(cand.shape[0]):
        if count >= target:
            break
        p = np.empty(3)
        cell = np.empty(3, np.int64)
        for a in range(3):
            p[a] = lo[a] + cand[c, a] * size[a]
            k = int((p[a] - lo[a]) / csize[a])
            cell[a] = min(max(k, 0), ncell[a] - 1)
        ok = True
        for di in range(-1, 2):
            if not ok:
                break
            for dj in range(-1, 2):
                if not ok:
                    break
                for dk in range(-1, 2):
                    q = np.empty(3, np.int64)
                    off = (di, dj, dk)
                    inside = True
                    for a in range(3):
                        q[a] = cell[a] + off[a]
                        if periodic[a]:
                            q[a] %= ncell[a]
                        elif q[a] < 0 or q[a] >= ncell[a]:
                            inside = False
                    if not inside:
                        continue
                    j = head[(q[0] * ncell[1] + q[1]) * ncell[2] + q[2]]
                    while j >= 0:
                        d2 = 0.0
                        for a in range(3):
                            dd = out[j, a] - p[a]
                            if periodic[a]:
                                dd -= size[a] * np.round(dd / size[a])
                            d2 += dd * dd
                        if d2 < d2min:
                            ok = False
                            break
                        j = nxt[j]
                    if not ok:
                        break
        if ok:
            for a in range(3):
                out[count, a] = p[a]
            flat = (cell[0] * ncell[1] + cell[1]) * ncell[2] + cell[2]
            nxt[count] = head[flat]
            head[flat] = count
            count += 1
    return count


def rain(
    n: int, diameter: float, lengths, periodic, rng: np.random.Generator
) -> tuple[np.ndarray, float]:
    """Place ``n`` non-overlapping spheres at random in a column above the wall y = 0.

    Returns the centres (n, 3) and the height of the column top [m].
    """
    radius = 0.5 * diameter
    lengths = np.asarray(lengths, dtype=np.float64)
    lo = np.zeros(3)
    size = lengths.copy()
    for a in (0, 2):
        if not periodic[a]:  # centres at least R from a wall
            lo[a], size[a] = radius, lengths[a] - diameter
    if size[0] <= 0 or size[2] <= 0:
        raise ValueError("the box is narrower than one sphere")
    volume = n * math.pi * diameter**3 / 6.0
    height = volume / (lengths[0] * lengths[2] * RAIN_SOLID_FRACTION)
    lo[1], size[1] = radius + RAIN_GAP * diameter, max(height, diameter)
    per = np.array([periodic[0], False, periodic[2]])
    ncell = np.maximum(1, (size / diameter).astype(np.int64))
    ncell[per & (ncell < 3)] = 1
    csize = size / ncell
    head = np.full(int(np.prod(ncell)), -1, np.int64)
    nxt = np.full(n, -1, np.int64)
    out = np.zeros((n, 3))
    count = 0
    for _ in range(200):
        cand = rng.random((max(1024, 2 * (n - count)), 3))
        count = _rsa_place(cand, radius, lo, size, per, ncell, csize, head, nxt, out, count, n)
        if count >= n:
            break
    else:
        raise RuntimeError(f"could place only {count} of {n} spheres in the rain column")
    return out, float(lo[1] + size[1] + radius)


# -- settle -------------------------------------------------------------------------------
def settle(
    state: ParticleState,
    dem: DEM,
    gravity: float,
    energy_tolerance: float,
    max_time: float,
    progress: Progress | None = None,
    stage: str = "settle",
) -> float:
    """Let ``state`` fall under gravity with drag until it is at rest; return the time [s].

    At rest: the kinetic energy per mobile sphere is below ``energy_tolerance`` m g D and
    every mobile sphere touches a sphere or a wall; or ``max_time`` has passed.
    """
    diameter = float(state.diameter.min())
    rate = DRAG_RATE * math.sqrt(gravity / diameter)
    h = dem.time_step(state)
    steps = max(1, math.floor(0.05 / (rate * h)))  # drag frozen over < 5 % of its time
    dt = steps * h
    mobile = ~state.fixed
    mass, inertia = state.mass, state.inertia
    limit = energy_tolerance * float(np.mean(mass[mobile])) * gravity * diameter
    weight = np.zeros((len(state), 3))
    weight[:, 1] = -mass * gravity
    force = np.empty_like(weight)
    torque = np.empty_like(weight)
    dem.initialize(state)
    t = 0.0
    while t < max_time:
        force[:] = weight - rate * mass[:, None] * state.velocity
        torque[:] = -rate * inertia[:, None] * state.omega
        dem.advance(state, force, torque, dt, dt_dem=h)
        t += dt
        v2 = (state.velocity[mobile] ** 2).sum(axis=1)
        w2 = (state.omega[mobile] ** 2).sum(axis=1)
        energy = 0.5 * float(np.mean(mass[mobile] * v2 + inertia[mobile] * w2))
        if progress is not None:
            progress(stage, min(1.0, t / max_time))
        if energy < limit and (state.contact_partner[mobile] != -1).any(axis=1).all():
            break
    state.velocity[:] = 0.0
    state.omega[:] = 0.0
    return t


# -- water-working ------------------------------------------------------------------------
def _horizontal(pos, lengths, periodic, reach):
    """Pairs (both orders) closer than ``reach`` in (x, z) and their horizontal distance."""
    flat_lengths = (lengths[0], lengths[2])
    pairs, d = close_pairs(pos[:, [0, 2]], flat_lengths, (periodic[0], periodic[2]), reach)
    i = np.concatenate([pairs[:, 0], pairs[:, 1]])
    j = np.concatenate([pairs[:, 1], pairs[:, 0]])
    d = np.concatenate([d, -d])
    return i, j, np.hypot(d[:, 0], d[:, 1])


def exposure(
    position: np.ndarray, radius: np.ndarray, lengths, periodic, crest_height: float
) -> tuple[np.ndarray, np.ndarray]:
    """Exposure of every sphere and whether it is a free surface sphere (module notes).

    Returns
    -------
    score : (N,) ndarray
        :math:`E_i`; meaningful for free surface spheres.
    free : (N,) bool ndarray
        Free surface spheres: nothing rests on them, nothing covers their top.
    """
    pos = np.asarray(position, dtype=np.float64)
    n = len(pos)
    diameter = 2.0 * float(radius.max())
    top = pos[:, 1] + radius
    pairs, _ = contact_pairs(pos, radius, lengths, periodic)
    coord = np.bincount(pairs.ravel(), minlength=n) + wall_contacts(pos, radius, lengths, periodic)
    lift = pos[pairs[:, 1], 1] - pos[pairs[:, 0], 1]
    reach = RESTING_ELEVATION * (radius[pairs[:, 0]] + radius[pairs[:, 1]])
    supports = np.zeros(n, bool)
    supports[pairs[lift > reach, 0]] = True  # j above i rests on i
    supports[pairs[lift < -reach, 1]] = True
    i, j, dist = _horizontal(pos, lengths, periodic, 2.0 * diameter)
    covered = np.zeros(n, bool)
    hit = (dist < radius[j]) & (pos[j, 1] > pos[i, 1])
    covered[i[hit]] = True
    free = ~supports & ~covered
    near = free[j]
    total = np.bincount(i[near], weights=top[j[near]], minlength=n)
    count = np.bincount(i[near], minlength=n)
    mean_free = float(top[free].mean()) if free.any() else float(top.mean())
    envelope = np.where(count > 0, total / np.maximum(count, 1), mean_free)
    score = PROTRUSION_WEIGHT * (top - envelope) / diameter + (top - crest_height) / diameter
    score += 0.5 * (coord < LOOSE_COORDINATION)
    return score, free


def water_work(
    position: np.ndarray,
    radius: np.ndarray,
    lengths,
    periodic,
    count: int,
    crest_height: float,
    progress: Progress | None = None,
) -> np.ndarray:
    """Remove the most exposed spheres (module notes); return the kept mask (N,) bool."""
    pos = np.asarray(position, dtype=np.float64)
    n = len(pos)
    top = pos[:, 1] + radius
    diameter = 2.0 * float(radius.max())
    lengths = np.asarray(lengths, dtype=np.float64)
    alive = np.ones(n, bool)
    to_remove = max(0, n - count)

    def done() -> bool:
        return int(alive.sum()) <= count or float(top[alive].max()) <= crest_height

    while not done():
        idx = np.flatnonzero(alive)
        score, free = exposure(pos[idx], radius[idx], lengths, periodic, crest_height)
        cand = np.flatnonzero(free)
        if cand.size == 0:
            break
        order = cand[np.lexsort((cand, -top[idx[cand]], -score[cand]))]
        batch = max(1, min(int(alive.sum()) - count, round(ROUND_FRACTION * cand.size)))
        chosen: list[int] = []
        for c in order[: 2 * batch]:
            if chosen:
                d = pos[idx[chosen]][:, [0, 2]] - pos[idx[c]][[0, 2]]
                for k, a in enumerate((0, 2)):
                    if periodic[a]:
                        d[:, k] -= lengths[a] * np.round(d[:, k] / lengths[a])
                if np.hypot(d[:, 0], d[:, 1]).min() <= 2.0 * diameter:
                    continue
            chosen.append(int(c))
            alive[idx[c]] = False
            if done() or len(chosen) >= batch:
                break
        if progress is not None and to_remove:
            progress("water-work", min(1.0, (n - int(alive.sum())) / to_remove))
    return alive


# -- the generator ------------------------------------------------------------------------
def generate_bed(
    lengths,
    faces,
    material,
    source,
    seed: int,
    gravity: float = 9.81,
    *,
    progress: Progress | None = None,
) -> SphereSet:
    """Generate a water-worked bed: rain, settle with the DEM, water-work (module notes).

    Parameters
    ----------
    lengths : (Lx, Ly, Lz)
        The box [m]; y is wall-normal with the bed wall at y = 0.
    faces : six face codes
        Those of :class:`saltation_cli.grid.StaggeredGrid`; y must not be periodic (x and
        z normally are; a non-periodic face is a wall).
    material : the ``[particles.material]`` section (or any object with its attributes)
        Diameter, density, contact law and stiffness, friction; the restitution is
        replaced by :data:`SETTLE_RESTITUTION` while settling.
    source : :class:`saltation_cli.config.particles.GeneratorSource`
        ``count``, ``crest_height``, ``deposit_count`` (default 1.25 x count, rounded) and
        ``settle_energy_tolerance``.
    seed : int
        Seed of ``numpy.random.default_rng``; the same seed gives the same bed bit for bit.
    gravity : float
        Magnitude of the gravitational acceleration [m/s^2], acting along -y.
    progress : callable, optional
        Called as ``progress(stage, fraction)`` with the stage ("rain", "settle",
        "water-work", "re-settle") and an estimate of its fraction done in [0, 1].

    Returns
    -------
    SphereSet
        Centres (sorted by height, then x, then z; wrapped into the box on periodic axes)
        and diameters; ``fixed`` is None (the mobility rule decides).
    """
    lengths = np.asarray(lengths, dtype=np.float64)
    periodic = tuple(bool(faces[2 * a] == PERIODIC) for a in range(3))
    if periodic[1]:
        raise ValueError("the bed generator needs a wall at y = 0 (y must not be periodic)")
    diameter = float(material.diameter)
    gravity = float(gravity)
    if gravity <= 0:
        raise ValueError(f"gravity must be positive, got {gravity}")
    count = int(source.count)
    deposit = source.deposit_count or round(1.25 * count)
    if deposit < count:
        raise ValueError(f"deposit_count {deposit} is below count {count}")
    crest = float(source.crest_height)
    if crest + 0.5 * diameter > lengths[1]:
        raise ValueError(f"crest height {crest:g} m does not fit below Ly = {lengths[1]:g} m")
    tolerance = float(source.settle_energy_tolerance)
    rng = np.random.default_rng(seed)

    if progress is not None:
        progress("rain", 0.0)
    pos, column_top = rain(deposit, diameter, lengths, periodic, rng)
    if progress is not None:
        progress("rain", 1.0)

    t_g = math.sqrt(diameter / gravity)
    terminal = math.sqrt(gravity * diameter) / DRAG_RATE
    box = lengths.copy()
    box[1] = max(lengths[1], column_top + 2.0 * diameter)
    mat = settling_material(material)
    dem = DEM(
        tuple(box), tuple(faces), mat, impact_speed=terminal,
        steps_per_contact=STEPS_PER_CONTACT,
    )  # fmt: skip
    state = ParticleState.from_arrays(pos, diameter, float(material.density))
    settle(state, dem, gravity, tolerance, column_top / terminal + SETTLE_TIMES * t_g, progress)

    radius = state.radius
    keep = water_work(state.position, radius, lengths, periodic, count, crest, progress)
    state = ParticleState.from_arrays(state.position[keep], diameter, float(material.density))
    dem = DEM(
        tuple(box), tuple(faces), mat, impact_speed=terminal, steps_per_contact=STEPS_PER_CONTACT
    )
    settle(state, dem, gravity, tolerance, RESETTLE_TIMES * t_g, progress, "re-settle")

    pos = state.position.copy()
    for a in range(3):
        if periodic[a]:
            pos[:, a] = np.mod(pos[:, a], lengths[a])
            pos[:, a] = np.where(pos[:, a] >= lengths[a], 0.0, pos[:, a])
    order = np.lexsort((pos[:, 2], pos[:, 0], pos[:, 1]))
    pos = np.ascontiguousarray(pos[order])
    return SphereSet(pos, np.full(len(pos), diameter))
