"""The seeded global fields that ``shards_check.py`` writes and ``test_shards.py`` reads
back (no MPI here: the test imports it)."""

from __future__ import annotations

import numpy as np

CELLS = (10, 6, 7)


def global_fields(step: int) -> dict[str, np.ndarray]:
    """The fields written at ``step``: a velocity (3 components) and a pressure."""
    rng = np.random.default_rng(step)
    return {"vel": rng.standard_normal((3, *CELLS)), "p": rng.standard_normal(CELLS)}
