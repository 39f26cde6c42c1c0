"""``saltate run`` and ``saltate restart`` started by mpiexec on several ranks.

Every rank parses the case and checks it the same way (so a bad case stops every rank
with exit 2, rank 0 printing why, before anything is written); rank 0 creates or opens
the run directory and tells the others; then every rank drives the pipeline on its block
(:func:`saltation_cli.phases.session.drive` with the communicator). Only rank 0 prints.
An error that reaches one rank alone would leave the others waiting in a collective call:
it is printed with the rank and the whole run aborted (``MPI_Abort``), so mpiexec exits
non-zero instead of hanging; the last complete checkpoint stays as it was.
"""

from __future__ import annotations

import os
import sys
import traceback
from pathlib import Path

import typer

from saltation_cli import console
from saltation_cli.config.problems import CaseError, Problem

EXIT_FAILURE, EXIT_BAD_INPUT = 1, 2


def world():
    """MPI's world communicator; exit 2 with a hint when mpi4py is not installed."""
    from saltation_cli.parallel.launch import launched_rank

    try:
        from mpi4py import MPI
    except ImportError:
        if launched_rank() == 0:
            console.err.print(
                "[bold red]error[/]: started by mpiexec on several ranks, but mpi4py is not"
                " installed: pip install 'saltate\\[mpi]' (or run on one process without mpiexec)"
            )
        raise typer.Exit(EXIT_BAD_INPUT) from None
    return MPI.COMM_WORLD


def rank_problems(rc, ranks: int) -> list[Problem]:
    """What stops the case running on ``ranks`` ranks: a process grid that does not fit
    the DNS or the LES grid."""
    from saltation_cli.model import ghost_width
    from saltation_cli.parallel.decomposition import DecompositionError, decomposition_for

    grids = [tuple(rc.dns_cells)]
    if any(p.kind == "les_spinup" for p in rc.case.phases):
        grids.append(tuple(rc.les_cells))
    for cells in grids:
        try:
            d = decomposition_for(cells, ranks, rc.case.run.decomposition, ghost_width(rc))
        except DecompositionError as exc:
            where = "x".join(map(str, cells))
            return [Problem(exc.key, f"{exc.reason} (the {where} grid)")]
        if cells == tuple(rc.dns_cells):
            dns = d
    return _sphere_reach_problems(rc, dns)


def _sphere_reach_problems(rc, d) -> list[Problem]:
    """The spheres' messages go to the neighbour blocks only
    (:class:`~saltation_cli.parallel.particle_exchange.ParticleExchange`): a block must be
    wider than a sphere's reach, its contact range (D_max plus the neighbour lists' skin
    0.1 D_min plus the lubrication range) and its markers' stencils (D_max / 2 + 3 dx),
    along every axis with more blocks than a rank's neighbours span."""
    import numpy as np

    from saltation_cli.parallel.decomposition import split
    from saltation_cli.parallel.particle_exchange import contact_reach, marker_reach

    particles = rc.case.particles
    if particles is None:
        return []
    mat = particles.material
    d_all = rc.spheres.diameter if rc.spheres is not None else np.array([mat.diameter])
    d_max, d_min = float(d_all.max()), float(d_all.min())
    lub = float(mat.lubrication_range) if mat.lubrication else 0.0
    h = rc.spacing
    r_max = 0.5 * d_max
    reach = max(contact_reach(r_max, r_max, 0.1 * d_min, lub), marker_reach(r_max, max(h)))
    faces = rc.case.domain.boundaries.names()
    periodic = (faces[0] == "periodic", faces[4] == "periodic")
    for axis, count, name, wrap in ((0, d.px, "x", periodic[0]), (2, d.pz, "z", periodic[1])):
        if count <= (3 if wrap else 2):
            continue  # every block along the axis is a neighbour
        width = min(n for _, n in split(d.cells[axis], count)) * h[axis]
        if reach >= width:
            return [
                Problem(
                    "run.decomposition",
                    f"{count} blocks along {name} are {width * 1e3:.3g} mm wide, less than a"
                    f" sphere's reach ({reach * 1e3:.3g} mm: contacts and markers): the"
                    " spheres' messages go to the neighbour blocks only; use fewer ranks"
                    f" along {name}",
                )
            ]
    return []


def rank_threads(requested: int) -> int:
    """Threads per rank: ``requested`` (at most numba's), or with 0 the cores of this
    node shared among its ranks (:func:`~saltation_cli.parallel.launch.threads_per_rank`)."""
    import numba

    from saltation_cli.parallel.launch import threads_per_rank

    cores = numba.config.NUMBA_NUM_THREADS
    n = threads_per_rank(min(cores, os.cpu_count() or 1)) if requested == 0 else requested
    n = max(1, min(n, cores))
    numba.set_num_threads(n)
    return n


def _bad(root: bool, exc: CaseError, path: Path) -> None:
    from saltation_cli.cli import _bad_case

    if root:
        _bad_case(exc, False, path)
    raise typer.Exit(EXIT_BAD_INPUT)


def _guarded(comm, fn):
    """Run ``fn`` on this rank; an unexpected error aborts every rank (module notes)."""
    from saltation_cli.phases.pipeline import NotAvailable

    try:
        return fn()
    except (typer.Exit, SystemExit):
        raise
    except NotAvailable as exc:  # raised alike on every rank
        if comm.Get_rank() == 0:
            console.err.print(f"[bold]saltate[/]: not available yet: {exc}.")
        raise typer.Exit(EXIT_FAILURE) from None
    except BaseException:
        sys.stderr.write(f"saltate: rank {comm.Get_rank()} failed:\n{traceback.format_exc()}")
        sys.stderr.flush()
        comm.Abort(EXIT_FAILURE)


def run_on_ranks(case: Path | None, output: Path | None, threads: int | None) -> None:
    """``mpiexec -n N saltate run CASE`` (module notes)."""
    from saltation_cli.cli import _drive, new_run_directory
    from saltation_cli.config.resolve import load_case
    from saltation_cli.embedded import default_case
    from saltation_cli.io.run_directory import (
        FollowerRunDirectory,
        RunDirectoryError,
        default_run_dir,
    )

    comm = world()
    size, root = comm.Get_size(), comm.Get_rank() == 0
    path = case or default_case()
    try:
        rc = load_case(path)
    except CaseError as exc:
        _bad(root, exc, path)
    problems = rank_problems(rc, size)
    if problems:
        _bad(root, CaseError(problems), path)
    if root:
        console.print_problems(rc.warnings)
    n_threads = rank_threads(threads if threads is not None else rc.case.run.threads)
    failure, run = None, None
    if root:
        target = (
            output
            or (Path(rc.case.output.directory) if rc.case.output.directory else None)
            or default_run_dir(rc.case.case.name)
        )
        try:
            run = new_run_directory(rc, path, target, n_threads)
            run.manifest |= {"ranks": size, "threads_per_rank": n_threads}
            run.write_manifest()
        except (RunDirectoryError, OSError) as exc:
            failure = str(exc)
    failure, where = comm.bcast((failure, str(run.path) if run else None), root=0)
    if failure is not None:
        if root:
            console.err.print(f"[bold red]error[/]: {failure}")
        raise typer.Exit(EXIT_BAD_INPUT)
    if not root:
        run = FollowerRunDirectory(Path(where), {})
    else:
        console.err.print(
            f"saltate run: case '{rc.case.case.name}' into {run.path} on {size} ranks"
            f" x {n_threads} thread(s)"
        )
    _guarded(comm, lambda: _drive(rc, run, n_threads, None, comm=comm))


def restart_on_ranks_cli(
    run_dir: Path, from_checkpoint: Path | None, allow_changes: bool, threads: int | None
) -> None:
    """``mpiexec -n N saltate restart RUN``: any checkpoint, on any rank count."""
    from saltation_cli.cli import _drive
    from saltation_cli.io.checkpoint import CheckpointError
    from saltation_cli.io.run_directory import RunDirectoryError
    from saltation_cli.parallel.decomposition import DecompositionError
    from saltation_cli.phases.session import RestartRefused, restart_on_ranks

    comm = world()
    size, root = comm.Get_size(), comm.Get_rank() == 0

    def opened():
        try:
            return restart_on_ranks(run_dir, from_checkpoint, allow_changes, comm)
        except CaseError as exc:
            _bad(root, exc, Path(run_dir) / "case.toml")
        except (RunDirectoryError, CheckpointError, RestartRefused) as exc:
            if root:
                console.err.print(f"[bold red]error[/]: {exc}")
            raise typer.Exit(EXIT_BAD_INPUT) from None
        except DecompositionError as exc:  # on every rank alike; rank 0 took the lock
            raise _Refused(CaseError([Problem(exc.key, exc.reason)])) from None

    try:
        point = _guarded(comm, opened)
    except _Refused as refused:
        if root:
            from saltation_cli.io.run_directory import RunDirectory

            RunDirectory.open(run_dir).unlock()
        _bad(root, refused.error, Path(run_dir) / "case.toml")
    run, rc = point.run, point.rc
    problems = rank_problems(rc, size)
    if problems:
        run.unlock()
        _bad(root, CaseError(problems), run.path / "case.toml")
    if point.finished:
        if root:
            console.err.print(f"saltate restart: {run.path} has finished; nothing to do")
        return
    if root:
        for bad, reason in point.skipped:
            console.err.print(f"[yellow]warning[/]: skipping checkpoint {bad.name}: {reason}")
        for later in point.set_aside:
            console.err.print(f"saltate restart: {later.name} set aside in checkpoints/superseded/")
    n_threads = rank_threads(threads if threads is not None else rc.case.run.threads)
    if root:
        run.manifest |= {"ranks": size, "threads_per_rank": n_threads}
        run.log(f"restart on {size} ranks x {n_threads} thread(s)")
        console.err.print(
            f"saltate restart: {run.path} from {point.path.name} on {size} ranks"
            f" x {n_threads} thread(s)"
        )
    resume = (point.groups, point.meta)
    _guarded(comm, lambda: _drive(rc, run, n_threads, resume, locked=True, comm=comm))


class _Refused(Exception):
    def __init__(self, error: CaseError) -> None:
        self.error = error
