"""Faster numba compilation: equality and hash of numba's compiler flags, same results.

numba caches the typing of every ``@overload`` (array ``getitem``, ``np.empty``, ...) by
``(context, argument types, keywords, flags)``, where ``flags`` is the
:class:`numba.core.targetconfig.TargetConfig` of the kernel being compiled. In numba
0.68 its ``__hash__`` is ``hash(tuple(sorted(self.values())))``: the sorted option
*names*, the same for every instance, and both it and ``__eq__`` build the dict of all
~45 options through their properties. Kernels compiled with other flags (``parallel``,
``error_model``, ...) share a hash, so once a process has compiled a few dozen kernels
each typing lookup walks a chain of such keys comparing two full dicts per step. In the
first particle-laden test this was ~40 % of the compile time of the kernels compiled
late (``build_neighbour_list``: 9.7 s, 3.3 s with the methods below).

:func:`install` replaces the two methods with ones that return the same values: the
hash of the sorted option names (computed once per class), and an equality that compares
only the options set on either side (an option set on neither holds its default on
both). Kernels, their machine code and the cache files do not change.
"""

from __future__ import annotations

import inspect

from numba.core import targetconfig

_ORIGINAL_EQ = targetconfig.TargetConfig.__eq__
_ORIGINAL_HASH = targetconfig.TargetConfig.__hash__
_HASHES: dict[type, int] = {}


def flags_equal(self, other):
    """``self.values() == other.values()`` for two configurations of one class, reading
    only the options set on either."""
    if type(self) is not type(other):
        return _ORIGINAL_EQ(self, other)
    mine, theirs = self._values, other._values
    options = self.options
    for name in mine.keys() | theirs.keys():
        default = options[name].default
        a, b = mine.get(name, default), theirs.get(name, default)
        if not (a is b or a == b):  # as dict comparison does
            return False
    return True


def flags_hash(self) -> int:
    """``hash(tuple(sorted(self.values())))``: the sorted option names, once per class."""
    cls = type(self)
    value = _HASHES.get(cls)
    if value is None:
        value = _HASHES[cls] = hash(tuple(sorted(cls.options)))
    return value


# The methods these reproduce, as numba 0.68 and the releases before it define them
# (whitespace aside), and the option getter they rely on: another definition (a later
# numba) is left alone.
_EXPECTED = {
    "__eq__": "def __eq__(self, other): if isinstance(other, TargetConfig): "
    "return self.values() == other.values() else: return NotImplemented",
    "__hash__": "def __hash__(self): return hash(tuple(sorted(self.values())))",
    "values": 'def values(self): """Returns a dict of all the values """ '
    "return {k: getattr(self, k) for k in self.options}",
}
_GETTER = "def getter(self): return self._values.get(name, option.default)"


def _source(function) -> str:
    """The source of ``function`` with its whitespace runs made single spaces ('' if none)."""
    try:
        return " ".join(inspect.getsource(function).split())
    except (OSError, TypeError):
        return ""


def install() -> bool:
    """Put :func:`flags_equal` and :func:`flags_hash` on numba's ``TargetConfig`` when
    its methods are the ones they reproduce (checked on their source); return whether
    they are in place."""
    cls = targetconfig.TargetConfig
    if cls.__eq__ is flags_equal:
        return True
    for name, expected in _EXPECTED.items():
        if _source(vars(cls).get(name)) != expected:
            return False
    if _GETTER not in _source(type(cls).__init__) or not isinstance(cls()._values, dict):
        return False
    cls.__eq__ = flags_equal
    cls.__hash__ = flags_hash
    return True
