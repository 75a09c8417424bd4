"""The 3-RRR of the source paper as a :class:`~rrr_pin.mechanism.Mechanism`.

Three legs G_i B_i A_i on a base circle, each distal link a track of half-length l2 with
a sliding mass on it; the platform's pose (x, y, phi) is the task. Slider i's
acceleration acts on base torque i alone, ``B_ii = ms l1 sin(beta_i - theta_i)``, and on
its own force, ``C_ii = ms`` (:mod:`rrr_pin.batch`), so :attr:`diagonal_inputs` holds and
the per-step QP is exact per slider in closed form.
"""

from __future__ import annotations

from typing import Any, Callable, Dict, Mapping, Optional, Sequence, Tuple

import numpy as np

from ...mechanism import (
    AffineRows,
    Mechanism,
    MechanismRows,
    MujocoReplay,
    PointFault,
    ReplayTree,
    RowDynamics,
    SingularityMeasure,
    Sizes,
    indexed_measures,
)
from ..polynomials import EffortPolynomials
from .params import RobotParams
from .rows import GridRows, RowAffine, platform_rows

__all__ = ["SIZES", "ThreeRRR"]

#: Three legs: three base actuators, three sliders, the platform's (x, y, phi).
SIZES = Sizes(actuated=3, internal=3, task=3)
#: The leg angles of each row [rad], the result table's columns after the platform's.
_JOINT_COLUMNS = tuple(f"{p}{i}" for p in ("theta", "beta") for i in (1, 2, 3))
#: Suffixes of a coordinate's value, rate and acceleration columns (``x``, ``xd``, ``xdd``).
_RATES = ("", "d", "dd")


class ThreeRRR(Mechanism):
    """The 3-RRR with a sliding mass on each distal link (``kind = "3rrr"``).

    Args:
        params: Geometry and inertia (default: the paper's robot).
    """

    kind = "3rrr"
    diagonal_inputs = True

    def __init__(self, params: Optional[RobotParams] = None):
        self._params = RobotParams() if params is None else params
        if not isinstance(self._params, RobotParams):
            from ...errors import MechanismError

            raise MechanismError(
                f"the 3-RRR takes rrr_pin.params.RobotParams, got {type(params).__name__}"
            )

    def __repr__(self) -> str:
        return "ThreeRRR(" + repr(self._params) + ")"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, ThreeRRR) and other._params == self._params

    def __hash__(self) -> int:
        return hash((self.kind, self._params))

    @property
    def params(self) -> RobotParams:
        return self._params

    @property
    def sizes(self) -> Sizes:
        return SIZES

    @property
    def stroke(self) -> float:
        return self._params.l2

    @property
    def task_names(self) -> Tuple[str, ...]:
        return ("x", "y", "phi")

    @property
    def angular_radius(self) -> float:
        """The platform radius [m]: |phidd| times it is the pivots' tangential
        acceleration."""
        return self._params.platform_radius

    def rows(
        self,
        times: np.ndarray,
        pose: np.ndarray,
        twist: np.ndarray,
        acc: np.ndarray,
        baseline: str = "none",
    ) -> GridRows:
        return platform_rows(self._params, baseline, times, pose, twist, acc)

    def state_rows(
        self,
        times: np.ndarray,
        pose: np.ndarray,
        twist: np.ndarray,
        acc: np.ndarray,
        baseline: str = "none",
    ) -> GridRows:
        return platform_rows(self._params, baseline, times, pose, twist, acc, check_crossing=False)

    def task_point_fault(
        self,
        pose: np.ndarray,
        times: Optional[np.ndarray] = None,
        crossing: bool = True,
    ) -> Optional[PointFault]:
        """One vectorised pass of the closed-form checks (:mod:`.reach`); a crossing's
        message is :data:`.reach.CROSSING`."""
        from .reach import point_fault

        return point_fault(self._params, pose, crossing)

    def singularity_measures(self, rows: MechanismRows) -> Tuple[SingularityMeasure, ...]:
        """``serial1..3``, ``|sin(beta_i - theta_i)|`` (limit
        :data:`~.kinematics.SERIAL_TOL`), and ``parallel``, ``1 / cond`` of the
        dimensionless platform Jacobian (limit ``1 / PARALLEL_COND_MAX``): the values the
        rows' checks compare (:func:`.batch.singularity_values`)."""
        from .batch import singularity_values
        from .kinematics import PARALLEL_COND_MAX, SERIAL_TOL

        serial, parallel = singularity_values(self._params, _grid(rows).kin)
        out = indexed_measures("serial", "serial", serial, SERIAL_TOL, "|sin(beta{i} - theta{i})|")
        out.append(
            SingularityMeasure(
                "parallel",
                "parallel",
                parallel,
                1.0 / PARALLEL_COND_MAX,
                "1 / cond(A), A the platform Jacobian with rows [u_i, (R(phi) a_i x u_i) / "
                "platform_radius], u_i = (cos(beta_i), sin(beta_i)) (dimensionless: its "
                "third column over the platform radius); cond in the 2-norm",
            )
        )
        return tuple(out)

    def row_affine(self, rows: MechanismRows, optimised: np.ndarray) -> AffineRows:
        return RowAffine(_grid(rows).poly, np.asarray(optimised))

    def efforts(
        self, rows: MechanismRows, s: np.ndarray, sd: np.ndarray, sdd: np.ndarray
    ) -> Tuple[np.ndarray, np.ndarray]:
        return _grid(rows).poly.efforts(s, sd, sdd)

    def full_model(self, given: Any = None) -> Any:
        """The closed-loop Pinocchio model (:class:`~.dynamics.RRRDynamics`): ``given``
        when it is one of this robot's, else a new one.

        Raises:
            ValueError: ``given`` is a model of another robot.
        """
        from .dynamics import RRRDynamics

        if given is None:
            return RRRDynamics(self._params)
        if not isinstance(given, RRRDynamics) or given.robot != self._params:
            raise ValueError("run(): the dynamics given are not of config.robot")
        return given

    def row_dynamics(self, rows: MechanismRows, model: Any = None) -> RowDynamics:
        """The per-call closed-loop model (:meth:`full_model`) at each row's platform
        motion and leg kinematics: ``(tau, f)`` of :meth:`RRRDynamics.inverse_dynamics
        <rrr_pin.robots.three_rrr.dynamics.RRRDynamics.inverse_dynamics>` per call."""
        dyn = self.full_model(model)
        grid = _grid(rows)
        pose, twist, acc = grid.pose, grid.twist, grid.acc

        def at(k: int, s: Sequence[float], sd: Sequence[float]) -> Callable[..., np.ndarray]:
            p, v, a, kin = pose[k], twist[k], acc[k], grid.leg_kinematics(k)
            s_arr, sd_arr = np.asarray(s, float), np.asarray(sd, float)

            def efforts(sdd: np.ndarray) -> np.ndarray:
                res = dyn.inverse_dynamics(p, v, a, s_arr, sd_arr, sdd, kin=kin)
                return np.concatenate((res.tau, res.f))

            return efforts

        return at

    def effort_polynomials(self, rows: MechanismRows) -> EffortPolynomials:
        return _grid(rows).poly

    def task_polynomials(
        self, pose: np.ndarray, twist: np.ndarray, acc: np.ndarray
    ) -> EffortPolynomials:
        from . import batch

        kin = batch.platform_rows(
            self._params,
            np.asarray(pose, float),
            np.asarray(twist, float),
            np.asarray(acc, float),
            check_crossing=False,
        )
        return batch.effort_polynomials(self._params, kin)

    def joint_column_names(self) -> Tuple[str, ...]:
        return _JOINT_COLUMNS

    def joint_columns(self, rows: MechanismRows, s: np.ndarray) -> Dict[str, np.ndarray]:
        kin = _grid(rows).kin
        out = {}
        for i in range(3):
            out[f"theta{i + 1}"] = kin.theta[:, i].copy()
            out[f"beta{i + 1}"] = kin.beta[:, i].copy()
        return out

    def recompute_columns(
        self,
        times: np.ndarray,
        pose: np.ndarray,
        twist: np.ndarray,
        acc: np.ndarray,
        s: np.ndarray,
        sd: np.ndarray,
        sdd: np.ndarray,
        baseline: str = "none",
    ) -> Tuple[np.ndarray, Optional[str]]:
        """Row by row on the per-call Pinocchio model
        (:func:`rrr_pin.robots.three_rrr.replay.recompute_columns`)."""
        from .replay import recompute_columns

        return recompute_columns(self._params, times, pose, twist, acc, s, sd, sdd, baseline)

    def summary_parameters(self) -> Dict[str, Any]:
        import dataclasses

        return {
            k: list(v) if isinstance(v, tuple) else v
            for k, v in dataclasses.asdict(self._params).items()
        }

    def urdf(self) -> str:
        from .model import urdf_string

        return urdf_string(self._params)

    def mjcf(self, timestep: float) -> str:
        from .mjcf import mjcf_text

        return mjcf_text(self._params, timestep)

    def mujoco_replay(
        self,
        mujoco: Any,
        tree: ReplayTree,
        q: np.ndarray,
        v: np.ndarray,
        timestep: float,
        solref: Optional[Tuple[float, float]] = None,
        solimp: Optional[Sequence[float]] = None,
    ) -> MujocoReplay:
        """The MJCF of :meth:`mjcf` at the asked softness, its closures' anchors fixed
        (:func:`rrr_pin.robots.three_rrr.mujoco.mujoco_replay`)."""
        from ..mjcf_common import DEFAULT_SOLIMP
        from .mujoco import mujoco_replay

        imp = DEFAULT_SOLIMP if solimp is None else solimp
        return mujoco_replay(mujoco, self._params, tree, q, v, timestep, solref, imp)

    def replay_tree(self) -> ReplayTree:
        """The URDF's tree with the platform's planar joint (:meth:`RRRDynamics.replay_tree
        <rrr_pin.robots.three_rrr.dynamics.RRRDynamics.replay_tree>`)."""
        from .dynamics import RRRDynamics

        return RRRDynamics(self._params).replay_tree()

    def baseline_replay_tree(self, kind: str) -> ReplayTree:
        """The baseline robot's tree: ``"none"`` the 3-RRR with ``ms = 0``, ``"locked"``
        its own (:func:`rrr_pin.robots.three_rrr.replay.baseline_replay_tree`)."""
        from .replay import baseline_replay_tree

        return baseline_replay_tree(self._params, kind)

    def tree_configurations(self, columns: Mapping[str, np.ndarray]) -> np.ndarray:
        """The tree's q per row, from the platform pose and the sliders (the inverse
        kinematics of :meth:`RRRDynamics.state`, which checks each row)."""
        from ...errors import KinematicsError
        from .dynamics import RRRDynamics

        dyn = RRRDynamics(self._params)
        pose, twist, acc = (_cols(columns, [c + d for c in ("x", "y", "phi")]) for d in _RATES)
        s, sd, sdd = (_cols(columns, [f"s{d}{i}" for i in (1, 2, 3)]) for d in _RATES)
        t = columns["t"]
        out = []
        for k in range(len(t)):
            try:
                st = dyn.state(pose[k], twist[k], acc[k], s[k], sd[k], sdd[k])
            except KinematicsError as e:
                raise e.at_time(float(t[k])) from None
            out.append(st.q)
        return np.array(out).reshape(len(t), dyn.model.nq)

    def base_points(self) -> np.ndarray:
        return np.array(self._params.base_points[:, :2])

    def workspace_points(self, columns: Mapping[str, np.ndarray]) -> np.ndarray:
        """G_i, the path, and B_i, A_i and the track ends at 50 instants of the rows."""
        from .kinematics import inverse_kinematics

        pose = _cols(columns, ["x", "y", "phi"])
        pts = [self.base_points(), pose[:, :2]]
        n = len(pose)
        for k in np.unique(np.linspace(0, n - 1, min(n, 50)).astype(int)):
            kin = inverse_kinematics(self._params, pose[k], check_singularity=False)
            pts += [kin.A, kin.B, 2.0 * kin.B - kin.A]  # track A'_i A_i is centred on B_i
        return np.vstack(pts)

    def visual_width(self) -> float:
        from .model import visual_width

        return visual_width(self._params)

    def torque_marker_radius(self) -> float:
        """0.3 l1 [m]."""
        return 0.3 * self._params.l1


def _cols(columns: Mapping[str, np.ndarray], names: Sequence[str]) -> np.ndarray:
    """(N, len(names)) float array of the named columns of a result table."""
    return np.column_stack([np.asarray(columns[k], dtype=float) for k in names])


def _grid(rows: MechanismRows) -> GridRows:
    if not isinstance(rows, GridRows):
        from ...errors import MechanismError

        raise MechanismError(f"the 3-RRR's rows are GridRows, got {type(rows).__name__}")
    return rows
