"""Time schemes in a registry: AB2 with the paper's pressure treatment, and Wray's RK3.

Each scheme advances a :class:`~saltation_cli.state.FlowState` by one step with a
:class:`~saltation_cli.fluid.navier_stokes.FluidSolver` providing the explicit right-hand
side ``h = -div(uu) + div(nu (grad u + grad u^T))`` and the projection. A scheme is built
per solver (``TIME_SCHEMES[name](grid)``) and owns its history: the right-hand side of the
previous step (AB2) or stage (RK3) and the work array the next one is written into; the two
swap after each update (no copy). The protocol is
:class:`saltation_cli.fluid.interfaces.TimeScheme`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from saltation_cli.kernels.operators import axpy_update

if TYPE_CHECKING:
    from saltation_cli.fluid.interfaces import TimeScheme
    from saltation_cli.fluid.navier_stokes import FluidSolver
    from saltation_cli.grid import StaggeredGrid
    from saltation_cli.state import FlowState


class _History:
    """The explicit right-hand sides a multistep or low-storage scheme keeps.

    ``rhs`` receives the right-hand side of the current step or stage, ``rhs_old`` holds
    the previous one; ``has_history`` is False until ``rhs_old`` is one.
    """

    def __init__(self, grid: StaggeredGrid) -> None:
        self.rhs = grid.new_velocity()
        self.rhs_old = grid.new_velocity()
        self.has_history = False

    def _swap(self) -> None:
        """Keep the right-hand side just used as the history (no copy)."""
        self.rhs_old, self.rhs = self.rhs, self.rhs_old

    def saved_state(self) -> tuple[dict[str, np.ndarray], dict]:
        return {"rhs_old": self.rhs_old}, {"has_history": bool(self.has_history)}

    def restore_state(self, arrays: dict[str, np.ndarray], meta: dict) -> None:
        self.rhs_old[...] = arrays["rhs_old"]
        self.has_history = bool(meta["has_history"])


class AB2(_History):
    r"""Adams-Bashforth 2 with the pressure treatment of the paper's Eq. (1).

    Notes
    -----
    Ji et al. (2014), Eqs. (1)-(2):

    .. math::
        u^{n+1} = u^n + \delta t \left(\tfrac32 h^n - \tfrac12 h^{n-1}
                  - \tfrac32 \nabla p^n + \tfrac12 \nabla p^{n-1} + f\right),
        \qquad \nabla\cdot u^{n+1} = 0.

    With :math:`u^* = u^n + \delta t(\tfrac32 h^n - \tfrac12 h^{n-1} + f)`, the projection
    :math:`\nabla^2 \phi = \nabla\cdot u^* / \delta t`, :math:`u^{n+1} = u^* - \delta t
    \nabla\phi` is that scheme exactly, :math:`\phi` being the extrapolated pressure
    :math:`\tfrac32 p^n - \tfrac12 p^{n-1}`; the pressure itself is recovered as
    :math:`p^n = (\phi - b\,p^{n-1}) / a`. The immersed-boundary forcing :math:`f_{IB}`
    of the paper's Eq. (1) acts on :math:`u^*` before the projection
    (:meth:`FluidSolver.immersed_forcing`). For a variable step
    :math:`r = \delta t / \delta t_{old}`: :math:`a = 1 + r/2`, :math:`b = -r/2`. The first
    step is explicit Euler (:math:`a = 1, b = 0`).
    """

    name = "ab2"
    pressure_solves = 1

    def step(self, solver: FluidSolver, state: FlowState, dt: float) -> None:
        h = solver.rhs(state.vel, self.rhs)
        if self.has_history:
            r = dt / state.clock.dt_prev
            a, b = 1.0 + 0.5 * r, -0.5 * r
        else:
            a, b = 1.0, 0.0
        axpy_update(state.vel, dt, a, h, b, self.rhs_old, solver.force(state), solver.ranges)
        solver.immersed_forcing(state.vel, dt)
        phi = solver.project(state.vel, dt)
        solver.set_pressure(state, phi, a, b)
        self._swap()
        self.has_history = True


class RK3(_History):
    r"""Low-storage third-order Runge-Kutta of Wray (1990), explicit in every term.

    Notes
    -----
    Three stages :math:`k = 1, 2, 3` with :math:`\gamma = (8/15, 5/12, 3/4)`,
    :math:`\zeta = (0, -17/60, -5/12)`, :math:`\alpha_k = \gamma_k + \zeta_k`:

    .. math::
        u^* = u^{k-1} + \delta t (\gamma_k h^{k-1} + \zeta_k h^{k-2} + \alpha_k f),\qquad
        u^k = u^* - \alpha_k \delta t \nabla\phi_k,\quad \nabla\cdot u^k = 0.

    The immersed-boundary forcing acts on each stage's :math:`u^*` over
    :math:`\alpha_k \delta t` before its projection. The pressure reported is that of the
    last stage. Three pressure solves a step.
    """

    name = "rk3"
    pressure_solves = 3
    gamma = (8.0 / 15.0, 5.0 / 12.0, 3.0 / 4.0)
    zeta = (0.0, -17.0 / 60.0, -5.0 / 12.0)

    def step(self, solver: FluidSolver, state: FlowState, dt: float) -> None:
        phi = None
        for g, z in zip(self.gamma, self.zeta, strict=True):
            alpha = g + z
            h = solver.rhs(state.vel, self.rhs)
            force = alpha * solver.force(state)
            axpy_update(state.vel, dt, g, h, z, self.rhs_old, force, solver.ranges)
            solver.immersed_forcing(state.vel, alpha * dt)
            phi = solver.project(state.vel, alpha * dt)
            self._swap()
        solver.set_pressure(state, phi, 1.0, 0.0)
        self.has_history = False  # RK3 needs no history across steps (zeta_1 = 0)


TIME_SCHEMES: dict[str, type[TimeScheme]] = {"ab2": AB2, "rk3": RK3}
"""Scheme name -> class; ``TIME_SCHEMES[name](grid)`` builds a scheme with its history."""
