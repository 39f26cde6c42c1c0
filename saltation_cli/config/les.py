"""``[les]``: the subgrid closure of the LES spin-up phase."""

from __future__ import annotations

from enum import StrEnum

from pydantic import Field

from saltation_cli.config.base import PositiveFloat, StrictModel


class Closure(StrEnum):
    """Subgrid-scale closures; the DNS phases never use one."""

    wale = "wale"
    smagorinsky = "smagorinsky"
    none = "none"


class LES(StrictModel):
    """Eddy-viscosity closure for LES phases; zero eddy viscosity inside solids."""

    closure: Closure = Field(
        Closure.wale,
        description="'wale' (Nicoud & Ducros 1999), 'smagorinsky' (Van Driest damped), 'none'",
    )
    constant: PositiveFloat | None = Field(
        None, description="model constant [-]; by default C_w = 0.5 (WALE), C_s = 0.17"
    )
    van_driest_a_plus: PositiveFloat = Field(
        25.0, description="Van Driest damping constant A+ of the Smagorinsky model [-]"
    )
