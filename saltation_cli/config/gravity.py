"""``[gravity]``: the gravitational acceleration acting on the particles."""

from __future__ import annotations

from pydantic import Field

from saltation_cli.config.base import StrictModel, Vector3


class Gravity(StrictModel):
    """Gravity on the particles; on the fluid it is absorbed into the hydrostatic pressure.

    Particles feel the submerged weight (rho_s - rho_f) V g. The paper reduces |g| to
    69.8 m/s^2 so that the Shields number is 0.065 at its friction velocity.
    """

    acceleration: Vector3 = Field(
        (0.0, -9.81, 0.0), description="gravitational acceleration (gx, gy, gz) [m/s^2]"
    )
