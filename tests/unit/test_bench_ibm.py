"""``bench ibm`` takes its single-phase and laden steps in turn (a fake clock, no timing)."""

from __future__ import annotations

import pytest

from saltation_cli.bench import ibm


def test_single_phase_and_laden_steps_alternate_and_give_medians(monkeypatch):
    """Two warm-up pairs, then the steps in turn; each step's time from the clock around
    it, the medians, and the median of the pairs' ratios (not the ratio of the medians)."""
    clock = [0.0]
    calls = []
    single_times = iter([9.0, 9.0, 1.0, 2.0, 4.0])  # two warm-ups, then three timed
    laden_times = iter([9.0, 9.0, 3.0, 8.0, 4.0])

    def single():
        calls.append("s")
        clock[0] += next(single_times)

    def laden():
        calls.append("l")
        clock[0] += next(laden_times)

    monkeypatch.setattr(ibm.time, "perf_counter", lambda: clock[0])
    t_single, t_laden, ratio = ibm.alternated(single, laden, 3)
    assert calls == ["s", "l"] * 5
    assert t_single == pytest.approx(2.0)  # median of 1, 2, 4
    assert t_laden == pytest.approx(4.0)  # median of 3, 8, 4
    assert ratio == pytest.approx(3.0)  # median of 3, 4, 1
