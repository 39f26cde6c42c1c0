"""Time spent compiling numba kernels, measured through numba's event API.

A first run on a fresh install compiles every kernel it calls (numba ``cache=True`` then
writes them to the cache, so later runs load them instead); :class:`CompileRecorder`
listens to numba's ``"numba:compile"`` events while it is installed (``with recorder:``)
and adds up the wall time of the outermost compilations. A kernel that calls another
``njit`` function compiles it inside its own compilation: those nested events count
towards the per-kernel figures but not twice towards the total. Loading a kernel from the
cache raises no compile event and counts as nothing.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from numba.core import event

COMPILE_EVENT = "numba:compile"

# called with (compiling: True at an outermost compilation's start, False at its end;
# seconds compiled so far by this recorder)
StatusFn = Callable[[bool, float], None]


def kernel_name(dispatcher) -> str:
    """``module.qualname`` of the Python function behind a numba dispatcher."""
    func = dispatcher.py_func
    return f"{func.__module__}.{func.__qualname__}"


class CompileRecorder(event.Listener):
    """Wall time of numba compilations while installed (``with recorder: ...``).

    Attributes
    ----------
    seconds : total wall time of the outermost compilations [s].
    compiled : the number of signatures compiled (nested ones included).
    by_kernel : ``{kernel name: [signatures compiled, seconds]}``, the seconds of each
        compilation less those of the compilations nested in it.
    status : optional callback, see ``StatusFn``.
    """

    def __init__(self, status: StatusFn | None = None) -> None:
        self.seconds = 0.0
        self.compiled = 0
        self.by_kernel: dict[str, list] = {}
        self.status = status
        self._clock = time.perf_counter
        self._open: list[list[float]] = []  # [start, seconds of nested compilations]

    @property
    def compiling(self) -> bool:
        """True while a compilation is in progress."""
        return bool(self._open)

    def on_start(self, ev) -> None:
        self._open.append([self._clock(), 0.0])
        if len(self._open) == 1 and self.status is not None:
            self.status(True, self.seconds)

    def on_end(self, ev) -> None:
        start, nested = self._open.pop()
        took = self._clock() - start
        if self._open:
            self._open[-1][1] += took
        else:
            self.seconds += took
        self.compiled += 1
        entry = self.by_kernel.setdefault(kernel_name(ev.data["dispatcher"]), [0, 0.0])
        entry[0] += 1
        entry[1] += took - nested
        if not self._open and self.status is not None:
            self.status(False, self.seconds)

    def __enter__(self) -> CompileRecorder:
        event.register(COMPILE_EVENT, self)
        return self

    def __exit__(self, *exc) -> None:
        event.unregister(COMPILE_EVENT, self)

    def mark(self) -> tuple[float, int]:
        """The totals now, for :meth:`since`."""
        return self.seconds, self.compiled

    def since(self, mark: tuple[float, int]) -> tuple[float, int]:
        """Seconds compiled and signatures compiled since ``mark``."""
        return self.seconds - mark[0], self.compiled - mark[1]


def dispatcher_signatures(prefix: str = "saltation_cli") -> dict[str, set]:
    """``{kernel name: its compiled signatures}`` of every numba dispatcher defined in the
    imported modules under ``prefix`` (those compiled and those loaded from the cache)."""
    import sys

    from numba.core.dispatcher import Dispatcher

    out: dict[str, set] = {}
    for name, module in list(sys.modules.items()):
        if name != prefix and not name.startswith(prefix + "."):
            continue
        for value in list(vars(module).values()):
            if isinstance(value, Dispatcher) and value.py_func.__module__ == name:
                out[kernel_name(value)] = set(value.signatures)
    return out
