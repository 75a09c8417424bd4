"""The five-bar's efforts in closed form: exact polynomials in the slider state per row.

Coordinates per leg i: theta_i (actuated), beta_i (passive), s_i (actuated); the end
point X = C = (x, y) carries the point mass me. The closure is ``c_i = G_i +
l1 e(theta_i) + l2 e(beta_i) - X = 0`` with multipliers mu_i in the plane. With ``Q``
the generalised inertial forces (``M qdd + h`` of each coordinate, the closure left out),
virtual work on the closed chain gives

* theta_i: ``Q_theta_i = tau_i + l1 e_perp(theta_i) . mu_i``
* beta_i:  ``Q_beta_i = l2 e_perp(beta_i) . mu_i``
* s_i:     ``Q_s_i = f_i``
* X:       ``Q_X = me Xdd = -(mu_1 + mu_2)``

Writing ``mu_i = (Q_beta_i / l2) e_perp(beta_i) + kappa_i e(beta_i)``, the X rows are
``A_p kappa = -Q_X - N_p Q_beta / l2`` with ``A_p = [e(beta_1), e(beta_2)]`` (det
sin(beta2 - beta1), singular exactly at a parallel singularity) and ``N_p`` the same with
e_perp, and

    tau_i = Q_theta_i - l1 [cos(beta_i - theta_i) Q_beta_i / l2 + sin(beta_i - theta_i) kappa_i].

Leg i's bodies: the proximal rod (m1, I1 about its middle) turning about G_i, the distal
track (m2, I2 about B_i) and the sliding mass ms at ``B_i + s_i e(beta_i)``, whose
velocity along e(beta_i) is B_i's plus sd_i. With ``c = cos(beta_i - theta_i)``,
``sn = sin(...)`` and ``J_theta = I1 + m1 (l1/2)^2 + (m2 + ms) l1^2``:

    Q_theta_i = J_theta thetadd_i
                + ms l1 [sn sdd_i + 2 c betad_i sd_i + (betadd_i c - betad_i^2 sn) s_i]
    Q_beta_i  = I2 betadd_i
                + ms s_i [l1 (thetadd_i c + thetad_i^2 sn) + 2 betad_i sd_i + betadd_i s_i]
    Q_s_i     = ms [l1 (thetadd_i sn - thetad_i^2 c) + sdd_i - betad_i^2 s_i]

The efforts are linear in the Q's, so per row

    tau_k = tau0_k + sum_j [Ts_kj s_j + Tss_kj s_j^2 + Tssd_kj s_j sd_j] + Tsd_kk sd_k
            + b_k sdd_k,
    f_j   = f0_j + fs_j s_j + fsdd_j sdd_j,

with ``b_k = ms l1 sin(beta_k - theta_k)`` and ``fsdd_j = ms``: B and C are diagonal.
The columns j of Ts, Tss, Tssd off the diagonal come from Q_beta_j through
``W = d tau / d Q_beta``, the closure's map.

Written from the equations above; the tests check it against Pinocchio's closed-loop
inverse dynamics of the generated URDF and a model written separately.
"""

from __future__ import annotations

from typing import Optional, Tuple

import numpy as np
from numpy.typing import ArrayLike

from ...errors import format_value
from ..polynomials import EffortPolynomials, _mv
from .kinematics import FiveBarKinematics
from .params import FiveBarParams

__all__ = ["EffortPolynomials", "baseline_efforts", "effort_polynomials", "efforts"]


class _ClosureMap:
    """Per-row linear map of the generalised inertial forces to the base torques:
    ``tau = Q_theta + apply(Q_beta, Q_X)``; :attr:`W` is d tau / d Q_beta, (N, 2, 2)."""

    def __init__(self, params: FiveBarParams, kin: FiveBarKinematics):
        self.l1, self.l2 = params.l1, params.l2
        cb, sb = np.cos(kin.beta), np.sin(kin.beta)
        dlt = kin.beta - kin.theta
        self.c, self.sn = np.cos(dlt), np.sin(dlt)
        # A_p = [e(beta_1), e(beta_2)] (columns): its inverse by the adjugate, det A_p =
        # sin(beta2 - beta1), which the kinematics keeps away from 0 (PARALLEL_TOL).
        det = cb[:, 0] * sb[:, 1] - cb[:, 1] * sb[:, 0]
        adj = np.stack([sb[:, 1], -cb[:, 1], -sb[:, 0], cb[:, 0]], axis=1).reshape(-1, 2, 2)
        self.Ainv = adj / det[:, None, None]
        self.Np = np.stack([-sb, cb], axis=1)  # columns e_perp(beta_i): [n, x/y, leg]

    def apply(self, Q_beta: np.ndarray, Q_X: np.ndarray) -> np.ndarray:
        """``tau - Q_theta`` [N m] for generalised forces Q_beta [N m] and Q_X [N], (N, 2)."""
        kappa = -_mv(self.Ainv, Q_X + _mv(self.Np, Q_beta) / self.l2)
        return -self.l1 * (self.c * Q_beta / self.l2 + self.sn * kappa)

    @property
    def W(self) -> np.ndarray:
        """d tau / d Q_beta, (N, 2, 2) ([n, k, j] = d tau_k / d Q_beta_j)."""
        AinvN = self.Ainv @ self.Np
        return -(self.l1 / self.l2) * (self.c[:, :, None] * np.eye(2) - self.sn[:, :, None] * AinvN)


def _generalised_forces(
    params: FiveBarParams,
    kin: FiveBarKinematics,
    s: Optional[ArrayLike] = None,
    sd: Optional[ArrayLike] = None,
    sdd: Optional[ArrayLike] = None,
):
    """``(Q_theta, Q_beta, Q_X, Q_s)`` [N m, N m, N, N] of the motion, each (N, 2); the
    slider state omitted meaning the masses at rest at s = 0 (module docstring)."""
    l1, ms = params.l1, params.ms
    I1, I2 = params.inertias
    thd, thdd, bd, bdd = kin.thetad, kin.thetadd, kin.betad, kin.betadd
    J_theta = I1 + params.m1 * (l1 / 2.0) ** 2 + (params.m2 + ms) * l1 * l1
    Q_theta = J_theta * thdd
    Q_beta = I2 * bdd
    Q_X = params.me * kin.acc
    dlt = kin.beta - kin.theta
    c, sn = np.cos(dlt), np.sin(dlt)
    Q_s = ms * l1 * (thdd * sn - thd * thd * c)
    if s is not None:
        s, sd, sdd = (np.asarray(v, dtype=float) for v in (s, sd, sdd))
        Q_theta = Q_theta + ms * l1 * (sn * sdd + 2.0 * c * bd * sd + (bdd * c - bd * bd * sn) * s)
        Q_beta = Q_beta + ms * s * (l1 * (thdd * c + thd * thd * sn) + 2.0 * bd * sd + bdd * s)
        Q_s = Q_s + ms * (sdd - bd * bd * s)
    return Q_theta, Q_beta, Q_X, Q_s


def efforts(
    params: FiveBarParams, kin: FiveBarKinematics, s: ArrayLike, sd: ArrayLike, sdd: ArrayLike
) -> Tuple[np.ndarray, np.ndarray]:
    """Base torques tau [N m] and slider forces f [N], each (N, 2), evaluated directly
    (no coefficient arrays).

    Args:
        params: The five-bar's parameters.
        kin: The rows' inverse kinematics.
        s: Slider positions [m], (N, 2).
        sd: Slider speeds [m/s], (N, 2).
        sdd: Slider accelerations [m/s^2], (N, 2).
    """
    Q_theta, Q_beta, Q_X, Q_s = _generalised_forces(params, kin, s, sd, sdd)
    return Q_theta + _ClosureMap(params, kin).apply(Q_beta, Q_X), Q_s


def effort_polynomials(params: FiveBarParams, kin: FiveBarKinematics) -> EffortPolynomials:
    """The efforts' polynomial coefficients on every row (module docstring).

    Args:
        params: The five-bar's parameters.
        kin: The rows' inverse kinematics.
    """
    l1, ms = params.l1, params.ms
    cmap = _ClosureMap(params, kin)
    W = cmap.W
    c, sn = cmap.c, cmap.sn
    thd, thdd, bd, bdd = kin.thetad, kin.thetadd, kin.betad, kin.betadd
    Q_theta, Q_beta, Q_X, f0 = _generalised_forces(params, kin)
    tau0 = Q_theta + cmap.apply(Q_beta, Q_X)
    # slider j's terms in Q_beta_j reach every torque through column j of W
    qb_s = ms * l1 * (thdd * c + thd * thd * sn)  # d Q_beta_j / d s_j
    Ts = (ms * l1 * (bdd * c - bd * bd * sn))[:, :, None] * np.eye(2) + W * qb_s[:, None, :]
    Tss = W * (ms * bdd)[:, None, :]
    Tssd = W * (2.0 * ms * bd)[:, None, :]
    return EffortPolynomials(
        tau0,
        Ts,
        (2.0 * ms * l1 * c * bd)[:, :, None] * np.eye(2),  # sd_k acts on tau_k alone
        Tss,
        Tssd,
        ms * l1 * sn,
        f0,
        -ms * bd * bd,
        np.full_like(f0, ms),
    )


def baseline_efforts(
    params: FiveBarParams, kin: FiveBarKinematics, baseline: str = "none"
) -> np.ndarray:
    """Torques of the five-bar without internal redundancy on every row [N m], (N, 2).

    Args:
        params: The parameters of the redundant five-bar.
        kin: The rows' inverse kinematics.
        baseline: ``"none"`` (the sliding masses removed, ms = 0) or ``"locked"`` (held
            at s = 0).

    Raises:
        ValueError: Another baseline (the configuration checks it before).
    """
    if baseline not in ("none", "locked"):
        raise ValueError(f"baseline must be 'none' or 'locked', got {format_value(baseline)}")
    bare = params if baseline == "locked" else params.with_(ms=0.0)
    Q_theta, Q_beta, Q_X, _ = _generalised_forces(bare, kin)
    return Q_theta + _ClosureMap(bare, kin).apply(Q_beta, Q_X)
