"""Batched kinematics and efforts over many platform states (vectorised numpy).

The efforts of the 3-RRR manipulator with sliding masses are exact polynomials in the
slider state whose coefficients depend only on the platform's motion. With the mass of
leg j at ``r_j = G_j + l1 u(theta_j) + s_j u(beta_j)`` (``u(a) = (cos a, sin a)``,
``u_perp(a) = (-sin a, cos a)``), Lagrange's equations of the closed chain give

    tau_k = tau0_k + sum_j [Ts_kj s_j + Tsd_kj sd_j + Tss_kj s_j^2 + Tssd_kj s_j sd_j]
            + b_k sdd_k,
    f_j   = f0_j + fs_j s_j + fsdd_j sdd_j,

with ``b_k = ms l1 sin(beta_k - theta_k)`` (so ``B = d tau / d sdd`` is diagonal) and
``fsdd_j = ms``. There is no ``s sdd`` term: the track direction ``u(beta)`` is normal to
the lever ``s u_perp(beta)`` through which the mass acts on the elbow.

Derivation (absolute coordinates theta_i, beta_i, s_i per leg and the platform pose
X = (x, y, phi); loop constraints ``c_i = G_i + l1 u(theta_i) + l2 u(beta_i) - P - R a_i``
with multipliers ``mu_i`` in the plane). With ``Q`` the generalised inertial forces
(``M qdd + h`` of each coordinate):

* theta_i (actuated): ``Q_theta_i = tau_i + l1 u_perp(theta_i) . mu_i``
* beta_i (passive):   ``Q_beta_i = l2 u_perp(beta_i) . mu_i``
* s_i (actuated):     ``Q_s_i = f_i``
* platform:           ``Q_xy = -sum mu_i``, ``Q_phi = -sum (E R a_i) . mu_i``

Writing ``mu_i = (Q_beta_i / l2) u_perp(beta_i) + kappa_i u(beta_i)``, the platform rows
are ``A_p kappa = -Q_X - N Q_beta / l2`` with ``A_p`` the platform Jacobian (columns
``[u(beta_i); (R a_i) x u(beta_i)]``, singular exactly at a parallel singularity), and

    tau_i = Q_theta_i - l1 [cos(beta_i - theta_i) Q_beta_i / l2 + sin(beta_i - theta_i) kappa_i].

The sliding mass adds to leg j (``c = cos(beta_j - theta_j)``, ``sn = sin(...)``):
``dQ_theta_j = ms l1 [sn sdd_j + 2 c betad_j sd_j + (betadd_j c - betad_j^2 sn) s_j]``,
``dQ_beta_j = ms [l1 (thetadd_j c + thetad_j^2 sn) s_j + 2 betad_j s_j sd_j + betadd_j s_j^2]``,
``Q_s_j = ms [l1 (thetadd_j sn - thetad_j^2 c) + sdd_j - betad_j^2 s_j]``.
The torques are linear in the Q's, so the coefficients follow from ``d tau / d Q_beta``.

This is written from the equations above, independently of the Pinocchio model
(:class:`rrr_pin.dynamics.RRRDynamics`), which it is tested against to 1e-12.
"""

from __future__ import annotations

from typing import NamedTuple, Optional, Tuple

import numpy as np
from numpy.typing import ArrayLike

from ...errors import KinematicsError, ParallelSingularityError, format_value
from ..polynomials import EffortPolynomials, _mv
from .kinematics import (
    PARALLEL_COND_MAX,
    SERIAL_TOL,
    inverse_kinematics,
    platform_jacobians,
    singular_leg,
)
from .params import RobotParams

__all__ = [
    "EffortPolynomials",
    "PlatformRows",
    "baseline_torques",
    "effort_polynomials",
    "efforts",
    "platform_rows",
    "singularity_values",
]


class PlatformRows(NamedTuple):
    """Inverse kinematics of N platform states.

    Attributes:
        pose: Platform poses (x, y, phi) [m, m, rad], (N, 3).
        twist: Platform velocities [m/s, m/s, rad/s], (N, 3).
        acc: Platform accelerations [m/s^2, m/s^2, rad/s^2], (N, 3).
        theta: Actuated angles theta_i [rad], (N, 3).
        beta: Distal link angles beta_i [rad], (N, 3).
        thetad: d theta_i / dt [rad/s], (N, 3).
        betad: d beta_i / dt [rad/s], (N, 3).
        thetadd: d^2 theta_i / dt^2 [rad/s^2], (N, 3).
        betadd: d^2 beta_i / dt^2 [rad/s^2], (N, 3).
        A: Platform vertices A_i [m], (N, 3, 2).
        B: Elbows B_i [m], (N, 3, 2).
        det: det of the platform Jacobian (rows ``[u_i^T, (R a_i) x u_i]``) [m], (N,);
            its sign flips across a parallel singularity.
    """

    pose: np.ndarray
    twist: np.ndarray
    acc: np.ndarray
    theta: np.ndarray
    beta: np.ndarray
    thetad: np.ndarray
    betad: np.ndarray
    thetadd: np.ndarray
    betadd: np.ndarray
    A: np.ndarray
    B: np.ndarray
    det: np.ndarray

    def __len__(self) -> int:
        return int(self.pose.shape[0])


def _rows3(v: Optional[ArrayLike], n: int, name: str) -> np.ndarray:
    if v is None:
        return np.zeros((n, 3))
    a = np.asarray(v, dtype=float)
    if a.ndim == 1:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != 3 or (n >= 0 and a.shape[0] != n):
        raise ValueError(f"{name} must have shape (N, 3), got {np.shape(v)}")
    return a


def _vertices(robot: RobotParams, phi: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """R(phi) a_i as x and y components, each (N, 3)."""
    a = robot.platform_points
    c, s = np.cos(phi)[:, None], np.sin(phi)[:, None]
    return c * a[:, 0] - s * a[:, 1], s * a[:, 0] + c * a[:, 1]


def platform_rows(
    robot: RobotParams,
    pose: ArrayLike,
    twist: Optional[ArrayLike] = None,
    acc: Optional[ArrayLike] = None,
    times: Optional[ArrayLike] = None,
    check_crossing: bool = True,
) -> PlatformRows:
    """Vectorised inverse kinematics of N platform states, with the singularity checks.

    Every row gets the checks of :func:`rrr_pin.kinematics.inverse_kinematics` (reach,
    serial singularity, ill-conditioned platform Jacobian), with the same formulas and
    thresholds; a row that fails one is handed to that function, which raises the error
    with its message (and the row's time when ``times`` is given). With
    ``check_crossing``, a parallel singularity crossed between two consecutive rows (the
    sign of det A_p flips) raises too: the grid can step over that thin set.

    Args:
        robot: Robot parameters.
        pose: Platform poses (x, y, phi) [m, m, rad], (N, 3).
        twist: Platform velocities [m/s, m/s, rad/s], (N, 3); zero if omitted.
        acc: Platform accelerations [m/s^2, m/s^2, rad/s^2], (N, 3); zero if omitted.
        times: Time of each row [s], (N,), named in errors.
        check_crossing: Also check the det sign between consecutive rows.

    Raises:
        KinematicsError: The first row that is unreachable or singular, or the first
            crossing of a parallel singularity (with its time when ``times`` is given).
    """
    pose = _rows3(pose, -1, "pose")
    n = pose.shape[0]
    twist = _rows3(twist, n, "twist")
    acc = _rows3(acc, n, "acc")
    if not (np.all(np.isfinite(pose)) and np.all(np.isfinite(twist)) and np.all(np.isfinite(acc))):
        bad = ~(np.isfinite(pose).all(1) & np.isfinite(twist).all(1) & np.isfinite(acc).all(1))
        _raise_row(robot, int(np.argmax(bad)), pose, twist, acc, times)
    l1, l2, rp = robot.l1, robot.l2, robot.platform_radius
    G = robot.base_points
    wm = np.asarray(robot.working_mode, float)
    rax, ray = _vertices(robot, pose[:, 2])
    Ax = pose[:, 0:1] + rax
    Ay = pose[:, 1:2] + ray
    vx, vy = Ax - G[:, 0], Ay - G[:, 1]
    d2 = vx * vx + vy * vy
    d = np.sqrt(d2)
    with np.errstate(divide="ignore", invalid="ignore"):
        cos_gamma = (l1 * l1 + d2 - l2 * l2) / (2.0 * l1 * np.maximum(d, 1e-300))
    bad = (np.abs(cos_gamma) > 1.0) | (d == 0.0)
    theta = np.arctan2(vy, vx) - wm * np.arccos(np.clip(cos_gamma, -1.0, 1.0))
    ct, st = np.cos(theta), np.sin(theta)
    Bx, By = G[:, 0] + l1 * ct, G[:, 1] + l1 * st
    beta = np.arctan2(Ay - By, Ax - Bx)
    sin_bt = np.sin(beta - theta)
    bad |= np.abs(sin_bt) < SERIAL_TOL
    cb, sb = np.cos(beta), np.sin(beta)
    m3 = rax * sb - ray * cb
    # det and the cheap bound of the condition number of the dimensionless Jacobian
    # (rows [u_i, (R a_i x u_i) / rp]), as in kinematics.inverse_kinematics.
    det_p = _det3(cb, sb, m3 / rp)
    fro2 = np.sum(cb * cb + sb * sb + (m3 / rp) ** 2, axis=1)
    suspect = ~(fro2 * np.sqrt(fro2) <= PARALLEL_COND_MAX * np.abs(det_p))
    if np.any(suspect):
        idx = np.flatnonzero(suspect & ~bad.any(1))
        if idx.size:
            cond = np.linalg.cond(_scaled_jacobian(cb[idx], sb[idx], m3[idx], rp))
            bad[idx[~(cond <= PARALLEL_COND_MAX)], 0] = True
    if np.any(bad):
        _raise_row(robot, int(np.argmax(bad.any(1))), pose, twist, acc, times)
    xd, yd, phid = twist[:, 0:1], twist[:, 1:2], twist[:, 2:3]
    Adx = xd - phid * ray
    Ady = yd + phid * rax
    det = l1 * l2 * sin_bt
    thetad = l2 * (cb * Adx + sb * Ady) / det
    betad = -l1 * (ct * Adx + st * Ady) / det
    xdd, ydd, phidd = acc[:, 0:1], acc[:, 1:2], acc[:, 2:3]
    t2 = l1 * thetad * thetad
    b2 = l2 * betad * betad
    p2 = phid * phid
    rx = xdd - phidd * ray - p2 * rax + t2 * ct + b2 * cb
    ry = ydd + phidd * rax - p2 * ray + t2 * st + b2 * sb
    thetadd = l2 * (cb * rx + sb * ry) / det
    betadd = -l1 * (ct * rx + st * ry) / det
    rows = PlatformRows(
        pose,
        twist,
        acc,
        theta,
        beta,
        thetad,
        betad,
        thetadd,
        betadd,
        np.stack([Ax, Ay], axis=2),
        np.stack([Bx, By], axis=2),
        _det3(cb, sb, m3),
    )
    if check_crossing and n > 1:
        flip = np.flatnonzero(np.sign(rows.det[1:]) != np.sign(rows.det[:-1]))
        if flip.size:
            k = int(flip[0]) + 1
            _raise_crossing(robot, rows, k, times)
    return rows


def _det3(c0: np.ndarray, c1: np.ndarray, c2: np.ndarray) -> np.ndarray:
    """det of the (N, 3, 3) matrices with rows i = (c0[:, i], c1[:, i], c2[:, i])."""
    a, b, c = c0[:, 0], c1[:, 0], c2[:, 0]
    d, e, f = c0[:, 1], c1[:, 1], c2[:, 1]
    g, h, i = c0[:, 2], c1[:, 2], c2[:, 2]
    return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)


def _scaled_jacobian(cb: np.ndarray, sb: np.ndarray, m3: np.ndarray, rp: float) -> np.ndarray:
    """The dimensionless platform Jacobian of each row, (N, 3, 3): rows
    ``[cos(beta_i), sin(beta_i), m3_i / rp]`` with ``m3_i = (R a_i) x u_i``, whose
    condition number :func:`platform_rows` bounds and :func:`singularity_values` reports
    (one matrix for both, so a reported value is the one the check compared)."""
    return np.stack([cb, sb, m3 / rp], axis=2)


def singularity_values(robot: RobotParams, rows: PlatformRows) -> Tuple[np.ndarray, np.ndarray]:
    """How far each row is from the singularities :func:`platform_rows` refuses, in the
    quantities its checks compare with their thresholds.

    Args:
        robot: Robot parameters.
        rows: Rows of :func:`platform_rows`.

    Returns:
        ``(serial, parallel)``: serial (N, 3) ``|sin(beta_i - theta_i)|`` per leg [-]
        (refused below :data:`~rrr_pin.kinematics.SERIAL_TOL`); parallel (N,)
        ``1 / cond`` of the dimensionless platform Jacobian, rows
        ``[u_i^T, (R a_i x u_i) / platform_radius]`` [-] (refused below
        ``1 / PARALLEL_COND_MAX``).
    """
    serial = np.abs(np.sin(rows.beta - rows.theta))
    # the checks' matrix (the one _scaled_jacobian) and their np.linalg.cond (2-norm, by
    # SVD), so each value compares with its limit exactly as the checks decided
    rax, ray = _vertices(robot, rows.pose[:, 2])
    cb, sb = np.cos(rows.beta), np.sin(rows.beta)
    m3 = rax * sb - ray * cb
    if cb.shape[0] == 0:
        return serial, np.zeros(0)
    cond = np.linalg.cond(_scaled_jacobian(cb, sb, m3, robot.platform_radius))
    return serial, 1.0 / cond


def _raise_row(robot: RobotParams, k: int, pose, twist, acc, times) -> None:
    """Raise the scalar inverse kinematics' error for row k (with its time)."""
    try:
        inverse_kinematics(robot, pose[k], twist[k], acc[k])
    except KinematicsError as e:
        raise (e.at_time(float(times[k])) if times is not None else e) from e
    except ValueError as e:  # non-finite input
        at = f" at t = {float(times[k]):.6g} s" if times is not None else f" in row {k}"
        raise KinematicsError(f"non-finite platform state{at}") from e
    # The batched checks are the scalar ones; a row they reject and the scalar code
    # accepts would be a bug here, not a user error.
    raise RuntimeError(f"row {k}: batched and scalar inverse kinematics disagree")


def _raise_crossing(robot: RobotParams, rows: PlatformRows, k: int, times) -> None:
    t1 = float(times[k]) if times is not None else float(k)
    t0 = float(times[k - 1]) if times is not None else float(k - 1)
    unit = " s" if times is not None else ""
    what = "t" if times is not None else "row"
    kin = inverse_kinematics(robot, rows.pose[k], check_singularity=False)
    raise ParallelSingularityError(
        f"the path crosses a parallel singularity between {what} = {t0:.6g}{unit} and "
        f"{what} = {t1:.6g}{unit} (det of the platform Jacobian changes sign)",
        leg=singular_leg(platform_jacobians(robot, rows.pose[k], kin)[0]),
        pose=tuple(float(x) for x in rows.pose[k]),
        time=t1 if times is not None else None,
    )


def _inv3(M: np.ndarray) -> np.ndarray:
    """Inverses of (N, 3, 3) matrices by their adjugate (a third of np.linalg.inv's time
    for 3x3; the rows reaching here passed the conditioning check)."""
    a, b, c = M[:, 0, 0], M[:, 0, 1], M[:, 0, 2]
    d, e, f = M[:, 1, 0], M[:, 1, 1], M[:, 1, 2]
    g, h, i = M[:, 2, 0], M[:, 2, 1], M[:, 2, 2]
    A, B, C = e * i - f * h, f * g - d * i, d * h - e * g
    inv_det = 1.0 / (a * A + b * B + c * C)
    adj = np.stack(
        [
            A,
            c * h - b * i,
            b * f - c * e,
            B,
            a * i - c * g,
            c * d - a * f,
            C,
            b * g - a * h,
            a * e - b * d,
        ],
        axis=1,
    ).reshape(-1, 3, 3)
    return adj * inv_det[:, None, None]


class _ClosureMap:
    """Per-row linear map of the generalised inertial forces to the base torques.

    ``tau = Q_theta + apply(Q_beta, Q_X)`` (the theta rows carry the actuators, so
    d tau / d Q_theta is the identity); :attr:`W` is d tau / d Q_beta, (N, 3, 3).
    """

    def __init__(self, robot: RobotParams, rows: PlatformRows):
        self.l1, self.l2 = robot.l1, robot.l2
        rax, ray = _vertices(robot, rows.pose[:, 2])
        cb, sb = np.cos(rows.beta), np.sin(rows.beta)
        dlt = rows.beta - rows.theta
        self.c, self.sn = np.cos(dlt), np.sin(dlt)
        # Platform Jacobian A_p (a column per leg) and N_p, the same with u_perp(beta).
        self.Ainv = _inv3(np.stack([cb, sb, rax * sb - ray * cb], axis=1))
        self.Np = np.stack([-sb, cb, ray * sb + rax * cb], axis=1)

    def apply(self, Q_beta: np.ndarray, Q_X: np.ndarray) -> np.ndarray:
        """``tau - Q_theta`` [N m] for generalised forces Q_beta, Q_X, each (N, 3)."""
        # kappa = -A_p^-1 (Q_X + N_p Q_beta / l2); tau = Q_theta - l1 (c Q_beta / l2 + sn kappa)
        kappa = -_mv(self.Ainv, Q_X + _mv(self.Np, Q_beta) / self.l2)
        return -self.l1 * (self.c * Q_beta / self.l2 + self.sn * kappa)

    @property
    def W(self) -> np.ndarray:
        """d tau / d Q_beta, (N, 3, 3)."""
        AinvN = self.Ainv @ self.Np
        return -(self.l1 / self.l2) * (self.c[:, :, None] * np.eye(3) - self.sn[:, :, None] * AinvN)


def _generalised_forces(robot: RobotParams, rows: PlatformRows, s=None, sd=None, sdd=None):
    """``(Q_theta, Q_beta, Q_X, Q_s)`` [N m, N m, (N, N, N m), N] of the motion, each (N, 3),
    the slider state omitted meaning at rest at s = 0 (module docstring)."""
    l1, ms = robot.l1, robot.ms
    I1, I2, Ie = robot.inertias
    thd, thdd, bd, bdd = rows.thetad, rows.thetadd, rows.betad, rows.betadd
    # The proximal rod about G_i, the distal track (centre of mass at B_i) and the
    # sliding mass at B_i move with theta; the track also turns with beta.
    J_theta = I1 + robot.m1 * (l1 / 2.0) ** 2 + (robot.m2 + ms) * l1 * l1
    Q_theta = J_theta * thdd
    Q_beta = I2 * bdd
    Q_X = np.column_stack(
        [robot.me * rows.acc[:, 0], robot.me * rows.acc[:, 1], Ie * rows.acc[:, 2]]
    )
    dlt = rows.beta - rows.theta
    c, sn = np.cos(dlt), np.sin(dlt)
    Q_s = ms * l1 * (thdd * sn - thd * thd * c)
    if s is not None:
        s, sd, sdd = (np.asarray(x, float) for x in (s, sd, sdd))
        Q_theta = Q_theta + ms * l1 * (sn * sdd + 2.0 * c * bd * sd + (bdd * c - bd * bd * sn) * s)
        Q_beta = Q_beta + ms * s * (l1 * (thdd * c + thd * thd * sn) + 2.0 * bd * sd + bdd * s)
        Q_s = Q_s + ms * (sdd - bd * bd * s)
    return Q_theta, Q_beta, Q_X, Q_s


def efforts(
    robot: RobotParams, rows: PlatformRows, s: ArrayLike, sd: ArrayLike, sdd: ArrayLike
) -> Tuple[np.ndarray, np.ndarray]:
    """Base torques tau [N m] and slider forces f [N] of N states in one call.

    The direct evaluation (no coefficient arrays): cheaper than
    :func:`effort_polynomials` when each platform row is evaluated at one slider state.

    Args:
        robot: Robot parameters.
        rows: The platform rows (:func:`platform_rows`).
        s: Slider positions [m], (N, 3).
        sd: Slider velocities [m/s], (N, 3).
        sdd: Slider accelerations [m/s^2], (N, 3).
    """
    Q_theta, Q_beta, Q_X, Q_s = _generalised_forces(robot, rows, s, sd, sdd)
    return Q_theta + _ClosureMap(robot, rows).apply(Q_beta, Q_X), Q_s


def effort_polynomials(robot: RobotParams, rows: PlatformRows) -> EffortPolynomials:
    """The polynomial coefficients of the efforts on every row (module docstring).

    Args:
        robot: Robot parameters (masses, inertias, lengths).
        rows: The platform rows' inverse kinematics (:func:`platform_rows`).
    """
    l1, ms = robot.l1, robot.ms
    cmap = _ClosureMap(robot, rows)
    W = cmap.W
    c, sn = cmap.c, cmap.sn
    thd, thdd, bd, bdd = rows.thetad, rows.thetadd, rows.betad, rows.betadd
    Q_theta, Q_beta, Q_X, f0 = _generalised_forces(robot, rows)
    tau0 = Q_theta + cmap.apply(Q_beta, Q_X)
    # The mass terms of Q_beta_j enter tau through column j of W.
    eye = np.eye(3)
    qb_s = ms * l1 * (thdd * c + thd * thd * sn)  # d Q_beta_j / d s_j
    Ts = (ms * l1 * (bdd * c - bd * bd * sn))[:, :, None] * eye + W * qb_s[:, None, :]
    Tsd = (2.0 * ms * l1 * c * bd)[:, :, None] * eye
    Tss = W * (ms * bdd)[:, None, :]
    Tssd = W * (2.0 * ms * bd)[:, None, :]
    return EffortPolynomials(
        tau0, Ts, Tsd, Tss, Tssd, ms * l1 * sn, f0, -ms * bd * bd, np.full_like(f0, ms)
    )


def baseline_torques(robot: RobotParams, rows: PlatformRows, kind: str = "none") -> np.ndarray:
    """Torques of the manipulator without internal redundancy on every row [N m], (N, 3).

    Args:
        robot: Parameters of the redundant robot.
        rows: The platform rows (:func:`platform_rows`).
        kind: ``"none"`` (no sliding mass) or ``"locked"`` (the masses held at s = 0).
    """
    if kind not in ("none", "locked"):
        raise ValueError(f"baseline must be 'none' or 'locked', got {format_value(kind)}")
    bare = robot if kind == "locked" else robot.with_(ms=0.0)
    Q_theta, Q_beta, Q_X, _ = _generalised_forces(bare, rows)
    return Q_theta + _ClosureMap(bare, rows).apply(Q_beta, Q_X)
