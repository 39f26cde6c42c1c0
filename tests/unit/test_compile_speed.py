"""The faster equality and hash of numba's compiler flags give numba's own results."""

import itertools

from numba.core.compiler import Flags
from numba.core.cpu_options import ParallelOptions

import saltation_cli.kernels  # noqa: F401 - installs them
from saltation_cli.kernels import compile_speed


def _variants() -> list[Flags]:
    """Flags with options unset, set to their default, and set to other values."""
    out = []
    for nrt, error_model, parallel in itertools.product(
        (None, True, False), (None, "python", "numpy"), (None, False, True)
    ):
        flags = Flags()
        if nrt is not None:
            flags.nrt = nrt
        if error_model is not None:
            flags.error_model = error_model
        if parallel is not None:
            flags.auto_parallel = ParallelOptions(parallel)
        out.append(flags)
    return out


def test_installed_on_import_of_the_kernels():
    assert Flags.__eq__ is compile_speed.flags_equal
    assert Flags.__hash__ is compile_speed.flags_hash


def test_equality_and_hash_are_numbas():
    flags = _variants()
    for a, b in itertools.product(flags, flags):
        assert (a == b) == compile_speed._ORIGINAL_EQ(a, b), (a, b)
        assert (a == b) == (a.values() == b.values())
    assert {hash(f) for f in flags} == {compile_speed._ORIGINAL_HASH(flags[0])}
    # an explicit default equals an unset option; another value does not
    unset, default, other = Flags(), Flags(), Flags()
    default.error_model = unset.error_model
    other.error_model = "numpy" if unset.error_model == "python" else "python"
    assert unset == default and unset != other
    assert {unset: 1}[default] == 1


def test_another_numba_definition_is_left_alone(monkeypatch):
    from numba.core import targetconfig

    cls = targetconfig.TargetConfig
    monkeypatch.setattr(cls, "__eq__", compile_speed._ORIGINAL_EQ)
    monkeypatch.setattr(cls, "__hash__", compile_speed._ORIGINAL_HASH)
    changed = dict(compile_speed._EXPECTED, values="def values(self): return {}")
    monkeypatch.setattr(compile_speed, "_EXPECTED", changed)
    assert not compile_speed.install()
    assert cls.__eq__ is compile_speed._ORIGINAL_EQ
    monkeypatch.undo()
    assert compile_speed.install() and cls.__eq__ is compile_speed.flags_equal
