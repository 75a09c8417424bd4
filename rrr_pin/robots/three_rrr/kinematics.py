"""Analytic inverse kinematics of the 3-RRR manipulator, with first and second derivatives.

Conventions (docs/conventions.md): theta_i is the angle of G_i -> B_i from +x, beta_i the angle
of B_i -> A_i from +x, both absolute. A leg's working mode is +1 when the z component of
(B_i - G_i) x (A_i - G_i) is positive, i.e. the elbow B_i lies to the right of the line
G_i -> A_i, so ``theta_i = psi_i - w_i * gamma_i`` with psi_i the direction of G_i A_i and
gamma_i the angle at G_i of the triangle G_i B_i A_i.

Velocities come from differentiating A_i = G_i + l1 e(theta_i) + l2 e(beta_i) once and
twice and solving the 2x2 system per leg, whose determinant is l1 l2 sin(beta_i - theta_i).

Singularities:

* serial (a leg stretched or folded): ``|sin(beta_i - theta_i)| < SERIAL_TOL``;
* parallel (type II): the platform Jacobian ``A`` in ``A twist = D thetadot``, with rows
  ``[u_i^T, u_i x (R a_i)]`` (u_i the unit vector along B_i A_i), loses rank. Its third
  column is scaled by 1 / platform_radius to make A dimensionless, and the pose is rejected
  when ``cond(A) > PARALLEL_COND_MAX``.

Implementation: :func:`inverse_kinematics` is scalar code (Python floats and ``math``, the
legs in a loop), about ten times faster than numpy on 3-vectors; the condition number is
computed (by SVD) only when the cheap bound ``||A||_F^3 / |det A|`` exceeds the threshold.
Whenever that fast path meets a problem it hands the call to the vectorised reference
implementation, so every error is raised by the reference code, with its messages.
"""

from __future__ import annotations

import math
from math import acos, atan2, cos, isfinite, sin, sqrt
from operator import itemgetter
from typing import List, NamedTuple, Optional, Sequence

import numpy as np

from ...errors import ParallelSingularityError, SerialSingularityError, UnreachablePoseError
from .params import RobotParams

__all__ = [
    "LegKinematics",
    "PARALLEL_COND_MAX",
    "SERIAL_TOL",
    "inverse_kinematics",
    "jacobian",
    "platform_det",
    "platform_jacobians",
    "platform_vertices",
    "singular_leg",
]


#: Smallest accepted |sin(beta_i - theta_i)| (about 0.06 degrees from stretched/folded).
SERIAL_TOL = 1e-3
#: Largest accepted condition number of the dimensionless platform Jacobian.
PARALLEL_COND_MAX = 1e4


class LegKinematics(NamedTuple):
    """Inverse kinematics of the three legs at one instant.

    Attributes:
        theta: Actuated angles theta_i [rad], shape (3,).
        beta: Distal link angles beta_i [rad], shape (3,).
        thetad: d theta_i / dt [rad/s].
        betad: d beta_i / dt [rad/s].
        thetadd: d^2 theta_i / dt^2 [rad/s^2].
        betadd: d^2 beta_i / dt^2 [rad/s^2].
        A: Platform vertices A_i in {O} [m], shape (3, 2).
        B: Elbows B_i in {O} [m], shape (3, 2).
    """

    theta: np.ndarray
    beta: np.ndarray
    thetad: np.ndarray
    betad: np.ndarray
    thetadd: np.ndarray
    betadd: np.ndarray
    A: np.ndarray
    B: np.ndarray


def _as3(v: Optional[Sequence[float]], name: str) -> np.ndarray:
    if v is None:
        return np.zeros(3)
    a = np.asarray(v, dtype=float).reshape(-1)
    if a.shape != (3,):
        raise ValueError(f"{name} must have 3 components, got shape {a.shape}")
    return a


def platform_vertices(robot: RobotParams, pose: Sequence[float]) -> np.ndarray:
    """Platform vertices A_i in {O} [m], shape (3, 2), for pose (x, y, phi) [m, m, rad]."""
    x, y, phi = pose
    c, s = math.cos(phi), math.sin(phi)
    a = robot.platform_points
    return np.column_stack([x + c * a[:, 0] - s * a[:, 1], y + s * a[:, 0] + c * a[:, 1]])


# -- fast path ------------------------------------------------------------------------
# Scalar code per leg: for three legs, Python floats and ``math`` beat numpy 3-vectors by
# an order of magnitude. Same formulas and operation order as the reference below.

_F64 = np.dtype(np.float64)
_REAL = frozenset((float, int, np.float64))
# Per leg the fast path appends (theta, beta, thetad, betad, thetadd, betadd, Ax, Ay, Bx,
# By); the fields want theta of the three legs first, and so on.
_FIELD_ORDER = itemgetter(
    *(
        [10 * i + k for k in range(6) for i in range(3)]
        + [10 * i + k for i in range(3) for k in (6, 7)]
        + [10 * i + k for i in range(3) for k in (8, 9)]
    )
)


def _geometry(robot: RobotParams) -> tuple:
    """Per-robot constants of the inverse kinematics as Python floats (the robot's own,
    :attr:`~rrr_pin.params.RobotParams.leg_constants`, computed once per instance)."""
    return robot.leg_constants


def _floats3(v, name: str) -> list:
    """The 3 components of v as Python floats (zeros if None), as :func:`_as3` reads them."""
    if v is None:
        return [0.0, 0.0, 0.0]
    tv = type(v)
    if tv is np.ndarray:
        if v.dtype is _F64 and v.shape == (3,):
            return v.tolist()
    elif (tv is tuple or tv is list) and len(v) == 3:
        a, b, c = v
        if type(a) in _REAL and type(b) in _REAL and type(c) in _REAL:
            return [float(a), float(b), float(c)]
    return _as3(v, name).tolist()


def inverse_kinematics(
    robot: RobotParams,
    pose: Sequence[float],
    twist: Optional[Sequence[float]] = None,
    acc: Optional[Sequence[float]] = None,
    check_singularity: bool = True,
) -> LegKinematics:
    """Joint angles and their rates for a platform pose, twist and acceleration.

    Args:
        robot: Robot parameters (geometry and working modes).
        pose: Platform pose (x, y, phi) of the centroid P [m, m, rad].
        twist: Platform velocity (xd, yd, phid) [m/s, m/s, rad/s]; zero if omitted.
        acc: Platform acceleration (xdd, ydd, phidd) [m/s^2, m/s^2, rad/s^2]; zero if omitted.
        check_singularity: Also reject poses near a parallel singularity.

    Returns:
        The legs' angles, rates and accelerations, and the points A_i, B_i.

    Raises:
        UnreachablePoseError: |G_i A_i| outside [|l1 - l2|, l1 + l2].
        SerialSingularityError: a leg stretched or folded (see :data:`SERIAL_TOL`).
        ParallelSingularityError: platform Jacobian ill conditioned
            (see :data:`PARALLEL_COND_MAX`).
    """
    x, y, phi = _floats3(pose, "pose")
    xd, yd, phid = _floats3(twist, "twist")
    xdd, ydd, phidd = _floats3(acc, "acc")
    # Any problem below (non-finite input, reach, serial or parallel singularity) hands the
    # call to the reference implementation, which raises the error (with its message).
    if not isfinite(x + y + phi + xd + yd + phid + xdd + ydd + phidd):
        return _inverse_kinematics_reference(robot, pose, twist, acc, check_singularity)
    l1, l2, rp, legs, l1l2 = _geometry(robot)
    c, s = cos(phi), sin(phi)
    # One loop over the legs. The first problem met (reach, serial singularity) hands the
    # call to the reference, which checks all legs in its own order and raises its error.
    out: List[float] = []
    Ap = []
    p2 = phid * phid
    for gx, gy, ax, ay, wm in legs:
        rax = c * ax - s * ay  # R a_i
        ray = s * ax + c * ay
        Ax = x + rax
        Ay = y + ray
        vx = Ax - gx
        vy = Ay - gy
        d2 = vx * vx + vy * vy
        d = sqrt(d2)
        cos_gamma = (l1 * l1 + d2 - l2 * l2) / (2.0 * l1 * max(d, 1e-300))
        if abs(cos_gamma) > 1.0 or d == 0.0:
            return _inverse_kinematics_reference(robot, pose, twist, acc, check_singularity)
        theta = atan2(vy, vx) - wm * acos(cos_gamma)
        ct = cos(theta)
        st = sin(theta)
        Bx = gx + l1 * ct
        By = gy + l1 * st
        beta = atan2(Ay - By, Ax - Bx)
        sin_bt = sin(beta - theta)
        if abs(sin_bt) < SERIAL_TOL:
            return _inverse_kinematics_reference(robot, pose, twist, acc, check_singularity)
        cb = cos(beta)
        sb = sin(beta)
        # Row of the dimensionless platform Jacobian: [u_i^T, (R a_i x u_i) / rp].
        Ap.append((cb, sb, (rax * sb - ray * cb) / rp))
        # Velocity of A_i: pd + phid E R a_i  (E = rotation by +90 deg).
        Adx = xd - phid * ray
        Ady = yd + phid * rax
        # l1 thetad e_perp(theta) + l2 betad e_perp(beta) = Ad; det = l1 l2 sin(beta - theta).
        det = l1l2 * sin_bt
        thetad = l2 * (cb * Adx + sb * Ady) / det
        betad = -l1 * (ct * Adx + st * Ady) / det
        # Acceleration of A_i: pdd + phidd E R a_i - phid^2 R a_i, with the centripetal
        # terms moved to the right-hand side.
        t2 = l1 * (thetad * thetad)
        b2 = l2 * (betad * betad)
        rx = xdd - phidd * ray - p2 * rax + t2 * ct + b2 * cb
        ry = ydd + phidd * rax - p2 * ray + t2 * st + b2 * sb
        out += (
            theta,
            beta,
            thetad,
            betad,
            l2 * (cb * rx + sb * ry) / det,
            -l1 * (ct * rx + st * ry) / det,
            Ax,
            Ay,
            Bx,
            By,
        )
    if check_singularity:
        # sigma_max <= ||Ap||_F and |det| = s1 s2 s3 <= sigma_max^2 sigma_min, so
        # cond = s1 / s3 <= ||Ap||_F^3 / |det|. The exact (SVD) condition number is needed
        # only when that cheap bound exceeds the threshold, so the decisions are the
        # reference's. (The bound is >= 2.6 cond: round-off in it cannot matter either.)
        (a0, a1, a2), (b0, b1, b2), (c0, c1, c2) = Ap
        det = a0 * (b1 * c2 - b2 * c1) - a1 * (b0 * c2 - b2 * c0) + a2 * (b0 * c1 - b1 * c0)
        fro2 = (
            a0 * a0 + a1 * a1 + a2 * a2 + b0 * b0 + b1 * b1 + b2 * b2 + c0 * c0 + c1 * c1 + c2 * c2
        )
        if not fro2 * sqrt(fro2) <= PARALLEL_COND_MAX * abs(det):
            if not np.linalg.cond(np.array(Ap)) <= PARALLEL_COND_MAX:
                return _inverse_kinematics_reference(robot, pose, twist, acc, check_singularity)
    # One buffer in field order, viewed as the eight (non-overlapping) fields.
    buf = np.array(_FIELD_ORDER(out))
    return LegKinematics(
        buf[0:3],
        buf[3:6],
        buf[6:9],
        buf[9:12],
        buf[12:15],
        buf[15:18],
        buf[18:24].reshape(3, 2),
        buf[24:30].reshape(3, 2),
    )


# -- reference -------------------------------------------------------------------------


def _inverse_kinematics_reference(
    robot: RobotParams,
    pose: Sequence[float],
    twist: Optional[Sequence[float]] = None,
    acc: Optional[Sequence[float]] = None,
    check_singularity: bool = True,
) -> LegKinematics:
    """The vectorised implementation of :func:`inverse_kinematics` (numpy, 3-vectors).

    Kept as the reference: :func:`inverse_kinematics` calls it whenever its scalar fast
    path finds a problem, so errors (their type, leg and message) are produced by this code.
    """
    # the checked 3-vectors under their own names (the parameters keep their types)
    pose_v = _as3(pose, "pose")
    twist_v = _as3(twist, "twist")
    acc_v = _as3(acc, "acc")
    if not (
        np.all(np.isfinite(pose_v)) and np.all(np.isfinite(twist_v)) and np.all(np.isfinite(acc_v))
    ):
        raise UnreachablePoseError("pose, twist or acceleration is not finite", pose=pose_v)
    l1, l2 = robot.l1, robot.l2
    G = robot.base_points
    phi = pose_v[2]
    c, s = math.cos(phi), math.sin(phi)
    a = robot.platform_points
    ra = np.column_stack([c * a[:, 0] - s * a[:, 1], s * a[:, 0] + c * a[:, 1]])  # R a_i
    A = pose_v[:2] + ra
    v = A - G
    d2 = np.einsum("ij,ij->i", v, v)
    d = np.sqrt(d2)
    cos_gamma = (l1 * l1 + d2 - l2 * l2) / (2.0 * l1 * np.maximum(d, 1e-300))
    bad = np.nonzero((np.abs(cos_gamma) > 1.0) | (d == 0.0))[0]
    if bad.size:
        i = int(bad[0])
        raise UnreachablePoseError(
            f"vertex A{i + 1} is {d[i]:.6g} m from G{i + 1}, outside the reach "
            f"[{abs(l1 - l2):.6g}, {l1 + l2:.6g}] m",
            leg=i + 1,
            pose=pose_v,
        )
    wm = np.asarray(robot.working_mode, dtype=float)
    psi = np.arctan2(v[:, 1], v[:, 0])
    theta = psi - wm * np.arccos(cos_gamma)
    B = G + l1 * np.column_stack([np.cos(theta), np.sin(theta)])
    w = A - B
    beta = np.arctan2(w[:, 1], w[:, 0])
    sin_bt = np.sin(beta - theta)
    sing = np.nonzero(np.abs(sin_bt) < SERIAL_TOL)[0]
    if sing.size:
        i = int(sing[0])
        kind = "stretched" if math.cos(beta[i] - theta[i]) > 0 else "folded"
        raise SerialSingularityError(
            f"leg is {kind} (|sin(beta - theta)| = {abs(sin_bt[i]):.3g} < {SERIAL_TOL:g}): "
            "serial singularity",
            leg=i + 1,
            pose=pose_v,
        )
    ct, st = np.cos(theta), np.sin(theta)
    cb, sb = np.cos(beta), np.sin(beta)
    u = np.column_stack([cb, sb])
    if check_singularity:
        Ap = np.column_stack([u, (ra[:, 0] * u[:, 1] - ra[:, 1] * u[:, 0]) / robot.platform_radius])
        cond = np.linalg.cond(Ap)
        if not cond <= PARALLEL_COND_MAX:
            i = singular_leg(Ap) - 1
            raise ParallelSingularityError(
                f"platform Jacobian condition number {cond:.3g} > {PARALLEL_COND_MAX:g}: "
                "parallel singularity",
                leg=i + 1,
                pose=pose_v,
            )
    # Velocity of A_i: pd + phid E R a_i  (E = rotation by +90 deg).
    Ad = twist_v[:2] + twist_v[2] * np.column_stack([-ra[:, 1], ra[:, 0]])
    # l1 thetad e_perp(theta) + l2 betad e_perp(beta) = Ad; det = l1 l2 sin(beta - theta).
    det = l1 * l2 * sin_bt
    thetad = l2 * (cb * Ad[:, 0] + sb * Ad[:, 1]) / det
    betad = -l1 * (ct * Ad[:, 0] + st * Ad[:, 1]) / det
    # Acceleration of A_i: pdd + phidd E R a_i - phid^2 R a_i.
    Add = acc_v[:2] + acc_v[2] * np.column_stack([-ra[:, 1], ra[:, 0]]) - twist_v[2] ** 2 * ra
    # Move the centripetal terms to the right-hand side.
    rhs = Add + l1 * (thetad**2)[:, None] * np.column_stack([ct, st]) + l2 * (betad**2)[:, None] * u
    thetadd = l2 * (cb * rhs[:, 0] + sb * rhs[:, 1]) / det
    betadd = -l1 * (ct * rhs[:, 0] + st * rhs[:, 1]) / det
    return LegKinematics(theta, beta, thetad, betad, thetadd, betadd, A, B)


def platform_det(robot: RobotParams, pose: Sequence[float], kin: LegKinematics) -> float:
    """det of the platform Jacobian A of :func:`platform_jacobians` [m], in scalar code.

    Its sign flips across a parallel singularity.
    """
    phi = float(pose[2])
    c, s = math.cos(phi), math.sin(phi)
    rows = []
    for (ax, ay), b in zip(robot.platform_points.tolist(), kin.beta.tolist(), strict=True):
        rx, ry = c * ax - s * ay, s * ax + c * ay
        ux, uy = math.cos(b), math.sin(b)
        rows.append((ux, uy, rx * uy - ry * ux))
    (a, b_, c_), (d, e, f), (g, h, i) = rows
    return a * (e * i - f * h) - b_ * (d * i - f * g) + c_ * (d * h - e * g)


def singular_leg(Ap: np.ndarray) -> int:
    """The leg (1-based) whose row of the platform Jacobian is closest to the span of the
    other two: the one that names a parallel singularity."""
    res = []
    for i in range(3):
        others = np.delete(Ap, i, axis=0)
        q, _ = np.linalg.qr(others.T)
        r = Ap[i] - q @ (q.T @ Ap[i])
        res.append(np.linalg.norm(r) / np.linalg.norm(Ap[i]))
    return int(np.argmin(res)) + 1


def platform_jacobians(robot: RobotParams, pose: Sequence[float], kin: LegKinematics):
    """Parallel and serial Jacobians ``A`` and ``D`` with ``A twist = D thetadot``.

    Args:
        robot: Robot parameters.
        pose: Platform pose (x, y, phi) [m, m, rad].
        kin: Inverse kinematics at that pose.

    Returns:
        ``(A, D)``: A is (3, 3) with rows [u_i^T, (R a_i) x u_i] [1, 1, m]; D is the diagonal
        (3, 3) matrix of l1 sin(beta_i - theta_i) [m].
    """
    phi = pose[2]
    c, s = math.cos(phi), math.sin(phi)
    a = robot.platform_points
    ra = np.column_stack([c * a[:, 0] - s * a[:, 1], s * a[:, 0] + c * a[:, 1]])
    u = np.column_stack([np.cos(kin.beta), np.sin(kin.beta)])
    Amat = np.column_stack([u, ra[:, 0] * u[:, 1] - ra[:, 1] * u[:, 0]])
    D = np.diag(robot.l1 * np.sin(kin.beta - kin.theta))
    return Amat, D


def jacobian(robot: RobotParams, pose: Sequence[float], kin: Optional[LegKinematics] = None):
    """Manipulator Jacobian J (3, 3) with thetadot = J twist [rad/m, rad/m, 1]."""
    if kin is None:
        kin = inverse_kinematics(robot, pose)
    Amat, D = platform_jacobians(robot, pose, kin)
    return np.linalg.solve(D, Amat)
