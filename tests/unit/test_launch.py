"""What the MPI launchers' environment tells a process, read without importing MPI."""

from __future__ import annotations

import pytest

from saltation_cli.parallel.launch import launched_ranks, ranks_on_this_node, threads_per_rank

LAUNCHER_VARIABLES = (
    "PMI_SIZE",
    "OMPI_COMM_WORLD_SIZE",
    "PMIX_SIZE",
    "MPI_LOCALNRANKS",
    "OMPI_COMM_WORLD_LOCAL_SIZE",
)


@pytest.fixture
def no_launcher(monkeypatch):
    for name in LAUNCHER_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    return monkeypatch


def test_without_a_launcher_there_is_one_rank_with_every_core(no_launcher):
    assert launched_ranks() == 1
    assert ranks_on_this_node() == 1
    assert threads_per_rank(8) == 8


@pytest.mark.parametrize(
    ("env", "ranks", "local", "threads"),
    [
        ({"PMI_SIZE": "4", "MPI_LOCALNRANKS": "2"}, 4, 2, 4),  # MPICH, two nodes
        ({"OMPI_COMM_WORLD_SIZE": "3"}, 3, 3, 2),  # Open MPI, no local size: all here
        ({"PMI_SIZE": "16", "MPI_LOCALNRANKS": "16"}, 16, 16, 1),  # more ranks than cores
        ({"PMI_SIZE": "garbage"}, 1, 1, 8),
    ],
)
def test_a_launchers_ranks_share_the_cores(no_launcher, env, ranks, local, threads):
    for name, value in env.items():
        no_launcher.setenv(name, value)
    assert launched_ranks() == ranks
    assert ranks_on_this_node() == local
    assert threads_per_rank(8) == threads


@pytest.mark.parametrize("command", [["run"], ["restart", "somewhere"]])
def test_run_and_restart_on_ranks_without_mpi4py_stop_before_writing(
    no_launcher, tmp_path, monkeypatch, command
):
    """Started by a launcher on 2 ranks where mpi4py cannot be imported: exit 2 with the
    extra to install, nothing written (the runs on ranks: tests/parallel/test_run_mpi.py)."""
    import sys

    from typer.testing import CliRunner

    from saltation_cli.cli import app

    no_launcher.setenv("PMI_SIZE", "2")
    no_launcher.setenv("PMI_RANK", "0")
    no_launcher.chdir(tmp_path)
    monkeypatch.setitem(sys.modules, "mpi4py", None)  # import fails
    result = CliRunner().invoke(app, command)
    assert result.exit_code == 2
    assert "mpi4py is not installed" in result.output and "[mpi]" in result.output
    assert list(tmp_path.iterdir()) == []  # nothing written
