"""A model of one AB2 step of the flow solver on P ranks, from measured costs.

    T(P) = c N / P                                  (compute: every kernel and the FFTs)
         + F [2 g (ny + 2g)] 8 B [s_x (lz + 2g) + s_z (lx + 2g)] / beta + m_halo alpha
         + sum over the 8 transposes of (bytes sent / beta + messages alpha)

with lx = nx / px, lz = nz / pz, s_x = 1 if px > 1 (else 0), and so on; the transposes of
one pressure solve (``parallel/pressure_mpi.py``) send (p - 1) / p of the array they
move: twice the real block within a column of the process grid (pz ranks), twice the
block of z modes lx ny (nz / 2 + 1) / pz within the column and four times within the row
(px ranks), complex. Run ``python benchmarks/scaling_model.py``; the constants and the
network are stated below and in benchmarks/SCALING.md.
"""

from __future__ import annotations

C_NS = 50.3  # ns/cell/step of one core (bench fluid 256x128x128, 1 rank x 1 thread)
# per flow: component fills of the halo per step, ghost width, compute relative to C_NS
# (laden: the IBM forcing, loads and DEM; 2.36x the single-phase step measured on the
# paper's own grid and bed on 2 ranks, 7.01 s against 2.97 s, 2026-12-22; 2.43x, 7.23 s,
# before the markers' layout kernel)
LADEN = 2.36
FLOWS = {"single-phase": (10, 1, 1.0), "laden (3 IBM sweeps)": (28, 2, LADEN)}
# the spheres' messages: collectives per laden step (IBM ghosts, plan and loads back: 3;
# DEM migration, plan and ghosts: 3; per DEM sub-step a ghost refresh and a reduction,
# 8 sub-steps in the paper's case: 16), each a neighbourhood collective over the 8
# neighbour ranks (since 2026-12-22; before, an all-to-all reaching every rank: P - 1
# messages), at ALPHA_OBJECT a message (pickling included; an assumption, not measured
# at scale)
PARTICLE_COLLECTIVES = 22
ALPHA_OBJECT = 5e-6
# the paper's pipeline (cases/paper.toml, saltate validate): steps per phase, grid, and
# whether the spheres move (held bed: forcing only; counted as a laden step, an upper
# bound)
PIPELINE = [
    ("les_spinup", 346_873, (480, 80, 320)),
    ("dns_develop", 231_249, (960, 160, 640)),
    ("statistics (single-phase)", 115_625, (960, 160, 640)),
    ("release", 69_375, (960, 160, 640)),
    ("statistics (two-phase)", 69_375, (960, 160, 640)),
]
NETWORKS = {
    # per-rank bandwidth [B/s] and latency [s]
    "measured here (shared memory, packing included)": (1.2e9, 2e-6),
    "32 ranks per node on 200 Gb/s (25 GB/s per node)": (25e9 / 32, 2e-6),
}


def step_seconds(cells, px, pz, ghosts, fills, beta, alpha, work=1.0):
    nx, ny, nz = cells
    lx, lz = nx / px, nz / pz
    split_x, split_z = px > 1, pz > 1
    plane = 2 * ghosts * (ny + 2 * ghosts) * 8.0
    halo_bytes = fills * plane * (split_x * (lz + 2 * ghosts) + split_z * (lx + 2 * ghosts))
    halo_messages = fills * 2 * (split_x + split_z)
    real = lx * ny * lz * 8.0
    modes = lx * ny * (nz / 2 + 1) / pz * 16.0
    tr_bytes = 2 * real * (pz - 1) / pz + 2 * modes * (pz - 1) / pz + 4 * modes * (px - 1) / px
    tr_messages = 4 * (pz - 1) + 4 * (px - 1)
    compute = work * C_NS * 1e-9 * nx * ny * nz / (px * pz)
    halo = halo_bytes / beta + halo_messages * alpha
    transposes = tr_bytes / beta + tr_messages * alpha
    return compute, halo, transposes, halo_bytes, tr_bytes


def main() -> None:
    cases = [
        ("bench 256x128x128", (256, 128, 128), [(1, 1), (2, 1)]),
        ("paper DNS 960x160x640", (960, 160, 640), [(1, 1), (15, 10), (30, 20)]),
    ]
    for network, (beta, alpha) in NETWORKS.items():
        print(f"\n{network}: beta {beta / 1e9:.2f} GB/s per rank, alpha {alpha * 1e6:.0f} us")
        print("| case | flow | ranks | compute ms | halo ms | transposes ms | step ms |"
              " MiB sent/rank | efficiency |")  # fmt: skip
        print("|---|---|--:|--:|--:|--:|--:|--:|--:|")
        for name, cells, grids in cases:
            for flow, (fills, ghosts, work) in FLOWS.items():
                t1 = None
                for px, pz in grids:
                    c, h, t, hb, tb = step_seconds(cells, px, pz, ghosts, fills, beta, alpha, work)
                    total = c + h + t
                    t1 = total if t1 is None else t1
                    eff = t1 / (total * px * pz)
                    print(f"| {name} | {flow} | {px}x{pz} | {1e3 * c:.1f} | {1e3 * h:.1f} |"
                          f" {1e3 * t:.1f} | {1e3 * total:.1f} | {(hb + tb) / 2**20:.1f} |"
                          f" {100 * eff:.0f} % |")  # fmt: skip


def particle_seconds(ranks: int, neighbours: bool = True) -> float:
    """The spheres' collectives of one laden step on ``ranks`` ranks (``neighbours``: with
    the 8 neighbour ranks only, as now; False: with every rank, as before 2026-12-22)."""
    peers = min(ranks - 1, 8) if neighbours else ranks - 1
    return PARTICLE_COLLECTIVES * peers * ALPHA_OBJECT


def pipeline(neighbours: bool = True) -> None:
    """The paper's whole pipeline on 150 (15 x 10) and 600 (30 x 20) ranks: every step
    laden (the bed is held in the phases before the release), the LES grid split alike."""
    fills, ghosts, work = FLOWS["laden (3 IBM sweeps)"]
    how = "the 8 neighbours only (as now)" if neighbours else "every rank (as before)"
    for network, (beta, alpha) in NETWORKS.items():
        print(f"\n{network}: the paper's pipeline, spheres' messages to {how}")
        print("| phase | steps | grid | 15x10 ms/step | 15x10 h | 30x20 ms/step | 30x20 h |")
        print("|---|--:|---|--:|--:|--:|--:|")
        total = {150: 0.0, 600: 0.0}
        for phase, steps, cells in PIPELINE:
            row = []
            for (px, pz), ranks in (((15, 10), 150), ((30, 20), 600)):
                c, h, t, _, _ = step_seconds(cells, px, pz, ghosts, fills, beta, alpha, work)
                step = c + h + t + particle_seconds(ranks, neighbours)
                total[ranks] += steps * step
                row.append(f"{1e3 * step:.1f} | {steps * step / 3600:.1f}")
            print(f"| {phase} | {steps} | {'x'.join(map(str, cells))} | {' | '.join(row)} |")
        print(f"| whole pipeline | | | | {total[150] / 3600:.0f} | | {total[600] / 3600:.0f} |")


if __name__ == "__main__":
    main()
    pipeline()
    pipeline(neighbours=False)
