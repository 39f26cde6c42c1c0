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
    spheres, fixed = build_bed(rc)
    engine.bed = particle_state(rc, spheres.position, spheres.diameter, fixed)
    folder = engine.run_dir.path / "particles"
    folder.mkdir(exist_ok=True)
    write_spheres_xdmf(folder / "bed.h5", SphereSet(spheres.position, spheres.diameter, fixed))
    engine.run_dir.log(f"bed: {len(fixed)} spheres, {int((~fixed).sum())} mobile")
    return {}
