"""Closed-form inverse kinematics of the five-bar, with derivatives, vectorised over rows.

Conventions: G1 = (0, 0), G2 = (base_distance, 0); theta_i is the angle of G_i -> B_i and
beta_i that of B_i -> C, both absolute from +x, e(a) = (cos a, sin a) and
e_perp(a) = (-sin a, cos a). Leg i closes as ``C = G_i + l1 e(theta_i) + l2 e(beta_i)``.
Its working mode w_i is the sign of z((B_i - G_i) x (C - G_i)): with psi_i the direction
of G_i C and gamma_i the angle at G_i of the triangle G_i B_i C,
``theta_i = psi_i - w_i gamma_i``.

Rates: differentiating the closure once, ``Cd = l1 thetad_i e_perp(theta_i) +
l2 betad_i e_perp(beta_i)``, a 2x2 system per leg with determinant
``l1 l2 sin(beta_i - theta_i)``; twice, the same system with the centripetal terms
``l1 thetad_i^2 e(theta_i) + l2 betad_i^2 e(beta_i)`` added to Cdd.

Singularities:

* serial (leg i stretched or folded): ``|sin(beta_i - theta_i)| < SERIAL_TOL``;
* parallel (the distal links aligned): the parallel Jacobian ``A`` of
  ``A Cd = diag(l1 sin(beta_i - theta_i)) thetad``, with rows e(beta_i)^T, has
  ``det A = sin(beta2 - beta1)``, refused when ``|det A| < PARALLEL_TOL``. (The closure's
  Jacobian with respect to the passive angles (beta1, beta2), of
  ``B1 + l2 e(beta1) - B2 - l2 e(beta2)``, has determinant ``-l2^2 det A``.) Between two
  rows that pass, a sign change of det A is a parallel singularity stepped over.
"""

from __future__ import annotations

from typing import NamedTuple, Optional

import numpy as np
from numpy.typing import ArrayLike

from ...errors import (
    KinematicsError,
    ParallelSingularityError,
    SerialSingularityError,
    UnreachablePoseError,
)
from ...mechanism import PointFault
from .params import FiveBarParams

__all__ = [
    "CROSSING",
    "FiveBarKinematics",
    "PARALLEL_TOL",
    "SERIAL_TOL",
    "base_points",
    "inverse_kinematics",
    "point_fault",
]

#: Smallest accepted |sin(beta_i - theta_i)| (about 0.06 degrees from stretched/folded),
#: as the 3-RRR's.
SERIAL_TOL = 1e-3
#: Smallest accepted |sin(beta2 - beta1)| = |det A| (distal links 0.06 degrees from
#: aligned: the end point's stiffness along the common direction is then lost).
PARALLEL_TOL = 1e-3
#: What a parallel singularity crossed between two points changes (the message of a
#: crossed :class:`~rrr_pin.mechanism.PointFault`).
CROSSING = "det of the parallel Jacobian, sin(beta2 - beta1), changes sign"


class FiveBarKinematics(NamedTuple):
    """Inverse kinematics of N rows (each array's first axis is the row).

    Attributes:
        pose: End point C = (x, y) [m], (N, 2).
        twist: Its velocity [m/s], (N, 2).
        acc: Its acceleration [m/s^2], (N, 2).
        theta: Proximal angles theta_i [rad], (N, 2).
        beta: Distal angles beta_i [rad], (N, 2).
        thetad: d theta_i / dt [rad/s], (N, 2).
        betad: d beta_i / dt [rad/s], (N, 2).
        thetadd: d^2 theta_i / dt^2 [rad/s^2], (N, 2).
        betadd: d^2 beta_i / dt^2 [rad/s^2], (N, 2).
        B: Elbows B_i [m], (N, 2, 2) (row, leg, x/y).
        det: det A = sin(beta2 - beta1) [1], (N,): its sign flips across a parallel
            singularity.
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
    B: np.ndarray
    det: np.ndarray

    def __len__(self) -> int:
        return int(self.pose.shape[0])


def base_points(params: FiveBarParams) -> np.ndarray:
    """G1, G2 as a (2, 2) array [m]."""
    return np.array([[0.0, 0.0], [params.base_distance, 0.0]])


def _rows2(v: Optional[ArrayLike], n: int, name: str) -> np.ndarray:
    if v is None:
        return np.zeros((max(n, 0), 2))
    a = np.asarray(v, dtype=float)
    if a.ndim == 1:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != 2 or (n >= 0 and a.shape[0] != n):
        raise ValueError(f"{name} must have shape (N, 2), got {np.shape(v)}")
    return a


def inverse_kinematics(
    params: FiveBarParams,
    pose: ArrayLike,
    twist: Optional[ArrayLike] = None,
    acc: Optional[ArrayLike] = None,
    times: Optional[ArrayLike] = None,
    check_crossing: bool = True,
) -> FiveBarKinematics:
    """Joint angles and their first and second time derivatives of N end-point states.

    Args:
        params: The five-bar's parameters (geometry and working modes).
        pose: End points (x, y) [m], (N, 2) (or one point, (2,)).
        twist: Their velocities [m/s], (N, 2); zero if omitted.
        acc: Their accelerations [m/s^2], (N, 2); zero if omitted.
        times: Time of each row [s], (N,), named in errors.
        check_crossing: Also refuse a sign change of det A between consecutive rows.

    Returns:
        The angles, their rates and accelerations, the elbows and det A of every row.

    Raises:
        UnreachablePoseError: A state is not finite, or C out of a leg's reach
            (|G_i C| outside [|l1 - l2|, l1 + l2], or C on G_i).
        SerialSingularityError: A leg stretched or folded (:data:`SERIAL_TOL`).
        ParallelSingularityError: The distal links aligned (:data:`PARALLEL_TOL`), or
            a parallel singularity crossed between two rows.
        ValueError: Arrays of the wrong shape (a caller's bug, not a user's input).
    """
    pose = _rows2(pose, -1, "pose")
    n = pose.shape[0]
    twist = _rows2(twist, n, "twist")
    acc = _rows2(acc, n, "acc")
    if times is not None and np.shape(times) != (n,):
        raise ValueError(f"times must have shape ({n},), got {np.shape(times)}")
    l1, l2 = params.l1, params.l2
    G = base_points(params)
    wm = np.asarray(params.working_mode, dtype=float)
    finite = np.isfinite(pose).all(1) & np.isfinite(twist).all(1) & np.isfinite(acc).all(1)
    x, y = pose[:, 0:1], pose[:, 1:2]
    vx, vy = x - G[:, 0], y - G[:, 1]
    d2 = vx * vx + vy * vy
    d = np.sqrt(d2)
    with np.errstate(divide="ignore", invalid="ignore"):
        cos_gamma = (l1 * l1 + d2 - l2 * l2) / (2.0 * l1 * np.maximum(d, 1e-300))
        reach = ~(np.abs(cos_gamma) <= 1.0) | (d == 0.0)
        theta = np.arctan2(vy, vx) - wm * np.arccos(np.clip(cos_gamma, -1.0, 1.0))
        ct, st = np.cos(theta), np.sin(theta)
        Bx, By = G[:, 0] + l1 * ct, G[:, 1] + l1 * st
        beta = np.arctan2(y - By, x - Bx)
        sin_bt = np.sin(beta - theta)
        serial = np.abs(sin_bt) < SERIAL_TOL
        det = np.sin(beta[:, 1] - beta[:, 0])
        parallel = np.abs(det) < PARALLEL_TOL
    bad = ~finite | reach.any(1) | serial.any(1) | parallel
    if np.any(bad):
        k = int(np.argmax(bad))
        _raise_row(params, k, pose, finite, reach, d, serial, sin_bt, beta, theta, det, times)
    cb, sb = np.cos(beta), np.sin(beta)
    xd, yd = twist[:, 0:1], twist[:, 1:2]
    jdet = l1 * l2 * sin_bt
    thetad = l2 * (cb * xd + sb * yd) / jdet
    betad = -l1 * (ct * xd + st * yd) / jdet
    t2 = l1 * thetad * thetad
    b2 = l2 * betad * betad
    rx = acc[:, 0:1] + t2 * ct + b2 * cb
    ry = acc[:, 1:2] + t2 * st + b2 * sb
    thetadd = l2 * (cb * rx + sb * ry) / jdet
    betadd = -l1 * (ct * rx + st * ry) / jdet
    kin = FiveBarKinematics(
        pose,
        twist,
        acc,
        theta,
        beta,
        thetad,
        betad,
        thetadd,
        betadd,
        np.stack([Bx, By], axis=2),
        det,
    )
    if check_crossing and n > 1:
        flip = np.flatnonzero(np.sign(det[1:]) != np.sign(det[:-1]))
        if flip.size:
            _raise_crossing(kin, int(flip[0]) + 1, times)
    return kin


def _raise_row(params, k, pose, finite, reach, d, serial, sin_bt, beta, theta, det, times):
    """Raise the error of row k, the first that fails a check (in the order: finite,
    reach, serial, parallel; legs in order), with the row's time when given."""
    time = None if times is None else float(np.asarray(times, dtype=float)[k])
    p = pose[k] if np.isfinite(pose[k]).all() else None
    if not finite[k]:
        at = "" if time is not None else f" (row {k})"
        raise UnreachablePoseError(
            f"end point, its velocity or acceleration is not finite{at}", pose=p, time=time
        )
    l1, l2 = params.l1, params.l2
    for i in range(2):
        if reach[k, i]:
            raise UnreachablePoseError(
                f"end point C is {float(d[k, i]):.6g} m from G{i + 1}, outside the reach "
                f"[{abs(l1 - l2):.6g}, {l1 + l2:.6g}] m",
                leg=i + 1,
                pose=p,
                time=time,
            )
    for i in range(2):
        if serial[k, i]:
            kind = "stretched" if np.cos(beta[k, i] - theta[k, i]) > 0 else "folded"
            raise SerialSingularityError(
                f"leg is {kind} (|sin(beta - theta)| = {abs(float(sin_bt[k, i])):.3g} "
                f"< {SERIAL_TOL:g}): serial singularity",
                leg=i + 1,
                pose=p,
                time=time,
            )
    raise ParallelSingularityError(
        f"the distal links are aligned (|sin(beta2 - beta1)| = {abs(float(det[k])):.3g} "
        f"< {PARALLEL_TOL:g}): parallel singularity",
        pose=p,
        time=time,
    )


def _raise_crossing(kin: FiveBarKinematics, k: int, times) -> None:
    if times is not None:
        t = np.asarray(times, dtype=float)
        t0, t1 = float(t[k - 1]), float(t[k])
        between = f"t = {t0:.6g} s and t = {t1:.6g} s"
    else:
        t1 = None
        between = f"row {k - 1} and row {k}"
    raise ParallelSingularityError(
        f"the path crosses a parallel singularity between {between} ({CROSSING})",
        pose=kin.pose[k],
        time=t1,
    )


def point_fault(
    params: FiveBarParams, pose: ArrayLike, crossing: bool = True
) -> Optional[PointFault]:
    """The first fault of N end points in path order, or None (the five-bar's
    :meth:`~rrr_pin.mechanism.Mechanism.task_point_fault`): the checks of
    :func:`inverse_kinematics` on all the points at once (at rest), the first refused
    point with its error; else, with ``crossing``, the first sign change of det A between
    consecutive points (a parallel singularity crossed, message :data:`CROSSING`).

    Args:
        params: The five-bar's parameters.
        pose: (N, 2) end points (x, y) [m].
        crossing: Also look for det A changing sign between consecutive points.
    """
    pose = _rows2(pose, -1, "pose")
    n = pose.shape[0]
    if n == 0:
        return None
    try:
        # the indices as times: the error says which point it is about
        kin = inverse_kinematics(
            params, pose, times=np.arange(n, dtype=float), check_crossing=False
        )
    except KinematicsError as e:
        assert e.time is not None  # (every refusal of a row names its time)
        return PointFault(int(e.time), type(e)(e._message, leg=e.leg, pose=e.pose))
    if not crossing:
        return None
    flips = np.flatnonzero(np.sign(kin.det[:-1]) * np.sign(kin.det[1:]) < 0)
    if not flips.size:
        return None
    k = int(flips[0]) + 1
    return PointFault(k, ParallelSingularityError(CROSSING, pose=pose[k]), True)
