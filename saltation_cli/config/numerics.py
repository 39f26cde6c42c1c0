"""``[numerics]``: time integration."""

from __future__ import annotations

from enum import StrEnum

from pydantic import Field, model_validator

from saltation_cli.config.base import PositiveFloat, StrictModel, exactly_one


class TimeScheme(StrEnum):
    """Time schemes: Adams-Bashforth 2 with the paper's Eq. (1), or low-storage RK3 (Wray)."""

    ab2 = "ab2"
    rk3 = "rk3"


class Numerics(StrictModel):
    """Time step: fixed ``dt`` or adaptive to a target ``cfl``; exactly one is given."""

    scheme: TimeScheme = Field(TimeScheme.ab2, description="time scheme: 'ab2' or 'rk3'")
    dt: PositiveFloat | None = Field(None, description="fixed time step [s]")
    cfl: float | None = Field(
        None, gt=0.0, le=1.5, description="target CFL number of an adaptive time step [-]"
    )
    max_cfl: float = Field(
        1.0, gt=0.0, le=2.0, description="a run stops as blown up above this CFL [-]"
    )
    viscous_limit: float = Field(
        0.5,
        gt=0.0,
        le=1.25,
        description=(
            "fraction of the explicit (Euler) diffusion limit 1/(2 nu sum 1/h^2) allowed [-];"
            " AB2 is stable up to 0.5, RK3 up to 1.25"
        ),
    )
    dem_steps_per_contact: int = Field(
        40,
        ge=20,
        description=(
            "DEM sub-steps resolving one contact duration [-], at least 20; 40 keeps elastic"
            " impacts energy-conserving to 1e-4"
        ),
    )

    @model_validator(mode="after")
    def _dt_or_cfl(self) -> Numerics:
        exactly_one(self, ("dt", "cfl"))
        return self
