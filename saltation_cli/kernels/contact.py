"""Normal contact laws of the DEM (numba): force, stiffness and elastic energy of one contact.

A contact is described by the overlap ``delta > 0`` [m], the overlap rate ``delta_dot``
[m/s] (positive while approaching), the radii ``r_i`` and ``r_j`` [m] (``r_j <= 0`` marks a
plane wall), the effective mass ``m_eff`` [kg] and the law's parameter array ``params``
(float64, built by ``saltation_cli.particles.contact_laws``). The force is the magnitude
along the line of centres, positive = repulsive, clipped at zero (no attraction).

Parameter layouts (indices are the module constants below):

- ``LINEAR``: ``[k (0: use E r_eff), E, zeta]``;
- ``HERTZ``: ``[E* sphere-sphere, E* sphere-wall, beta]``;
- ``POTENTIAL``: ``[kp, beta]``.

References
----------
Munjiza, A. & Andrews, K. R. F. 2000 Penalty function method for combined finite-discrete
element systems comprising large number of separate bodies. Int. J. Numer. Meth. Eng. 49,
1377-1396.

Tsuji, Y., Tanaka, T. & Ishida, T. 1992 Lagrangian numerical simulation of plug flow of
cohesionless particles in a horizontal pipe. Powder Technol. 71, 239-250.

Johnson, K. L. 1985 Contact Mechanics. Cambridge University Press.

Simeonov, J. A. & Calantoni, J. 2012 Dense granular flow rheology in turbulent bedload
transport. J. Geophys. Res. 117, C06014.
"""

from __future__ import annotations

import numpy as np
from numba import njit

LINEAR = 0
HERTZ = 1
POTENTIAL = 2

# parameter slots
LIN_K = 0  # given stiffness [N/m]; 0 means k = E r_eff (E D_eff / 2)
LIN_E = 1  # Young's modulus [Pa]
LIN_ZETA = 2  # damping ratio [-]
HZ_ESTAR = 0  # effective modulus of a sphere pair [Pa]
HZ_ESTAR_WALL = 1  # effective modulus of a sphere against a wall [Pa]
HZ_BETA = 2  # damping factor [-]
POT_KP = 0  # penalty parameter kp [Pa]
POT_BETA = 1  # damping factor [-]

N_PARAMS = 3  # length of every parameter array


@njit(cache=True)
def effective_radius(r_i, r_j):
    """r_i r_j / (r_i + r_j) for two spheres, r_i against a wall (r_j <= 0)."""
    if r_j <= 0.0:
        return r_i
    return r_i * r_j / (r_i + r_j)


@njit(cache=True)
def _lens_force_poly(delta, ra, rb):
    """q and dq/d(delta) of the lens force integral of sphere a (see ``potential_elastic``)."""
    d = ra + rb - delta
    a = 2.0 * (ra - delta)
    b = 2.0 * rb
    c = 2.0 * d
    d2 = delta * delta
    d3 = d2 * delta
    q = (
        0.5 * a * b * c * d2
        + (b * (a + c) - a * c) * d3 / 3.0
        + 0.25 * (b - a - c) * d3 * delta
        - 0.2 * d3 * d2
    )
    dq = a * b * c * delta - a * c * d2 - (a + b + c) * d3 / 3.0
    return q, dq


@njit(cache=True)
def _lens_energy_poly(delta, ra, rb):
    """The shell integral of phi_a over the lens, without the factor pi kp / (R_a d)."""
    r0 = ra - delta
    b = 2.0 * rb
    d3 = delta * delta * delta
    return r0 * b * d3 / 6.0 + (b - r0) * d3 * delta / 12.0 - 0.05 * d3 * delta * delta


@njit(cache=True)
def _potential_raw(delta, r_i, r_j, kp):
    """(F, dF/d delta, U) of the potential law inside its range of validity."""
    if r_j <= 0.0:
        r = r_i
        f = np.pi * kp * delta * delta * (2.0 - delta / r)
        k = np.pi * kp * delta * (4.0 - 3.0 * delta / r)
        u = np.pi * kp * delta * delta * delta * (2.0 / 3.0 - 0.25 * delta / r)
        return f, k, u
    d = r_i + r_j - delta
    qi, dqi = _lens_force_poly(delta, r_i, r_j)
    qj, dqj = _lens_force_poly(delta, r_j, r_i)
    p = qi / r_i + qj / r_j
    dp = dqi / r_i + dqj / r_j
    f = 0.25 * np.pi * kp * p / (d * d)
    k = np.pi * kp * (0.25 * dp / (d * d) + 0.5 * p / (d * d * d))
    ei = _lens_energy_poly(delta, r_i, r_j)
    ej = _lens_energy_poly(delta, r_j, r_i)
    u = np.pi * kp * (ei / r_i + ej / r_j) / d
    return f, k, u


@njit(cache=True)
def potential_elastic(delta, r_i, r_j, kp):
    r"""(F, dF/d delta, U) of the penalty-potential law for two spheres or a sphere and a wall.

    Parameters
    ----------
    delta : float
        Overlap [m], > 0.
    r_i, r_j : float
        Radii [m]; ``r_j <= 0`` is a plane wall.
    kp : float
        Penalty parameter [Pa] (the potential at a sphere's centre).

    Returns
    -------
    (float, float, float)
        Elastic force [N], its derivative [N/m] and the elastic energy [J].

    Notes
    -----
    **Model.** Each rigid sphere is ONE discrete element whose potential is the sphere
    analogue of the tetrahedron potential (paper Eq. 5, 1 at the centre, 0 on the surface):

    .. math:: \varphi_i(P) = k_p (R_i - |P - c_i|) / R_i, \qquad
              \nabla\varphi_i = -(k_p / R_i)\, \hat e_{r_i},

    and Eq. 4 (Munjiza & Andrews 2000) gives the force on sphere j as the overlap integral

    .. math:: F = \int_{B_i \cap B_j} (\nabla\varphi_j - \nabla\varphi_i)\, dV
                = \oint_{\partial(B_i \cap B_j)} n (\varphi_j - \varphi_i)\, d\Gamma .

    **Sphere-sphere (the lens).** Put c_i at the origin and c_j at distance
    d = R_i + R_j - delta on the z axis. By symmetry F is along z, with

    .. math:: F = k_p (I_i / R_i + I_j / R_j), \qquad
              I_i = \int_{lens} \cos\theta_i \, dV ,

    theta_i the polar angle about c_i (I_j likewise about c_j, measured towards c_i).
    Step 1: slice the lens into shells |P - c_i| = r, r0 = d - R_j <= r <= R_i. On a shell
    the part inside sphere j is the cap cos(theta) >= c0(r) = (r^2 + d^2 - R_j^2)/(2 r d), and
    the integral of cos(theta) over it is pi r^2 (1 - c0^2).
    Step 2: factor 4 r^2 d^2 (1 - c0^2) = (r - r0)(s - r)(r + r0)(r + s), s = d + R_j.
    Step 3: with u = r - r0 in [0, delta] and A = 2 r0, B = 2 R_j, C = 2 d,

    .. math:: I_i = \frac{\pi}{4 d^2} \int_0^\delta u (A + u)(B - u)(C + u)\, du
                 = \frac{\pi}{4 d^2} q(\delta; R_i, R_j),

    .. math:: q = \tfrac12 ABC\,\delta^2 + \tfrac13 [B(A + C) - AC]\,\delta^3
                 + \tfrac14 (B - A - C)\,\delta^4 - \tfrac15 \delta^5 ,

    so that, in closed form,

    .. math:: F(\delta) = \frac{\pi k_p}{4 d^2}
              \left[\frac{q(\delta; R_i, R_j)}{R_i} + \frac{q(\delta; R_j, R_i)}{R_j}\right],
              \qquad dq/d\delta = ABC\,\delta - AC\,\delta^2 - (A + B + C)\,\delta^3 / 3 .

    The shell construction needs r0 >= 0 and d >= R_j (and the same with i and j swapped),
    that is delta <= min(R_i, R_j).
    Step 4 (energy): by Reynolds' transport theorem and phi = 0 on each body's own surface,
    the work of F is the overlap integral of the sum of the potentials,
    U = int_lens (phi_i + phi_j) dV (the energy balance of Munjiza & Andrews). On a shell the
    area inside sphere j is pi r (r - r0)(s - r) / d, so

    .. math:: U = \frac{\pi k_p}{d} \sum_{a} \frac{1}{R_a}
              \left[\frac{r_{0} B \delta^3}{6} + \frac{(B - r_{0})\delta^4}{12}
              - \frac{\delta^5}{20}\right]_a .

    **Small overlap.** A ~ 2R_i, B = 2R_j, C ~ 2(R_i + R_j) give q ~ 4 R_i R_j (R_i + R_j)
    delta^2 / 2 and

    .. math:: F = \pi k_p \delta^2 \left[1 - \frac{2\delta}{3}
              \frac{R_i^3 + R_j^3}{R_i R_j (R_i + R_j)^2} + O(\delta^2)\right],

    leading power 2 with a coefficient pi kp independent of the radii (for equal spheres
    F ~ pi kp delta^2 (1 - delta / 3R)).

    **Sphere-wall.** The wall is the half-space below the plane with the potential
    phi_w = k_p * depth / R_i (the sphere's own length scale: a wall of the sphere's
    material), grad phi_w of magnitude k_p / R_i along the normal. The overlap is the cap of
    height delta; with h = R_i - delta, V_cap = pi delta^2 (3R - delta)/3 and
    int_cap cos(theta) dV = int_h^R pi (r^2 - h^2) dr = pi delta^2 (3R - 2 delta)/3, so

    .. math:: F_w = \frac{k_p}{R_i}\left[V_{cap} + \int_{cap}\cos\theta\, dV\right]
              = \pi k_p \delta^2 (2 - \delta / R_i), \qquad
              U_w = \pi k_p \left(\tfrac23 \delta^3 - \tfrac{\delta^4}{4 R_i}\right),

    exact for delta <= R_i; leading term 2 pi kp delta^2 (twice the pair value: the wall's
    potential gradient adds to the sphere's; a wall with zero potential gradient, the limit
    R_j -> infinity of the pair, would give pi kp delta^2 (1 - 2 delta / 3 R_i)).

    kp = penalty_factor * lambda (``saltation_cli.particles.contact_laws``), 57.69 MPa for
    the paper's material. Beyond delta_max = min(R_i, R_j) (or R_i) the law continues
    linearly with the tangent at delta_max (F, U and the stiffness stay consistent); DEM
    contacts never come close.
    """
    lim = r_i if r_j <= 0.0 else min(r_i, r_j)
    if delta <= lim:
        return _potential_raw(delta, r_i, r_j, kp)
    f0, k0, u0 = _potential_raw(lim, r_i, r_j, kp)
    x = delta - lim
    return f0 + k0 * x, k0, u0 + f0 * x + 0.5 * k0 * x * x


@njit(cache=True)
def _linear_k(params, r_i, r_j):
    k = params[LIN_K]
    if k > 0.0:
        return k
    return params[LIN_E] * effective_radius(r_i, r_j)


@njit(cache=True)
def _hertz_k(params, r_i, r_j):
    """k_H = (4/3) E* sqrt(r_eff), the coefficient of delta^(3/2)."""
    estar = params[HZ_ESTAR_WALL] if r_j <= 0.0 else params[HZ_ESTAR]
    return 4.0 / 3.0 * estar * np.sqrt(effective_radius(r_i, r_j))


@njit(cache=True)
def potential_leading_coefficient(kp, r_j):
    """K of the small-overlap limit F ~ K delta^2: pi kp (two spheres), 2 pi kp (a wall)."""
    return 2.0 * np.pi * kp if r_j <= 0.0 else np.pi * kp


@njit(cache=True, inline="always")
def normal_load(law, params, delta, delta_dot, r_i, r_j, m_eff):
    r"""Normal contact force [N] (positive = repulsive, clipped at zero) of one contact and
    the elastic stiffness dF_e/d(delta) [N/m] (k for the linear law at any overlap, else 0
    for delta <= 0), the elastic part formed once for both.

    Parameters
    ----------
    law : int
        ``LINEAR``, ``HERTZ`` or ``POTENTIAL``.
    params : float64 array
        The law's parameters (layout in the module docstring).
    delta : float
        Overlap [m]; no force for ``delta <= 0``.
    delta_dot : float
        Overlap rate [m/s], positive while approaching.
    r_i, r_j : float
        Radii [m]; ``r_j <= 0`` is a plane wall.
    m_eff : float
        Effective mass m_i m_j / (m_i + m_j) [kg] (m_i against a wall or a fixed sphere).

    Returns
    -------
    (float, float)
        The force F and the stiffness.

    Notes
    -----
    .. math:: F = \max\left(0,\; F_e(\delta) + c(\delta)\, \dot\delta\right)

    - linear: F_e = k delta, c = 2 zeta sqrt(m_eff k);
    - Hertz: F_e = k_H delta^(3/2), k_H = (4/3) E* sqrt(r_eff),
      c = beta sqrt(m_eff k_H) delta^(1/4) (Tsuji et al. 1992);
    - potential: F_e from ``potential_elastic``, c = beta sqrt(m_eff K) delta^(1/2) with
      K delta^2 its small-overlap limit.

    The damping exponent (p - 1)/2 of the leading power p makes the restitution independent
    of the impact speed (exactly for linear and Hertz, to O(delta/R) for the potential law).
    """
    if law == LINEAR:
        k = _linear_k(params, r_i, r_j)
        if delta <= 0.0:
            return 0.0, k
        f = k * delta + 2.0 * params[LIN_ZETA] * np.sqrt(m_eff * k) * delta_dot
    elif delta <= 0.0:
        return 0.0, 0.0
    elif law == HERTZ:
        kh = _hertz_k(params, r_i, r_j)
        f = (
            kh * delta * np.sqrt(delta)
            + params[HZ_BETA] * np.sqrt(m_eff * kh) * np.sqrt(np.sqrt(delta)) * delta_dot
        )
        k = 1.5 * kh * np.sqrt(delta)
    elif law == POTENTIAL:
        kp = params[POT_KP]
        fe, k, _ = potential_elastic(delta, r_i, r_j, kp)
        kl = potential_leading_coefficient(kp, r_j)
        f = fe + params[POT_BETA] * np.sqrt(m_eff * kl * delta) * delta_dot
    else:  # unknown id (the registry validates ids; no raise: it would serialise pranges)
        f = k = np.nan
    return max(f, 0.0), k


@njit(cache=True, inline="always")
def normal_force(law, params, delta, delta_dot, r_i, r_j, m_eff):
    """Normal contact force [N] of one contact (:func:`normal_load`'s force)."""
    return normal_load(law, params, delta, delta_dot, r_i, r_j, m_eff)[0]


@njit(cache=True, inline="always")
def normal_stiffness(law, params, delta, r_i, r_j):
    """dF_elastic/d(delta) [N/m] at ``delta``: k for the linear law, else 0 for delta <= 0
    (:func:`normal_load`'s stiffness)."""
    return normal_load(law, params, delta, 0.0, r_i, r_j, 1.0)[1]


@njit(cache=True, inline="always")
def elastic_energy(law, params, delta, r_i, r_j):
    """Elastic energy [J], the integral of the elastic force from 0 to ``delta``."""
    if delta <= 0.0:
        return 0.0
    if law == LINEAR:
        return 0.5 * _linear_k(params, r_i, r_j) * delta * delta
    if law == HERTZ:
        return 0.4 * _hertz_k(params, r_i, r_j) * delta * delta * np.sqrt(delta)
    if law == POTENTIAL:
        return potential_elastic(delta, r_i, r_j, params[POT_KP])[2]
    return np.nan  # unknown id (validated by the registry; a raise would serialise pranges)


@njit(cache=True, inline="always")
def leading_coefficient(law, params, r_i, r_j):
    """K and p of the small-overlap power law F_e ~ K delta^p of the given law."""
    if law == LINEAR:
        return _linear_k(params, r_i, r_j), 1.0
    if law == HERTZ:
        return _hertz_k(params, r_i, r_j), 1.5
    if law == POTENTIAL:
        return potential_leading_coefficient(params[POT_KP], r_j), 2.0
    return np.nan, np.nan  # unknown id (validated by the registry; no raise in kernels)


# -- numpy twins (the tests compare the kernels with them) --------------------------------


def _potential_elastic_reference(delta, r_i, r_j, kp):
    """(F, dF/d delta) of the potential law from the closed forms of
    :func:`potential_elastic` (Eq. 4 over the lens, or the cap of a wall), continued
    linearly beyond ``min(r_i, r_j)``."""

    def raw(x):
        if r_j <= 0.0:
            f = np.pi * kp * x**2 * (2.0 - x / r_i)
            return f, np.pi * kp * x * (4.0 - 3.0 * x / r_i)
        d = r_i + r_j - x

        def q(ra, rb):
            a, b, c = 2.0 * (ra - x), 2.0 * rb, 2.0 * d
            val = a * b * c * x**2 / 2 + (b * (a + c) - a * c) * x**3 / 3
            val += (b - a - c) * x**4 / 4 - x**5 / 5
            return val, a * b * c * x - a * c * x**2 - (a + b + c) * x**3 / 3

        (qi, dqi), (qj, dqj) = q(r_i, r_j), q(r_j, r_i)
        p, dp = qi / r_i + qj / r_j, dqi / r_i + dqj / r_j
        return np.pi * kp * p / (4 * d**2), np.pi * kp * (dp / (4 * d**2) + p / (2 * d**3))

    lim = r_i if r_j <= 0.0 else min(r_i, r_j)
    if delta <= lim:
        return raw(delta)
    f0, k0 = raw(lim)
    return f0 + k0 * (delta - lim), k0


def _stiffness_coefficient_reference(law, params, r_i, r_j):
    """k of the linear law, k_H of Hertz: the coefficients of delta and delta^(3/2)."""
    r_eff = r_i if r_j <= 0.0 else r_i * r_j / (r_i + r_j)
    if law == LINEAR:
        return params[LIN_K] if params[LIN_K] > 0.0 else params[LIN_E] * r_eff
    estar = params[HZ_ESTAR_WALL] if r_j <= 0.0 else params[HZ_ESTAR]
    return 4.0 / 3.0 * estar * np.sqrt(r_eff)


def normal_stiffness_reference(law, params, delta, r_i, r_j):
    """numpy twin of :func:`normal_stiffness`."""
    if law == LINEAR:
        return _stiffness_coefficient_reference(law, params, r_i, r_j)
    if delta <= 0.0:
        return 0.0
    if law == HERTZ:
        return 1.5 * _stiffness_coefficient_reference(law, params, r_i, r_j) * np.sqrt(delta)
    if law == POTENTIAL:
        return _potential_elastic_reference(delta, r_i, r_j, params[POT_KP])[1]
    raise ValueError(f"unknown contact law id {law}")


def normal_force_reference(law, params, delta, delta_dot, r_i, r_j, m_eff):
    """numpy twin of :func:`normal_force`: ``max(0, F_e + c delta_dot)``."""
    if delta <= 0.0:
        return 0.0
    if law == LINEAR:
        k = _stiffness_coefficient_reference(law, params, r_i, r_j)
        f = k * delta + 2.0 * params[LIN_ZETA] * np.sqrt(m_eff * k) * delta_dot
    elif law == HERTZ:
        kh = _stiffness_coefficient_reference(law, params, r_i, r_j)
        f = kh * delta**1.5 + params[HZ_BETA] * np.sqrt(m_eff * kh) * delta**0.25 * delta_dot
    elif law == POTENTIAL:
        kp = params[POT_KP]
        kl = 2.0 * np.pi * kp if r_j <= 0.0 else np.pi * kp
        fe = _potential_elastic_reference(delta, r_i, r_j, kp)[0]
        f = fe + params[POT_BETA] * np.sqrt(m_eff * kl * delta) * delta_dot
    else:
        raise ValueError(f"unknown contact law id {law}")
    return max(float(f), 0.0)
