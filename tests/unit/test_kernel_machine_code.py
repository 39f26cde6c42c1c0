"""The structured hot kernels compile to machine code without vector gathers or scatters.

A loop that LLVM cannot prove to read consecutive addresses is vectorised with gathers
(``vgatherqpd``) or left scalar; on hosts with slow gathers the first ran the fluid
right-hand side 15x slower than plain loads. This holds the kernels to the structured form
(constant offsets, loops from the literal first index) whatever the host's speed: the
machine code is inspected, not timed, for the signatures a small run of the solver gave
each kernel: the code that run compiled is read directly, and a kernel numba loaded from
its cache (whose code cannot be inspected) is compiled afresh for it.

Not held here: the IBM interpolation/spreading and the DEM pair loop (indirect by nature),
and the LES-to-DNS trilinear refinement, which runs once per run and reads its 1-D stencil
tables per point.
"""

from __future__ import annotations

import re
import warnings

import llvmlite.binding
import numba
import numpy as np
import pytest

from saltation_cli.domain import Domain
from saltation_cli.fluid.les import get_closure
from saltation_cli.fluid.navier_stokes import FluidSolver
from saltation_cli.grid import FREE_SLIP, NO_SLIP, PERIODIC, StaggeredGrid
from saltation_cli.kernels import operators as op
from saltation_cli.kernels import sgs, tridiagonal
from saltation_cli.state import FlowState

GATHER = re.compile(r"\bv(p?gather|p?scatter)\w*")


#: The ghost widths checked: the one-process grid's and the immersed boundaries'.
WIDTHS = (1, 2)


def _run_the_solver() -> None:
    """One AB2, one RK3 and one LES step of a small open channel on each ghost width:
    every kernel compiled."""
    faces = (PERIODIC, PERIODIC, NO_SLIP, FREE_SLIP, PERIODIC, PERIODIC)
    grid = StaggeredGrid((8, 6, 8), (1.0, 0.5, 1.0), faces)
    for g in WIDTHS:
        for scheme, closure in (
            ("ab2", None),
            ("rk3", None),
            ("ab2", "wale"),
            ("ab2", "smagorinsky"),
        ):
            solver = FluidSolver(
                Domain(grid, ghosts=g),
                1e-3,
                body_force=(1.0, 0.0, 0.0),
                scheme=scheme,
                closure=get_closure(closure) if closure else None,
                u_tau=0.05,
            )
            state = FlowState.zeros(solver.domain)
            state.vel[:] = np.random.default_rng(0).standard_normal(state.vel.shape) * 0.01
            solver.project(state.vel, 1.0)
            solver.step(state, 1e-3)
            solver.stable_dt(state.vel, 0.5, 0.5)


def _structured() -> dict:
    """Every structured kernel by name and ghost width, from the factories' registries."""
    out = {}
    for g in WIDTHS:
        for name, factory in op.STRUCTURED_FACTORIES.items():
            if name.startswith("momentum_rhs"):
                out.update({f"{name}[{c}, g={g}]": factory(c, g) for c in range(3)})
            else:
                out[f"{name}[g={g}]"] = factory(g)
        out[f"wale_kernel[g={g}]"] = sgs.wale_kernel_for(g)
        out[f"smagorinsky_kernel[g={g}]"] = sgs.smagorinsky_kernel_for(g)
    out["unit_tridiagonal_solve"] = tridiagonal.unit_tridiagonal_solve
    return out


STRUCTURED = _structured()


def _asm(kernel, sig) -> str | None:
    """The machine code of ``kernel`` for ``sig`` as compiled in this process, or None
    where numba loaded it from its cache (the cached object code has no assembly)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        asm = kernel.inspect_asm(sig)
    if any("Inspection disabled" in str(w.message) for w in caught):
        return None
    return asm


def machine_code_gathers(kernel) -> dict[str, int]:
    """Gather/scatter instructions per compiled signature of ``kernel`` (a fresh copy is
    compiled only for signatures loaded from numba's cache: a cold run reads the code it
    compiled anyway, and the check costs no second compilation)."""
    fresh = []
    return {
        str(sig): len(GATHER.findall(_machine_code(kernel, sig, fresh)))
        for sig in kernel.signatures
    }


def _machine_code(kernel, sig, fresh: list) -> str:
    """The assembly of ``kernel`` for ``sig``: as compiled in this process, else of a copy
    compiled for it (kept in ``fresh`` for the kernel's other signatures)."""
    asm = _asm(kernel, sig)
    if asm is None:
        if not fresh:
            options = {
                k: v for k, v in kernel.targetoptions.items() if k not in ("cache", "nopython")
            }
            fresh.append(numba.njit(**options)(kernel.py_func))
        fresh[0].compile(sig)
        asm = fresh[0].inspect_asm(sig)
    return asm


@pytest.fixture(scope="module")
def solver_signatures():
    _run_the_solver()


@pytest.mark.parametrize("name", STRUCTURED)
def test_structured_kernel_has_no_gathers(name, solver_signatures):
    kernel = STRUCTURED[name]
    assert kernel.signatures, f"{name} was not compiled by the solver run"
    counts = machine_code_gathers(kernel)
    assert all(n == 0 for n in counts.values()), f"{name}: gathers/scatters {counts}"


def test_the_check_sees_a_gather():
    """The pattern the check looks for is what LLVM emits for an indexed read."""

    @numba.njit(parallel=True)
    def indexed(x, idx, out):  # pragma: no cover - compiled
        for i in numba.prange(idx.shape[0]):
            out[i] = x[idx[i]]

    x = np.zeros(64)
    indexed(x, np.arange(64), np.zeros(64))
    asm = indexed.inspect_asm(indexed.signatures[0])
    features = llvmlite.binding.get_host_cpu_features()
    if not features.get("avx512f", False):
        pytest.skip("LLVM's cost model emits gathers for this loop on AVX-512 hosts only")
    assert GATHER.search(asm), "an indexed read compiled to no gather on an AVX2 host"


def test_the_stencil_refresh_rows_are_vectorised_without_gathers():
    """The moving markers' roma3 rows (``stencils._roma3_rows``: contiguous arrays, no
    branch) compile to packed arithmetic, square roots included, and no gather."""
    import platform

    from saltation_cli.kernels.ibm import stencils

    n = 64
    xs = np.linspace(0.1, 0.9, n)
    w0, w1, w2, base = (np.empty(n) for _ in range(4))
    ok = np.empty(n, np.bool_)
    stencils._roma3_rows(xs, n, 0.5, 20.0, 15.0, w0, w1, w2, base, ok)
    kernel = stencils._roma3_rows
    assert all(n_ == 0 for n_ in machine_code_gathers(kernel).values())
    if platform.machine() not in ("x86_64", "AMD64"):
        pytest.skip("packed square roots are checked on x86-64")
    asm = _machine_code(kernel, kernel.signatures[0], [])
    assert re.search(r"\bv?sqrtpd\b", asm), "the rows' square roots are not vectorised"
