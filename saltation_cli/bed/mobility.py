"""Which spheres are fixed: the ``[particles.mobility]`` rules applied to a sphere set."""

from __future__ import annotations

import numpy as np

from saltation_cli.bed.sphere_file import SphereSet
from saltation_cli.config.particles import AllFixed, AllMobile, ByFlag, FixedBelow


def mobility_mask(rule, spheres: SphereSet) -> np.ndarray:
    """The fixed mask (N,) bool of ``spheres`` under a ``[particles.mobility]`` rule.

    ``fixed_below``: centre height y < ``height``; ``all_fixed``; ``all_mobile``;
    ``flag``: the spheres' own flags (a :class:`ValueError` if they have none).
    """
    n = len(spheres)
    if isinstance(rule, AllFixed):
        return np.ones(n, dtype=bool)
    if isinstance(rule, AllMobile):
        return np.zeros(n, dtype=bool)
    if isinstance(rule, FixedBelow):
        return np.asarray(spheres.position[:, 1] < rule.height)
    if isinstance(rule, ByFlag):
        if spheres.fixed is None:
            raise ValueError(
                "'flag' needs a fixed flag on every sphere (a fifth column in a text file,"
                " spheres/fixed in HDF5, or 'fixed' on every inline sphere)"
            )
        return np.asarray(spheres.fixed, dtype=bool).copy()
    raise TypeError(f"unknown mobility rule {rule!r}")
