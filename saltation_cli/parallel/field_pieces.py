"""Field snapshots of a distributed run: one piece per rank, one file that is the global field.

Every rank writes its block as ``fields_STEP.rank_RRRRR.h5`` (the layout of
:mod:`saltation_cli.io.fields`: ``fields/u`` (nz, ny, nx, 3) and ``fields/p`` (nz, ny, nx)
of the block, z slowest); rank 0 then writes ``fields_STEP.h5`` whose datasets are HDF5
virtual datasets mapping every piece into its place in the global array (relative file
names: the folder may be moved), and the XDMF files of a one-process run beside it
(``fields_STEP.xmf`` and the series). ParaView, h5py and
:func:`saltation_cli.io.fields.read_fields` read ``fields_STEP.h5`` as the global field;
the pieces hold the numbers.

The cell-centred velocity of a block is formed from its faces and the ghost layer below
it, which the halo fills first: the values of the one-process snapshot, to the bit.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from saltation_cli.io.atomic import atomic_h5, atomic_write_text
from saltation_cli.io.fields import (
    GROUP,
    _grid_element,
    _update_series,
    _xml_text,
    write_attributes,
)


def piece_name(step: int, rank: int) -> str:
    return f"fields_{int(step):09d}.rank_{rank:05d}.h5"


def block_cell_velocity(domain, vel: np.ndarray) -> np.ndarray:
    """(nx, ny, nz, 3) cell-centred velocity of the block, ``u_c(i) = (u(i-1) + u(i))/2``
    along each component's axis (``vel``'s ghosts filled)."""
    inner = domain.interior
    out = np.empty((*domain.local_cells, 3))
    for c in range(3):
        low = list(inner)
        low[c] = slice(inner[c].start - 1, inner[c].stop - 1)
        out[..., c] = 0.5 * (vel[c][tuple(low)] + vel[c][inner])
    return out


def write_distributed_snapshot(
    directory: Path, solver, state, time: float, step: int
) -> Path | None:
    """Write this rank's piece of the snapshot of ``state`` and, on rank 0, the global
    file and its XDMF (module notes). Collective over the solver's communicator; returns
    the snapshot's XDMF file on rank 0 (None elsewhere)."""
    dom = solver.domain
    comm = dom.comm
    rank = comm.Get_rank()
    directory = Path(directory)
    if rank == 0:
        directory.mkdir(parents=True, exist_ok=True)
    solver.halo.fill_velocity(state.vel)  # collective: the ghost below each block
    fields = {
        "u": block_cell_velocity(dom, state.vel).transpose(2, 1, 0, 3),
        "p": np.asarray(dom.interior_of(state.p)).transpose(2, 1, 0),
    }
    comm.Barrier()  # the folder exists
    name = piece_name(step, rank)
    with atomic_h5(directory / name) as f:
        group = f.create_group(GROUP)
        for key, arr in fields.items():
            group[key] = np.ascontiguousarray(arr)
    blocks = comm.gather((name, dom.offset, dom.local_cells), root=0)
    xdmf = None
    if rank == 0:
        xdmf = _write_global(directory, dom.grid, time, step, blocks)
    comm.Barrier()  # the snapshot is whole on every rank's return
    return xdmf


def _write_global(directory: Path, grid, time: float, step: int, blocks) -> Path:
    """``fields_STEP.h5`` of virtual datasets over the pieces, and its XDMF files."""
    import h5py

    nx, ny, nz = grid.cells
    shapes = {"u": ((nz, ny, nx, 3), "Vector"), "p": ((nz, ny, nx), "Scalar")}
    h5 = directory / f"fields_{int(step):09d}.h5"
    with atomic_h5(h5) as f:
        write_attributes(f, grid, time, step)
        f.attrs["pieces"] = [b[0] for b in blocks]
        group = f.create_group(GROUP)
        for key, (shape, _) in shapes.items():
            layout = h5py.VirtualLayout(shape, np.float64)
            for piece, (ox, _, oz), (bx, _, bz) in blocks:
                piece_shape = (bz, ny, bx, *shape[3:])
                source = h5py.VirtualSource(piece, f"{GROUP}/{key}", shape=piece_shape)
                layout[oz : oz + bz, :, ox : ox + bx, ...] = source
            group.create_virtual_dataset(key, layout, fillvalue=np.nan)
    described = {
        key: (np.broadcast_to(np.zeros((), np.float64), shape), kind)
        for key, (shape, kind) in shapes.items()
    }
    root = ET.Element("Xdmf", Version="3.0")
    ET.SubElement(root, "Domain").append(_grid_element(grid, h5.name, time, step, described))
    xdmf = h5.with_suffix(".xmf")
    atomic_write_text(xdmf, _xml_text(root))
    _update_series(directory, ET.parse(xdmf).getroot().find("Domain/Grid"))
    return xdmf
