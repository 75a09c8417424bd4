"""The 3-RRR of the source paper as a :class:`~rrr_pin.mechanism.Mechanism`.

Three legs G_i B_i A_i on a base circle, each distal link a track of half-length l2 with
a sliding mass on it; the platform's pose (x, y, phi) is the task. Slider i's
acceleration acts on base torque i alone, ``B_ii = ms l1 sin(beta_i - theta_i)``, and on
its own force, ``C_ii = ms`` (:mod:`rrr_pin.batch`), so :attr:`diagonal_inputs` holds and
the per-step QP is exact per slider in closed form.
"""

from __future__ import annotations

from typing import Any, Dict, Optional, Tuple

import numpy as np

from ...mechanism import AffineRows, Mechanism, MechanismRows, Sizes
from ...params import RobotParams
from .rows import GridRows, RowAffine, platform_rows

__all__ = ["SIZES", "ThreeRRR"]

#: Three legs: three base actuators, three sliders, the platform's (x, y, phi).
SIZES = Sizes(actuated=3, internal=3, task=3)
#: The leg angles of each row [rad], the result table's columns after the platform's.
_JOINT_COLUMNS = tuple(f"{p}{i}" for p in ("theta", "beta") for i in (1, 2, 3))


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

    def row_affine(self, rows: MechanismRows, optimised: np.ndarray) -> AffineRows:
        return RowAffine(_grid(rows).poly, np.asarray(optimised))

    def efforts(
        self, rows: MechanismRows, s: np.ndarray, sd: np.ndarray, sdd: np.ndarray
    ) -> Tuple[np.ndarray, np.ndarray]:
        return _grid(rows).poly.efforts(s, sd, sdd)

    def joint_column_names(self) -> Tuple[str, ...]:
        return _JOINT_COLUMNS

    def joint_columns(self, rows: MechanismRows) -> Dict[str, np.ndarray]:
        kin = _grid(rows).kin
        out = {}
        for i in range(3):
            out[f"theta{i + 1}"] = kin.theta[:, i].copy()
            out[f"beta{i + 1}"] = kin.beta[:, i].copy()
        return out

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


def _grid(rows: MechanismRows) -> GridRows:
    if not isinstance(rows, GridRows):
        from ...errors import MechanismError

        raise MechanismError(f"the 3-RRR's rows are GridRows, got {type(rows).__name__}")
    return rows
