"""The sphere bed: statistics against analytic values, XDMF output, import, the generator."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from types import SimpleNamespace

import h5py
import numpy as np
import pytest

from saltation_cli.bed.build import build_bed, worst_overlap
from saltation_cli.bed.generator import generate_bed, rain
from saltation_cli.bed.mobility import mobility_mask
from saltation_cli.bed.sphere_file import SphereSet, read_sphere_file
from saltation_cli.bed.statistics import bed_statistics, coordination, slab_volumes
from saltation_cli.config.particles import AllFixed, AllMobile, ByFlag, FixedBelow
from saltation_cli.config.resolve import load_case
from saltation_cli.grid import FREE_SLIP, NO_SLIP, PERIODIC
from saltation_cli.io.particles_xdmf import write_points_xdmf, write_spheres_h5, write_spheres_xdmf

from ..conftest import CASES

D = 1.0e-3
CHANNEL = (PERIODIC, PERIODIC, NO_SLIP, FREE_SLIP, PERIODIC, PERIODIC)


# -- statistics ---------------------------------------------------------------------------
def test_single_sphere_slab_volumes_sum_to_its_volume():
    edges = np.linspace(-0.3e-3, 1.4e-3, 18)  # the sphere spans [0, 1 mm] inside
    vol = slab_volumes(np.array([0.5e-3]), np.array([0.5e-3]), edges)[0]
    assert vol.sum() == pytest.approx(math.pi * D**3 / 6, rel=1e-12)
    assert np.all(vol >= 0)
    half = slab_volumes(np.array([0.5e-3]), np.array([0.5e-3]), np.array([0.0, 0.5e-3, 1e-3]))
    np.testing.assert_allclose(half[0], [math.pi * D**3 / 12] * 2, rtol=1e-12)


def test_square_monolayer_profile_is_the_analytic_one():
    """n x n touching spheres on the wall: phi(y) = N pi (R^2 - (y - R)^2) / A exactly."""
    n = 5
    g = (np.arange(n) + 0.5) * D
    x, z = np.meshgrid(g, g, indexing="ij")
    pos = np.stack([x.ravel(), np.full(n * n, 0.5 * D), z.ravel()], axis=1)
    lengths = (n * D, 3 * D, n * D)
    st = bed_statistics(SphereSet(pos, np.full(n * n, D)), lengths)
    edges, phi = st["bin_edges"], st["solid_fraction"]
    assert len(phi) == 10 and edges[-1] == pytest.approx(D)
    area = n * n * D * D
    assert (phi * np.diff(edges)).sum() == pytest.approx(n * n * math.pi * D**3 / 6 / area)
    # bin means of the analytic profile (Simpson's rule is exact for a quadratic)
    a, b = edges[:-1], edges[1:]
    r = 0.5 * D

    def f(y):
        return n * n * math.pi * (r * r - (y - r) ** 2) / area

    analytic = (f(a) + 4 * f(0.5 * (a + b)) + f(b)) / 6
    np.testing.assert_allclose(phi, analytic, rtol=1e-10)
    assert phi.max() == pytest.approx(math.pi / 4 * (1 - 0.04 / 3))  # the slabs at the equator
    assert st["coordination"] == pytest.approx(4.0)  # square lattice, periodic
    assert st["wall_contacts"] == n * n


def test_simple_cubic_lattice_has_coordination_six_with_periodic_wrap():
    """4 x 3 x 4 touching spheres between the walls y = 0 and y = 3 D; x and z wrap."""
    nx, ny, nz = 4, 3, 4
    grid = np.stack(np.meshgrid(*(np.arange(m) for m in (nx, ny, nz)), indexing="ij"), -1)
    pos = (grid.reshape(-1, 3) + 0.5) * D
    pos *= 1.0 + 1e-3  # slightly apart: within the 2 % contact tolerance
    lengths = (nx * D * (1 + 1e-3), ny * D * (1 + 1e-3), nz * D * (1 + 1e-3))
    radius = np.full(len(pos), 0.5 * D)
    spheres, walls = coordination(pos, radius, lengths)
    interior = np.isclose(pos[:, 1], 1.5 * D * (1 + 1e-3))
    assert np.all(spheres[interior] == 6)
    assert np.all(spheres[~interior] == 5) and np.all(walls[~interior] == 1)
    st = bed_statistics(SphereSet(pos, 2 * radius), lengths)
    assert st["coordination_with_walls"] == pytest.approx(6.0)
    assert st["coordination"] == pytest.approx(6.0 - 2.0 / 3.0)
    assert st["contacts"] == 3 * nx * ny * nz - nx * nz
    # shifted by half a box along x: the same contacts through the periodic faces
    shifted = pos.copy()
    shifted[:, 0] = np.mod(shifted[:, 0] + 0.5 * lengths[0] + 0.1 * D, lengths[0])
    again, _ = coordination(shifted, radius, lengths)
    np.testing.assert_array_equal(again, spheres)
    # apart by more than 2 %: no contact
    sparse, _ = coordination(pos * 1.03, radius, np.asarray(lengths) * 1.03)
    assert sparse.sum() == 0


def test_fixed_split_in_statistics():
    pos = np.array([[0.5, 0.5, 0.5], [1.5, 0.5, 0.5], [1.0, 1.3, 0.5]]) * D
    st = bed_statistics(SphereSet(pos, np.full(3, D)), (2 * D, 3 * D, 1 * D), fixed=pos[:, 1] < D)
    assert (st["fixed"], st["mobile"]) == (2, 1)
    assert st["fixed_top"] == pytest.approx(D)


# -- output -------------------------------------------------------------------------------
def test_xdmf_is_valid_xml_and_names_the_hdf5_datasets(tmp_path):
    rng = np.random.default_rng(3)
    n = 7
    spheres = SphereSet(rng.random((n, 3)) * 0.01, np.full(n, D), rng.random(n) > 0.5)
    h5 = tmp_path / "bed.h5"
    xdmf = write_spheres_xdmf(h5, spheres, extra={"velocity": rng.random((n, 3))})
    assert xdmf == tmp_path / "bed.xdmf" and not list(tmp_path.glob(".*tmp"))
    root = ET.parse(xdmf).getroot()
    assert root.tag == "Xdmf" and root.get("Version") == "3.0"
    topo = root.find("Domain/Grid/Topology")
    assert topo.get("TopologyType") == "Polyvertex" and topo.get("NumberOfElements") == str(n)
    assert root.find("Domain/Grid/Geometry").get("GeometryType") == "XYZ"
    kinds = {a.get("Name"): a.get("AttributeType") for a in root.iter("Attribute")}
    assert kinds == {"diameter": "Scalar", "ids": "Scalar", "fixed": "Scalar", "velocity": "Vector"}
    with h5py.File(h5, "r") as f:
        for item in root.iter("DataItem"):
            name, dataset = item.text.split(":", 1)
            assert name == "bed.h5"
            assert dataset.lstrip("/") in f
            dims = tuple(int(v) for v in item.get("Dimensions").split())
            assert f[dataset].shape == dims
            assert int(item.get("Precision")) == f[dataset].dtype.itemsize
    back = read_sphere_file(h5)
    np.testing.assert_array_equal(back.position, spheres.position)
    np.testing.assert_array_equal(back.fixed, spheres.fixed)


def test_write_points_xdmf_rejects_unknown_attribute_types(tmp_path):
    attrs = write_spheres_h5(tmp_path / "b.h5", SphereSet(np.zeros((2, 3)), np.ones(2)))
    assert attrs["diameter"] == ("spheres/diameter", "Scalar")
    with pytest.raises(ValueError, match="Scalar"):
        write_points_xdmf(tmp_path / "b.xdmf", "b.h5", 2, {"d": ("spheres/diameter", "Tensor")})
    write_points_xdmf(tmp_path / "b.xdmf", "b.h5", 2, attrs, time=0.5)
    assert ET.parse(tmp_path / "b.xdmf").getroot().find("Domain/Grid/Time").get("Value") == "0.5"


# -- import and mobility ------------------------------------------------------------------
def test_paper_bed_imported_with_its_mobility_rule():
    rc = load_case(CASES / "paper.toml")
    spheres, fixed = build_bed(rc)
    assert len(spheres) == 6355
    top = float((spheres.position[:, 1] + spheres.diameter / 2).max())
    assert top == pytest.approx(0.003, abs=2e-6)
    assert int(fixed.sum()) == 2137
    np.testing.assert_array_equal(spheres.fixed, fixed)


def test_mobility_rules():
    pos = np.array([[0, 0.4, 0], [0, 1.2, 0], [0, 2.0, 0]]) * D
    s = SphereSet(pos, np.full(3, D), np.array([True, False, True]))
    np.testing.assert_array_equal(mobility_mask(FixedBelow(height=1e-3), s), [1, 0, 0])
    np.testing.assert_array_equal(mobility_mask(AllFixed(), s), [1, 1, 1])
    np.testing.assert_array_equal(mobility_mask(AllMobile(), s), [0, 0, 0])
    np.testing.assert_array_equal(mobility_mask(ByFlag(), s), [1, 0, 1])
    with pytest.raises(ValueError, match="flag"):
        mobility_mask(ByFlag(), SphereSet(pos, np.full(3, D)))


# -- the generator ------------------------------------------------------------------------
def test_rain_places_spheres_without_overlap_reproducibly():
    lengths = (6 * D, 4 * D, 4 * D)
    a, top = rain(120, D, lengths, (True, False, True), np.random.default_rng(5))
    b, _ = rain(120, D, lengths, (True, False, True), np.random.default_rng(5))
    c, _ = rain(120, D, lengths, (True, False, True), np.random.default_rng(6))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    tall = (lengths[0], top + D, lengths[2])  # the rain column rises above the box
    pair, wall = worst_overlap(SphereSet(a, np.full(120, D)), tall, (True, False, True))
    assert pair <= 0.0 and wall <= 0.0
    assert a[:, 1].min() > 0.5 * D and a[:, 1].max() + 0.5 * D <= top + 1e-12


def _case_text(count: int, crest: float, seed: int) -> str:
    return f"""
[case]
name = "gen"
[domain]
lengths = [0.006, 0.004, 0.004]
[grid]
cells = [96, 64, 64]
[fluid]
density = 1000.0
kinematic_viscosity = 1.0e-6
[forcing]
body_force = [1.0, 0.0, 0.0]
[gravity]
acceleration = [0.0, -69.8, 0.0]
[particles.material]
density = 2650.0
diameter = 0.001
[particles.source]
kind = "generator"
count = {count}
crest_height = {crest}
[particles.mobility]
rule = "fixed_below"
height = 0.001
[numerics]
dt = 1.0e-5
[[phases]]
kind = "bed"
[[phases]]
kind = "simulate"
duration = 1.0e-3
[run]
seed = {seed}
"""


def test_generator_meets_its_targets_and_is_reproducible(tmp_path):
    """A 6 D x 4 D box, 40 spheres, k = 2 D: count or crest met, no overlap, inside the
    box, the same seed gives the same bed bit for bit, another seed another bed."""
    count, crest = 40, 2.0e-3
    path = tmp_path / "gen.toml"
    path.write_text(_case_text(count, crest, 11), encoding="utf-8")
    rc = load_case(path)
    stages: list[str] = []
    spheres, fixed = build_bed(rc, progress=lambda s, f: stages.append(s))
    assert [s for i, s in enumerate(stages) if i == 0 or stages[i - 1] != s] == [
        "rain", "settle", "water-work", "re-settle"
    ]  # fmt: skip
    n, k = len(spheres), float((spheres.position[:, 1] + 0.5 * D).max())
    assert n >= count and (n == count or k <= crest)
    assert abs(k - crest) <= 0.2 * D
    lengths = np.array(rc.case.domain.lengths)
    pair, wall = worst_overlap(spheres, lengths, (True, False, True))
    assert pair <= 0.02 and wall <= 0.02
    assert np.all((spheres.position >= 0) & (spheres.position < lengths))
    assert np.all(spheres.position[:, 1] + 0.5 * D <= lengths[1])
    np.testing.assert_array_equal(fixed, spheres.position[:, 1] < 1e-3)
    assert fixed.any() and not fixed.all()
    mat = rc.case.particles.material
    source = rc.case.particles.source
    again = generate_bed(lengths, CHANNEL, mat, source, 11, 69.8)
    np.testing.assert_array_equal(again.position, spheres.position)
    np.testing.assert_array_equal(again.diameter, spheres.diameter)
    other = generate_bed(lengths, CHANNEL, mat, source, 12, 69.8)
    assert len(other) != n or not np.array_equal(other.position, spheres.position)


def test_generator_rejects_bad_input():
    mat = SimpleNamespace(diameter=D, density=2650.0)
    src = SimpleNamespace(
        count=10, crest_height=0.0036, deposit_count=None, settle_energy_tolerance=1e-6
    )
    with pytest.raises(ValueError, match="does not fit"):
        generate_bed((0.004, 0.004, 0.004), CHANNEL, mat, src, 1)
    with pytest.raises(ValueError, match="periodic"):
        generate_bed((0.004, 0.004, 0.004), (PERIODIC,) * 6, mat, src, 1)
