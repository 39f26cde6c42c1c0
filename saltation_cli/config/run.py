"""``[run]``: reproducibility and resources."""

from __future__ import annotations

from pydantic import Field, PositiveInt

from saltation_cli.config.base import StrictModel


class Run(StrictModel):
    """Seed, threads and the process grid of a distributed run."""

    seed: int = Field(12345, ge=0, description="seed of every random number drawn [-]")
    threads: int = Field(0, ge=0, description="numba threads [-]; 0 uses every core")
    decomposition: tuple[PositiveInt, PositiveInt] | None = Field(
        None,
        description=(
            "process grid [px, pz] of a distributed run over x and z (y whole on every"
            " rank) [-]; px * pz must equal the rank count; omitted: chosen for the least"
            " halo surface"
        ),
    )
