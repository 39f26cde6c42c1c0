"""The IBM forcing's per-marker loops and the DEM's per-partner loop do no reference counting.

numba increments and decrements an array's reference count (an atomic operation on a
count the threads share) where a helper it inlines takes the array and LLVM cannot pair
the two; in the per-marker loops of the forcing this cost a quarter of the interpolation's
time and in the DEM's pair loop a sixth of the contact loads' (benchmarks/README.md).
The check reads the LLVM IR of each kernel, compiled afresh for the types the solver
passes, and finds the basic blocks that lie on a cycle of its control-flow graph (the
loops): no ``NRT_incref``/``NRT_decref`` call may be in one.
"""

from __future__ import annotations

import re

import numba
import pytest
from numba import types

from saltation_cli.config.particles import Material
from saltation_cli.kernels.dem import loads
from saltation_cli.kernels.dem.parameters import ContactParameters
from saltation_cli.kernels.ibm import transfer
from saltation_cli.particles import contact_laws as cl

F8 = types.float64
I8 = types.int64


def _array(dtype, ndim):
    return types.Array(dtype, ndim, "C")


# the types ImmersedSpheres passes (stencils: idx uint32, cnt uint8; the flat velocity 4-D)
SLIP_RUN = (
    _array(F8, 4), _array(types.uint32, 3), _array(F8, 3), _array(types.uint8, 2),
    _array(F8, 2), F8, _array(F8, 2), _array(I8, 1), I8, I8,
)  # fmt: skip
SPREAD_RUN = (
    _array(F8, 2), _array(F8, 1), F8, _array(types.uint32, 3), _array(F8, 3),
    _array(types.uint8, 2), F8, _array(F8, 4), _array(F8, 4), types.boolean, _array(F8, 2),
    _array(I8, 1), I8, I8,
)  # fmt: skip


def _sphere_loads_signature() -> tuple:
    """The types contact_loads passes _sphere_loads (the contact parameters' named tuple
    typed from a real one)."""
    law = cl.CONTACT_LAWS["hertz"]
    p = law.parameters(Material(density=2650.0, diameter=1e-3))
    cp = ContactParameters.of(law.law_id, p, 0.1, 0.2, 0.4, 0.0, 0.001, 0.05, 0.0)
    f2, f1, i2, i1 = _array(F8, 2), _array(F8, 1), _array(I8, 2), _array(I8, 1)
    return (
        I8, f2, f2, f2, f1, f1, _array(types.boolean, 1), i2, i1, i1, f2, f1, i2,
        numba.typeof(cp), F8, F8, i2, _array(F8, 3), i2, _array(F8, 3), f2, f2,
    )  # fmt: skip


LABEL = re.compile(r"^([A-Za-z0-9_.$\-]+):")
TARGET = re.compile(r"label %([A-Za-z0-9_.$\-]+)")
REFCOUNT = re.compile(r"@NRT_(incref|decref)\b")


def function_ir(llvm: str, name: str) -> str:
    """The body of the ``define`` whose symbol contains ``name``'s mangled form."""
    mangled = f"{len(name)}{name}"
    lines = llvm.splitlines()
    for start, line in enumerate(lines):
        if line.startswith("define") and mangled in line and "cpython" not in line:
            end = next(i for i in range(start, len(lines)) if lines[i] == "}")
            return "\n".join(lines[start + 1 : end])
    raise LookupError(f"no definition of {name} in the module")


def refcounts_in_loops(body: str) -> list[str]:
    """The blocks on a cycle of the control-flow graph that call NRT_incref/decref."""
    blocks: dict[str, list[str]] = {}
    current = "entry"
    blocks[current] = []
    for line in body.splitlines():
        m = LABEL.match(line)
        if m:
            current = m.group(1)
            blocks[current] = []
        else:
            blocks[current].append(line)
    # a block's successors: the labels its terminator (br, switch) names
    succ = {b: {t for line in lines for t in TARGET.findall(line)} for b, lines in blocks.items()}

    def reaches(src: str, dst: str) -> bool:
        seen, todo = set(), [src]
        while todo:
            b = todo.pop()
            for t in succ.get(b, ()):
                if t == dst:
                    return True
                if t not in seen:
                    seen.add(t)
                    todo.append(t)
        return False

    return [
        b
        for b, lines in blocks.items()
        if any(REFCOUNT.search(line) for line in lines) and reaches(b, b)
    ]


def _fresh_ir(kernel, signature) -> str:
    options = {k: v for k, v in kernel.targetoptions.items() if k not in ("cache", "nopython")}
    fresh = numba.njit(**options)(kernel.py_func)
    fresh.compile(signature)
    return fresh.inspect_llvm(fresh.signatures[0])


@pytest.mark.parametrize(
    ("kernel", "signature"),
    [
        (transfer._slip_run, SLIP_RUN),
        (transfer._spread_stencil_run, SPREAD_RUN),
        (loads._sphere_loads, _sphere_loads_signature()),
    ],
    ids=["interpolation", "spreading", "contact loads"],
)
def test_hot_loops_do_no_reference_counting(kernel, signature):
    body = function_ir(_fresh_ir(kernel, signature), kernel.py_func.__name__)
    assert REFCOUNT.search(body), "the function takes its arguments' references"
    assert refcounts_in_loops(body) == []


def test_the_check_sees_a_refcount_in_a_loop():
    body = """
  call void @NRT_incref(ptr %a)
  br label %loop
loop:
  call void @NRT_incref(ptr %b)
  %c = icmp eq i64 %i, 0
  br i1 %c, label %exit, label %loop
exit:
  call void @NRT_decref(ptr %a)
  ret i32 0
"""
    assert refcounts_in_loops(body) == ["loop"]
