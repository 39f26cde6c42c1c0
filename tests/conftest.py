"""Shared test helpers: the repository root and small case files written on the fly."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

import saltation_cli

ROOT = Path(__file__).resolve().parent.parent
CASES = ROOT / "cases"

# The processes the tests start (mpiexec ranks, the check scripts of tests/parallel, the
# console script) import the saltation_cli this process imports: the code under test,
# and one numba cache. Without it a check script or `saltate` imports the installed copy
# beside a checkout, whose kernels numba caches apart: on a fresh install the MPI tests
# compiled every kernel again, some 85 s of the README's test command.
_PACKAGE_ROOT = str(Path(saltation_cli.__file__).resolve().parent.parent)
os.environ["PYTHONPATH"] = os.pathsep.join(
    p for p in (_PACKAGE_ROOT, os.environ.get("PYTHONPATH")) if p
)


def pytest_collection_modifyitems(session, config, items):
    """Run the MPI tests (``tests/parallel``) last. Their ranks are other processes that
    load this process's compiled kernels from numba's cache if it wrote them first; run
    first, they write kernels that this process then loads instead of compiling, and the
    machine-code test must compile those again to read them (cached code cannot be
    inspected): some 40 s of a cold run."""
    parallel = ROOT / "tests" / "parallel"
    items.sort(key=lambda item: Path(str(item.fspath)).is_relative_to(parallel))


# A small valid channel with two inline spheres; tests alter it by text replacement.
BASE_CASE = """\
[case]
name = "t"

[domain]
lengths = [0.002, 0.002, 0.002]

[domain.boundaries]
x_low = "periodic"
x_high = "periodic"

[grid]
cells = [32, 32, 32]

[fluid]
density = 1000.0
kinematic_viscosity = 1.0e-6

[forcing]
body_force = [0.5, 0.0, 0.0]

[particles.material]
density = 2650.0
diameter = 0.001
restitution = 0.9

[particles.source]
kind = "inline"
spheres = [
  { position = [0.0005, 0.0005, 0.0005] },
  { position = [0.0015, 0.0005, 0.0015] },
]

[numerics]
dt = 1.0e-5

[[phases]]
kind = "simulate"
duration = 1.0e-3
"""


@pytest.fixture
def make_case(tmp_path: Path):
    """Write a case file and return its path.

    ``make_case((old, new), ...)`` writes the base case with each ``old`` text replaced by
    ``new`` (each must occur); ``make_case(text=...)`` writes the given text.
    """

    def make(*replacements: tuple[str, str], text: str = BASE_CASE, name: str = "case.toml"):
        for old, new in replacements:
            assert old in text, f"{old!r} not in the case text"
            text = text.replace(old, new, 1)
        path = tmp_path / name
        path.write_text(text, encoding="utf-8")
        return path

    return make
