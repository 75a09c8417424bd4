"""The 3-RRR's side of the replays (``rrr-pin validate``, ``rrr-pin track``): its
baseline robot's replay tree and its recomputed result columns, on its per-call
Pinocchio model (:class:`~rrr_pin.robots.three_rrr.dynamics.RRRDynamics`), behind the
members of :class:`~rrr_pin.robots.three_rrr.mechanism.ThreeRRR`.
"""

from __future__ import annotations

from typing import Optional, Tuple

import numpy as np

from ...errors import KinematicsError
from ...mechanism import ReplayTree
from .dynamics import Baseline, RRRDynamics
from .kinematics import inverse_kinematics
from .params import RobotParams

__all__ = ["baseline_replay_tree", "recompute_columns"]


def baseline_replay_tree(robot: RobotParams, kind: str) -> ReplayTree:
    """The replay tree of the 3-RRR's baseline robot (``redundancy.baseline``): for
    ``"none"`` the robot with ``ms = 0`` (its sliders massless, so the tree says
    ``massless_sliders``), for ``"locked"`` the robot itself (the masses held at s = 0).

    Args:
        robot: The run's robot.
        kind: ``"none"`` or ``"locked"``.

    Raises:
        ValueError: Another kind.
    """
    return Baseline(robot, kind).dynamics.replay_tree()


def recompute_columns(
    robot: RobotParams,
    times: np.ndarray,
    pose: np.ndarray,
    twist: np.ndarray,
    acc: np.ndarray,
    s: np.ndarray,
    sd: np.ndarray,
    sdd: np.ndarray,
    baseline: str = "none",
) -> Tuple[np.ndarray, Optional[str]]:
    """theta, beta [rad], taubar, tau [N m] and f [N] of every row, (N, 15), each row on
    its own through the per-call Pinocchio model (inverse kinematics of the row's pose,
    :meth:`RRRDynamics.inverse_dynamics`, :meth:`Baseline.torques`): another route than
    the run's polynomials (:meth:`ThreeRRR.recompute_columns
    <rrr_pin.mechanism.Mechanism.recompute_columns>`).

    Returns:
        ``(values, failure)``: the rows up to the first that cannot be recomputed (NaN
        after it) and None, or the line naming that row and its time.
    """
    dyn = RRRDynamics(robot)
    base = Baseline(robot, baseline)
    n = int(np.shape(pose)[0])
    got = np.full((n, 15), np.nan)
    for k in range(n):
        try:
            kin = inverse_kinematics(robot, pose[k], twist[k], acc[k])
            res = dyn.inverse_dynamics(pose[k], twist[k], acc[k], s[k], sd[k], sdd[k], kin=kin)
            bar = base.torques(pose[k], twist[k], acc[k], kin=kin)
        except KinematicsError as e:
            return got, f"row {k + 1} (t = {times[k]:.6g} s): its state cannot be recomputed: {e}"
        got[k] = np.concatenate([kin.theta, kin.beta, bar, res.tau, res.f])
    return got, None
