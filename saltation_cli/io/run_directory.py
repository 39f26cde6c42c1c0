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
from saltation_cli.io.atomic import atomic_write_text


class RunDirectoryError(ValueError):
    """The run directory cannot be used (bad input: exit 2)."""


def default_run_dir(case_name: str, now: float | None = None) -> Path:
    """``runs/NAME-YYYYmmdd-HHMMSS`` in the working directory."""
    stamp = time.strftime("%Y%m%d-%H%M%S", time.localtime(now))
    return Path("runs") / f"{case_name}-{stamp}"


@dataclass
class RunDirectory:
    """An open run directory; ``create`` refuses one that already holds a run."""

    path: Path
    manifest: dict[str, Any] = field(default_factory=dict)
    #: whether this process writes the run's files (rank 0 of a distributed run does)
    writes = True

    @classmethod
    def create(
        cls,
        path: Path,
        case_text: str,
        case_name: str,
        threads: int,
        *,
        case_physics: str | None = None,
        case_dir: Path | None = None,
    ) -> RunDirectory:
        """A new run directory (``case_physics``: the physics hash of the case, see
        :func:`physics_hash`; ``case_dir``: where the case's relative paths point)."""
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
            "git_revision": _git_revision(),
            "case": case_name,
            "case_sha256": hashlib.sha256(case_text.encode()).hexdigest(),
            "case_physics": case_physics,
            "case_dir": str(Path(case_dir).resolve()) if case_dir is not None else None,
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

    @classmethod
    def open(cls, path: Path) -> RunDirectory:
        """An existing run directory (its manifest read); RunDirectoryError if it is none."""
        path = Path(path)
        if not path.is_dir():
            raise RunDirectoryError(f"{path}: no such run directory")
        try:
            manifest = json.loads((path / "manifest.json").read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise RunDirectoryError(f"{path} is not a run directory (no manifest.json)") from None
        except (OSError, ValueError) as exc:
            raise RunDirectoryError(f"{path}/manifest.json cannot be read: {exc}") from None
        if not (path / "case.toml").is_file():
            raise RunDirectoryError(f"{path} is not a run directory (no case.toml)")
        return cls(path, manifest)

    def lock(self) -> None:
        """Take the run's lock (``.lock``: pid and host); RunDirectoryError while another
        live process holds it. A lock left by a dead process is taken over."""
        target = self.path / ".lock"
        me = f"{os.getpid()} {platform.node()}"
        for _ in range(2):
            try:
                fd = os.open(target, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            except FileExistsError:
                if _lock_alive(target):
                    raise RunDirectoryError(
                        f"{self.path} is in use by a running saltate"
                        f" ({target.read_text(encoding='utf-8').strip()}); wait for it or"
                        f" stop it first"
                    ) from None
                target.unlink(missing_ok=True)  # stale
                continue
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                f.write(me + "\n")
            return
        raise RunDirectoryError(f"{self.path}: cannot take the lock {target}")

    def unlock(self) -> None:
        (self.path / ".lock").unlink(missing_ok=True)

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
        lines += [",".join(repr(float(columns[k][i])) for k in keys) for i in range(n)]  # exact
        target = self.path / name
        atomic_write_text(target, "\n".join(lines) + "\n")
        return target


class FollowerRunDirectory(RunDirectory):
    """A run directory as the ranks other than 0 of a distributed run hold it: the same
    path and a manifest of their own, but nothing is written (rank 0 writes the run's
    files; the checkpoint shards each rank writes go through
    :mod:`saltation_cli.parallel.shards`)."""

    writes = False

    def __init__(self, path: Path, manifest: dict[str, Any] | None = None) -> None:
        super().__init__(Path(path), manifest if manifest is not None else {})
        self.manifest.setdefault("phases", [])

    def lock(self) -> None:
        pass

    def unlock(self) -> None:
        pass

    def write_manifest(self) -> None:
        pass

    def log(self, line: str) -> None:
        pass

    def append_rows(self, name: str, rows: list[dict[str, Any]]) -> None:
        pass

    def write_table(self, name: str, columns: dict[str, Any]) -> Path:
        return self.path / name


def _lock_alive(target: Path) -> bool:
    """Whether the process named in a lock file still runs (on this host)."""
    try:
        pid_text, host = target.read_text(encoding="utf-8").split()
        pid = int(pid_text)
    except (OSError, ValueError):
        # empty or partial: another process may be writing it this instant
        try:
            return time.time() - target.stat().st_mtime < 10.0
        except OSError:
            return False
    if host != platform.node():
        return True  # cannot tell: assume it lives
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _git_revision() -> str | None:
    """The git revision of the saltate source tree, when it is a checkout."""
    import subprocess

    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=here,
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None


def physics_hash(case) -> str:
    """SHA-256 of everything in a case that changes the computed physics: the case model
    without ``[output]``, ``[run] threads`` and the description/name of ``[case]``."""
    data = case.model_dump(mode="json")
    data.pop("output", None)
    data.get("run", {}).pop("threads", None)
    for key in ("name", "description"):
        data.get("case", {}).pop(key, None)
    text = json.dumps(data, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()
