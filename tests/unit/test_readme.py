"""The README's Quick start stays true: two commands, the second is what CI runs."""

from __future__ import annotations

import re

from ..conftest import ROOT


def quick_start_commands() -> list[str]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("## Quick start", 1)[1]
    block = re.search(r"```bash\n(.*?)```", section, re.S).group(1)
    return [line.strip() for line in block.splitlines() if line.strip()]


def test_quick_start_has_two_commands():
    install_run, test = quick_start_commands()
    assert install_run.endswith("saltate run")
    assert "pip install" in install_run and "pytest" in test


def test_ci_runs_the_readme_test_command():
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert quick_start_commands()[1] in ci.splitlines()


def test_embedded_demo_case_is_shipped():
    from saltation_cli.embedded import default_case

    assert default_case().is_file()
    assert default_case().read_text() == (ROOT / "cases" / "demo.toml").read_text()
