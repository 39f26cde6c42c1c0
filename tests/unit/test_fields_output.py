"""Field snapshots: HDF5 round trip, the XDMF description, cell-centred velocity, atomicity."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import h5py
import numpy as np
import pytest

from saltation_cli.grid import StaggeredGrid
from saltation_cli.io.fields import (
    cell_centred_velocity,
    read_fields,
    series_name,
    write_fields,
    write_flow_snapshot,
)
from tests.vtk_xdmf import check_fields_series

CELLS = (6, 4, 5)
LENGTHS = (1.2, 0.5, 0.75)
CHANNEL = ["periodic", "periodic", "no_slip", "no_slip", "periodic", "periodic"]


def channel() -> StaggeredGrid:
    return StaggeredGrid.from_names(CELLS, LENGTHS, CHANNEL)


def some_fields(seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {
        "p": rng.standard_normal(CELLS),
        "u": rng.standard_normal((*CELLS, 3)),
        "f32": rng.standard_normal(CELLS).astype(np.float32),
        "flag": rng.integers(0, 2, CELLS).astype(bool),
    }


def floats(text: str) -> np.ndarray:
    return np.array([float(v) for v in text.split()])


def ints(text: str) -> tuple[int, ...]:
    return tuple(int(v) for v in text.split())


def test_round_trip(tmp_path):
    grid = channel()
    fields = some_fields()
    xdmf = write_fields(tmp_path / "snap.h5", grid, 0.25, 7, fields)
    assert xdmf == tmp_path / "snap.xmf"
    back = read_fields(tmp_path / "snap.h5")
    assert back["time"] == 0.25
    assert back["step"] == 7
    assert back["cells"] == CELLS
    assert back["lengths"] == LENGTHS
    assert back["spacing"] == grid.spacing
    assert set(back["fields"]) == set(fields)
    for name, value in fields.items():
        got = back["fields"][name]
        expected = value.astype(np.uint8) if value.dtype == bool else value
        assert got.shape == value.shape
        assert got.dtype == expected.dtype
        assert got.tobytes() == expected.tobytes()
    assert back["fields"]["p"].shape == CELLS
    assert back["fields"]["u"].shape == (*CELLS, 3)


def test_bad_shapes_rejected(tmp_path):
    grid = channel()
    with pytest.raises(ValueError, match="expected shape"):
        write_fields(tmp_path / "a.h5", grid, 0.0, 0, {"p": np.zeros(grid.shape)})
    with pytest.raises(ValueError, match="expected shape"):
        write_fields(tmp_path / "a.h5", grid, 0.0, 0, {"u": np.zeros((3, *CELLS))})
    assert list(tmp_path.iterdir()) == []


def check_grid_element(element: ET.Element, directory, grid, time: float) -> set[str]:
    """Check one Uniform grid against the grid and its HDF5 file; return its attributes."""
    nx, ny, nz = grid.cells
    assert element.get("GridType") == "Uniform"
    assert float(element.find("Time").get("Value")) == time
    topo = element.find("Topology")
    assert topo.get("TopologyType") == "3DCoRectMesh"
    nodes = ints(topo.get("Dimensions"))
    assert nodes == (nz + 1, ny + 1, nx + 1)  # XDMF order: slowest (z) first
    geo = element.find("Geometry")
    assert geo.get("GeometryType") == "ORIGIN_DXDYDZ"
    items = {item.get("Name"): floats(item.text) for item in geo.findall("DataItem")}
    origin, spacing = items["Origin"], items["Spacing"]
    # Cell centres implied by the description: origin + (i + 1/2) spacing, i < nodes - 1;
    # entry a of the lists is physical axis 2 - a (z, y, x)
    for entry in range(3):
        axis = 2 - entry
        centres = origin[entry] + (np.arange(nodes[entry] - 1) + 0.5) * spacing[entry]
        np.testing.assert_allclose(centres, grid.centres(axis)[1:-1], rtol=1e-15, atol=0)
        # the nodes span the domain
        assert origin[entry] + (nodes[entry] - 1) * spacing[entry] == pytest.approx(
            grid.lengths[axis], rel=1e-14
        )
    names = set()
    for attr in element.findall("Attribute"):
        assert attr.get("Center") == "Cell"
        item = attr.find("DataItem")
        assert item.get("Format") == "HDF"
        dims = ints(item.get("Dimensions"))
        file_name, dataset = item.text.strip().split(":", 1)
        with h5py.File(directory / file_name, "r") as f:
            assert dataset in f
            ds = f[dataset]
            assert ds.shape == dims
            assert int(item.get("Precision")) == ds.dtype.itemsize
        if attr.get("AttributeType") == "Scalar":
            assert dims == (nz, ny, nx)
        else:
            assert attr.get("AttributeType") == "Vector"
            assert dims == (nz, ny, nx, 3)
        names.add(attr.get("Name"))
    return names


def test_xdmf_describes_the_file(tmp_path):
    grid = channel()
    fields = some_fields()
    xdmf = write_fields(tmp_path / "snap.h5", grid, 1.5, 3, fields)
    root = ET.parse(xdmf).getroot()
    assert root.tag == "Xdmf"
    assert root.get("Version") == "3.0"
    grids = root.findall("Domain/Grid")
    assert len(grids) == 1
    assert check_grid_element(grids[0], tmp_path, grid, 1.5) == set(fields)
    kinds = {a.get("Name"): a.get("AttributeType") for a in grids[0].findall("Attribute")}
    assert kinds == {"p": "Scalar", "u": "Vector", "f32": "Scalar", "flag": "Scalar"}


def test_uniform_velocity_stays_uniform():
    periodic = StaggeredGrid.from_names(CELLS, LENGTHS, ["periodic"] * 6)
    vel = periodic.new_velocity()
    vel[0], vel[1], vel[2] = 1.5, -0.25, 2.0
    uc = cell_centred_velocity(periodic, vel)
    assert uc.shape == (3, *CELLS)
    assert uc.dtype == np.float64
    for c, value in enumerate((1.5, -0.25, 2.0)):
        np.testing.assert_array_equal(uc[c], value)
    # a plug flow in the channel: v vanishes on the y walls, u and w are tangential
    grid = channel()
    vel = grid.new_velocity()
    vel[0], vel[2] = 1.5, 2.0
    uc = cell_centred_velocity(grid, vel)
    np.testing.assert_array_equal(uc[0], 1.5)
    np.testing.assert_array_equal(uc[1], 0.0)
    np.testing.assert_array_equal(uc[2], 2.0)


def test_wall_normal_profile_is_averaged_exactly():
    """v = y (Ly - y) vanishes on both walls; the two-face mean of a parabola is exact:
    (f(y - h/2) + f(y + h/2)) / 2 = f(y) - h^2 / 4, including the cells next to a wall."""
    grid = channel()
    h, Ly = grid.spacing[1], grid.lengths[1]
    vel = grid.new_velocity()
    yf = grid.faces_at(1)
    vel[1] = (yf * (Ly - yf))[None, :, None]
    vel[1][:, 0, :] = 123.0  # garbage on the wall faces and ghosts must not matter
    vel[1][:, -2:, :] = -7.0
    before = vel.copy()
    uc = cell_centred_velocity(grid, vel)
    np.testing.assert_array_equal(vel, before)  # input untouched
    yc = grid.centres(1)[1:-1]
    expected = yc * (Ly - yc) - h * h / 4
    np.testing.assert_allclose(uc[1], np.broadcast_to(expected[None, :, None], uc[1].shape))


def test_linear_profile_exact_and_periodic_face_zero():
    grid = channel()
    nx = grid.cells[0]
    vel = grid.new_velocity()
    # u linear in x on faces 1..n-1 of the periodic axis: exact at the centres of cells
    # 2..n-1; cell 1 takes face 0 = face n (periodic copy), whatever the ghost held.
    xf = grid.faces_at(0)
    vel[0] = (0.5 + 2.0 * xf)[:, None, None]
    vel[0][0] = 99.0
    # w linear in y and z transverse variation only: averaging along z keeps it exactly
    yc, zf = grid.centres(1), grid.faces_at(2)
    vel[2] = (1.0 + 3.0 * yc[:, None] + 0.0 * zf[None, :])[None, :, :]
    uc = cell_centred_velocity(grid, vel)
    xc = grid.centres(0)[1:-1]
    np.testing.assert_allclose(
        uc[0][1:-1], np.broadcast_to((0.5 + 2.0 * xc)[1:-1, None, None], uc[0][1:-1].shape)
    )
    np.testing.assert_allclose(uc[0][0], 0.5 * (vel[0][nx] + vel[0][1])[1:-1, 1:-1])
    np.testing.assert_allclose(
        uc[2], np.broadcast_to((1.0 + 3.0 * yc[1:-1])[None, :, None], uc[2].shape)
    )


def test_flow_snapshot_and_collection(tmp_path):
    grid = channel()
    rng = np.random.default_rng(1)
    vel = rng.standard_normal((3, *grid.shape))
    p = rng.standard_normal(grid.shape)
    phi = rng.uniform(0, 1, grid.shape)
    first = write_flow_snapshot(tmp_path, grid, vel, p, 0.5, 10, solid_fraction=phi)
    second = write_flow_snapshot(tmp_path, grid, 0.5 * vel, p, 1.0, 20)
    assert first.name == "fields_000000010.xmf"
    assert second.name == "fields_000000020.xmf"
    back = read_fields(tmp_path / "fields_000000010.h5")
    np.testing.assert_array_equal(back["fields"]["p"], p[1:-1, 1:-1, 1:-1])
    np.testing.assert_array_equal(back["fields"]["solid_fraction"], phi[1:-1, 1:-1, 1:-1])
    np.testing.assert_array_equal(
        back["fields"]["u"], np.moveaxis(cell_centred_velocity(grid, vel), 0, -1)
    )
    assert "solid_fraction" not in read_fields(tmp_path / "fields_000000020.h5")["fields"]

    root = ET.parse(tmp_path / "fields.xmf").getroot()
    collection = root.find("Domain/Grid")
    assert collection.get("GridType") == "Collection"
    assert collection.get("CollectionType") == "Temporal"
    grids = collection.findall("Grid")
    assert [g.get("Name") for g in grids] == ["fields_000000010", "fields_000000020"]
    times = [float(g.find("Time").get("Value")) for g in grids]
    assert times == [0.5, 1.0]
    assert check_grid_element(grids[0], tmp_path, grid, 0.5) == {"u", "p", "solid_fraction"}
    assert check_grid_element(grids[1], tmp_path, grid, 1.0) == {"u", "p"}

    # an earlier time written later sorts first; rewriting a step replaces its entry
    write_flow_snapshot(tmp_path, grid, vel, p, 0.25, 5)
    write_flow_snapshot(tmp_path, grid, vel, p, 1.0, 20)
    grids = ET.parse(tmp_path / "fields.xmf").getroot().findall("Domain/Grid/Grid")
    assert [float(g.find("Time").get("Value")) for g in grids] == [0.25, 0.5, 1.0]
    assert not list(tmp_path.glob("*.tmp")) and not list(tmp_path.glob(".*.tmp"))


def test_failed_write_leaves_previous_snapshot(tmp_path, monkeypatch):
    grid = channel()
    rng = np.random.default_rng(2)
    vel = rng.standard_normal((3, *grid.shape))
    p = rng.standard_normal(grid.shape)
    write_flow_snapshot(tmp_path, grid, vel, p, 0.5, 10)
    assert not list(tmp_path.glob(".*.tmp"))
    names = ("fields_000000010.h5", "fields_000000010.xmf", "fields.xmf", series_name(CELLS))
    before = {name: (tmp_path / name).read_bytes() for name in names}

    real_file = h5py.File

    def failing(*args, **kwargs):
        f = real_file(*args, **kwargs)  # the temporary file exists on disk...
        f.create_dataset("partial", data=np.zeros(3))
        f.close()
        raise OSError("disk full")  # ...when the write fails

    monkeypatch.setattr(h5py, "File", failing)
    with pytest.raises(OSError, match="disk full"):
        write_flow_snapshot(tmp_path, grid, 2.0 * vel, 2.0 * p, 0.5, 10)
    monkeypatch.undo()
    after = {name: (tmp_path / name).read_bytes() for name in names}
    assert after == before
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(names)
    np.testing.assert_array_equal(
        read_fields(tmp_path / "fields_000000010.h5")["fields"]["p"], p[1:-1, 1:-1, 1:-1]
    )


def test_stored_arrays_are_z_slowest_with_x_fastest(tmp_path):
    """The file holds element [k, j, i] = cell (i, j, k): ParaView's X is the physical x."""
    grid = channel()
    nx, ny, nz = grid.cells
    i, j, k = np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij")
    code = (100 * i + 10 * j + k).astype(np.float64)
    write_fields(tmp_path / "c.h5", grid, 0.0, 0, {"code": code})
    with h5py.File(tmp_path / "c.h5", "r") as f:
        stored = f["fields/code"][()]
    assert stored.shape == (nz, ny, nx)
    assert stored[2, 1, 3] == 100 * 3 + 10 * 1 + 2
    np.testing.assert_array_equal(read_fields(tmp_path / "c.h5")["fields"]["code"], code)


def write_two_grids(tmp_path):
    """An LES-like coarse snapshot, then DNS-like fine ones on the same box."""
    coarse = StaggeredGrid.from_names((3, 2, 5), LENGTHS, CHANNEL)
    fine = channel()
    rng = np.random.default_rng(4)
    for grid, time, step in ((coarse, 0.25, 5), (fine, 0.5, 10), (fine, 1.0, 20)):
        vel = rng.standard_normal((3, *grid.shape))
        write_flow_snapshot(tmp_path, grid, vel, rng.standard_normal(grid.shape), time, step)
    return coarse, fine


def test_one_series_per_grid_and_fields_xmf_the_finest(tmp_path):
    coarse, fine = write_two_grids(tmp_path)
    for name, steps in (
        (series_name(coarse.cells), ["fields_000000005"]),
        (series_name(fine.cells), ["fields_000000010", "fields_000000020"]),
        ("fields.xmf", ["fields_000000010", "fields_000000020"]),
    ):
        grids = ET.parse(tmp_path / name).getroot().findall("Domain/Grid/Grid")
        assert [g.get("Name") for g in grids] == steps, name


def test_vtk_reads_every_step_of_every_series_as_stored(tmp_path):
    """VTK's XDMF reader (ParaView's default) kept the first grid's topology for all the
    steps of a series mixing two grids; one grid per series it reads every step right."""
    coarse, fine = write_two_grids(tmp_path)
    assert check_fields_series(tmp_path / series_name(coarse.cells)) == 1
    assert check_fields_series(tmp_path / series_name(fine.cells)) == 2
    assert check_fields_series(tmp_path / "fields.xmf") == 2


def test_a_mixed_series_of_an_older_version_is_split(tmp_path):
    coarse, fine = write_two_grids(tmp_path)
    # the layout before: every snapshot in fields.xmf, no series files
    grids = [
        g
        for name in (series_name(coarse.cells), series_name(fine.cells))
        for g in ET.parse(tmp_path / name).getroot().findall("Domain/Grid/Grid")
    ]
    root = ET.parse(tmp_path / "fields.xmf").getroot()
    collection = root.find("Domain/Grid")
    for g in list(collection):
        collection.remove(g)
    collection.extend(grids)
    ET.ElementTree(root).write(tmp_path / "fields.xmf")
    with pytest.raises(AssertionError):  # VTK reads that layout wrong: the check sees it
        check_fields_series(tmp_path / "fields.xmf")
    for name in (series_name(coarse.cells), series_name(fine.cells)):
        (tmp_path / name).unlink()
    rng = np.random.default_rng(5)
    vel = rng.standard_normal((3, *fine.shape))
    write_flow_snapshot(tmp_path, fine, vel, rng.standard_normal(fine.shape), 1.5, 30)
    names = {
        name: [
            g.get("Name") for g in ET.parse(tmp_path / name).getroot().findall("Domain/Grid/Grid")
        ]
        for name in (series_name(coarse.cells), series_name(fine.cells), "fields.xmf")
    }
    assert names[series_name(coarse.cells)] == ["fields_000000005"]
    expect = ["fields_000000010", "fields_000000020", "fields_000000030"]
    assert names[series_name(fine.cells)] == expect
    assert names["fields.xmf"] == expect
