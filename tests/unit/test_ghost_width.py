"""The flow solver on a Domain of any ghost width gives the same flow, to the last bit.

The kernels read ghosts and never wrap a periodic index; the halo fills g layers. A
periodic case stepped with one, two and three ghost layers must then agree exactly: the
same arithmetic on the same values, only the storage differs.
"""

from __future__ import annotations

import numpy as np
import pytest

from saltation_cli.domain import Domain
from saltation_cli.fluid.diagnostics import diagnose
from saltation_cli.fluid.les import get_closure
from saltation_cli.fluid.navier_stokes import FluidSolver
from saltation_cli.grid import FREE_SLIP, NO_SLIP, PERIODIC, StaggeredGrid
from saltation_cli.state import FlowState

OPEN_CHANNEL = (PERIODIC, PERIODIC, NO_SLIP, FREE_SLIP, PERIODIC, PERIODIC)
PERIODIC_BOX = (PERIODIC,) * 6
CASES = {
    "open channel, AB2, WALE": (OPEN_CHANNEL, "ab2", "wale"),
    "open channel, RK3, DNS": (OPEN_CHANNEL, "rk3", None),
    "open channel, AB2, Smagorinsky": (OPEN_CHANNEL, "ab2", "smagorinsky"),
    "periodic box, AB2, DNS": (PERIODIC_BOX, "ab2", None),
}
#: In the default run: the kernels of runs with spheres (AB2, the WALE spin-up) on one
#: and two layers; the other two compile kernel families of their own for the widths
#: they add (``pytest -m slow``), as does the three-layer check.
SLOW_CASES = {"open channel, RK3, DNS", "open channel, AB2, Smagorinsky"}
CELLS = (12, 8, 10)


def _run(faces, scheme, closure, ghosts: int, steps: int = 4):
    """``steps`` steps of a perturbed flow at a constant flow rate; the interior fields."""
    grid = StaggeredGrid(CELLS, (1.2, 0.5, 0.9), faces)
    dom = Domain(grid, ghosts=ghosts)
    solver = FluidSolver(
        dom,
        2e-3,
        body_force=(0.5, 0.0, 0.0),
        bulk_velocity=1.0,
        scheme=scheme,
        closure=get_closure(closure) if closure else None,
        u_tau=0.06,
    )
    state = FlowState.zeros(dom)
    noise = np.random.default_rng(7).standard_normal((3, *CELLS))  # one noise for every g
    dom.interior_of(state.vel)[...] = 0.2 * noise
    dom.interior_of(state.vel)[0] += 1.0
    solver.project(state.vel, 1.0)
    solver.halo.fill_velocity(state.vel)
    rows = []
    for _ in range(steps):
        dt = solver.stable_dt(state.vel, 0.4, 0.5)
        solver.step(state, dt)
        rows.append(diagnose(solver, state, dt, dom.new_field()).as_dict())
    return dom.interior_of(state.vel).copy(), dom.interior_of(state.p).copy(), rows


def _assert_widths_agree(case: str, widths: tuple[int, ...]) -> None:
    """The flow on each of ``widths`` ghost layers equals the flow on one, to the bit."""
    faces, scheme, closure = CASES[case]
    vel1, p1, rows1 = _run(faces, scheme, closure, ghosts=1)
    assert np.abs(vel1[1]).max() > 1e-3  # the flow moved (not a trivial agreement)
    for g in widths:
        vel, p, rows = _run(faces, scheme, closure, ghosts=g)
        np.testing.assert_array_equal(vel, vel1, err_msg=f"velocity, ghosts {g}")
        np.testing.assert_array_equal(p, p1, err_msg=f"pressure, ghosts {g}")
        assert rows == rows1, f"diagnostics, ghosts {g}"


@pytest.mark.parametrize(
    "case", [pytest.param(c, marks=pytest.mark.slow) if c in SLOW_CASES else c for c in CASES]
)
def test_ghost_widths_one_and_two_give_the_same_flow(case):
    """One ghost layer (single-phase runs) and two (runs with spheres): the widths the
    solver runs on."""
    _assert_widths_agree(case, (2,))


@pytest.mark.slow
@pytest.mark.parametrize("case", [c for c, (_, _, closure) in CASES.items() if closure is None])
def test_three_ghost_layers_give_the_same_flow(case):
    """Three layers: runs with spheres and the 4-point (peskin4) kernel. Its own kernel
    families take some 10 s of a fresh suite to compile, for a width that one and two
    layers already show the kernels to be independent of: ``pytest -m slow``."""
    _assert_widths_agree(case, (3,))


def test_a_bare_grid_is_the_one_ghost_domain():
    grid = StaggeredGrid(CELLS, (1.2, 0.5, 0.9), OPEN_CHANNEL)
    solver = FluidSolver(grid, 1e-3)
    assert solver.domain.ghosts == 1 and solver.domain.grid is grid
    np.testing.assert_array_equal(solver.ranges, grid.ranges())


# -- a whole single-phase pipeline on two ghost widths ---------------------------------------
PIPELINE_CASE = """
[case]
name = "ghosts"

[domain]
lengths = [0.008, 0.004, 0.004]

[grid]
cells = [16, 8, 8]
les_coarsening = 2

[fluid]
density = 1000.0
kinematic_viscosity = 1.0e-6

[forcing]
body_force = [0.5, 0.0, 0.0]

[numerics]
scheme = "ab2"
cfl = 0.3

[[phases]]
kind = "les_spinup"
duration_T = 0.08

[[phases]]
kind = "interpolate"

[[phases]]
kind = "dns_develop"
duration_T = 0.03

[[phases]]
kind = "statistics"
duration_T = 0.03

[output]
diagnostics = { every_steps = 1 }
checkpoint = { every_steps = 10 }
fields = { every_steps = 10 }
statistics = { every_steps = 2 }

[run]
seed = 3
"""


def _pipeline_run(tmp_path, monkeypatch, ghosts: int, name: str):
    from typer.testing import CliRunner

    import saltation_cli.model as model_module
    from saltation_cli.cli import app

    monkeypatch.setattr(model_module, "ghost_width", lambda rc: ghosts)
    case = tmp_path / "ghosts.toml"
    case.write_text(PIPELINE_CASE, encoding="utf-8")
    out = tmp_path / name
    result = CliRunner().invoke(app, ["run", str(case), "-o", str(out), "--threads", "1"])
    assert result.exit_code == 0, result.output
    return out


def _h5_arrays(path) -> dict:
    import h5py

    arrays = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda k, v: arrays.__setitem__(k, v[()]) if hasattr(v, "shape") else None)
    return arrays


def test_a_single_phase_pipeline_is_the_same_on_two_ghost_widths(tmp_path, monkeypatch):
    """LES spin-up, refinement, DNS, statistics, fields and checkpoints with one and with
    two ghost layers: the same files (checkpoints: the same interiors), and a run
    continued from a two-ghost checkpoint on one ghost layer ends the same."""
    from saltation_cli.io.checkpoint import list_checkpoints, read_checkpoint

    one = _pipeline_run(tmp_path, monkeypatch, 1, "one")
    two = _pipeline_run(tmp_path, monkeypatch, 2, "two")
    for name in ("diagnostics.csv", "stats/profiles_phase3.csv"):
        assert (one / name).read_bytes() == (two / name).read_bytes(), name
    fields_one = sorted((one / "fields").glob("*.h5"))
    assert fields_one and [p.name for p in fields_one] == [
        p.name for p in sorted((two / "fields").glob("*.h5"))
    ]
    for path in fields_one:
        a, b = _h5_arrays(path), _h5_arrays(two / "fields" / path.name)
        assert a.keys() == b.keys()
        for key in a:
            np.testing.assert_array_equal(a[key], b[key], err_msg=f"{path.name}:{key}")
    last_one = read_checkpoint(max(list_checkpoints(one / "checkpoints")))
    last_two = read_checkpoint(max(list_checkpoints(two / "checkpoints")))
    assert last_one[1]["model"]["ghosts"] == 1 and last_two[1]["model"]["ghosts"] == 2
    for key in ("vel", "p", "rhs_old"):
        a, b = last_one[0]["flow"][key], last_two[0]["flow"][key]
        np.testing.assert_array_equal(
            a[..., 1:-1, 1:-1, 1:-1], b[..., 2:-2, 2:-2, 2:-2], err_msg=key
        )
    # the two-ghost run set back to its first kept checkpoint (in the statistics phase)
    # and continued on one ghost layer: the checkpoint's arrays change layout
    import shutil

    import saltation_cli.model as model_module
    from saltation_cli.config.resolve import load_case
    from saltation_cli.io.checkpoint import newest_valid
    from saltation_cli.io.run_directory import RunDirectory
    from saltation_cli.phases.pipeline import Pipeline

    part = tmp_path / "part"
    shutil.copytree(two, part)
    for path in sorted(list_checkpoints(part / "checkpoints"))[1:]:
        path.unlink()
    monkeypatch.setattr(model_module, "ghost_width", lambda rc: 1)
    _, groups, meta, _ = newest_valid(part / "checkpoints")
    assert (
        meta["model"]["ghosts"] == 2
        and meta["model"]["clock"]["step"] < last_two[1]["model"]["clock"]["step"]
    )
    model = Pipeline(load_case(part / "case.toml"), RunDirectory.open(part), 1).run((groups, meta))
    assert model.solver.domain.ghosts == 1
    np.testing.assert_array_equal(model.state.vel, last_one[0]["flow"]["vel"])
    for name in ("diagnostics.csv", "stats/profiles_phase3.csv"):
        assert (part / name).read_bytes() == (one / name).read_bytes(), name


def _coupled_run(ghosts: int, steps: int = 6):
    """A free sphere across the periodic x and z seams and a fixed one in a periodic
    channel, coupled by the IBM and the DEM: the interior velocity and the spheres."""
    from saltation_cli.particles.coupling import ImmersedSpheres
    from saltation_cli.particles.dem import DEM
    from saltation_cli.particles.material import ContactMaterial
    from saltation_cli.state import ParticleState

    lengths = (0.012, 0.008, 0.010)
    grid = StaggeredGrid((24, 16, 20), lengths, OPEN_CHANNEL)
    dom = Domain(grid, ghosts=ghosts)
    particles = ParticleState.from_arrays(
        [[0.0003, 0.004, 0.0098], [0.006, 0.0015, 0.005]],
        0.002,
        2500.0,
        velocity=[[0.02, 0.01, -0.01], [0.0, 0.0, 0.0]],
        omega=[[3.0, -2.0, 1.0], [0.0, 0.0, 0.0]],
        fixed=[False, True],
    )
    dem = DEM(lengths, grid.faces, ContactMaterial(), impact_speed=0.1)
    coupling = ImmersedSpheres(dom, particles, dem, rho_f=1000.0)
    solver = FluidSolver(dom, 1e-5, body_force=(0.5, 0.0, 0.0), immersed=coupling)
    state = FlowState.zeros(dom)
    noise = np.random.default_rng(5).standard_normal((3, 24, 16, 20))
    dom.interior_of(state.vel)[...] = 0.01 * noise
    solver.project(state.vel, 1.0)
    solver.halo.fill_velocity(state.vel)
    coupling.start(state.vel)
    for _ in range(steps):
        solver.step(state, 2e-4)
        coupling.after_fluid_step(state.vel, 2e-4)
    return dom.interior_of(state.vel).copy(), particles


@pytest.mark.slow
def test_a_particle_laden_flow_is_the_same_on_two_and_three_ghost_layers():
    """The IBM's stencils reach into the ghosts and the spreading is accumulated from
    them: with more ghost layers nothing changes, to the last bit. Under ``-m slow``
    with the three-layer flow check: the default suite compiles no three-layer kernel
    family otherwise (some 10 s of a fresh suite)."""
    vel2, p2 = _coupled_run(2)
    vel3, p3 = _coupled_run(3)
    assert np.abs(p2.hydro_force[0]).max() > 0.0  # the sphere felt the flow
    np.testing.assert_array_equal(vel3, vel2)
    for name in ("position", "velocity", "omega", "hydro_force", "hydro_torque"):
        np.testing.assert_array_equal(getattr(p3, name), getattr(p2, name), err_msg=name)


def test_the_immersed_boundaries_refuse_too_few_ghosts():
    from saltation_cli.particles.ibm import MarkerStencils

    dom = Domain(StaggeredGrid(CELLS, (1.2, 0.5, 0.9), OPEN_CHANNEL), ghosts=1)
    with pytest.raises(ValueError, match="ghost layers"):
        MarkerStencils(dom, np.zeros((4, 3)), 0)
