"""``saltate bench ibm``: the particle-laden step on a subdomain of the paper's bed.

The configuration of CP3d's ``channelACM`` anchor (SPEC §6): a 12 x 6 x 8 mm box of
192 x 96 x 128 cells (D/dx = 16) cut from the paper's bed (``cases/beds/ji2014_bed_spheres.txt``,
D = 1 mm), keeping the spheres whose centre lies a radius inside the cut faces so that no
sphere overlaps its periodic image; those with centre below 1 mm are fixed (the paper's
rule). The flow is the paper's fluid in a wall-bounded channel with a free-slip lid, started
from a perturbed log-like profile. Reported: ns per marker per forcing sweep, the laden step
and the single-phase step on the same grid, taken in turn (ns per cell per step, medians;
their ratio the median of the pairs') and the split of the laden step into fluid / IBM /
DEM. The host's triad bandwidth and gather costs
(:mod:`saltation_cli.bench.machine`) are measured beside, and the single-phase step is set
against its bandwidth floor.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field

import numpy as np

from saltation_cli.bed.sphere_file import read_sphere_file
from saltation_cli.bench.machine import (
    floor_ns_per_cell,
    fluid_step_bytes_per_cell,
    measure_machine,
)
from saltation_cli.config.resolve import load_case
from saltation_cli.embedded import cases_dir

SUBDOMAIN = (0.012, 0.006, 0.008)  # [m]
CELLS = (192, 96, 128)


@dataclass
class IBMBenchResult:
    """Measured figures of one IBM benchmark run."""

    cells: tuple[int, int, int]
    spheres: int
    mobile: int
    markers: int
    sweeps: int
    threads: int
    steps: int
    ns_per_marker_sweep: float
    ns_per_cell_step_laden: float
    ns_per_cell_step_single_phase: float
    ratio: float
    split_ns_per_cell: dict = field(default_factory=dict)
    cells_near_spheres: float = 0.0
    bytes_per_cell_step_floor: float = 0.0
    floor_ns_per_cell_step: float = 0.0
    machine: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        return asdict(self)


def bed_subdomain():
    """Centres, diameters and fixed flags of the paper's spheres in the benchmark box."""
    spheres = read_sphere_file(cases_dir() / "beds" / "ji2014_bed_spheres.txt")
    pos, dia = spheres.position, spheres.diameter
    r = 0.5 * dia
    keep = (
        (pos[:, 0] >= r)
        & (pos[:, 0] < SUBDOMAIN[0] - r)
        & (pos[:, 2] >= r)
        & (pos[:, 2] < SUBDOMAIN[2] - r)
    )
    pos, dia = pos[keep].copy(), dia[keep].copy()
    return pos, dia, pos[:, 1] < 1.0e-3


def alternated(single, laden, steps: int) -> tuple[float, float, float]:
    """(single-phase step, laden step, laden / single-phase) in seconds: the medians of
    ``steps`` single-phase and laden steps taken in turn after two warm-up steps each, and
    the median of each pair's ratio.

    In turn, so that both see the same host: its speed swings by 20 % and more within a
    minute, which separate runs of the two carried into the ratio (1.72-2.38 in one
    session, the same code)."""
    for _ in range(2):
        single()
        laden()
    t_single, t_laden = np.empty(steps), np.empty(steps)
    for n in range(steps):
        t0 = time.perf_counter()
        single()
        t1 = time.perf_counter()
        laden()
        t_single[n], t_laden[n] = t1 - t0, time.perf_counter() - t1
    return (
        float(np.median(t_single)), float(np.median(t_laden)),
        float(np.median(t_laden / t_single)),
    )  # fmt: skip


def run_ibm_bench(steps: int, threads: int, scheme: str = "ab2") -> IBMBenchResult:
    """Time ``steps`` single-phase and laden steps, taken in turn (:func:`alternated`)."""
    import numba

    from saltation_cli.domain import Domain
    from saltation_cli.fluid.navier_stokes import FluidSolver
    from saltation_cli.grid import StaggeredGrid
    from saltation_cli.kernels.delta import KERNELS
    from saltation_cli.particles.coupling import ImmersedSpheres
    from saltation_cli.particles.dem import DEM
    from saltation_cli.particles.ibm import ghost_layers
    from saltation_cli.particles.volume_fraction import solid_fraction
    from saltation_cli.state import FlowState, ParticleState

    numba.set_num_threads(threads)
    rc = load_case(cases_dir() / "paper.toml")
    case = rc.case
    names = case.domain.boundaries.names()
    grid = StaggeredGrid.from_names(CELLS, SUBDOMAIN, names)
    # both steps on the layout of a particle-laden run (the immersed boundaries' ghosts)
    dom = Domain(grid, ghosts=ghost_layers(KERNELS[str(case.ibm.kernel)]))
    nu = case.fluid.kinematic_viscosity
    u_tau = rc.scales.u_tau
    dt = case.numerics.dt or 1.0e-5
    pos, dia, fixed = bed_subdomain()
    mat = case.particles.material

    def fresh_flow():
        state = FlowState.zeros(dom)
        y = dom.centres(1)[dom.interior[1]]
        profile = u_tau * (np.log1p(y * u_tau / nu) / 0.41 + 2.0)
        inner = dom.interior_of(state.vel)
        inner[0] = profile[None, :, None]
        rng = np.random.default_rng(0)
        inner += 0.1 * u_tau * rng.standard_normal((3, *CELLS))
        return state

    def timed(fn, n):
        fn()
        fn()
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        return (time.perf_counter() - t0) / n

    force = case.forcing.body_force or (0.0, 0.0, 0.0)
    single = FluidSolver(dom, nu, body_force=force, scheme=scheme, workers=threads)
    s_state = fresh_flow()

    particles = ParticleState.from_arrays(pos, dia, mat.density, fixed)
    dem = DEM(
        SUBDOMAIN,
        grid.faces,
        mat,
        impact_speed=10.0 * u_tau,
        steps_per_contact=case.numerics.dem_steps_per_contact,
        fluid_viscosity=case.fluid.density * nu,
    )
    ibm = case.ibm
    coupling = ImmersedSpheres(
        dom,
        particles,
        dem,
        rho_f=case.fluid.density,
        gravity=case.gravity.acceleration,
        kernel=str(ibm.kernel),
        sweeps=ibm.forcing_sweeps,
        retraction=ibm.retraction,
        skip_buried=ibm.skip_buried_markers,
    )
    laden = FluidSolver(
        dom, nu, body_force=force, scheme=scheme, workers=threads, immersed=coupling
    )
    l_state = fresh_flow()
    coupling.start(l_state.vel)
    parts = {"fluid": 0.0, "ibm forcing": 0.0, "loads and inner fluid": 0.0, "dem": 0.0}

    def laden_step():
        laden.step(l_state, dt)
        coupling.after_fluid_step(l_state.vel, dt)

    t_single, t_laden, ratio = alternated(lambda: single.step(s_state, dt), laden_step, steps)

    # the split: the forcing hook timed inside the step, the rest by parts
    hook = coupling.force

    def timed_hook(vel, dt_stage):
        t0 = time.perf_counter()
        hook(vel, dt_stage)
        parts["ibm forcing"] += time.perf_counter() - t0

    coupling.force = timed_hook
    t_dem = 0.0
    advance = dem.advance

    def timed_advance(*args, **kwargs):
        nonlocal t_dem
        t0 = time.perf_counter()
        out = advance(*args, **kwargs)
        t_dem += time.perf_counter() - t0
        return out

    dem.advance = timed_advance
    for _ in range(steps):
        t0 = time.perf_counter()
        laden.step(l_state, dt)
        t1 = time.perf_counter()
        coupling.after_fluid_step(l_state.vel, dt)
        t2 = time.perf_counter()
        parts["fluid"] += t1 - t0
        parts["loads and inner fluid"] += t2 - t1
    parts["fluid"] -= parts["ibm forcing"]
    parts["loads and inner fluid"] -= t_dem
    parts["dem"] = t_dem
    coupling.force = hook
    dem.advance = advance

    # one sweep's cost from the forcing with K sweeps against K = 0 (interpolation only)
    from saltation_cli.particles.ibm import direct_forcing

    vel = l_state.vel.copy()
    target = np.zeros((len(coupling.markers), 3))
    k = max(1, ibm.forcing_sweeps)

    def forcing(sweeps):
        return lambda: direct_forcing(
            vel, dom, coupling.markers, target, dt, sweeps, coupling.kernel_id
        )

    per_sweep = (timed(forcing(k), steps) - timed(forcing(0), steps)) / k
    n_cells = int(np.prod(CELLS))
    near = solid_fraction(grid, pos, 0.5 * dia + 1.5 * grid.spacing[0])[1:-1, 1:-1, 1:-1]
    machine = measure_machine(threads).as_dict()
    floor_bytes = fluid_step_bytes_per_cell(scheme)
    return IBMBenchResult(
        cells=CELLS,
        spheres=len(pos),
        mobile=int((~fixed).sum()),
        markers=len(coupling.markers),
        sweeps=k,
        threads=threads,
        steps=steps,
        ns_per_marker_sweep=per_sweep / len(coupling.markers) * 1e9,
        ns_per_cell_step_laden=t_laden / n_cells * 1e9,
        ns_per_cell_step_single_phase=t_single / n_cells * 1e9,
        ratio=ratio,
        split_ns_per_cell={k_: v / steps / n_cells * 1e9 for k_, v in parts.items()},
        cells_near_spheres=float((near > 0.0).mean()),
        bytes_per_cell_step_floor=float(floor_bytes),
        floor_ns_per_cell_step=floor_ns_per_cell(floor_bytes, machine["triad_gb_s"]),
        machine=machine,
    )
