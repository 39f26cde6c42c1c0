"""Sphere files: text and HDF5, with errors that point at the line."""

from __future__ import annotations

import numpy as np
import pytest

from saltation_cli.bed.sphere_file import (
    SphereFileError,
    SphereSet,
    read_sphere_file,
    write_sphere_hdf5,
)

from ..conftest import CASES


def test_paper_bed_reads_6355_spheres_2137_below_1mm():
    spheres = read_sphere_file(CASES / "beds" / "ji2014_bed_spheres.txt")
    assert len(spheres) == 6355
    assert np.all(spheres.diameter == 0.001)
    assert int((spheres.position[:, 1] < 0.001).sum()) == 2137
    assert spheres.fixed is None
    top = (spheres.position[:, 1] + spheres.diameter / 2).max()
    assert top == pytest.approx(0.3 * 0.01, abs=2e-6)  # crests at k = 0.3 d


def test_comments_blank_lines_and_flags(tmp_path):
    path = tmp_path / "b.txt"
    path.write_text("# header\n\n1 2 3 0.5 1  # fixed\n4 5 6 0.5 0\n")
    s = read_sphere_file(path)
    np.testing.assert_array_equal(s.position, [[1, 2, 3], [4, 5, 6]])
    np.testing.assert_array_equal(s.fixed, [True, False])
    np.testing.assert_array_equal(s.lines, [3, 4])


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("1 2 3 0.5\n1 2 3\n", "b.txt line 2: expected 4 or 5 numbers"),
        ("1 2 3 0.5\n1 2 x 0.5\n", "b.txt line 2: not a number"),
        ("1 2 3 -0.5\n", "b.txt line 1: diameter must be > 0"),
        ("1 2 3 0.5 2\n", "b.txt line 1: fixed flag must be 0 or 1"),
        ("1 2 3 0.5 1\n1 2 3 0.5\n", "b.txt line 2: 4 columns where earlier lines have 5"),
        ("1 2 nan 0.5\n", "b.txt line 1: non-finite value"),
        ("# nothing\n", "no spheres"),
    ],
)
def test_bad_text_files(tmp_path, text, message):
    path = tmp_path / "b.txt"
    path.write_text(text)
    with pytest.raises(SphereFileError, match=message):
        read_sphere_file(path)


def test_hdf5_round_trip(tmp_path):
    rng = np.random.default_rng(1)
    spheres = SphereSet(rng.random((5, 3)), np.full(5, 0.1), rng.random(5) > 0.5)
    write_sphere_hdf5(tmp_path / "b.h5", spheres)
    back = read_sphere_file(tmp_path / "b.h5")
    np.testing.assert_array_equal(back.position, spheres.position)
    np.testing.assert_array_equal(back.diameter, spheres.diameter)
    np.testing.assert_array_equal(back.fixed, spheres.fixed)


def test_hdf5_without_the_datasets(tmp_path):
    import h5py

    with h5py.File(tmp_path / "b.h5", "w") as f:
        f["x"] = np.zeros(3)
    with pytest.raises(SphereFileError, match="needs datasets spheres/position"):
        read_sphere_file(tmp_path / "b.h5")


def test_missing_file(tmp_path):
    with pytest.raises(SphereFileError, match="not found"):
        read_sphere_file(tmp_path / "none.txt")
