"""The phase engine: runs the case's phase list in order into a run directory.

Phases (SPEC §3 "Pipeline", the paper's Section III.A): ``bed`` builds or imports the bed;
``les_spinup`` runs the LES closure on the grid coarsened by ``grid.les_coarsening`` with
the whole bed fixed; ``interpolate`` moves the flow onto the DNS grid, divergence-free;
``dns_develop`` and ``statistics`` run the DNS (the bed still fixed before ``release``,
statistics sampled in ``statistics``); ``release`` frees the mobile spheres; ``simulate``
is the generic advance of validation cases (mobile spheres free, LES on request).

Every phase end and every ``output.checkpoint`` time writes a checkpoint (the model's
state, :mod:`saltation_cli.phases.model_state`, and where the pipeline stands: phase,
steps done in it, its end time, the schedules' next times, the statistics sums and the
sizes of the appended CSV files). :meth:`Pipeline.run` continues from one bit for bit.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from saltation_cli.bed.sphere_file import SphereSet
from saltation_cli.compile_time import CompileRecorder
from saltation_cli.config.resolve import ResolvedCase
from saltation_cli.fluid.diagnostics import diagnose, kinetic_energy
from saltation_cli.io.checkpoint import prune, write_checkpoint
from saltation_cli.io.run_directory import RunDirectory
from saltation_cli.model import FluidModel, ParticleFluidModel, particle_state
from saltation_cli.phases.model_state import model_groups, restore_model
from saltation_cli.simulation import Trigger, advance
from saltation_cli.state import ParticleState
from saltation_cli.stats.profiles import SUMS, PlaneProfiles
from saltation_cli.stats.sampling import FluidFraction, GrainStatistics


class NotAvailable(RuntimeError):
    """A phase or feature of the case that this version cannot run yet (exit 1)."""


class Interrupted(RuntimeError):
    """The run was stopped by a signal after writing a checkpoint (``signum``)."""

    def __init__(self, signum: int, checkpoint: Path) -> None:
        super().__init__(f"interrupted by signal {signum}; checkpoint {checkpoint}")
        self.signum = signum
        self.checkpoint = checkpoint


# (phase label, step in phase, t, dt, cfl, phase start time, phase end time, extras: a
# callable giving {"divergence": last diagnostics' relative divergence or None, "moving":
# mobile spheres faster than u_tau / 10, or None without spheres})
ProgressFn = Callable[[str, int, float, float, float, float, float, Callable], None]
# (phase label, compiling: True when a numba compilation starts, False when it ends,
# seconds compiled in the phase so far)
CompileStatusFn = Callable[[str, bool, float], None]

# files the run appends to: a checkpoint records their sizes, a restart cuts them back
APPENDED = ("diagnostics.csv", "particles.csv")
DNS_KINDS = ("dns_develop", "statistics", "release", "simulate")


class StopRequest:
    """Set by a signal handler (``signum``); the engine checkpoints and stops after the
    step in progress."""

    def __init__(self) -> None:
        self.signum: int | None = None

    def __call__(self, signum, _frame=None) -> None:
        self.signum = signum


class Pipeline:
    """Runs ``rc``'s phases into ``run``.

    Parameters
    ----------
    rc : the resolved case; run : the run directory; threads : numba threads.
    progress : called after every step (see ``ProgressFn``).
    stop : a :class:`StopRequest` polled after every step.
    compile_status : called when numba starts and ends compiling kernels (see
        ``CompileStatusFn``); the first run on a fresh install compiles them all.

    Attributes
    ----------
    compile_time : the :class:`~saltation_cli.compile_time.CompileRecorder` of the run
        (installed while :meth:`run` runs). Each phase's entry in the manifest gets the
        seconds numba spent compiling in it, model set-up included (``compile_seconds``),
        and the function signatures it compiled, numba's own helpers included
        (``numba_compilations``); the manifest's ``compile_seconds`` is their sum.
    """

    def __init__(
        self,
        rc: ResolvedCase,
        run: RunDirectory,
        threads: int,
        progress: ProgressFn | None = None,
        stop: StopRequest | None = None,
        compile_status: CompileStatusFn | None = None,
    ) -> None:
        self.rc = rc
        self.run_dir = run
        self.threads = threads
        self.progress = progress
        self.stop = stop or StopRequest()
        self.model: FluidModel | None = None
        self.bed: ParticleState | None = None
        self.uses_les = any(getattr(p, "les", False) for p in rc.case.phases)
        self.profiles: PlaneProfiles | None = None
        self.grains: GrainStatistics | None = None
        self.compile_status = compile_status
        self.compile_time = CompileRecorder(self._compiling)
        self._label = ""
        self._compile_mark = self.compile_time.mark()

    # -- the loop ---------------------------------------------------------------------
    def run(self, resume: tuple[dict, dict] | None = None) -> FluidModel | None:
        """Run every phase (from a checkpoint's ``(groups, meta)`` when given)."""
        phases = self.rc.case.phases
        first, within = 0, None
        if resume is not None:
            first, within = self._restore(*resume)
        with self.compile_time:
            for i in range(first, len(phases)):
                self._phase(i, phases[i], within if i == first else None)
        self.run_dir.manifest["status"] = "finished"
        self.run_dir.write_manifest()
        return self.model

    def _phase(self, i: int, phase, within: dict | None) -> None:
        kind = phase.kind
        label = phase.name or f"{i}:{kind}"
        wall0 = time.perf_counter()
        started = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        self.run_dir.log(f"phase {label}: {'continued' if within else 'started'}")
        self._label, self._compile_mark = label, self.compile_time.mark()
        entry = {"index": i, "kind": kind, "name": phase.name, "start": started}
        if kind == "bed":
            self._bed(i)
        elif kind == "interpolate":
            entry |= self._interpolate()
        else:
            entry |= self._timed(i, phase, label, within)
        entry["end"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        entry.setdefault("wall_seconds", time.perf_counter() - wall0)
        seconds, compiled = self.compile_time.since(self._compile_mark)
        entry["compile_seconds"] = seconds
        entry["numba_compilations"] = compiled
        if isinstance(self.model, ParticleFluidModel):
            p = self.model.particles
            entry["mobile_spheres"] = int((~p.fixed).sum())
        manifest = self.run_dir.manifest
        manifest["phases"].append(entry)
        manifest["compile_seconds"] = sum(e.get("compile_seconds", 0.0) for e in manifest["phases"])
        self.run_dir.write_manifest()
        self._checkpoint(i, done=True)
        compiling = f"; numba compiled kernels for {seconds:.1f} s" if compiled else ""
        self.run_dir.log(f"phase {label}: done in {entry['wall_seconds']:.1f} s{compiling}")

    def _compiling(self, active: bool, seconds: float) -> None:
        """The recorder's status callback: tell ``compile_status`` with the phase label."""
        if self.compile_status is not None:
            self.compile_status(self._label, active, seconds - self._compile_mark[0])

    # -- bed and interpolation ----------------------------------------------------------
    def _bed(self, i: int) -> None:
        from saltation_cli.bed.build import build_bed
        from saltation_cli.io.particles_xdmf import write_spheres_xdmf

        spheres, fixed = build_bed(self.rc)
        self.bed = particle_state(self.rc, spheres.position, spheres.diameter, fixed)
        (self.run_dir.path / "particles").mkdir(exist_ok=True)
        write_spheres_xdmf(
            self.run_dir.path / "particles" / "bed.h5",
            SphereSet(spheres.position, spheres.diameter, fixed),
        )
        self.run_dir.log(f"bed: {len(fixed)} spheres, {int((~fixed).sum())} mobile")

    def _interpolate(self) -> dict:
        from saltation_cli.fluid.interpolate import refine_velocity

        coarse = self.model
        if coarse is None:
            raise NotAvailable("interpolate needs a flow to interpolate (an les_spinup before)")
        fine = self._build(self.rc.dns_cells, hold=getattr(coarse, "held", True), les=self.uses_les)
        fine.state.vel[...] = refine_velocity(
            coarse.grid, coarse.state.vel, fine.grid, solver=fine.solver
        )
        fine.state.clock.time = coarse.state.clock.time
        fine.state.clock.step = coarse.state.clock.step
        if isinstance(fine, ParticleFluidModel):
            fine.coupling.start(fine.state.vel)  # the inner integrals of the new field
        self.model = fine
        e0 = kinetic_energy(coarse.grid, coarse.state.vel)
        e1 = kinetic_energy(fine.grid, fine.state.vel)
        self.run_dir.log(
            f"interpolated {'x'.join(map(str, coarse.grid.cells))} ->"
            f" {'x'.join(map(str, fine.grid.cells))}: kinetic energy {e0:.6g} -> {e1:.6g}"
            f" m^2/s^2 (ratio {e1 / e0 if e0 else float('nan'):.4f})"
        )
        return {"kinetic_energy_coarse": e0, "kinetic_energy_fine": e1}

    def _build(self, cells, *, hold: bool, les: bool = False) -> FluidModel:
        """A model on ``cells``: the bed built before (or the case's) for particle cases."""
        rc = self.rc
        if rc.case.particles is None:
            return FluidModel.from_case(rc, cells=cells, les=les, workers=self.threads)
        particles = None
        if isinstance(self.model, ParticleFluidModel):
            old = self.model
            particles = old.particles
            particles.fixed[...] = old.free_fixed
        elif self.bed is not None:
            particles = self.bed
        return ParticleFluidModel.from_case(
            rc, cells=cells, les=les, workers=self.threads, particles=particles, hold=hold
        )

    # -- timed phases -------------------------------------------------------------------
    def _model_for(self, phase) -> FluidModel:
        rc = self.rc
        kind = phase.kind
        if kind == "les_spinup":
            m = self.model
            if m is None or m.grid.cells != tuple(rc.les_cells):
                m = self._build(rc.les_cells, hold=True, les=True)
            m.solver.set_les(True)
            return m
        m = self.model
        if m is None:
            released = kind in ("release", "simulate")
            m = self._build(rc.dns_cells, hold=not released, les=self.uses_les)
        elif m.grid.cells != tuple(rc.dns_cells):
            raise NotAvailable(f"the '{kind}' phase runs on the DNS grid: interpolate first")
        if kind in ("release", "simulate") and getattr(m, "held", False):
            m.release()
            self.run_dir.log(f"released {int((~m.particles.fixed).sum())} mobile spheres")
        if m.solver._nu_t is not None:
            m.solver.set_les(bool(getattr(phase, "les", False)))
        return m

    def _timed(self, i: int, phase, label: str, within: dict | None) -> dict:
        rc = self.rc
        case = rc.case
        big_t = rc.scales.big_t
        if within is None:
            self.model = self._model_for(phase)
        model = self.model
        t0 = within["t0"] if within else model.state.clock.time
        t_end = within["t_end"] if within else t0 + phase.seconds(big_t)
        steps_done = within["steps"] if within else 0
        work = np.empty(model.grid.cells)
        run = self.run_dir
        last_divergence = [None]

        def record(_n, _t, dt):  # streamed, so a long run can be watched
            row = {"phase": i, **diagnose(model.solver, model.state, dt, work).as_dict()}
            last_divergence[0] = row["max_divergence"]
            if isinstance(model, ParticleFluidModel):
                # the immersed boundaries' health: slip left before the last sweep [m/s],
                # the sweeps done and the DEM sub-steps of the last step
                row["ibm_max_slip"] = model.coupling.max_slip
                row["ibm_sweeps"] = model.coupling.sweeps_done
                row["dem_substeps"] = model.last_substeps
            run.append_rows("diagnostics.csv", [row])

        named: dict[str, Trigger] = {}
        callbacks = []

        def schedule(name, sched, fn):
            if sched is None:
                return
            trig = Trigger.from_schedule(sched, big_t, t0)
            if within and name in within["triggers"]:
                trig._next_time = within["triggers"][name]
            named[name] = trig
            callbacks.append((trig, fn))

        schedule("diagnostics", case.output.diagnostics, record)
        self.profiles = None
        if phase.kind == "statistics" or getattr(phase, "statistics", False):
            if case.output.statistics is not None:
                self.profiles = PlaneProfiles(model.grid.cells[1])
                if within and "profiles" in within:
                    prof = within["profiles"]
                    self.profiles.samples = prof["samples"]
                    for name in SUMS:
                        self.profiles.sums[name][...] = prof["sums"][name]
                    self.profiles.plane_cells = prof.get("plane_cells", 1)
                profiles = self.profiles
                fluid = FluidFraction(model)

                grains = None
                if isinstance(model, ParticleFluidModel) and not model.held:
                    grains = self._grain_statistics(model, within)

                def sample(_n, _t, _dt):
                    profiles.sample(model.grid, model.state.vel, fluid(), model.solver.nu_t)
                    if grains is not None:
                        grains.sample(model.particles)

                schedule("statistics", case.output.statistics, sample)
        out = case.output
        if isinstance(model, ParticleFluidModel) and (out.particles or out.histories):
            own = out.histories is not None  # the CSV rows on their own schedule

            def history(_n, t, _dt):
                rows = particle_rows(model, i, t, out.history_spheres)
                run.append_rows("particles.csv", rows)

            def track(_n, t, _dt):
                if not own:
                    history(_n, t, _dt)
                self._particle_snapshot()

            if within is None:
                if out.particles is not None:
                    track(0, t0, 0.0)
                if own:
                    history(0, t0, 0.0)
            schedule("particles", out.particles, track)
            schedule("histories", out.histories, history)
        if case.output.fields is not None:
            schedule("fields", case.output.fields, lambda *_: self._field_snapshot())
        ckpt = None
        if case.output.checkpoint is not None:
            ckpt = Trigger.from_schedule(case.output.checkpoint, big_t, t0)
            if within and "checkpoint" in within["triggers"]:
                ckpt._next_time = within["triggers"]["checkpoint"]
            named["checkpoint"] = ckpt

        def position(n):
            return {"t0": t0, "t_end": t_end, "steps": n, "triggers": _times(named)}

        def after_step(n):
            if ckpt is not None and ckpt.due(n, model.state.clock.time):
                self._checkpoint(i, done=False, within=position(n))
            if self.stop.signum is not None:
                path = self._checkpoint(i, done=False, within=position(n))
                raise Interrupted(self.stop.signum, path)

        moving_speed = 0.1 * (rc.scales.u_tau or 0.01)  # [m/s]

        def extras():
            moving = None
            if isinstance(model, ParticleFluidModel):
                p = model.particles
                speed = np.linalg.norm(p.velocity[~p.fixed], axis=1)
                moving = int((speed > moving_speed).sum())
            return {"divergence": last_divergence[0], "moving": moving}

        step = None
        if self.progress is not None:
            progress = self.progress

            def step(n, t, dt, cfl):
                progress(label, n, t, dt, cfl, t0, t_end, extras)

        result = advance(
            model,
            0.0,
            case.numerics,
            callbacks,
            step,
            steps_done=steps_done,
            t_end=t_end,
            after_step=after_step,
        )
        entry = {
            "steps": result.steps,
            "start_time": t0,
            "end_time": result.end_time,
            "wall_seconds": result.wall_seconds,
        }
        if self.profiles is not None and self.profiles.samples:
            path = run.write_table(
                f"stats/profiles_phase{i}.csv", profile_columns(rc, self.profiles)
            )
            entry["profiles"] = str(path.relative_to(run.path))
            entry["samples"] = self.profiles.samples
        if self.grains is not None and self.grains.profiles.samples:
            entry |= self.grains.write(run, i, rc)
        self.profiles = None
        self.grains = None
        return entry

    def _grain_statistics(self, model, within) -> GrainStatistics:
        grains = GrainStatistics.start(self.rc, model.particles)
        if within and "grains" in within:
            grains.restore(within["grains"])
        self.grains = grains
        return grains

    # -- output -------------------------------------------------------------------------
    def _field_snapshot(self) -> None:
        from saltation_cli.io.fields import write_flow_snapshot

        m = self.model
        solid = None
        if isinstance(m, ParticleFluidModel):
            from saltation_cli.particles.volume_fraction import solid_fraction

            solid = solid_fraction(m.grid, m.particles.position, m.particles.radius)
        s = m.state
        write_flow_snapshot(
            self.run_dir.path / "fields", m.grid, s.vel, s.p, s.clock.time, s.clock.step, solid
        )

    def _particle_snapshot(self) -> None:
        from saltation_cli.io.particles_xdmf import write_spheres_xdmf

        p = self.model.particles
        folder = self.run_dir.path / "particles"
        folder.mkdir(exist_ok=True)
        step = self.model.state.clock.step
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

    # -- checkpoints --------------------------------------------------------------------
    def _checkpoint(self, i: int, *, done: bool, within: dict | None = None) -> Path:
        groups: dict[str, dict[str, np.ndarray]] = {}
        meta: dict = {"phase": i, "phase_done": done, "model": None}
        if self.model is not None:
            groups, meta["model"] = model_groups(self.model)
        if self.bed is not None and not isinstance(self.model, ParticleFluidModel):
            groups["bed"] = {
                "position": self.bed.position,
                "diameter": self.bed.diameter,
                "fixed": self.bed.fixed,
            }
        if within is not None:
            meta["within"] = within
            if self.profiles is not None:
                meta["within"]["profiles"] = {
                    "samples": self.profiles.samples,
                    "plane_cells": self.profiles.plane_cells,
                }
                groups["profiles"] = dict(self.profiles.sums)
            if self.grains is not None:
                arrays, info = self.grains.state()
                groups["grains"] = arrays
                meta["within"]["grains"] = info
        meta["files"] = {  # 0: not written yet
            name: (path.stat().st_size if path.exists() else 0)
            for name, path in ((n, self.run_dir.path / n) for n in APPENDED)
        }
        meta["case_physics"] = self.run_dir.manifest.get("case_physics")
        step = self.model.state.clock.step if self.model is not None else 0
        folder = self.run_dir.path / "checkpoints"
        path = write_checkpoint(folder, _checkpoint_step(i, step), groups, meta)
        prune(folder, self.rc.case.output.checkpoints_kept)
        self.run_dir.manifest["last_checkpoint"] = str(path.relative_to(self.run_dir.path))
        self.run_dir.write_manifest()
        return path

    def _restore(self, groups: dict, meta: dict) -> tuple[int, dict | None]:
        """Set the engine to a checkpoint; return (first phase to run, position in it)."""
        if meta.get("model") is not None:
            self.model = restore_model(self.rc, groups, meta["model"], self.threads)
        if "bed" in groups:
            bed = groups["bed"]
            self.bed = particle_state(self.rc, bed["position"], bed["diameter"], bed["fixed"])
        for name, size in meta.get("files", {}).items():
            target = self.run_dir.path / name
            if target.exists() and size == 0:  # begun after the checkpoint: begin anew
                target.unlink()
            elif target.exists() and target.stat().st_size > size:
                with open(target, "r+b") as f:  # what was written after the checkpoint
                    f.truncate(size)
        self.run_dir.manifest["phases"] = [
            e for e in self.run_dir.manifest.get("phases", []) if e["index"] < meta["phase"]
        ] + (
            [e for e in self.run_dir.manifest["phases"] if e["index"] == meta["phase"]]
            if meta["phase_done"]
            else []
        )
        if meta["phase_done"]:
            return meta["phase"] + 1, None
        within = dict(meta["within"])
        if "profiles" in within:
            within["profiles"] = {**within["profiles"], "sums": groups["profiles"]}
        if "grains" in within:
            within["grains"] = {**within["grains"], "arrays": groups["grains"]}
        return meta["phase"], within


def _checkpoint_step(phase: int, step: int) -> int:
    """Checkpoint number: the step, with the phase index in front so that a phase end with
    no step taken (bed, interpolate) still sorts after the phase before it."""
    return phase * 10**12 + step


def _times(named: dict[str, Trigger]) -> dict[str, float]:
    return {name: trig._next_time for name, trig in named.items()}


def run_case(
    rc: ResolvedCase, run: RunDirectory, threads: int, progress: ProgressFn | None = None
) -> FluidModel | None:
    """Run every phase of ``rc`` and record it in ``run``; return the final model."""
    return Pipeline(rc, run, threads, progress).run()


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
