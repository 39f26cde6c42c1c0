"""The phase engine: runs the case's phase list in order into a run directory.

Phases (SPEC §3 "Pipeline", the paper's Section III.A), one module each, found by kind in
:data:`saltation_cli.phases.registry.PHASE_KINDS`: ``bed`` builds or imports the bed
(:mod:`~saltation_cli.phases.bed`); ``les_spinup`` runs the LES closure on the grid
coarsened by ``grid.les_coarsening`` with the whole bed fixed
(:mod:`~saltation_cli.phases.les_spinup`); ``interpolate`` moves the flow onto the DNS grid,
divergence-free (:mod:`~saltation_cli.phases.interpolate`); ``dns_develop`` and
``statistics`` run the DNS (the bed still fixed before ``release``, statistics sampled in
``statistics``), ``release`` frees the mobile spheres, ``simulate`` is the generic advance
of validation cases (:mod:`~saltation_cli.phases.dns`). The timed ones share
:mod:`~saltation_cli.phases.timed` and its writers (:mod:`~saltation_cli.phases.writers`).

Every phase end and every ``output.checkpoint`` time writes a checkpoint (the model's
state and where the pipeline stands: :mod:`saltation_cli.phases.checkpointing`).
:meth:`Pipeline.run` continues from one bit for bit.

On the ranks of a distributed run (``comm``) every rank runs the engine on its block: the
models are built on the ranks, the checkpoints are sharded
(:mod:`saltation_cli.phases.checkpoint_set`), a stop request on any rank stops all
after the same step, and rank 0 alone writes the run directory's files (the other ranks
hold a :class:`~saltation_cli.io.run_directory.FollowerRunDirectory`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

from saltation_cli.compile_time import CompileRecorder
from saltation_cli.config.resolve import ResolvedCase
from saltation_cli.io.checkpoint import write_checkpoint
from saltation_cli.io.run_directory import RunDirectory
from saltation_cli.model import FluidModel, ParticleFluidModel
from saltation_cli.phases.checkpoint_set import flow_fields, prune_all
from saltation_cli.phases.checkpointing import checkpoint_content, restore_content
from saltation_cli.phases.registry import PHASE_KINDS
from saltation_cli.simulation import Scheduled
from saltation_cli.state import ParticleState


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
    comm : the communicator of a distributed run (module notes); None on one process.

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
        comm=None,
    ) -> None:
        self.rc = rc
        self.comm = comm
        self.run_dir = run
        self.threads = threads
        self.progress = progress
        self.stop = stop or StopRequest()
        self.model: FluidModel | None = None
        self.bed: ParticleState | None = None
        self.uses_les = any(getattr(p, "les", False) for p in rc.case.phases)
        self.writers: list[Scheduled] = []  # the running timed phase's (for checkpoints)
        self.compile_status = compile_status
        self.compile_time = CompileRecorder(self._compiling)
        self._label = ""
        self._phase_wall0 = time.perf_counter()  # the running phase's (see ``_phase``)
        self._phase_start = ""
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
        # A continued phase counts the wall time and keeps the start of its earlier
        # segments (the checkpoint's position carries them, see ``checkpoint``).
        before = within or {}
        wall0 = self._phase_wall0 = time.perf_counter() - before.get("wall_seconds", 0.0)
        started = before.get("start") or time.strftime("%Y-%m-%dT%H:%M:%S%z")
        self._phase_start = started
        self.run_dir.log(f"phase {label}: {'continued' if within else 'started'}")
        self._label, self._compile_mark = label, self.compile_time.mark()
        entry = {"index": i, "kind": kind, "name": phase.name, "start": started}
        entry |= PHASE_KINDS[kind](self, i, phase, label, within)
        entry["end"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        entry.setdefault("wall_seconds", time.perf_counter() - wall0)
        if self.comm is not None:  # every rank's, rank 0 first
            entry["rank_wall_seconds"] = self.comm.allgather(time.perf_counter() - wall0)
            if self.model is not None and self.model.decomposition is not None:
                entry["decomposition"] = list(self.model.decomposition.grid)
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
        self.checkpoint(i, done=True)
        compiling = f"; numba compiled kernels for {seconds:.1f} s" if compiled else ""
        self.run_dir.log(f"phase {label}: done in {entry['wall_seconds']:.1f} s{compiling}")

    def _compiling(self, active: bool, seconds: float) -> None:
        """The recorder's status callback: tell ``compile_status`` with the phase label."""
        if self.compile_status is not None:
            self.compile_status(self._label, active, seconds - self._compile_mark[0])

    # -- what the phase kinds call ----------------------------------------------------
    def build(self, cells, *, hold: bool, les: bool = False) -> FluidModel:
        """A model on ``cells``: the bed built before (or the case's) for particle cases."""
        rc = self.rc
        if rc.case.particles is None:
            return FluidModel.from_case(
                rc, cells=cells, les=les, workers=self.threads, comm=self.comm
            )
        particles = None
        if isinstance(self.model, ParticleFluidModel):
            old = self.model
            particles = old.particles
            particles.fixed[...] = old.free_fixed
        elif self.bed is not None:
            particles = self.bed
        return ParticleFluidModel.from_case(
            rc,
            cells=cells,
            les=les,
            workers=self.threads,
            particles=particles,
            hold=hold,
            comm=self.comm,
        )

    def stop_if_requested(self, i: int, within: dict) -> None:
        """After a step: on a stop request (on any rank), checkpoint and raise
        :class:`Interrupted`."""
        if self.comm is not None:  # every rank stops after the same step
            signals = [s for s in self.comm.allgather(self.stop.signum) if s is not None]
            self.stop.signum = signals[0] if signals else None
        if self.stop.signum is not None:
            path = self.checkpoint(i, done=False, within=within)
            raise Interrupted(self.stop.signum, path)

    # -- checkpoints --------------------------------------------------------------------
    def checkpoint(self, i: int, *, done: bool, within: dict | None = None) -> Path:
        """Write a checkpoint of phase ``i`` (done, or at ``within`` in it); prune old ones.

        A position in a phase also records the phase's start and the wall seconds it has
        run so far, so that a continued phase's manifest entry covers all its segments.
        """
        if within is not None:
            wall = time.perf_counter() - self._phase_wall0
            within = within | {"start": self._phase_start, "wall_seconds": wall}
        groups, meta = checkpoint_content(self, i, done, within)
        step = self.model.state.clock.step if self.model is not None else 0
        folder = self.run_dir.path / "checkpoints"
        number = _checkpoint_step(i, step)
        if self.comm is None:
            path = write_checkpoint(folder, number, groups, meta)
        elif self.model is None:  # no flow yet (after the bed): rank 0 writes it whole
            path = write_checkpoint(folder, number, groups, meta) if self.run_dir.writes else None
            path = self.comm.bcast(path, root=0)
        else:
            path = self._write_sharded(folder, number, groups, meta)
        if self.run_dir.writes:
            prune_all(folder, self.rc.case.output.checkpoints_kept)
        self.run_dir.manifest["last_checkpoint"] = str(path.relative_to(self.run_dir.path))
        self.run_dir.write_manifest()
        return path

    def _write_sharded(self, folder: Path, number: int, groups: dict, meta: dict) -> Path:
        """This rank's shard of the checkpoint (the flow's interior; rank 0's the groups
        alike on every rank and the meta of rank 0, which saw the files' sizes)."""
        from saltation_cli.parallel.shards import write_sharded

        meta = self.comm.bcast(meta, root=0)
        dom = self.model.solver.domain
        fields = flow_fields(groups, dom)
        shared = {name: g for name, g in groups.items() if name != "flow"}
        return write_sharded(
            folder,
            number,
            fields,
            meta,
            (dom.offset, dom.local_cells),
            dom.grid.cells,
            self.model.decomposition.grid,
            self.comm,
            shared=shared,
        )

    def _restore(self, groups: dict, meta: dict) -> tuple[int, dict | None]:
        """Set the engine to a checkpoint; return (first phase to run, position in it)."""
        return restore_content(self, groups, meta)


def _checkpoint_step(phase: int, step: int) -> int:
    """Checkpoint number: the step, with the phase index in front so that a phase end with
    no step taken (bed, interpolate) still sorts after the phase before it."""
    return phase * 10**12 + step


def run_case(
    rc: ResolvedCase, run: RunDirectory, threads: int, progress: ProgressFn | None = None
) -> FluidModel | None:
    """Run every phase of ``rc`` and record it in ``run``; return the final model."""
    return Pipeline(rc, run, threads, progress).run()
