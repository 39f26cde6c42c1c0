"""Run a check script of this folder under mpiexec (one numba thread per rank: ranks
oversubscribed on few cores must not also spin thread pools)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

MPIEXEC = shutil.which("mpiexec", path=str(Path(sys.executable).parent)) or shutil.which("mpiexec")


def mpiexec(ranks: int, *command) -> subprocess.CompletedProcess:
    """``mpiexec -n ranks command`` with one numba thread per rank."""
    env = dict(os.environ, NUMBA_NUM_THREADS="1", OMP_NUM_THREADS="1")
    cmd = [MPIEXEC, "-n", str(ranks), *map(str, command)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)


def mpirun(script: str, ranks: int, *args) -> subprocess.CompletedProcess:
    """``mpiexec -n ranks python script args`` (the script beside this file)."""
    return mpiexec(ranks, sys.executable, Path(__file__).with_name(script), *args)
