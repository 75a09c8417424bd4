"""Torque-limited tracking: closed-loop forward simulation of a run with saturated actuators.

A run plans the platform motion and the sliding masses by inverse dynamics, with no
limit on the base torques. A real actuator saturates: :func:`track` drives the
closed-loop multibody model (the KKT forward dynamics and the RK4 integrator of
:mod:`rrr_pin.simulation`, the ones ``rrr-pin validate`` uses) with a feedback controller
whose base torques are clipped at ``+-tau_max``, and measures how far the platform leaves
its planned path. The same controller and limit drive the run's *baseline* manipulator
(no sliding mass for baseline ``none``, masses locked at s = 0 for ``locked``) along the
same platform path, so the two can be compared.

Controller (the same law for both robots)
    The actuated joints are the base angles theta_i and, on the redundant robot, the
    slider coordinates s_i (6 joints: together they fix the whole closed-loop
    configuration away from singularities). Their references are the plan's:
    theta_i(t) by inverse kinematics of the planned platform pose, s_i(t) by the run's
    slider law. The command is

        u_cmd = u_ff(t) + Lambda(q) (kp e + kd de/dt),   e = q_a,ref(t) - q_a,

    ``u_ff`` the plan's own inverse-dynamics efforts at time t (the run's ``tau``/``f``
    for the redundant robot; the baseline's own inverse dynamics, i.e. the run's
    ``taubar``, for the baseline; both recomputed exactly at every RK4 stage time, as
    ``validate`` does), and ``Lambda(q)`` the inertia of the closed-loop mechanism seen by
    the actuated joints at the *current* state (from the same KKT system as the forward
    dynamics: ``Lambda^-1`` is the actuated block of its inverse). This is the
    computed-torque law linearised about the plan: with no saturation the actuated
    errors obey ``e'' + kd e' + kp e = O(e^2)``, one pair of gains gives the same error
    dynamics on every joint (rad or m) and on both robots, whatever their inertia, so
    the comparison is fair. The applied base torques are ``clip(u_cmd, -tau_max,
    tau_max)`` per actuator; the slider forces ``clip(f_cmd, -f_max, f_max)`` when
    ``f_max`` is given. The controller is continuous-time (evaluated at every RK4 stage).

Gains (:data:`DEFAULT_KP`, :data:`DEFAULT_KD`)
    ``kp = omega^2``, ``kd = 2 zeta omega`` with bandwidth ``omega = 2 pi 10 Hz`` and
    ``zeta = 1`` (critically damped: no overshoot at a corner). 10 Hz sits above the
    content of the reference (a corner of the paper's square lasts 0.2 s, a ramp 0.2 s)
    and well below the rate at which the plan is sampled (dt = 5 ms: omega dt = 0.31)
    and the integrator's substep (omega h = 0.04 at 8 substeps, far inside RK4's
    stability region). On the paper's robot at p1, ``Lambda``'s diagonal on the base
    joints is 3.0-3.5 kg m^2 for the bare robot and 6.0-6.5 kg m^2 with the masses at
    s = 0 (3 kg at l1 = 1 m from each base joint), and 3 kg on the sliders: the default
    is an effective stiffness of 12-26 kN m/rad (12 kN/m on a slider) and a damping of
    380-820 N m s/rad.

Accuracy
    With no saturation and no initial error the feedback stays at the integration error
    and the simulation reproduces ``validate``'s accuracy (about 1e-12 m on the paper
    run). Clipping makes the right-hand side non-smooth where an actuator enters or
    leaves saturation; RK4 is first order across such an instant, which is far below the
    path errors that saturation causes (1e-4 m and more). The kinetic-energy balance
    (work of the applied efforts against the change of kinetic energy) is integrated
    along as a check.

Errors (:class:`TrackingMetrics`), at every integration substep boundary
    ``path error``: distance of the simulated platform centre to the nearest point of
    the planned geometric path, computed exactly against its straight segments and
    circular arcs (:func:`path_distance`: projection onto each segment, radial distance
    to each arc within its angular range, and the pieces' end points; no sampling).
    ``time error``: distance to the planned point at the same time. The RMS path error
    is the time-RMS (trapezoid rule over the substep boundaries).
    ``saturated_fraction``: share of the run's rows at which some base torque is clipped
    (the command at the row's state, ``|tau_cmd_i| >= tau_max``).

Stability (:func:`gains_stable`, :func:`check_gains`)
    Unsaturated, every actuated error obeys ``e'' + kd e' + kp e = 0``; one RK4 substep h
    multiplies its modes by R(h lambda), lambda^2 + kd lambda + kp = 0. Gains with some
    |R(h lambda)| > 1 diverge in the simulation, not in the robot, and are refused with
    the stable range of kp at the given kd (:func:`stable_kp_range`; 0 to 2.088e7 1/s^2
    at the default kd, dt = 5 ms and 8 substeps).

Files (:func:`write_tracking`): ``tracking.json`` (with the digests of the run's
trajectory.csv and summary.json), ``tracking.csv`` (one row per run row: planned pose,
both simulated poses, commanded and applied efforts, errors) and ``tracking.png``, one
set swapped in with the run folder under ``rrr-pin run``'s lock.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import time
from pathlib import Path
from typing import Any, Dict, List, Mapping, NamedTuple, Optional, Tuple, Union

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dgesv

from .dynamics import Baseline, RRRDynamics
from .errors import (
    ConfigError,
    InputFileError,
    OutputError,
    SolverError,
    ValidationError,
    format_value,
)
from .forward_dynamics import ForwardDynamics
from .params import Config
from .provenance import RunInputs, check_sources, check_unchanged, read_run
from .simulation import DEFAULT_SUBSTEPS, NUDGE, PlannedMotion, Schedule, build_schedule
from .trajectory import Arc, Segment
from .trajectory import Path as GeoPath

__all__ = [
    "DEFAULT_BANDWIDTH_HZ",
    "DEFAULT_DAMPING",
    "DEFAULT_KD",
    "DEFAULT_KP",
    "POLYLINE_REFINE",
    "PlannedPath",
    "Plant",
    "RK4_REAL_LIMIT",
    "Reference",
    "TRACKING_FILES",
    "TrackingMetrics",
    "TrackingParams",
    "TrackingReport",
    "TrackingResult",
    "TrackingSetup",
    "check_gains",
    "check_taubar",
    "csv_columns",
    "csv_rows",
    "draw_figure",
    "gains_stable",
    "metrics",
    "path_distance",
    "planned_path",
    "polyline_distance",
    "prepare_tracking",
    "run_robot",
    "simulate_tracking",
    "stable_kp_range",
    "track",
    "track_run",
    "tracking_dict",
    "tracking_target",
    "write_tracking",
]

#: Closed-loop bandwidth of the default gains [Hz].
DEFAULT_BANDWIDTH_HZ = 10.0
#: Damping ratio of the default gains [-].
DEFAULT_DAMPING = 1.0
#: Default proportional gain omega^2 [1/s^2] (see the module docstring).
DEFAULT_KP = (2.0 * math.pi * DEFAULT_BANDWIDTH_HZ) ** 2
#: Default derivative gain 2 zeta omega [1/s].
DEFAULT_KD = 2.0 * DEFAULT_DAMPING * 2.0 * math.pi * DEFAULT_BANDWIDTH_HZ
#: A torque is saturated when |command| >= tau_max (1 - SAT_TOL) (round-off of the clip).
SAT_TOL = 1e-12
#: Tolerance of the check that the run's taubar columns are the baseline's inverse
#: dynamics (same arithmetic on the same numbers: round-off only) [N m, relative to
#: max(1, |taubar|)].
TAUBAR_TOL = 1e-9


@dataclasses.dataclass(frozen=True)
class TrackingParams:
    """Controller, actuator limits and integration settings.

    Attributes:
        tau_max: Base torque limit, > 0 [N m] (each actuator: |tau_i| <= tau_max).
        kp: Proportional gain, >= 0 [1/s^2] (acceleration per unit error, scaled by the
            actuated-joint inertia).
        kd: Derivative gain, >= 0 [1/s].
        f_max: Slider force limit, > 0 [N], or None (unlimited).
        substeps: RK4 substeps per dt (as ``validate --substeps``).

    Raises:
        ConfigError: A value out of range (naming its command-line flag).
    """

    tau_max: float
    kp: float = DEFAULT_KP
    kd: float = DEFAULT_KD
    f_max: Optional[float] = None
    substeps: int = DEFAULT_SUBSTEPS

    def __post_init__(self) -> None:
        def check(name: str, value: Any, strict: bool) -> None:
            ok = isinstance(value, (int, float, np.floating)) and not isinstance(value, bool)
            ok = ok and math.isfinite(value) and (value > 0 if strict else value >= 0)
            if not ok:
                raise ConfigError(
                    f"must be a finite number {'>' if strict else '>='} 0, got "
                    f"{format_value(value)}",
                    key="--" + name.replace("_", "-"),
                )

        check("tau_max", self.tau_max, True)
        check("kp", self.kp, False)
        check("kd", self.kd, False)
        if self.f_max is not None:
            check("f_max", self.f_max, True)
        if not (
            isinstance(self.substeps, (int, np.integer))
            and not isinstance(self.substeps, bool)
            and self.substeps >= 1
        ):
            raise ConfigError(
                f"must be an integer >= 1, got {format_value(self.substeps)}", key="--substeps"
            )


# ---------------------------------------------------------------------------------------
# stability of the gains under the integrator

#: Left end of RK4's stability interval on the negative real axis: the real root of
#: 1 + z/2 + z^2/6 + z^3/24 (|R(z)| = 1 with R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24).
RK4_REAL_LIMIT = float(
    min(r.real for r in np.roots([1.0 / 24.0, 1.0 / 6.0, 0.5, 1.0]) if abs(r.imag) < 1e-12)
)


def _rk4_amplification(z: np.ndarray) -> np.ndarray:
    """|R(z)| of classical RK4 (the factor of one step on y' = lambda y, z = h lambda)."""
    return np.abs(1.0 + z + z * z / 2.0 + z**3 / 6.0 + z**4 / 24.0)


def gains_stable(kp: float, kd: float, h: float) -> bool:
    """Whether RK4 with step ``h`` keeps the controlled error dynamics bounded.

    Without saturation the computed-torque law makes every actuated error obey
    ``e'' + kd e' + kp e = 0`` (module docstring), whatever the robot: its poles are
    the roots lambda of ``lambda^2 + kd lambda + kp``, and RK4 (the controller evaluated
    at every stage) multiplies each mode by R(h lambda) per substep. The simulation is
    stable when both |R(h lambda)| <= 1; saturation only lowers the feedback.

    Args:
        kp: Proportional gain [1/s^2].
        kd: Derivative gain [1/s].
        h: Largest substep [s].
    """
    lam = np.roots([1.0, float(kd), float(kp)])
    return bool(np.all(_rk4_amplification(h * lam) <= 1.0 + 1e-12))


def stable_kp_range(kd: float, h: float) -> Optional[Tuple[float, float]]:
    """The proportional gains [1/s^2] that :func:`gains_stable` accepts at ``kd``, ``h``.

    Below ``kd^2 / 4`` the poles are real, in [-kd, 0]: the larger one in magnitude,
    (kd + sqrt(kd^2 - 4 kp)) / 2, must stay within c = |RK4_REAL_LIMIT| / h, i.e.
    ``kp >= c kd - c^2`` (no gain when kd > 2c). Above, the poles run up the vertical
    line Re(h lambda) = -kd h / 2, which leaves RK4's region once: the upper end is
    found by bisection (to 1e-12 relative).

    Returns:
        ``(kp_low, kp_high)``, or None when no kp is stable at this kd.
    """
    c = -RK4_REAL_LIMIT / h
    if kd > 2.0 * c * (1.0 + 1e-12):
        return None
    low = max(0.0, c * kd - c * c)
    lo = max(low, 0.25 * kd * kd)
    hi = max(2.0 * lo, 16.0 / (h * h))
    while gains_stable(hi, kd, h):  # pragma: no cover - 16 / h^2 is past the region
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if gains_stable(mid, kd, h):
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-12 * hi:
            break
    return low, lo


def check_gains(
    params: TrackingParams, dt: Optional[float] = None, h: Optional[float] = None
) -> None:
    """Refuse gains that the integrator cannot simulate stably (:func:`gains_stable`).

    Args:
        params: Gains and substeps.
        dt: The run's time step [s] (needed when ``h`` is not given).
        h: Largest substep [s] (default ``dt / params.substeps``, the largest substep
            :func:`~rrr_pin.simulation.build_schedule` makes).

    Raises:
        ConfigError: Unstable gains, naming ``--kp`` (with the stable range at this kd
            and the substeps that would make them stable) or ``--kd`` (no stable kp).
    """
    if h is None:
        if dt is None:
            raise ValueError("check_gains needs dt or h")
        step = float(dt) / int(params.substeps)
    else:
        step = float(h)
    kp, kd = float(params.kp), float(params.kd)
    if gains_stable(kp, kd, step):
        return
    if h is None:
        at = (
            f"the RK4 integrator's substep h = dt / substeps = {step * params.substeps:.6g} s / "
            f"{int(params.substeps)} = {step:.4g} s"
        )
    else:
        at = f"the RK4 integrator's largest substep h = {step:.4g} s"
    span = step * int(params.substeps)  # h at other substeps: span / substeps
    need = None
    for n in (2**k for k in range(31)):  # smallest substeps that would be stable
        if n > params.substeps and gains_stable(kp, kd, span / n):
            lo, hi = int(params.substeps), n
            while hi - lo > 1:
                mid = (lo + hi) // 2
                lo, hi = (lo, mid) if gains_stable(kp, kd, span / mid) else (mid, hi)
            need = hi
            break
    more = "" if need is None else f", or --substeps {need} or more"
    rng = stable_kp_range(kd, step)
    if rng is None:
        raise ConfigError(
            f"{kd:.6g} 1/s makes the closed-loop simulation unstable at {at}: no kp is "
            f"stable unless kd <= {-2.0 * RK4_REAL_LIMIT / step:.4g} 1/s{more}",
            key="--kd",
        )
    raise ConfigError(
        f"{kp:.6g} 1/s^2 (with --kd {kd:.6g} 1/s) makes the closed-loop simulation "
        f"unstable at {at}: at this kd, kp must be in [{rng[0]:.4g}, {rng[1]:.4g}] "
        f"1/s^2{more}",
        key="--kp",
    )


# ---------------------------------------------------------------------------------------
# path distance


def _segment_distance(seg: Segment, p: np.ndarray) -> np.ndarray:
    a = np.asarray(seg.start)
    d = np.asarray(seg.end) - a
    w = np.clip(((p - a) @ d) / float(d @ d), 0.0, 1.0)
    return np.hypot(*(p - a - w[:, None] * d).T)


def _arc_distance(arc: Arc, p: np.ndarray) -> np.ndarray:
    c = np.asarray(arc.center)
    r = p - c
    rho = np.hypot(r[:, 0], r[:, 1])
    ang = np.arctan2(r[:, 1], r[:, 0])
    rel = np.mod(arc.direction * (ang - arc.start_angle), 2.0 * math.pi)
    inside = rel <= abs(arc.sweep)
    ends = np.minimum(
        np.hypot(*(p - np.asarray(arc.start)).T), np.hypot(*(p - np.asarray(arc.end)).T)
    )
    return np.where(inside, np.minimum(np.abs(rho - arc.radius), ends), ends)


def path_distance(path: GeoPath, points: np.ndarray) -> np.ndarray:
    """Exact distance of points to a path of segments and arcs.

    Args:
        path: The geometric path.
        points: (n, 2) points [m].

    Returns:
        (n,) distances [m]: the minimum over the pieces of the exact point-to-piece
        distance (segment: clamped projection; arc: radial distance where the point's
        polar angle lies within the arc, else the nearer end point).

    Raises:
        TypeError: A piece that is neither a Segment nor an Arc.
    """
    p = np.asarray(points, float).reshape(-1, 2)
    best = np.full(p.shape[0], np.inf)
    for piece in path.pieces:
        if isinstance(piece, Segment):
            d = _segment_distance(piece, p)
        elif isinstance(piece, Arc):
            d = _arc_distance(piece, p)
        else:  # pragma: no cover - the path module builds segments and arcs only
            raise TypeError(f"no exact distance to a {type(piece).__name__}")
        best = np.minimum(best, d)
    return best


def polyline_distance(polyline: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Exact distance of points to a polyline.

    The nearest point of the polyline lies on a segment whose start vertex is within
    (distance to the nearest vertex + longest segment) of the point: only the segments
    at the vertices a k-d tree finds in that ball are measured (clamped projection).

    Args:
        polyline: (K, 2) vertices [m] (repeated vertices allowed).
        points: (n, 2) points [m].

    Returns:
        (n,) distances [m].
    """
    from scipy.spatial import cKDTree

    poly = np.asarray(polyline, float).reshape(-1, 2)
    p = np.asarray(points, float).reshape(-1, 2)
    tree = cKDTree(poly)
    dnn, _ = tree.query(p)
    if poly.shape[0] == 1:
        return dnn
    a, d = poly[:-1], np.diff(poly, axis=0)
    l2 = np.einsum("ij,ij->i", d, d)
    reach = float(np.sqrt(np.max(l2)))
    nseg = a.shape[0]
    out = np.empty(p.shape[0])
    for i in range(p.shape[0]):
        idx = np.asarray(tree.query_ball_point(p[i], dnn[i] + reach * (1 + 1e-12) + 1e-15), int)
        seg = np.unique(np.clip(np.concatenate([idx, idx - 1]), 0, nseg - 1))
        r = p[i] - a[seg]
        w = np.clip(
            np.einsum("ij,ij->i", r, d[seg]) / np.where(l2[seg] > 0, l2[seg], 1.0), 0.0, 1.0
        )
        e = r - w[:, None] * d[seg]
        out[i] = min(float(np.sqrt(np.min(np.einsum("ij,ij->i", e, e)))), float(dnn[i]))
    return out


class PlannedPath(NamedTuple):
    """The planned geometric path errors are measured against.

    Attributes:
        path: The trajectory's path of segments and arcs (exact distances), or None.
        polyline: Otherwise (a motion file) the planned positions sampled densely
            (K, 2) [m].
        chord_error_m: Largest distance of the planned positions halfway between two
            polyline vertices to the polyline [m] (0 for an exact path): the error of the
            polyline as the path.
    """

    path: Optional[GeoPath]
    polyline: Optional[np.ndarray]
    chord_error_m: float

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Distance [m] of (n, 2) points to the path."""
        if self.path is not None:
            return path_distance(self.path, points)
        assert self.polyline is not None
        return polyline_distance(self.polyline, points)

    def describe(self) -> str:
        """How the distance is computed (for tracking.json)."""
        if self.path is not None:
            return (
                "exact: clamped projection on each segment, radial distance within each "
                "arc's angular range, else the nearer end point"
            )
        assert self.polyline is not None
        return (
            f"exact distance to a polyline of {self.polyline.shape[0]} planned positions "
            f"(dt / {POLYLINE_REFINE} apart; chord error {self.chord_error_m:.2g} m)"
        )


#: Planned positions per row step of the polyline of a path without geometry.
POLYLINE_REFINE = 64


def planned_path(plan: PlannedMotion) -> PlannedPath:
    """The geometric path of the plan: exact for segments and arcs, else a polyline."""
    geo = getattr(plan.trajectory, "path", None)
    if isinstance(geo, GeoPath) and all(isinstance(pc, (Segment, Arc)) for pc in geo.pieces):
        return PlannedPath(geo, None, 0.0)
    n = (plan.n_rows - 1) * POLYLINE_REFINE
    t = np.linspace(float(plan.t[0]), float(plan.t[-1]), n + 1)
    poly = plan.platform(t).pose[:, :2]
    mids = plan.platform(0.5 * (t[:-1] + t[1:])).pose[:, :2]
    chord = float(np.max(polyline_distance(poly, mids))) if n > 0 else 0.0
    return PlannedPath(None, poly, chord)


# ---------------------------------------------------------------------------------------
# plant


class Plant:
    """Closed-loop forward dynamics of the 3-RRR with actuated-space feedback, optionally
    with the sliders locked at s = 0.

    The minimal coordinates are :class:`~rrr_pin.simulation.ForwardDynamics`'s; locked
    coordinates stay at zero (their rows and columns are dropped from the KKT system, so
    a massless slider is no singularity).

    Args:
        dynamics: The robot's closed-loop model.
        lock_sliders: Lock the slider coordinates (baselines); else they are actuated.
    """

    def __init__(self, dynamics: RRRDynamics, lock_sliders: bool):
        self.fd = fd = ForwardDynamics(dynamics, massless_sliders=lock_sliders)
        self.dyn = dynamics
        nv = fd.nv
        locked = set(int(i) for i in dynamics.v_slider) if lock_sliders else set()
        self.lock_sliders = lock_sliders
        self.free = np.array([i for i in range(nv) if i not in locked], dtype=int)
        act = list(dynamics.v_theta) + ([] if lock_sliders else list(dynamics.v_slider))
        self.act = np.asarray(act, dtype=int)
        pos = {int(c): k for k, c in enumerate(self.free)}
        self.act_free = np.array([pos[int(c)] for c in self.act], dtype=int)
        self.n_act = self.act.shape[0]
        nf, m = self.free.shape[0], fd.m
        self.nf = nf
        self._ix = np.ix_(self.free, self.free)
        self._K = np.zeros((nf + m, nf + m))
        self._B = np.zeros((nf + m, 1 + self.n_act))
        self._B[self.act_free, 1 + np.arange(self.n_act)] = 1.0

    def response(self, x: np.ndarray, xd: np.ndarray):
        """Affine response of the free tree accelerations to the actuated efforts.

        Returns:
            ``(v, a0, G)``: tree velocity, free accelerations at zero effort (nf,) and
            their derivative with respect to the efforts (nf, n_act); ``G[act_free]`` is
            the inverse of the actuated-space inertia.
        """
        fd, nf = self.fd, self.nf
        q, v = fd.to_tree(x, xd)
        _, J, _, gam = fd.closure(q, v)
        M = fd.mass_matrix(q)
        h = pin.nonLinearEffects(fd.model, fd.data_dyn, q, v)
        K, B = self._K, self._B
        K[:nf, :nf] = M[self._ix]
        Jf = J[:, self.free]
        K[:nf, nf:] = Jf.T
        K[nf:, :nf] = Jf
        B[:nf, 0] = -h[self.free]
        B[nf:, 0] = -gam
        _, _, X, info = dgesv(K, B)
        if info != 0:
            raise ValidationError(
                "the KKT matrix of the forward dynamics is singular "
                "(closure Jacobian rank-deficient: a singular pose?)"
            )
        return v, X[:nf, 0], X[:nf, 1:]

    def actuated_inertia(self, x: np.ndarray, xd: np.ndarray) -> np.ndarray:
        """Inertia Lambda (n_act, n_act) seen by the actuated joints [kg m^2, kg m, kg]."""
        _, _, G = self.response(x, xd)
        return np.linalg.inv(G[self.act_free])

    def accelerations(
        self,
        x: np.ndarray,
        xd: np.ndarray,
        u_ff: np.ndarray,
        e: np.ndarray,
        ed: np.ndarray,
        kp: float,
        kd: float,
        limit: np.ndarray,
    ):
        """Controller and dynamics at one state.

        Args:
            x, xd: Minimal coordinates and rates.
            u_ff: Feedforward efforts (n_act,) [N m, N].
            e, ed: Actuated errors reference - actual (n_act,) and their rates.
            kp, kd: Gains [1/s^2], [1/s].
            limit: Effort limits (n_act,) [N m, N] (inf: none).

        Returns:
            ``(xdd, u_cmd, u)``: second derivative of the minimal coordinates, the
            commanded and the applied (clipped) efforts.
        """
        v, a0, G = self.response(x, xd)
        A = G[self.act_free]
        u_cmd = u_ff + np.linalg.solve(A, kp * e + kd * ed)
        u = np.clip(u_cmd, -limit, limit)
        if self.n_act > 3:
            dtau = u_cmd[:3] - u[:3]
            if np.any(dtau != 0.0):
                # Clipped base torques: re-solve the slider forces so that the sliders
                # still get the accelerations of the unclipped command (they keep
                # following their plan); the clip acts on the platform alone.
                u_cmd[3:] += np.linalg.solve(A[3:, 3:], A[3:, :3] @ dtau)
                u[3:] = np.clip(u_cmd[3:], -limit[3:], limit[3:])
        a = np.zeros(self.fd.nv)
        a[self.free] = a0 + G @ u
        return self.fd.rates_acceleration(x, v, a), u_cmd, u

    def project(self, x: np.ndarray, xd: np.ndarray):
        """Project onto the closures' position and velocity manifolds, moving only the
        free coordinates (:meth:`ForwardDynamics.project`)."""
        return self.fd.project(x, xd, free=self.free)


# ---------------------------------------------------------------------------------------
# references


class Reference(NamedTuple):
    """What one robot must do, at the RK4 stage times of a schedule.

    Attributes:
        x0, xd0: Planned initial minimal coordinates and rates (nv,).
        q_b, qd_b: Planned actuated coordinates and rates at the substep boundaries
            (M + 1, n_act) [rad, m, rad/s, m/s].
        q_m, qd_m: The same at the substep midpoints (M, n_act).
        u_start, u_mid, u_end: Feedforward efforts (M, n_act) at each substep's start
            (right limit), midpoint and end (left limit) [N m, N].
        u_last: Feedforward at the last row (its own efforts: the motion after the
            plan's end) (n_act,) [N m, N].
    """

    x0: np.ndarray
    xd0: np.ndarray
    q_b: np.ndarray
    qd_b: np.ndarray
    q_m: np.ndarray
    qd_m: np.ndarray
    u_start: np.ndarray
    u_mid: np.ndarray
    u_end: np.ndarray
    u_last: np.ndarray


def _stage_times(plan: PlannedMotion, sched: Schedule):
    """The three input-evaluation times of every substep, as :func:`build_schedule` takes
    them: the ends of a piece of a step (a row time or a trajectory breakpoint) are
    evaluated ``NUDGE * dt`` inside it (one-sided limits)."""
    t = sched.t
    nudge = NUDGE * plan.dt
    m = sched.row.shape[0]
    cuts = set(float(v) for v in plan.t)
    for k in range(plan.n_rows - 1):
        cuts.update(float(v) for v in plan.breakpoints(k))
    start = np.array([t[j] + nudge if float(t[j]) in cuts else t[j] for j in range(m)])
    end = np.array([t[j + 1] - nudge if float(t[j + 1]) in cuts else t[j + 1] for j in range(m)])
    return start, 0.5 * (t[:-1] + t[1:]), end


def _references(
    plan: PlannedMotion, sched: Schedule, plant_m: Plant, plant_b: Plant, baseline: Baseline
):
    """References of the redundant robot and of the baseline on ``sched``."""
    fd_m, fd_b = plant_m.fd, plant_b.fd
    m = sched.row.shape[0]
    srow = np.concatenate([sched.row, [plan.n_rows - 2]])
    mids = 0.5 * (sched.t[:-1] + sched.t[1:])
    zero = np.zeros(3)
    bdyn = baseline.dynamics

    def planned(k: int, tt: float, pose, twist, acc):
        st = plan.dyn.state(pose, twist, acc, *plan.sliders(k, tt))
        x, xd = fd_m.from_tree(st.q, st.v)
        stb = bdyn.state(pose, twist, acc, zero, zero, zero, st.kin)
        xb, xdb = fd_b.from_tree(stb.q, stb.v)
        return x, xd, xb, xdb

    pb = plan.platform(sched.t)
    pm = plan.platform(mids)
    nm, nb = plant_m.n_act, plant_b.n_act
    qb_m, qdb_m = np.empty((m + 1, nm)), np.empty((m + 1, nm))
    qb_b, qdb_b = np.empty((m + 1, nb)), np.empty((m + 1, nb))
    qm_m, qdm_m = np.empty((m, nm)), np.empty((m, nm))
    qm_b, qdm_b = np.empty((m, nb)), np.empty((m, nb))
    x0 = None
    for j in range(m + 1):
        x, xd, xb, xdb = planned(
            int(srow[j]), float(sched.t[j]), pb.pose[j], pb.twist[j], pb.acc[j]
        )
        if j == 0:
            x0 = (x, xd, xb, xdb)
        qb_m[j], qdb_m[j] = x[plant_m.act], xd[plant_m.act]
        qb_b[j], qdb_b[j] = xb[plant_b.act], xdb[plant_b.act]
    for j in range(m):
        x, xd, xb, xdb = planned(
            int(sched.row[j]), float(mids[j]), pm.pose[j], pm.twist[j], pm.acc[j]
        )
        qm_m[j], qdm_m[j] = x[plant_m.act], xd[plant_m.act]
        qm_b[j], qdm_b[j] = xb[plant_b.act], xdb[plant_b.act]
    # baseline feedforward: its own inverse dynamics at the stage times of build_schedule
    ts, tm, te = _stage_times(plan, sched)
    ub = []
    for times in (ts, tm, te):
        p = plan.platform(times)
        ub.append(
            np.array(
                [
                    bdyn.inverse_dynamics(p.pose[j], p.twist[j], p.acc[j], zero, zero, zero).tau
                    for j in range(m)
                ]
            )
        )
    assert x0 is not None
    k = plan.n_rows - 1
    ref_m = Reference(
        x0[0],
        x0[1],
        qb_m,
        qdb_m,
        qm_m,
        qdm_m,
        sched.u_start,
        sched.u_mid,
        sched.u_end,
        plan.row_efforts()[k],
    )
    ref_b = Reference(
        x0[2],
        x0[3],
        qb_b,
        qdb_b,
        qm_b,
        qdm_b,
        ub[0],
        ub[1],
        ub[2],
        baseline.torques(plan.pose[k], plan.twist[k], plan.acc[k]),
    )
    return ref_m, ref_b


def check_taubar(
    plan: PlannedMotion,
    columns: Mapping[str, Any],
    baseline: Baseline,
    path: str = "trajectory.csv",
) -> float:
    """The run's taubar columns must be the baseline's inverse dynamics at the rows.

    Returns:
        The largest difference [N m].

    Raises:
        InputFileError: A row differs by more than :data:`TAUBAR_TOL` (naming the row).
    """
    taubar = np.column_stack([np.asarray(columns[f"taubar{i}"], float) for i in (1, 2, 3)])
    worst = 0.0
    for k in range(plan.n_rows):
        tb = baseline.torques(plan.pose[k], plan.twist[k], plan.acc[k])
        err = float(np.max(np.abs(tb - taubar[k])))
        worst = max(worst, err)
        if err > TAUBAR_TOL * max(1.0, float(np.max(np.abs(taubar[k])))):
            raise InputFileError(
                "taubar differs from the inverse dynamics of baseline "
                f"{format_value(baseline.kind)} by "
                f"{err:.3g} N m (t = {plan.t[k]:.6g} s): wrong configuration?",
                path=path,
                row=k + 1,
            )
    return worst


# ---------------------------------------------------------------------------------------
# simulation


class TrackingResult(NamedTuple):
    """One robot's closed-loop simulation.

    Attributes:
        robot: ``"with_masses"`` or ``"baseline"``.
        t: Substep boundaries (M + 1,) [s].
        pose: Simulated platform pose (M + 1, 3) [m, m, rad].
        s: Simulated slider positions (M + 1, 3) [m] (zeros for a locked baseline).
        row_index: Index into ``t`` of every run row (N,).
        u_cmd: Commanded efforts at the rows (N, n_act) [N m, N].
        u: Applied efforts at the rows (N, n_act).
        stage_saturated: Whether some base torque was clipped at any RK4 stage of each
            substep (M,).
        work: Work of the applied efforts since t[0] (M + 1,) [J].
        kinetic_energy: Kinetic energy (M + 1,) [J].
        constraint_violation: Largest closure gap before projection (M + 1,) [m].
        peak_feedforward: max |u_ff| over every RK4 stage time (n_act,) [N m, N]: the
            plan's continuous-time peak (it can exceed the row peak where the platform
            acceleration jumps inside a step).
        wall_time_s: Integration wall time [s].
    """

    robot: str
    t: np.ndarray
    pose: np.ndarray
    s: np.ndarray
    row_index: np.ndarray
    u_cmd: np.ndarray
    u: np.ndarray
    stage_saturated: np.ndarray
    work: np.ndarray
    kinetic_energy: np.ndarray
    constraint_violation: np.ndarray
    peak_feedforward: np.ndarray
    wall_time_s: float


def simulate_tracking(
    plant: Plant, ref: Reference, sched: Schedule, params: TrackingParams, robot: str
) -> TrackingResult:
    """Integrate one robot under the saturated controller (RK4 on ``sched``, projection
    onto the closures at every row time).

    Args:
        plant: The robot.
        ref: Its references on ``sched``.
        sched: The substeps (:func:`~rrr_pin.simulation.build_schedule`).
        params: Gains and limits.
        robot: Label of the result.
    """
    check_gains(params, h=float(np.max(np.diff(sched.t))))
    t_start = time.perf_counter()
    fd = plant.fd
    act = plant.act
    n_act = plant.n_act
    limit = np.full(n_act, float(params.tau_max))
    if n_act > 3:
        limit[3:] = math.inf if params.f_max is None else float(params.f_max)
    kp, kd = float(params.kp), float(params.kd)
    sat_level = float(params.tau_max) * (1.0 - SAT_TOL)
    n = sched.t.shape[0]
    x, xd = plant.project(ref.x0, ref.xd0)
    X = np.empty((n, fd.nv))
    XD = np.empty((n, fd.nv))
    work, ke, viol = np.zeros(n), np.empty(n), np.empty(n)
    X[0], XD[0] = x, xd
    ke[0], viol[0] = fd.kinetic_energy(x, xd), fd.closure_violation(x)
    rows = [0]
    row_cmd: List[np.ndarray] = []
    row_u: List[np.ndarray] = []
    stage_sat = np.zeros(n - 1, bool)
    row_start = True
    W = 0.0

    def f(x_, xd_, u_ff, q_ref, qd_ref):
        xdd, u_cmd, u = plant.accelerations(
            x_, xd_, u_ff, q_ref - x_[act], qd_ref - xd_[act], kp, kd, limit
        )
        return xdd, float(u @ xd_[act]), u_cmd, u

    for j in range(n - 1):
        h = float(sched.t[j + 1] - sched.t[j])
        qb0, qdb0 = ref.q_b[j], ref.qd_b[j]
        qm, qdm = ref.q_m[j], ref.qd_m[j]
        qb1, qdb1 = ref.q_b[j + 1], ref.qd_b[j + 1]
        a1, p1, c1, u1 = f(x, xd, ref.u_start[j], qb0, qdb0)
        if row_start:
            row_cmd.append(c1)
            row_u.append(u1)
        x2, v2 = x + 0.5 * h * xd, xd + 0.5 * h * a1
        a2, p2, c2, _ = f(x2, v2, ref.u_mid[j], qm, qdm)
        x3, v3 = x + 0.5 * h * v2, xd + 0.5 * h * a2
        a3, p3, c3, _ = f(x3, v3, ref.u_mid[j], qm, qdm)
        x4, v4 = x + h * v3, xd + h * a3
        a4, p4, c4, _ = f(x4, v4, ref.u_end[j], qb1, qdb1)
        stage_sat[j] = max(np.max(np.abs(c[:3])) for c in (c1, c2, c3, c4)) >= sat_level
        x = x + h / 6.0 * (xd + 2.0 * v2 + 2.0 * v3 + v4)
        xd = xd + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        W += h / 6.0 * (p1 + 2.0 * p2 + 2.0 * p3 + p4)
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(xd))):
            raise SolverError(
                f"the closed-loop simulation of {robot} diverged (non-finite state at "
                f"t = {float(sched.t[j + 1]):.6g} s)"
            )
        viol[j + 1] = fd.closure_violation(x)
        row_start = bool(sched.row_end[j])
        if row_start:
            x, xd = plant.project(x, xd)
            rows.append(j + 1)
        X[j + 1], XD[j + 1], work[j + 1] = x, xd, W
        ke[j + 1] = fd.kinetic_energy(x, xd)
    # the last row: the controller at the final state, with the last row's own efforts
    _, _, c_end, u_end = f(x, xd, ref.u_last, ref.q_b[-1], ref.qd_b[-1])
    row_cmd.append(c_end)
    row_u.append(u_end)
    vp = fd.vp
    return TrackingResult(
        robot,
        sched.t,
        X[:, vp : vp + 3].copy(),
        X[:, plant.dyn.v_slider].copy(),
        np.asarray(rows, int),
        np.array(row_cmd),
        np.array(row_u),
        stage_sat,
        work,
        ke,
        viol,
        np.max(
            np.abs(np.concatenate([ref.u_start, ref.u_mid, ref.u_end, ref.u_last[None]])), axis=0
        ),
        time.perf_counter() - t_start,
    )


# ---------------------------------------------------------------------------------------
# metrics


class TrackingMetrics(NamedTuple):
    """Errors of one robot against the plan (see the module docstring).

    Attributes:
        path_error: Distance to the planned path at every substep boundary (M + 1,) [m].
        time_error: Distance to the planned point at the same time (M + 1,) [m].
        orientation_error: |phi - phi_planned| wrapped to [0, pi] (M + 1,) [rad].
        row_saturated: Some |tau_cmd_i| >= tau_max at the row (N,).
    """

    path_error: np.ndarray
    time_error: np.ndarray
    orientation_error: np.ndarray
    row_saturated: np.ndarray

    def summary(self, t: np.ndarray) -> Dict[str, float]:
        """The scalar metrics (tracking.json's block keys) on the times t [s]."""
        pe = self.path_error
        dur = float(t[-1] - t[0])
        ms = (
            float(np.sum(0.5 * (pe[1:] ** 2 + pe[:-1] ** 2) * np.diff(t)) / dur)
            if dur > 0
            else float(pe[0] ** 2)
        )
        return {
            "max_path_error_m": float(np.max(pe)),
            "rms_path_error_m": math.sqrt(ms),
            "max_time_error_m": float(np.max(self.time_error)),
            "max_orientation_error_rad": float(np.max(self.orientation_error)),
            "saturated_fraction": float(np.mean(self.row_saturated)),
        }


def metrics(
    res: TrackingResult, sched: Schedule, path: PlannedPath, tau_max: float
) -> TrackingMetrics:
    """Errors of a simulation against the planned motion on ``sched``."""
    dp = res.pose[:, :2] - sched.pose[:, :2]
    dphi = np.abs(np.angle(np.exp(1j * (res.pose[:, 2] - sched.pose[:, 2]))))
    sat = np.max(np.abs(res.u_cmd[:, :3]), axis=1) >= tau_max * (1.0 - SAT_TOL)
    return TrackingMetrics(path.distance(res.pose[:, :2]), np.hypot(dp[:, 0], dp[:, 1]), dphi, sat)


class TrackingReport(NamedTuple):
    """Both robots tracked under one controller and limit.

    Attributes:
        params: Gains and limits.
        baseline: Baseline kind (``"none"`` or ``"locked"``).
        sched: The substeps (and the planned pose on them).
        run_t: The run's row times (N,) [s].
        with_masses, baseline_result: The simulations.
        with_masses_metrics, baseline_metrics: Their errors.
        lambda_start: Actuated-space inertia of each robot at the start (for the record).
        taubar_check: Largest |taubar - baseline inverse dynamics| over the rows [N m].
        wall_time_s: References plus both integrations [s].
        path_method: How the path errors were measured (:meth:`PlannedPath.describe`).
        inputs: Digests of the run folder's files tracked (:func:`track_run`), written
            into tracking.json and checked again before the files are swapped in; None
            for columns given directly.
    """

    params: TrackingParams
    baseline: str
    sched: Schedule
    run_t: np.ndarray
    with_masses: TrackingResult
    baseline_result: TrackingResult
    with_masses_metrics: TrackingMetrics
    baseline_metrics: TrackingMetrics
    lambda_start: Dict[str, np.ndarray]
    taubar_check: float
    wall_time_s: float
    path_method: str = ""
    inputs: Optional[RunInputs] = None


class TrackingSetup(NamedTuple):
    """Everything about a run that does not depend on the gains and limits.

    Attributes:
        plan: The planned motion.
        sched: The substeps and the plan's feedforward on them.
        plants: Robot label (``"with_masses"``, ``"baseline"``) -> its plant.
        refs: Robot label -> its references on ``sched``.
        baseline: Baseline kind.
        path: The planned geometric path.
        taubar_check: Largest |taubar - baseline inverse dynamics| over the rows [N m].
        build_time_s: Wall time of the setup [s].
    """

    plan: PlannedMotion
    sched: Schedule
    plants: Dict[str, Plant]
    refs: Dict[str, Reference]
    baseline: str
    path: PlannedPath
    taubar_check: float
    build_time_s: float


def prepare_tracking(
    config: Config,
    columns: Mapping[str, Any],
    substeps: int = DEFAULT_SUBSTEPS,
    source: str = "trajectory.csv",
) -> TrackingSetup:
    """Rebuild a run's plan and both robots' references (shared by every rating).

    Args:
        config: The run's configuration.
        columns: The run's columns (the result contract).
        substeps: RK4 substeps per dt.
        source: Name of the columns' file, for messages.

    Raises:
        InputFileError: The columns are not the plan of the configuration.
        ConfigError: The run's robot has no sliding mass.
    """
    t_start = time.perf_counter()
    if not config.robot.ms > 0.0:
        raise ConfigError(
            "tracking needs the run's robot to carry sliding masses, got ms = "
            f"{format_value(config.robot.ms)} kg",
            key="robot.ms",
        )
    try:
        plan = PlannedMotion(config, columns)
    except ValidationError as e:
        raise InputFileError(str(e), path=source) from e
    baseline = Baseline(config.robot, config.redundancy.baseline)
    taubar_err = check_taubar(plan, columns, baseline, source)
    sched = build_schedule(plan, substeps, "planned")
    plant_m = Plant(plan.dyn, lock_sliders=False)
    plant_b = Plant(baseline.dynamics, lock_sliders=True)
    ref_m, ref_b = _references(plan, sched, plant_m, plant_b, baseline)
    return TrackingSetup(
        plan,
        sched,
        {"with_masses": plant_m, "baseline": plant_b},
        {"with_masses": ref_m, "baseline": ref_b},
        baseline.kind,
        planned_path(plan),
        taubar_err,
        time.perf_counter() - t_start,
    )


def run_robot(
    setup: TrackingSetup, params: TrackingParams, robot: str
) -> Tuple[TrackingResult, TrackingMetrics]:
    """Simulate one robot of a setup under ``params`` and measure its errors.

    Args:
        setup: From :func:`prepare_tracking` (same ``substeps`` as ``params``).
        params: Gains and limits.
        robot: ``"with_masses"`` or ``"baseline"``.

    Raises:
        ValueError: ``params.substeps`` differs from the setup's.
    """
    if int(params.substeps) != int(setup.sched.substeps):
        raise ValueError(
            f"params.substeps = {params.substeps} but the setup was built with "
            f"{setup.sched.substeps}"
        )
    res = simulate_tracking(setup.plants[robot], setup.refs[robot], setup.sched, params, robot)
    return res, metrics(res, setup.sched, setup.path, params.tau_max)


def track(
    config: Config,
    columns: Mapping[str, Any],
    params: TrackingParams,
    source: str = "trajectory.csv",
) -> TrackingReport:
    """Track a run's plan with both robots under the saturated controller.

    Args:
        config: The run's configuration.
        columns: The run's columns (the result contract).
        params: Gains and limits.
        source: Name of the columns' file, for messages.

    Raises:
        InputFileError: The columns are not the plan of the configuration.
        ConfigError: The run's robot has no sliding mass.
    """
    t_start = time.perf_counter()
    check_gains(params, config.trajectory.dt)  # before the set-up's seconds
    setup = prepare_tracking(config, columns, params.substeps, source)
    res_m, met_m = run_robot(setup, params, "with_masses")
    res_b, met_b = run_robot(setup, params, "baseline")
    lam = {
        k: setup.plants[k].actuated_inertia(setup.refs[k].x0, setup.refs[k].xd0)
        for k in ("with_masses", "baseline")
    }
    return TrackingReport(
        params,
        setup.baseline,
        setup.sched,
        setup.plan.t,
        res_m,
        res_b,
        met_m,
        met_b,
        lam,
        setup.taubar_check,
        time.perf_counter() - t_start,
        setup.path.describe(),
    )


def track_run(
    run_dir: Union[str, Path],
    params: TrackingParams,
    config_path: Optional[Union[str, Path]] = None,
) -> TrackingReport:
    """:func:`track` on a run folder (trajectory.csv and summary.json, or a TOML file).

    The report records the digests of trajectory.csv and summary.json
    (:func:`~rrr_pin.provenance.read_run`).

    Raises:
        InputFileError: Missing or malformed files, or the run's motion file or DXF
            drawing changed since the run (exit status 6).
        OutputError: The folder changed while it was read (exit status 7).
    """
    cfg, columns, inputs = read_run(run_dir, config_path)
    check_sources(run_dir, cfg)
    rep = track(cfg, columns, params, str(Path(run_dir) / "trajectory.csv"))
    return rep._replace(inputs=inputs)


# ---------------------------------------------------------------------------------------
# output


def _block(res: TrackingResult, met: TrackingMetrics, lam: np.ndarray) -> Dict[str, Any]:
    out: Dict[str, Any] = dict(met.summary(res.t))
    de = res.kinetic_energy - res.kinetic_energy[0]
    out.update(
        {
            "final_position_error_m": float(met.time_error[-1]),
            "max_constraint_violation_m": float(np.max(res.constraint_violation)),
            "max_energy_balance_error_J": float(np.max(np.abs(res.work - de))),
            "saturated_substep_fraction": float(np.mean(res.stage_saturated)),
            "peak_command": [float(v) for v in np.max(np.abs(res.u_cmd), axis=0)],
            "peak_feedforward": [float(v) for v in res.peak_feedforward],
            "actuated_inertia_diagonal_at_start": [float(v) for v in np.diag(lam)],
            "wall_time_s": res.wall_time_s,
        }
    )
    return out


def tracking_dict(rep: TrackingReport) -> Dict[str, Any]:
    """The tracking.json content."""
    p = rep.params
    base = _block(rep.baseline_result, rep.baseline_metrics, rep.lambda_start["baseline"])
    base = {"kind": rep.baseline, **base}
    digests = RunInputs(None, None) if rep.inputs is None else rep.inputs
    return {
        **digests.as_dict(),
        "tau_max": float(p.tau_max),
        "kp": float(p.kp),
        "kd": float(p.kd),
        "f_max": None if p.f_max is None else float(p.f_max),
        "units": {
            "tau_max": "N m",
            "kp": "1/s^2",
            "kd": "1/s",
            "f_max": "N",
            "errors": "m (path, time), rad (orientation)",
        },
        "controller": "u = u_ff(t) + Lambda(q) (kp e + kd de/dt) on the actuated joints "
        "(theta_i; s_i on the redundant robot), base torques clipped at "
        "+-tau_max",
        "with_masses": _block(
            rep.with_masses, rep.with_masses_metrics, rep.lambda_start["with_masses"]
        ),
        "baseline": base,
        "settings": {
            "integrator": "RK4 (classical, fixed step) in minimal coordinates, "
            "projection onto the closures at every row",
            "substeps_per_dt": int(p.substeps),
            "substeps": int(rep.sched.t.shape[0] - 1),
            "error_samples": "every substep boundary",
            "path_distance": rep.path_method,
            "taubar_check_max_error_Nm": rep.taubar_check,
            "wall_time_s": rep.wall_time_s,
        },
    }


def csv_columns() -> List[str]:
    """Columns of tracking.csv."""
    cols = ["t", "x_plan", "y_plan", "phi_plan", "x", "y", "phi", "xbar", "ybar", "phibar"]
    cols += [f"s{i}" for i in (1, 2, 3)]
    for p in ("tau_cmd", "tau", "f_cmd", "f", "taubar_cmd", "taubar"):
        cols += [f"{p}{i}" for i in (1, 2, 3)]
    cols += [
        "path_error",
        "path_error_bar",
        "time_error",
        "time_error_bar",
        "saturated",
        "saturated_bar",
    ]
    return cols


def csv_rows(rep: TrackingReport) -> List[List[object]]:
    """tracking.csv rows, one per run row."""
    m, b = rep.with_masses, rep.baseline_result
    mm, bm = rep.with_masses_metrics, rep.baseline_metrics
    out = []
    for k, j in enumerate(m.row_index):
        jb = int(b.row_index[k])
        row: List[object] = [
            float(rep.run_t[k]),
            *map(float, rep.sched.pose[j]),
            *map(float, m.pose[j]),
            *map(float, b.pose[jb]),
            *map(float, m.s[j]),
            *map(float, m.u_cmd[k, :3]),
            *map(float, m.u[k, :3]),
            *map(float, m.u_cmd[k, 3:]),
            *map(float, m.u[k, 3:]),
            *map(float, b.u_cmd[k]),
            *map(float, b.u[k]),
            float(mm.path_error[j]),
            float(bm.path_error[jb]),
            float(mm.time_error[j]),
            float(bm.time_error[jb]),
            int(mm.row_saturated[k]),
            int(bm.row_saturated[k]),
        ]
        out.append(row)
    return out


def draw_figure(rep: TrackingReport):
    """The planned path and both traces (whole and zoomed on the worst error), and the
    base torques over time with the limit.

    Returns:
        A :class:`matplotlib.figure.Figure` with an Agg canvas (no pyplot).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(13.0, 8.0), layout="constrained")
    FigureCanvasAgg(fig)
    gs = fig.add_gridspec(2, 2)
    ax_all, ax_zoom = fig.add_subplot(gs[0, 0]), fig.add_subplot(gs[0, 1])
    ax_tau = fig.add_subplot(gs[1, :])
    plan = rep.sched.pose
    m, b = rep.with_masses, rep.baseline_result
    mm, bm = rep.with_masses_metrics, rep.baseline_metrics
    lab_b = f"baseline ({rep.baseline})"
    for ax in (ax_all, ax_zoom):
        ax.plot(plan[:, 0], plan[:, 1], "k-", lw=2.5, alpha=0.35, label="planned path")
        ax.plot(b.pose[:, 0], b.pose[:, 1], "-", color="tab:red", lw=1.2, label=lab_b)
        ax.plot(
            m.pose[:, 0], m.pose[:, 1], "--", color="tab:blue", lw=1.2, label="with sliding masses"
        )
        ax.set_aspect("equal")
        ax.grid(True, alpha=0.3)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
    worst_b = int(np.argmax(bm.path_error))
    worst_m = int(np.argmax(mm.path_error))
    j = worst_b if bm.path_error[worst_b] >= mm.path_error[worst_m] else worst_m
    err = max(float(bm.path_error[worst_b]), float(mm.path_error[worst_m]))
    half = max(0.01, 4.0 * err)
    cx, cy = plan[j, 0], plan[j, 1]
    ax_zoom.set_xlim(cx - half, cx + half)
    ax_zoom.set_ylim(cy - half, cy + half)
    from matplotlib.patches import Rectangle

    ax_all.add_patch(
        Rectangle((cx - half, cy - half), 2 * half, 2 * half, fill=False, ec="0.4", lw=0.8)
    )
    ax_all.set_title(
        f"tau_max = {rep.params.tau_max:g} N m: max path error "
        f"{mm.path_error.max():.3g} m with masses, {bm.path_error.max():.3g} m "
        f"baseline",
        fontsize=9,
    )
    ax_zoom.set_title(f"zoom on the worst error (t = {rep.sched.t[j]:.3f} s)", fontsize=9)
    ax_all.legend(fontsize=8)
    t = rep.run_t
    T = rep.params.tau_max
    colours = ("tab:blue", "tab:orange", "tab:green")
    for i in range(3):
        ax_tau.plot(
            t,
            b.u[:, i],
            "-",
            color=colours[i],
            lw=1.0,
            alpha=0.5,
            label=f"taubar{i + 1} applied ({lab_b})",
        )
        ax_tau.plot(
            t, m.u[:, i], "-", color=colours[i], lw=1.8, label=f"tau{i + 1} applied (with masses)"
        )
    for mask, y, c, lab in (
        (bm.row_saturated, -1.08 * T, "tab:red", f"{lab_b} saturated"),
        (mm.row_saturated, -1.14 * T, "tab:blue", "with masses saturated"),
    ):
        if np.any(mask):
            ax_tau.plot(t[mask], np.full(int(mask.sum()), y), "|", color=c, ms=8, label=lab)
    ax_tau.axhline(T, color="k", lw=0.8, ls=":")
    ax_tau.axhline(-T, color="k", lw=0.8, ls=":", label="±tau_max")
    peak = max(float(np.max(np.abs(b.u_cmd[:, :3]))), float(np.max(np.abs(m.u_cmd[:, :3]))))
    lim = min(peak, 1.25 * T) if math.isfinite(T) else peak
    ax_tau.set_ylim(-1.2 * max(lim, 1e-9), 1.2 * max(lim, 1e-9))
    ax_tau.set_xlabel("t [s]")
    ax_tau.set_ylabel("applied base torque [N m]")
    ax_tau.grid(True, alpha=0.3)
    ax_tau.legend(fontsize=7, ncol=4)
    return fig


#: The files of one tracking result, replaced (or dropped) as a set.
TRACKING_FILES = ("tracking.json", "tracking.csv", "tracking.png")


def tracking_target(run_dir: Union[str, Path]) -> Path:
    """The folder :func:`write_tracking` swaps (symbolic links followed), after refusing
    an unusable one (checked again when writing).

    Raises:
        OutputError: Empty path, not a folder, or the current folder (or one containing
            it: the swap would leave the shell in the old folder).
    """
    shown = str(run_dir)
    if shown == "":
        raise OutputError("the run folder path is empty")
    out = Path(os.path.realpath(run_dir))
    if not out.is_dir():
        raise OutputError(f"cannot write into {shown}: not a folder")
    cwd = Path(os.path.realpath(os.getcwd()))
    if out == cwd or out in cwd.parents:
        raise OutputError(
            f"{shown} is the current folder or contains it; the tracking files are "
            "swapped in with the folder as a whole, so name it from outside (e.g. "
            f"rrr-pin track ../{out.name})"
        )
    return out


def write_tracking(
    rep: TrackingReport, run_dir: Union[str, Path], figure: bool = True
) -> List[Path]:
    """Write tracking.json, tracking.csv (and tracking.png) into ``run_dir`` as one set.

    One :func:`~rrr_pin.results.folder_update` of the run folder D whose set is
    :data:`TRACKING_FILES`: the new files are written into a hidden build folder beside
    D, with D's other entries (the run's files hard-linked, so D never lacks one; a
    user's files moved), and the build folder is swapped in with one ``renameat2(2)``.
    The previous tracking files go with the old folder, so a figure not drawn this time
    (``figure=False``) does not stay beside new numbers. The swap happens under the
    locks ``rrr-pin run`` takes (:func:`~rrr_pin.results.folder_lock` on D's parent and
    on D), after checking, with them held, that trajectory.csv and summary.json are
    still the ones tracked (``rep.inputs``). On failure or interruption D is as it was
    and only what this call created is removed.

    Returns:
        The paths written (in D, as ``run_dir`` names it).

    Raises:
        OutputError: D is missing, is the current folder, changed since it was read
            (another run replaced it), or cannot be written.
    """
    from .results import csv_text, folder_update

    out = tracking_target(run_dir)
    texts = {
        "tracking.json": json.dumps(tracking_dict(rep), indent=2) + "\n",
        "tracking.csv": csv_text(csv_columns(), csv_rows(rep)),
    }
    fig = draw_figure(rep) if figure else None
    inputs = rep.inputs

    def unchanged() -> None:
        if inputs is not None:
            check_unchanged(out, inputs, "the tracking files")

    with folder_update(
        run_dir,
        TRACKING_FILES,
        create=False,
        check=unchanged,
        cwd_hint="the tracking files are swapped in with the folder as a whole, so name "
        f"it from outside (e.g. rrr-pin track ../{out.name})",
    ) as up:
        for name, text in texts.items():
            (up.path / name).write_text(text, encoding="utf-8")
        if fig is not None:
            with open(up.path / "tracking.png", "wb") as fh:
                fig.savefig(fh, format="png", dpi=110)
    return [Path(run_dir) / p.name for p in up.written]
