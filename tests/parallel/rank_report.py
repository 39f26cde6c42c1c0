"""The end of every check script here: rank 0 prints every rank's failures, or one line
saying all is well; the exit code is 1 on rank 0 if anything failed."""

from __future__ import annotations


def report(comm, failures: list[str], ok: str) -> int:
    """Gather ``failures`` to rank 0 and print them there, or ``ok`` if there are none."""
    everyone = comm.gather(failures, root=0)
    if comm.Get_rank() != 0:
        return 0
    lines = [line for per_rank in everyone for line in per_rank]
    print("\n".join(lines) if lines else ok)
    return 1 if lines else 0


def run(main, *args) -> int:
    """``main(*args)``; an exception on any rank prints its traceback and aborts every
    rank (the others would wait for it in a collective until the test's timeout)."""
    import traceback

    from mpi4py import MPI

    try:
        return main(*args)
    except Exception:
        traceback.print_exc()
        MPI.COMM_WORLD.Abort(1)
        return 1


def wait(comm) -> None:
    """A barrier that sleeps while it waits (MPI's own spins, and would take the cores
    from a rank that works or compiles meanwhile)."""
    import time

    request = comm.Ibarrier()
    while not request.Test():
        time.sleep(0.01)
