"""The outputs of a timed phase, each a writer on its schedule of ``[output]``.

Every writer is a :class:`~saltation_cli.simulation.Scheduled`: it knows when it is due,
writes, and gives its running state to a checkpoint (the next time it fires; the
statistics writer its sums too). The timed phase (:mod:`saltation_cli.phases.timed`)
builds them in a fixed order — diagnostics, statistics, particle snapshots, histories,
fields — and :func:`~saltation_cli.simulation.advance` writes those due after each step
in that order; the checkpoint schedule comes last (a checkpoint records the sizes of the
files written before it).

=============== ================================== ==========================================
name            schedule                           writes
=============== ================================== ==========================================
``diagnostics`` ``output.diagnostics``             a row of ``diagnostics.csv``
``statistics``  ``output.statistics`` (statistics  samples into the plane profiles (and the
                phases only)                       particle accumulators once spheres move)
``particles``   ``output.particles``               ``particles/particles_STEP.h5`` (+ rows
                                                   of ``particles.csv`` without histories)
``histories``   ``output.histories``               rows of ``particles.csv``
``fields``      ``output.fields``                  ``fields/`` HDF5 + XDMF snapshots
``checkpoint``  ``output.checkpoint``              (the engine writes the checkpoint)
=============== ================================== ==========================================
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from saltation_cli.bed.sphere_file import SphereSet
from saltation_cli.config.base import Schedule
from saltation_cli.config.resolve import ResolvedCase
from saltation_cli.fluid.diagnostics import diagnose
from saltation_cli.io.run_directory import RunDirectory
from saltation_cli.model import FluidModel, ParticleFluidModel
from saltation_cli.simulation import Scheduled
from saltation_cli.stats.profiles import SUMS, PlaneProfiles
from saltation_cli.stats.sampling import FluidFraction, GrainStatistics


class DiagnosticsWriter(Scheduled):
    """A row of ``diagnostics.csv`` (streamed, so that a long run can be watched): the
    flow's diagnostics and, with spheres, the immersed boundaries' health (slip left
    before the last sweep [m/s], sweeps done, DEM sub-steps of the last step)."""

    name = "diagnostics"

    def __init__(self, schedule: Schedule, big_t, t0, model: FluidModel, run, phase: int):
        super().__init__(schedule, big_t, t0)
        self.model, self.run, self.phase = model, run, phase
        self.work = model.solver.domain.new_field()
        self.last_divergence: float | None = None

    def write(self, step: int, t: float, dt: float) -> None:
        model = self.model
        row = {"phase": self.phase, **diagnose(model.solver, model.state, dt, self.work).as_dict()}
        self.last_divergence = row["max_divergence"]
        if isinstance(model, ParticleFluidModel):
            row["ibm_max_slip"] = model.coupling.max_slip
            row["ibm_sweeps"] = model.coupling.sweeps_done
            row["dem_substeps"] = model.last_substeps
        self.run.append_rows("diagnostics.csv", [row])


class StatisticsWriter(Scheduled):
    """Samples of a statistics phase: the fluid's plane profiles (weighted by the fluid
    fraction) and, once spheres move, the dispersed phase's accumulators; :meth:`finish`
    writes their tables. The sums are running state: a checkpoint keeps them."""

    name = "statistics"

    def __init__(self, schedule: Schedule, big_t, t0, model: FluidModel, rc: ResolvedCase):
        super().__init__(schedule, big_t, t0)
        self.model, self.rc = model, rc
        self.profiles = PlaneProfiles(model.grid.cells[1])
        self.fluid = FluidFraction(model)
        self.grains = None
        if isinstance(model, ParticleFluidModel) and not model.held:
            self.grains = GrainStatistics.start(rc, model.particles)

    def write(self, step: int, t: float, dt: float) -> None:
        m = self.model
        self.profiles.sample(m.solver.domain, m.state.vel, self.fluid(), m.solver.nu_t)
        if self.grains is not None:
            self.grains.sample(m.particles)

    def state(self) -> tuple[dict, dict]:
        arrays = {"profiles": dict(self.profiles.sums)}
        meta = {
            "profiles": {"samples": self.profiles.samples, "plane_cells": self.profiles.plane_cells}
        }
        if self.grains is not None:
            arrays["grains"], meta["grains"] = self.grains.state()
        return arrays, meta

    def restore(self, next_time: float, arrays: dict | None = None, meta: dict | None = None):
        super().restore(next_time)
        arrays, meta = arrays or {}, meta or {}
        if "profiles" in meta:
            self.profiles.samples = meta["profiles"]["samples"]
            for name in SUMS:
                self.profiles.sums[name][...] = arrays["profiles"][name]
            self.profiles.plane_cells = meta["profiles"].get("plane_cells", 1)
        if self.grains is not None and "grains" in meta:
            self.grains.restore({**meta["grains"], "arrays": arrays["grains"]})

    def finish(self, run: RunDirectory, phase: int) -> dict:
        """Write ``stats/profiles_phaseI.csv`` (and the particle tables); return the
        manifest entries (nothing without samples)."""
        entry: dict = {}
        if self.profiles.samples:
            path = run.write_table(
                f"stats/profiles_phase{phase}.csv", profile_columns(self.rc, self.profiles)
            )
            entry["profiles"] = str(path.relative_to(run.path))
            entry["samples"] = self.profiles.samples
        if self.grains is not None and self.grains.profiles.samples:
            entry |= self.grains.write(run, phase, self.rc)
        return entry


class HistoryWriter(Scheduled):
    """Rows of ``particles.csv``: every mobile sphere's (or the chosen spheres') state."""

    name = "histories"

    def __init__(self, schedule, big_t, t0, model: ParticleFluidModel, run, phase, ids):
        super().__init__(schedule, big_t, t0)
        self.model, self.run, self.phase, self.ids = model, run, phase, ids

    def write(self, step: int, t: float, dt: float) -> None:
        self.run.append_rows("particles.csv", particle_rows(self.model, self.phase, t, self.ids))


class ParticleSnapshotWriter(Scheduled):
    """``particles/particles_STEP.h5`` (+ XDMF) and, when the histories have no schedule of
    their own, the rows of ``particles.csv`` (``history``)."""

    name = "particles"

    def __init__(self, schedule, big_t, t0, model: ParticleFluidModel, run, history=None):
        super().__init__(schedule, big_t, t0)
        self.model, self.run = model, run
        self.history: Callable | None = history

    def write(self, step: int, t: float, dt: float) -> None:
        if self.history is not None:
            self.history(step, t, dt)
        write_particle_snapshot(self.run, self.model)


class FieldWriter(Scheduled):
    """A field snapshot: velocity, pressure (and the solid fraction with spheres); on the
    ranks of a distributed run a piece per rank and one global file
    (:mod:`saltation_cli.parallel.field_pieces`)."""

    name = "fields"

    def __init__(self, schedule, big_t, t0, model: FluidModel, run):
        super().__init__(schedule, big_t, t0)
        self.model, self.run = model, run

    def write(self, step: int, t: float, dt: float) -> None:
        from saltation_cli.io.fields import write_flow_snapshot

        m = self.model
        s = m.state
        if m.solver.domain.comm is not None:  # a piece per rank, one global file
            from saltation_cli.parallel.field_pieces import write_distributed_snapshot

            folder = self.run.path / "fields"
            write_distributed_snapshot(folder, m.solver, s, s.clock.time, s.clock.step)
            return
        solid = None
        if isinstance(m, ParticleFluidModel):
            from saltation_cli.particles.volume_fraction import solid_fraction

            solid = solid_fraction(m.grid, m.particles.position, m.particles.radius)
        dom = m.solver.domain  # the files hold the interior: written from one ghost layer
        vel, p = dom.one_ghost(s.vel), dom.one_ghost(s.p)
        write_flow_snapshot(
            self.run.path / "fields", m.grid, vel, p, s.clock.time, s.clock.step, solid
        )


class CheckpointSchedule(Scheduled):
    """When a checkpoint is due within a phase; the engine writes it (after the other
    writers and the progress line of the step)."""

    name = "checkpoint"


def write_particle_snapshot(run: RunDirectory, model: ParticleFluidModel) -> None:
    """``particles/particles_STEP.h5`` (+ XDMF): the spheres and their state."""
    from saltation_cli.io.particles_xdmf import write_spheres_xdmf

    if not run.writes:  # a rank other than 0 of a distributed run
        return
    p = model.particles
    folder = run.path / "particles"
    folder.mkdir(exist_ok=True)
    step = model.state.clock.step
    write_spheres_xdmf(
        folder / f"particles_{step:09d}.h5",
        SphereSet(p.position, p.diameter, p.fixed),
        {
            "ids": p.ids,
            "velocity": p.velocity,
            "omega": p.omega,
            "hydro_force": p.hydro_force,
            "contact_force": p.contact_force,
        },
    )


def profile_columns(rc: ResolvedCase, profiles: PlaneProfiles) -> dict[str, np.ndarray]:
    """Fluid-phase profiles over y as columns (SI units): y at the cell centres, the means,
    rms, Reynolds, viscous, LES and total shear stresses and the fluid fraction."""
    dy = rc.case.domain.lengths[1] / profiles.ny
    grid_y = (np.arange(profiles.ny) + 0.5) * dy
    return {"y": grid_y, **profiles.means(rc.case.fluid.kinematic_viscosity, dy)}


PARTICLE_COLUMNS = ("position", "velocity", "omega", "hydro_force", "hydro_torque")


def particle_rows(
    model: ParticleFluidModel, phase: int, t: float, ids: list[int] | None = None
) -> list[dict]:
    """One row per mobile sphere (those of ``ids`` only, when given): id, position,
    velocity, angular velocity and the hydrodynamic and contact loads of the last step
    (SI units)."""
    p = model.particles
    rows = []
    chosen = ~p.fixed
    if ids is not None:
        chosen &= np.isin(p.ids, np.asarray(ids, dtype=np.int64))
    for i in np.flatnonzero(chosen):
        row = {"phase": phase, "time": t, "id": int(p.ids[i])}
        for name in (*PARTICLE_COLUMNS, "contact_force"):
            values = getattr(p, name)[i]
            for axis, v in zip("xyz", values, strict=True):
                row[f"{name}_{axis}"] = float(v)
        rows.append(row)
    return rows
