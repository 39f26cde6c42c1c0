"""Read XDMF time series back through VTK's own XDMF reader (ParaView's default
``XDMFReader``, ``vtkXdmfReader`` of the ``vtk`` package), for the tests.

``vtk`` is a test dependency (``pip install ".[test]"``); where it cannot be imported the
tests that need it are skipped with the reason.
"""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest


def xdmf_reader():
    """``vtkXdmfReader`` and ``vtk_to_numpy``, or a pytest skip saying why not."""
    try:
        from vtkmodules.util.numpy_support import vtk_to_numpy
        from vtkmodules.vtkIOXdmf2 import vtkXdmfReader
    except ImportError as exc:  # pragma: no cover - vtk is in the test extra
        pytest.skip(f"the vtk package (its XDMF reader) cannot be imported: {exc}")
    return vtkXdmfReader, vtk_to_numpy


def read_series(path: Path) -> list[dict]:
    """Every time step of an XDMF file as VTK reads it: time, cell and point counts,
    bounds, the cell and point arrays (numpy, VTK's x-fastest order) and, for point sets,
    the point coordinates."""
    reader_cls, vtk_to_numpy = xdmf_reader()
    from vtkmodules.vtkCommonExecutionModel import vtkStreamingDemandDrivenPipeline as sddp

    reader = reader_cls()
    reader.SetFileName(str(path))
    reader.UpdateInformation()
    info = reader.GetOutputInformation(0)
    times = list(info.Get(sddp.TIME_STEPS())) if info.Has(sddp.TIME_STEPS()) else [None]
    steps = []
    for t in times:
        if t is None:
            reader.Update()
        else:
            reader.UpdateTimeStep(t)
        out = reader.GetOutputDataObject(0)
        cells, points = out.GetCellData(), out.GetPointData()
        steps.append(
            {
                "time": t,
                "cells": out.GetNumberOfCells(),
                "points": out.GetNumberOfPoints(),
                "bounds": np.array(out.GetBounds()),
                "arrays": {
                    cells.GetArrayName(i): vtk_to_numpy(cells.GetArray(i)).copy()
                    for i in range(cells.GetNumberOfArrays())
                },
                "point_arrays": {
                    points.GetArrayName(i): vtk_to_numpy(points.GetArray(i)).copy()
                    for i in range(points.GetNumberOfArrays())
                },
                "coordinates": (
                    vtk_to_numpy(out.GetPoints().GetData()).copy()
                    if hasattr(out, "GetPoints") and out.GetPoints() is not None
                    else None
                ),
            }
        )
    return steps


def check_fields_series(path: Path) -> int:
    """Assert that VTK reads every step of the fields series ``path`` as its HDF5 file
    holds it: cell count, bounds (0..L) and the values of ``u`` and ``p``. Returns the
    number of steps checked."""
    import xml.etree.ElementTree as ET

    grids = ET.parse(path).getroot().findall("Domain/Grid/Grid")
    steps = read_series(path)
    assert len(steps) == len(grids)
    for grid, step in zip(grids, steps, strict=True):
        h5_name = grid.find("Attribute/DataItem").text.strip().split(":", 1)[0]
        with h5py.File(path.parent / h5_name, "r") as f:
            cells = [int(v) for v in f.attrs["cells"]]
            lengths = np.asarray(f.attrs["lengths"], dtype=float)
            if step["time"] is not None:
                assert step["time"] == pytest.approx(float(f.attrs["time"]), rel=1e-12)
            assert step["cells"] == int(np.prod(cells)), h5_name
            expect = np.ravel(np.column_stack([np.zeros(3), lengths]))
            np.testing.assert_allclose(step["bounds"], expect, rtol=1e-12, atol=1e-15)
            for name in ("u", "p"):
                stored = f["fields"][name][()]  # z-slowest: VTK's order when flattened
                got = step["arrays"][name]
                np.testing.assert_array_equal(got.reshape(stored.shape), stored, err_msg=name)
    return len(steps)
