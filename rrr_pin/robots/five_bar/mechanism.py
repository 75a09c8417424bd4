"""The five-bar (2-RRR) with a sliding mass on each distal link, as a
:class:`~rrr_pin.mechanism.Mechanism`.

Two legs G_i B_i C from the base joints G1 = (0, 0), G2 = (base_distance, 0) meet at the
end point C, whose (x, y) is the task; each distal link is a track of half-length l2
centred on its elbow with a sliding mass on it. Slider i's acceleration acts on base
torque i alone, ``B_ii = ms l1 sin(beta_i - theta_i)``, and on its own force,
``C_ii = ms`` (:mod:`~rrr_pin.robots.five_bar.efforts`), so :attr:`diagonal_inputs`
holds and the per-step QP is exact per slider in closed form.
"""

from __future__ import annotations

from typing import Any, Dict, Mapping, Optional, Sequence, Tuple

import numpy as np

from ...errors import MechanismError
from ...mechanism import (
    AffineRows,
    Mechanism,
    MechanismRows,
    PointFault,
    ReplayTree,
    SingularityMeasure,
    Sizes,
    indexed_measures,
)
from ..polynomials import EffortPolynomials
from .params import FiveBarParams
from .rows import FiveBarRowAffine, FiveBarRows, five_bar_rows

__all__ = ["FiveBar", "SIZES"]

#: Two base actuators, two sliders, the end point's (x, y).
SIZES = Sizes(actuated=2, internal=2, task=2)


#: The leg angles of each row [rad], the result table's columns after the end point's.
_JOINT_COLUMNS = ("theta1", "theta2", "beta1", "beta2")
#: A leg's columns that place it: absolute angles [rad] and slider position [m].
_LEG_COLUMNS = ("theta", "beta", "s")


class FiveBar(Mechanism):
    """The five-bar with a sliding mass on each distal link (``kind = "five_bar"``).

    Args:
        params: Geometry and inertia (default: :class:`FiveBarParams`'s defaults).

    Raises:
        MechanismError: ``params`` is not a :class:`FiveBarParams`.
    """

    kind = "five_bar"
    diagonal_inputs = True

    def __init__(self, params: Optional[FiveBarParams] = None):
        self._params = FiveBarParams() if params is None else params
        if not isinstance(self._params, FiveBarParams):
            raise MechanismError(
                "the five-bar takes rrr_pin.robots.five_bar.FiveBarParams, "
                f"got {type(params).__name__}"
            )

    def __repr__(self) -> str:
        return "FiveBar(" + repr(self._params) + ")"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, FiveBar) and other._params == self._params

    def __hash__(self) -> int:
        return hash((self.kind, self._params))

    @property
    def params(self) -> FiveBarParams:
        return self._params

    @property
    def sizes(self) -> Sizes:
        return SIZES

    @property
    def stroke(self) -> float:
        return self._params.l2

    @property
    def task_names(self) -> Tuple[str, ...]:
        return ("x", "y")

    def rows(
        self,
        times: np.ndarray,
        pose: np.ndarray,
        twist: np.ndarray,
        acc: np.ndarray,
        baseline: str = "none",
    ) -> FiveBarRows:
        return five_bar_rows(self._params, times, pose, twist, acc, baseline)

    def state_rows(
        self,
        times: np.ndarray,
        pose: np.ndarray,
        twist: np.ndarray,
        acc: np.ndarray,
        baseline: str = "none",
    ) -> FiveBarRows:
        return five_bar_rows(self._params, times, pose, twist, acc, baseline, check_crossing=False)

    def task_point_fault(
        self,
        pose: np.ndarray,
        times: Optional[np.ndarray] = None,
        crossing: bool = True,
    ) -> Optional[PointFault]:
        """The closed-form inverse kinematics of all the points at once (no effort), then
        the sign of det A between consecutive points; a crossing's message is
        :data:`.kinematics.CROSSING`."""
        from .kinematics import point_fault

        return point_fault(self._params, pose, crossing)

    def singularity_measures(self, rows: MechanismRows) -> Tuple[SingularityMeasure, ...]:
        """``serial1``, ``serial2``, ``|sin(beta_i - theta_i)|`` (limit
        :data:`~.kinematics.SERIAL_TOL`), and ``parallel``, ``|det A| =
        |sin(beta2 - beta1)|`` (limit :data:`~.kinematics.PARALLEL_TOL`): the values the
        rows' checks compare (:func:`~.kinematics.inverse_kinematics`)."""
        from .kinematics import PARALLEL_TOL, SERIAL_TOL

        kin = _rows(rows).kin
        serial = np.abs(np.sin(kin.beta - kin.theta))
        out = indexed_measures("serial", "serial", serial, SERIAL_TOL, "|sin(beta{i} - theta{i})|")
        out.append(
            SingularityMeasure(
                "parallel",
                "parallel",
                np.abs(kin.det),
                PARALLEL_TOL,
                "|det A| = |sin(beta2 - beta1)|, A the parallel Jacobian with rows "
                "(cos(beta_i), sin(beta_i)) (unit rows: dimensionless already)",
            )
        )
        return tuple(out)

    def row_affine(self, rows: MechanismRows, optimised: np.ndarray) -> AffineRows:
        return FiveBarRowAffine(_rows(rows).poly, np.asarray(optimised))

    def efforts(
        self, rows: MechanismRows, s: np.ndarray, sd: np.ndarray, sdd: np.ndarray
    ) -> Tuple[np.ndarray, np.ndarray]:
        return _rows(rows).poly.efforts(s, sd, sdd)

    def effort_polynomials(self, rows: MechanismRows) -> EffortPolynomials:
        return _rows(rows).poly

    def task_polynomials(
        self, pose: np.ndarray, twist: np.ndarray, acc: np.ndarray
    ) -> EffortPolynomials:
        from .efforts import effort_polynomials
        from .kinematics import inverse_kinematics

        kin = inverse_kinematics(self._params, pose, twist, acc, check_crossing=False)
        return effort_polynomials(self._params, kin)

    def joint_column_names(self) -> Tuple[str, ...]:
        return _JOINT_COLUMNS

    def joint_columns(self, rows: MechanismRows, s: np.ndarray) -> Dict[str, np.ndarray]:
        kin = _rows(rows).kin
        out = {}
        for i in range(2):
            out[f"theta{i + 1}"] = kin.theta[:, i].copy()
            out[f"beta{i + 1}"] = kin.beta[:, i].copy()
        return out

    def summary_parameters(self) -> Dict[str, Any]:
        p = self._params
        out: Dict[str, Any] = {"kind": self.kind}
        for key in ("base_distance", "l1", "l2", "m1", "m2", "ms", "me", "I1", "I2"):
            out[key] = getattr(p, key)
        out["working_mode"] = list(p.working_mode)
        return out

    def urdf(self) -> str:
        from .model import urdf_string

        return urdf_string(self._params)

    def mjcf(self, timestep: float) -> str:
        """The MJCF of MuJoCo's replay (:func:`~rrr_pin.robots.five_bar.mjcf.mjcf_text`)."""
        from .mjcf import mjcf_text

        return mjcf_text(self._params, timestep)

    def replay_tree(self) -> ReplayTree:
        """The URDF's tree, all joints of one coordinate
        (:func:`~rrr_pin.robots.five_bar.model.replay_tree`)."""
        from .model import replay_tree

        return replay_tree(self._params)

    def baseline_replay_tree(self, kind: str) -> ReplayTree:
        """``"locked"``: :meth:`replay_tree`; ``"none"``: the tree of the same five-bar
        with ``ms = 0`` (the bare five-bar: its sliders carry no mass)."""
        import dataclasses

        from .model import replay_tree

        if kind == "none":
            return replay_tree(dataclasses.replace(self._params, ms=0.0))
        return super().baseline_replay_tree(kind)

    def tree_configurations(self, columns: Mapping[str, np.ndarray]) -> np.ndarray:
        """The tree's q per row, from the table's leg angles ``theta``, ``beta`` and
        sliders ``s`` (:func:`~rrr_pin.robots.five_bar.model.tree_motion`'s layout)."""
        from .model import closed_loop_dynamics, tree_configurations

        theta, beta, s = (_cols(columns, [f"{c}{i}" for i in (1, 2)]) for c in _LEG_COLUMNS)
        return tree_configurations(closed_loop_dynamics(self._params), theta, beta, s)

    def base_points(self) -> np.ndarray:
        return np.array([[0.0, 0.0], [self._params.base_distance, 0.0]])

    def workspace_points(self, columns: Mapping[str, np.ndarray]) -> np.ndarray:
        """G_i, the path, and B_i and both track ends (C among them) at 50 instants of
        the rows."""
        p = self._params
        theta, beta = (_cols(columns, [f"{c}{i}" for i in (1, 2)]) for c in _LEG_COLUMNS[:2])
        n = len(theta)
        k = np.unique(np.linspace(0, n - 1, min(n, 50)).astype(int))
        G = self.base_points()
        B = G + p.l1 * np.stack([np.cos(theta[k]), np.sin(theta[k])], axis=-1)  # (K, 2, 2)
        e = np.stack([np.cos(beta[k]), np.sin(beta[k])], axis=-1)
        ends = [B.reshape(-1, 2), (B + p.l2 * e).reshape(-1, 2), (B - p.l2 * e).reshape(-1, 2)]
        return np.vstack([G, _cols(columns, ["x", "y"]), *ends])

    def visual_width(self) -> float:
        from .model import visual_width

        return visual_width(self._params)

    def torque_marker_radius(self) -> float:
        """min(0.3 l1, 0.45 base_distance) [m]: the two discs never overlap."""
        return min(0.3 * self._params.l1, 0.45 * self._params.base_distance)


def _cols(columns: Mapping[str, np.ndarray], names: Sequence[str]) -> np.ndarray:
    """(N, len(names)) float array of the named columns of a result table."""
    return np.column_stack([np.asarray(columns[k], dtype=float) for k in names])


def _rows(rows: MechanismRows) -> FiveBarRows:
    if not isinstance(rows, FiveBarRows):
        raise MechanismError(f"the five-bar's rows are FiveBarRows, got {type(rows).__name__}")
    return rows
