"""``[grid]``: the DNS grid, given by cell counts or by cells per particle diameter."""

from __future__ import annotations

from typing import Annotated

from pydantic import Field, model_validator

from saltation_cli.config.base import StrictModel, exactly_one

CellCount = Annotated[int, Field(ge=2)]


class Grid(StrictModel):
    """Uniform staggered grid of the DNS phases; LES phases use it coarsened by a factor."""

    cells: tuple[CellCount, CellCount, CellCount] | None = Field(
        None, description="cells per direction (Nx, Ny, Nz) [-] of the DNS grid"
    )
    cells_per_diameter: float | None = Field(
        None,
        ge=8,
        description=(
            "particle diameter over cell size D/dx [-]; the cell counts follow from the box"
            " and must come out whole. Below 8 is refused, below 12 warned"
        ),
    )
    les_coarsening: int = Field(
        2, ge=1, description="LES spin-up grid = DNS grid divided by this factor [-]"
    )

    @model_validator(mode="after")
    def _one_spec(self) -> Grid:
        exactly_one(self, ("cells", "cells_per_diameter"))
        return self
