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
# (laden: the IBM forcing, loads and DEM, 1.8-2.3x the single-phase step in bench ibm)
FLOWS = {"single-phase": (10, 1, 1.0), "laden (3 IBM sweeps)": (28, 2, 2.0)}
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


if __name__ == "__main__":
    main()
