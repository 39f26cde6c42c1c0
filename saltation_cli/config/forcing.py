"""``[forcing]``: what drives the flow."""

from __future__ import annotations

from pydantic import Field, model_validator

from saltation_cli.config.base import PositiveFloat, StrictModel, Vector3, exactly_one


class Forcing(StrictModel):
    """Constant body force on the fluid, or a constant streamwise flow rate; or nothing.

    With neither key the fluid is not driven (a settling box, a bouncing sphere).
    """

    body_force: Vector3 | None = Field(
        None, description="body force per unit mass on the fluid (fx, fy, fz) [m/s^2]"
    )
    bulk_velocity: PositiveFloat | None = Field(
        None,
        description=(
            "target streamwise bulk velocity U_b [m/s], held by a uniform pressure gradient"
            " adjusted every step (constant flow rate)"
        ),
    )

    @model_validator(mode="after")
    def _at_most_one(self) -> Forcing:
        exactly_one(self, ("body_force", "bulk_velocity"), allow_none=True)
        return self

    @property
    def driven(self) -> bool:
        """Whether anything drives the flow."""
        return self.body_force is not None or self.bulk_velocity is not None
