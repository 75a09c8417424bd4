"""The plant of ``rrr-pin track``: a mechanism's closed-loop forward dynamics (its
:class:`~rrr_pin.mechanism.ReplayTree`) with efforts on the actuated joints (the
controller law of :mod:`rrr_pin.tracking` evaluated at a state, its commands clipped at the
actuators' limits), optionally with the sliders locked; and the baseline robot it is
compared with (:class:`BaselineRobot`).
"""

from __future__ import annotations

from typing import Any, Union

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dgesv

from .errors import ValidationError
from .forward_dynamics import ForwardDynamics
from .mechanism import ReplayTree

__all__ = [
    "BaselineRobot",
    "Plant",
]


class BaselineRobot:
    """The run's baseline robot (its sliders locked at s = 0, or removed) as ``track``
    drives it: its tree and its inverse dynamics at s = sd = sdd = 0.

    Args:
        kind: ``"none"`` or ``"locked"`` (``redundancy.baseline``).
        source: A mechanism's baseline replay tree (:meth:`Mechanism.baseline_replay_tree
            <rrr_pin.mechanism.Mechanism.baseline_replay_tree>`), or an object with a
            ``replay_tree()`` method giving it (the 3-RRR's closed-loop model of the
            baseline, ``ms = 0`` for ``"none"``).

    Attributes:
        tree: The replay tree (its ``state``, ``efforts``).
        n_base: Base actuators.
    """

    def __init__(self, kind: str, source: Union[ReplayTree, Any]):
        self.kind = kind
        self.source = source
        self.tree: ReplayTree = source if isinstance(source, ReplayTree) else source.replay_tree()
        self.n_int = int(len(self.tree.sliders))
        self.n_base = int(len(self.tree.actuated)) - self.n_int

    def torques_many(self, pose: np.ndarray, twist: np.ndarray, acc: np.ndarray) -> np.ndarray:
        """Baseline base torques [N m] of N task states ((N, task) each), (N, n_base)."""
        z = np.zeros((np.shape(pose)[0], self.n_int))
        return np.asarray(self.tree.efforts(pose, twist, acc, z, z, z), float)[:, : self.n_base]

    def torques(self, pose: np.ndarray, twist: np.ndarray, acc: np.ndarray) -> np.ndarray:
        """Baseline base torques taubar [N m] at one task state, (n_base,)."""
        return self.torques_many(
            np.asarray(pose, float)[None],
            np.asarray(twist, float)[None],
            np.asarray(acc, float)[None],
        )[0]


class Plant:
    """Closed-loop forward dynamics of a mechanism with actuated-space feedback,
    optionally with the sliders locked at s = 0.

    The minimal coordinates are :class:`~rrr_pin.simulation.ForwardDynamics`'s; locked
    coordinates stay at zero (their rows and columns are dropped from the KKT system, so
    a massless slider is no singularity).

    The actuated joints are the tree's (:attr:`ReplayTree.actuated
    <rrr_pin.mechanism.ReplayTree.actuated>`): the ``n_base`` base actuators, then the
    sliders unless locked.

    Args:
        dynamics: A mechanism's replay tree, or an object with a ``replay_tree()`` method
            (:class:`~rrr_pin.forward_dynamics.ForwardDynamics`'s argument).
        lock_sliders: Lock the slider coordinates (baselines); else they are actuated.
    """

    def __init__(self, dynamics: Union[ReplayTree, Any], lock_sliders: bool):
        fd = ForwardDynamics(dynamics, massless_sliders=lock_sliders)
        self.fd = fd
        self.dyn = dynamics
        nv = fd.nv
        sliders = [int(i) for i in fd.sliders]
        #: Base actuators (the efforts ``tau``; the sliders' ``f`` follow).
        self.n_base = int(fd.actuated.shape[0]) - len(sliders)
        locked = set(sliders) if lock_sliders else set()
        self.lock_sliders = lock_sliders
        self.free = np.array([i for i in range(nv) if i not in locked], dtype=int)
        act = [int(i) for i in fd.actuated[: self.n_base]] + ([] if lock_sliders else sliders)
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
        nb = self.n_base
        if self.n_act > nb:
            dtau = u_cmd[:nb] - u[:nb]
            if np.any(dtau != 0.0):
                # Clipped base torques: re-solve the slider forces so that the sliders
                # still get the accelerations of the unclipped command (they keep
                # following their plan); the clip acts on the platform alone.
                u_cmd[nb:] += np.linalg.solve(A[nb:, nb:], A[nb:, :nb] @ dtau)
                u[nb:] = np.clip(u_cmd[nb:], -limit[nb:], limit[nb:])
        a = np.zeros(self.fd.nv)
        a[self.free] = a0 + G @ u
        return self.fd.rates_acceleration(x, v, a), u_cmd, u

    def project(self, x: np.ndarray, xd: np.ndarray):
        """Project onto the closures' position and velocity manifolds, moving only the
        free coordinates (:meth:`ForwardDynamics.project`)."""
        return self.fd.project(x, xd, free=self.free)
