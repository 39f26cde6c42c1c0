r"""Registry of the normal contact laws: parameters from the material, damping calibration.

Each entry of ``CONTACT_LAWS`` has a ``law_id`` (the integer the numba kernels of
``saltation_cli.kernels.contact`` dispatch on) and ``parameters(material)``, which builds the
float64 parameter array from plain attributes of the material (``youngs_modulus``,
``poisson_ratio``, ``restitution``, ``penalty_factor``, ``linear_stiffness``, ``diameter``,
``density``), so a ``saltation_cli.config.particles.Material`` or any namespace with them
serves.

Notes
-----
All three laws share the form

.. math:: F = \max\left(0,\; K \delta^p\,[1 + O(\delta/R)] + \beta \sqrt{m_{eff} K}\,
          \delta^{(p-1)/2}\, \dot\delta\right),

p = 1 (linear, beta = 2 zeta), 3/2 (Hertz), 2 (potential). With the impact speed v, the
scales delta_0 = (m_eff v^2 / K)^{1/(p+1)} and tau = delta_0 / v turn the head-on impact
into the parameter-free problem

.. math:: x'' = -\max(0,\; x^p + \beta x^{(p-1)/2} x'), \qquad x(0) = 0,\; x'(0) = 1,

whose exit speed |x'| at the instant the force vanishes is the restitution e(beta) and whose
force-pulse length is the dimensionless duration T*(beta). So e does not depend on v, and one
root-find per (p, e) calibrates beta. The clip at zero force ends the contact while the
spheres still overlap (they then coast apart force-free); the calibration includes it.

References
----------
Munjiza, A. & Andrews, K. R. F. 2000 Int. J. Numer. Meth. Eng. 49, 1377-1396.
Tsuji, Y., Tanaka, T. & Ishida, T. 1992 Powder Technol. 71, 239-250.
Simeonov, J. A. & Calantoni, J. 2012 J. Geophys. Res. 117, C06014.
Johnson, K. L. 1985 Contact Mechanics. Cambridge University Press.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Any

import numpy as np
from scipy.integrate import quad, solve_ivp
from scipy.optimize import brentq

from saltation_cli.kernels import contact as ck

# the lowest restitution a clipped, under-damped linear spring-dashpot reaches (zeta -> 1)
LINEAR_MIN_RESTITUTION = math.exp(-2.0)


def lame_lambda(youngs_modulus: float, poisson_ratio: float) -> float:
    r"""Lamé's first parameter [Pa].

    Notes
    -----
    .. math:: \lambda = \frac{E \nu}{(1 + \nu)(1 - 2\nu)}

    (paper, below Eq. 7); E = 10 MPa and nu = 0.3 give 5.769 MPa.
    """
    e, nu = float(youngs_modulus), float(poisson_ratio)
    return e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))


def penalty_parameter(youngs_modulus: float, poisson_ratio: float, penalty_factor: float) -> float:
    """kp = penalty_factor * lambda [Pa] (the paper: kp = 10 lambda = 57.69 MPa)."""
    return float(penalty_factor) * lame_lambda(youngs_modulus, poisson_ratio)


def hertz_modulus(youngs_modulus: float, poisson_ratio: float) -> float:
    r"""Effective modulus E* of two bodies of the same material [Pa].

    Notes
    -----
    .. math:: \frac{1}{E^*} = \frac{1 - \nu^2}{E} + \frac{1 - \nu^2}{E}
              \quad\Rightarrow\quad E^* = \frac{E}{2 (1 - \nu^2)}

    (Johnson 1985, Eq. 4.22). It serves sphere-sphere and sphere-wall contacts alike: the wall
    is taken as made of the sphere material (a rigid wall would have E / (1 - nu^2)).
    """
    return float(youngs_modulus) / (2.0 * (1.0 - float(poisson_ratio) ** 2))


def linear_restitution(zeta: float) -> tuple[float, float]:
    r"""Restitution and omega_n * duration of the clipped linear spring-dashpot (zeta < 1).

    Notes
    -----
    With omega_n = sqrt(k/m), s = sqrt(1 - zeta^2), delta(t) = (v/(omega_n s))
    exp(-zeta omega_n t) sin(omega_n s t). The force k delta + c delta' vanishes first at
    phase phi = omega_n s t with

    .. math:: \varphi = \pi - \operatorname{atan2}(2\zeta s,\; 1 - 2\zeta^2), \qquad
              e = e^{-\zeta\varphi/s}\,\left|\cos\varphi - (\zeta/s)\sin\varphi\right| .

    Without the clip (contact until delta = 0) phi = pi and e = exp(-zeta pi / s), the
    classic result; for e = 0.97 the clip shifts e by 2e-4 and shortens the contact by 0.6 %.
    """
    z = float(zeta)
    s = math.sqrt(1.0 - z * z)
    phi = math.pi - math.atan2(2.0 * z * s, 1.0 - 2.0 * z * z)
    e = math.exp(-z * phi / s) * abs(math.cos(phi) - z / s * math.sin(phi))
    return e, phi / s


@lru_cache(maxsize=64)
def linear_damping_ratio(restitution: float, clipped: bool = True) -> float:
    r"""Damping ratio zeta of the linear law that gives the dry restitution e.

    Parameters
    ----------
    restitution : float
        e in (exp(-2), 1] for the clipped law, (0, 1] for the unclipped one.
    clipped : bool
        True: exact for the law as implemented, whose force is clipped at zero (root of
        ``linear_restitution``). False: the classic unclipped oscillator,

        .. math:: \zeta = \frac{-\ln e}{\sqrt{\pi^2 + \ln^2 e}} .
    """
    e = float(restitution)
    if not 0.0 < e <= 1.0:
        raise ValueError(f"restitution must be in (0, 1], got {e}")
    if e == 1.0:
        return 0.0
    le = math.log(e)
    classic = -le / math.sqrt(math.pi**2 + le * le)
    if not clipped:
        return classic
    if e <= LINEAR_MIN_RESTITUTION:
        raise ValueError(
            f"the clipped linear law reaches restitutions above exp(-2) = 0.135 only, got {e}"
        )
    return brentq(lambda z: linear_restitution(z)[0] - e, 0.0, 1.0 - 1e-12, xtol=1e-15)


def _impact_force(x: float, v: float, power: float, beta: float) -> float:
    xp = max(x, 0.0)
    return xp**power + beta * xp ** (0.5 * (power - 1.0)) * v


@lru_cache(maxsize=256)
def dimensionless_impact(power: float, beta: float) -> tuple[float, float]:
    """(e, T*) of the scaled head-on impact x'' = -max(0, x^p + beta x^((p-1)/2) x').

    Solved with DOP853 (rtol 1e-12) from x = 0, x' = 1 to the instant the force vanishes;
    e is the exit speed then and T* the force-pulse length in units of tau = delta_0 / v.
    """
    p, b = float(power), float(beta)

    def rhs(_t, y):
        return (y[1], -_impact_force(y[0], y[1], p, b))

    def released(_t, y):  # force / x^((p-1)/2), signed: a simple root where the force ends
        x = y[0]
        if b == 0.0:
            return x
        return math.copysign(abs(x) ** (0.5 * (p + 1.0)), x) + b * y[1]

    released.terminal = True
    released.direction = -1.0
    sol = solve_ivp(
        rhs, (0.0, 100.0), (0.0, 1.0), method="DOP853", events=released, rtol=1e-12,
        atol=1e-14,
    )  # fmt: skip
    if sol.status != 1:
        raise RuntimeError(f"scaled impact did not end (p={p}, beta={b})")
    return -float(sol.y_events[0][0][1]), float(sol.t_events[0][0])


@lru_cache(maxsize=64)
def calibrate_damping(power: float, restitution: float) -> float:
    """Damping factor beta of the law F = K delta^p + beta sqrt(m K) delta^((p-1)/2) delta'.

    Root of e(beta) = restitution (``dimensionless_impact``) by Brent's method; beta = 0 for
    e = 1. For p = 1 this is 2 zeta of the clipped linear law, in closed form.
    """
    p, e = float(power), float(restitution)
    if not 0.0 < e <= 1.0:
        raise ValueError(f"restitution must be in (0, 1], got {e}")
    if e == 1.0:
        return 0.0
    if p == 1.0:
        return 2.0 * linear_damping_ratio(e)
    hi = 0.25
    while dimensionless_impact(p, hi)[0] > e:
        hi *= 2.0
        if hi > 1.0e3:
            raise ValueError(f"no damping factor gives the restitution {e} for p = {p}")
    return brentq(lambda b: dimensionless_impact(p, b)[0] - e, 0.0, hi, xtol=1e-13, rtol=1e-13)


class NormalContactLaw:
    """A registry entry: the kernel's law id and the material-to-parameters map."""

    name: str = ""
    law_id: int = -1
    power: float = 1.0  # leading power p of F_e ~ K delta^p

    def parameters(self, material: Any) -> np.ndarray:
        """The float64 parameter array of ``saltation_cli.kernels.contact`` for a material."""
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"<contact law {self.name!r} (id {self.law_id})>"


class LinearLaw(NormalContactLaw):
    r"""Linear spring-dashpot: F = k delta + 2 zeta sqrt(m_eff k) delta'.

    Notes
    -----
    k is ``material.linear_stiffness`` or, by default, the material stiffness of Simeonov &
    Calantoni (2012), k = E D_eff / 2 = E r_eff with D_eff = 2 r_eff (r_eff = R_i R_j /
    (R_i + R_j); R_i against a wall, so k = E D / 2 there and E D / 4 for two equal
    spheres). zeta from ``linear_damping_ratio`` (exact with the zero-force clip).
    """

    name = "linear"
    law_id = ck.LINEAR
    power = 1.0

    def parameters(self, material: Any) -> np.ndarray:
        p = np.zeros(ck.N_PARAMS)
        k = material.linear_stiffness
        p[ck.LIN_K] = 0.0 if k is None else float(k)
        p[ck.LIN_E] = float(material.youngs_modulus)
        p[ck.LIN_ZETA] = linear_damping_ratio(float(material.restitution))
        return p


class HertzLaw(NormalContactLaw):
    r"""Hertz with Tsuji damping: F = k_H delta^(3/2) + beta sqrt(m_eff k_H) delta^(1/4) delta'.

    Notes
    -----
    k_H = (4/3) E* sqrt(r_eff) (Johnson 1985, Eq. 4.23), E* from ``hertz_modulus`` for both
    sphere-sphere and sphere-wall contacts; the damping of Tsuji et al. (1992), with beta
    calibrated by ``calibrate_damping(1.5, e)`` so that e holds at every impact speed.
    """

    name = "hertz"
    law_id = ck.HERTZ
    power = 1.5

    def parameters(self, material: Any) -> np.ndarray:
        p = np.zeros(ck.N_PARAMS)
        estar = hertz_modulus(material.youngs_modulus, material.poisson_ratio)
        p[ck.HZ_ESTAR] = estar
        p[ck.HZ_ESTAR_WALL] = estar
        p[ck.HZ_BETA] = calibrate_damping(self.power, float(material.restitution))
        return p


class PotentialLaw(NormalContactLaw):
    r"""The paper's penalty potential (Eqs. 4-5) for rigid spheres, in closed form.

    Notes
    -----
    Each sphere is one element with phi = kp (R - r)/R, kp = penalty_factor * lambda; the
    force is the lens integral of Eq. 4 (``saltation_cli.kernels.contact.potential_elastic``),
    F ~ pi kp delta^2 between spheres and 2 pi kp delta^2 against a wall at small overlap.
    Damping beta sqrt(m_eff K) delta^(1/2) delta' with K that leading coefficient and beta
    from ``calibrate_damping(2, e)``.
    """

    name = "potential"
    law_id = ck.POTENTIAL
    power = 2.0

    def parameters(self, material: Any) -> np.ndarray:
        p = np.zeros(ck.N_PARAMS)
        p[ck.POT_KP] = penalty_parameter(
            material.youngs_modulus, material.poisson_ratio, material.penalty_factor
        )
        p[ck.POT_BETA] = calibrate_damping(self.power, float(material.restitution))
        return p


CONTACT_LAWS: dict[str, NormalContactLaw] = {
    "linear": LinearLaw(),
    "hertz": HertzLaw(),
    "potential": PotentialLaw(),
}


def get_law(law: str | int) -> NormalContactLaw:
    """The registry entry for a name (or ``ContactLaw`` member) or a kernel law id."""
    if isinstance(law, str):
        try:
            return CONTACT_LAWS[str(law)]
        except KeyError:
            raise ValueError(
                f"unknown contact law {law!r}; known: {sorted(CONTACT_LAWS)}"
            ) from None
    for entry in CONTACT_LAWS.values():
        if entry.law_id == int(law):
            return entry
    raise ValueError(f"unknown contact law id {law!r}")


def _damping_factor(law_id: int, params: np.ndarray) -> float:
    if law_id == ck.LINEAR:
        return 2.0 * float(params[ck.LIN_ZETA])
    if law_id == ck.HERTZ:
        return float(params[ck.HZ_BETA])
    return float(params[ck.POT_BETA])


def undamped_contact_duration(
    law: str | int, params: np.ndarray, r_i: float, r_j: float, m_eff: float, impact_speed: float
) -> float:
    r"""Length [s] of an undamped head-on impact with the full elastic law.

    Notes
    -----
    Energy conservation gives the overlap at the turning point, U(delta_m) = m v^2 / 2, and

    .. math:: t_0 = 2 \int_0^{\delta_m} \frac{d\delta}{\sqrt{2 (U(\delta_m) - U(\delta)) /
              m_{eff}}} = 2 \int_0^{\pi/2}
              \frac{\delta_m \cos\theta\, d\theta}{\sqrt{2 (U(\delta_m) -
              U(\delta_m \sin\theta)) / m_{eff}}},

    the substitution delta = delta_m sin(theta) removing the endpoint singularity.
    """
    lid = get_law(law).law_id
    params = np.asarray(params, dtype=np.float64)
    m, v = float(m_eff), float(impact_speed)
    target = 0.5 * m * v * v
    k, p = ck.leading_coefficient(lid, params, r_i, r_j)
    hi = 2.0 * ((p + 1.0) * target / k) ** (1.0 / (p + 1.0))
    while ck.elastic_energy(lid, params, hi, r_i, r_j) < target:
        hi *= 2.0
    dm = brentq(
        lambda d: ck.elastic_energy(lid, params, d, r_i, r_j) - target,
        0.0, hi, xtol=1e-16 * hi, rtol=1e-15,
    )  # fmt: skip
    um = ck.elastic_energy(lid, params, dm, r_i, r_j)

    def integrand(theta):
        gap = um - ck.elastic_energy(lid, params, dm * math.sin(theta), r_i, r_j)
        return dm * math.cos(theta) / math.sqrt(max(2.0 * gap / m, 1e-300))

    return 2.0 * quad(integrand, 0.0, 0.5 * math.pi, epsabs=0.0, epsrel=1e-11, limit=200)[0]


def contact_duration(
    law: str | int, params: np.ndarray, r_i: float, r_j: float, m_eff: float, impact_speed: float
) -> float:
    r"""Length [s] of the force pulse of a head-on impact at ``impact_speed`` [m/s].

    Parameters
    ----------
    law : str or int
        Registry name or kernel law id.
    params : ndarray
        The law's parameters (``parameters(material)``).
    r_i, r_j : float
        Radii [m]; ``r_j <= 0`` is a plane wall.
    m_eff : float
        Effective mass [kg].
    impact_speed : float
        Approach speed [m/s] at first touch.

    Notes
    -----
    The time during which the normal force is positive (afterwards the bodies coast apart,
    still overlapping, force-free).

    - linear, exact and independent of v: t = phi / (omega_n sqrt(1 - zeta^2)), phi from
      ``linear_restitution`` (pi without the clip: the classic pi / omega_d);
    - Hertz and potential: the undamped duration of the full law
      (``undamped_contact_duration``) times T*(beta) / T*(0) of the scaled power-law impact
      (``dimensionless_impact``). Exact for Hertz; for the potential law the damping factor
      carries an O(beta delta/R) error.
    """
    entry = get_law(law)
    params = np.asarray(params, dtype=np.float64)
    beta = _damping_factor(entry.law_id, params)
    if entry.law_id == ck.LINEAR:
        k, _ = ck.leading_coefficient(entry.law_id, params, r_i, r_j)
        zeta = 0.5 * beta
        return linear_restitution(zeta)[1] / math.sqrt(k / float(m_eff))
    ratio = dimensionless_impact(entry.power, beta)[1] / dimensionless_impact(entry.power, 0.0)[1]
    return ratio * undamped_contact_duration(entry.law_id, params, r_i, r_j, m_eff, impact_speed)
