"""Shared pieces of the case models: the strict base class, schedules and durations.

Every model forbids unknown keys, so a misspelt key is an error rather than a silent
default. Every field carries a description with its unit; the JSON schema in
``schemas/case.schema.json`` and ``docs/case-format.md`` are generated from them.
"""

from __future__ import annotations

import types
import typing
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, model_validator

PositiveFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegativeFloat = Annotated[float, Field(ge=0, allow_inf_nan=False)]
FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]
Vector3 = Annotated[
    tuple[FiniteFloat, FiniteFloat, FiniteFloat],
    Field(description="three components (x, y, z)"),
]


def _admits_bool(annotation: Any) -> bool:
    """Whether a field annotation takes a boolean (bool, Any, or a union or Literal with
    one)."""
    if annotation is bool or annotation is Any:
        return True
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin is Annotated:
        return _admits_bool(args[0])
    if origin is typing.Literal:
        return any(isinstance(a, bool) for a in args)
    if origin is typing.Union or origin is types.UnionType:
        return any(_admits_bool(a) for a in args)
    return False


class BooleanInput:
    """A TOML ``true``/``false`` given where a number (or text) is expected: it fails the
    field's own validation, and error messages show it as written."""

    def __init__(self, value: bool) -> None:
        self.value = value

    def __repr__(self) -> str:
        return "true" if self.value else "false"

    __str__ = __repr__


class StrictModel(BaseModel):
    """Base of every case model: unknown keys are errors, values are validated on assignment,
    and ``true``/``false`` is no number (pydantic takes it as 1/0 for an int or float field:
    ``run.seed = true`` passed as seed 1)."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True, frozen=False)

    @model_validator(mode="before")
    @classmethod
    def _no_boolean_numbers(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        fields = cls.model_fields
        bad = {
            key: BooleanInput(value)
            for key, value in data.items()
            if isinstance(value, bool)
            and key in fields
            and not _admits_bool(fields[key].annotation)
        }
        return {**data, **bad} if bad else data


def exactly_one(model: BaseModel, names: tuple[str, ...], *, allow_none: bool = False) -> None:
    """Raise ``ValueError`` unless exactly one (or, with ``allow_none``, at most one) is set."""
    given = [n for n in names if getattr(model, n) is not None]
    if len(given) > 1:
        raise ValueError(f"give only one of {', '.join(names)}; got {', '.join(given)}")
    if not given and not allow_none:
        raise ValueError(f"give one of {', '.join(names)}")


class Schedule(StrictModel):
    """When something happens: every N steps, every simulated interval, or every wall interval.

    One type serves checkpoints, field output, particle snapshots, statistics samples and
    callbacks. Exactly one of the keys is given.
    """

    every_steps: int | None = Field(None, gt=0, description="every N time steps [-]")
    every_seconds: PositiveFloat | None = Field(
        None, description="every interval of simulated time [s]"
    )
    every_T: PositiveFloat | None = Field(
        None, description="every interval of simulated time in units of T = d/u_tau [-]"
    )
    every_wall_seconds: PositiveFloat | None = Field(
        None, description="every interval of wall-clock time [s]"
    )

    @model_validator(mode="after")
    def _one_key(self) -> Schedule:
        exactly_one(self, ("every_steps", "every_seconds", "every_T", "every_wall_seconds"))
        return self

    @property
    def uses_T(self) -> bool:
        """Whether the interval is expressed in T and so needs a friction velocity."""
        return self.every_T is not None
