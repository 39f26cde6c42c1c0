"""``interpolate``: the LES flow onto the DNS grid, divergence-free
(:func:`~saltation_cli.fluid.interpolate.refine_velocity`); logs the kinetic energy
before and after. On the ranks of a distributed run the coarse field is gathered whole on
every rank (once; 1 / les_coarsening^3 of the fine field's memory) and each rank
interpolates its own block of the fine grid from it, then the distributed pressure solver
projects."""

from __future__ import annotations

from typing import TYPE_CHECKING

from saltation_cli.fluid.diagnostics import kinetic_energy
from saltation_cli.model import ParticleFluidModel

if TYPE_CHECKING:
    from saltation_cli.phases.pipeline import Pipeline


def run(engine: Pipeline, i: int, phase, label: str, within: dict | None) -> dict:
    from saltation_cli.fluid.interpolate import refine_velocity
    from saltation_cli.phases.pipeline import NotAvailable

    coarse = engine.model
    if coarse is None:
        raise NotAvailable("interpolate needs a flow to interpolate (an les_spinup before)")
    fine = engine.build(
        engine.rc.dns_cells, hold=getattr(coarse, "held", True), les=engine.uses_les
    )
    # the whole coarse field (every rank's block gathered on a distributed run); each rank
    # interpolates its block of the fine grid from it
    coarse_vel = coarse.solver.domain.gather_global(coarse.state.vel)
    fine.state.vel[...] = refine_velocity(coarse.grid, coarse_vel, fine.grid, solver=fine.solver)
    fine.state.clock.time = coarse.state.clock.time
    fine.state.clock.step = coarse.state.clock.step
    if isinstance(fine, ParticleFluidModel):
        fine.coupling.start(fine.state.vel)  # the inner integrals of the new field
    engine.model = fine
    e0 = kinetic_energy(coarse.solver.domain, coarse.state.vel)
    e1 = kinetic_energy(fine.solver.domain, fine.state.vel)
    engine.run_dir.log(
        f"interpolated {'x'.join(map(str, coarse.grid.cells))} ->"
        f" {'x'.join(map(str, fine.grid.cells))}: kinetic energy {e0:.6g} -> {e1:.6g}"
        f" m^2/s^2 (ratio {e1 / e0 if e0 else float('nan'):.4f})"
    )
    return {"kinetic_energy_coarse": e0, "kinetic_energy_fine": e1}
