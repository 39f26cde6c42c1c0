"""``[run]``: reproducibility and resources."""

from __future__ import annotations

from pydantic import Field

from saltation_cli.config.base import StrictModel


class Run(StrictModel):
    """Seed and threads."""

    seed: int = Field(12345, ge=0, description="seed of every random number drawn [-]")
    threads: int = Field(0, ge=0, description="numba threads [-]; 0 uses every core")
