"""Constrained forward dynamics of a closed-loop tree (a mechanism's
:class:`~rrr_pin.mechanism.ReplayTree`), and its RK4 step.

Dynamics (:class:`ForwardDynamics`)
    The tree equations ``M a + h = S^T u + J^T lam`` with the closures' acceleration
    condition ``J a + gamma = 0`` form the KKT system ``[M J^T; J 0] [a; -lam] =
    [S^T u - h; -gamma]``: ``M`` from ``pin.crba`` (upper triangle, symmetrised), ``h``
    from ``pin.nonLinearEffects``, ``J`` the kept x, y rows of the three point
    closures, ``gamma`` their acceleration error at zero joint acceleration (the
    ``Jdot v`` drift term). Actuated: the replay tree's ``actuated`` (the base joints,
    ``tau_i``, and the sliders, ``f_i``); everything else is passive.

Integration (:func:`rk4_step`)
    Fixed-step classical RK4 in *minimal* coordinates: the revolute/prismatic joint
    coordinates and a planar joint's ``(x, y, phi)`` with their time derivatives
    (Pinocchio's planar joint stores ``cos, sin`` and a body-frame velocity; mapping to
    ``(x, y, phi)`` makes the state a plain vector, so RK4 keeps its fourth order). The
    work of the inputs is integrated with the state by the same RK4.

Constraint drift
    :meth:`ForwardDynamics.project` puts a state back onto the constraint manifold,
    positions by Gauss-Newton and then velocities, both as the
    minimum-kinetic-energy-metric correction ``dx = -M^-1 J^T (J M^-1 J^T)^-1 r``;
    Baumgarte gains (:data:`BAUMGARTE_GAINS`) add ``2 alpha J v + beta^2 phi`` to the
    acceleration condition instead.

The replay of a run with these (planned motion, input schedule, comparison with the plan)
is :mod:`rrr_pin.simulation`, which re-exports :class:`ForwardDynamics`.
"""

from __future__ import annotations

import math
from typing import Any, Callable, List, Optional, Tuple, Union

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dgesv

from .errors import ModelError, ValidationError, format_value
from .mechanism import ReplayTree

__all__ = [
    "BAUMGARTE_GAINS",
    "ForwardDynamics",
    "PROJECTION_ITERATIONS",
    "PROJECTION_TARGET",
    "STABILISATIONS",
    "rk4_step",
]

#: Constraint stabilisation methods of :func:`rrr_pin.simulation.simulate_pinocchio`.
STABILISATIONS = ("projection", "baumgarte", "none")
#: Baumgarte gains (alpha, beta) [1/s, 1/s] of ``stabilisation="baumgarte"``.
BAUMGARTE_GAINS = (20.0, 20.0)
#: Gauss-Newton iterations of the position projection, and its target residual [m].
PROJECTION_ITERATIONS = 5
PROJECTION_TARGET = 1e-14


# ---------------------------------------------------------------------------------------
# forward dynamics


class ForwardDynamics:
    """Constrained forward dynamics of a closed-loop tree (KKT), in minimal coordinates:
    any mechanism's :class:`~rrr_pin.mechanism.ReplayTree`.

    Minimal coordinates ``x`` (nv,) follow Pinocchio's velocity ordering: the joint
    coordinate of each revolute / prismatic joint, and ``(x, y, phi)`` of a planar joint
    (the 3-RRR's platform) in place of its ``(x, y, cos phi, sin phi)``; ``xd`` are their
    time derivatives (world-frame planar velocity, where Pinocchio's is body-frame).

    Args:
        dynamics: A mechanism's replay tree (:meth:`Mechanism.replay_tree
            <rrr_pin.mechanism.Mechanism.replay_tree>`), or an object with a
            ``replay_tree()`` method giving one (a mechanism, the 3-RRR's per-call model:
            its Pinocchio model and closures are used, the state of its own ``data`` is
            not touched).
        baumgarte: Gains (alpha, beta) [1/s] added to the acceleration condition, or None.
        massless_sliders: Accept a tree whose sliders carry no inertia
            (:attr:`ReplayTree.massless_sliders <rrr_pin.mechanism.ReplayTree>`, e.g.
            ``ms = 0``): for a caller that locks the slider coordinates itself
            (:mod:`rrr_pin.tracking`'s baseline); the methods here that invert the whole
            mass matrix are then singular.

    Raises:
        ValidationError: Massless sliders (``ms = 0``) without ``massless_sliders`` (the
            slider coordinates have no inertia, so the forward dynamics is singular).
        ModelError: The tree has a joint other than revolute, prismatic or one planar
            joint.
    """

    def __init__(
        self,
        dynamics: Union[ReplayTree, Any],
        baumgarte: Optional[Tuple[float, float]] = None,
        massless_sliders: bool = False,
    ):
        tree = dynamics if isinstance(dynamics, ReplayTree) else dynamics.replay_tree()
        if tree.massless_sliders and not massless_sliders:
            raise ValidationError(
                "forward simulation needs a sliding mass ms > 0 (with "
                "ms = 0 the slider coordinates carry no inertia)"
            )
        #: The object given when it is not a tree itself (e.g. the 3-RRR's model), else None.
        self.dyn: Optional[Any] = None if isinstance(dynamics, ReplayTree) else dynamics
        self.tree = tree
        self.cid = tree.dynamics
        model = self.cid.model
        self.model = model
        self.data_kin = model.createData()
        self.data_dyn = model.createData()
        self.cmodels = list(self.cid.constraint_models)
        self.cdatas = [cm.createData() for cm in self.cmodels]
        self.rows = list(self.cid.rows)
        # a slice when the kept rows are contiguous (cheaper than fancy indexing)
        contiguous = self.rows == list(range(self.rows[0], self.rows[-1] + 1))
        self._rows = slice(self.rows[0], self.rows[-1] + 1) if contiguous else self.rows
        self.nq, self.nv = model.nq, model.nv
        self.m = len(self.rows) * len(self.cmodels)
        self.actuated = np.asarray(tree.actuated, int)
        self.sliders = np.asarray(tree.sliders, int)
        # one coordinate per joint, and at most one planar joint (its q index, v index)
        one_q: List[int] = []
        one_v: List[int] = []
        planar: List[Tuple[int, int]] = []
        for k in range(1, model.njoints):
            jq, jv = model.joints[k].nq, model.joints[k].nv
            iq, iv = int(model.idx_qs[k]), int(model.idx_vs[k])
            if jq == jv == 1:
                one_q.append(iq)
                one_v.append(iv)
            elif (
                (jq, jv) == (4, 3)
                and not planar
                and model.joints[k].shortname() == "JointModelPlanar"
            ):
                planar.append((iq, iv))
            else:
                raise ModelError(
                    f"the forward-dynamics replay integrates revolute, prismatic and one "
                    f"planar joint; joint {format_value(model.names[k])} is "
                    f"{model.joints[k].shortname()}"
                )
        self.one_q, self.one_v = np.array(one_q, int), np.array(one_v, int)
        # the planar joint's indices (the 3-RRR's platform), None for a tree without one
        self.qp: Optional[int] = planar[0][0] if planar else None
        self.vp: Optional[int] = planar[0][1] if planar else None
        self.baumgarte = baumgarte
        self._zero = np.zeros(self.nv)
        self._lower = np.tril_indices(self.nv, -1)
        self._K = np.zeros((self.nv + self.m, self.nv + self.m))

    # -- coordinates ---------------------------------------------------------------------
    def to_tree(self, x: np.ndarray, xd: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Pinocchio (q, v) of minimal coordinates and rates."""
        q = np.empty(self.nq)
        q[self.one_q] = x[self.one_v]
        vp, qp = self.vp, self.qp
        if vp is None or qp is None:
            return q, np.array(xd, float)
        c, s = math.cos(x[vp + 2]), math.sin(x[vp + 2])
        q[qp : qp + 4] = (x[vp], x[vp + 1], c, s)
        v = np.array(xd, float)
        v[vp], v[vp + 1] = c * xd[vp] + s * xd[vp + 1], -s * xd[vp] + c * xd[vp + 1]
        return q, v

    def from_tree(self, q: np.ndarray, v: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Minimal coordinates and rates of a Pinocchio (q, v)."""
        x = np.empty(self.nv)
        x[self.one_v] = q[self.one_q]
        vp, qp = self.vp, self.qp
        if vp is None or qp is None:
            return x, np.array(v, float)
        c, s = q[qp + 2], q[qp + 3]
        x[vp : vp + 3] = (q[qp], q[qp + 1], math.atan2(s, c))
        xd = np.array(v, float)
        xd[vp], xd[vp + 1] = c * v[vp] - s * v[vp + 1], s * v[vp] + c * v[vp + 1]
        return x, xd

    def rates_acceleration(self, x: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Second derivative of the minimal coordinates from the tree acceleration a."""
        vp = self.vp
        if vp is None:
            return np.array(a, float)
        phi, phid = x[vp + 2], v[vp + 2]
        c, s = math.cos(phi), math.sin(phi)
        # planar joint: body-frame a_b = R^T pdd - phid E v_b  ->  pdd = R (a_b + phid E v_b)
        bx = a[vp] - phid * v[vp + 1]
        by = a[vp + 1] + phid * v[vp]
        xdd = np.array(a, float)
        xdd[vp], xdd[vp + 1] = c * bx - s * by, s * bx + c * by
        return xdd

    def _rate_map(self, x: np.ndarray) -> np.ndarray:
        """T (nv, nv) with v = T xd."""
        T = np.eye(self.nv)
        vp = self.vp
        if vp is None:
            return T
        c, s = math.cos(x[vp + 2]), math.sin(x[vp + 2])
        T[vp : vp + 2, vp : vp + 2] = [[c, s], [-s, c]]
        return T

    # -- kinematics and dynamics -----------------------------------------------------------
    def closure(
        self, q: np.ndarray, v: Optional[np.ndarray] = None
    ) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Kept rows of the closures at (q, v): position error phi [m], Jacobian J (m, nv),
        velocity error J v [m/s], and gamma = Jdot v [m/s^2] (zero joint acceleration)."""
        model, data = self.model, self.data_kin
        if v is None:
            v = self._zero
        pin.computeJointJacobians(model, data, q)
        pin.forwardKinematics(model, data, q, v, self._zero)
        rows, nr = self._rows, len(self.rows)
        phi, vel, gam = np.empty(self.m), np.empty(self.m), np.empty(self.m)
        J = np.empty((self.m, self.nv))
        for k, (cm, cd) in enumerate(zip(self.cmodels, self.cdatas, strict=True)):
            cm.calc(model, data, cd)
            r = slice(nr * k, nr * (k + 1))
            phi[r] = cd.constraint_position_error[rows]
            vel[r] = cd.constraint_velocity_error[rows]
            gam[r] = cd.constraint_acceleration_error[rows]
            J[r] = cm.jacobian(model, data, cd)[rows]
        return phi, J, vel, gam

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space mass matrix M(q) (nv, nv), symmetrised from crba's upper triangle."""
        M = np.array(pin.crba(self.model, self.data_dyn, q))
        il = self._lower
        M[il] = M.T[il]
        return M

    def tree_acceleration(
        self, q: np.ndarray, v: np.ndarray, u: np.ndarray
    ) -> Tuple[np.ndarray, np.ndarray]:
        """Tree acceleration a (nv,) and closure forces lam (m,) under actuator efforts u.

        Args:
            q, v: Tree configuration and velocity.
            u: Efforts (actuated + internal,): tau [N m], then f [N] (the 3-RRR's
                tau1..3, f1..3).
        """
        nv, m = self.nv, self.m
        phi, J, vel, gam = self.closure(q, v)
        M = self.mass_matrix(q)
        h = pin.nonLinearEffects(self.model, self.data_dyn, q, v)
        K = self._K
        K[:nv, :nv] = M
        K[:nv, nv:] = J.T
        K[nv:, :nv] = J
        rhs = np.empty(nv + m)
        rhs[:nv] = -h
        rhs[self.actuated] += u
        if self.baumgarte is not None:
            alpha, beta = self.baumgarte
            gam = gam + 2.0 * alpha * vel + beta * beta * phi
        rhs[nv:] = -gam
        _, _, sol, info = dgesv(K, rhs)
        if info != 0:
            raise ValidationError(
                "the KKT matrix of the forward dynamics is singular "
                "(closure Jacobian rank-deficient: a singular pose?)"
            )
        return sol[:nv], -sol[nv:]

    def rhs(self, x: np.ndarray, xd: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Second derivative of the minimal coordinates under efforts u (tau, then f)."""
        q, v = self.to_tree(x, xd)
        a, _ = self.tree_acceleration(q, v, u)
        return self.rates_acceleration(x, v, a)

    def project(
        self, x: np.ndarray, xd: np.ndarray, free: Optional[np.ndarray] = None
    ) -> Tuple[np.ndarray, np.ndarray]:
        """Project (x, xd) onto the closures' position and velocity manifolds in the
        kinetic-energy metric (Gauss-Newton on the positions, then one linear step).

        Args:
            x: Minimal coordinates.
            xd: Their rates.
            free: Indices of the coordinates the projection may move (all if omitted;
                the tracking simulation holds locked sliders fixed).
        """
        x = np.array(x, float)
        if self.m == 0:  # a tree without closures (a serial arm): nothing to project on
            return x, np.array(xd, float)
        for _ in range(PROJECTION_ITERATIONS):
            q, _v = self.to_tree(x, xd)
            phi, J, _, _ = self.closure(q)
            if np.max(np.abs(phi)) <= PROJECTION_TARGET:
                break
            x = x - self._metric_step(x, q, J, phi, free)
        q, v = self.to_tree(x, xd)
        _, J, vel, _ = self.closure(q, v)
        return x, xd - self._metric_step(x, q, J, vel, free)

    def _metric_step(self, x, q, J, r, free: Optional[np.ndarray] = None) -> np.ndarray:
        T = self._rate_map(x)
        Jm = J @ T
        Mm = T.T @ self.mass_matrix(q) @ T
        if free is None:
            W = np.linalg.solve(Mm, Jm.T)
            return W @ np.linalg.solve(Jm @ W, r)
        Jm, Mm = Jm[:, free], Mm[np.ix_(free, free)]
        W = np.linalg.solve(Mm, Jm.T)
        out = np.zeros(self.nv)
        out[free] = W @ np.linalg.solve(Jm @ W, r)
        return out

    def kinetic_energy(self, x: np.ndarray, xd: np.ndarray) -> float:
        """Kinetic energy [J] of the tree at (x, xd)."""
        q, v = self.to_tree(x, xd)
        return float(pin.computeKineticEnergy(self.model, self.data_dyn, q, v))

    def closure_violation(self, x: np.ndarray) -> float:
        """Largest |position error| of the kept closure rows [m] at x (the closures' own
        residual, :meth:`ConstrainedInverseDynamics.residuals`)."""
        q, _ = self.to_tree(x, self._zero)
        return self.cid.residuals(q, self._zero, self._zero).position

    def task(self, x: np.ndarray) -> np.ndarray:
        """The task coordinates [m, rad] of the tree at minimal coordinates x (the
        replay tree's ``task``)."""
        return np.asarray(self.tree.task(x), float)


# ---------------------------------------------------------------------------------------
# integration


def rk4_step(
    f: Callable[[np.ndarray, np.ndarray, np.ndarray], Tuple[np.ndarray, float]],
    x: np.ndarray,
    xd: np.ndarray,
    h: float,
    u0: np.ndarray,
    um: np.ndarray,
    u1: np.ndarray,
) -> Tuple[np.ndarray, np.ndarray, float]:
    """One classical RK4 step of ``xdd = a(x, xd, u)`` with the power of the inputs.

    The inputs are given at the step's start, middle and end (the two middle stages share
    ``um``), so a step that does not straddle a discontinuity of ``u`` keeps RK4's order.

    Args:
        f: ``f(x, xd, u) -> (xdd, power)``: accelerations and input power [W].
        x: Coordinates at the step's start.
        xd: Their time derivatives.
        h: Step [s].
        u0: Inputs at the start.
        um: Inputs at the middle.
        u1: Inputs at the end.

    Returns:
        ``(x, xd, work)``: the state at the step's end and the work of the inputs over
        the step [J].
    """
    a1, p1 = f(x, xd, u0)
    x2, v2 = x + 0.5 * h * xd, xd + 0.5 * h * a1
    a2, p2 = f(x2, v2, um)
    x3, v3 = x + 0.5 * h * v2, xd + 0.5 * h * a2
    a3, p3 = f(x3, v3, um)
    x4, v4 = x + h * v3, xd + h * a3
    a4, p4 = f(x4, v4, u1)
    x_new = x + h / 6.0 * (xd + 2.0 * v2 + 2.0 * v3 + v4)
    xd_new = xd + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    return x_new, xd_new, h / 6.0 * (p1 + 2.0 * p2 + 2.0 * p3 + p4)
