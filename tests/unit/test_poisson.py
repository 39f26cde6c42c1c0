"""The direct MAC-grid pressure solver against its reference twin, a sparse solve and theory."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from saltation_cli.fluid.poisson import PoissonSolver, laplacian_reference
from saltation_cli.kernels.tridiagonal import (
    unit_tridiagonal_factor,
    unit_tridiagonal_reference,
    unit_tridiagonal_solve,
)

CELLS = (16, 12, 10)
SPACING = (0.1, 0.07, 0.13)
COMBOS = list(itertools.product((True, False), repeat=3))
METHODS = ("dct", "tridiagonal")


def combo_id(periodic):
    return "".join("P" if p else "W" for p in periodic)


def random_zero_mean(shape, seed):
    phi = np.random.default_rng(seed).standard_normal(shape)
    return phi - phi.mean()


def sparse_operator(cells, spacing, periodic):
    """``L`` assembled independently as a Kronecker sum of 1-D operators."""
    ops = []
    for n, d, per in zip(cells, spacing, periodic, strict=True):
        a = sp.diags([np.ones(n - 1), -2.0 * np.ones(n), np.ones(n - 1)], [-1, 0, 1]).tolil()
        if per:
            a[0, n - 1] += 1.0
            a[n - 1, 0] += 1.0
        else:
            a[0, 0] += 1.0
            a[n - 1, n - 1] += 1.0
        ops.append(a.tocsr() / d**2)
    eye = [sp.identity(n, format="csr") for n in cells]
    return (
        sp.kron(sp.kron(ops[0], eye[1]), eye[2])
        + sp.kron(sp.kron(eye[0], ops[1]), eye[2])
        + sp.kron(sp.kron(eye[0], eye[1]), ops[2])
    ).tocsc()


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("periodic", COMBOS, ids=combo_id)
@pytest.mark.parametrize("cells", [CELLS, (9, 7, 5)], ids=["even", "odd"])
def test_manufactured_solution(cells, periodic, method):
    phi = random_zero_mean(cells, seed=3)
    rhs = laplacian_reference(phi, SPACING, periodic)
    solver = PoissonSolver(cells, SPACING, periodic, wall_method=method)
    got = solver.solve(rhs)
    assert got.shape == cells and got.dtype == np.float64
    assert np.abs(got - phi).max() / np.abs(phi).max() < 1e-10
    residual = laplacian_reference(got, SPACING, periodic) - rhs
    assert np.abs(residual).max() / np.abs(rhs).max() < 1e-12
    assert abs(got.mean()) < 1e-13


@pytest.mark.parametrize("periodic", COMBOS, ids=combo_id)
def test_reference_twin_matches_sparse_operator(periodic):
    cells = (6, 5, 4)
    phi = np.random.default_rng(5).standard_normal(cells)
    want = (sparse_operator(cells, SPACING, periodic) @ phi.ravel()).reshape(cells)
    np.testing.assert_allclose(
        laplacian_reference(phi, SPACING, periodic),
        want,
        rtol=1e-13,
        atol=1e-13 * np.abs(want).max(),
    )


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("periodic", [(True, False, True), (False, False, False)], ids=combo_id)
def test_against_sparse_direct_solve(periodic, method):
    cells = (6, 5, 4)
    n = int(np.prod(cells))
    lap = sparse_operator(cells, SPACING, periodic)
    ones = sp.csc_matrix(np.ones((n, 1)))
    bordered = sp.bmat([[lap, ones], [ones.T, None]], format="csc")  # zero-mean constraint
    rhs = random_zero_mean(cells, seed=7)
    want = spla.spsolve(bordered, np.append(rhs.ravel(), 0.0))[:n].reshape(cells)
    got = PoissonSolver(cells, SPACING, periodic, wall_method=method).solve(rhs)
    assert np.abs(got - want).max() / np.abs(want).max() < 1e-11


@pytest.mark.parametrize("method", METHODS)
def test_second_order_convergence(method):
    """phi = g(y) (cos(2 pi x / Lx) + 0.3 sin(2 pi z / Lz)), g'(0) = g'(Ly) = 0, walls in y.

    g is a cubic, not a cosine mode of the grid, so the wall stencils are exercised.
    """
    lx, ly, lz = 2.0, 1.0, 1.5
    errors = []
    for n in (8, 16, 32):
        cells = (n, n, n)
        h = (lx / n, ly / n, lz / n)
        x, y, z = (((np.arange(m) + 0.5) * d) for m, d in zip(cells, h, strict=True))
        x, y, z = np.meshgrid(x, y, z, indexing="ij")
        g = y**2 * (1.0 - 2.0 * y / (3.0 * ly))
        g2 = 2.0 - 4.0 * y / ly
        cx, sz = np.cos(2 * np.pi * x / lx), 0.3 * np.sin(2 * np.pi * z / lz)
        exact = g * (cx + sz)
        f = g2 * (cx + sz) - g * ((2 * np.pi / lx) ** 2 * cx + (2 * np.pi / lz) ** 2 * sz)
        got = PoissonSolver(cells, h, (True, False, True), wall_method=method).solve(f)
        errors.append(np.abs(got - exact).max())
    ratios = [errors[i] / errors[i + 1] for i in range(len(errors) - 1)]
    assert all(r >= 3.6 for r in ratios), (errors, ratios)


@pytest.mark.parametrize("method", METHODS)
def test_nonzero_mean_rhs_is_projected(method):
    periodic = (True, False, False)
    rhs = random_zero_mean(CELLS, seed=11)
    solver = PoissonSolver(CELLS, SPACING, periodic, wall_method=method)
    want = solver.solve(rhs)
    got = solver.solve(rhs + 2.5)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * np.abs(want).max())
    assert abs(got.mean()) < 1e-13


@pytest.mark.parametrize("method", METHODS)
def test_out_argument_and_rhs_untouched(method):
    periodic = (True, False, True)
    rhs = random_zero_mean(CELLS, seed=13)
    keep = rhs.copy()
    solver = PoissonSolver(CELLS, SPACING, periodic, wall_method=method, workers=2)
    want = solver.solve(rhs)
    np.testing.assert_array_equal(rhs, keep)
    out = np.empty(CELLS)
    assert solver.solve(rhs, out=out) is out
    np.testing.assert_array_equal(out, want)
    assert solver.solve(rhs, out=rhs) is rhs  # in place
    np.testing.assert_array_equal(rhs, want)
    serial = PoissonSolver(CELLS, SPACING, periodic, wall_method=method).solve(keep)
    np.testing.assert_allclose(serial, want, rtol=0, atol=1e-14 * np.abs(want).max())


@pytest.mark.parametrize("method", METHODS)
def test_two_dimensional_grid(method):
    cells, periodic = (12, 8, 1), (True, False, True)
    phi = random_zero_mean((12, 8), seed=17)[:, :, None]
    rhs = laplacian_reference(phi, SPACING, periodic)
    got = PoissonSolver(cells, SPACING, periodic, wall_method=method).solve(rhs)
    assert np.abs(got - phi).max() / np.abs(phi).max() < 1e-10


def test_attributes():
    solver = PoissonSolver(CELLS, SPACING, (True, False, True), wall_method="tridiagonal")
    assert solver.tridiagonal_axis == 1
    assert solver.spectral_shape == (16, 12, 6)
    assert solver.eigenvalues[1] is None
    assert solver.eigenvalues[0].shape == (16, 1, 1)
    assert solver.eigenvalues[2].shape == (1, 1, 6)
    np.testing.assert_allclose(
        solver.eigenvalues[2].ravel(), -(2 - 2 * np.cos(2 * np.pi * np.arange(6) / 10)) / 0.13**2
    )
    dct = PoissonSolver(CELLS, SPACING, (False, False, True))
    assert dct.tridiagonal_axis is None
    np.testing.assert_allclose(
        dct.eigenvalues[1].ravel(), -(2 - 2 * np.cos(np.pi * np.arange(12) / 12)) / 0.07**2
    )
    assert (
        PoissonSolver(
            CELLS, SPACING, (False, True, False), wall_method="tridiagonal"
        ).tridiagonal_axis
        == 0
    )


@pytest.mark.parametrize(
    "kwargs",
    [
        {"cells": (16, 12)},
        {"cells": (16, 0, 10)},
        {"cells": (16, 12.0, 10)},
        {"spacing": (0.1, -0.07, 0.13)},
        {"spacing": (0.1, float("nan"), 0.13)},
        {"periodic": (True, 1, True)},
        {"periodic": (True, False)},
        {"wall_method": "lu"},
        {"workers": 0},
    ],
)
def test_invalid_arguments(kwargs):
    args = {"cells": CELLS, "spacing": SPACING, "periodic": (True, False, True)} | kwargs
    with pytest.raises(ValueError):
        PoissonSolver(**args)


def test_invalid_solve_arguments():
    solver = PoissonSolver(CELLS, SPACING, (True, False, True))
    with pytest.raises(ValueError, match="shape"):
        solver.solve(np.zeros((16, 12, 9)))
    with pytest.raises(ValueError, match="real"):
        solver.solve(np.zeros(CELLS, dtype=complex))
    with pytest.raises(ValueError, match="out"):
        solver.solve(np.zeros(CELLS), out=np.zeros((16, 12, 9)))
    with pytest.raises(ValueError, match="float64"):
        solver.solve(np.zeros(CELLS), out=np.zeros(CELLS, dtype=np.float32))


@pytest.mark.parametrize("dtype", [np.float64, np.complex128])
@pytest.mark.parametrize("shape,chunk", [((3, 7, 5), 5), ((1, 6, 9), 2), ((4, 1, 3), 3)])
def test_tridiagonal_kernel_matches_reference(shape, chunk, dtype):
    rng = np.random.default_rng(19)
    diag = -2.0 - rng.uniform(0.0, 3.0, shape)  # diagonally dominant
    d = rng.standard_normal(shape).astype(dtype)
    if dtype is np.complex128:
        d = d + 1j * rng.standard_normal(shape)
    want = unit_tridiagonal_reference(diag, d, 0.3)
    got = d.copy()
    unit_tridiagonal_solve(got, unit_tridiagonal_factor(diag), 0.3, chunk)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())


def test_tridiagonal_factor_rejects_singular():
    diag = np.full((1, 3, 1), -2.0)
    diag[0, 0, 0] = diag[0, 2, 0] = -1.0  # the 1-D Neumann operator: singular
    with pytest.raises(ValueError, match="singular"):
        unit_tridiagonal_factor(diag)
