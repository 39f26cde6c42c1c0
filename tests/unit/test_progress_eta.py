"""The ETA of the progress lines: from this process's own rate, also after a restart."""

import io

from rich.console import Console

from saltation_cli.console import ProgressLines


def _lines_with_clock():
    lines = ProgressLines(None, interval=0.0, console=Console(file=io.StringIO(), width=300))
    clock = {"now": 0.0}
    lines._clock = lambda: clock["now"]
    return lines, clock


def _eta(text: str) -> float:
    return float(text.split("ETA")[1].split()[0])


def test_eta_of_a_phase_restarted_half_way_uses_the_rate_since_the_restart():
    # phase over t in [0, 10]; this process resumes it at t = 5 and reaches t = 6 in 10 s
    # of wall time: 4 more units of t take 40 s (the phase's start time would give 6.7 s)
    lines, clock = _lines_with_clock()
    lines("stats", 501, 5.0, 0.01, 0.4, 0.0, 10.0)
    clock["now"] = 10.0
    assert _eta(lines.line("stats", 601, 6.0, 0.01, 0.4, 0.0, 10.0)) == 40.0


def test_eta_of_a_fresh_phase():
    lines, clock = _lines_with_clock()
    lines("stats", 1, 0.0, 0.01, 0.4, 0.0, 10.0)
    clock["now"] = 30.0
    assert _eta(lines.line("stats", 301, 3.0, 0.01, 0.4, 0.0, 10.0)) == 70.0
