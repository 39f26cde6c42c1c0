"""Saltation-trajectory statistics (Ji et al. 2014, Sec. III E and Table II).

A saltation (a *hop*) of one particle runs between two successive instants at which its
vertical velocity changes from negative to positive. To tell saltation from a particle
rattling about a resting position, a hop counts only when the upward contact force of the
collision that starts it exceeds ``threshold`` (1.5 in the paper) times the particle's
submerged weight. For each hop, :func:`detect_hops` measures the length, height, duration,
mean streamwise velocity, take-off and incidence angles and the dynamic friction coefficient
of the starting collision; :func:`hop_statistics` reduces them to means and standard
deviations in the paper's normalisation, and :func:`table_ii_rows` lays them out beside the
paper's Table II (:data:`PAPER_TABLE_II`).

Trajectory file format
----------------------
:func:`write_trajectories` / :func:`read_trajectories` use one HDF5 file holding a group
``trajectories/`` with, for ``P`` particles sampled at ``T`` common instants:

=====================  =============  =====================================================
dataset                shape / dtype  meaning
=====================  =============  =====================================================
``time``               (T,) float     sample instants [s], strictly increasing
``ids``                (P,) int       particle identifiers
``position``           (P, T, 3)      particle centre [m]
``velocity``           (P, T, 3)      particle translational velocity [m/s]
``contact_force``      (P, T, 3)      total contact (collision) force on the particle [N];
                                      all NaN when unknown (e.g. from experiments)
``submerged_weight``   (P,) float     :math:`|(\\rho_p - \\rho_f) V_p g|` [N]
=====================  =============  =====================================================

and the group attributes ``vertical_axis`` (int, the component index of the upward
direction; 1 when y is up), ``streamwise_axis`` (int; 0 when x is the flow direction) and
``units`` = ``"SI"``. Experimental particle-tracking data convert to it directly: resample
the tracks onto a common time base (a particle absent at some instant can be given its own
file or NaN there), fill ``contact_force`` with NaN and call :func:`detect_hops` with
``force_criterion=False``. Files are written to a temporary name in the same directory and
moved into place with :func:`os.replace`, so a failed write leaves the previous file intact.
"""

from __future__ import annotations

import itertools
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from saltation_cli.stats.uncertainty import standard_error

__all__ = [
    "HOP_QUANTITIES",
    "PAPER_SOURCES",
    "PAPER_TABLE_II",
    "PAPER_TS_U_TAU_OVER_D",
    "Hop",
    "Trajectories",
    "detect_hops",
    "hop_statistics",
    "read_trajectories",
    "table_ii_rows",
    "write_trajectories",
]

# Source: Ji, Munjiza, Avital, Xu & Williams (2014), Phys. Rev. E 89, 052202, Table II and
# the text of Sec. III E (columns recovered from the extracted text; D in metres).
PAPER_TABLE_II: dict[str, dict[str, object]] = {
    "Nino and Garcia 1998": {
        "D": 0.5e-3,  # Table II prints 0.5 mm; the text quotes D = 0.53 mm
        "Re_D+": 10.6,
        "Theta_c": 0.05,
        "s": 2.65,
        "tau_w/tau_wc": 1.03,
        "lambda_s/D": (6.43, 3.18),
        "h_s/D": (1.01, 0.32),
        "u_s/u_tau": (5.95, 1.85),
        "theta_out_deg": (27.0, 14.5),
        "theta_in_deg": (13.8, 11.4),
        "mu_d": (0.159, 0.281),
    },
    "Abbott and Francis 1977": {
        "D": 8.28e-3,  # nominal diameter of ellipsoidal pea gravel
        "Re_D+": 523.0,
        "Theta_c": 0.06,
        "s": 2.57,
        "tau_w/tau_wc": 1.08,
        "lambda_s/D": (5.93, None),
        "h_s/D": (1.03, None),
        "u_s/u_tau": None,
        "theta_out_deg": None,
        "theta_in_deg": None,
        "mu_d": None,
    },
    "Luque and van Beek 1976": {
        "D": {"D = 0.9 mm": 0.9e-3, "D = 3.3 mm": 3.3e-3},
        "Re_D+": {"D = 0.9 mm": 19.9, "D = 3.3 mm": 150.0},
        "Theta_c": {"D = 0.9 mm": 0.05, "D = 3.3 mm": 0.06},
        "s": 2.64,
        "tau_w/tau_wc": {"D = 0.9 mm": 1.01, "D = 3.3 mm": 1.03},
        "lambda_s/D": None,
        "h_s/D": None,
        "u_s/u_tau": {
            "regression equation": (3.44, None),
            "D = 3.3 mm": (3.67, None),
            "D = 0.9 mm": (4.26, None),
        },
        "theta_out_deg": None,
        "theta_in_deg": None,
        "mu_d": None,
    },
    "Nino et al. 1994": {
        "D": 31e-3,
        "Re_D+": 6200.0,
        "Theta_c": 0.06,
        "s": 2.65,
        "tau_w/tau_wc": 1.33,
        "lambda_s/D": (5.97, 1.93),
        "h_s/D": (0.89, 0.41),
        "u_s/u_tau": (3.29, 1.01),
        "theta_out_deg": (32.1, 17.9),
        "theta_in_deg": (19.2, 8.33),
        "mu_d": None,
    },
    "Ji et al. 2014": {
        "D": 1.0e-3,
        "Re_D+": 86.5,
        "Theta_c": 0.06,
        "s": 2.65,
        "tau_w/tau_wc": 1.08,
        "lambda_s/D": (6.59, 2.71),
        "h_s/D": (0.86, 0.24),
        "u_s/u_tau": (3.61, 1.26),
        "theta_out_deg": (40.5, 24.1),
        "theta_in_deg": (25.2, 9.19),
        "mu_d": (0.158, 0.148),
    },
}
"""Table II of Ji et al. (2014), one dict per source.

Scalar parameters (``D`` [m], ``Re_D+``, ``Theta_c``, ``s`` = rho_p/rho_f,
``tau_w/tau_wc``) are floats; statistics are ``(mean, std)`` tuples with ``std`` None where
only a mean is reported; ``None`` marks a dash in the table. Luque & van Beek report two
experiments (D = 0.9 mm and 3.3 mm) and a regression value: their entries are dicts from a
case label to the value.
"""

PAPER_SOURCES: tuple[str, ...] = tuple(PAPER_TABLE_II)

PAPER_TS_U_TAU_OVER_D: float = 1.8
"""Mean nondimensional hop duration t_s u_tau / D ≈ 1.8 quoted in the text (Sec. III E)."""

HOP_QUANTITIES: tuple[str, ...] = (
    "length_over_D",
    "height_over_D",
    "velocity_over_u_tau",
    "duration_u_tau_over_D",
    "takeoff_angle_deg",
    "incidence_angle_deg",
    "mu_d",
)
"""Keys of the per-quantity entries of :func:`hop_statistics`."""

# quantity key -> (Table II label, PAPER_TABLE_II key or None)
_TABLE_ROWS: tuple[tuple[str, str, str | None], ...] = (
    ("length_over_D", "λs/D", "lambda_s/D"),
    ("height_over_D", "hs/D", "h_s/D"),
    ("velocity_over_u_tau", "us/uτ", "u_s/u_tau"),
    ("duration_u_tau_over_D", "ts uτ/D", None),
    ("takeoff_angle_deg", "θout (°)", "theta_out_deg"),
    ("incidence_angle_deg", "θin (°)", "theta_in_deg"),
    ("mu_d", "μd", "mu_d"),
)

_GROUP = "trajectories"


@dataclass
class Trajectories:
    """Particle trajectories sampled at common instants.

    Parameters
    ----------
    time : numpy.ndarray
        (T,) sample instants [s], strictly increasing.
    ids : numpy.ndarray
        (P,) particle identifiers.
    position : numpy.ndarray
        (P, T, 3) particle centres [m].
    velocity : numpy.ndarray
        (P, T, 3) translational velocities [m/s].
    contact_force : numpy.ndarray
        (P, T, 3) total contact force on each particle [N]; NaN where unknown.
    submerged_weight : numpy.ndarray
        (P,) submerged weights :math:`|(\\rho_p - \\rho_f) V_p g|` [N].
    vertical_axis : int, optional
        Component index of the upward direction (default 1, y up).
    streamwise_axis : int, optional
        Component index of the streamwise direction (default 0).

    Raises
    ------
    ValueError
        If the shapes are inconsistent, the time is not strictly increasing or the axes
        are not two distinct indices in 0..2.
    """

    time: np.ndarray
    ids: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    contact_force: np.ndarray
    submerged_weight: np.ndarray
    vertical_axis: int = 1
    streamwise_axis: int = 0

    def __post_init__(self) -> None:
        self.time = np.asarray(self.time, dtype=float)
        self.ids = np.asarray(self.ids, dtype=np.int64)
        self.position = np.asarray(self.position, dtype=float)
        self.velocity = np.asarray(self.velocity, dtype=float)
        self.contact_force = np.asarray(self.contact_force, dtype=float)
        self.submerged_weight = np.asarray(self.submerged_weight, dtype=float)
        self.vertical_axis = int(self.vertical_axis)
        self.streamwise_axis = int(self.streamwise_axis)
        if self.time.ndim != 1:
            raise ValueError(f"time must have shape (T,), got {self.time.shape}")
        if self.ids.ndim != 1:
            raise ValueError(f"ids must have shape (P,), got {self.ids.shape}")
        n_p, n_t = self.ids.shape[0], self.time.shape[0]
        for name in ("position", "velocity", "contact_force"):
            shape = getattr(self, name).shape
            if shape != (n_p, n_t, 3):
                raise ValueError(f"{name} must have shape (P, T, 3) = {(n_p, n_t, 3)}, got {shape}")
        if self.submerged_weight.shape != (n_p,):
            raise ValueError(
                f"submerged_weight must have shape (P,) = {(n_p,)}, "
                f"got {self.submerged_weight.shape}"
            )
        if n_t > 1 and not np.all(np.diff(self.time) > 0):
            raise ValueError("time must be strictly increasing")
        axes = (self.vertical_axis, self.streamwise_axis)
        if not all(0 <= a <= 2 for a in axes) or axes[0] == axes[1]:
            raise ValueError(
                f"vertical_axis and streamwise_axis must be distinct indices in 0..2, got {axes}"
            )


@dataclass(frozen=True)
class Hop:
    """One saltation of one particle, between two take-off samples.

    Attributes
    ----------
    particle_id : int
        Identifier of the particle.
    start_index, end_index : int
        Sample indices of the take-off and of the next take-off (landing).
    start_time, end_time : float
        The corresponding instants [s].
    length : float
        Streamwise displacement λ_s between the two instants [m].
    height : float
        Maximum vertical position over the hop minus the position at its start, h_s [m].
    duration : float
        t_s = end_time - start_time [s].
    velocity : float
        Mean streamwise velocity u_s = λ_s / t_s [m/s].
    takeoff_angle_deg : float
        θ_out = atan2(v, u) at the take-off sample [deg].
    incidence_angle_deg : float
        θ_in = atan2(-v, u) at the last sample before the landing [deg].
    mu_d : float
        Dynamic friction coefficient of the starting collision,
        -(u_after - u_before) / (v_after - v_before).
    """

    particle_id: int
    start_index: int
    end_index: int
    start_time: float
    end_time: float
    length: float
    height: float
    duration: float
    velocity: float
    takeoff_angle_deg: float
    incidence_angle_deg: float
    mu_d: float


def write_trajectories(path: str | os.PathLike[str], traj: Trajectories) -> Path:
    """Write trajectories to an HDF5 file in the module's format, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Destination file; replaced if it exists.
    traj : Trajectories
        The trajectories to write.

    Returns
    -------
    pathlib.Path
        The written file.
    """
    from saltation_cli.io.atomic import atomic_h5

    path = Path(path)
    with atomic_h5(path) as f:
        g = f.create_group(_GROUP)
        g.create_dataset("time", data=traj.time)
        g.create_dataset("ids", data=traj.ids)
        for name in ("position", "velocity", "contact_force"):
            g.create_dataset(name, data=getattr(traj, name))
        g.create_dataset("submerged_weight", data=traj.submerged_weight)
        g.attrs["vertical_axis"] = traj.vertical_axis
        g.attrs["streamwise_axis"] = traj.streamwise_axis
        g.attrs["units"] = "SI"
    return path


def read_trajectories(path: str | os.PathLike[str]) -> Trajectories:
    """Read trajectories written in the module's HDF5 format.

    Parameters
    ----------
    path : str or os.PathLike
        The HDF5 file.

    Returns
    -------
    Trajectories
        The trajectories.

    Raises
    ------
    ValueError
        If the group, a dataset or an attribute is missing, a shape is wrong or ``units``
        is not ``"SI"``; the message names the offending item.
    """
    import h5py

    with h5py.File(path, "r") as f:
        if _GROUP not in f:
            raise ValueError(f"{path}: missing group '{_GROUP}/'")
        g = f[_GROUP]
        data: dict[str, np.ndarray] = {}
        for name in (
            "time",
            "ids",
            "position",
            "velocity",
            "contact_force",
            "submerged_weight",
        ):
            if name not in g:
                raise ValueError(f"{path}: missing dataset '{_GROUP}/{name}'")
            data[name] = np.asarray(g[name][()])
        attrs: dict[str, object] = {}
        for name in ("vertical_axis", "streamwise_axis", "units"):
            if name not in g.attrs:
                raise ValueError(f"{path}: missing attribute '{_GROUP}/@{name}'")
            attrs[name] = g.attrs[name]
    units = attrs["units"]
    if isinstance(units, bytes):
        units = units.decode()
    if units != "SI":
        raise ValueError(f"{path}: attribute '{_GROUP}/@units' must be 'SI', got {units!r}")
    try:
        return Trajectories(
            **data,
            vertical_axis=int(attrs["vertical_axis"]),
            streamwise_axis=int(attrs["streamwise_axis"]),
        )
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from exc


def _takeoff_indices(v: np.ndarray) -> np.ndarray:
    """Sample indices k with v[k-1] < 0 <= v[k]."""
    return np.flatnonzero((v[:-1] < 0.0) & (v[1:] >= 0.0)) + 1


def detect_hops(
    traj: Trajectories,
    *,
    threshold: float = 1.5,
    force_criterion: bool = True,
    min_height: float = 0.0,
) -> list[Hop]:
    """Identify the saltations of every particle and measure them.

    Parameters
    ----------
    traj : Trajectories
        The sampled trajectories.
    threshold : float, optional
        A hop counts only when the upward contact force at its start exceeds
        ``threshold`` times the submerged weight (default 1.5, as in the paper).
    force_criterion : bool, optional
        Apply the contact-force criterion (default True). Set False when the contact force
        is unknown (e.g. experimental tracking data with ``contact_force`` all NaN).
    min_height : float, optional
        Keep only hops whose height ``h_s`` exceeds this [m] (default 0: the paper's rule
        alone). A grain rocking in its pocket changes the sign of its vertical velocity
        and can see contact-force peaks above the threshold; a minimum height (the
        ``saltate stats`` default is 0.1 D) keeps those rocking events out.

    Returns
    -------
    list of Hop
        The hops, ordered by particle then time.

    Raises
    ------
    ValueError
        If ``force_criterion`` is True and a particle's vertical contact force is all NaN.

    Notes
    -----
    Per particle, take-off samples are the indices ``k`` with ``v[k-1] < 0 <= v[k]``
    (``v`` the vertical velocity): ``k - 1`` is the last descent sample before the
    collision and ``k`` the first sample after it. A hop runs from one take-off sample to
    the next one (its landing, which is also the next hop's take-off), whether or not that
    next collision passes the force criterion. The criterion uses the maximum upward
    (vertical) contact force over samples ``k - 1`` and ``k`` inclusive, so that a
    collision force sampled on either side of the sign change counts (NaN samples are
    ignored; a window of NaN only fails the criterion).

    For a hop from ``k`` to ``m``: λ_s = x[m] - x[k] (streamwise), h_s = max(y[k..m]) -
    y[k] (vertical), t_s = t[m] - t[k], u_s = λ_s / t_s, θ_out = atan2(v[k], u[k]),
    θ_in = atan2(-v[m-1], u[m-1]), with u and v the streamwise and vertical velocity.

    μ_d = -(u[k] - u[k-1]) / (v[k] - v[k-1]) is the ratio of the tangential to the normal
    momentum change (impulse) of the collision that starts the hop. The paper quotes
    Niño & García's dynamic friction coefficient, whose formula is garbled in the text;
    this is the impulse-ratio reading, not a reconstruction of their formula.
    """
    vert, stream = traj.vertical_axis, traj.streamwise_axis
    t = traj.time
    hops: list[Hop] = []
    for p in range(traj.ids.shape[0]):
        pid = int(traj.ids[p])
        x = traj.position[p, :, stream]
        y = traj.position[p, :, vert]
        u = traj.velocity[p, :, stream]
        v = traj.velocity[p, :, vert]
        fy = traj.contact_force[p, :, vert]
        if force_criterion and fy.size and np.all(np.isnan(fy)):
            raise ValueError(
                f"particle {pid}: vertical contact force is all NaN; "
                "use force_criterion=False for data without contact forces"
            )
        weight = float(traj.submerged_weight[p])
        takeoffs = _takeoff_indices(v)
        for k, m in itertools.pairwise(takeoffs.tolist()):
            if force_criterion:
                window = fy[k - 1 : k + 1]
                window = window[~np.isnan(window)]
                if window.size == 0 or not window.max() > threshold * weight:
                    continue
            height = float(np.max(y[k : m + 1]) - y[k])
            if not height > min_height and min_height > 0.0:
                continue
            duration = float(t[m] - t[k])
            length = float(x[m] - x[k])
            dv = v[k] - v[k - 1]
            mu_d = float(-(u[k] - u[k - 1]) / dv) if dv != 0 else math.nan
            hops.append(
                Hop(
                    particle_id=pid,
                    start_index=k,
                    end_index=m,
                    start_time=float(t[k]),
                    end_time=float(t[m]),
                    length=length,
                    height=height,
                    duration=duration,
                    velocity=length / duration,
                    takeoff_angle_deg=math.degrees(math.atan2(v[k], u[k])),
                    incidence_angle_deg=math.degrees(math.atan2(-v[m - 1], u[m - 1])),
                    mu_d=mu_d,
                )
            )
    return hops


def _mean_std(values: np.ndarray) -> dict[str, float]:
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return {"mean": math.nan, "std": math.nan, "n": 0, "stderr": math.nan}
    return {
        "mean": float(finite.mean()),
        "std": float(finite.std()),
        "n": int(finite.size),
        "stderr": standard_error(finite),
    }


def hop_statistics(hops: list[Hop], D: float, u_tau: float) -> dict[str, object]:
    """Means and standard deviations of the normalised hop quantities.

    Parameters
    ----------
    hops : list of Hop
        Hops from :func:`detect_hops`.
    D : float
        Particle diameter [m].
    u_tau : float
        Bed friction velocity [m/s].

    Returns
    -------
    dict
        ``count`` (number of hops), ``D``, ``u_tau`` and, for each name in
        :data:`HOP_QUANTITIES` (λ_s/D, h_s/D, u_s/u_τ, t_s u_τ/D, θ_out, θ_in in degrees,
        μ_d), a dict ``{"mean", "std", "n", "stderr"}``. The standard deviation is the
        population one (``ddof=0``, numpy's default); ``stderr`` is the standard error of
        the mean, the hops taken as independent events
        (:func:`~saltation_cli.stats.uncertainty.standard_error`; NaN for n < 2).
        Non-finite values (e.g. an undefined μ_d) are left out of that quantity (``n``
        counts the rest); with no values, mean, std and stderr are NaN and ``n`` is 0.
    """
    columns = {
        "length_over_D": [h.length / D for h in hops],
        "height_over_D": [h.height / D for h in hops],
        "velocity_over_u_tau": [h.velocity / u_tau for h in hops],
        "duration_u_tau_over_D": [h.duration * u_tau / D for h in hops],
        "takeoff_angle_deg": [h.takeoff_angle_deg for h in hops],
        "incidence_angle_deg": [h.incidence_angle_deg for h in hops],
        "mu_d": [h.mu_d for h in hops],
    }
    stats: dict[str, object] = {"count": len(hops), "D": float(D), "u_tau": float(u_tau)}
    for name in HOP_QUANTITIES:
        stats[name] = _mean_std(np.asarray(columns[name], dtype=float))
    return stats


def _fmt(x: float) -> str:
    if not math.isfinite(x):
        return "nan"
    text = f"{x:#.3g}"
    return text.rstrip(".") if "e" not in text else text


def _fmt_paper(value: object) -> str:
    """A Table II entry as printed (shortest float repr keeps the paper's digits)."""
    if value is None:
        return "–"
    if isinstance(value, dict):
        return "; ".join(f"{_fmt_paper(v)} ({label})" for label, v in value.items())
    if isinstance(value, tuple):
        mean, std = value
        return repr(mean) if std is None else f"{mean!r} ± {std!r}"
    return repr(value)


def table_ii_rows(stats: dict[str, object]) -> list[dict[str, object]]:
    """Rows comparing this run's hop statistics with Table II of the paper.

    Parameters
    ----------
    stats : dict
        The result of :func:`hop_statistics`.

    Returns
    -------
    list of dict
        One row per quantity (λ_s/D, h_s/D, u_s/u_τ, t_s u_τ/D, θ_out, θ_in, μ_d), with
        keys ``quantity`` (the :data:`HOP_QUANTITIES` name), ``label`` (Table II symbol),
        ``this_run`` (``"mean ± std"``, 3 significant digits), ``this_run_mean``,
        ``this_run_std``, ``this_run_n``, ``this_run_stderr`` (the standard error of the
        mean) and one key per name in :data:`PAPER_SOURCES`
        holding that source's value as text, with the digits printed in the paper (``"–"``
        where not reported). For t_s u_τ/D,
        which Table II lacks, the ``"Ji et al. 2014"`` column holds ``"≈1.8"`` from the
        text.
    """
    rows: list[dict[str, object]] = []
    for quantity, label, paper_key in _TABLE_ROWS:
        entry = stats[quantity]
        assert isinstance(entry, dict)
        row: dict[str, object] = {
            "quantity": quantity,
            "label": label,
            "this_run": f"{_fmt(entry['mean'])} ± {_fmt(entry['std'])}",
            "this_run_mean": entry["mean"],
            "this_run_std": entry["std"],
            "this_run_n": entry["n"],
            "this_run_stderr": entry["stderr"],
        }
        for source in PAPER_SOURCES:
            if paper_key is None:
                row[source] = f"≈{PAPER_TS_U_TAU_OVER_D:g}" if source == "Ji et al. 2014" else "–"
            else:
                row[source] = _fmt_paper(PAPER_TABLE_II[source][paper_key])
        rows.append(row)
    return rows
