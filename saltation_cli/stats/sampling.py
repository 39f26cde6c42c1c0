"""What a statistics phase samples besides the fluid profiles: the fluid fraction that
weights them, and the dispersed phase (binned profiles and per-sphere mean velocities)."""

from __future__ import annotations

import numpy as np

from saltation_cli.config.resolve import ResolvedCase
from saltation_cli.io.run_directory import RunDirectory
from saltation_cli.model import FluidModel, ParticleFluidModel
from saltation_cli.state import ParticleState
from saltation_cli.stats.particle_profiles import (
    ParticleProfiles,
    sediment_flux_particles,
    sediment_flux_profile,
)


class GrainStatistics:
    """The dispersed phase's accumulators of a statistics phase: the binned profiles
    (:class:`~saltation_cli.stats.particle_profiles.ParticleProfiles`, bins of D/10) and
    each mobile sphere's summed streamwise velocity (for the particle-based sediment flux,
    the paper's second way)."""

    def __init__(self, profiles: ParticleProfiles, u_sum: np.ndarray, mobile: np.ndarray):
        self.profiles = profiles
        self.u_sum = u_sum
        self.mobile = mobile

    @classmethod
    def start(cls, rc: ResolvedCase, particles: ParticleState) -> GrainStatistics:
        d = float(np.median(particles.diameter))
        prof = ParticleProfiles(diameter=d, height=float(rc.case.domain.lengths[1]))
        mobile = ~particles.fixed
        return cls(prof, np.zeros(int(mobile.sum())), mobile.copy())

    def sample(self, p: ParticleState) -> None:
        m = self.mobile
        self.profiles.sample(p.position, p.velocity, p.omega, p.diameter, m)
        self.u_sum += p.velocity[m, 0]

    def state(self) -> tuple[dict[str, np.ndarray], dict]:
        st = self.profiles.state()
        arrays = {f"sum_{k}": v for k, v in st["sums"].items()} | {"u_sum": self.u_sum}
        info = {k: v for k, v in st.items() if k != "sums"}
        return arrays, info

    def restore(self, saved: dict) -> None:
        arrays = saved["arrays"]
        st = {k: v for k, v in saved.items() if k != "arrays"}
        st["sums"] = {k[4:]: np.array(v) for k, v in arrays.items() if k.startswith("sum_")}
        self.profiles = ParticleProfiles.from_state(st)
        self.u_sum = np.array(arrays["u_sum"])

    def write(self, run: RunDirectory, i: int, rc: ResolvedCase) -> dict:
        """stats/particles_phaseI.csv (the binned profiles) and the sediment flux phi both
        ways; returns the manifest entries."""
        case = rc.case
        g = float(np.linalg.norm(case.gravity.acceleration)) or None
        cols = self.profiles.means(case.domain.lengths, g=g)
        path = run.write_table(f"stats/particles_phase{i}.csv", cols)
        entry = {"particle_profiles": str(path.relative_to(run.path))}
        if g:
            s = case.particles.material.density / case.fluid.density
            d = self.profiles.diameter
            lx, _, lz = case.domain.lengths
            mean_u = self.u_sum / self.profiles.samples
            q = np.nan_to_num(cols["q"])
            entry["phi_profile"] = sediment_flux_profile(q, self.profiles.widths, s, g, d)
            entry["phi_particles"] = sediment_flux_particles(mean_u, d, lx * lz, s, g)
        return entry


class FluidFraction:
    """1 - solid fraction at the cell centres (interior), for fluid-phase averages: once
    while the bed is held (it cannot move), at every call once spheres move; None
    without spheres."""

    def __init__(self, model: FluidModel) -> None:
        self.model = model
        self._held = None

    def __call__(self) -> np.ndarray | None:
        m = self.model
        if not isinstance(m, ParticleFluidModel):
            return None
        if m.held and self._held is not None:
            return self._held
        from saltation_cli.particles.volume_fraction import solid_fraction

        dom = m.solver.domain  # a rank's block: its cells only
        alpha = solid_fraction(
            m.grid, m.particles.position, m.particles.radius, block=(dom.offset, dom.cells)
        )
        fluid = np.clip(1.0 - alpha[1:-1, 1:-1, 1:-1], 0.0, 1.0)
        if m.held:
            self._held = fluid
        return fluid
