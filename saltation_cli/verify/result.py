"""What a verification case reports, and the shipped case it runs."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path

from saltation_cli.config.resolve import load_case
from saltation_cli.embedded import cases_dir
from saltation_cli.io.run_directory import RunDirectory
from saltation_cli.phases.pipeline import run_case


@dataclass
class VerifyResult:
    """One checked quantity."""

    case: str
    quantity: str
    measured: float
    reference: float
    error: float
    tolerance: float
    passed: bool
    details: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        return asdict(self)


def run_shipped_case(case_file: str, out_dir: Path, threads: int):
    """Run ``cases/verify/CASE_FILE`` into a new run directory under ``out_dir``; return
    (resolved case, run directory, final model)."""
    path = cases_dir() / "verify" / case_file
    rc = load_case(path)
    run = RunDirectory.create(out_dir, path.read_text(encoding="utf-8"), rc.case.case.name, threads)
    model = run_case(rc, run, threads)
    return rc, run, model
