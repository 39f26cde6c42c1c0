"""The ``saltate`` command line: parse, call, print. No numerics here.

Exit codes: 0 success, 1 run failure, 2 bad input.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.markup import escape

from saltation_cli import __version__, console
from saltation_cli.config.problems import CaseError

EXIT_OK, EXIT_FAILURE, EXIT_BAD_INPUT = 0, 1, 2

app = typer.Typer(
    name="saltate",
    help=(
        "Particle-resolved DNS of bed-load sediment saltation: turbulent open-channel flow"
        " over a bed of resolved spheres (immersed boundaries + DEM contacts)."
    ),
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
    rich_markup_mode="rich",
)

CaseArg = Annotated[Path, typer.Argument(help="TOML case file", show_default=False)]
JsonOpt = Annotated[bool, typer.Option("--json", help="print one JSON object for machines")]


def _version(value: bool) -> None:
    if value:
        console.out.print(f"saltate {__version__}")
        raise typer.Exit(EXIT_OK)


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option("--version", callback=_version, is_eager=True, help="print the version"),
    ] = False,
) -> None:
    """saltate: a TOML case file in, the physics and statistics of bed-load saltation out."""


def _emit_json(obj: dict[str, Any]) -> None:
    sys.stdout.write(json.dumps(obj, indent=2, ensure_ascii=False) + "\n")


def _bad_case(exc: CaseError, as_json: bool, path: Path | None) -> None:
    """Report a case that cannot run and exit 2."""
    if as_json:
        _emit_json(
            {
                "case": str(path) if path else None,
                "valid": False,
                "errors": [p.as_dict() for p in exc.errors],
                "warnings": [p.as_dict() for p in exc.warnings],
            }
        )
    else:
        console.print_problems(exc.errors + exc.warnings)
        n = len(exc.errors)
        console.err.print(f"[bold red]{path or 'case'}: {n} error{'s' * (n != 1)}[/]")
    raise typer.Exit(EXIT_BAD_INPUT)


def _one_process(rc, path: Path) -> None:
    """Refuse (exit 2) a ``[run] decomposition`` of more than one rank in a run started
    without mpiexec (one process)."""
    from saltation_cli.config.problems import Problem

    grid = rc.case.run.decomposition
    if grid is not None and grid[0] * grid[1] != 1:
        reason = (
            f"[{grid[0]}, {grid[1]}] is {grid[0] * grid[1]} ranks, but this run is one process;"
            f" start it with mpiexec -n {grid[0] * grid[1]} saltate run"
        )
        _bad_case(CaseError([Problem("run.decomposition", reason)]), False, path)


@app.command()
def validate(
    case: CaseArg,
    as_json: JsonOpt = False,
    ranks: Annotated[
        int | None,
        typer.Option(
            "--ranks",
            min=1,
            help="also print the decomposition, cells and memory per rank and the cost on N ranks",
        ),
    ] = None,
) -> None:
    """Check a case file and print what it implies: groups, grids, markers, memory, cost."""
    from saltation_cli.config.problems import Problem
    from saltation_cli.config.resolve import load_case
    from saltation_cli.derived import derive, derive_ranks
    from saltation_cli.parallel.decomposition import DecompositionError

    try:
        rc = load_case(case)
    except CaseError as exc:
        _bad_case(exc, as_json, case)
    derived = derive(rc)
    if ranks is not None:
        from saltation_cli.cli_ranks import rank_problems

        try:
            derived["parallel"] = derive_ranks(rc, ranks, derived)
        except DecompositionError as exc:
            _bad_case(CaseError([Problem(exc.key, exc.reason), *rc.warnings]), as_json, case)
        problems = rank_problems(rc, ranks)  # what else stops the run on these ranks
        if problems:
            _bad_case(CaseError([*problems, *rc.warnings]), as_json, case)
    if as_json:
        _emit_json(
            {
                "case": str(case),
                "name": rc.case.case.name,
                "valid": True,
                "errors": [],
                "warnings": [p.as_dict() for p in rc.warnings],
                "derived": derived,
            }
        )
        return
    console.out.print(console.derived_table(rc.case.case.name, derived))
    console.out.print(console.phases_table(derived))
    if "parallel" in derived:
        console.out.print(console.ranks_table(derived["parallel"]))
    console.print_problems(rc.warnings, console.out)
    console.out.print(f"[green]{case}: valid[/] ({len(rc.warnings)} warnings)")


@app.command()
def schema(
    markdown: Annotated[
        bool, typer.Option("--markdown", help="print the field reference as Markdown")
    ] = False,
) -> None:
    """Print the JSON schema of the case format (or its Markdown reference)."""
    from saltation_cli.config.schema import markdown_reference, schema_text

    sys.stdout.write(markdown_reference() if markdown else schema_text())


@app.command()
def run(
    case: Annotated[
        Path | None,
        typer.Argument(help="TOML case file; the embedded demo case when omitted"),
    ] = None,
    output: Annotated[
        Path | None, typer.Option("--output", "-o", help="run directory (default: runs/NAME-TIME)")
    ] = None,
    threads: Annotated[
        int | None,
        typer.Option("--threads", help="threads (default: the case's run.threads; 0 all)"),
    ] = None,
) -> None:
    """Run a case through its phases (the embedded demo case without an argument).

    Under ``mpiexec -n N`` the flow runs on N ranks (single-phase cases; the process grid
    is ``[run] decomposition`` or automatic)."""
    from saltation_cli.parallel.launch import launched_ranks

    if launched_ranks() > 1:
        from saltation_cli.cli_ranks import run_on_ranks

        run_on_ranks(case, output, threads)
        return
    from saltation_cli.config.resolve import load_case
    from saltation_cli.embedded import default_case
    from saltation_cli.io.run_directory import RunDirectoryError, default_run_dir
    from saltation_cli.phases.pipeline import NotAvailable

    path = case or default_case()
    try:
        rc = load_case(path)
    except CaseError as exc:
        _bad_case(exc, False, path)
    _one_process(rc, path)
    console.print_problems(rc.warnings)
    n_threads = _set_threads(threads if threads is not None else rc.case.run.threads)
    target = (
        output
        or (Path(rc.case.output.directory) if rc.case.output.directory else None)
        or default_run_dir(rc.case.case.name)
    )
    try:
        _run_into(rc, path, target, n_threads)
    except RunDirectoryError as exc:
        console.err.print(f"[bold red]error[/]: {exc}")
        raise typer.Exit(EXIT_BAD_INPUT) from None
    except NotAvailable as exc:
        console.err.print(f"[bold]saltate run[/]: not available yet: {exc}.")
        raise typer.Exit(EXIT_FAILURE) from None


def _set_threads(requested: int) -> int:
    import numba

    n = (
        numba.config.NUMBA_NUM_THREADS
        if requested == 0
        else min(requested, numba.config.NUMBA_NUM_THREADS)
    )
    numba.set_num_threads(n)
    return n


def new_run_directory(rc, case_path: Path, target: Path, threads: int):
    """The run directory of a new run of ``rc`` (RunDirectoryError if ``target`` holds
    one)."""
    from saltation_cli.io.run_directory import RunDirectory, physics_hash

    return RunDirectory.create(
        target,
        case_path.read_text(encoding="utf-8"),
        rc.case.case.name,
        threads,
        case_physics=physics_hash(rc.case),
        case_dir=case_path.resolve().parent,
    )


def _run_into(rc, case_path: Path, target: Path, threads: int) -> None:
    run_dir = new_run_directory(rc, case_path, target, threads)
    console.err.print(f"saltate run: case '{rc.case.case.name}' into {run_dir.path}")
    _drive(rc, run_dir, threads, None)


def _drive(rc, run_dir, threads: int, resume, locked: bool = False, comm=None) -> None:
    """Run (or continue) the pipeline (:func:`saltation_cli.phases.session.drive`) and say
    how it ended: interrupted (exit 130/143, a checkpoint written), failed (exit 1, the
    last checkpoint kept) or finished. On the ranks of ``comm`` rank 0 alone prints; every
    rank exits alike."""
    from saltation_cli.phases.session import drive

    root = comm is None or comm.Get_rank() == 0
    progress = console.run_progress(rc.scales.big_t) if root else None
    compiling = progress.compiling if progress is not None else None
    try:
        outcome = drive(rc, run_dir, threads, resume, progress, compiling, locked=locked, comm=comm)
    finally:
        if progress is not None:
            progress.close()
    if outcome.status == "interrupted":
        if root:
            console.err.print(
                f"[yellow]interrupted[/]: checkpoint {outcome.checkpoint.name} written;"
                f" continue with: saltate restart {run_dir.path}"
            )
        raise typer.Exit(128 + outcome.signum)
    if outcome.status == "failed":
        last = outcome.last_checkpoint
        kept = f"; the last good checkpoint is {last}" if last else ""
        if root:
            console.err.print(f"[bold red]run failed[/]: {outcome.failure}{kept}")
        raise typer.Exit(EXIT_FAILURE)
    compiled = outcome.compile_seconds
    note = ""
    if compiled >= 1.0:
        note = f" (numba kernels compiled in {compiled:.0f} s; later runs load them from the cache)"
    if root:
        console.err.print(f"[green]finished[/]: {run_dir.path}{note}")


@app.command()
def restart(
    run_dir: Annotated[Path, typer.Argument(help="run directory to continue")],
    from_checkpoint: Annotated[
        Path | None,
        typer.Option("--from", help="checkpoint file to continue from (default: newest valid)"),
    ] = None,
    allow_changes: Annotated[
        bool,
        typer.Option(
            "--allow-changes", help="continue although the run's case.toml changes the physics"
        ),
    ] = False,
    threads: Annotated[
        int | None,
        typer.Option("--threads", help="threads (default: the case's run.threads; 0 all)"),
    ] = None,
) -> None:
    """Continue an interrupted run from its newest valid checkpoint (under ``mpiexec -n
    N`` on N ranks, whatever rank count wrote it)."""
    from saltation_cli.parallel.launch import launched_ranks

    if launched_ranks() > 1:
        from saltation_cli.cli_ranks import restart_on_ranks_cli

        restart_on_ranks_cli(run_dir, from_checkpoint, allow_changes, threads)
        return
    from saltation_cli.io.checkpoint import CheckpointError
    from saltation_cli.io.run_directory import RunDirectoryError
    from saltation_cli.phases.session import RestartRefused, restart_point

    try:
        point = restart_point(run_dir, from_checkpoint, allow_changes)
    except CaseError as exc:
        _bad_case(exc, False, Path(run_dir) / "case.toml")
    except (RunDirectoryError, CheckpointError, RestartRefused) as exc:
        console.err.print(f"[bold red]error[/]: {exc}")
        raise typer.Exit(EXIT_BAD_INPUT) from None
    run, rc = point.run, point.rc
    if point.finished:
        console.err.print(f"saltate restart: {run.path} has finished; nothing to do")
        return
    for bad, reason in point.skipped:
        console.err.print(f"[yellow]warning[/]: skipping checkpoint {bad.name}: {reason}")
    for later in point.set_aside:
        console.err.print(f"saltate restart: {later.name} set aside in checkpoints/superseded/")
    n_threads = _set_threads(threads if threads is not None else rc.case.run.threads)
    console.err.print(f"saltate restart: {run.path} from {point.path.name}")
    _drive(rc, run, n_threads, (point.groups, point.meta), locked=True)


@app.command()
def stats(
    run_dir: Annotated[Path | None, typer.Argument(help="run directory")] = None,
    as_json: JsonOpt = False,
    trajectories: Annotated[
        Path | None,
        typer.Option(
            "--trajectories",
            help="analyse the saltations of a particle-history HDF5 file instead (format:"
            " saltation_cli.stats.saltation; needs --diameter and --u-tau)",
        ),
    ] = None,
    diameter: Annotated[
        float | None,
        typer.Option("--diameter", help="particle diameter D in m (with --trajectories)"),
    ] = None,
    u_tau: Annotated[
        float | None, typer.Option("--u-tau", help="friction velocity in m/s (with --trajectories)")
    ] = None,
    plots: Annotated[bool, typer.Option("--plots", help="write the PNG figures too")] = False,
    loglaw_range: Annotated[
        tuple[float, float] | None,
        typer.Option(
            "--loglaw-range",
            help="y range of the log-law fit in m (default: k to k + 0.6 (Ly - k))",
        ),
    ] = None,
    threshold: Annotated[
        float,
        typer.Option(
            "--threshold", help="saltation start: upward contact force over submerged weight"
        ),
    ] = 1.5,
    min_height: Annotated[
        float,
        typer.Option(
            "--min-height",
            help="saltations must rise above this many diameters (0: the paper's rule alone)",
        ),
    ] = 0.1,
    particle: Annotated[
        int | None,
        typer.Option("--particle", help="sphere id of Figs. 12-13 (default: farthest saltator)"),
    ] = None,
) -> None:
    """Statistics, tables and plots of a run, beside the paper's values (into RUN_DIR/stats)."""
    from saltation_cli.config.loading import read_case_file
    from saltation_cli.config.resolve import resolve_case
    from saltation_cli.io.run_directory import RunDirectory, RunDirectoryError
    from saltation_cli.stats.report import StatsError, analyse_run, write_outputs

    if trajectories is not None:
        _stats_of_trajectories(trajectories, diameter, u_tau, threshold, min_height, as_json)
        return
    if run_dir is None:
        console.err.print("[bold red]error[/]: give a run directory or --trajectories FILE")
        raise typer.Exit(EXIT_BAD_INPUT)
    try:
        run = RunDirectory.open(run_dir)
        base = Path(run.manifest.get("case_dir") or run.path)
        rc = resolve_case(
            read_case_file(run.path / "case.toml"), base if base.is_dir() else run.path
        )
        result = analyse_run(
            run.path, rc, loglaw_range=loglaw_range, threshold=threshold, min_height=min_height
        )
    except CaseError as exc:
        _bad_case(exc, as_json, run_dir / "case.toml")
    except (RunDirectoryError, StatsError, ValueError) as exc:
        console.err.print(f"[bold red]error[/]: {exc}")
        raise typer.Exit(EXIT_BAD_INPUT) from None
    out = run.path / "stats"
    written = write_outputs(result, out)
    if plots:
        from saltation_cli.stats.figures import write_figures

        try:
            written += write_figures(result, rc, out / "figures", particle)
        except ValueError as exc:  # e.g. --particle naming a sphere without a history
            console.err.print(f"[bold red]error[/]: {exc}")
            raise typer.Exit(EXIT_BAD_INPUT) from None
    if as_json:
        _emit_json({**result.summary, "table_ii": result.table, "files": [str(p) for p in written]})
        return
    console.out.print(console.stats_tables(result.summary, result.table))
    for path in written:
        console.out.print(f"  wrote {path}")


def _stats_of_trajectories(
    path: Path, diameter, u_tau, threshold: float, min_height: float, as_json: bool
):
    import numpy as np

    from saltation_cli.stats.report import saltation_summary
    from saltation_cli.stats.saltation import (
        detect_hops,
        hop_statistics,
        read_trajectories,
        table_ii_rows,
    )

    if diameter is None or u_tau is None or diameter <= 0 or u_tau <= 0:
        console.err.print(
            "[bold red]error[/]: --trajectories needs --diameter D > 0 (m) and --u-tau > 0 (m/s)"
        )
        raise typer.Exit(EXIT_BAD_INPUT)
    try:
        traj = read_trajectories(path)
        force = bool(np.isfinite(traj.contact_force).any())
        candidates = detect_hops(traj, threshold=threshold, force_criterion=force)
        hops = [h for h in candidates if h.height > min_height * diameter]
    except (OSError, ValueError) as exc:
        console.err.print(f"[bold red]error[/]: {path}: {exc}")
        raise typer.Exit(EXIT_BAD_INPUT) from None
    st = hop_statistics(hops, diameter, u_tau)
    summary = {
        "trajectories": str(path),
        "force_criterion": force,
        "saltation": saltation_summary(
            st, len(candidates), threshold, min_height, keys=("mean", "std")
        ),
    }
    if as_json:
        _emit_json(summary)
        return
    console.out.print(console.saltation_table(summary, table_ii_rows(st)))


@app.command()
def bench(
    target: Annotated[str, typer.Argument(help="what to measure: fluid, dem or ibm")],
    grid: Annotated[str, typer.Option("--grid", help="cells NXxNYxNZ")] = "128x64x64",
    steps: Annotated[
        int, typer.Option("--steps", min=1, help="timed steps (dem: fluid-length steps)")
    ] = 10,
    scheme: Annotated[str, typer.Option("--scheme", help="ab2 or rk3")] = "ab2",
    threads: Annotated[int, typer.Option("--threads", min=0, help="threads; 0 all")] = 0,
    case: Annotated[
        Path | None,
        typer.Option("--case", help="ibm: the laden step of this case's DNS grid and bed"),
    ] = None,
    as_json: JsonOpt = False,
) -> None:
    """Measure the cost of the solver parts (ns per cell per step, bytes per cell).

    Under ``mpiexec -n N``, ``fluid`` and ``ibm`` run on N ranks; ``ibm --case CASE``
    times the laden step of the case's own DNS grid and bed (e.g. the paper's).

    Beside the figures, the host's triad bandwidth and gather costs, measured in the same
    process, and (fluid, ibm) the step against its bandwidth floor.
    """
    from saltation_cli.bench.machine import host_line

    if target == "dem":
        from saltation_cli.bench.dem import run_dem_bench

        n = _set_threads(threads)
        res = run_dem_bench(steps, n)
        if as_json:
            _emit_json(res.as_dict())
            return
        console.out.print(
            f"dem, paper bed ({res.particles} spheres, {res.mobile} mobile) on {n} thread(s):"
            f" {res.ns_per_particle_substep:.0f} ns/particle/sub-step"
            f" ({res.ns_per_mobile_substep:.0f} per mobile sphere), dt_dem {res.dt_dem:.3g} s,"
            f" {res.substeps} sub-steps, {res.contacts_per_mobile:.2f} contacts per mobile sphere"
        )
        console.out.print(host_line(res.machine), markup=False)
        return
    if target == "ibm":
        if scheme not in ("ab2", "rk3"):
            console.err.print(f"[bold red]error[/]: --scheme: expected ab2 or rk3, got {scheme!r}")
            raise typer.Exit(EXIT_BAD_INPUT)
        from saltation_cli.parallel.launch import launched_ranks

        if launched_ranks() > 1 or case is not None:
            _bench_ibm_distributed(steps, scheme, threads, case, as_json)
            return
        from saltation_cli.bench.ibm import run_ibm_bench

        n = _set_threads(threads)
        res = run_ibm_bench(steps, n, scheme)
        if as_json:
            _emit_json(res.as_dict())
            return
        console.out.print(
            f"ibm {scheme}, paper-bed subdomain {'x'.join(map(str, res.cells))}"
            f" ({res.spheres} spheres, {res.mobile} mobile, {res.markers} markers,"
            f" {res.sweeps} sweeps, {100 * res.cells_near_spheres:.0f} % of cells in or near"
            f" spheres) on {n} thread(s): {res.ns_per_marker_sweep:.1f} ns/marker/sweep;"
            f" laden step {res.ns_per_cell_step_laden:.1f} ns/cell/step, single-phase"
            f" {res.ns_per_cell_step_single_phase:.1f} ({res.ratio:.2f}x)"
        )
        for part, ns in res.split_ns_per_cell.items():
            console.out.print(f"  {part:24s} {ns:7.2f} ns/cell")
        line = host_line(
            res.machine,
            res.floor_ns_per_cell_step,
            res.bytes_per_cell_step_floor,
            res.ns_per_cell_step_single_phase,
        )
        console.out.print(f"{line} (single-phase step)", markup=False)
        return
    if case is not None:
        console.err.print("[bold red]error[/]: --case: only for bench ibm")
        raise typer.Exit(EXIT_BAD_INPUT)
    if target != "fluid":
        console.err.print(f"[bold red]error[/]: bench: expected fluid, dem or ibm, got {target!r}")
        raise typer.Exit(EXIT_BAD_INPUT)
    try:
        cells = tuple(int(n) for n in grid.lower().split("x"))
        if len(cells) != 3 or min(cells) < 2:
            raise ValueError
    except ValueError:
        console.err.print(f"[bold red]error[/]: --grid: expected NXxNYxNZ, got {grid!r}")
        raise typer.Exit(EXIT_BAD_INPUT) from None
    if scheme not in ("ab2", "rk3"):
        console.err.print(f"[bold red]error[/]: --scheme: expected ab2 or rk3, got {scheme!r}")
        raise typer.Exit(EXIT_BAD_INPUT)
    from saltation_cli.parallel.launch import launched_ranks

    if launched_ranks() > 1:
        _bench_fluid_distributed(cells, steps, scheme, threads, as_json)
        return
    from saltation_cli.bench.fluid import run_fluid_bench

    n = _set_threads(threads)
    result = run_fluid_bench(cells, steps, scheme, n)
    if as_json:
        _emit_json(result.as_dict())
        return
    console.out.print(
        f"fluid {scheme} {'x'.join(map(str, cells))} on {n} thread(s):"
        f" {result.ns_per_cell_step:.1f} ns/cell/step"
        f" (pressure solve {result.ns_per_cell_pressure_solve:.1f} ns/cell,"
        f" right-hand side {result.ns_per_cell_rhs:.1f} ns/cell),"
        f" {result.bytes_per_cell:.0f} bytes/cell peak RSS"
        f" ({result.bytes_per_cell_above_runtime:.0f} above the"
        f" {result.runtime_bytes / 2**20:.0f} MiB runtime)"
    )
    for part, ns in result.profile_ns_per_cell.items():
        console.out.print(f"  {part:34s} {ns:7.2f} ns/cell")
    console.out.print(
        host_line(
            result.machine,
            result.floor_ns_per_cell_step,
            result.bytes_per_cell_step_floor,
            result.ns_per_cell_step,
        ),
        markup=False,
    )


def _bench_on_ranks(run, key: str | None, threads: int, as_json: bool):
    """A benchmark on the ranks: ``run(threads per rank)`` (a process grid that does not
    fit: exit 2 naming ``key``, or the error's own key), the JSON on rank 0. Returns
    (result, threads) where rank 0 is to print it, None where nothing is left to do."""
    import numba

    from saltation_cli.parallel.decomposition import DecompositionError
    from saltation_cli.parallel.launch import threads_per_rank

    cores = numba.config.NUMBA_NUM_THREADS
    n = threads_per_rank(cores) if threads == 0 else min(threads, cores)
    try:
        res = run(n)
    except DecompositionError as exc:
        console.err.print(f"[bold red]error[/]: {key or exc.key}: {exc.reason}")
        raise typer.Exit(EXIT_BAD_INPUT) from None
    if res is None:  # not rank 0
        return None
    if as_json:
        _emit_json(res.as_dict())
        return None
    return res, n


def _bench_ibm_distributed(steps: int, scheme: str, threads: int, case, as_json: bool):
    """``saltate bench ibm`` under mpiexec (or with ``--case``): every rank measures,
    rank 0 prints."""

    from saltation_cli.bench.machine import host_line

    try:
        import mpi4py  # noqa: F401
    except ImportError:
        console.err.print(
            "[bold red]error[/]: --case: the laden step of a case runs through mpi4py"
            " (pip install 'saltate[mpi]')"
        )
        raise typer.Exit(EXIT_BAD_INPUT) from None
    from saltation_cli.bench.ibm_mpi import run_distributed_ibm_bench

    if case is not None and not case.is_file():
        console.err.print(f"[bold red]error[/]: --case: no file {case}")
        raise typer.Exit(EXIT_BAD_INPUT)
    done = _bench_on_ranks(
        lambda n: run_distributed_ibm_bench(steps, n, scheme, case), None, threads, as_json
    )
    if done is None:
        return
    res, n = done
    px, pz = res.process_grid
    gib = 1.0 / 2**30
    line = (
        f"ibm {scheme}, {res.case} {'x'.join(map(str, res.cells))} ({res.spheres} spheres,"
        f" {res.mobile} mobile, {res.markers} markers) on {res.ranks} ranks ({px} x {pz})"
        f" x {n} thread(s): {res.seconds_per_step:.3g} s/step,"
        f" laden step {res.ns_per_cell_step_laden:.1f} ns/cell/step"
    )
    if res.ratio is not None:
        line += f", single-phase {res.ns_per_cell_step_single_phase:.1f} ({res.ratio:.2f}x)"
    console.out.print(line)
    for part, sec in res.split_seconds_per_step.items():
        console.out.print(f"  {part:30s} {sec:8.3f} s/step")
    console.out.print(
        f"  spheres per rank {res.spheres_per_rank}, markers per rank {res.markers_per_rank},"
        f" peak memory per rank {[round(r * gib, 2) for r in res.peak_rss_bytes_per_rank]}"
        f" GiB; set-up {res.setup_seconds:.1f} s"
    )
    console.out.print(host_line(res.machine), markup=False)


def _bench_fluid_distributed(cells, steps: int, scheme: str, threads: int, as_json: bool):
    """``saltate bench fluid`` under mpiexec: every rank measures, rank 0 prints."""
    from saltation_cli.bench.fluid_mpi import run_distributed_fluid_bench
    from saltation_cli.bench.machine import host_line

    done = _bench_on_ranks(
        lambda n: run_distributed_fluid_bench(cells, steps, scheme, n), "--grid", threads, as_json
    )
    if done is None:
        return
    res, n = done
    px, pz = res.process_grid
    mb = 1.0 / 2**20
    console.out.print(
        f"fluid {scheme} {'x'.join(map(str, cells))} on {res.ranks} ranks ({px} x {pz})"
        f" x {n} thread(s): {res.ns_per_cell_step:.1f} ns/cell/step"
        f" ({1e3 * res.seconds_per_step:.1f} ms/step)"
    )
    console.out.print(
        f"  per step and rank (largest): halo exchange {1e3 * res.halo_seconds_per_step:.1f} ms"
        f" ({res.halo_bytes_per_step * mb:.2f} MiB sent), pressure solves"
        f" {1e3 * res.pressure_seconds_per_step:.1f} ms, of them transposes"
        f" {1e3 * res.transpose_seconds_per_step:.1f} ms"
        f" ({res.transpose_bytes_per_step * mb:.2f} MiB sent)"
    )
    console.out.print(host_line(res.machine), markup=False)


@app.command()
def verify(
    name: Annotated[str | None, typer.Argument(help="verification case")] = None,
    list_cases: Annotated[bool, typer.Option("--list", help="list the cases")] = False,
    output: Annotated[
        Path | None, typer.Option("--output", "-o", help="run directory of the case")
    ] = None,
    threads: Annotated[int, typer.Option("--threads", min=0, help="threads; 0 all")] = 0,
    as_json: JsonOpt = False,
) -> None:
    """Run a named verification case against its analytic or reference value."""
    from saltation_cli.verify.cases import VERIFY_CASES

    if list_cases or name is None:
        if as_json:
            _emit_json(
                {k: {"summary": c.summary, "minutes": c.minutes} for k, c in VERIFY_CASES.items()}
            )
            return
        for key, c in VERIFY_CASES.items():
            console.out.print(f"{key:24s} {c.summary} (about {c.minutes:g} min on 2 cores)")
        return
    if name not in VERIFY_CASES:
        console.err.print(
            f"[bold red]error[/]: unknown verification case {name!r}; known:"
            f" {', '.join(VERIFY_CASES)}"
        )
        raise typer.Exit(EXIT_BAD_INPUT)
    import tempfile

    n = _set_threads(threads)
    out = output or Path(tempfile.mkdtemp(prefix=f"saltate-verify-{name}-"))
    results = VERIFY_CASES[name].run(out, n)
    passed = all(r.passed for r in results)
    if as_json:
        _emit_json(
            {
                "case": name,
                "run_dir": str(out),
                "passed": passed,
                "results": [r.as_dict() for r in results],
            }
        )
    else:
        for r in results:
            mark = "[green]pass[/]" if r.passed else "[bold red]FAIL[/]"
            console.out.print(
                f"{mark} {r.case}: {escape(r.quantity)}: measured {r.measured:.5g}, reference"
                f" {r.reference:.5g}, error {r.error:.3g} (tolerance {r.tolerance:g})"
            )
        console.out.print(f"run directory: {out}")
    raise typer.Exit(EXIT_OK if passed else EXIT_FAILURE)


@app.command()
def bed(
    case: CaseArg,
    out: Annotated[Path, typer.Option("--out", help="HDF5 file for the bed")] = Path("bed.h5"),
    threads: Annotated[int, typer.Option("--threads", min=0, help="threads; 0 all")] = 0,
    as_json: JsonOpt = False,
) -> None:
    """Build (generate) or import the bed of a case; report it; write HDF5 + XDMF."""
    from saltation_cli.bed.build import build_bed
    from saltation_cli.bed.statistics import bed_statistics
    from saltation_cli.config.resolve import load_case
    from saltation_cli.io.particles_xdmf import write_spheres_xdmf

    try:
        rc = load_case(case)
    except CaseError as exc:
        _bad_case(exc, as_json, case)
    if rc.case.particles is None:
        console.err.print(f"[bold red]error[/]: {case}: particles: the case has no spheres")
        raise typer.Exit(EXIT_BAD_INPUT)
    if out.suffix.lower() not in (".h5", ".hdf5"):
        console.err.print(f"[bold red]error[/]: --out: expected a .h5 file, got {out}")
        raise typer.Exit(EXIT_BAD_INPUT)
    _set_threads(threads)

    def progress(stage: str, fraction: float) -> None:
        if not as_json:
            console.err.print(f"  {stage}: {100 * fraction:5.1f} %")

    try:
        spheres, fixed = build_bed(rc, progress)
    except ValueError as exc:
        console.err.print(f"[bold red]error[/]: particles: {exc}")
        raise typer.Exit(EXIT_BAD_INPUT) from None
    stats = bed_statistics(spheres, rc.case.domain.lengths, fixed=fixed)
    out.parent.mkdir(parents=True, exist_ok=True)
    xdmf = write_spheres_xdmf(out, spheres)
    profile = {
        "bin_lower": stats["bin_edges"][:-1].tolist(),
        "bin_upper": stats["bin_edges"][1:].tolist(),
        "solid_fraction": stats["solid_fraction"].tolist(),
    }
    summary = {
        k: (float(v) if hasattr(v, "dtype") else v)
        for k, v in stats.items()
        if k not in ("bin_edges", "solid_fraction", "coordination_per_sphere")
    }
    if as_json:
        _emit_json(
            {"case": str(case), "out": str(out), "xdmf": str(xdmf), **summary, "profile": profile}
        )
        return
    d = stats["diameter"]
    console.out.print(
        f"bed of '{rc.case.case.name}': {stats['count']} spheres ({stats['fixed']} fixed,"
        f" {stats['mobile']} mobile), crest height k = {stats['crest_height']:.6g} m"
        f" ({stats['crest_height'] / d:.3f} D), mean surface {stats['mean_surface']:.6g} m,"
        f" bed solid fraction {stats['bed_solid_fraction']:.3f},"
        f" coordination {stats['coordination']:.2f}"
        f" ({stats['coordination_with_walls']:.2f} with walls)"
    )
    console.out.print("solid fraction in bins of D/10 (height of the bin centre over D):")
    for lo, hi, phi in zip(
        profile["bin_lower"], profile["bin_upper"], profile["solid_fraction"], strict=True
    ):
        console.out.print(f"  {0.5 * (lo + hi) / d:6.2f}  {phi:6.3f}")
    console.out.print(f"wrote {out} and {xdmf} (open the .xdmf in ParaView)")


def main() -> None:
    """Console-script entry point."""
    app()


if __name__ == "__main__":
    main()
