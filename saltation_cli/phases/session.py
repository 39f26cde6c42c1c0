"""The life of a run: the lock, the stop signals, the manifest's status, and where a
restart continues from. The CLI calls these and prints what they return.

:func:`drive` runs (or continues) the pipeline under the run directory's lock, with
SIGINT / SIGTERM turned into a checkpoint and a clean stop, and a blow-up recorded with the
last good checkpoint. :func:`restart_point` finds what ``saltate restart`` continues: the
run's case (refused when its physics changed), the checkpoint (the newest valid one, or
the one asked for), and it sets aside the checkpoints after it.
"""

from __future__ import annotations

import signal
from dataclasses import dataclass, field
from pathlib import Path

from saltation_cli.config.loading import read_case_file
from saltation_cli.config.resolve import ResolvedCase, resolve_case
from saltation_cli.io.run_directory import FollowerRunDirectory, RunDirectory, physics_hash
from saltation_cli.phases.checkpoint_set import (
    newest_readable,
    read_for_block,
    read_whole,
    set_aside_after_any,
)
from saltation_cli.phases.pipeline import Interrupted, Pipeline, StopRequest
from saltation_cli.simulation import RunFailure


class RestartRefused(ValueError):
    """``saltate restart`` cannot continue this run as asked (bad input: exit 2)."""


@dataclass
class Outcome:
    """How :func:`drive` ended: ``status`` "finished", "interrupted" (``signum``,
    ``checkpoint`` written) or "failed" (``failure``, the ``last_checkpoint`` kept);
    ``compile_seconds`` numba spent compiling."""

    status: str
    signum: int | None = None
    checkpoint: Path | None = None
    failure: str | None = None
    last_checkpoint: str | None = None
    compile_seconds: float = 0.0


def drive(
    rc: ResolvedCase,
    run: RunDirectory,
    threads: int,
    resume: tuple[dict, dict] | None,
    progress=None,
    compile_status=None,
    *,
    locked: bool = False,
    comm=None,
) -> Outcome:
    """Run (or continue from ``resume``, a checkpoint's (groups, meta)) the pipeline of
    ``rc`` into ``run`` under its lock (taken unless ``locked``), with SIGINT/SIGTERM
    written to a checkpoint; the manifest's status says how it ended. ``comm``: the
    ranks of a distributed run (every rank calls this; all end alike)."""
    if not locked:
        run.lock()
    stop = StopRequest()
    previous = {sig: signal.signal(sig, stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    pipeline = None
    try:
        pipeline = Pipeline(rc, run, threads, progress, stop, compile_status, comm=comm)
        run.manifest["status"] = "running"
        run.write_manifest()
        pipeline.run(resume)
        return Outcome("finished", compile_seconds=pipeline.compile_time.seconds)
    except Interrupted as exc:
        run.manifest["status"] = "interrupted"
        run.write_manifest()
        run.log(str(exc))
        return Outcome("interrupted", signum=exc.signum, checkpoint=exc.checkpoint)
    except RunFailure as exc:
        run.manifest["status"] = "failed"
        run.manifest["failure"] = str(exc)
        run.write_manifest()
        run.log(f"failed: {exc}")
        return Outcome(
            "failed", failure=str(exc), last_checkpoint=run.manifest.get("last_checkpoint")
        )
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        run.unlock()


@dataclass
class RestartPoint:
    """What ``saltate restart`` continues: the run and its case, the checkpoint (``path``,
    its ``groups`` and ``meta``); ``finished`` when the run had finished (nothing to do);
    the damaged checkpoints ``skipped`` (path, reason) and those ``set_aside``."""

    run: RunDirectory
    rc: ResolvedCase
    path: Path | None = None
    groups: dict = field(default_factory=dict)
    meta: dict = field(default_factory=dict)
    finished: bool = False
    skipped: list = field(default_factory=list)
    set_aside: list = field(default_factory=list)


def restart_point(
    run_dir: Path, from_checkpoint: Path | None = None, allow_changes: bool = False
) -> RestartPoint:
    """Open ``run_dir`` for a restart and take its lock.

    Raises
    ------
    RestartRefused
        The case's physics changed since the run began (unless ``allow_changes``), or the
        directory is locked by a live run.
    saltation_cli.config.errors.CaseError
        The run's ``case.toml`` is invalid.
    saltation_cli.io.run_directory.RunDirectoryError, saltation_cli.io.checkpoint.CheckpointError
        Not a run directory; no valid checkpoint.
    """
    from saltation_cli.io.run_directory import RunDirectoryError

    run = RunDirectory.open(run_dir)
    case_path = run.path / "case.toml"
    base = Path(run.manifest.get("case_dir") or run.path)
    rc = resolve_case(read_case_file(case_path), base if base.is_dir() else run.path)
    recorded = run.manifest.get("case_physics")
    if recorded is not None and physics_hash(rc.case) != recorded and not allow_changes:
        raise RestartRefused(
            f"{case_path} was changed in a way that alters the physics since the run began"
            " (only [output] and [run] threads may change); undo the change, or pass"
            " --allow-changes to continue with it"
        )
    if from_checkpoint is not None:
        path = from_checkpoint  # as given, in the run directory, or in its checkpoints
        for candidate in (run.path / from_checkpoint, run.path / "checkpoints" / from_checkpoint):
            if not path.exists() and candidate.exists():
                path = candidate
        groups, meta = read_whole(path)
        skipped = []
    else:
        path, groups, meta, skipped = newest_readable(run.path / "checkpoints")
    point = RestartPoint(run, rc, path, groups, meta, skipped=skipped)
    if run.manifest.get("status") == "finished" and from_checkpoint is None:
        point.finished = True
        return point
    try:
        run.lock()  # before anything in the run directory changes
    except RunDirectoryError as exc:
        raise RestartRefused(str(exc)) from None
    for bad, reason in skipped:
        run.log(f"restart: skipped {bad.name}: {reason}")
    # checkpoints after the one continued (skipped damaged ones, or a branch abandoned by
    # --from) would sort before the new ones: set them aside, not deleted
    for later in set_aside_after_any(run.path / "checkpoints", path):
        run.log(f"restart: set aside {later.name} (after the checkpoint continued)")
        point.set_aside.append(later)
    run.log(f"restart from {path.name}")
    return point


def restart_on_ranks(
    run_dir: Path, from_checkpoint: Path | None, allow_changes: bool, comm
) -> RestartPoint:
    """:func:`restart_point` for every rank of a distributed restart: rank 0 opens the
    run (the lock, the checks, the damaged and later checkpoints set aside) and tells the
    others what it found; each rank then reads the checkpoint for its own block (of the
    process grid this rank count gives the saved grid: any rank count continues any
    checkpoint). Raises on every rank what rank 0's :func:`restart_point` raised
    (RestartRefused carrying its message)."""
    from saltation_cli.model import ghost_width
    from saltation_cli.parallel.decomposition import decomposition_for

    point, failure = None, None
    if comm.Get_rank() == 0:
        try:
            point = restart_point(run_dir, from_checkpoint, allow_changes)
        except Exception as exc:  # told to every rank, raised there
            failure = exc
    told = comm.bcast(
        (
            None if failure is None else (type(failure).__name__, str(failure)),
            None if point is None else (point.finished, str(point.path), point.meta),
        ),
        root=0,
    )
    if failure is not None:
        raise failure
    if told[0] is not None:
        raise RestartRefused(told[0][1])
    finished, path, meta = told[1]
    if comm.Get_rank() == 0:
        return point
    run = FollowerRunDirectory.open(run_dir)
    base = Path(run.manifest.get("case_dir") or run.path)
    rc = resolve_case(read_case_file(run.path / "case.toml"), base if base.is_dir() else run.path)
    point = RestartPoint(run, rc, Path(path), finished=finished)
    if finished:
        return point
    offset, cells = (0, 0, 0), None
    if meta.get("model") is not None:
        saved = tuple(int(n) for n in meta["model"]["cells"])
        d = decomposition_for(saved, comm.Get_size(), rc.case.run.decomposition, ghost_width(rc))
        offset, cells = d.block(comm.Get_rank())
    if cells is None:
        point.groups, point.meta = read_for_block(point.path, (0, 0, 0), None)
    else:
        point.groups, point.meta = read_for_block(point.path, offset, cells)
    return point
