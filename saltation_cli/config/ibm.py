"""``[ibm]``: the iterative direct-forcing immersed boundary method."""

from __future__ import annotations

from enum import StrEnum

from pydantic import Field

from saltation_cli.config.base import NonNegativeFloat, PositiveFloat, StrictModel


class DeltaKernel(StrEnum):
    """Regularized delta functions."""

    roma3 = "roma3"
    peskin4 = "peskin4"


class IBM(StrictModel):
    """Direct forcing (Uhlmann 2005) iterated as in Ji, Munjiza & Williams (2012).

    The forcing stops after ``forcing_sweeps`` sweeps, or earlier once the largest marker
    slip falls below ``slip_tolerance`` (relative to the reference velocity) when given.
    """

    kernel: DeltaKernel = Field(
        DeltaKernel.roma3,
        description="regularized delta: 'roma3' (Roma et al. 1999) or 'peskin4'",
    )
    forcing_sweeps: int = Field(
        3, ge=1, le=50, description="forcing sweeps per time step (or the cap with a tolerance)"
    )
    slip_tolerance: PositiveFloat | None = Field(
        None, description="stop sweeping once max slip / u_ref is below this [-]"
    )
    retraction: float = Field(
        0.0,
        ge=0.0,
        le=1.0,
        description="inward retraction of the markers from the surface [cells dx]",
    )
    markers_per_sphere: int | None = Field(
        None,
        gt=0,
        description="markers on each sphere [-]; by default pi/3 (12 (R/dx)^2 + 1)",
    )
    skip_buried_markers: bool = Field(
        True, description="skip markers inside a neighbouring fixed sphere or below the wall"
    )
    velocity_scale: NonNegativeFloat | None = Field(
        None,
        description="reference velocity for slip_tolerance [m/s]; u_tau or U_b when omitted",
    )
