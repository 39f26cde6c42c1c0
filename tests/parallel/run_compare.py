"""Two run directories of the same case compared: the diagnostics and statistics tables,
the final checkpoint's flow and statistics sums (either kind of checkpoint) and every
field snapshot, each as its largest difference relative to its scale."""

from __future__ import annotations

import csv
from pathlib import Path

import h5py
import numpy as np

from saltation_cli.io.checkpoint import read_checkpoint
from saltation_cli.phases.checkpoint_set import is_sharded, list_all, read_sharded

# a profile column's scale: the velocities by the mean velocity, the stresses by the total
# (V and the stresses of a short run are round-off themselves, the rms a difference of
# sums: relative to their own size they would compare noise)
_SCALE = {"V": "U", "W": "U", "u_rms": "U", "v_rms": "U", "w_rms": "U", "uv": "total_stress"}
_SCALE |= {"viscous_stress": "total_stress", "les_stress": "total_stress"}


def _table(path: Path) -> dict[str, np.ndarray]:
    rows = list(csv.DictReader(open(path, encoding="utf-8")))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def _rel(a, b, scale=None) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape:
        return float("inf")
    s = float(np.abs(a).max()) if scale is None else scale
    return float(np.abs(a - b).max()) / (s or 1.0)


def final_flow(run: Path) -> tuple[str, dict, dict]:
    """(name, flow interiors, statistics sums) of the run's newest checkpoint."""
    path = list_all(run / "checkpoints")[0]
    if is_sharded(path):
        groups, meta = read_sharded(path)
        flow = groups["flow"]
    else:
        groups, meta = read_checkpoint(path)
        g = meta["model"]["ghosts"]
        flow = {k: np.asarray(v)[(..., *(slice(g, -g),) * 3)] for k, v in groups["flow"].items()}
    return path.name, flow, dict(groups.get("profiles", {}))


def differences(a: Path, b: Path) -> dict[str, float]:
    """Every compared quantity's relative difference between runs ``a`` and ``b``."""
    out: dict[str, float] = {}
    tables = ["diagnostics.csv", *sorted(f"stats/{p.name}" for p in (a / "stats").glob("*.csv"))]
    for name in tables:
        ta, tb = _table(a / name), _table(b / name)
        for k, col in ta.items():
            scale = float(np.abs(ta[_SCALE.get(k, k)]).max()) if name.startswith("stats") else None
            if k == "max_divergence":  # itself relative to max |u| / dx: round-off noise
                scale = 1.0
            out[f"{name}:{k}"] = _rel(col, tb[k], scale)
    na, fa, sa = final_flow(a)
    nb, fb, sb = final_flow(b)
    out["final checkpoint step"] = 0.0 if na.split(".")[0] == nb.split(".")[0] else float("inf")
    for k in fa:
        out[f"checkpoint:{k}"] = _rel(fa[k], fb[k])
    for k in sa:
        out[f"checkpoint:profiles:{k}"] = _rel(sa[k], sb[k])
    snaps = sorted(p.name for p in (a / "fields").glob("fields_?????????.h5"))
    assert snaps == sorted(p.name for p in (b / "fields").glob("fields_?????????.h5"))
    for name in snaps:
        with h5py.File(a / "fields" / name) as fa_, h5py.File(b / "fields" / name) as fb_:
            for k in fa_["fields"]:
                out[f"fields/{name}:{k}"] = _rel(fa_["fields"][k][()], fb_["fields"][k][()])
    return out


def worst(diffs: dict[str, float]) -> tuple[str, float]:
    key = max(diffs, key=diffs.get)
    return key, diffs[key]
