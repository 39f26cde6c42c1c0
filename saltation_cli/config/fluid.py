"""``[fluid]``: the carrier fluid."""

from __future__ import annotations

from pydantic import Field

from saltation_cli.config.base import PositiveFloat, StrictModel


class Fluid(StrictModel):
    """Newtonian incompressible fluid."""

    density: PositiveFloat = Field(description="fluid density rho_f [kg/m^3]")
    kinematic_viscosity: PositiveFloat = Field(description="kinematic viscosity nu [m^2/s]")
