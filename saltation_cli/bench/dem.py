"""``saltate bench dem``: ns per particle per DEM sub-step on the paper's bed.

The 6355 spheres of ``cases/beds/ji2014_bed_spheres.txt`` in the paper's box, the 2137 with
centre below 1 mm fixed, the others free under their submerged weight with the paper's
reduced gravity (69.8 m/s^2) and the material of ``cases/paper.toml``. The host's triad
bandwidth and gather costs (:mod:`saltation_cli.bench.machine`) are measured beside.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field

import numpy as np

from saltation_cli.bed.build import face_codes
from saltation_cli.bed.sphere_file import read_sphere_file
from saltation_cli.bench.machine import measure_machine
from saltation_cli.config.resolve import load_case
from saltation_cli.embedded import cases_dir


@dataclass
class DEMBenchResult:
    """Measured figures of one DEM benchmark run."""

    particles: int
    mobile: int
    threads: int
    substeps: int
    dt_dem: float
    ns_per_particle_substep: float
    ns_per_mobile_substep: float
    contacts_per_mobile: float
    machine: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        return asdict(self)


def run_dem_bench(outer_steps: int, threads: int, dt_outer: float = 1.0e-5) -> DEMBenchResult:
    """Time ``outer_steps`` fluid-length steps of the DEM on the paper's bed."""
    import numba

    from saltation_cli.particles.dem import DEM
    from saltation_cli.state import ParticleState

    numba.set_num_threads(threads)
    rc = load_case(cases_dir() / "paper.toml")
    case = rc.case
    spheres = read_sphere_file(cases_dir() / "beds" / "ji2014_bed_spheres.txt")
    material = case.particles.material
    state = ParticleState.from_arrays(
        spheres.position, spheres.diameter, material.density, fixed=rc.fixed
    )
    faces = face_codes(rc)
    u_tau = rc.scales.u_tau
    dem = DEM(
        case.domain.lengths,
        faces,
        material,
        impact_speed=10.0 * u_tau,
        steps_per_contact=case.numerics.dem_steps_per_contact,
    )
    g = np.asarray(case.gravity.acceleration)
    volume = np.pi * state.diameter**3 / 6.0
    ext = (state.density - case.fluid.density)[:, None] * volume[:, None] * g[None, :]
    zero = np.zeros_like(ext)
    dem.initialize(state)
    dt_dem = dem.time_step(state)
    dem.advance(state, ext, zero, dt_outer, dt_dem)  # compile and warm up
    t0 = time.perf_counter()
    substeps = sum(dem.advance(state, ext, zero, dt_outer, dt_dem) for _ in range(outer_steps))
    wall = time.perf_counter() - t0
    mobile = int((~state.fixed).sum())
    touching = (state.contact_partner[~state.fixed] != -1).sum() / mobile
    n = len(state)
    return DEMBenchResult(
        particles=n,
        mobile=mobile,
        threads=threads,
        substeps=substeps,
        dt_dem=dt_dem,
        ns_per_particle_substep=wall / substeps / n * 1e9,
        ns_per_mobile_substep=wall / substeps / mobile * 1e9,
        contacts_per_mobile=float(touching),
        machine=measure_machine(threads).as_dict(),
    )
