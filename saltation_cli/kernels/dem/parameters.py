"""The contact parameters of the DEM kernels, in one record.

The kernels take a :class:`ContactParameters` (a typed named tuple, which numba compiles
and caches like any tuple) instead of nine loose scalars; ``particles/dem.py`` builds it
from the :class:`~saltation_cli.particles.material.ContactMaterial`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

#: An empty slot of the contact history.
EMPTY = -1


class ContactParameters(NamedTuple):
    """Everything the pair loop needs to know about the contact physics.

    Attributes
    ----------
    law : the normal law's id (``kernels/contact.py``: LINEAR, HERTZ, POTENTIAL).
    params : float64 array, the law's parameters (layout in ``kernels/contact.py``).
    kt_ratio : tangential stiffness over the normal stiffness at the current overlap [-].
    zeta_t : damping ratio of the tangential spring [-].
    mu : Coulomb friction coefficient [-].
    lub_mu : the fluid's dynamic viscosity for the lubrication correction [Pa s]; 0: none.
    lub_eps_in, lub_eps_out : saturation and outer gap of the lubrication correction,
        over the reduced radius [-] (:mod:`saltation_cli.kernels.lubrication`).
    lub_compliance : elastic compliance of the elastohydrodynamic gap [1/Pa]; 0: rigid.
    """

    law: int
    params: np.ndarray
    kt_ratio: float
    zeta_t: float
    mu: float
    lub_mu: float = 0.0
    lub_eps_in: float = 0.001
    lub_eps_out: float = 0.05
    lub_compliance: float = 0.0

    @classmethod
    def of(cls, law, params, kt_ratio, zeta_t, mu, lub_mu=0.0, lub_eps_in=0.001,
           lub_eps_out=0.05, lub_compliance=0.0) -> ContactParameters:  # fmt: skip
        """The record with every field of the type the kernels compile for (int64 law,
        C-contiguous float64 parameters, floats), so that no call compiles a second
        signature."""
        return cls(
            int(law), np.ascontiguousarray(params, dtype=np.float64), float(kt_ratio),
            float(zeta_t), float(mu), float(lub_mu), float(lub_eps_in), float(lub_eps_out),
            float(lub_compliance),
        )  # fmt: skip
