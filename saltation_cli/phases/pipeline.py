"""The phase engine: runs the case's phase list in order into a run directory."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from saltation_cli.config.resolve import ResolvedCase
from saltation_cli.fluid.diagnostics import diagnose
from saltation_cli.io.run_directory import RunDirectory
from saltation_cli.model import FluidModel, ParticleFluidModel
from saltation_cli.simulation import Trigger, advance
from saltation_cli.stats.profiles import PlaneProfiles


class NotAvailable(RuntimeError):
    """A phase or feature of the case that this version cannot run yet (exit 1)."""


# (phase label, step in phase, t, dt, cfl, phase start time, phase end time)
ProgressFn = Callable[[str, int, float, float, float, float, float], None]


def run_case(
    rc: ResolvedCase, run: RunDirectory, threads: int, progress: ProgressFn | None = None
) -> FluidModel:
    """Run every phase of ``rc`` and record it in ``run``; return the final model."""
    case = rc.case
    for i, phase in enumerate(case.phases):
        if phase.kind != "simulate":
            raise NotAvailable(
                f"phases[{i}]: the '{phase.kind}' phase arrives with the run pipeline;"
                " this version runs 'simulate' phases"
            )
    uses_les = any(p.les for p in case.phases)
    builder = FluidModel if case.particles is None else ParticleFluidModel
    model = builder.from_case(rc, les=uses_les, workers=threads)
    for i, phase in enumerate(case.phases):
        model.solver.set_les(phase.les)
        _run_simulate(rc, model, run, i, phase, progress)
    run.manifest["status"] = "finished"
    run.write_manifest()
    return model


def _run_simulate(rc, model, run, index, phase, progress) -> None:
    case = rc.case
    big_t = rc.scales.big_t
    label = phase.name or f"{index}:{phase.kind}"
    duration = phase.seconds(big_t)
    t0 = model.state.clock.time
    work = np.empty(model.grid.cells)

    def record(_n, _t, dt):  # streamed, so a long run can be watched
        row = {"phase": index, **diagnose(model.solver, model.state, dt, work).as_dict()}
        if isinstance(model, ParticleFluidModel):
            # the immersed boundaries' health: slip left before the last sweep [m/s], the
            # sweeps done and the DEM sub-steps of the last step
            row["ibm_max_slip"] = model.coupling.max_slip
            row["ibm_sweeps"] = model.coupling.sweeps_done
            row["dem_substeps"] = model.last_substeps
        run.append_rows("diagnostics.csv", [row])

    callbacks = [(Trigger.from_schedule(case.output.diagnostics, big_t, t0), record)]
    profiles = None
    if phase.statistics and case.output.statistics is not None:
        profiles = PlaneProfiles(model.grid.cells[1])

        def sample(_n, _t, _dt):
            profiles.sample(model.grid, model.state.vel)

        callbacks.append((Trigger.from_schedule(case.output.statistics, big_t, t0), sample))
    if isinstance(model, ParticleFluidModel) and case.output.particles is not None:

        def track(_n, t, _dt):
            run.append_rows("particles.csv", particle_rows(model, index, t))

        track(0, t0, 0.0)
        callbacks.append((Trigger.from_schedule(case.output.particles, big_t, t0), track))

    run.log(f"phase {label}: {duration:.6g} s")
    started = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    t_end = t0 + duration
    step = (
        None
        if progress is None
        else (lambda n, t, dt, cfl: progress(label, n, t, dt, cfl, t0, t_end))
    )
    result = advance(model, duration, case.numerics, callbacks, step)
    entry = {
        "index": index,
        "kind": phase.kind,
        "name": phase.name,
        "start": started,
        "end": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "steps": result.steps,
        "start_time": result.start_time,
        "end_time": result.end_time,
        "wall_seconds": result.wall_seconds,
    }
    if profiles is not None and profiles.samples:
        path = run.write_table(f"stats/profiles_phase{index}.csv", profile_columns(rc, profiles))
        entry["profiles"] = str(path.relative_to(run.path))
        entry["samples"] = profiles.samples
    run.manifest["phases"].append(entry)
    run.write_manifest()
    run.log(f"phase {label}: {result.steps} steps in {result.wall_seconds:.1f} s")


def profile_columns(rc: ResolvedCase, profiles: PlaneProfiles) -> dict[str, np.ndarray]:
    """Profiles over y as columns, with y+ when u_tau is known."""
    grid_y = (np.arange(profiles.ny) + 0.5) * rc.case.domain.lengths[1] / profiles.ny
    cols = {"y": grid_y, **profiles.means()}
    return cols


PARTICLE_COLUMNS = ("position", "velocity", "omega", "hydro_force", "hydro_torque")


def particle_rows(model: ParticleFluidModel, phase: int, t: float) -> list[dict]:
    """One row per mobile sphere: id, position, velocity, angular velocity and the
    hydrodynamic and contact loads of the last step (SI units)."""
    p = model.particles
    rows = []
    for i in np.flatnonzero(~p.fixed):
        row = {"phase": phase, "time": t, "id": int(p.ids[i])}
        for name in (*PARTICLE_COLUMNS, "contact_force"):
            values = getattr(p, name)[i]
            for axis, v in zip("xyz", values, strict=True):
                row[f"{name}_{axis}"] = float(v)
        rows.append(row)
    return rows
