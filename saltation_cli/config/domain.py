"""``[domain]``: the box and the boundary condition on each of its six faces."""

from __future__ import annotations

from enum import StrEnum

from pydantic import Field

from saltation_cli.config.base import NonNegativeFloat, PositiveFloat, StrictModel


class FaceBC(StrEnum):
    """Boundary condition on one face of the box."""

    periodic = "periodic"
    no_slip = "no_slip"
    free_slip = "free_slip"


AXES = ("x", "y", "z")
FACES = ("x_low", "x_high", "y_low", "y_high", "z_low", "z_high")


class Boundaries(StrictModel):
    """Per-face boundary conditions. Periodic faces come in opposite pairs.

    The defaults describe an open channel: periodic in x and z, a no-slip bed at y = 0 and
    a free-slip rigid lid at y = Ly.
    """

    x_low: FaceBC = Field(FaceBC.periodic, description="face x = 0")
    x_high: FaceBC = Field(FaceBC.periodic, description="face x = Lx")
    y_low: FaceBC = Field(FaceBC.no_slip, description="face y = 0 (the bed wall)")
    y_high: FaceBC = Field(FaceBC.free_slip, description="face y = Ly (the lid)")
    z_low: FaceBC = Field(FaceBC.periodic, description="face z = 0")
    z_high: FaceBC = Field(FaceBC.periodic, description="face z = Lz")

    def pair(self, axis: str) -> tuple[FaceBC, FaceBC]:
        """The (low, high) conditions along ``axis`` ('x', 'y' or 'z')."""
        return getattr(self, f"{axis}_low"), getattr(self, f"{axis}_high")

    def names(self) -> list[str]:
        """The six conditions in the order of ``FACES`` (x_low, x_high, ..., z_high)."""
        return [str(getattr(self, f)) for f in FACES]

    def periodic(self, axis: str) -> bool:
        """Whether ``axis`` is periodic (both faces)."""
        return all(bc is FaceBC.periodic for bc in self.pair(axis))


class Domain(StrictModel):
    """The computational box ``[0, Lx] x [0, Ly] x [0, Lz]``; y is the wall-normal direction."""

    lengths: tuple[PositiveFloat, PositiveFloat, PositiveFloat] = Field(
        description="box lengths (Lx, Ly, Lz) [m]; x streamwise, y vertical, z spanwise"
    )
    boundaries: Boundaries = Field(
        default_factory=Boundaries, description="boundary condition on each face"
    )
    bed_level: NonNegativeFloat = Field(
        0.0,
        description=(
            "effective bed location y_b [m] used a priori to derive u_tau = sqrt(f (Ly - y_b))"
            " and h = Ly - y_b (halved for a closed channel); the log-law fit of the"
            " statistics measures it a posteriori. 0 for a smooth wall"
        ),
    )
