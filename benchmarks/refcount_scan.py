"""Which compiled kernels do reference counting inside a loop.

numba increments and decrements an array's reference count (atomic, on a count all the
threads share) where LLVM cannot pair the two: typically a helper inlined with the
arrays and a call in a branch of the same loop. In a per-marker or per-pair loop that
cost the IBM interpolation a quarter of its time and the DEM's contact loads a sixth
(benchmarks/README.md). This runs a test that compiles most kernels (in a fresh numba
cache, so that their LLVM IR can be read), then lists every module-level kernel of
``saltation_cli`` whose IR has an ``NRT_incref``/``NRT_decref`` call in a block on a
cycle of its control-flow graph (the check of ``tests/unit/test_kernel_refcounts.py``):

    python benchmarks/refcount_scan.py [PYTEST_TEST_ID]

The parallel loops' bodies (numba's gufuncs) are not module-level and not listed; their
per-thread functions (``*_run``) are.
"""

from __future__ import annotations

import os
import sys
import tempfile
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_TEST = "tests/cli/test_run_particles.py::test_run_settling_sphere_writes_its_history"


def main(test_id: str) -> int:
    os.environ["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(prefix="saltate_refscan_")
    sys.path.insert(0, str(ROOT))
    import pytest
    from numba.core.dispatcher import Dispatcher

    from tests.unit.test_kernel_refcounts import function_ir, refcounts_in_loops

    os.chdir(ROOT)
    if pytest.main(["-q", "-p", "no:cacheprovider", test_id]) != 0:
        print("the test failed: no scan")
        return 1
    found = 0
    for name, module in sorted(sys.modules.items()):
        if not name.startswith("saltation_cli"):
            continue
        for value in list(vars(module).values()):
            if not (isinstance(value, Dispatcher) and value.py_func.__module__ == name):
                continue
            for sig in value.signatures:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    llvm = value.inspect_llvm(sig)
                try:
                    body = function_ir(llvm, value.py_func.__name__)
                except (LookupError, StopIteration):
                    continue
                blocks = refcounts_in_loops(body)
                if blocks:
                    found += 1
                    print(f"{name}.{value.py_func.__qualname__}: {len(blocks)} loop blocks")
    print(f"{found} kernel signature(s) with reference counting in a loop")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else DEFAULT_TEST))
