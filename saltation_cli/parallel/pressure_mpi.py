"""The direct pressure solver of a distributed run: FFTs in x and z on pencils, y whole.

The same operator, transforms and tridiagonal sweeps as
:class:`saltation_cli.fluid.poisson.PoissonSolver` (its Notes give the discretized
equation), on the y-pencil blocks of a :class:`~saltation_cli.parallel.decomposition.
Decomposition` (x split over ``px``, z over ``pz``, y whole). A solve runs

1. (walls in y, cosine method) the cosine transform along y, on the y-pencil;
2. y-pencil -> z-pencil (z whole, y split over ``pz``), the real FFT along z;
3. z-pencil -> y-pencil (the z modes split over ``pz``) -> x-pencil (x whole, y split over
   ``px``), the complex FFT along x;
4. x-pencil -> y-pencil: the tridiagonal sweeps along y (walls) or the FFT along y
   (periodic), each rank on its own modes (kx, kz); the division by the eigenvalues;
5. the same back in reverse.

Every 1-D transform and every tridiagonal line is the one the one-process solver applies
to the same data in the same order (z, then x, then y forward), so with walls in y the
solution equals the one-process solution to the last bit; with y periodic the inverse
transforms run y, x, z (the one-process solver: x, y, z), a round-off difference.
Transposes: :class:`~saltation_cli.parallel.transpose.Transpose` (``Alltoallv`` within
a row or a column of the process grid, 8 per solve).
"""

from __future__ import annotations

import numpy as np
import scipy.fft

from saltation_cli.fluid.poisson import (
    line_chunk,
    modified_wavenumbers,
    neumann_line_pivots,
    solve_neumann_lines,
)
from saltation_cli.parallel.decomposition import Decomposition, split
from saltation_cli.parallel.transpose import Transpose


class DistributedPoissonSolver:
    """``L phi = rhs - mean(rhs)`` on one rank's y-pencil block (x and z periodic).

    Parameters
    ----------
    decomposition : the process grid (this rank's block: ``decomposition.block(rank)``).
    comm : the mpi4py communicator of the run (rank order as the decomposition's).
    spacing, periodic : as :class:`~saltation_cli.fluid.poisson.PoissonSolver`; x and z
        must be periodic (the split axes), y periodic or a wall pair.
    wall_method : ``"tridiagonal"`` or ``"dct"`` for a wall pair in y.
    workers : threads for the FFTs and the tridiagonal sweeps.
    """

    def __init__(
        self,
        decomposition: Decomposition,
        comm,
        spacing,
        periodic,
        *,
        wall_method: str = "tridiagonal",
        workers: int = 1,
    ) -> None:
        if not (periodic[0] and periodic[2]):
            raise ValueError("a distributed pressure solver needs periodic x and z")
        if wall_method not in ("tridiagonal", "dct"):
            raise ValueError(f"unknown wall method {wall_method!r}")
        self.decomposition = d = decomposition
        self.comm = comm
        self.spacing = tuple(float(h) for h in spacing)
        self.periodic = tuple(bool(p) for p in periodic)
        self.workers = int(workers)
        rank = comm.Get_rank()
        ix, iz = d.coords(rank)
        nx, ny, nz = d.cells
        offset, local = d.block(rank)
        self.cells = local
        # sub-communicators: the ranks of my process-grid column (same ix: they share my
        # x block and split z) and of my row (same iz)
        self.z_comm = comm.Split(color=ix, key=iz)
        self.x_comm = comm.Split(color=iz, key=ix)
        nzh = nz // 2 + 1
        self.nz, self.nzh = nz, nzh
        lx, lz = local[0], local[2]
        self._to_z = Transpose(self.z_comm, (lx, ny, lz), whole=2, split_axis=1, n_whole=nz)
        # the z modes, split over pz as cells are: rank iz holds modes kz_lo .. kz_lo + mz
        kz_lo, mz = split(nzh, d.pz)[iz]
        self._modes_z = Transpose(
            self.z_comm, (lx, ny, mz), whole=2, split_axis=1, n_whole=nzh
        )  # y-pencil of modes <-> z-pencil of modes
        self._to_x = Transpose(self.x_comm, (lx, ny, mz), whole=0, split_axis=1, n_whole=nx)
        self.y_tridiagonal = not self.periodic[1] and wall_method == "tridiagonal"
        self.y_dct = not self.periodic[1] and wall_method == "dct"
        # eigenvalues of my modes (kx block of x cells, kz block of the z modes), summed in
        # the one-process solver's order: x, (y,) z
        hx, hy, hz = self.spacing
        lam_x = modified_wavenumbers(nx, hx, True, nx)[offset[0] : offset[0] + lx]
        lam_x = lam_x.reshape(-1, 1, 1)
        lam_z = modified_wavenumbers(nz, hz, True, nzh)[kz_lo : kz_lo + mz].reshape(1, 1, -1)
        shape = (lx, ny, mz)
        self.has_zero_mode = offset[0] == 0 and kz_lo == 0
        sigma = np.zeros(shape)
        sigma = sigma + lam_x
        if not self.y_tridiagonal:
            lam_y = modified_wavenumbers(ny, hy, self.periodic[1], ny).reshape(1, -1, 1)
            sigma = sigma + lam_y
        sigma = np.broadcast_to(sigma + lam_z, shape)
        if self.y_tridiagonal:
            d2 = hy**2
            self._pivots = neumann_line_pivots(sigma[:, :1, :], ny, d2, self.has_zero_mode)
            self._scale = d2
            self._chunk = line_chunk(lx, mz)
            self._inv_eig = None
        else:
            with np.errstate(divide="ignore"):
                inv = 1.0 / sigma
            if self.has_zero_mode:
                inv[0, 0, 0] = 0.0
            self._inv_eig = np.ascontiguousarray(inv)
            self._pivots = None

    @property
    def transposes(self) -> tuple[Transpose, ...]:
        """The three transposes a solve runs (each forward and back), with their cost
        counters (``seconds``, ``bytes_sent``)."""
        return (self._to_z, self._modes_z, self._to_x)

    def _solve_y(self, spec: np.ndarray) -> np.ndarray:
        """Step 4 on the y-pencil of modes (contiguous, shape (lx, ny, mz))."""
        if self._pivots is None:
            if self.periodic[1]:
                spec = scipy.fft.fft(spec, axis=1, overwrite_x=True, workers=self.workers)
            np.multiply(spec, self._inv_eig, out=spec)
            if self.periodic[1]:
                spec = scipy.fft.ifft(spec, axis=1, overwrite_x=True, workers=self.workers)
            return spec
        if spec.size == 0:
            return spec
        spec = np.ascontiguousarray(spec)  # the sweeps run on the array's memory order
        solve_neumann_lines(
            spec, self._pivots, self._scale, self._chunk, self.workers, self.has_zero_mode
        )
        return spec

    def solve(self, rhs: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """The zero-mean solution on this rank's block (``rhs``: its interior cells)."""
        if rhs.shape != self.cells:
            raise ValueError(f"rhs must have shape {self.cells}, got {rhs.shape}")
        w = self.workers
        x = np.asarray(rhs, dtype=np.float64)
        if self.y_dct:
            x = scipy.fft.dct(x, type=2, axis=1, norm="ortho", workers=w)
        x = self._to_z.forward(x)
        x = scipy.fft.rfft(x, axis=2, workers=w)
        x = self._modes_z.backward(x)
        x = self._to_x.forward(x)
        x = scipy.fft.fft(x, axis=0, overwrite_x=True, workers=w)
        x = self._to_x.backward(x)
        x = self._solve_y(x)
        x = self._to_x.forward(x)
        x = scipy.fft.ifft(x, axis=0, overwrite_x=True, workers=w)
        x = self._to_x.backward(x)
        x = self._modes_z.forward(x)
        x = scipy.fft.irfft(x, n=self.nz, axis=2, workers=w)
        x = self._to_z.backward(x)
        if self.y_dct:
            x = scipy.fft.idct(x, type=2, axis=1, norm="ortho", overwrite_x=True, workers=w)
        if out is None:
            return x
        np.copyto(out, x)
        return out
