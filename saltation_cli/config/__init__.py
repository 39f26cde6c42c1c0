"""Case files: pydantic models of every section, TOML loading, cross-section checks."""

from saltation_cli.config.case import Case
from saltation_cli.config.problems import CaseError, Problem, Severity

__all__ = ["Case", "CaseError", "Problem", "Severity"]
