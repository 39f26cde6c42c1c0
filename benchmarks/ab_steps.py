"""This checkout's `bench ibm` steps against another commit's, alternated in one process.

On a host whose speed swings by 20 % within minutes, separate `saltate bench ibm` runs
cannot resolve a 10 % change. This script loads the other commit as a second package
(``git archive`` into a temporary folder, the package renamed ``saltation_ab``), builds
the `bench ibm` configuration (192 x 96 x 128 cells, 200 spheres of the paper's bed, 127
of them mobile, 2 threads) with both, and alternates their laden steps, single-phase
steps and forcing calls, so that both see the same host:

    python benchmarks/ab_steps.py COMMIT [pairs]

It prints the medians (ns/cell/step, ms per forcing) and the median ratio of each pair
with its quartiles.
"""

from __future__ import annotations

import importlib
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def other_package(commit: str) -> str:
    """The commit's ``saltation_cli`` as an importable package ``saltation_ab``."""
    where = Path(tempfile.mkdtemp(prefix="saltate_ab_"))
    archive = subprocess.run(
        ["git", "-C", str(ROOT), "archive", commit, "saltation_cli", "cases"],
        check=True,
        capture_output=True,
    ).stdout
    subprocess.run(["tar", "-x", "-C", str(where)], input=archive, check=True)
    (where / "saltation_cli").rename(where / "saltation_ab")
    for path in (where / "saltation_ab").rglob("*.py"):
        path.write_text(path.read_text().replace("saltation_cli", "saltation_ab"))
    sys.path.insert(0, str(where))
    return "saltation_ab"


def bench_steps(pkg: str, threads: int):
    """(laden step, single-phase step, forcing call) of `bench ibm` built with ``pkg``."""

    def m(name):
        return importlib.import_module(f"{pkg}.{name}")

    bench, st = m("bench.ibm"), m("state")
    rc = m("config.resolve").load_case(m("embedded").cases_dir() / "paper.toml")
    case = rc.case
    kernels = m("kernels.delta").KERNELS
    grid = m("grid").StaggeredGrid.from_names(
        bench.CELLS, bench.SUBDOMAIN, case.domain.boundaries.names()
    )
    kid = kernels[str(case.ibm.kernel)]
    dom = m("domain").Domain(grid, ghosts=m("particles.ibm").ghost_layers(kid))
    nu, u_tau, dt = case.fluid.kinematic_viscosity, rc.scales.u_tau, 1.0e-5
    pos, dia, fixed = bench.bed_subdomain()
    mat = case.particles.material

    def fresh():
        s = st.FlowState.zeros(dom)
        y = dom.centres(1)[dom.interior[1]]
        inner = dom.interior_of(s.vel)
        inner[0] = (u_tau * (np.log1p(y * u_tau / nu) / 0.41 + 2.0))[None, :, None]
        inner += 0.1 * u_tau * np.random.default_rng(0).standard_normal(inner.shape)
        return s

    solver = m("fluid.navier_stokes").FluidSolver
    force = case.forcing.body_force
    single = solver(dom, nu, body_force=force, scheme="ab2", workers=threads)
    s_state = fresh()
    dem = m("particles.dem").DEM(
        bench.SUBDOMAIN, grid.faces, mat, impact_speed=10.0 * u_tau,
        steps_per_contact=case.numerics.dem_steps_per_contact,
        fluid_viscosity=case.fluid.density * nu,
    )  # fmt: skip
    coupling = m("particles.coupling").ImmersedSpheres(
        dom, st.ParticleState.from_arrays(pos, dia, mat.density, fixed), dem,
        rho_f=case.fluid.density, gravity=case.gravity.acceleration,
        kernel=str(case.ibm.kernel), sweeps=case.ibm.forcing_sweeps,
        retraction=case.ibm.retraction, skip_buried=case.ibm.skip_buried_markers,
    )  # fmt: skip
    laden = solver(dom, nu, body_force=force, scheme="ab2", workers=threads, immersed=coupling)
    l_state = fresh()
    coupling.start(l_state.vel)
    vel = l_state.vel.copy()
    target = np.zeros((len(coupling.markers), 3))
    ibm = m("particles.ibm")

    def laden_step():
        laden.step(l_state, dt)
        coupling.after_fluid_step(l_state.vel, dt)

    def forcing():
        ibm.direct_forcing(
            vel, dom, coupling.markers, target, dt, case.ibm.forcing_sweeps, kid,
            stencils=coupling._stencils, measure_last=False, full_halo=False,
        )  # fmt: skip

    steps = (laden_step, lambda: single.step(s_state, dt), forcing)
    for f in steps:  # compile and warm up
        f()
        f()
    return steps


def main(commit: str, pairs: int = 15, threads: int = 2) -> None:
    numba.set_num_threads(threads)
    versions = {"this": bench_steps("saltation_cli", threads)}
    versions[commit] = bench_steps(other_package(commit), threads)
    times = {(v, k): [] for v in versions for k in range(3)}
    for _ in range(pairs):
        for v, steps in versions.items():
            for k, f in enumerate(steps):
                t0 = time.perf_counter()
                f()
                times[(v, k)].append(time.perf_counter() - t0)
    cells = float(np.prod(importlib.import_module("saltation_cli.bench.ibm").CELLS))
    for v in versions:
        lad, sin, frc = (np.median(times[(v, k)]) for k in range(3))
        print(
            f"{v}: laden {lad / cells * 1e9:.1f}, single-phase {sin / cells * 1e9:.1f}"
            f" ns/cell/step (ratio {lad / sin:.2f}); forcing {frc * 1e3:.1f} ms"
        )
    for k, name in enumerate(("laden step", "single-phase step", "forcing")):
        r = np.array(times[("this", k)]) / np.array(times[(commit, k)])
        q1, q3 = np.percentile(r, [25, 75])
        print(f"{name}: this / {commit} per pair, median {np.median(r):.3f} ({q1:.3f}-{q3:.3f})")


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else 15)
