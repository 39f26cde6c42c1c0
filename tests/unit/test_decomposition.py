"""The process grid of a distributed run (parallel/decomposition.py) and `validate --ranks`."""

from __future__ import annotations

import itertools
import json
import math

import pytest
from typer.testing import CliRunner

from saltation_cli.cli import app
from saltation_cli.parallel.decomposition import (
    Decomposition,
    DecompositionError,
    decomposition_for,
    process_grid,
    split,
)
from tests.conftest import CASES

runner = CliRunner()


@pytest.mark.parametrize(("n", "p"), [(10, 3), (64, 4), (7, 7), (960, 15), (5, 1)])
def test_split_is_contiguous_and_as_even_as_it_goes(n, p):
    blocks = split(n, p)
    assert [o for o, _ in blocks] == [sum(c for _, c in blocks[:k]) for k in range(p)]
    counts = [c for _, c in blocks]
    assert sum(counts) == n and max(counts) - min(counts) <= 1
    assert counts == sorted(counts, reverse=True)  # the longer blocks first


@pytest.mark.parametrize("grid", [(1, 1), (2, 1), (1, 2), (2, 2), (3, 5)])
def test_the_blocks_tile_the_grid_once(grid):
    cells = (23, 9, 17)
    d = Decomposition(cells, *grid)
    seen = set()
    for rank in range(d.ranks):
        (ox, oy, oz), (nx, ny, nz) = d.block(rank)
        assert (oy, ny) == (0, cells[1])  # y whole on every rank
        assert d.coords(rank) == divmod(rank, grid[1])
        cells_of = set(itertools.product(range(ox, ox + nx), range(oz, oz + nz)))
        assert not cells_of & seen
        seen |= cells_of
    assert seen == set(itertools.product(range(cells[0]), range(cells[2])))
    assert d.largest_block() == tuple(
        max(d.block(r)[1][a] for r in range(d.ranks)) for a in range(3)
    )


@pytest.mark.parametrize(
    ("cells", "ranks"),
    [((960, 160, 640), 150), ((960, 160, 640), 600), ((256, 128, 128), 4), ((64, 48, 48), 2)],
)
def test_the_default_process_grid_has_the_least_halo_surface(cells, ranks):
    d = process_grid(cells, ranks)
    assert d.ranks == ranks
    d.check(ghosts=2)
    surfaces = [
        Decomposition(cells, px, ranks // px).halo_cells(2)
        for px in range(1, ranks + 1)
        if ranks % px == 0 and px <= cells[0] and ranks // px <= cells[2]
    ]
    assert d.halo_cells(2) <= min(surfaces) * (1 + 1e-12)


def test_the_papers_case_on_150_ranks_is_15_by_10():
    """960 x 640 over 150 ranks: blocks of 64 x 160 x 64, as square as the factors allow."""
    d = process_grid((960, 160, 640), 150)
    assert d.grid == (15, 10) and d.largest_block() == (64, 160, 64)


def test_process_grids_that_do_not_fit_are_refused_naming_the_key():
    with pytest.raises(DecompositionError, match=r"run.decomposition: \[3, 2\] is 6 ranks"):
        decomposition_for((64, 32, 64), 4, (3, 2), ghosts=2)
    with pytest.raises(DecompositionError, match="fewer than the 2 ghost layers"):
        decomposition_for((64, 32, 6), 4, (1, 4), ghosts=2)
    with pytest.raises(DecompositionError, match="pencils split y"):
        decomposition_for((64, 2, 64), 4, (1, 4), ghosts=1)
    with pytest.raises(DecompositionError, match="3 Fourier modes of z over pz = 4"):
        decomposition_for((64, 32, 4), 4, (1, 4), ghosts=1)
    with pytest.raises(DecompositionError, match="do not fit"):
        process_grid((4, 4, 4), 7)


def test_validate_with_ranks_prints_the_decomposition():
    result = runner.invoke(app, ["validate", str(CASES / "paper.toml"), "--ranks", "150"])
    assert result.exit_code == 0, result.output
    assert "15 x 10" in result.output and "64 x 160 x 64" in result.output
    result = runner.invoke(app, ["validate", str(CASES / "paper.toml"), "--ranks", "150", "--json"])
    par = json.loads(result.stdout)["derived"]["parallel"]
    assert par["process_grid"] == [15, 10] and par["cells_per_rank"] == 64 * 160 * 64
    whole = json.loads(runner.invoke(app, ["validate", str(CASES / "paper.toml"), "--json"]).stdout)
    assert par["wall_hours_ideal"] == pytest.approx(whole["derived"]["cost_core_hours"] / 150)
    assert 0 < par["memory_bytes_per_rank"] < whole["derived"]["memory_bytes"] / 100


def test_validate_with_ranks_counts_the_paper_beds_spheres_per_rank():
    """The paper's bed, its 6355 centres counted per block of the 15 x 10 process grid:
    every rank gets spheres, the most loaded some 10 % above the mean (a bed fills every
    column alike), and its markers follow."""
    import numpy as np

    from saltation_cli.config.resolve import load_case
    from saltation_cli.parallel.decomposition import Decomposition
    from saltation_cli.parallel.particle_exchange import owners

    result = runner.invoke(app, ["validate", str(CASES / "paper.toml"), "--ranks", "150", "--json"])
    derived = json.loads(result.stdout)["derived"]
    spheres = derived["parallel"]["spheres_per_rank"]
    rc = load_case(CASES / "paper.toml")
    d = Decomposition(rc.dns_cells, 15, 10)
    count = np.bincount(
        owners(rc.spheres.position, d, rc.case.domain.lengths, (True, False, True)), minlength=150
    )
    assert count.sum() == derived["particles"]["total"] == 6355
    assert (spheres["min"], spheres["max"]) == (count.min(), count.max())
    assert spheres["min"] > 0 and 1.0 < spheres["imbalance"] < 1.3 and not spheres["estimate"]
    per = derived["markers_per_sphere"]
    assert derived["parallel"]["markers_per_rank"] == per * spheres["max"]


def test_validate_refuses_a_decomposition_that_does_not_match_the_ranks(make_case):
    case = make_case(("[numerics]", "[run]\ndecomposition = [3, 1]\n\n[numerics]"))
    result = runner.invoke(app, ["validate", str(case), "--ranks", "4", "--json"])
    assert result.exit_code == 2
    errors = json.loads(result.stdout)["errors"]
    assert errors[0]["path"] == "run.decomposition" and "4" in errors[0]["message"]
    assert runner.invoke(app, ["validate", str(case), "--ranks", "3"]).exit_code == 0
    bad = make_case(("[numerics]", "[run]\ndecomposition = [0, 1]\n\n[numerics]"))
    errs = json.loads(runner.invoke(app, ["validate", str(bad), "--json"]).stdout)["errors"]
    assert errs[0]["path"].startswith("run.decomposition")


def test_a_run_refuses_a_decomposition_of_more_than_one_rank(make_case, tmp_path):
    case = make_case(("[numerics]", "[run]\ndecomposition = [2, 1]\n\n[numerics]"))
    result = runner.invoke(app, ["run", str(case), "-o", str(tmp_path / "run")])
    assert result.exit_code == 2
    assert "run.decomposition" in result.output and "one process" in result.output
    assert not (tmp_path / "run").exists()  # nothing written


def test_one_process_never_imports_mpi():
    """A serial install works without MPI: planning a distributed run imports no mpi4py."""
    import subprocess
    import sys

    args = ["validate", str(CASES / "paper.toml"), "--ranks", "4"]
    code = (
        "import sys; from typer.testing import CliRunner; from saltation_cli.cli import app;"
        f" r = CliRunner().invoke(app, {args!r});"
        " assert r.exit_code == 0, r.output; assert 'mpi4py' not in sys.modules; print('ok')"
    )

    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.stdout.strip() == "ok", done.stderr


class _Ranks:
    """A stand-in communicator whose ranks hold ``values`` (allgather only)."""

    def __init__(self, values):
        self.values = values

    def allgather(self, value):
        return list(self.values)


@pytest.mark.parametrize("values", [[float("nan"), 1.0, 2.0], [1.0, float("nan"), 2.0]])
def test_a_nan_on_any_rank_reaches_every_rank(values):
    from saltation_cli.domain import Domain
    from saltation_cli.grid import PERIODIC, StaggeredGrid

    grid = StaggeredGrid((4, 4, 4), (1.0, 1.0, 1.0), (PERIODIC,) * 6)
    dom = Domain(grid, comm=_Ranks(values))
    assert math.isnan(dom.max_over_ranks(1.0))  # a blow-up on one rank stops all
    assert math.isnan(dom.sum_over_ranks(1.0))
    assert Domain(grid, comm=_Ranks([1.0, 3.0, 2.0])).max_over_ranks(1.0) == 3.0
    assert Domain(grid, comm=_Ranks([0.1] * 10)).sum_over_ranks(0.1) == 1.0  # fsum: exact


def test_validate_refuses_blocks_narrower_than_a_spheres_reach():
    """The spheres' messages go to the neighbour blocks only: the paper's case on 600
    ranks (30 x 20, blocks of 2 mm) is fine; on 2400 (60 x 40, blocks of 1 mm) a sphere's
    contact range (D + 0.1 D = 1.1 mm) spans more than a block, an error with the key."""
    assert (
        runner.invoke(app, ["validate", str(CASES / "paper.toml"), "--ranks", "600"]).exit_code == 0
    )
    result = runner.invoke(
        app, ["validate", str(CASES / "paper.toml"), "--ranks", "2400", "--json"]
    )
    assert result.exit_code == 2
    errors = json.loads(result.stdout)["errors"]
    assert errors[0]["path"] == "run.decomposition"
    assert "60 blocks along x are 1 mm wide" in errors[0]["message"]
