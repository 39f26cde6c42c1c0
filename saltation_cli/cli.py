"""The ``saltate`` command line: parse, call, print. No numerics here.

Exit codes: 0 success, 1 run failure (or a command not yet available), 2 bad input.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Any

import typer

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


def _not_yet(command: str, what: str, issue: int) -> None:
    console.err.print(f"[bold]saltate {command}[/]: not available yet; {what} (issue #{issue}).")
    raise typer.Exit(EXIT_FAILURE)


@app.command()
def validate(case: CaseArg, as_json: JsonOpt = False) -> None:
    """Check a case file and print what it implies: groups, grids, markers, memory, cost."""
    from saltation_cli.config.resolve import load_case
    from saltation_cli.derived import derive

    try:
        rc = load_case(case)
    except CaseError as exc:
        _bad_case(exc, as_json, case)
    derived = derive(rc)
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
    output: Annotated[Path | None, typer.Option("--output", "-o", help="run directory")] = None,
) -> None:
    """Run a case through its phases (the embedded demo case without an argument)."""
    from saltation_cli.config.resolve import load_case
    from saltation_cli.embedded import default_case

    path = case or default_case()
    try:
        load_case(path)
    except CaseError as exc:
        _bad_case(exc, False, path)
    _not_yet("run", "the flow solver that runs cases is being built", 3)


@app.command()
def restart(
    run_dir: Annotated[Path, typer.Argument(help="run directory to continue")],
) -> None:
    """Continue an interrupted run from its newest valid checkpoint."""
    _not_yet("restart", "checkpoints and restarts come with the run pipeline", 6)


@app.command()
def stats(
    run_dir: Annotated[Path, typer.Argument(help="run directory")],
    as_json: JsonOpt = False,
) -> None:
    """Statistics, tables and plots of a finished run, beside the paper's values."""
    _not_yet("stats", "statistics and saltation analysis are being built", 7)


@app.command()
def bench(
    target: Annotated[str, typer.Argument(help="what to measure: fluid, dem or ibm")],
    as_json: JsonOpt = False,
) -> None:
    """Measure the cost of the solver parts (ns per cell, marker or particle per step)."""
    _not_yet("bench", "benchmarks come with the flow solver", 3)


@app.command()
def verify(
    name: Annotated[str | None, typer.Argument(help="verification case")] = None,
    list_cases: Annotated[bool, typer.Option("--list", help="list the cases")] = False,
    as_json: JsonOpt = False,
) -> None:
    """Run a named verification case against its analytic or reference value."""
    _not_yet("verify", "verification cases come with the flow solver", 3)


@app.command()
def bed(
    case: CaseArg,
    out: Annotated[Path, typer.Option("--out", help="HDF5 file for the bed")] = Path("bed.h5"),
) -> None:
    """Build or import the bed of a case and report its statistics."""
    _not_yet("bed", "the bed generator and import are being built", 4)


def main() -> None:
    """Console-script entry point."""
    app()


if __name__ == "__main__":
    main()
