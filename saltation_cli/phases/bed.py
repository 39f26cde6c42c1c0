"""``bed``: build (generate, import or take inline) the bed and write ``particles/bed.h5``.

The spheres wait in the engine (``engine.bed``) for the first model that carries them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from saltation_cli.bed.sphere_file import SphereSet
from saltation_cli.model import particle_state

if TYPE_CHECKING:
    from saltation_cli.phases.pipeline import Pipeline


def run(engine: Pipeline, i: int, phase, label: str, within: dict | None) -> dict:
    from saltation_cli.bed.build import build_bed
    from saltation_cli.io.particles_xdmf import write_spheres_xdmf

    rc = engine.rc
    built = None
    if engine.comm is None or engine.comm.Get_rank() == 0:
        spheres, fixed = build_bed(rc)
        built = (spheres.position, spheres.diameter, fixed)
    if engine.comm is not None:  # built once, the same bed on every rank
        built = engine.comm.bcast(built, root=0)
    position, diameter, fixed = built
    engine.bed = particle_state(rc, position, diameter, fixed)
    if engine.run_dir.writes:
        folder = engine.run_dir.path / "particles"
        folder.mkdir(exist_ok=True)
        write_spheres_xdmf(folder / "bed.h5", SphereSet(position, diameter, fixed))
    engine.run_dir.log(f"bed: {len(fixed)} spheres, {int((~fixed).sum())} mobile")
    return {}
