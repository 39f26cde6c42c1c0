"""The phase kinds on the DNS grid: ``dns_develop`` and ``statistics`` (the bed still
fixed before a release; ``statistics`` samples), ``release`` (frees the mobile spheres)
and ``simulate`` (the generic advance of validation cases: mobile spheres free, LES on
request). They differ only in the model they prepare; the advance is
:func:`~saltation_cli.phases.timed.run_timed`'s.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from saltation_cli.phases.timed import run_timed

if TYPE_CHECKING:
    from saltation_cli.phases.pipeline import Pipeline

RELEASING = ("release", "simulate")


def dns_model(engine: Pipeline, phase):
    """The model a DNS phase runs: the engine's (built on the DNS grid if none yet),
    released for a releasing kind, its LES closure on or off as the phase says."""
    from saltation_cli.phases.pipeline import NotAvailable

    rc = engine.rc
    kind = phase.kind
    m = engine.model
    if m is None:
        m = engine.build(rc.dns_cells, hold=kind not in RELEASING, les=engine.uses_les)
    elif m.grid.cells != tuple(rc.dns_cells):
        raise NotAvailable(f"the '{kind}' phase runs on the DNS grid: interpolate first")
    if kind in RELEASING and getattr(m, "held", False):
        m.release()
        engine.run_dir.log(f"released {int((~m.particles.fixed).sum())} mobile spheres")
    if m.solver.les_built:
        m.solver.set_les(bool(getattr(phase, "les", False)))
    return m


def run(engine: Pipeline, i: int, phase, label: str, within: dict | None) -> dict:
    if within is None:
        engine.model = dns_model(engine, phase)
    return run_timed(engine, i, phase, label, within)
