"""The paper's virtual-work dynamic model of the 3-RRR with sliding masses (eqs 6-20).

This is an independent second formulation of the inverse dynamics, written with
numpy only (no Pinocchio), to cross-check the closed-loop model of
:mod:`rrr_pin.dynamics`. It follows the structure of section 2 of the paper:

* the manipulator Jacobian ``J`` (eq 1) with ``thetadot = J @ twist``;
* the link Jacobian matrices ``G_i1, H_i1, H_i2, G_i2, G_N, H_N`` (eqs 6-11),
  which map the platform twist to the angular velocity of each body and to the
  linear velocity of its pivot (``G_i`` for the proximal link, ``B_i`` for the
  distal track, ``P`` for the platform);
* the inertial forces and moments of every body, reduced to its pivot
  (eqs 12-19), with the sliding mass lumped into the distal body;
* the virtual-work balance (eq 20), solved for the base torques, with the
  sliders' virtual displacements set to zero.

Notation and conventions (docs/conventions.md). For an angle ``a``, ``u(a) = (cos a, sin a)``
and ``n(a) = (-sin a, cos a)`` (``u`` turned by +90 deg). The 2D cross product is
``r x v = r_x v_y - r_y v_x``. ``r_i = R(phi) a_i`` is the platform vertex ``A_i``
seen from ``P`` in base axes.

Derivation of the Jacobians (replacing the OCR-damaged eqs 2-5). The loop closure
``P + r_i = G_i + l1 u(theta_i) + l2 u(beta_i)`` differentiated in time gives::

    v_P + phid n_r = l1 thetad_i n(theta_i) + l2 betad_i n(beta_i),   n_r = (-r_iy, r_ix)

Dotting with ``u(beta_i)`` removes ``betad_i`` (``n(b).u(b) = 0``,
``n(t).u(b) = sin(b - t)``)::

    thetad_i = [cos b_i, sin b_i, r_i x u(b_i)] . twist / (l1 sin(b_i - t_i))

which is row ``i`` of ``J`` and ``G_i1``. The elbow velocity is
``v_Bi = l1 thetad_i n(t_i)``, so ``H_i2 = l1 n(t_i) G_i1`` (2x3), and the
distal angular rate is ``betad_i = n(b_i) . (v_Ai - v_Bi) / l2``, i.e.
``G_i2 = n(b_i)^T / l2 ([e1 e2] + n_r e3^T - l1 n(t_i) G_i1)`` (the paper's eq 9
with the skew product ``E R r_Ai`` that the OCR lost).

Inertial wrenches about the pivots. For a rigid body of mass ``m``, centre of
mass ``c``, pivot ``O`` and angular acceleration ``alpha`` the inertial force is
``F = -m a_c`` and its moment about ``O`` is ``M_O = -I_c alpha + (c - O) x F``;
then the virtual work is ``F . dO + M_O dpsi`` for a virtual displacement
``dO`` of the pivot and a virtual rotation ``dpsi``. The distal body is the track
(centre of mass at ``B_i``, inertia ``I2`` about it) plus the point mass at
``B_i + s_i u(b_i)`` whose acceleration, with ``s_i`` moving, is::

    a_mi = a_Bi + (sdd - s betad^2) u(b) + (s betadd + 2 sd betad) n(b)

With the slider's virtual displacement zero the mass moves rigidly with the track
in the virtual displacement, so the lumped force and moment about ``B_i`` are
those of the paper (eqs 14-17, ``rG2 = 0``)::

    F_i2 = -(m2 + ms)(a_B + r_i2 betadd n - r_i2 betad^2 u) - ms sdd u - 2 ms sd betad n
    M_i2 = -(I2 + ms s^2) betadd - (m2 + ms) r_i2 n . a_B - 2 ms s sd betad
    r_i2 = ms s / (m2 + ms)

The proximal link (eqs 12-13) has ``F_i1 = -m1 a_c``,
``a_c = l1/2 (thetadd n(t) - thetad^2 u(t))``, and ``M_i1 = -I_i1 thetadd`` with
``I_i1 = I1 + m1 l1^2 / 4`` about ``G_i``; since ``H_i1 = 0`` only ``M_i1`` does
work. The platform (eqs 18-19): ``F_N = -me a_P``, ``M_N = -Ie phidd``.

Virtual work (eq 20): for every virtual platform displacement ``dX`` (hence
``dtheta = J dX``), ``tau . J dX`` plus the virtual work of the inertial wrenches
vanishes::

    J^T tau + sum_i (H_i2^T F_i2 + G_i1^T M_i1 + G_i2^T M_i2) + H_N^T F_N + G_N^T M_N = 0

The slider forces follow from Newton's law for each point mass along its track
(the track's normal reaction takes the rest): ``f_i = ms u(b_i) . a_mi
= ms (a_Bi . u(b_i) + sdd_i - s_i betad_i^2)``.

Gravity is along -z and does no work in the plane; it does not appear.
"""

from __future__ import annotations

from typing import NamedTuple, Sequence, Union

import numpy as np

from ...errors import ParallelSingularityError, SerialSingularityError
from .params import RobotParams

__all__ = [
    "AnalyticResult",
    "InertialWrenches",
    "LinkJacobians",
    "PARALLEL_SINGULARITY_COND",
    "SERIAL_SINGULARITY_TOL",
    "elbow_acceleration",
    "inertial_wrenches",
    "inverse_dynamics",
    "link_jacobians",
    "manipulator_jacobian",
    "rotation",
    "slider_forces",
    "vertex_offsets",
]


ArrayLike = Union[Sequence[float], np.ndarray]

#: Below this |sin(beta_i - theta_i)| a leg is treated as stretched or folded.
SERIAL_SINGULARITY_TOL = 1e-9
#: Above this condition number of the scaled platform Jacobian ``K`` (rows
#: ``[u(b_i), r_i x u(b_i)]`` with ``r_i`` scaled by 1 / platform_radius) the
#: configuration is treated as a parallel singularity.
PARALLEL_SINGULARITY_COND = 1e12


class AnalyticResult(NamedTuple):
    """Actuator efforts of the virtual-work model.

    Attributes:
        tau: (3,) base actuator torques [N m] about +z, applied by actuator i to
            proximal link i (power ``tau_i * thetadot_i``).
        f: (3,) slider actuator forces [N] on the sliding mass along the track,
            positive toward A_i (power ``f_i * sdot_i``).
    """

    tau: np.ndarray
    f: np.ndarray


class LinkJacobians(NamedTuple):
    """Link Jacobian matrices of the paper's eqs 6-11, stacked over the legs.

    Each maps the platform twist ``(xd, yd, phid)`` [m/s, m/s, rad/s] to an angular
    velocity [rad/s] (``G``) or to the linear velocity of a pivot [m/s] (``H``).

    Attributes:
        G1: (3, 3) row i is ``G_i1``, angular velocity of proximal link i (eq 6).
        H1: (3, 2, 3) ``H_i1 = 0``, velocity of the fixed pivot G_i (eq 7).
        H2: (3, 2, 3) ``H_i2``, velocity of the elbow B_i, pivot of the distal link (eq 8).
        G2: (3, 3) row i is ``G_i2``, angular velocity of distal link i (eq 9).
        GN: (1, 3) ``G_N = e3^T``, angular velocity of the platform (eq 10).
        HN: (2, 3) ``H_N = [e1 e2]^T``, velocity of P (eq 11).
    """

    G1: np.ndarray
    H1: np.ndarray
    H2: np.ndarray
    G2: np.ndarray
    GN: np.ndarray
    HN: np.ndarray


class InertialWrenches(NamedTuple):
    """Inertial forces and moments about the pivots (eqs 12-19), stacked over the legs.

    Attributes:
        F1: (3, 2) inertial force of proximal link i [N] (eq 12).
        M1: (3,) inertial moment of proximal link i about G_i [N m] (eq 13).
        F2: (3, 2) inertial force of distal link i with its sliding mass [N] (eq 14).
        M2: (3,) inertial moment of distal link i with its mass about B_i [N m] (eq 15).
        FN: (2,) inertial force of the platform [N] (eq 18).
        MN: Inertial moment of the platform about P [N m] (eq 19).
    """

    F1: np.ndarray
    M1: np.ndarray
    F2: np.ndarray
    M2: np.ndarray
    FN: np.ndarray
    MN: float


def _vec3(name: str, value: ArrayLike) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,):
        raise ValueError(f"{name} must have shape (3,), got {arr.shape}")
    return arr


def _u(angle: np.ndarray) -> np.ndarray:
    """Unit vectors ``(cos a, sin a)``, shape (..., 2)."""
    return np.stack([np.cos(angle), np.sin(angle)], axis=-1)


def _n(angle: np.ndarray) -> np.ndarray:
    """Unit vectors ``(-sin a, cos a)`` (``_u`` turned by +90 deg), shape (..., 2)."""
    return np.stack([-np.sin(angle), np.cos(angle)], axis=-1)


def _perp(v: np.ndarray) -> np.ndarray:
    """``v`` turned by +90 deg about +z: ``(-v_y, v_x)``, shape (..., 2)."""
    return np.stack([-v[..., 1], v[..., 0]], axis=-1)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """z-component of the 2D cross product ``a x b``."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def rotation(phi: float) -> np.ndarray:
    """Rotation matrix of the platform frame {N} in {O}.

    Args:
        phi: Platform orientation [rad].

    Returns:
        (2, 2) rotation matrix [-].
    """
    c, s = np.cos(phi), np.sin(phi)
    return np.array([[c, -s], [s, c]])


def vertex_offsets(robot: RobotParams, phi: float) -> np.ndarray:
    """Vectors ``r_i = A_i - P`` in base axes.

    Args:
        robot: Robot parameters.
        phi: Platform orientation [rad].

    Returns:
        (3, 2) array, row i is ``R(phi) a_i`` [m].
    """
    return robot.platform_points @ rotation(phi).T


def _check_serial(
    robot: RobotParams, pose: np.ndarray, theta: np.ndarray, beta: np.ndarray
) -> np.ndarray:
    sin_bt = np.sin(beta - theta)
    bad = np.flatnonzero(np.abs(sin_bt) < SERIAL_SINGULARITY_TOL)
    if bad.size:
        i = int(bad[0])
        raise SerialSingularityError(
            f"leg stretched or folded: |sin(beta - theta)| = {abs(sin_bt[i]):.3g}",
            leg=i + 1,
            pose=pose,
        )
    return sin_bt


def manipulator_jacobian(
    robot: RobotParams, pose: ArrayLike, theta: ArrayLike, beta: ArrayLike
) -> np.ndarray:
    """Manipulator Jacobian of eq 1, ``thetadot = J @ twist``.

    Row i is ``[cos b_i, sin b_i, r_i x u(b_i)] / (l1 sin(b_i - theta_i))`` with
    ``r_i = A_i - P`` (derived from the loop-closure velocity equation dotted with
    ``u(b_i)``, see the module docstring).

    Args:
        robot: Robot parameters.
        pose: Platform pose (x, y, phi) [m, m, rad]; only phi is used.
        theta: (3,) actuated angles of G_i -> B_i from +x [rad].
        beta: (3,) angles of B_i -> A_i from +x [rad].

    Returns:
        (3, 3) Jacobian [rad/m, rad/m, rad/rad] acting on (xd, yd, phid).

    Raises:
        SerialSingularityError: A leg is stretched or folded.
    """
    pose = _vec3("pose", pose)
    theta = _vec3("theta", theta)
    beta = _vec3("beta", beta)
    sin_bt = _check_serial(robot, pose, theta, beta)
    ub = _u(beta)
    r = vertex_offsets(robot, pose[2])
    K = np.column_stack([ub, _cross(r, ub)])
    return K / (robot.l1 * sin_bt)[:, None]


def link_jacobians(
    robot: RobotParams, pose: ArrayLike, theta: ArrayLike, beta: ArrayLike
) -> LinkJacobians:
    """Link Jacobian matrices of eqs 6-11 (angular velocities and pivot velocities).

    Args:
        robot: Robot parameters.
        pose: Platform pose (x, y, phi) [m, m, rad]; only phi is used.
        theta: (3,) actuated angles [rad].
        beta: (3,) distal link angles [rad].

    Returns:
        The :class:`LinkJacobians`, each acting on the platform twist (xd, yd, phid).

    Raises:
        SerialSingularityError: A leg is stretched or folded.
    """
    pose = _vec3("pose", pose)
    theta = _vec3("theta", theta)
    beta = _vec3("beta", beta)
    G1 = manipulator_jacobian(robot, pose, theta, beta)  # (3, 3), eq 6
    H1 = np.zeros((3, 2, 3))  # eq 7
    nt = _n(theta)  # (3, 2)
    H2 = robot.l1 * nt[:, :, None] * G1[:, None, :]  # (3, 2, 3), eq 8
    r = vertex_offsets(robot, pose[2])
    # Velocity of A_i: [e1 e2] + n_r e3^T, a (2, 3) matrix per leg.
    HA = np.zeros((3, 2, 3))
    HA[:, 0, 0] = 1.0
    HA[:, 1, 1] = 1.0
    HA[:, :, 2] = _perp(r)
    nb = _n(beta)
    G2 = np.einsum("ik,ikj->ij", nb, HA - H2) / robot.l2  # (3, 3), eq 9
    GN = np.array([[0.0, 0.0, 1.0]])  # eq 10
    HN = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # eq 11
    return LinkJacobians(G1=G1, H1=H1, H2=H2, G2=G2, GN=GN, HN=HN)


def elbow_acceleration(
    robot: RobotParams, theta: ArrayLike, thetad: ArrayLike, thetadd: ArrayLike
) -> np.ndarray:
    """Acceleration of the elbows B_i.

    Args:
        robot: Robot parameters.
        theta: (3,) actuated angles [rad].
        thetad: (3,) their rates [rad/s].
        thetadd: (3,) their accelerations [rad/s^2].

    Returns:
        (3, 2) array, row i is ``a_Bi = l1 (thetadd n(theta) - thetad^2 u(theta))`` [m/s^2].
    """
    theta = _vec3("theta", theta)
    thetad = _vec3("thetad", thetad)
    thetadd = _vec3("thetadd", thetadd)
    return robot.l1 * (thetadd[:, None] * _n(theta) - (thetad**2)[:, None] * _u(theta))


def inertial_wrenches(
    robot: RobotParams,
    acc: ArrayLike,
    theta: ArrayLike,
    thetad: ArrayLike,
    thetadd: ArrayLike,
    beta: ArrayLike,
    betad: ArrayLike,
    betadd: ArrayLike,
    s: ArrayLike,
    sd: ArrayLike,
    sdd: ArrayLike,
) -> InertialWrenches:
    """Inertial forces and moments about the pivots, eqs 12-19.

    Args:
        robot: Robot parameters.
        acc: Platform acceleration (xdd, ydd, phidd) [m/s^2, m/s^2, rad/s^2].
        theta: (3,) actuated angles [rad].
        thetad: (3,) their rates [rad/s].
        thetadd: (3,) their accelerations [rad/s^2].
        beta: (3,) distal link angles [rad].
        betad: (3,) their rates [rad/s].
        betadd: (3,) their accelerations [rad/s^2].
        s: (3,) slider positions from B_i toward A_i [m].
        sd: (3,) slider velocities [m/s].
        sdd: (3,) slider accelerations [m/s^2].

    Returns:
        The :class:`InertialWrenches` (forces [N], moments about the pivots [N m]).
    """
    acc = _vec3("acc", acc)
    theta, thetad, thetadd = (
        _vec3(k, v) for k, v in (("theta", theta), ("thetad", thetad), ("thetadd", thetadd))
    )
    beta, betad, betadd = (
        _vec3(k, v) for k, v in (("beta", beta), ("betad", betad), ("betadd", betadd))
    )
    s, sd, sdd = (_vec3(k, v) for k, v in (("s", s), ("sd", sd), ("sdd", sdd)))
    l1, m1, m2, ms = robot.l1, robot.m1, robot.m2, robot.ms
    I1, I2, Ie = robot.inertias

    # Proximal link about G_i (eqs 12-13): F = -m1 a_c, a_c = l1/2 (thetadd n - thetad^2 u).
    a_c1 = 0.5 * l1 * (thetadd[:, None] * _n(theta) - (thetad**2)[:, None] * _u(theta))
    F1 = -m1 * a_c1
    I_i1 = I1 + m1 * l1**2 / 4.0
    M1 = -I_i1 * thetadd

    # Distal track + sliding mass about B_i (eqs 14-17), rG2 = 0 (track CoM at B_i).
    a_B = elbow_acceleration(robot, theta, thetad, thetadd)
    ub, nb = _u(beta), _n(beta)
    m2tot = m2 + ms
    r_i2 = ms * s / m2tot  # eq 16 with rG2 = 0
    I_i2 = I2 + ms * s**2  # eq 17, about B_i
    F2 = (
        -m2tot * (a_B + (r_i2 * betadd)[:, None] * nb - (r_i2 * betad**2)[:, None] * ub)
        - (ms * sdd)[:, None] * ub
        - (2.0 * ms * sd * betad)[:, None] * nb
    )
    M2 = -betadd * I_i2 - m2tot * r_i2 * np.einsum("ik,ik->i", nb, a_B) - 2.0 * ms * s * sd * betad

    # Platform about P (eqs 18-19).
    FN = -robot.me * acc[:2]
    MN = float(-Ie * acc[2])
    return InertialWrenches(F1=F1, M1=M1, F2=F2, M2=M2, FN=FN, MN=MN)


def slider_forces(
    robot: RobotParams,
    theta: ArrayLike,
    thetad: ArrayLike,
    thetadd: ArrayLike,
    beta: ArrayLike,
    betad: ArrayLike,
    s: ArrayLike,
    sdd: ArrayLike,
) -> np.ndarray:
    """Slider actuator forces from Newton's law of each point mass along its track.

    ``f_i = ms (a_Bi . u(b_i) + sdd_i - s_i betad_i^2)``; not in the paper.

    Args:
        robot: Robot parameters.
        theta: (3,) actuated angles [rad].
        thetad: (3,) their rates [rad/s].
        thetadd: (3,) their accelerations [rad/s^2].
        beta: (3,) distal link angles [rad].
        betad: (3,) their rates [rad/s].
        s: (3,) slider positions [m].
        sdd: (3,) slider accelerations [m/s^2].

    Returns:
        (3,) forces on the masses along the tracks, positive toward A_i [N].
    """
    beta = _vec3("beta", beta)
    betad = _vec3("betad", betad)
    s = _vec3("s", s)
    sdd = _vec3("sdd", sdd)
    a_B = elbow_acceleration(robot, theta, thetad, thetadd)
    return robot.ms * (np.einsum("ik,ik->i", a_B, _u(beta)) + sdd - s * betad**2)


def inverse_dynamics(
    robot: RobotParams,
    pose: ArrayLike,
    twist: ArrayLike,
    acc: ArrayLike,
    theta: ArrayLike,
    thetad: ArrayLike,
    thetadd: ArrayLike,
    beta: ArrayLike,
    betad: ArrayLike,
    betadd: ArrayLike,
    s: ArrayLike,
    sd: ArrayLike,
    sdd: ArrayLike,
) -> AnalyticResult:
    """Base torques and slider forces by the virtual-work model (eq 20).

    The joint angles and their derivatives must be consistent with the platform
    motion (they come from the inverse kinematics); they are not checked.

    Args:
        robot: Robot parameters.
        pose: Platform pose (x, y, phi) of the centroid P [m, m, rad].
        twist: Platform velocity (xd, yd, phid) [m/s, m/s, rad/s].
        acc: Platform acceleration (xdd, ydd, phidd) [m/s^2, m/s^2, rad/s^2].
        theta: (3,) actuated angles of G_i -> B_i from +x [rad].
        thetad: (3,) their rates [rad/s].
        thetadd: (3,) their accelerations [rad/s^2].
        beta: (3,) angles of B_i -> A_i from +x [rad].
        betad: (3,) their rates [rad/s].
        betadd: (3,) their accelerations [rad/s^2].
        s: (3,) slider positions from B_i toward A_i [m].
        sd: (3,) slider velocities [m/s].
        sdd: (3,) slider accelerations [m/s^2].

    Returns:
        :class:`AnalyticResult` with ``tau`` [N m] and ``f`` [N].

    Raises:
        SerialSingularityError: A leg is stretched or folded.
        ParallelSingularityError: ``J^T`` cannot be inverted (type-II singularity).
    """
    pose = _vec3("pose", pose)
    _vec3("twist", twist)  # shape check only: velocities enter through thetad, betad
    jac = link_jacobians(robot, pose, theta, beta)
    w = inertial_wrenches(robot, acc, theta, thetad, thetadd, beta, betad, betadd, s, sd, sdd)

    # Generalised inertial force on the platform coordinates (eq 20 without J^T tau).
    Q = (
        np.einsum("ikj,ik->j", jac.H1, w.F1)
        + jac.G1.T @ w.M1
        + np.einsum("ikj,ik->j", jac.H2, w.F2)
        + jac.G2.T @ w.M2
        + jac.HN.T @ w.FN
        + jac.GN[0] * w.MN
    )

    # J^T = K^T diag(1 / (l1 sin(b - t))); check K (dimensionless) for a parallel singularity.
    ub = _u(_vec3("beta", beta))
    r = vertex_offsets(robot, pose[2])
    K = np.column_stack([ub, _cross(r, ub) / robot.platform_radius])
    cond = np.linalg.cond(K)
    if not np.isfinite(cond) or cond > PARALLEL_SINGULARITY_COND:
        raise ParallelSingularityError(
            f"platform Jacobian is singular (condition number {cond:.3g})", pose=pose
        )
    tau = np.linalg.solve(jac.G1.T, -Q)
    f = slider_forces(robot, theta, thetad, thetadd, beta, betad, s, sdd)
    return AnalyticResult(tau=tau, f=f)
