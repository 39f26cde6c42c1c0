"""Reading a case: TOML text → :class:`Case`, with every problem named by its key path.

Nothing is allocated and no file is written here; the checks that need more than one
section live in :mod:`saltation_cli.config.checks`.
"""

from __future__ import annotations

import difflib
import tomllib
from pathlib import Path
from typing import Any, get_args

from pydantic import BaseModel, ValidationError

from saltation_cli.config.case import Case
from saltation_cli.config.problems import CaseError, Problem, key_path


def _all_field_names(model: type[BaseModel], seen: set[type] | None = None) -> set[str]:
    """Every key name the case format knows, for "did you mean" hints."""
    seen = set() if seen is None else seen
    if model in seen:
        return set()
    seen.add(model)
    names: set[str] = set()
    for name, field in model.model_fields.items():
        names.add(name)
        for sub in _models_in(field.annotation):
            names |= _all_field_names(sub, seen)
    return names


def _models_in(annotation: Any) -> list[type[BaseModel]]:
    """The BaseModel classes inside a (possibly nested) type annotation."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    found: list[type[BaseModel]] = []
    for arg in getattr(annotation, "__args__", ()) or ():
        found += _models_in(arg)
    for meta in getattr(annotation, "__metadata__", ()) or ():
        found += _models_in(meta)
    origin = getattr(annotation, "__origin__", None)
    if origin is not None and origin is not annotation:
        found += _models_in(origin) if isinstance(origin, type) else []
    return found


_KNOWN_KEYS = sorted(_all_field_names(Case))


def _union_tags() -> dict[tuple[str | int, ...], set[str]]:
    """Tag values of each discriminated union, keyed by the union's location pattern."""
    from saltation_cli.config.particles import Mobility, Source
    from saltation_cli.config.phases import Phase

    def tags(union: Any, key: str) -> set[str]:
        members = get_args(get_args(union)[0])
        return {get_args(m.model_fields[key].annotation)[0] for m in members}

    return {
        ("phases", 0): tags(Phase, "kind"),
        ("particles", "source"): tags(Source, "kind"),
        ("particles", "mobility"): tags(Mobility, "rule"),
    }


_UNION_TAGS = _union_tags()


def _strip_tags(loc: tuple[str | int, ...]) -> tuple[str | int, ...]:
    """Drop the union tag pydantic inserts: ``phases[0].les_spinup.x`` → ``phases[0].x``."""
    if len(loc) < 3:
        return loc
    pattern = (loc[0], 0 if isinstance(loc[1], int) else loc[1])
    tags = _UNION_TAGS.get(pattern)
    if tags is not None and loc[2] in tags:
        return loc[:2] + loc[3:]
    return loc


def _show(value: Any) -> str:
    """A short rendering of an offending input value."""
    text = repr(value) if isinstance(value, str) else str(value)
    if isinstance(value, dict):
        text = "a table"
    elif isinstance(value, list):
        text = "a list" if len(value) > 6 else text
    return text if len(text) <= 60 else text[:57] + "..."


def _num(value: Any) -> str:
    """A bound as written by a person: 8.0 → 8, 0.5 → 0.5."""
    if isinstance(value, float) and value.is_integer():
        return str(int(value))
    return str(value)


def _reason(err: dict[str, Any]) -> str:
    """Translate one pydantic error into a plain reason."""
    kind = err["type"]
    ctx = err.get("ctx") or {}
    got = err.get("input")
    bounds = {
        "greater_than_equal": (">=", "ge"),
        "greater_than": (">", "gt"),
        "less_than_equal": ("<=", "le"),
        "less_than": ("<", "lt"),
    }
    if kind in bounds:
        op, key = bounds[kind]
        return f"must be {op} {_num(ctx[key])}, got {_show(got)}"
    if kind == "missing":
        return "required, but missing"
    if kind == "extra_forbidden":
        key = err["loc"][-1] if err["loc"] else ""
        close = difflib.get_close_matches(str(key), _KNOWN_KEYS, n=1, cutoff=0.75)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        return f"unknown key{hint}"
    if kind in ("float_type", "float_parsing"):
        return f"expected a number, got {_show(got)}"
    if kind in ("int_type", "int_parsing", "int_from_float"):
        return f"expected a whole number, got {_show(got)}"
    if kind in ("bool_type", "bool_parsing"):
        return f"expected true or false, got {_show(got)}"
    if kind == "string_type":
        return f"expected a string, got {_show(got)}"
    if kind in ("model_type", "model_attributes_type", "dict_type"):
        return f"expected a table, got {_show(got)}"
    if kind in ("list_type", "tuple_type"):
        return f"expected a list, got {_show(got)}"
    if kind == "too_short" and "min_length" in ctx:
        return f"needs at least {ctx['min_length']} entries, got {ctx.get('actual_length')}"
    if kind == "too_long" and "max_length" in ctx:
        return f"takes at most {ctx['max_length']} entries, got {ctx.get('actual_length')}"
    if kind == "finite_number":
        return f"must be a finite number, got {_show(got)}"
    if kind in ("enum", "literal_error"):
        return f"must be one of {ctx.get('expected')}, got {_show(got)}"
    if kind == "union_tag_invalid":
        return (
            f"unknown {ctx['discriminator'].strip(chr(39))} {_show(ctx['tag'])}; expected one of"
            f" {ctx['expected_tags']}"
        )
    if kind == "union_tag_not_found":
        key = ctx["discriminator"].strip(chr(39))
        return f"missing '{key}', which selects what this table is"
    if kind == "string_pattern_mismatch":
        return f"must match {ctx['pattern']}, got {_show(got)}"
    if kind == "value_error":
        return str(ctx.get("error", err["msg"]))
    return err["msg"]


def problems_from_validation(error: ValidationError) -> list[Problem]:
    """Every schema error as a :class:`Problem` with its TOML key path."""
    out = []
    for err in error.errors(include_url=False):
        loc = _strip_tags(tuple(err["loc"]))
        out.append(Problem(key_path(loc), _reason(err)))
    return out


def parse_toml(text: str, source: str = "<case>") -> dict[str, Any]:
    """Parse TOML text; a syntax error becomes a :class:`CaseError` with line and column."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CaseError([Problem("", f"{source}: malformed TOML: {exc}")]) from None


def case_from_dict(data: dict[str, Any]) -> Case:
    """Validate a parsed case against the schema; raise :class:`CaseError` listing all errors."""
    try:
        return Case.model_validate(data)
    except ValidationError as exc:
        raise CaseError(problems_from_validation(exc)) from None


def read_case_file(path: Path) -> Case:
    """Read and schema-validate a case file (cross-section checks are separate)."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise CaseError([Problem("", f"case file not found: {path}")]) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise CaseError([Problem("", f"cannot read case file {path}: {exc}")]) from None
    return case_from_dict(parse_toml(text, str(path)))
