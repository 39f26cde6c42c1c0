"""Turbulent channel at Re_tau = 180 (LES) against Moser, Kim & Mansour: `-m slow`."""

from __future__ import annotations

import pytest

from saltation_cli.verify.cases import VERIFY_CASES


@pytest.mark.slow
def test_channel180_against_moser_kim_mansour(tmp_path):
    results = VERIFY_CASES["channel180"].run(tmp_path / "run", threads=0)
    for r in results:
        assert r.passed, (r.quantity, r.measured, r.reference, r.error)
