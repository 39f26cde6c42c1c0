"""The contact material as the DEM takes it: plain numbers, no config objects.

:meth:`ContactMaterial.from_config` reads ``[particles.material]`` (or any object with
its attribute names, e.g. a test's namespace); the defaults are the config's, which are
the paper's FDEM parameters (Ji et al. 2014, Sec. III A).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from saltation_cli.kernels.lubrication import RANGE, ROUGHNESS


@dataclass(frozen=True)
class ContactMaterial:
    """The contact parameters of the sphere material (SI units; the spheres' density and
    diameter are theirs, in the :class:`~saltation_cli.state.ParticleState`).

    ``contact_law`` names an entry of
    :data:`saltation_cli.particles.contact_laws.CONTACT_LAWS`; the lubrication entries are
    those of the normal lubrication correction (:mod:`saltation_cli.kernels.lubrication`).
    """

    youngs_modulus: float = 1.0e7
    poisson_ratio: float = 0.3
    friction: float = 0.4
    restitution: float = 0.97
    contact_law: str = "potential"
    penalty_factor: float = 10.0
    tangential_stiffness_ratio: float = 0.1
    linear_stiffness: float | None = None
    lubrication: bool = False
    lubrication_range: float = RANGE
    lubrication_roughness: float = ROUGHNESS
    lubrication_elastic_modulus: float | None = None

    @classmethod
    def from_config(cls, material) -> ContactMaterial:
        """The record of ``material`` (``[particles.material]`` or an object with its
        attributes; missing ones take the defaults above)."""
        if isinstance(material, cls):
            return material
        values = {}
        for f in fields(cls):
            if hasattr(material, f.name):
                value = getattr(material, f.name)
                values[f.name] = str(value) if f.name == "contact_law" else value
        return cls(**values)
