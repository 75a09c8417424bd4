"""The replay trees of a URDF mechanism: the user's own tree and loop closures driven
through forward dynamics by ``rrr-pin validate`` and ``rrr-pin track``
(:class:`~rrr_pin.mechanism.ReplayTree`).

Three trees share the file's kinematics and differ in their bodies:

- ``"plan"``: the file as it is (what the run planned on);
- ``"none"``: the bodies moved by each internal joint given zero inertia (the baseline
  ``none``, :attr:`UrdfModel.dynamics_none <rrr_pin.robots.urdf.model.UrdfModel>`);
- ``"locked"``: each internal joint's placement moved along its axis by its home value,
  so that its coordinate 0 is the home value the baseline ``locked`` holds it at (its
  masses and every other body unchanged; no internal joint moves the task or a closure,
  so the closures' frames do not move).

A state's tree motion comes from the mechanism's inverse kinematics of that state alone
(:func:`~rrr_pin.robots.urdf.kinematics.solve_state`), warm-started from the tree's last
solution when its pose is within one continuation step
(:data:`~rrr_pin.robots.urdf.kinematics.CONTINUATION_STEP`) and Newton lands in home's
working mode (the replay asks for thousands of states in time order), else from the
assembled home; the internal joints then take
the sliders' state. The efforts are the closed-loop inverse dynamics of that motion
(:meth:`ConstrainedInverseDynamics.solve
<rrr_pin.closed_loop.ConstrainedInverseDynamics.solve>`: ``rnea``, the closures'
Jacobian and one solve), the evaluation the run's polynomials were identified from and
verified against (to 1e-10 of the largest effort, :mod:`~rrr_pin.robots.urdf.efforts`).
The task point is read off the tree by Pinocchio's forward kinematics of the task frame.
"""

from __future__ import annotations

import math
from typing import Any, List, Optional

import numpy as np
import pinocchio as pin

from ...closed_loop import PLANAR_ROWS, ConstrainedInverseDynamics
from ...errors import ConfigError, format_value
from ...mechanism import ReplayTree
from .kinematics import CONTINUATION_STEP, solve_state
from .model import UrdfModel, wrap_angle

__all__ = ["REPLAY_KINDS", "internal_axis", "minimal_to_q", "replay_tree"]

#: The trees :func:`replay_tree` builds.
REPLAY_KINDS = ("plan", "none", "locked")


def internal_axis(model: pin.Model, joint: int) -> np.ndarray:
    """The unit axis (3,) of a prismatic joint in its own frame (its motion subspace's
    linear part, whatever Pinocchio's joint type: PX, PY, PZ or unaligned)."""
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    S = np.asarray(data.joints[joint].S, dtype=float).reshape(6, -1)
    return np.array(S[:3, 0], dtype=float)


def minimal_to_q(model: pin.Model, x: np.ndarray) -> np.ndarray:
    """Pinocchio's q of minimal coordinates x (nv,): a revolute or prismatic joint's
    coordinate as it is, a planar joint's (x, y, phi) as (x, y, cos phi, sin phi)."""
    q = np.empty(model.nq)
    for k in range(1, model.njoints):
        iq, iv = int(model.idx_qs[k]), int(model.idx_vs[k])
        if model.joints[k].nq == 4:  # planar (the plane check admits no other)
            q[iq : iq + 4] = (x[iv], x[iv + 1], math.cos(x[iv + 2]), math.sin(x[iv + 2]))
        else:
            q[iq] = x[iv]
    return q


def _dynamics(um: UrdfModel, kind: str) -> ConstrainedInverseDynamics:
    if kind == "plan":
        return um.dynamics
    if kind == "none":
        return um.dynamics_none
    model = pin.Model(um.model)
    for name, h in zip(um.params.internal, um.home_internal, strict=True):
        j = model.getJointId(name)
        shift = pin.SE3(np.eye(3), internal_axis(model, j) * float(h))
        model.jointPlacements[j] = model.jointPlacements[j] * shift
    return ConstrainedInverseDynamics(
        model,
        um.loaded.constraint_models,
        actuated=um.actuated_v + um.internal_v,
        rows=PLANAR_ROWS,
    )


def _check_masses(um: UrdfModel) -> None:
    """Every internal joint must move some mass (else its coordinate has no inertia and
    the forward dynamics that drives it is singular)."""
    model = um.model
    for name in um.params.internal:
        j = model.getJointId(name)
        mass = sum(float(model.inertias[int(k)].mass) for k in model.subtrees[j])
        if not mass > 0.0:
            raise ConfigError(
                f"joint {format_value(name)} moves no mass: the replay drives the sliders "
                "through forward dynamics, which needs a sliding mass on each",
                key="robot.internal",
            )


def replay_tree(um: UrdfModel, kind: str = "plan") -> ReplayTree:
    """The replay tree ``kind`` of :data:`REPLAY_KINDS` (module docstring).

    Args:
        um: The mechanism's model.
        kind: ``"plan"``, ``"none"`` or ``"locked"``.

    Raises:
        ConfigError: ``"plan"`` or ``"locked"`` with an internal joint that moves no mass
            (key ``robot.internal``).
        ValueError: An unknown kind.
    """
    if kind not in REPLAY_KINDS:
        raise ValueError(f"kind must be one of {REPLAY_KINDS}, got {format_value(kind)}")
    if kind != "none":
        _check_masses(um)
    dyn = _dynamics(um, kind)
    model = dyn.model
    data = model.createData()
    iq, iv = um.internal_q, um.internal_v
    task_fid = model.getFrameId(um.params.task_frame)
    n_task = um.n_task
    # the last solution and its pose, the warm start of a state near it (the replay asks
    # for states in time order); a per-tree value, never shared between trees
    last: List[Optional[np.ndarray]] = [None, None]
    scale = um.row_scale[um.n_closure_rows :]

    def state(pose, twist, acc, s, sd, sdd):
        pose = np.asarray(pose, dtype=float)
        start, prev = last
        if start is not None and prev is not None:
            d = np.abs(pose - prev)
            if n_task == 3:
                d[2] = abs(wrap_angle(float(pose[2] - prev[2])))
            if float(np.max(d * scale)) > CONTINUATION_STEP:
                start = None
        q, v, a = solve_state(um, pose, twist, acc, start=start)
        last[0], last[1] = q, pose.copy()
        q, v, a = q.copy(), v.copy(), a.copy()
        q[iq], v[iv], a[iv] = s, sd, sdd
        return q, v, a

    def efforts(pose, twist, acc, s, sd, sdd) -> np.ndarray:
        n = len(pose)
        out = np.empty((n, len(um.actuated_v) + len(iv)))
        for j in range(n):
            q, v, a = state(pose[j], twist[j], acc[j], s[j], sd[j], sdd[j])
            out[j] = dyn.solve(q, v, a).u
        return out

    def task(x: np.ndarray) -> np.ndarray:
        pin.framesForwardKinematics(model, data, minimal_to_q(model, x))
        M = data.oMf[task_fid]
        out: List[Any] = [M.translation[0], M.translation[1]]
        if n_task == 3:
            out.append(math.atan2(M.rotation[1, 0], M.rotation[0, 0]))
        return np.array(out, dtype=float)

    actuated = np.array(um.actuated_v + um.internal_v, dtype=int)
    return ReplayTree(dyn, actuated, np.array(iv, dtype=int), state, efforts, task)
