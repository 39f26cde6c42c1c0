"""The software prefetch of kernels/prefetch.py: an x86 prefetch instruction, no change to
any value (the inner-fluid integrals that use it are held to their numpy twin elsewhere)."""

from __future__ import annotations

import platform

import numpy as np
import pytest
from numba import njit

from saltation_cli.kernels.prefetch import prefetch


@njit(cache=False)
def _sum_prefetching(a, ahead):
    s = 0.0
    for i in range(a.shape[0]):
        prefetch(a, i + ahead)  # past the end too: a prefetch never faults
        s += a[i]
    return s


def test_prefetch_changes_no_value_and_emits_the_instruction():
    a = np.random.default_rng(0).standard_normal(10_000)
    for ahead in (0, 64, 20_000):
        assert _sum_prefetching(a, ahead) == sum(a.tolist())
    if platform.machine().lower() not in ("x86_64", "amd64"):
        pytest.skip("the instruction's name is x86's")
    asm = next(iter(_sum_prefetching.inspect_asm().values()))
    assert "prefetcht0" in asm


def test_prefetch_refuses_what_it_cannot_address():
    from numba.core.errors import TypingError

    @njit(cache=False)
    def wrong(a):
        prefetch(a, 0)

    with pytest.raises(TypingError):
        wrong(np.zeros((2, 2)))
