"""The whole case file: one model per section, the root model here."""

from __future__ import annotations

from pydantic import Field

from saltation_cli.config.base import StrictModel
from saltation_cli.config.domain import Domain
from saltation_cli.config.fluid import Fluid
from saltation_cli.config.forcing import Forcing
from saltation_cli.config.gravity import Gravity
from saltation_cli.config.grid import Grid
from saltation_cli.config.ibm import IBM
from saltation_cli.config.initial import Initial
from saltation_cli.config.les import LES
from saltation_cli.config.numerics import Numerics
from saltation_cli.config.output import Output
from saltation_cli.config.particles import Particles
from saltation_cli.config.phases import Phase
from saltation_cli.config.run import Run


class CaseInfo(StrictModel):
    """``[case]``: what the case is."""

    name: str = Field(
        min_length=1,
        pattern=r"^[A-Za-z0-9_.\-]+$",
        description="short name (letters, digits, '_', '-', '.'); names the run directory",
    )
    description: str = Field("", description="free text")


class Case(StrictModel):
    """A saltate case: everything a run needs, in SI units."""

    case: CaseInfo = Field(description="name and description")
    domain: Domain = Field(description="box and boundary conditions")
    grid: Grid = Field(description="DNS grid and LES coarsening")
    fluid: Fluid = Field(description="carrier fluid")
    forcing: Forcing = Field(default_factory=Forcing, description="flow driving")
    gravity: Gravity = Field(default_factory=Gravity, description="gravity on particles")
    particles: Particles | None = Field(None, description="resolved spheres; none if omitted")
    ibm: IBM = Field(default_factory=IBM, description="immersed boundary method")
    les: LES = Field(default_factory=LES, description="LES closure")
    numerics: Numerics = Field(description="time integration")
    initial: Initial = Field(default_factory=Initial, description="initial flow field")
    phases: list[Phase] = Field(min_length=1, description="what the run does, in order")
    output: Output = Field(default_factory=Output, description="run directory and schedules")
    run: Run = Field(default_factory=Run, description="seed and threads")
