"""Generate a bed on the paper's box and compare it with the paper's own bed.

The paper case (``cases/paper.toml``: box 60 D x 10 D x 40 D, D = 1 mm, E = 10 MPa,
nu = 0.3, mu = 0.4, rho_s = 2650 kg/m^3, the potential contact law, |g| = 69.8 m/s^2,
seed 2014) with its sphere source replaced by the generator: 6355 spheres, crest
k = 0.3 d = 3 mm. Prints the wall time of the generation and, beside the same figures for
the imported paper bed, the count, crest height, bed solid fraction and coordination
(:func:`saltation_cli.bed.statistics.bed_statistics`). Targets: 6355 +- 5 % spheres,
k = 3 mm +- 0.2 D, bed solid fraction 0.55-0.64, under 15 minutes on 2 cores.

Usage: ``python benchmarks/bed_generator.py [--count N] [--crest K] [--seed S]
[--box-x LX --box-z LZ] [--save PATH.h5]``
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from saltation_cli.bed.build import build_bed  # noqa: E402
from saltation_cli.bed.statistics import bed_statistics  # noqa: E402
from saltation_cli.config.loading import read_case_file  # noqa: E402
from saltation_cli.config.particles import GeneratorSource  # noqa: E402
from saltation_cli.config.resolve import resolve_case  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=6355)
    ap.add_argument("--crest", type=float, default=0.003, help="target crest height [m]")
    ap.add_argument("--seed", type=int, default=None, help="default: the case's run.seed")
    ap.add_argument("--box-x", type=float, default=None, help="Lx [m] (default: the paper's)")
    ap.add_argument("--box-z", type=float, default=None, help="Lz [m] (default: the paper's)")
    ap.add_argument("--save", type=Path, default=None, help="write the bed (HDF5 + XDMF)")
    args = ap.parse_args()

    path = ROOT / "cases" / "paper.toml"
    paper = resolve_case(read_case_file(path), path.parent)
    paper_bed, paper_fixed = build_bed(paper)

    case = read_case_file(path)
    lengths = list(case.domain.lengths)
    if args.box_x:
        lengths[0] = args.box_x
    if args.box_z:
        lengths[2] = args.box_z
    domain = case.domain.model_copy(update={"lengths": tuple(lengths)})
    source = GeneratorSource(kind="generator", count=args.count, crest_height=args.crest)
    particles = case.particles.model_copy(update={"source": source})
    run = case.run if args.seed is None else case.run.model_copy(update={"seed": args.seed})
    # the grid is not needed for the bed: keep the resolver's checks quiet with D/dx = 16
    cells = tuple(round(L / 6.25e-5) for L in lengths)
    grid = case.grid.model_copy(update={"cells": cells})
    gen_case = case.model_copy(
        update={"domain": domain, "particles": particles, "run": run, "grid": grid}
    )
    rc = resolve_case(gen_case, path.parent)

    t0 = time.perf_counter()
    stamps: dict[str, float] = {}

    def progress(stage: str, fraction: float) -> None:
        if stage not in stamps:
            stamps[stage] = time.perf_counter() - t0
            print(f"  {stamps[stage]:8.1f} s  {stage}", flush=True)

    bed, fixed = build_bed(rc, progress=progress)
    wall = time.perf_counter() - t0
    if args.save is not None:
        from saltation_cli.io.particles_xdmf import write_spheres_xdmf

        write_spheres_xdmf(args.save, bed)

    gen = bed_statistics(bed, lengths, fixed)
    ref = bed_statistics(paper_bed, paper.case.domain.lengths, paper_fixed)
    d = gen["diameter"]
    rows = [
        ("spheres", "count", "{:d}"),
        ("crest height k [mm]", "crest_height", "{:.4f}"),
        ("mean surface [mm]", "mean_surface", "{:.4f}"),
        ("bed solid fraction (D/2 .. mean surface)", "bed_solid_fraction", "{:.4f}"),
        ("solid fraction wall .. mean surface", "solid_fraction_below_surface", "{:.4f}"),
        ("coordination (sphere-sphere)", "coordination", "{:.3f}"),
        ("coordination with walls", "coordination_with_walls", "{:.3f}"),
        ("fixed (centre < 1 mm)", "fixed", "{:d}"),
    ]
    print(f"\nbox {lengths[0] / d:.0f} D x {lengths[2] / d:.0f} D, generated in {wall:.1f} s")
    print(f"{'':44s} {'generated':>12s} {'paper bed':>12s}")
    for label, key, fmt in rows:
        scale = 1e3 if "[mm]" in label else 1
        a, b = gen[key], ref[key]
        if scale != 1:
            a, b = a * scale, b * scale
        print(f"{label:44s} {fmt.format(a):>12s} {fmt.format(b):>12s}")
    target = args.count
    ok_count = abs(gen["count"] - target) <= 0.05 * target
    ok_crest = abs(gen["crest_height"] - args.crest) <= 0.2 * d
    ok_phi = 0.55 <= gen["bed_solid_fraction"] <= 0.64
    print(f"\ntargets: count {ok_count}, crest {ok_crest}, solid fraction {ok_phi}")


if __name__ == "__main__":
    main()
