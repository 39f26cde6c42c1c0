"""A timed phase: advance the model to the phase's end time with its writers.

The phase kinds that advance the flow (``les_spinup``, ``dns_develop``, ``statistics``,
``release``, ``simulate``) differ only in the model they run and whether they sample
statistics; this module is what they share. One step of the loop
(:func:`~saltation_cli.simulation.advance`): the adaptive dt, the model's step, the
blow-up checks, the writers due (:mod:`saltation_cli.phases.writers`, in their order),
the progress line, then the engine's after-step (a checkpoint when due, a stop request).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from saltation_cli.model import FluidModel, ParticleFluidModel
from saltation_cli.phases.writers import (
    CheckpointSchedule,
    DiagnosticsWriter,
    FieldWriter,
    HistoryWriter,
    ParticleSnapshotWriter,
    StatisticsWriter,
    particle_rows,
)
from saltation_cli.simulation import Scheduled, advance

if TYPE_CHECKING:
    from saltation_cli.phases.pipeline import Pipeline


def build_writers(
    engine: Pipeline, i: int, phase, model: FluidModel, t0: float, fresh: bool
) -> tuple[list[Scheduled], CheckpointSchedule | None]:
    """The phase's writers in their order, and its checkpoint schedule (or None).

    ``fresh``: the phase starts now (not continued from a checkpoint), so the particle
    snapshot and history rows of its start time are written at once.
    """
    rc = engine.rc
    out = rc.case.output
    big_t = rc.scales.big_t
    run = engine.run_dir
    writers: list[Scheduled] = [DiagnosticsWriter(out.diagnostics, big_t, t0, model, run, i)]
    sampling = phase.kind == "statistics" or getattr(phase, "statistics", False)
    if sampling and out.statistics is not None:
        writers.append(StatisticsWriter(out.statistics, big_t, t0, model, rc))
    if isinstance(model, ParticleFluidModel) and (out.particles or out.histories):
        ids = out.history_spheres
        history = None
        if out.histories is not None:
            history = HistoryWriter(out.histories, big_t, t0, model, run, i, ids)
        if out.particles is not None:
            rows = None
            if history is None:  # the rows go with the snapshots

                def rows(_n, t, _dt):
                    run.append_rows("particles.csv", particle_rows(model, i, t, ids))

            snapshot = ParticleSnapshotWriter(out.particles, big_t, t0, model, run, rows)
            writers.append(snapshot)
            if fresh:
                snapshot.write(0, t0, 0.0)
        if history is not None:
            if fresh:
                history.write(0, t0, 0.0)
            writers.append(history)
    if out.fields is not None:
        writers.append(FieldWriter(out.fields, big_t, t0, model, run))
    ckpt = None
    if out.checkpoint is not None:
        ckpt = CheckpointSchedule(out.checkpoint, big_t, t0)
    return writers, ckpt


def run_timed(engine: Pipeline, i: int, phase, label: str, within: dict | None) -> dict:
    """Advance ``engine.model`` through phase ``i`` (from ``within``, a checkpoint's
    position in it, when continued); return the phase's manifest entries."""
    rc = engine.rc
    model = engine.model
    t0 = within["t0"] if within else model.state.clock.time
    t_end = within["t_end"] if within else t0 + phase.seconds(rc.scales.big_t)
    steps_done = within["steps"] if within else 0
    writers, ckpt = build_writers(engine, i, phase, model, t0, fresh=within is None)
    scheduled = writers + ([ckpt] if ckpt is not None else [])
    if within:
        arrays, meta = within.get("arrays", {}), within
        for w in scheduled:
            if w.name in within["triggers"]:
                w.restore(within["triggers"][w.name], arrays, meta)
    engine.writers = scheduled

    def position(n):
        return {
            "t0": t0,
            "t_end": t_end,
            "steps": n,
            "triggers": {w.name: w.next_time for w in scheduled},
        }

    def after_step(n):
        if ckpt is not None and ckpt.due(n, model.state.clock.time):
            engine.checkpoint(i, done=False, within=position(n))
        engine.stop_if_requested(i, position(n))

    diagnostics = writers[0]
    moving_speed = 0.1 * (rc.scales.u_tau or 0.01)  # [m/s]

    def extras():
        moving = None
        if isinstance(model, ParticleFluidModel):
            p = model.particles
            speed = np.linalg.norm(p.velocity[~p.fixed], axis=1)
            moving = int((speed > moving_speed).sum())
        return {"divergence": diagnostics.last_divergence, "moving": moving}

    step = None
    if engine.progress is not None:
        progress = engine.progress

        def step(n, t, dt, cfl):
            progress(label, n, t, dt, cfl, t0, t_end, extras)

    result = advance(
        model,
        0.0,
        rc.case.numerics,
        writers,
        step,
        steps_done=steps_done,
        t_end=t_end,
        after_step=after_step,
    )
    entry = {
        "steps": result.steps,
        "start_time": t0,
        "end_time": result.end_time,
    }  # the wall seconds: the pipeline's, which cover every segment of a continued phase
    for w in writers:
        if isinstance(w, StatisticsWriter):
            entry |= w.finish(engine.run_dir, i)
    engine.writers = []
    return entry
