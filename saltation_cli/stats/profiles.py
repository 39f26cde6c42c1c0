"""Plane- and time-averaged fluid profiles over y: means and second moments.

Notes
-----
Velocities are interpolated to cell centres, then averaged over x-z planes and samples:
:math:`\\langle u \\rangle(y)`, :math:`\\langle u'u' \\rangle = \\langle uu \\rangle -
\\langle u\\rangle^2`, etc. The sums are kept (not the means) so that a checkpoint holds
the accumulator exactly.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from saltation_cli.grid import StaggeredGrid

MOMENTS = ("u", "v", "w", "uu", "vv", "ww", "uv")


@dataclass
class PlaneProfiles:
    """Running sums of plane averages at the ny cell-centre heights."""

    ny: int
    samples: int = 0
    sums: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in MOMENTS:
            self.sums.setdefault(name, np.zeros(self.ny))

    def sample(self, grid: StaggeredGrid, vel: np.ndarray) -> None:
        """Add one sample of the velocity (ghosts filled)."""
        inner = slice(1, -1)
        u = 0.5 * (vel[0, 1:-1, inner, inner] + vel[0, :-2, inner, inner])
        v = 0.5 * (vel[1, inner, 1:-1, inner] + vel[1, inner, :-2, inner])
        w = 0.5 * (vel[2, inner, inner, 1:-1] + vel[2, inner, inner, :-2])
        for name, value in (("u", u), ("v", v), ("w", w)):
            self.sums[name] += value.mean(axis=(0, 2))
        self.sums["uu"] += (u * u).mean(axis=(0, 2))
        self.sums["vv"] += (v * v).mean(axis=(0, 2))
        self.sums["ww"] += (w * w).mean(axis=(0, 2))
        self.sums["uv"] += (u * v).mean(axis=(0, 2))
        self.samples += 1

    def means(self) -> dict[str, np.ndarray]:
        """U, V, W, u_rms, v_rms, w_rms and -u'v' over y."""
        if self.samples == 0:
            raise ValueError("no samples")
        m = {k: s / self.samples for k, s in self.sums.items()}
        return {
            "U": m["u"],
            "V": m["v"],
            "W": m["w"],
            "u_rms": np.sqrt(np.maximum(m["uu"] - m["u"] ** 2, 0.0)),
            "v_rms": np.sqrt(np.maximum(m["vv"] - m["v"] ** 2, 0.0)),
            "w_rms": np.sqrt(np.maximum(m["ww"] - m["w"] ** 2, 0.0)),
            "uv": -(m["uv"] - m["u"] * m["v"]),
        }
