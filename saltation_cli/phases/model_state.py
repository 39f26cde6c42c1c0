"""A model's prognostic state as checkpoint groups, and a model rebuilt from them.

Everything the next step reads is kept, so that a run continued from a checkpoint takes
bit for bit the steps of the uninterrupted run: the velocity, pressure and explicit
right-hand side of the previous step (AB2's history), the clock (time, step, previous dt),
the constant-flow-rate pressure gradient; with spheres every array of the
:class:`~saltation_cli.state.ParticleState` (contact history and last contact loads
included: the velocity-Verlet scheme starts from them), the case's fixed mask and whether
the bed is still held, and the coupling's inner-fluid integrals and marker layout
(:meth:`~saltation_cli.particles.coupling.ImmersedSpheres.saved_state`). What is derived
(markers and stencils, neighbour lists, the Poisson solver's tables; the eddy viscosity of
the last stage is kept, as the next step's viscous dt limit reads it)
is rebuilt; the DEM sums over contacts in the same order whatever the neighbour lists.
"""

from __future__ import annotations

import numpy as np

from saltation_cli.config.resolve import ResolvedCase
from saltation_cli.model import FluidModel, ParticleFluidModel
from saltation_cli.state import PARTICLE_ARRAYS, ParticleState


def model_groups(model: FluidModel) -> tuple[dict[str, dict[str, np.ndarray]], dict]:
    """(groups, meta) of ``model``'s prognostic state (arrays are not copied)."""
    s = model.state
    solver = model.solver
    history, history_meta = solver.scheme.saved_state()
    groups = {"flow": {"vel": s.vel, "p": s.p, **history}}
    if solver.les_built:  # the eddy viscosity the next dt limit reads
        groups["flow"]["nu_t"] = solver.eddy_viscosity_field
    meta = {
        "cells": [int(n) for n in model.grid.cells],
        "ghosts": int(solver.domain.ghosts),
        "les_built": solver.les_built,
        "les_on": solver.nu_t is not None,
        **history_meta,
        "pressure_gradient": float(s.pressure_gradient),
        "clock": {"time": s.clock.time, "step": s.clock.step, "dt_prev": s.clock.dt_prev},
    }
    if isinstance(model, ParticleFluidModel):
        p = model.particles
        groups["particles"] = {name: getattr(p, name) for name in PARTICLE_ARRAYS}
        groups["particles"]["free_fixed"] = model.free_fixed
        groups["coupling"] = model.coupling.saved_state()
        meta["held"] = bool(model.held)
    return groups, meta


def _in_layout(flow: dict[str, np.ndarray], meta: dict, domain, halo) -> dict:
    """The flow arrays of a checkpoint in the layout of ``domain``.

    The arrays are the whole grid with ``meta["ghosts"]`` ghost layers (a one-process
    checkpoint), or, with ``meta["block"]`` = (offset, cells), the interior of that block
    (ghosts 0: read from a sharded checkpoint,
    :func:`saltation_cli.phases.checkpoint_set.read_sharded`). The domain's interior is
    copied from its window of them; the ghosts are refilled by ``halo`` before any kernel
    reads them: the velocity's here, the eddy viscosity's at its next evaluation (the
    pressure's and the history's are never read). A one-process checkpoint of the same
    ghost width on one process is used as it is."""
    saved = int(meta.get("ghosts", 1))
    block = meta.get("block")
    origin = (0, 0, 0) if block is None else tuple(block[0])
    if block is None and saved == domain.ghosts and domain.is_whole_grid:
        return flow
    window = tuple(
        slice(saved + o - lo, saved + o - lo + n)
        for o, lo, n in zip(domain.offset, origin, domain.local_cells, strict=True)
    )
    out = {}
    for name, arr in flow.items():
        new = domain.new_velocity() if arr.ndim == 4 else domain.new_field()
        domain.interior_of(new)[...] = np.asarray(arr)[(..., *window)]
        out[name] = new
    halo.fill_velocity(out["vel"])
    return out


def restore_model(
    rc: ResolvedCase,
    groups: dict[str, dict[str, np.ndarray]],
    meta: dict,
    workers: int,
    comm=None,
) -> FluidModel:
    """The model of :func:`model_groups`, rebuilt for ``rc`` (on the ranks of ``comm``
    when given) and set to the saved state."""
    cells = tuple(int(n) for n in meta["cells"])
    les = bool(meta["les_built"])
    if "particles" in groups:
        saved = groups["particles"]
        arrays = {name: np.array(saved[name]) for name in PARTICLE_ARRAYS}
        particles = ParticleState(**arrays)
        particles.fixed[...] = saved["free_fixed"]
        model = ParticleFluidModel.from_case(
            rc,
            cells=cells,
            les=les,
            workers=workers,
            particles=particles,
            hold=bool(meta["held"]),
            layout=np.array(groups["coupling"]["layout"]),
            comm=comm,
        )
        # start() recomputed the inner integrals and the DEM reset the contact history:
        # take the saved ones back (on ranks the owners take their spheres anew)
        for name in PARTICLE_ARRAYS:
            getattr(model.particles, name)[...] = saved[name]
        model.coupling.restore_state(groups["coupling"])
    else:
        model = FluidModel.from_case(rc, cells=cells, les=les, workers=workers, comm=comm)
    flow = _in_layout(groups["flow"], meta, model.solver.domain, model.solver.halo)
    s = model.state
    s.vel[...] = flow["vel"]
    s.p[...] = flow["p"]
    model.solver.scheme.restore_state(flow, meta)
    if "nu_t" in flow and model.solver.les_built:
        model.solver.eddy_viscosity_field[...] = flow["nu_t"]
    s.pressure_gradient = float(meta["pressure_gradient"])
    clock = meta["clock"]
    s.clock.time = float(clock["time"])
    s.clock.step = int(clock["step"])
    s.clock.dt_prev = float(clock["dt_prev"])
    if les:
        model.solver.set_les(bool(meta["les_on"]))
    return model
