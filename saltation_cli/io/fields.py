"""Cell-centred flow fields to HDF5 plus an XDMF 3 description, one file pair per snapshot.

HDF5 layout (one file per snapshot)::

    fields/<name>   (nz, ny, nx) scalar or (nz, ny, nx, 3) vector, cell-centred, C order
    attributes      time (float), step (int), lengths (3,) [m], cells (3,), spacing (3,) [m]
                    (lengths, cells and spacing in (x, y, z) order)

The arrays are stored z-slowest, x-fastest: the order of XDMF and VTK, so ParaView's X, Y, Z
are the physical x, y, z. Stored element ``[k, j, i]`` is interior cell ``(i, j, k)`` of
:class:`saltation_cli.grid.StaggeredGrid` (stored grid index ``(i + 1, j + 1, k + 1)``),
centred at ``((i + 1/2) dx, (j + 1/2) dy, (k + 1/2) dz)``. Vectors carry their components
(x, y, z) on the last axis. Booleans are stored as uint8; other dtypes as given.
:func:`write_fields` takes and :func:`read_fields` returns arrays indexed ``[i, j, k]``
(shape (nx, ny, nz) or (nx, ny, nz, 3)); only the file is z-slowest.

XDMF convention. XDMF lists dimensions slowest-varying first, so every per-axis list in the
XDMF file is in the order (z, y, x):

* Topology ``3DCoRectMesh`` with ``Dimensions="nz+1 ny+1 nx+1"`` (nodes, not cells);
* Geometry ``ORIGIN_DXDYDZ`` with Origin ``"0 0 0"`` and Spacing ``"dz dy dx"``;
* one ``Center="Cell"`` Attribute per dataset, DataItem ``Dimensions="nz ny nx"``
  (``AttributeType="Scalar"``) or ``"nz ny nx 3"`` (``AttributeType="Vector"``);
* a ``Time`` element with the snapshot time.

Entry ``a`` of Dimensions, Origin and Spacing describes stored array axis ``a`` (physical
axis ``2 - a``), so the cell centres the file implies are ``origin[a] + (i + 1/2)
spacing[a]``, the grid's.

:func:`write_flow_snapshot` writes ``fields_{step:09d}.h5`` / ``.xmf`` into a directory and
keeps there one time series per grid, ``fields_{nx}x{ny}x{nz}.xmf``: a temporal collection
holding a copy of the Grid element of every snapshot on that grid, sorted by time (a
snapshot written again under the same step replaces its entry), and ``fields.xmf``, the
series of the finest grid (most cells; the DNS of a pipeline run). One grid per series
because VTK's XDMF reader (ParaView's default ``XDMFReader``) keeps the first step's
topology for every later step of a collection: a series mixing the LES and DNS grids showed
the DNS snapshots cut to the LES extent, without a warning. All files are written to a
temporary name and moved into place, so a failed write leaves the previous file untouched.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from saltation_cli.io.atomic import atomic_h5, atomic_write_text
from saltation_cli.io.xdmf_common import number_type
from saltation_cli.kernels.halo import fill_velocity_halo

GROUP = "fields"
COLLECTION = "fields.xmf"
_SERIES = re.compile(r"fields_(\d+)x(\d+)x(\d+)\.xmf")


def series_name(cells) -> str:
    """The file of the time series on a grid of ``cells`` (nx, ny, nz)."""
    nx, ny, nz = (int(n) for n in cells)
    return f"fields_{nx}x{ny}x{nz}.xmf"


def _xml_text(root: ET.Element) -> str:
    ET.indent(root)
    return '<?xml version="1.0" ?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def cell_centred_velocity(grid, vel: np.ndarray) -> np.ndarray:
    """Average each staggered velocity component from its two faces to the cell centres.

    Parameters
    ----------
    grid : StaggeredGrid
        The grid of ``vel``.
    vel : ndarray
        Staggered velocity (3, nx+2, ny+2, nz+2); not modified.

    Returns
    -------
    ndarray
        (3, nx, ny, nz) float64, ``u_c(i) = (u(i-1) + u(i)) / 2`` along the component's own
        axis, for the interior cells i = 1..n.

    Notes
    -----
    The ghosts of a float64 copy of ``vel`` are filled first
    (:func:`saltation_cli.kernels.halo.fill_velocity_halo`), so face 0 is face n on a
    periodic axis and the wall (zero normal velocity) on a wall axis.
    """
    vel = np.array(vel, dtype=np.float64, copy=True)
    if vel.shape != (3, *grid.shape):
        raise ValueError(f"velocity shape {vel.shape}, expected {(3, *grid.shape)}")
    fill_velocity_halo(vel, grid.faces)
    out = np.empty((3, *grid.cells))
    for c in range(3):
        low = [slice(1, n + 1) for n in grid.cells]
        high = list(low)
        low[c] = slice(0, grid.cells[c])
        out[c] = 0.5 * (vel[c][tuple(low)] + vel[c][tuple(high)])
    return out


def _check_fields(grid, fields: dict[str, np.ndarray]) -> dict[str, tuple[np.ndarray, str]]:
    cells = tuple(grid.cells)
    checked: dict[str, tuple[np.ndarray, str]] = {}
    for name, value in fields.items():
        if not name or "/" in name:
            raise ValueError(f"bad field name {name!r}")
        arr = np.asarray(value)
        if arr.dtype == bool:
            arr = arr.astype(np.uint8)
        if arr.shape == cells:
            kind = "Scalar"
        elif arr.shape == (*cells, 3):
            kind = "Vector"
        else:
            raise ValueError(f"{name}: expected shape {cells} or {(*cells, 3)}, got {arr.shape}")
        number_type(arr.dtype)  # fail before writing anything
        axes = (2, 1, 0) if kind == "Scalar" else (2, 1, 0, 3)  # stored z-slowest
        checked[name] = (np.ascontiguousarray(arr.transpose(axes)), kind)
    return checked


def _grid_element(
    grid, h5_name: str, time: float, step: int, fields: dict[str, tuple[np.ndarray, str]]
) -> ET.Element:
    nx, ny, nz = grid.cells
    element = ET.Element("Grid", Name=f"fields_{int(step):09d}", GridType="Uniform")
    ET.SubElement(element, "Time", Value=repr(float(time)))
    ET.SubElement(
        element, "Topology", TopologyType="3DCoRectMesh", Dimensions=f"{nz + 1} {ny + 1} {nx + 1}"
    )
    geo = ET.SubElement(element, "Geometry", GeometryType="ORIGIN_DXDYDZ")
    for label, values in (("Origin", (0.0, 0.0, 0.0)), ("Spacing", grid.spacing[::-1])):
        item = ET.SubElement(
            geo,
            "DataItem",
            Name=label,
            Dimensions="3",
            NumberType="Float",
            Precision="8",
            Format="XML",
        )
        item.text = " ".join(repr(float(v)) for v in values)
    for name, (arr, kind) in fields.items():
        attr = ET.SubElement(element, "Attribute", Name=name, AttributeType=kind, Center="Cell")
        number, precision = number_type(arr.dtype)
        item = ET.SubElement(
            attr,
            "DataItem",
            Dimensions=" ".join(str(d) for d in arr.shape),
            NumberType=number,
            Precision=str(precision),
            Format="HDF",
        )
        item.text = f"{h5_name}:/{GROUP}/{name}"
    return element


def write_fields(
    path_h5: Path, grid, time: float, step: int, fields: dict[str, np.ndarray]
) -> Path:
    """Write cell-centred fields to HDF5 and the XDMF file beside it, atomically.

    Parameters
    ----------
    path_h5 : Path
        The HDF5 file; the XDMF file is the same path with suffix ``.xmf``.
    grid : StaggeredGrid
        The grid the fields live on (their interior cells).
    time : float
        Simulation time [s].
    step : int
        Step number.
    fields : dict
        Name -> (nx, ny, nz) scalar or (nx, ny, nz, 3) vector, written as ``fields/<name>``.

    Returns
    -------
    Path
        The XDMF file.
    """
    path_h5 = Path(path_h5)
    checked = _check_fields(grid, fields)
    with atomic_h5(path_h5) as f:
        write_attributes(f, grid, time, step)
        group = f.create_group(GROUP)
        for name, (arr, _) in checked.items():
            group[name] = arr
    xdmf = path_h5.with_suffix(".xmf")
    root = ET.Element("Xdmf", Version="3.0")
    domain = ET.SubElement(root, "Domain")
    domain.append(_grid_element(grid, path_h5.name, time, step, checked))
    atomic_write_text(xdmf, _xml_text(root))
    return xdmf


def write_attributes(f, grid, time: float, step: int) -> None:
    """The attributes of a snapshot file (module notes) on the open h5py file ``f``."""
    f.attrs["time"] = float(time)
    f.attrs["step"] = int(step)
    f.attrs["lengths"] = np.asarray(grid.lengths, dtype=np.float64)
    f.attrs["cells"] = np.asarray(grid.cells, dtype=np.int64)
    f.attrs["spacing"] = np.asarray(grid.spacing, dtype=np.float64)


def read_fields(path_h5: Path) -> dict:
    """Read a file of :func:`write_fields`.

    Returns
    -------
    dict
        ``time`` (float), ``step`` (int), ``lengths``, ``cells``, ``spacing`` (tuples) and
        ``fields``: name -> ndarray indexed ``[i, j, k]`` (the file's z-slowest arrays
        transposed back).
    """
    import h5py

    with h5py.File(Path(path_h5), "r") as f:
        return {
            "time": float(f.attrs["time"]),
            "step": int(f.attrs["step"]),
            "lengths": tuple(float(v) for v in f.attrs["lengths"]),
            "cells": tuple(int(v) for v in f.attrs["cells"]),
            "spacing": tuple(float(v) for v in f.attrs["spacing"]),
            "fields": {name: _unstore(ds[()]) for name, ds in f[GROUP].items()},
        }


def _unstore(arr: np.ndarray) -> np.ndarray:
    """A stored (z, y, x[, 3]) array as (x, y, z[, 3])."""
    return arr.transpose((2, 1, 0) if arr.ndim == 3 else (2, 1, 0, 3))


def _collection_grids(path: Path) -> list[ET.Element]:
    """The snapshot Grid elements of an existing collection file (none if absent or bad)."""
    if not path.is_file():
        return []
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError:
        return []
    collection = root.find("Domain/Grid")
    return [] if collection is None else list(collection.findall("Grid"))


def _grid_time(element: ET.Element) -> float:
    node = element.find("Time")
    return float(node.get("Value")) if node is not None else float("inf")


def write_flow_snapshot(
    directory: Path,
    grid,
    vel: np.ndarray,
    p: np.ndarray,
    time: float,
    step: int,
    solid_fraction: np.ndarray | None = None,
) -> Path:
    """Write one flow snapshot and add it to the time series of its grid (module notes).

    Parameters
    ----------
    directory : Path
        Where ``fields_{step:09d}.h5`` / ``.xmf``, the series ``fields_{nx}x{ny}x{nz}.xmf``
        and ``fields.xmf`` go (created if needed).
    grid : StaggeredGrid
        The grid.
    vel : ndarray
        Staggered velocity (3, nx+2, ny+2, nz+2), written as the cell-centred vector ``u``
        (:func:`cell_centred_velocity`).
    p : ndarray
        Pressure with ghosts (nx+2, ny+2, nz+2); its interior is written as ``p``.
    time : float
        Simulation time [s].
    step : int
        Step number.
    solid_fraction : ndarray, optional
        Solid volume fraction with ghosts (nx+2, ny+2, nz+2); its interior is written as
        ``solid_fraction``.

    Returns
    -------
    Path
        The snapshot's XDMF file.
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    interior = (slice(1, -1),) * 3
    p = np.asarray(p)
    if p.shape != tuple(grid.shape):
        raise ValueError(f"pressure shape {p.shape}, expected {grid.shape}")
    fields = {
        "u": np.moveaxis(cell_centred_velocity(grid, vel), 0, -1),
        "p": p[interior],
    }
    if solid_fraction is not None:
        solid_fraction = np.asarray(solid_fraction)
        if solid_fraction.shape != tuple(grid.shape):
            raise ValueError(f"solid_fraction shape {solid_fraction.shape}, expected {grid.shape}")
        fields["solid_fraction"] = solid_fraction[interior]
    h5 = directory / f"fields_{int(step):09d}.h5"
    xdmf = write_fields(h5, grid, time, step, fields)

    new = ET.parse(xdmf).getroot().find("Domain/Grid")
    _update_series(directory, new)
    return xdmf


def _grid_cells(element: ET.Element) -> tuple[int, int, int]:
    """(nx, ny, nz) of a snapshot Grid element (its topology lists nodes as z y x)."""
    nz, ny, nx = (int(v) - 1 for v in element.find("Topology").get("Dimensions").split())
    return nx, ny, nz


def _write_series(path: Path, grids: list[ET.Element]) -> None:
    root = ET.Element("Xdmf", Version="3.0")
    domain = ET.SubElement(root, "Domain")
    collection = ET.SubElement(
        domain, "Grid", Name="fields", GridType="Collection", CollectionType="Temporal"
    )
    collection.extend(grids)
    atomic_write_text(path, _xml_text(root))


def _update_series(directory: Path, new: ET.Element) -> None:
    """Add snapshot ``new`` to the series of its grid and rewrite ``fields.xmf`` as the
    finest grid's series. The entries of every series file and of ``fields.xmf`` are
    gathered first, so a ``fields.xmf`` of an older version that mixes grids is split."""
    by_name: dict[str, ET.Element] = {}
    series_files = sorted(f for f in directory.glob("fields_*.xmf") if _SERIES.fullmatch(f.name))
    sources = [directory / COLLECTION, *series_files]
    for source in sources:
        for g in _collection_grids(source):
            by_name.setdefault(g.get("Name"), g)
    by_name[new.get("Name")] = new
    series: dict[tuple[int, int, int], list[ET.Element]] = {}
    for g in by_name.values():
        series.setdefault(_grid_cells(g), []).append(g)
    for grids in series.values():
        grids.sort(key=_grid_time)
    cells = _grid_cells(new)
    for grid_cells, grids in series.items():  # a few grids: all rewritten (and migrated)
        _write_series(directory / series_name(grid_cells), grids)
    # the finest grid; of equal ones, the one written last
    finest = max(series, key=lambda c: (c[0] * c[1] * c[2], c == cells))
    _write_series(directory / COLLECTION, series[finest])
