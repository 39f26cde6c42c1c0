"""Problems found in a case: a TOML key path, a reason, and whether it stops the run."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum


class Severity(StrEnum):
    """An error stops the run (exit 2); a warning is shown and the run goes on."""

    error = "error"
    warning = "warning"


@dataclass(frozen=True)
class Problem:
    """One finding: ``path`` is the TOML key path, e.g. ``phases[2].duration``."""

    path: str
    message: str
    severity: Severity = Severity.error

    def __str__(self) -> str:
        return f"{self.path}: {self.message}" if self.path else self.message

    def as_dict(self) -> dict[str, str]:
        """Plain form for JSON output."""
        return {"path": self.path, "message": self.message, "severity": str(self.severity)}


class CaseError(Exception):
    """A case that cannot run; carries every error found (and the warnings beside them)."""

    def __init__(self, problems: list[Problem]):
        self.problems = problems
        errors = [p for p in problems if p.severity is Severity.error]
        super().__init__("\n".join(str(p) for p in errors))

    @property
    def errors(self) -> list[Problem]:
        """The problems that stop the run."""
        return [p for p in self.problems if p.severity is Severity.error]

    @property
    def warnings(self) -> list[Problem]:
        """The problems that do not."""
        return [p for p in self.problems if p.severity is Severity.warning]


def key_path(loc: tuple[str | int, ...]) -> str:
    """Join a location tuple as a TOML key path: ``('phases', 2, 'duration')`` →
    ``phases[2].duration``."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out
