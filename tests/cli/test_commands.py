"""The command skeleton: version, help, the schema command, commands still to come."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from saltation_cli import __version__
from saltation_cli.cli import app
from saltation_cli.config.schema import case_schema

runner = CliRunner()


def test_version():
    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0
    assert result.stdout.strip() == f"saltate {__version__}"


@pytest.mark.parametrize(
    "command", ["run", "restart", "stats", "validate", "schema", "bench", "verify", "bed"]
)
def test_every_command_has_help(command):
    result = runner.invoke(app, [command, "--help"])
    assert result.exit_code == 0
    assert "Usage" in result.output


def test_schema_command_prints_the_schema():
    result = runner.invoke(app, ["schema"])
    assert result.exit_code == 0
    assert json.loads(result.stdout) == case_schema()


@pytest.mark.parametrize(
    ("args", "issue"),
    [
        (["restart", "somewhere"], 6),
        (["stats", "somewhere"], 7),
    ],
)
def test_commands_still_to_come_say_so(args, issue):
    result = runner.invoke(app, args)
    assert result.exit_code == 1
    assert "not available yet" in result.output and f"issue #{issue}" in result.output


def test_run_without_a_case_checks_the_embedded_demo(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = runner.invoke(app, ["run"])
    assert "error" not in result.output.lower()
    assert result.exit_code == 1 and "not available yet" in result.output
    assert not (tmp_path / "runs").exists()


def test_run_refuses_a_bad_case_with_exit_2(make_case):
    result = runner.invoke(app, ["run", str(make_case(("density = 1000.0", "density = 0")))])
    assert result.exit_code == 2
    assert "fluid.density: must be > 0, got 0" in result.output


def test_unknown_option_is_bad_input():
    result = runner.invoke(app, ["validate", "--frobnicate"])
    assert result.exit_code == 2
