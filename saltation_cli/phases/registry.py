"""Phase kind (``[[phases]] kind``) -> the function that runs it.

Each takes ``(engine, i, phase, label, within)``: the
:class:`~saltation_cli.phases.pipeline.Pipeline`, the phase's index and config, its label,
and where a checkpoint left it (None for a fresh start); it returns the phase's entries
for the manifest. A new kind is a config model in ``config/phases.py`` and a module here.
"""

from __future__ import annotations

from collections.abc import Callable

from saltation_cli.phases import bed, dns, interpolate, les_spinup

PhaseRunner = Callable[..., dict]

PHASE_KINDS: dict[str, PhaseRunner] = {
    "bed": bed.run,
    "les_spinup": les_spinup.run,
    "interpolate": interpolate.run,
    "dns_develop": dns.run,
    "statistics": dns.run,
    "release": dns.run,
    "simulate": dns.run,
}
