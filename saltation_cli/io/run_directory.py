"""The run directory: a copy of the case, the manifest, the log, diagnostics and statistics.

Layout::

    RUN_DIR/case.toml        the case as run
    RUN_DIR/manifest.json    version, case hash, machine, threads, phases (rewritten atomically)
    RUN_DIR/run.log          log lines
    RUN_DIR/diagnostics.csv  one row per diagnostics sample
    RUN_DIR/stats/           profiles of statistics phases (CSV)
"""

from __future__ import annotations

import csv
import hashlib
import json
import os
import platform
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from saltation_cli import __version__


class RunDirectoryError(ValueError):
    """The run directory cannot be used (bad input: exit 2)."""


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file, fsync and rename."""
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def default_run_dir(case_name: str, now: float | None = None) -> Path:
    """``runs/NAME-YYYYmmdd-HHMMSS`` in the working directory."""
    stamp = time.strftime("%Y%m%d-%H%M%S", time.localtime(now))
    return Path("runs") / f"{case_name}-{stamp}"


@dataclass
class RunDirectory:
    """An open run directory; ``create`` refuses one that already holds a run."""

    path: Path
    manifest: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def create(cls, path: Path, case_text: str, case_name: str, threads: int) -> RunDirectory:
        path = Path(path)
        if (path / "manifest.json").exists():
            raise RunDirectoryError(
                f"{path} already holds a run (manifest.json); choose another --output"
            )
        path.mkdir(parents=True, exist_ok=True)
        (path / "stats").mkdir(exist_ok=True)
        atomic_write_text(path / "case.toml", case_text)
        manifest = {
            "saltate_version": __version__,
            "case": case_name,
            "case_sha256": hashlib.sha256(case_text.encode()).hexdigest(),
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "machine": {
                "platform": platform.platform(),
                "python": platform.python_version(),
                "cpus": os.cpu_count(),
            },
            "threads": threads,
            "phases": [],
            "status": "running",
        }
        run = cls(path, manifest)
        run.write_manifest()
        return run

    def write_manifest(self) -> None:
        atomic_write_text(self.path / "manifest.json", json.dumps(self.manifest, indent=2) + "\n")

    def log(self, line: str) -> None:
        with open(self.path / "run.log", "a", encoding="utf-8") as f:
            f.write(f"{time.strftime('%H:%M:%S')} {line}\n")

    def append_rows(self, name: str, rows: list[dict[str, Any]]) -> None:
        """Append rows to a CSV file (header written once)."""
        if not rows:
            return
        target = self.path / name
        new = not target.exists()
        with open(target, "a", newline="", encoding="utf-8") as f:
            writer = csv.DictWriter(f, fieldnames=list(rows[0]))
            if new:
                writer.writeheader()
            writer.writerows(rows)

    def write_table(self, name: str, columns: dict[str, Any]) -> Path:
        """Write equal-length columns as a CSV file (atomically)."""
        keys = list(columns)
        n = len(columns[keys[0]])
        lines = [",".join(keys)]
        lines += [",".join(f"{float(columns[k][i]):.10g}" for k in keys) for i in range(n)]
        target = self.path / name
        atomic_write_text(target, "\n".join(lines) + "\n")
        return target
