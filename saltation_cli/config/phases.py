"""``[[phases]]``: the ordered list of what a run does, each entry selected by ``kind``."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from saltation_cli.config.base import PositiveFloat, StrictModel, exactly_one


class _Timed(StrictModel):
    """A phase that advances the flow for a duration, in seconds or in T = d/u_tau."""

    name: str | None = Field(None, description="label shown in logs and the manifest")
    duration: PositiveFloat | None = Field(None, description="simulated duration [s]")
    duration_T: PositiveFloat | None = Field(
        None, description="simulated duration in units of T = d/u_tau [-]"
    )

    @model_validator(mode="after")
    def _one_duration(self) -> _Timed:
        exactly_one(self, ("duration", "duration_T"))
        return self

    def seconds(self, big_t: float | None) -> float:
        """The duration in seconds, given T (needed only for ``duration_T``)."""
        if self.duration is not None:
            return self.duration
        if big_t is None:
            raise ValueError("duration_T needs a friction velocity")
        return self.duration_T * big_t


class BedPhase(StrictModel):
    """Build (generate) or import the bed from ``[particles.source]``."""

    kind: Literal["bed"] = Field(description="selects this phase")
    name: str | None = Field(None, description="label shown in logs and the manifest")


class LesSpinupPhase(_Timed):
    """LES on the grid coarsened by ``grid.les_coarsening``, bed fixed, to develop turbulence."""

    kind: Literal["les_spinup"] = Field(description="selects this phase")


class InterpolatePhase(StrictModel):
    """Interpolate the LES field onto the DNS grid, keeping it divergence-free."""

    kind: Literal["interpolate"] = Field(description="selects this phase")
    name: str | None = Field(None, description="label shown in logs and the manifest")


class DnsDevelopPhase(_Timed):
    """DNS on the full grid, bed fixed, to let the resolved small scales develop."""

    kind: Literal["dns_develop"] = Field(description="selects this phase")


class StatisticsPhase(_Timed):
    """DNS while sampling statistics (single phase before ``release``, two phase after)."""

    kind: Literal["statistics"] = Field(description="selects this phase")


class ReleasePhase(_Timed):
    """Free the mobile spheres and let the particle-laden flow develop."""

    kind: Literal["release"] = Field(description="selects this phase")


class SimulatePhase(_Timed):
    """Generic time advance for validation cases: the grid of ``[grid]``, mobile spheres free."""

    kind: Literal["simulate"] = Field(description="selects this phase")
    les: bool = Field(False, description="apply the [les] closure [-]")
    statistics: bool = Field(False, description="sample statistics during the phase [-]")


Phase = Annotated[
    BedPhase
    | LesSpinupPhase
    | InterpolatePhase
    | DnsDevelopPhase
    | StatisticsPhase
    | ReleasePhase
    | SimulatePhase,
    Field(discriminator="kind"),
]

TIMED_KINDS = ("les_spinup", "dns_develop", "statistics", "release", "simulate")
