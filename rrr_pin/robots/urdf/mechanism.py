"""Any planar mechanism with internal redundancy, from the user's own URDF, as a
:class:`~rrr_pin.mechanism.Mechanism` (``kind = "urdf"``).

The file's tree and ``<loop_closure>`` elements give the mechanism
(:mod:`~rrr_pin.robots.urdf.model`, with every check); :class:`UrdfParams` says which
joints are the motors (tau1..N), which prismatic joints move the sliding masses (s1..M),
which frame follows the task and a guess of one assembly. Along a task motion the tree's
inverse kinematics (:mod:`~rrr_pin.robots.urdf.kinematics`) and Pinocchio's closed-loop
inverse dynamics, identified per row as exact polynomials in the sliders' state
(:mod:`~rrr_pin.robots.urdf.efforts`), give the rows every planner uses.

Whether B = d tau / d sdd and C = d f / d sdd are diagonal is a property of the
mechanism, decided per instance: at construction, on the assembled home and a few
assemblies near it, at random slider positions (one motor per slider, each slider's
column of B and C nonzero only in its own effort, and independent of s). A mechanism
found diagonal then checks every row it computes and refuses a row where it is not
(``MechanismError`` naming the row), so the closed-form per-step QP is never handed a
coupled row.
"""

from __future__ import annotations

from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np
import pinocchio as pin

from ...errors import ConfigError, MechanismError, format_value
from ...mechanism import (
    AffineRows,
    Mechanism,
    MechanismRows,
    ReplayTree,
    RowDynamics,
    SingularityMeasure,
    Sizes,
)
from ..polynomials import EffortPolynomials
from .efforts import STRUCTURE_RTOL, _inputs, identify
from .kinematics import UrdfKinematics, inverse_kinematics
from .model import UrdfModel
from .params import UrdfParams
from .rows import UrdfRowAffine, UrdfRows
from .singularity import singularity_measures

__all__ = ["DIAGONAL_RTOL", "UrdfMechanism"]

#: An entry of B or C counts as zero (or s-independent) when below this fraction of the
#: largest entry (round-off sits ~1e-16 of it).
DIAGONAL_RTOL = 1e-10


class UrdfMechanism(Mechanism):
    """A planar mechanism with internal redundancy read from a URDF (``kind = "urdf"``).

    Args:
        params: The file and the roles of its joints (:class:`UrdfParams`).

    Raises:
        ConfigError: No parameters, or a key that does not fit the file (``robot.<key>``).
        ModelError: The file is not a model Pinocchio builds.
        MechanismError: ``params`` is not a :class:`UrdfParams`, or the file and the
            keys do not make a well-posed planar mechanism.
    """

    kind = "urdf"

    def __init__(self, params: Optional[UrdfParams] = None):
        if params is None:
            raise ConfigError(
                "a URDF mechanism has no defaults: give the file and its joints' roles "
                "(rrr_pin.robots.urdf.UrdfParams)",
                key="robot.urdf",
            )
        if not isinstance(params, UrdfParams):
            raise MechanismError(
                "the URDF mechanism takes rrr_pin.robots.urdf.UrdfParams, "
                f"got {type(params).__name__}"
            )
        self._params = params
        self._model = UrdfModel(params)
        # a per-instance claim (the class attribute is the interface's default False)
        setattr(self, "diagonal_inputs", self._inputs_diagonal())  # noqa: B010

    def _inputs_diagonal(self) -> bool:
        """Whether B and C are diagonal and s-independent at the sample assemblies."""
        um = self._model
        if um.n_act != um.n_int:
            return False
        rng = np.random.default_rng(7)
        mask = np.concatenate([np.eye(um.n_int, dtype=bool)] * 2)
        for q in um.sample_configurations():
            P = um.dynamics.effort_map(q)
            ref = _inputs(um, P, q)
            scale = float(np.max(np.abs(ref)))
            tol = DIAGONAL_RTOL * (scale if scale > 0.0 else 1.0)
            for _ in range(3):
                qs = q.copy()
                qs[um.internal_q] = rng.uniform(-um.stroke, um.stroke, um.n_int)
                B = _inputs(um, P, qs)
                if np.max(np.abs(np.where(mask, 0.0, B))) > tol or np.max(np.abs(B - ref)) > tol:
                    return False
        return True

    def __repr__(self) -> str:
        return "UrdfMechanism(" + repr(self._params) + ")"

    def __eq__(self, other: object) -> bool:
        return (
            isinstance(other, UrdfMechanism)
            and other._params == self._params
            and other._model.sha256 == self._model.sha256
        )

    def __hash__(self) -> int:
        return hash((self.kind, self._params, self._model.sha256))

    @property
    def params(self) -> UrdfParams:
        return self._params

    @property
    def model(self) -> UrdfModel:
        """The loaded and checked URDF (Pinocchio model, dynamics, assembled home)."""
        return self._model

    @property
    def sizes(self) -> Sizes:
        um = self._model
        return Sizes(actuated=um.n_act, internal=um.n_int, task=um.n_task)

    @property
    def stroke(self) -> float:
        """The smallest half-range of the internal joints' URDF limits, min over them of
        min(upper, -lower) [m] (every slider plans in [-stroke, stroke])."""
        return self._model.stroke

    @property
    def task_names(self) -> Tuple[str, ...]:
        return tuple(self._params.task)

    @property
    def angular_radius(self) -> float:
        """With a task with phi, the farthest point of the task frame's body from the task
        frame, in the base's xy plane [m]: the origins of the body's joint, of the joints
        it carries and of its frames (links fixed to it, loop-closure frames on it), at
        the assembled home (a rigid body: the distance is the same at every assembly).
        The generic 3-RRR's (``models/urdf/rrr_paper.urdf``, task frame ``platform``) is
        its platform radius, to round-off. 0.0 for a task (x, y), which has no angle."""
        if "phi" not in self._params.task:
            return 0.0
        return _body_reach(self._model)

    def rows(
        self,
        times: np.ndarray,
        pose: np.ndarray,
        twist: np.ndarray,
        acc: np.ndarray,
        baseline: str = "none",
    ) -> UrdfRows:
        times = np.atleast_1d(np.asarray(times, dtype=float))
        kin = inverse_kinematics(self._model, times, pose, twist, acc)
        poly, taubar = identify(self._model, kin, times, baseline)
        if self.diagonal_inputs:
            self._check_rows_diagonal(poly, times)
        return UrdfRows(kin, taubar, poly)

    def _check_rows_diagonal(self, poly, times: np.ndarray) -> None:
        m = poly.n_int
        mask = np.concatenate([np.eye(m, dtype=bool)] * 2)[None]
        scale = np.max(np.abs(poly.B0), axis=(1, 2))
        tol = DIAGONAL_RTOL * np.where(scale > 0.0, scale, 1.0)
        off = np.max(np.abs(np.where(mask, 0.0, poly.B0)), axis=(1, 2))
        dep = np.max(np.abs(poly.B1), axis=(1, 2, 3)) * self.stroke
        bad = np.flatnonzero((off > tol) | (dep > tol))
        if bad.size:
            k = int(bad[0])
            raise MechanismError(
                f"t = {float(times[k]):.6g} s: the sliders' inputs B, C are not diagonal on "
                f"this row (off-diagonal {format_value(float(off[k]))}, change with s "
                f"{format_value(float(dep[k]))}, of largest {format_value(float(scale[k]))}), "
                "though they were at the assemblies checked at construction; the closed form "
                "cannot plan it"
            )

    def singularity_measures(self, rows: MechanismRows) -> Tuple[SingularityMeasure, ...]:
        """The two condition numbers the rows were checked on, as ``1 / cond``, at each
        row's configuration (the rows keep it; no inverse kinematics again):
        ``serial``, ``1 / cond(J_fwd)`` of the scaled map of the actuated joints' rates
        to the task's (limit ``1 / SERIAL_COND_MAX``), and ``parallel``,
        ``1 / cond(J_cp)`` of the scaled closures' Jacobian in the passive joints (limit
        ``1 / PARALLEL_COND_MAX``). A mechanism without loop closures (a serial chain:
        no passive joints, no parallel singularity) gives ``serial`` alone
        (:mod:`~rrr_pin.robots.urdf.singularity`).

        Raises:
            MechanismError: ``rows`` are not a URDF mechanism's.
        """
        return singularity_measures(self._model, _rows(rows).kin.q)

    def row_affine(self, rows: MechanismRows, optimised: np.ndarray) -> AffineRows:
        return UrdfRowAffine(_rows(rows).poly, np.asarray(optimised), self.diagonal_inputs)

    def efforts(
        self, rows: MechanismRows, s: np.ndarray, sd: np.ndarray, sdd: np.ndarray
    ) -> Tuple[np.ndarray, np.ndarray]:
        return _rows(rows).poly.efforts(s, sd, sdd)

    def row_dynamics(self, rows: MechanismRows, model: Any = None) -> RowDynamics:
        """The closed-loop inverse dynamics of the whole tree (with its sliding masses)
        at row k's tree motion, the internal joints at (s, sd, sdd): Pinocchio's at every
        call, not the identified polynomials."""
        kin = _rows(rows).kin
        um = self._model
        iq, iv, solve = um.internal_q, um.internal_v, um.dynamics.solve

        def at(k: int, s: Sequence[float], sd: Sequence[float]) -> Callable[..., np.ndarray]:
            q, v, a0 = kin.q[k].copy(), kin.v[k].copy(), kin.a[k]
            q[iq], v[iv] = s, sd

            def efforts(sdd: np.ndarray) -> np.ndarray:
                a = a0.copy()
                a[iv] = sdd
                return solve(q, v, a).u

            return efforts

        return at

    def effort_polynomials(
        self, rows: MechanismRows, rtol: float = STRUCTURE_RTOL
    ) -> EffortPolynomials:
        """The rows' efforts as :class:`~rrr_pin.robots.polynomials.EffortPolynomials`
        (the 3-RRR's form, which the global planner's arithmetic is written on) when
        they have its structure (see
        :meth:`~rrr_pin.robots.urdf.efforts.UrdfPolynomials.effort_polynomials`).

        Raises:
            MechanismError: They do not (e.g. not one slider per motor, or B not
                diagonal): the global method cannot plan this mechanism.
        """
        poly = _rows(rows).poly.effort_polynomials(rtol)
        if poly is None:
            raise MechanismError(
                f"mechanism {format_value(self.kind)} gives no effort polynomials of the "
                "global method's form (one slider per motor, each acting on its own effort "
                "alone, B constant in s)"
            )
        return poly

    def task_polynomials(
        self, pose: np.ndarray, twist: np.ndarray, acc: np.ndarray
    ) -> EffortPolynomials:
        """:meth:`effort_polynomials` at N task states that need not be rows of a motion
        (the global planner's samples just inside a step where the task's acceleration
        jumps): each state's rows computed alone (:meth:`state_rows`: reached from the
        assembled home, nothing checked from one state to the next).

        Raises:
            KinematicsError: A state out of reach or singular.
            MechanismError: The efforts are not of the global method's form.
        """
        pose = np.atleast_2d(np.asarray(pose, dtype=float))
        times = np.zeros(pose.shape[0])  # (no time: the states need not follow each other)
        return self.effort_polynomials(self.state_rows(times, pose, twist, acc))

    def result_columns(self) -> Tuple[str, ...]:
        """The run's result table, in file order: ``t``; the task coordinates, their rates
        (``d``) and accelerations (``dd``); ``tau1..N``, ``taubar1..N`` (actuated
        order); ``s``, ``sd``, ``sdd`` and ``f`` per slider (internal order, each
        group whole); the tree's joints (:meth:`joint_column_names`); ``phase``."""
        task = self.task_names
        act, internal = range(1, self.sizes.actuated + 1), range(1, self.sizes.internal + 1)
        return (
            ("t",)
            + task
            + tuple(c + "d" for c in task)
            + tuple(c + "dd" for c in task)
            + tuple(f"{p}{i}" for p in ("tau", "taubar") for i in act)
            + tuple(f"{p}{i}" for p in ("s", "sd", "sdd", "f") for i in internal)
            + self.joint_column_names()
            + ("phase",)
        )

    def joint_column_names(self) -> Tuple[str, ...]:
        return tuple(name for name, _, _ in self._joint_coordinates())

    def _joint_coordinates(self):
        """``(column, q index, part)`` of every joint of the tree, in Pinocchio's order:
        ``q_<joint>``, and ``q_<joint>_x|y|phi`` for a planar joint; an internal joint's
        part is its slider's index (its coordinate is the plan's s, not the rows')."""
        um = self._model
        model = um.model
        out: List[Tuple[str, int, Any]] = []
        internal = {name: i for i, name in enumerate(self._params.internal)}
        for j in range(1, model.njoints):
            name = model.names[j]
            if name in internal:
                out.append((f"q_{name}", -1, internal[name]))
                continue
            iq, nq = int(model.idx_qs[j]), model.joints[j].nq
            if nq == 1:
                out.append((f"q_{name}", iq, ""))
            elif nq == 4 and model.joints[j].nv == 3:  # planar: x, y, cos, sin
                out += [(f"q_{name}_{c}", iq, c) for c in ("x", "y", "phi")]
            else:  # pragma: no cover - the plane check admits no other joint
                raise MechanismError(f"joint {format_value(name)}: no column for its kind")
        return out

    def joint_columns(self, rows: MechanismRows, s: np.ndarray) -> Dict[str, np.ndarray]:
        q = _rows(rows).kin.q
        out: Dict[str, np.ndarray] = {}
        for column, iq, part in self._joint_coordinates():
            if isinstance(part, int):  # a slider joint: the plan's position
                out[column] = np.asarray(s, float)[:, part].copy()
            elif part == "x":
                out[column] = q[:, iq].copy()
            elif part == "y":
                out[column] = q[:, iq + 1].copy()
            elif part == "phi":
                out[column] = np.arctan2(q[:, iq + 3], q[:, iq + 2])
            else:
                out[column] = q[:, iq].copy()
        return out

    def summary_parameters(self) -> Dict[str, Any]:
        p = self._params
        home: Dict[str, Any] = {k: list(v) if isinstance(v, tuple) else v for k, v in p.home_pairs}
        return {
            "kind": self.kind,
            "urdf": str(p.urdf),
            "urdf_sha256": self._model.sha256,
            "actuated": list(p.actuated),
            "internal": list(p.internal),
            "task_frame": p.task_frame,
            "task": list(p.task),
            "home": home,
        }

    def urdf(self) -> str:
        return self._model.text

    def state_rows(
        self,
        times: np.ndarray,
        pose: np.ndarray,
        twist: np.ndarray,
        acc: np.ndarray,
        baseline: str = "none",
    ) -> UrdfRows:
        """Each state's inverse kinematics on its own (reached from the assembled home),
        then the identification of all of them at once."""
        times = np.atleast_1d(np.asarray(times, dtype=float))
        pose, twist, acc = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (pose, twist, acc))
        n = int(pose.shape[0])
        if n == 0:
            return self.rows(times, pose, twist, acc, baseline)
        parts = [
            inverse_kinematics(
                self._model, times[k : k + 1], pose[k : k + 1], twist[k : k + 1], acc[k : k + 1]
            )
            for k in range(n)
        ]
        kin = UrdfKinematics(*(np.concatenate(a) for a in zip(*parts, strict=True)))
        poly, taubar = identify(self._model, kin, times, baseline)
        if self.diagonal_inputs:
            self._check_rows_diagonal(poly, times)
        return UrdfRows(kin, taubar, poly)

    def mjcf(self, timestep: float) -> str:
        """The MJCF of MuJoCo's replay, generated from the file's tree
        (:func:`~rrr_pin.robots.urdf.mjcf.mjcf_text`)."""
        from .mjcf import mjcf_text

        return mjcf_text(self._model, timestep)

    def replay_tree(self) -> ReplayTree:
        """The file's tree and closures (:func:`~rrr_pin.robots.urdf.replay.replay_tree`).

        Raises:
            ConfigError: An internal joint that moves no mass (``robot.internal``).
        """
        from .replay import replay_tree

        return replay_tree(self._model, "plan")

    def baseline_replay_tree(self, kind: str) -> ReplayTree:
        """``"none"``: the tree with the bodies the internal joints move given zero
        inertia; ``"locked"``: the tree with each internal joint's coordinate 0 at its
        home value (:func:`~rrr_pin.robots.urdf.replay.replay_tree`)."""
        from .replay import replay_tree

        if kind not in ("none", "locked"):
            return super().baseline_replay_tree(kind)
        return replay_tree(self._model, kind)

    # -- the meshcat viewer's scene (:mod:`~rrr_pin.robots.urdf.scene`) -------------------

    def urdf_package_dirs(self) -> List[str]:
        """Where the viewer looks for the file's meshes: the URDF's own folder."""
        return [str(self._model.path.resolve().parent)]

    def tree_configurations(self, columns: Mapping[str, np.ndarray]) -> np.ndarray:
        """The tree's q per row from the table's ``q_<joint>`` columns."""
        from .scene import tree_configurations

        return tree_configurations(self._model, columns)

    def base_points(self) -> np.ndarray:
        """The actuated joints' origins at the assembled home."""
        from .scene import base_points

        return base_points(self._model)

    def workspace_points(self, columns: Mapping[str, np.ndarray]) -> np.ndarray:
        from .scene import workspace_points

        return workspace_points(self._model, columns)

    def visual_width(self) -> float:
        from .scene import visual_width

        return visual_width(self._model)

    def torque_marker_radius(self) -> float:
        from .scene import torque_marker_radius

        return torque_marker_radius(self._model)


def _rows(rows: MechanismRows) -> UrdfRows:
    if not isinstance(rows, UrdfRows):
        raise MechanismError(f"a URDF mechanism's rows are UrdfRows, got {type(rows).__name__}")
    return rows


def _body_reach(um: UrdfModel) -> float:
    """The farthest origin of a joint or frame on the task frame's body from the task
    frame, in the xy plane at the assembled home [m] (:attr:`UrdfMechanism.angular_radius`)."""
    model = um.model
    data = model.createData()  # (the model's own data is the kinematics' scratch space)
    pin.framesForwardKinematics(model, data, um.home.q)
    body = model.frames[um.task_fid].parentJoint
    points = [data.oMi[body].translation]
    points += [data.oMi[j].translation for j in range(1, model.njoints) if model.parents[j] == body]
    points += [data.oMf[k].translation for k, f in enumerate(model.frames) if f.parentJoint == body]
    origin = data.oMf[um.task_fid].translation
    return max(float(np.hypot(*(p - origin)[:2])) for p in points)
