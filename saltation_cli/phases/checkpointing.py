"""What a checkpoint of the engine holds, and the engine set back to one.

A checkpoint is the model's prognostic state (:mod:`saltation_cli.phases.model_state`)
plus where the pipeline stands: the phase and whether it is done; within a timed phase its
start and end times, the steps done, every writer's next time (``triggers``) and the
statistics writer's sums; the bed of a particle case before a model carries it; the sizes
of the files the run appends to (a restart cuts them back to these sizes); the case's
physics hash. Layout: ``groups`` (HDF5 groups of arrays) and ``meta`` (JSON); see
:mod:`saltation_cli.io.checkpoint` for the file itself.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from saltation_cli.model import ParticleFluidModel, particle_state
from saltation_cli.phases.model_state import model_groups, restore_model

if TYPE_CHECKING:
    from saltation_cli.phases.pipeline import Pipeline

# files the run appends to: a checkpoint records their sizes, a restart cuts them back
APPENDED = ("diagnostics.csv", "particles.csv")


def checkpoint_content(
    engine: Pipeline, i: int, done: bool, within: dict | None
) -> tuple[dict[str, dict[str, np.ndarray]], dict]:
    """(groups, meta) of a checkpoint of phase ``i`` (``within``: the position in it)."""
    groups: dict[str, dict[str, np.ndarray]] = {}
    meta: dict = {"phase": i, "phase_done": done, "model": None}
    if engine.model is not None:
        groups, meta["model"] = model_groups(engine.model)
    bed = engine.bed
    if bed is not None and not isinstance(engine.model, ParticleFluidModel):
        groups["bed"] = {"position": bed.position, "diameter": bed.diameter, "fixed": bed.fixed}
    if within is not None:
        meta["within"] = within
        for writer in engine.writers:  # the statistics sums
            arrays, info = writer.state()
            groups |= arrays
            meta["within"] |= info
    run = engine.run_dir.path
    meta["files"] = {  # 0: not written yet
        name: (path.stat().st_size if path.exists() else 0)
        for name, path in ((n, run / n) for n in APPENDED)
    }
    meta["case_physics"] = engine.run_dir.manifest.get("case_physics")
    return groups, meta


def restore_content(engine: Pipeline, groups: dict, meta: dict) -> tuple[int, dict | None]:
    """Set ``engine`` to a checkpoint; return (the first phase to run, the position in it,
    with ``arrays``: the writers' saved arrays)."""
    rc = engine.rc
    if meta.get("model") is not None:
        engine.model = restore_model(
            rc, groups, meta["model"], engine.threads, comm=getattr(engine, "comm", None)
        )
    if "bed" in groups:
        bed = groups["bed"]
        engine.bed = particle_state(rc, bed["position"], bed["diameter"], bed["fixed"])
    for name, size in meta.get("files", {}).items() if engine.run_dir.writes else ():
        target = engine.run_dir.path / name
        if target.exists() and size == 0:  # begun after the checkpoint: begin anew
            target.unlink()
        elif target.exists() and target.stat().st_size > size:
            with open(target, "r+b") as f:  # what was written after the checkpoint
                f.truncate(size)
    manifest = engine.run_dir.manifest
    phases = manifest.get("phases", [])
    manifest["phases"] = [e for e in phases if e["index"] < meta["phase"]] + (
        [e for e in phases if e["index"] == meta["phase"]] if meta["phase_done"] else []
    )
    if meta["phase_done"]:
        return meta["phase"] + 1, None
    within = dict(meta["within"])
    within["arrays"] = {name: groups[name] for name in ("profiles", "grains") if name in groups}
    return meta["phase"], within
