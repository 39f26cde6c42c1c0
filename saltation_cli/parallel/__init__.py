"""Distributed runs: the process grid, and (with mpi4py) the communication."""
