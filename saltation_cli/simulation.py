"""Advancing a model in time: stop criteria, schedules, blow-up detection, callbacks."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

from saltation_cli.config.base import Schedule
from saltation_cli.config.numerics import Numerics

_END_TOL = 1e-6  # a remaining interval below this fraction of dt ends the phase

StepCallback = Callable[[int, float, float], None]  # (step in phase, time, dt)


class RunFailure(RuntimeError):
    """The run cannot go on (blow-up); the message names step, time and field."""


class Scheduled:
    """Something done on a :class:`~saltation_cli.config.base.Schedule` while a phase runs:
    an output writer (:mod:`saltation_cli.phases.writers`) or a :class:`Callback`.

    The case's schedule says how often (every N steps, every simulated interval, every wall
    interval); this object holds where it stands: the simulated time (and wall time) it
    fires at next, which a checkpoint keeps (:meth:`state`, :meth:`restore`) so that a
    restarted phase writes at the same steps. Subclasses set ``name`` (the key in a
    checkpoint) and define :meth:`write`; those with more running state (statistics sums)
    extend :meth:`state` and :meth:`restore`.

    Parameters
    ----------
    schedule : the case's schedule.
    big_t : T = d / u_tau [s], for ``every_T`` (None without a friction velocity).
    t0 : the simulated time the phase starts at [s].
    """

    name = "scheduled"

    def __init__(self, schedule: Schedule, big_t: float | None, t0: float) -> None:
        seconds = schedule.every_seconds
        if schedule.every_T is not None:
            seconds = schedule.every_T * big_t
        self.every_steps = schedule.every_steps
        self.every_seconds = seconds
        self.every_wall = schedule.every_wall_seconds
        self.next_time = t0 + (seconds or 0.0)
        self.next_wall = time.monotonic() + (schedule.every_wall_seconds or 0.0)

    def due(self, step: int, t: float) -> bool:
        """Whether it fires after step number ``step`` (counted in the phase) at time ``t``."""
        if self.every_steps is not None:
            return step % self.every_steps == 0
        if self.every_seconds is not None:
            if t >= self.next_time * (1 - 1e-12):
                while self.next_time <= t * (1 + 1e-12):
                    self.next_time += self.every_seconds
                return True
            return False
        now = time.monotonic()
        if now >= self.next_wall:
            self.next_wall = now + self.every_wall
            return True
        return False

    def write(self, step: int, t: float, dt: float) -> None:
        """Do it (after step ``step``, at time ``t``, the step having been ``dt``)."""
        raise NotImplementedError

    def state(self) -> tuple[dict, dict]:
        """(arrays, meta) of the running state beyond the next time (none here)."""
        return {}, {}

    def restore(self, next_time: float, arrays: dict | None = None, meta: dict | None = None):
        """Continue from a checkpoint: the next time it fires (and :meth:`state`'s)."""
        self.next_time = float(next_time)


class Callback(Scheduled):
    """A function ``fn(step, t, dt)`` on a schedule (verification cases, tests)."""

    name = "callback"

    def __init__(self, schedule: Schedule, fn: StepCallback, big_t=None, t0: float = 0.0):
        super().__init__(schedule, big_t, t0)
        self.fn = fn

    def write(self, step: int, t: float, dt: float) -> None:
        self.fn(step, t, dt)


@dataclass
class PhaseResult:
    """What one phase did."""

    steps: int
    start_time: float
    end_time: float
    wall_seconds: float


def advance(
    model,
    duration: float,
    numerics: Numerics,
    outputs: list[Scheduled] = (),
    progress: Callable[[int, float, float, float], None] | None = None,
    *,
    steps_done: int = 0,
    t_end: float | None = None,
    after_step: Callable[[int], None] | None = None,
) -> PhaseResult:
    """Advance ``model`` by ``duration`` [s]: fixed dt or CFL-adaptive, last step clipped.

    Stops with :class:`RunFailure` when the velocity is not finite or the CFL number exceeds
    ``numerics.max_cfl``. A phase continued from a checkpoint passes the steps it had done
    (``steps_done``, so that step schedules keep their phase) and its end time ``t_end``
    (then ``duration`` is ignored): the steps taken are those of an uninterrupted phase.
    ``outputs`` are written in their order after each step they are due at;
    ``after_step(n)`` runs after them (checkpoints, interruptions).
    """
    state = model.state
    solver = model.solver
    t0 = state.clock.time
    if t_end is None:
        t_end = t0 + duration
    wall0 = time.perf_counter()
    n = steps_done
    rate = None  # the CFL rate of the field the last step left (the outputs only read it)
    while True:
        remaining = t_end - state.clock.time
        if numerics.dt is not None:
            dt = numerics.dt
        else:
            dt = model.stable_dt(numerics.cfl, numerics.viscous_limit, rate)
        if remaining <= _END_TOL * dt:
            break
        dt = min(dt, remaining)
        model.step(dt)
        n += 1
        rate = solver.cfl_rate(state.vel)
        cfl = rate * dt
        if not math.isfinite(cfl):
            raise RunFailure(
                f"blow-up at step {state.clock.step}, t = {state.clock.time:.6g} s:"
                " the velocity is not finite"
            )
        if cfl > numerics.max_cfl:
            raise RunFailure(
                f"blow-up at step {state.clock.step}, t = {state.clock.time:.6g} s: CFL"
                f" {cfl:.3g} exceeds numerics.max_cfl = {numerics.max_cfl:g} (velocity field)"
            )
        for output in outputs:  # in order: a checkpoint's file sizes follow the writes
            if output.due(n, state.clock.time):
                output.write(n, state.clock.time, dt)
        if progress is not None:
            progress(n, state.clock.time, dt, cfl)
        if after_step is not None:
            after_step(n)
    return PhaseResult(n, t0, state.clock.time, time.perf_counter() - wall0)
