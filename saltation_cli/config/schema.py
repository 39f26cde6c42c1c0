"""The JSON schema of the case format and the field reference generated from it."""

from __future__ import annotations

import json
from typing import Any

from saltation_cli.config.case import Case

SCHEMA_ID = "https://saltate.invalid/schemas/case.schema.json"


def case_schema() -> dict[str, Any]:
    """The JSON schema (draft 2020-12) of a case file, generated from the models."""
    schema = Case.model_json_schema(mode="validation")
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", **schema}


def schema_text() -> str:
    """The schema as committed in ``schemas/case.schema.json`` (stable formatting)."""
    return json.dumps(case_schema(), indent=2, ensure_ascii=False) + "\n"


def _type_of(prop: dict[str, Any]) -> str:
    if "$ref" in prop:
        return prop["$ref"].rsplit("/", 1)[-1]
    if "anyOf" in prop:
        kinds = [_type_of(p) for p in prop["anyOf"] if p.get("type") != "null"]
        return " or ".join(kinds) or "null"
    if "oneOf" in prop:
        return " | ".join(_type_of(p) for p in prop["oneOf"])
    if "enum" in prop:
        return " | ".join(f"`{v}`" for v in prop["enum"])
    if "const" in prop:
        return f"`{prop['const']}`"
    kind = prop.get("type", "any")
    if kind == "array":
        items = prop.get("prefixItems")
        if items:
            return f"[{', '.join(_type_of(i) for i in items)}]"
        return f"list of {_type_of(prop.get('items', {}))}"
    return str(kind)


def _limits(prop: dict[str, Any]) -> str:
    marks = {"exclusiveMinimum": ">", "minimum": ">=", "exclusiveMaximum": "<", "maximum": "<="}
    found = [f"{op} {prop[k]}" for k, op in marks.items() if k in prop]
    for sub in prop.get("anyOf", []):
        found += [f"{op} {sub[k]}" for k, op in marks.items() if k in sub]
    return ", ".join(found)


def markdown_reference() -> str:
    """A reference of every table and key of the case format, as Markdown."""
    schema = case_schema()
    defs = schema.get("$defs", {})
    lines = [
        "# Case file reference",
        "",
        "Generated from the models by `saltate schema --markdown`; do not edit by hand.",
        "All values are SI. A key marked *required* has no default.",
        "",
    ]
    lines += ["Top-level tables and the model that describes each:", ""]
    for key, prop in schema["properties"].items():
        lines.append(f"- `[{key}]`: {_type_of(prop)} — {prop.get('description', '')}")
    lines.append("")
    tables = [("Case (the file itself)", schema), *sorted(defs.items())]
    for name, model in tables:
        if "properties" not in model:
            continue
        lines += [f"## {name}", ""]
        if model.get("description"):
            lines += [" ".join(model["description"].split()), ""]
        lines += ["| key | type | default | limits | meaning |", "|---|---|---|---|---|"]
        required = set(model.get("required", []))
        for key, prop in model["properties"].items():
            if key in required:
                default = "*required*"
            elif "default" in prop:
                default = f"`{json.dumps(prop['default'], ensure_ascii=False)}`"
            else:
                default = "its own defaults"
            meaning = " ".join(prop.get("description", "").split()).replace("|", "\\|")
            kind = _type_of(prop).replace("|", "\\|")
            lines.append(f"| `{key}` | {kind} | {default} | {_limits(prop)} | {meaning} |")
        lines.append("")
    return "\n".join(lines)
