"""The committed JSON schema and field reference match the models."""

from __future__ import annotations

from saltation_cli.config.schema import markdown_reference, schema_text

from ..conftest import ROOT

REGENERATE = (
    "regenerate with: saltate schema > schemas/case.schema.json &&"
    " saltate schema --markdown > docs/case-format.md"
)


def test_schema_file_is_in_sync():
    committed = (ROOT / "schemas" / "case.schema.json").read_text(encoding="utf-8")
    assert committed == schema_text(), REGENERATE


def test_field_reference_is_in_sync():
    committed = (ROOT / "docs" / "case-format.md").read_text(encoding="utf-8")
    assert committed == markdown_reference(), REGENERATE


def test_every_field_has_a_description():
    import json

    schema = json.loads(schema_text())
    missing = [
        f"{name}.{key}"
        for name, model in [("Case", schema), *schema["$defs"].items()]
        for key, prop in model.get("properties", {}).items()
        if not prop.get("description")
    ]
    assert missing == []
