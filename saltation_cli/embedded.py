"""Case files shipped with saltate (``cases/`` in the source tree, packaged in the wheel)."""

from __future__ import annotations

from pathlib import Path

DEFAULT_CASE = "demo.toml"


def cases_dir() -> Path:
    """The folder of shipped cases: inside the installed package, else the source tree's."""
    packaged = Path(__file__).resolve().parent / "cases"
    if packaged.is_dir():
        return packaged
    return Path(__file__).resolve().parent.parent / "cases"


def default_case() -> Path:
    """The embedded default case that ``saltate run`` uses without an argument."""
    return cases_dir() / DEFAULT_CASE
