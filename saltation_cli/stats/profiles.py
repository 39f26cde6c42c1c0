"""Plane- and time-averaged fluid profiles over y, over the fluid only: means, second
moments and the shear stresses.

Notes
-----
Velocities are interpolated to cell centres and averaged over x-z planes and samples with
the fluid fraction :math:`w = 1 - \\alpha` of each cell as weight (:math:`\\alpha` the solid
volume fraction of the spheres; :math:`w = 1` without them), so that the averages are over
the fluid phase as in the paper's Section III:

.. math::

    \\langle q \\rangle(y) = \\frac{\\sum_{\\mathrm{samples}} \\sum_{x,z} w\\, q}
                              {\\sum_{\\mathrm{samples}} \\sum_{x,z} w},

:math:`\\langle u'u' \\rangle = \\langle uu \\rangle - \\langle u\\rangle^2`, etc. The total
shear stress is :math:`-\\langle u'v' \\rangle + \\nu\\, \\partial U/\\partial y +
\\langle \\nu_t\\, \\partial u/\\partial y \\rangle` (the last term with an LES closure on;
:math:`\\partial U/\\partial y` by central differences of the mean profile). The sums are
kept (not the means) so that a checkpoint holds the accumulator exactly.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from saltation_cli.grid import StaggeredGrid
from saltation_cli.kernels.plane_sums import plane_sums

SUMS = ("weight", "u", "v", "w", "uu", "vv", "ww", "uv", "nut_dudy")  # a checkpoint keeps them


@dataclass
class PlaneProfiles:
    """Running sums of fluid-weighted plane sums at the ny cell-centre heights."""

    ny: int
    samples: int = 0
    sums: dict[str, np.ndarray] = field(default_factory=dict)
    plane_cells: int = 1  # nx * nz, for the mean fluid fraction of a plane

    def __post_init__(self) -> None:
        for name in SUMS:
            self.sums.setdefault(name, np.zeros(self.ny))

    def sample(
        self,
        grid: StaggeredGrid,
        vel: np.ndarray,
        fluid_fraction: np.ndarray | None = None,
        nu_t: np.ndarray | None = None,
    ) -> None:
        """Add one sample of the velocity (ghosts filled).

        ``grid``: the grid, or the domain whose fields ``vel`` and ``nu_t`` are of (its
        ghost width). ``fluid_fraction``: (nx, ny, nz) weights 1 - solid fraction (None:
        1); ``nu_t``: the eddy viscosity with ghosts (None: no LES stress).
        """
        g = int(grid.ghosts)
        nx, ny, nz = (n - 2 * g for n in vel.shape[1:])
        # this sample's plane sums over the block, in the order of SUMS (one numba pass)
        plane = np.empty((len(SUMS), ny))
        dummy = np.zeros((1, 1, 1))
        weight = dummy if fluid_fraction is None else np.ascontiguousarray(fluid_fraction)
        eddy = dummy if nu_t is None else nu_t
        plane_sums(
            vel, g, weight, fluid_fraction is not None, eddy, nu_t is not None,
            1.0 / float(grid.spacing[1]), plane,
        )  # fmt: skip
        if getattr(grid, "comm", None) is not None:  # a rank's block: the whole planes
            plane = grid.sum_arrays_over_ranks(plane)
            nx, _, nz = grid.grid.cells
        self.plane_cells = nx * nz
        for row, name in enumerate(SUMS):
            if name != "nut_dudy" or nu_t is not None:
                self.sums[name] += plane[row]
        self.samples += 1

    def means(self, nu: float = 0.0, dy: float | None = None) -> dict[str, np.ndarray]:
        """U, V, W, u_rms, v_rms, w_rms, -u'v', the viscous, LES and total shear stresses
        [m^2/s^2] (``nu`` the kinematic viscosity, ``dy`` the cell height; stresses other
        than -u'v' are zero without them), and the mean fluid fraction of each plane."""
        if self.samples == 0:
            raise ValueError("no samples")
        weight = self.sums["weight"]
        safe = np.where(weight > 0.0, weight, 1.0)
        m = {k: np.where(weight > 0.0, s / safe, 0.0) for k, s in self.sums.items()}
        reynolds = -(m["uv"] - m["u"] * m["v"])
        viscous = nu * np.gradient(m["u"], dy) if (dy and self.ny > 1) else 0.0 * m["u"]
        les = m["nut_dudy"]
        return {
            "U": m["u"],
            "V": m["v"],
            "W": m["w"],
            "u_rms": np.sqrt(np.maximum(m["uu"] - m["u"] ** 2, 0.0)),
            "v_rms": np.sqrt(np.maximum(m["vv"] - m["v"] ** 2, 0.0)),
            "w_rms": np.sqrt(np.maximum(m["ww"] - m["w"] ** 2, 0.0)),
            "uv": reynolds,
            "viscous_stress": viscous,
            "les_stress": les,
            "total_stress": reynolds + viscous + les,
            "fluid_fraction": weight / (self.samples * self.plane_cells),
        }
