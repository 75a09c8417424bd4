"""Inverse kinematics of a URDF mechanism along a task motion, on the whole tree.

Per row, damped Newton (:meth:`UrdfModel.newton
<rrr_pin.robots.urdf.model.UrdfModel.newton>`) solves the closures' residuals and the
task error over every joint but the internal ones (held at 0: they move neither the task
nor a closure). The first row is reached from the assembled home along the straight task
segment between them, in steps of at most :data:`CONTINUATION_STEP`; each later row
starts from the previous row's state carried forward by its rates and accelerations.
The rates and accelerations come from the same Jacobian J of the rows in the unknowns:
``J v = (0, twist)`` and ``J a = (0, acc) - drift``, the drift being the rows' second
derivative at zero joint acceleration, from Pinocchio's frame accelerations (not finite
differences).

Each row is checked (:meth:`UrdfModel.singular
<rrr_pin.robots.urdf.model.UrdfModel.singular>`): the scaled closure Jacobian in the
passive joints ill conditioned is a parallel singularity, the scaled map of the actuated
joints' rates to the task's ill conditioned a serial one; and the signs of their
determinants, the working mode home picked, must stay those of home from row to row (a
sign change is a singularity the grid stepped over, refused like the 3-RRR's). Each
refusal is a :class:`~rrr_pin.errors.KinematicsError` naming the row's time and pose.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Optional, Tuple

import numpy as np
import pinocchio as pin

from ...errors import (
    KinematicsError,
    ParallelSingularityError,
    SerialSingularityError,
    UnreachablePoseError,
    format_value,
)
from .model import (
    ASSEMBLY_TOL,
    PARALLEL_COND_MAX,
    SERIAL_COND_MAX,
    Configuration,
    UrdfModel,
    wrap_angle,
)

__all__ = ["CONTINUATION_STEP", "UrdfKinematics", "inverse_kinematics", "solve_state"]

#: Largest step of the continuation from home to the first row: scaled task coordinates
#: (over the length scale; rad).
CONTINUATION_STEP = 0.05


class UrdfKinematics(NamedTuple):
    """The tree's motion along N rows.

    Attributes:
        pose: (N, task) task coordinates [m, rad].
        twist: (N, task) their rates [m/s, rad/s].
        acc: (N, task) their accelerations [m/s^2, rad/s^2].
        q: (N, nq) tree configurations (the internal joints at 0).
        v: (N, nv) joint velocities (the internal ones 0).
        a: (N, nv) joint accelerations (the internal ones 0).
        det_parallel: (N,) det of the scaled closure Jacobian in the passive joints (1
            without closures).
        det_serial: (N,) det of the scaled map of the actuated rates to the task's.
    """

    pose: np.ndarray
    twist: np.ndarray
    acc: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    det_parallel: np.ndarray
    det_serial: np.ndarray


def _rows(x: np.ndarray, n: int, task: int, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim == 1 and n == 1:
        a = a[None, :]
    if a.shape != (n, task):
        raise ValueError(f"{name} must have shape ({n}, {task}), got {np.shape(x)}")
    return a


def inverse_kinematics(
    um: UrdfModel,
    times: np.ndarray,
    pose: np.ndarray,
    twist: np.ndarray,
    acc: np.ndarray,
) -> UrdfKinematics:
    """The tree's motion along the task motion, every row checked (module docstring).

    Args:
        um: The mechanism's model.
        times: (N,) row times [s] (named in errors).
        pose: (N, task) task coordinates [m, rad].
        twist: (N, task) their rates [m/s, rad/s].
        acc: (N, task) their accelerations [m/s^2, rad/s^2].

    Raises:
        UnreachablePoseError: A row whose closures and task cannot be solved.
        SerialSingularityError, ParallelSingularityError: A singular row, or a
            determinant's sign changed between two rows (or between home and the first).
    """
    times = np.atleast_1d(np.asarray(times, dtype=float))
    n, task = times.shape[0], um.n_task
    pose, twist, acc = (
        _rows(x, n, task, nm) for x, nm in ((pose, "pose"), (twist, "twist"), (acc, "acc"))
    )
    model = um.model
    nq, nv = model.nq, model.nv
    Q, V, A = np.zeros((n, nq)), np.zeros((n, nv)), np.zeros((n, nv))
    det_p, det_s = np.zeros(n), np.zeros(n)
    q_prev: Optional[np.ndarray] = None
    for k in range(n):
        t = float(times[k])
        if not (
            np.all(np.isfinite(pose[k]))
            and np.all(np.isfinite(twist[k]))
            and np.all(np.isfinite(acc[k]))
        ):
            raise KinematicsError(f"non-finite task state at t = {t:.6g} s")
        if q_prev is None:
            conf = _from_home(um, pose[k], t)
        else:
            dt = t - float(times[k - 1])
            step = V[k - 1] * dt + 0.5 * A[k - 1] * dt * dt
            conf = um.newton(pin.integrate(model, q_prev, step), pose[k])
            if conf.residual > ASSEMBLY_TOL:  # the prediction may overshoot a fold: retry
                conf = um.newton(q_prev, pose[k])
            if conf.residual > ASSEMBLY_TOL:
                raise UnreachablePoseError(
                    f"the closures and the task cannot be solved from the previous row "
                    f"(scaled residual {conf.residual:.3g} left)",
                    pose=pose[k],
                    time=t,
                )
        since = "home" if k == 0 else f"t = {float(times[k - 1]):.6g} s"
        dp, ds = _check(um, conf, pose[k], t, since)
        v, a = _rates(um, conf, twist[k], acc[k])
        Q[k], V[k], A[k] = conf.q, v, a
        det_p[k], det_s[k] = dp, ds
        q_prev = conf.q
    return UrdfKinematics(pose, twist, acc, Q, V, A, det_p, det_s)


def _from_home(um: UrdfModel, target: np.ndarray, t: Optional[float]):
    """The first row, reached from the assembled home along the straight task segment."""
    start = um.task_pose(um.home.q)
    delta = np.asarray(target, dtype=float) - start
    if delta.size == 3:
        delta[2] = wrap_angle(delta[2])
    scaled = np.abs(delta) * um.row_scale[um.n_closure_rows :]
    steps = max(1, int(math.ceil(float(np.max(scaled, initial=0.0)) / CONTINUATION_STEP)))
    q = um.home.q
    conf = None
    for i in range(1, steps + 1):
        conf = um.newton(q, start + delta * (i / steps))
        if conf.residual > ASSEMBLY_TOL:
            raise UnreachablePoseError(
                f"the closures and the task cannot be solved on the way from home "
                f"(task {format_value([float(x) for x in start])}) to the first row "
                f"(scaled residual {conf.residual:.3g} left at step {i} of {steps})",
                pose=target,
                time=t,
            )
        q = conf.q
    assert conf is not None
    return conf


def _check(um: UrdfModel, conf: Configuration, pose: np.ndarray, t: Optional[float], since: str):
    """Refuse a singular configuration, or one out of home's working mode (``since``
    names where the mode was last known); returns the two determinants."""
    kind, cond, dp, ds = um.singular(conf.J)
    if kind == "parallel":
        raise ParallelSingularityError(
            f"parallel singularity: condition number {cond:.3g} of the closures' "
            f"Jacobian in the passive joints (limit {PARALLEL_COND_MAX:.3g})",
            pose=pose,
            time=t,
        )
    if kind == "serial":
        raise SerialSingularityError(
            f"serial singularity: condition number {cond:.3g} of the map from the "
            f"actuated joints' rates to the task's (limit {SERIAL_COND_MAX:.3g})",
            pose=pose,
            time=t,
        )
    at = "" if t is None else f" and t = {t:.6g} s"
    if math.copysign(1.0, dp) != um.signs[0]:
        raise ParallelSingularityError(
            f"the path crosses a parallel singularity between {since}{at} "
            "(det of the closures' Jacobian in the passive joints changes sign)",
            pose=pose,
            time=t,
        )
    if math.copysign(1.0, ds) != um.signs[1]:
        raise SerialSingularityError(
            f"the path crosses a serial singularity between {since}{at} "
            "(det of the map from the actuated rates to the task's changes sign: the "
            "working mode would change)",
            pose=pose,
            time=t,
        )
    return dp, ds


def _rates(um: UrdfModel, conf: Configuration, twist: np.ndarray, acc: np.ndarray):
    """Joint velocities and accelerations (nv,) of a solved configuration from the task's
    rates: ``J v = (0, twist)``, ``J a = (0, acc) - drift`` (internal joints 0)."""
    nc, nv, cols = um.n_closure_rows, um.model.nv, um.unknown_v
    J = conf.J
    rhs = np.zeros(nc + um.n_task)
    rhs[nc:] = twist
    v = np.zeros(nv)
    v[cols] = np.linalg.solve(J, rhs)
    rhs = -um.drift(conf.q, v)
    rhs[nc:] += acc
    a = np.zeros(nv)
    a[cols] = np.linalg.solve(J, rhs)
    return v, a


def solve_state(
    um: UrdfModel,
    pose: np.ndarray,
    twist: np.ndarray,
    acc: np.ndarray,
    start: Optional[np.ndarray] = None,
) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The tree's (q, v, a) at one task state on its own (the internal joints at 0):
    Newton from ``start`` (a configuration of a nearby state) when it converges in home's
    working mode, else from the assembled home along the straight task segment (as the
    first row of :func:`inverse_kinematics`). Nothing is checked against another state.

    Args:
        um: The mechanism's model.
        pose: (task,) task coordinates [m, rad].
        twist: (task,) their rates [m/s, rad/s].
        acc: (task,) their accelerations [m/s^2, rad/s^2].
        start: A warm start, or None.

    Raises:
        UnreachablePoseError, SerialSingularityError, ParallelSingularityError: As
            :func:`inverse_kinematics`'s first row.
    """
    pose = np.asarray(pose, dtype=float)
    if not (np.all(np.isfinite(pose)) and np.all(np.isfinite(twist)) and np.all(np.isfinite(acc))):
        raise KinematicsError("non-finite task state")
    conf = None
    if start is not None:
        conf = um.newton(start, pose)
        if conf.residual > ASSEMBLY_TOL:
            conf = None
        else:
            kind, _, dp, ds = um.singular(conf.J)
            if (
                kind
                or math.copysign(1.0, dp) != um.signs[0]
                or math.copysign(1.0, ds) != um.signs[1]
            ):
                conf = None
    if conf is None:
        conf = _from_home(um, pose, None)
        _check(um, conf, pose, None, "home and this state")
    v, a = _rates(um, conf, np.asarray(twist, float), np.asarray(acc, float))
    return conf.q, v, a
