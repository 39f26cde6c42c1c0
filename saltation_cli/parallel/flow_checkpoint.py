"""The flow's state as a sharded checkpoint: saved on one process grid, restored on any.

What the next step reads (:class:`~saltation_cli.state.FlowState` and the time scheme's
history) goes into :func:`~saltation_cli.parallel.shards.write_sharded` as the interiors
of the rank's block (the ghosts are refilled on restore, so the ghost width may differ
too); the clock, the constant-flow-rate gradient and the scheme's own record go into the
meta. :func:`restore_flow` reads the block of whatever process grid the restarted run has.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from saltation_cli.io.checkpoint import CheckpointError
from saltation_cli.parallel.shards import read_block, write_sharded


def save_flow(directory: Path, solver, state, process_grid: tuple[int, int]) -> Path:
    """Write the sharded checkpoint of ``state`` at its step (collective over the
    solver's communicator); returns the index's path."""
    dom = solver.domain
    arrays, scheme_meta = solver.scheme.saved_state()
    fields = {"vel": state.vel, "p": state.p}
    fields.update({f"scheme.{name}": arr for name, arr in arrays.items()})
    fields = {name: np.ascontiguousarray(dom.interior_of(arr)) for name, arr in fields.items()}
    meta = {
        "time": state.clock.time,
        "step": state.clock.step,
        "dt_prev": state.clock.dt_prev,
        "pressure_gradient": state.pressure_gradient,
        "scheme": solver.scheme.name,
        "scheme_meta": scheme_meta,
    }
    block = (dom.offset, dom.local_cells)
    return write_sharded(
        directory, state.clock.step, fields, meta, block, dom.grid.cells, process_grid, dom.comm
    )


def restore_flow(index: Path, solver, state) -> None:
    """Fill ``state`` and the solver's scheme history from the checkpoint's block of this
    rank (CheckpointError if it cannot be read or was written by another time scheme)."""
    dom = solver.domain
    fields, meta = read_block(index, dom.offset, dom.local_cells)
    if meta["scheme"] != solver.scheme.name:
        raise CheckpointError(
            f"checkpoint {index}: written by time scheme {meta['scheme']!r}, the run has"
            f" {solver.scheme.name!r}"
        )
    dom.interior_of(state.vel)[...] = fields["vel"]
    dom.interior_of(state.p)[...] = fields["p"]
    arrays, _ = solver.scheme.saved_state()
    restored = {}
    for name, arr in arrays.items():
        full = np.zeros_like(arr)
        dom.interior_of(full)[...] = fields[f"scheme.{name}"]
        restored[name] = full
    solver.scheme.restore_state(restored, meta["scheme_meta"])
    state.clock.time = float(meta["time"])
    state.clock.step = int(meta["step"])
    state.clock.dt_prev = float(meta["dt_prev"])
    state.pressure_gradient = float(meta["pressure_gradient"])
    solver.halo.fill_velocity(state.vel)  # as at the end of the step that was saved
