"""``[initial]``: the flow field a run starts from."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from saltation_cli.config.base import NonNegativeFloat, PositiveFloat, StrictModel


class Initial(StrictModel):
    """Initial velocity field.

    - ``auto``: ``channel`` when the flow is driven along x between y walls, else ``rest``;
    - ``rest``: fluid at rest;
    - ``laminar``: the exact laminar profile of the forcing (parabola);
    - ``channel``: a parabola with the expected turbulent bulk velocity plus smooth
      divergence-free random perturbations that trigger transition;
    - ``file``: the velocity of an HDF5 file (dataset ``fluid/velocity``, the stored layout
      (3, nx+2, ny+2, nz+2) of the case's first grid).
    """

    kind: Literal["auto", "rest", "laminar", "channel", "file"] = Field(
        "auto", description="how the velocity starts: auto, rest, laminar, channel or file"
    )
    perturbation: NonNegativeFloat | None = Field(
        None,
        description=(
            "rms of the random perturbations relative to the bulk velocity [-];"
            " by default 0.1 for 'channel' and 0 otherwise"
        ),
    )
    bulk_velocity: PositiveFloat | None = Field(
        None, description="bulk velocity of the 'channel' profile [m/s]; estimated when omitted"
    )
    path: str | None = Field(
        None, description="HDF5 velocity file for kind 'file', relative to the case file"
    )

    @model_validator(mode="after")
    def _path_for_file(self) -> Initial:
        if self.kind == "file" and self.path is None:
            raise ValueError("kind 'file' needs a path")
        if self.kind != "file" and self.path is not None:
            raise ValueError(f"path is only read with kind 'file', not '{self.kind}'")
        return self
