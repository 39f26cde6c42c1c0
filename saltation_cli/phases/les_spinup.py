"""``les_spinup``: the LES closure on the grid coarsened by ``grid.les_coarsening``, the
whole bed fixed (the paper's Sec. III A: turbulence developed cheaply first)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from saltation_cli.phases.timed import run_timed

if TYPE_CHECKING:
    from saltation_cli.phases.pipeline import Pipeline


def run(engine: Pipeline, i: int, phase, label: str, within: dict | None) -> dict:
    if within is None:
        rc = engine.rc
        m = engine.model
        if m is None or m.grid.cells != tuple(rc.les_cells):
            m = engine.build(rc.les_cells, hold=True, les=True)
        m.solver.set_les(True)
        engine.model = m
    return run_timed(engine, i, phase, label, within)
