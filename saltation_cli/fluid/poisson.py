"""Direct pressure (Poisson) solver for the uniform staggered (MAC) grid.

The operator is the exact composition of the MAC divergence and gradient on interior,
cell-centred arrays of shape ``(nx, ny, nz)`` (no ghosts), see
``saltation_cli/kernels/README.md``. Each axis is periodic or a wall pair (homogeneous
Neumann: ghost = adjacent interior value). Periodic axes are diagonalized by the real FFT,
wall axes by the type-II cosine transform or, for one wall axis, solved directly by a
batched tridiagonal (Thomas) sweep.

:func:`laplacian_reference` is the plain numpy twin that applies the operator.
"""

from __future__ import annotations

import numbers

import numba
import numpy as np
import scipy.fft

from saltation_cli.kernels.tridiagonal import unit_tridiagonal_factor, unit_tridiagonal_solve

__all__ = ["WALL_METHODS", "PoissonSolver", "laplacian_reference"]

WALL_METHODS = ("dct", "tridiagonal")


def _check_triple(name: str, value) -> tuple:
    try:
        items = tuple(value)
    except TypeError:
        raise ValueError(f"{name} must be a sequence of 3 values, got {value!r}") from None
    if len(items) != 3:
        raise ValueError(f"{name} must have 3 entries (x, y, z), got {len(items)}")
    return items


def _check_spacing(spacing) -> tuple[float, float, float]:
    items = _check_triple("spacing", spacing)
    out = []
    for axis, d in zip("xyz", items, strict=True):
        if isinstance(d, bool) or not isinstance(d, numbers.Real):
            raise ValueError(f"spacing {axis} must be a real number, got {d!r}")
        d = float(d)
        if not (np.isfinite(d) and d > 0.0):
            raise ValueError(f"spacing {axis} must be finite and > 0, got {d!r}")
        out.append(d)
    return tuple(out)


def _check_periodic(periodic) -> tuple[bool, bool, bool]:
    items = _check_triple("periodic", periodic)
    for axis, p in zip("xyz", items, strict=True):
        if not isinstance(p, bool | np.bool_):
            raise ValueError(f"periodic {axis} must be a bool, got {p!r}")
    return tuple(bool(p) for p in items)


def laplacian_reference(phi: np.ndarray, spacing, periodic) -> np.ndarray:
    """Apply the MAC pressure operator ``L`` (plain numpy twin of the solver).

    Parameters
    ----------
    phi : ndarray, shape (nx, ny, nz), float64
        Cell-centred interior values (no ghosts).
    spacing : tuple of 3 float
        Cell sizes ``(dx, dy, dz)``.
    periodic : tuple of 3 bool
        Per axis: periodic (wrap) or wall pair (homogeneous Neumann, ghost = interior).

    Returns
    -------
    ndarray, shape (nx, ny, nz)
        ``sum_axes (phi[i+1] - 2 phi[i] + phi[i-1]) / d^2`` with the ghosts filled by
        wrapping (periodic) or by copying the adjacent interior value (wall).
    """
    phi = np.asarray(phi, dtype=np.float64)
    if phi.ndim != 3:
        raise ValueError(f"phi must be 3-D (nx, ny, nz), got shape {phi.shape}")
    spacing = _check_spacing(spacing)
    periodic = _check_periodic(periodic)
    out = np.zeros_like(phi)
    for axis in range(3):
        width = [(0, 0)] * 3
        width[axis] = (1, 1)
        padded = np.pad(phi, width, mode="wrap" if periodic[axis] else "edge")
        n = phi.shape[axis]
        hi = np.take(padded, np.arange(2, n + 2), axis=axis)
        lo = np.take(padded, np.arange(0, n), axis=axis)
        out += (hi - 2.0 * phi + lo) / spacing[axis] ** 2
    return out


def modified_wavenumbers(n: int, d: float, periodic: bool, count: int) -> np.ndarray:
    """The first ``count`` eigenvalues of the 1-D operator of an axis of ``n`` cells of
    size ``d``: ``-(2 - 2 cos(2 pi k / n)) / d^2`` (periodic) or with ``pi k / n`` (a wall
    pair), the zero mode exactly 0 (see :class:`PoissonSolver`)."""
    k = np.arange(count, dtype=np.float64)
    theta = (2.0 * np.pi if periodic else np.pi) * k / n
    lam = -(2.0 - 2.0 * np.cos(theta)) / d**2
    lam[0] = 0.0  # exact zero mode
    return lam


def neumann_line_pivots(other: np.ndarray, n: int, d2: float, zero_mode: bool) -> np.ndarray:
    """Thomas pivots of the wall-axis lines (shape (na, n, nb)) of the transformed modes
    whose other axes' eigenvalues are ``other`` (na, 1, nb), scaled by ``d2`` = d^2; with
    ``zero_mode`` the line [0, :, 0] is the zero mode, made regular by a Dirichlet last
    row (see :class:`PoissonSolver`)."""
    na, _, nb = other.shape
    diag = np.full((na, n, nb), -2.0) + d2 * other
    diag[:, 0, :] += 1.0
    diag[:, n - 1, :] += 1.0
    if zero_mode:
        diag[0, n - 1, 0] -= 2.0  # zero mode: Dirichlet last row makes it regular
    return unit_tridiagonal_factor(diag)


def line_chunk(na: int, nb: int) -> int:
    """The b-range chunk of the tridiagonal kernel: with few outer lines, split the
    contiguous b range so both threads get work."""
    return nb if na >= 16 else max(1, -(-nb // 16))


def solve_neumann_lines(lines, pivots, scale, chunk, workers: int, zero_mode: bool) -> None:
    """The Thomas sweeps of ``lines`` (na, n, nb) in place on ``workers`` threads; with
    ``zero_mode`` the zero-mode line [0, :, 0] has its mean removed before (compatibility)
    and after (the zero-mean solution)."""
    zero_line = lines[0, :, 0] if zero_mode else None
    if zero_line is not None:
        zero_line -= zero_line.mean()  # compatibility: remove mean(rhs)
    threads = numba.get_num_threads()
    numba.set_num_threads(min(workers, numba.config.NUMBA_NUM_THREADS))
    try:
        unit_tridiagonal_solve(lines, pivots, scale, chunk)
    finally:
        numba.set_num_threads(threads)
    if zero_line is not None:
        zero_line -= zero_line.mean()  # zero-mean solution


class PoissonSolver:
    r"""Direct solver of the MAC-grid pressure Poisson equation ``L phi = rhs``.

    Parameters
    ----------
    cells : tuple of 3 int
        Interior cell counts ``(nx, ny, nz)``, each >= 1.
    spacing : tuple of 3 float
        Uniform cell sizes ``(dx, dy, dz)``, each finite and > 0.
    periodic : tuple of 3 bool
        Per axis: ``True`` periodic, ``False`` a wall pair (homogeneous Neumann).
    wall_method : {"dct", "tridiagonal"}, optional
        How wall axes are treated. ``"dct"`` (default): type-II cosine transform on every
        wall axis, then a pointwise division by the eigenvalues. ``"tridiagonal"``: one wall
        axis (y if y is a wall, otherwise the first wall axis) is solved directly by a
        batched Thomas sweep over the transformed modes of the other two axes; any other
        wall axis still uses the cosine transform. Without a wall axis it has no effect.
    workers : int, optional
        Threads for ``scipy.fft`` (``workers=``) and for the numba tridiagonal kernel
        (capped at numba's thread count). Default 1.

    Attributes
    ----------
    cells, spacing, periodic, wall_method, workers
        The validated arguments.
    tridiagonal_axis : int or None
        The wall axis solved by the tridiagonal sweep, ``None`` if there is none.
    spectral_shape : tuple of 3 int
        Shape of the transformed array (the last periodic axis holds ``n // 2 + 1`` rFFT
        modes).
    eigenvalues : tuple of 3 (ndarray or None)
        Per axis, the modified wavenumbers :math:`\lambda_k` of that axis' transform,
        shaped to broadcast against ``spectral_shape``; ``None`` for the tridiagonal axis.

    Notes
    -----
    The discretized equation, on cell centres ``(i, j, k)`` of the uniform MAC grid, is

    .. math::

        \frac{\phi_{i+1,j,k} - 2\phi_{i,j,k} + \phi_{i-1,j,k}}{\Delta x^2}
        + \frac{\phi_{i,j+1,k} - 2\phi_{i,j,k} + \phi_{i,j-1,k}}{\Delta y^2}
        + \frac{\phi_{i,j,k+1} - 2\phi_{i,j,k} + \phi_{i,j,k-1}}{\Delta z^2}
        = r_{i,j,k},

    with, per axis, either periodic wrap (:math:`\phi_{-1} = \phi_{n-1}`,
    :math:`\phi_n = \phi_0`) or the staggered homogeneous Neumann condition of a wall pair
    (:math:`\phi_{-1} = \phi_0`, :math:`\phi_n = \phi_{n-1}`), i.e. zero normal gradient on
    the wall faces. This is ``div(grad(.))`` of the MAC grid with zero normal velocity
    correction at walls.

    The real FFT (periodic) and the orthonormal type-II cosine transform (wall)
    diagonalize the 1-D operators, with the modified wavenumbers

    .. math::

        \lambda_k = -\frac{2 - 2\cos(2\pi k / n)}{\Delta^2} \quad\text{(periodic)},
        \qquad
        \lambda_k = -\frac{2 - 2\cos(\pi k / n)}{\Delta^2} \quad\text{(wall)},

    so the transformed solution is :math:`\hat\phi = \hat r / (\lambda_{k_x} + \lambda_{k_y}
    + \lambda_{k_z})`. With ``wall_method="tridiagonal"`` the wall axis is not transformed;
    each transformed mode of the other axes leaves the system (scaled by :math:`\Delta^2`)

    .. math::

        \phi_{j-1} + (-2 + \delta_{j0} + \delta_{j,n-1} + \Delta^2 \sigma)\,\phi_j + \phi_{j+1}
        = \Delta^2 \hat r_j, \qquad \sigma = \lambda_{\text{other axes}} \le 0,

    which is diagonally dominant and solved by the Thomas algorithm without pivoting.

    **Null space and compatibility.** Every axis being periodic or Neumann, ``L`` is always
    singular: its null space is the constants. A solution exists only when ``rhs`` has zero
    mean (for a projection step, ``rhs = div(u*) / dt`` has it to round-off). The solver
    does not check this: it *removes the mean of rhs* (it zeroes the zero mode of the
    transformed rhs) and returns the solution with zero mean. For a compatible ``rhs``
    this is the exact solution; otherwise it is the solution for ``rhs - mean(rhs)``. In the
    tridiagonal path the singular zero-mode line is made regular by turning its last
    Neumann row into a Dirichlet one (last diagonal -3 instead of -1), which for a
    compatible line still solves every original equation; the line mean is then removed.

    Memory: besides the transforms' own arrays, one real array of ``spectral_shape`` is
    kept (the inverse eigenvalues for ``"dct"``, the Thomas pivots for ``"tridiagonal"``).

    References
    ----------
    .. [1] U. Schumann and R. A. Sweet, "Fast Fourier transforms for direct solution of
       Poisson's equation with staggered boundary conditions", J. Comput. Phys. 75,
       123-137 (1988).
    .. [2] R. W. Hockney, "A fast direct solution of Poisson's equation using Fourier
       analysis", J. ACM 12, 95-113 (1965) (Fourier transform in some directions,
       tridiagonal solve in the remaining one).
    .. [3] P. Moin, "Fundamentals of Engineering Numerical Analysis", 2nd ed., Cambridge
       University Press (2010), ch. 2 and 5 (modified wavenumber; FFT Poisson solvers).

    Examples
    --------
    >>> solver = PoissonSolver((64, 32, 32), (0.1, 0.05, 0.1), (True, False, True))
    >>> phi = solver.solve(rhs)  # doctest: +SKIP
    """

    def __init__(
        self,
        cells: tuple[int, int, int],
        spacing: tuple[float, float, float],
        periodic: tuple[bool, bool, bool],
        *,
        wall_method: str = "dct",
        workers: int = 1,
    ) -> None:
        items = _check_triple("cells", cells)
        for axis, n in zip("xyz", items, strict=True):
            if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 1:
                raise ValueError(f"cells {axis} must be an integer >= 1, got {n!r}")
        self.cells: tuple[int, int, int] = tuple(int(n) for n in items)
        self.spacing = _check_spacing(spacing)
        self.periodic = _check_periodic(periodic)
        if wall_method not in WALL_METHODS:
            raise ValueError(f"wall_method must be one of {WALL_METHODS}, got {wall_method!r}")
        self.wall_method = wall_method
        if isinstance(workers, bool) or not isinstance(workers, numbers.Integral) or workers < 1:
            raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
        self.workers = int(workers)

        walls = [a for a in range(3) if not self.periodic[a]]
        self.tridiagonal_axis: int | None = None
        if wall_method == "tridiagonal" and walls:
            self.tridiagonal_axis = 1 if 1 in walls else walls[0]
        self._fft_axes = tuple(a for a in range(3) if self.periodic[a])
        self._dct_axes = tuple(a for a in walls if a != self.tridiagonal_axis)
        self._fft_sizes = tuple(self.cells[a] for a in self._fft_axes)

        shape = list(self.cells)
        if self._fft_axes:
            last = self._fft_axes[-1]
            shape[last] = self.cells[last] // 2 + 1
        self.spectral_shape: tuple[int, int, int] = tuple(shape)

        eigenvalues: list[np.ndarray | None] = []
        for a in range(3):
            if a == self.tridiagonal_axis:
                eigenvalues.append(None)
                continue
            lam = modified_wavenumbers(
                self.cells[a], self.spacing[a], self.periodic[a], self.spectral_shape[a]
            )
            bshape = [1, 1, 1]
            bshape[a] = lam.size
            eigenvalues.append(lam.reshape(bshape))
        self.eigenvalues: tuple[np.ndarray | None, ...] = tuple(eigenvalues)

        sigma = np.zeros(self.spectral_shape, dtype=np.float64)
        for lam in self.eigenvalues:
            if lam is not None:
                sigma = sigma + lam  # broadcasts up to the spectral shape
        sigma = np.broadcast_to(sigma, self.spectral_shape)

        t = self.tridiagonal_axis
        if t is None:
            with np.errstate(divide="ignore"):
                inv = 1.0 / sigma
            inv[(0, 0, 0)] = 0.0  # zero mode: removes mean(rhs), zero-mean solution
            self._inv_eig = np.ascontiguousarray(inv)
            self._pivots = None
        else:
            self._inv_eig = None
            na = int(np.prod(self.spectral_shape[:t]))
            n = self.spectral_shape[t]
            nb = int(np.prod(self.spectral_shape[t + 1 :]))
            self._lines = (na, n, nb)
            d2 = self.spacing[t] ** 2
            # sigma does not depend on the tridiagonal axis; take its j = 0 slice.
            other = np.take(sigma, [0], axis=t).reshape(na, 1, nb)
            self._pivots = neumann_line_pivots(other, n, d2, zero_mode=True)
            self._scale = d2
            self._chunk = line_chunk(na, nb)

    # -- transforms (separate methods so a benchmark can swap the FFT library) ----------

    def _rfftn(self, x: np.ndarray) -> np.ndarray:
        # The r2c transform on the last periodic axis, then the c2c ones in place: one
        # complex half-spectrum array alive instead of the two of scipy.fft.rfftn.
        spec = scipy.fft.rfft(x, axis=self._fft_axes[-1], workers=self.workers)
        if len(self._fft_axes) > 1:
            spec = scipy.fft.fftn(
                spec, axes=self._fft_axes[:-1], overwrite_x=True, workers=self.workers
            )
        return spec

    def _irfftn(self, x: np.ndarray) -> np.ndarray:
        # In-place complex inverse on all but the last periodic axis, then the c2r one:
        # about 40 % cheaper than scipy.fft.irfftn, which copies before its c2c pass.
        if len(self._fft_axes) > 1:
            x = scipy.fft.ifftn(x, axes=self._fft_axes[:-1], overwrite_x=True, workers=self.workers)
        return scipy.fft.irfft(
            x, n=self._fft_sizes[-1], axis=self._fft_axes[-1], workers=self.workers
        )

    def _dctn(self, x: np.ndarray) -> np.ndarray:
        return scipy.fft.dctn(x, type=2, axes=self._dct_axes, norm="ortho", workers=self.workers)

    def _idctn(self, x: np.ndarray) -> np.ndarray:
        return scipy.fft.idctn(
            x, type=2, axes=self._dct_axes, norm="ortho", overwrite_x=True, workers=self.workers
        )

    def _tridiagonal(self, spec: np.ndarray) -> np.ndarray:
        if not spec.flags.c_contiguous:
            spec = np.ascontiguousarray(spec)
        lines = spec.reshape(self._lines)
        solve_neumann_lines(lines, self._pivots, self._scale, self._chunk, self.workers, True)
        return spec

    def solve(self, rhs: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Solve ``L phi = rhs - mean(rhs)`` for the zero-mean ``phi``.

        Parameters
        ----------
        rhs : ndarray, shape ``cells``, real
            Right-hand side at cell centres (no ghosts). Not modified (unless it is
            ``out``). Its mean is removed (see the class Notes on compatibility).
        out : ndarray, shape ``cells``, float64, optional
            Where to write the solution; may be ``rhs`` itself.

        Returns
        -------
        ndarray, shape ``cells``, float64
            The zero-mean solution (``out`` if given).

        Raises
        ------
        ValueError
            On a wrong shape, a complex ``rhs`` or an unsuitable ``out``.
        """
        rhs = np.asarray(rhs)
        if rhs.shape != self.cells:
            raise ValueError(f"rhs must have shape {self.cells}, got {rhs.shape}")
        if rhs.dtype != np.float64:
            if not np.issubdtype(rhs.dtype, np.floating) and not np.issubdtype(
                rhs.dtype, np.integer
            ):
                raise ValueError(f"rhs must be real, got dtype {rhs.dtype}")
            rhs = rhs.astype(np.float64)
        if out is not None:
            if not isinstance(out, np.ndarray) or out.shape != self.cells:
                raise ValueError(f"out must be an ndarray of shape {self.cells}")
            if out.dtype != np.float64 or not out.flags.writeable:
                raise ValueError("out must be a writeable float64 array")

        x = rhs
        if self._dct_axes:
            x = self._dctn(x)
        if self._fft_axes:
            x = self._rfftn(x)
        if self._pivots is None:
            np.multiply(x, self._inv_eig, out=x)
        else:
            x = self._tridiagonal(x)
        if self._fft_axes:
            x = self._irfftn(x)
        if self._dct_axes:
            x = self._idctn(x)
        if out is None:
            return x
        np.copyto(out, x)
        return out
