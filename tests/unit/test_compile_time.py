"""The numba compile-time recorder: fresh functions compile, compiled ones do not."""

from __future__ import annotations

import io

from numba import njit
from rich.console import Console

from saltation_cli.compile_time import CompileRecorder, dispatcher_signatures, kernel_name
from saltation_cli.console import ProgressLines


def _fresh():
    """A new function object each call: a new dispatcher, nothing cached (cache=False)."""

    def inner(x):
        return 2.0 * x

    def outer(x):
        return inner_jit(x) + 1.0

    inner_jit = njit(inner)
    return njit(outer), inner_jit


def test_a_fresh_function_compiles_for_a_positive_time_counted_once():
    outer, inner = _fresh()
    states = []
    with CompileRecorder(lambda active, seconds: states.append((active, seconds))) as rec:
        assert outer(1.5) == 4.0
    assert rec.seconds > 0.0
    assert rec.compiled >= 2  # outer, and inner inside it
    names = {kernel_name(outer), kernel_name(inner)}
    assert names <= set(rec.by_kernel)
    assert all(rec.by_kernel[n][0] == 1 for n in names)  # one signature each
    # the nested compilation counts in the per-kernel figures, not twice in the total
    assert abs(sum(v[1] for v in rec.by_kernel.values()) - rec.seconds) < 1e-9
    # the status callback: a start and an end of one outermost compilation
    assert states[0] == (True, 0.0) and states[-1] == (False, rec.seconds)
    assert not rec.compiling


def test_nothing_compiled_records_zero():
    outer, _ = _fresh()
    outer(1.0)  # compiled before the recorder is installed
    with CompileRecorder() as rec:
        mark = rec.mark()
        assert outer(2.0) == 5.0
    assert rec.seconds == 0.0 and rec.compiled == 0 and rec.by_kernel == {}
    assert rec.since(mark) == (0.0, 0)


def test_the_recorder_listens_only_while_installed():
    rec = CompileRecorder()
    with rec:
        pass
    outer, _ = _fresh()
    outer(1.0)
    assert rec.seconds == 0.0 and rec.compiled == 0


def test_signatures_of_the_package_dispatchers():
    from saltation_cli.kernels.delta import roma3

    roma3(0.25)
    sigs = dispatcher_signatures()
    assert len(sigs[kernel_name(roma3)]) >= 1
    assert all(name.startswith("saltation_cli.") for name in sigs)


def test_plain_progress_announces_compilation_once_per_phase():
    buf = io.StringIO()
    lines = ProgressLines(None, console=Console(file=buf, width=200))
    lines.compiling("0:bed", True, 0.0)
    lines.compiling("0:bed", False, 3.0)
    lines.compiling("0:bed", True, 3.0)
    lines.compiling("1:les_spinup", True, 0.0)
    text = buf.getvalue().splitlines()
    assert text == [
        "0:bed compiling numba kernels (first run only)…",
        "1:les_spinup compiling numba kernels (first run only)…",
    ]
