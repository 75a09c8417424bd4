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

from typing import Any, Dict, Optional, Tuple

import numpy as np

from ...errors import MechanismError
from ...mechanism import AffineRows, Mechanism, MechanismRows, Sizes
from .params import FiveBarParams
from .rows import FiveBarRowAffine, FiveBarRows, five_bar_rows

__all__ = ["FiveBar", "SIZES"]

#: Two base actuators, two sliders, the end point's (x, y).
SIZES = Sizes(actuated=2, internal=2, task=2)


#: The leg angles of each row [rad], the result table's columns after the end point's.
_JOINT_COLUMNS = ("theta1", "theta2", "beta1", "beta2")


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

    def row_affine(self, rows: MechanismRows, optimised: np.ndarray) -> AffineRows:
        return FiveBarRowAffine(_rows(rows).poly, np.asarray(optimised))

    def efforts(
        self, rows: MechanismRows, s: np.ndarray, sd: np.ndarray, sdd: np.ndarray
    ) -> Tuple[np.ndarray, np.ndarray]:
        return _rows(rows).poly.efforts(s, sd, sdd)

    def joint_column_names(self) -> Tuple[str, ...]:
        return _JOINT_COLUMNS

    def joint_columns(self, rows: MechanismRows) -> Dict[str, np.ndarray]:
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


def _rows(rows: MechanismRows) -> FiveBarRows:
    if not isinstance(rows, FiveBarRows):
        raise MechanismError(f"the five-bar's rows are FiveBarRows, got {type(rows).__name__}")
    return rows
