"""Closed-loop inverse dynamics on Pinocchio, its affine form, and the baselines.

The mechanism is a kinematic tree closed by loop constraints ``phi_c(q) = 0``. With the
whole tree motion (q, v, a) known, the tree equations of motion read

    M(q) a + h(q, v) = S^T u + J_c(q)^T lambda,

with u the efforts of the actuated joints, S their selection and lambda the closure
forces. ``pin.rnea`` gives the left-hand side; the rows of the *unactuated* joints give
``J_p^T lambda = rnea_p`` (square for a well-posed parallel mechanism), then
``u = rnea_a - J_a^T lambda``. This is :class:`ConstrainedInverseDynamics`, usable for
any Pinocchio model (with no closures and every joint actuated it is ``pin.rnea``).

:class:`RRRDynamics` maps the platform motion and the slider motion to the tree state
through :mod:`rrr_pin.kinematics` and returns the base torques ``tau`` and slider forces
``f``. Because the elbow and platform accelerations do not depend on the slider
accelerations ``sdd``, the efforts are affine in ``sdd``:
``tau = tau0 + B sdd`` and ``f = f0 + C sdd`` (:meth:`RRRDynamics.affine`).
"""

from __future__ import annotations

import math
from typing import List, NamedTuple, Optional, Sequence

import numpy as np
import pinocchio as pin

from .errors import ModelError, SingularityError
from .kinematics import LegKinematics, inverse_kinematics
from .model import LoadedModel, load
from .params import RobotParams

#: Rows of a 3-D point constraint kept in a planar mechanism (x and y; z is identically 0).
PLANAR_ROWS = (0, 1)


class ClosedLoopResult(NamedTuple):
    """Efforts of the actuated joints and the closure forces.

    Attributes:
        u: Efforts of the actuated joints, in the order given at construction.
        lam: Loop-closure forces (kept rows of each constraint, stacked).
        tau_tree: ``rnea(q, v, a)`` of the open tree.
    """

    u: np.ndarray
    lam: np.ndarray
    tau_tree: np.ndarray


class ClosureResiduals(NamedTuple):
    """Loop-closure residuals, maximum absolute value over all kept rows.

    Attributes:
        position: Position residual [m].
        velocity: Velocity residual J_c v [m/s].
        acceleration: Acceleration residual J_c a + Jdot_c v [m/s^2].
    """

    position: float
    velocity: float
    acceleration: float


class ConstrainedInverseDynamics:
    """Inverse dynamics of a Pinocchio tree closed by point constraints.

    Args:
        model: Pinocchio model of the kinematic tree.
        constraint_models: Loop-closure constraints (``pin.PointAnchorConstraintModel``).
        actuated: Indices in the velocity vector of the actuated joints (their order is the
            order of the returned efforts).
        rows: Rows kept in each 3-row constraint; ``(0, 1, 2)`` for spatial mechanisms,
            :data:`PLANAR_ROWS` for planar ones.
        cond_max: Largest accepted condition number of the unactuated block ``J_p``.

    Raises:
        ModelError: The number of kept constraint rows differs from the number of
            unactuated velocity coordinates (the closure cannot be solved uniquely).
    """

    def __init__(
        self,
        model: pin.Model,
        constraint_models: Sequence[pin.PointAnchorConstraintModel] = (),
        actuated: Optional[Sequence[int]] = None,
        rows: Sequence[int] = (0, 1, 2),
        cond_max: float = 1e10,
    ):
        self.model = model
        self.data = model.createData()
        self.constraint_models = list(constraint_models)
        self.constraint_datas = [cm.createData() for cm in self.constraint_models]
        self.actuated = np.arange(model.nv) if actuated is None else np.asarray(actuated, int)
        mask = np.ones(model.nv, bool)
        mask[self.actuated] = False
        self.passive = np.nonzero(mask)[0]
        self.rows = tuple(rows)
        self.cond_max = cond_max
        m = len(self.rows) * len(self.constraint_models)
        if m != self.passive.size:
            raise ModelError(
                f"{m} constraint rows for {self.passive.size} unactuated coordinates: "
                "the closed-loop inverse dynamics is not square")
        self._sel = np.concatenate([3 * k + np.asarray(self.rows, int)
                                    for k in range(len(self.constraint_models))]) \
            if self.constraint_models else np.zeros(0, int)

    # -- kinematic quantities -------------------------------------------------------------
    def constraint_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Stacked kept rows of the closure Jacobians at q, shape (m, nv).

        Runs forward kinematics and the constraints' ``calc`` first.
        """
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, q)
        if not self.constraint_models:
            return np.zeros((0, model.nv))
        blocks = []
        for cm, cd in zip(self.constraint_models, self.constraint_datas):
            cm.calc(model, data, cd)
            blocks.append(cm.jacobian(model, data, cd)[list(self.rows)])
        return np.vstack(blocks)

    def residuals(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> ClosureResiduals:
        """Loop-closure position, velocity and acceleration residuals at (q, v, a)."""
        model, data = self.model, self.data
        if not self.constraint_models:
            return ClosureResiduals(0.0, 0.0, 0.0)
        pin.forwardKinematics(model, data, q, v, a)
        pin.computeJointJacobians(model, data, q)
        pos, vel, acc = 0.0, 0.0, 0.0
        rows = list(self.rows)
        for cm, cd in zip(self.constraint_models, self.constraint_datas):
            cm.calc(model, data, cd)
            pos = max(pos, float(np.max(np.abs(np.asarray(cd.constraint_position_error)[rows]))))
            vel = max(vel, float(np.max(np.abs(np.asarray(cd.constraint_velocity_error)[rows]))))
            acc = max(acc, float(np.max(np.abs(
                np.asarray(cd.constraint_acceleration_error)[rows]))))
        return ClosureResiduals(pos, vel, acc)

    # -- dynamics -------------------------------------------------------------------------
    def _passive_solve(self, Jc: np.ndarray, rhs_p: np.ndarray) -> np.ndarray:
        Jp_T = Jc[:, self.passive].T
        if Jp_T.size == 0:
            return np.zeros((0,) + rhs_p.shape[1:])
        lu = np.linalg.cond(Jp_T)
        if not lu < self.cond_max:
            raise SingularityError(
                f"closure Jacobian of the unactuated joints is singular (cond {lu:.3g})")
        return np.linalg.solve(Jp_T, rhs_p)

    def solve(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> ClosedLoopResult:
        """Actuated efforts and closure forces that produce the tree motion (q, v, a).

        The motion must satisfy the closures (position, velocity, acceleration); see
        :meth:`residuals`.
        """
        tau_tree = pin.rnea(self.model, self.data, q, v, a).copy()
        Jc = self.constraint_jacobian(q)
        lam = self._passive_solve(Jc, tau_tree[self.passive])
        u = tau_tree[self.actuated] - Jc[:, self.actuated].T @ lam
        return ClosedLoopResult(u, lam, tau_tree)

    def effort_map(self, q: np.ndarray, Jc: Optional[np.ndarray] = None) -> np.ndarray:
        """Matrix P (n_actuated, nv) with u = P tau_tree for any tree effort tau_tree."""
        if Jc is None:
            Jc = self.constraint_jacobian(q)
        n = self.model.nv
        P = np.zeros((self.actuated.size, n))
        P[np.arange(self.actuated.size), self.actuated] = 1.0
        if self.passive.size:
            # lam = Jp^-T tau_p  ->  u = tau_a - Ja^T Jp^-T tau_p
            X = self._passive_solve(Jc, np.eye(self.passive.size))  # Jp^-T
            P[:, self.passive] = -Jc[:, self.actuated].T @ X
        return P


class RRRState(NamedTuple):
    """Tree state of the 3-RRR model.

    Attributes:
        q: Configuration (nq,).
        v: Velocity (nv,).
        a: Acceleration (nv,).
        kin: The legs' inverse kinematics it was built from.
    """

    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    kin: LegKinematics


class InverseDynamicsResult(NamedTuple):
    """Base torques and slider forces of the 3-RRR with sliding masses.

    Attributes:
        tau: Base actuator torques [N m] (3,).
        f: Slider actuator forces [N] (3,), positive toward A_i.
        kin: Inverse kinematics of the legs at that instant.
        lam: Loop-closure forces [N] (6,), x and y per closure in the tip frame.
    """

    tau: np.ndarray
    f: np.ndarray
    kin: LegKinematics
    lam: np.ndarray


class AffineForm(NamedTuple):
    """Efforts as affine functions of the slider accelerations sdd [m/s^2].

    ``tau = tau0 + B @ sdd`` [N m] and ``f = f0 + C @ sdd`` [N].
    """

    tau0: np.ndarray
    B: np.ndarray
    f0: np.ndarray
    C: np.ndarray
    kin: LegKinematics


class RRRDynamics:
    """Closed-loop inverse dynamics of the 3-RRR with sliding masses, on Pinocchio.

    Args:
        robot: Robot parameters; the paper's if omitted. ``ms = 0`` gives the bare robot.
        loaded: An already loaded model (e.g. from a URDF file); generated from ``robot``
            if omitted.
    """

    def __init__(self, robot: Optional[RobotParams] = None, loaded: Optional[LoadedModel] = None):
        self.robot = robot or RobotParams()
        self.loaded = loaded if loaded is not None else load(self.robot)
        model = self.loaded.model
        self.model = model
        jid = {name: k for k, name in enumerate(model.names)}

        def iq(name: str) -> int:
            return model.joints[jid[name]].idx_q

        def iv(name: str) -> int:
            return model.joints[jid[name]].idx_v

        try:
            self.q_theta = np.array([iq(f"leg{i}_theta") for i in (1, 2, 3)])
            self.q_elbow = np.array([iq(f"leg{i}_elbow") for i in (1, 2, 3)])
            self.q_slider = np.array([iq(f"leg{i}_slider") for i in (1, 2, 3)])
            self.v_theta = np.array([iv(f"leg{i}_theta") for i in (1, 2, 3)])
            self.v_elbow = np.array([iv(f"leg{i}_elbow") for i in (1, 2, 3)])
            self.v_slider = np.array([iv(f"leg{i}_slider") for i in (1, 2, 3)])
            self.q_platform = iq("platform_joint")
            self.v_platform = iv("platform_joint")
        except KeyError as e:
            raise ModelError(f"the URDF lacks joint {e.args[0]!r} of the 3-RRR layout") from e
        if len(self.loaded.constraint_models) != 3:
            raise ModelError(f"expected 3 loop closures, found {len(self.loaded.constraint_models)}")
        actuated = np.concatenate([self.v_theta, self.v_slider])
        self.cid = ConstrainedInverseDynamics(model, self.loaded.constraint_models, actuated,
                                              rows=PLANAR_ROWS)
        self.data = self.cid.data

    # -- state ----------------------------------------------------------------------------
    def state(self, pose: Sequence[float], twist: Sequence[float], acc: Sequence[float],
              s: Sequence[float], sd: Sequence[float], sdd: Sequence[float],
              kin: Optional[LegKinematics] = None) -> RRRState:
        """Tree state (q, v, a) of a platform motion and slider motion.

        Args:
            pose: Platform pose (x, y, phi) [m, m, rad].
            twist: Platform velocity (xd, yd, phid) [m/s, m/s, rad/s].
            acc: Platform acceleration (xdd, ydd, phidd) [m/s^2, m/s^2, rad/s^2].
            s: Slider positions [m].
            sd: Slider velocities [m/s].
            sdd: Slider accelerations [m/s^2].
            kin: Inverse kinematics, if already computed.
        """
        if kin is None:
            kin = inverse_kinematics(self.robot, pose, twist, acc)
        x, y, phi = (float(c) for c in pose)
        xd, yd, phid = (float(c) for c in twist)
        xdd, ydd, phidd = (float(c) for c in acc)
        q = np.zeros(self.model.nq)
        v = np.zeros(self.model.nv)
        a = np.zeros(self.model.nv)
        q[self.q_theta] = kin.theta
        q[self.q_elbow] = kin.beta - kin.theta
        q[self.q_slider] = s
        c, sn = math.cos(phi), math.sin(phi)
        q[self.q_platform:self.q_platform + 4] = (x, y, c, sn)
        v[self.v_theta] = kin.thetad
        v[self.v_elbow] = kin.betad - kin.thetad
        v[self.v_slider] = sd
        # Planar joint: body-frame velocity vb = R^T pd; its derivative
        # ab = R^T pdd - phid E vb (E: +90 deg rotation).
        vbx, vby = c * xd + sn * yd, -sn * xd + c * yd
        v[self.v_platform:self.v_platform + 3] = (vbx, vby, phid)
        a[self.v_theta] = kin.thetadd
        a[self.v_elbow] = kin.betadd - kin.thetadd
        a[self.v_slider] = sdd
        abx = c * xdd + sn * ydd + phid * vby
        aby = -sn * xdd + c * ydd - phid * vbx
        a[self.v_platform:self.v_platform + 3] = (abx, aby, phidd)
        return RRRState(q, v, a, kin)

    # -- dynamics -------------------------------------------------------------------------
    def inverse_dynamics(self, pose, twist, acc, s, sd, sdd,
                         kin: Optional[LegKinematics] = None) -> InverseDynamicsResult:
        """Base torques and slider forces for a platform motion and slider motion.

        Args: as :meth:`state`.

        Returns:
            tau [N m], f [N], the leg kinematics and the closure forces.

        Raises:
            UnreachablePoseError, SerialSingularityError, ParallelSingularityError:
                from the inverse kinematics.
        """
        st = self.state(pose, twist, acc, s, sd, sdd, kin)
        res = self.cid.solve(st.q, st.v, st.a)
        return InverseDynamicsResult(res.u[:3].copy(), res.u[3:].copy(), st.kin, res.lam)

    def affine(self, pose, twist, acc, s, sd, kin: Optional[LegKinematics] = None) -> AffineForm:
        """Affine form of the efforts in the slider accelerations.

        Args: as :meth:`state`, without ``sdd``.

        Returns:
            ``tau0, B, f0, C`` with ``tau = tau0 + B sdd`` and ``f = f0 + C sdd``.
        """
        st = self.state(pose, twist, acc, s, sd, np.zeros(3), kin)
        model, data = self.model, self.data
        rhs = np.empty((model.nv, 4))
        rhs[:, 0] = pin.rnea(model, data, st.q, st.v, st.a)
        pin.crba(model, data, st.q)
        M = data.M
        # crba fills the upper triangle; the slider columns are read from the rows.
        rhs[:, 1:] = np.triu(M)[:, self.v_slider] + np.triu(M, 1).T[:, self.v_slider]
        Jc = self.cid.constraint_jacobian(st.q)
        lam = self.cid._passive_solve(Jc, rhs[self.cid.passive])
        U = rhs[self.cid.actuated] - Jc[:, self.cid.actuated].T @ lam
        return AffineForm(U[:3, 0].copy(), U[:3, 1:].copy(), U[3:, 0].copy(), U[3:, 1:].copy(),
                          st.kin)

    def residuals(self, pose, twist, acc, s, sd, sdd) -> ClosureResiduals:
        """Loop-closure residuals of the tree state built for this motion."""
        st = self.state(pose, twist, acc, s, sd, sdd)
        return self.cid.residuals(st.q, st.v, st.a)


class Baseline:
    """Torques ``taubar`` of the manipulator without internal redundancy.

    Args:
        robot: Parameters of the redundant robot.
        kind: ``"none"`` (no sliding mass: the paper's ms = 0) or ``"locked"`` (the mass
            present, held at s = 0).
    """

    def __init__(self, robot: RobotParams, kind: str = "none"):
        if kind not in ("none", "locked"):
            raise ValueError(f"baseline must be 'none' or 'locked', got {kind!r}")
        self.kind = kind
        self.robot = robot if kind == "locked" else robot.with_(ms=0.0)
        self.dynamics = RRRDynamics(self.robot)

    def torques(self, pose, twist, acc, kin: Optional[LegKinematics] = None) -> np.ndarray:
        """Baseline base torques taubar [N m] at a platform motion."""
        z = np.zeros(3)
        return self.dynamics.inverse_dynamics(pose, twist, acc, z, z, z, kin).tau
