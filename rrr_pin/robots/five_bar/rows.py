"""The five-bar's rows along an end-point motion, and their affine form for the per-step
loop.

:class:`FiveBarRows` is what :meth:`FiveBar.rows <rrr_pin.robots.five_bar.FiveBar.rows>`
computes once per run (vectorised inverse kinematics, baseline torques and the efforts'
polynomial coefficients); :class:`FiveBarRowAffine` evaluates a row's affine form at a
slider state in scalar arithmetic on plain float lists (the per-step planner calls it
once per optimised row).
"""

from __future__ import annotations

from typing import Any, List, NamedTuple, Optional, Sequence

import numpy as np

from ...mechanism import Affine
from .efforts import EffortPolynomials, baseline_efforts, effort_polynomials
from .kinematics import FiveBarKinematics, inverse_kinematics
from .params import FiveBarParams

__all__ = ["FiveBarRowAffine", "FiveBarRows", "five_bar_rows"]


class FiveBarRows(NamedTuple):
    """N rows: the inverse kinematics, the baseline torques and the effort coefficients.

    Attributes:
        kin: The rows' inverse kinematics.
        taubar: (N, 2) baseline torques [N m].
        poly: The efforts' polynomial coefficients.
    """

    kin: FiveBarKinematics
    taubar: np.ndarray
    poly: EffortPolynomials

    @property
    def pose(self) -> np.ndarray:
        """(N, 2) end point C [m]."""
        return self.kin.pose

    @property
    def twist(self) -> np.ndarray:
        """(N, 2) its velocity [m/s]."""
        return self.kin.twist

    @property
    def acc(self) -> np.ndarray:
        """(N, 2) its acceleration [m/s^2]."""
        return self.kin.acc

    def take(self, index: Any) -> FiveBarRows:
        """The rows ``index`` (a slice or an integer array: rows may repeat)."""
        return FiveBarRows(
            FiveBarKinematics(*(a[index] for a in self.kin)),
            self.taubar[index],
            EffortPolynomials(*(a[index] for a in self.poly)),
        )

    def concat(self, other: Any) -> FiveBarRows:
        """These rows followed by ``other``'s."""
        return FiveBarRows(
            FiveBarKinematics(
                *(np.concatenate([a, b]) for a, b in zip(self.kin, other.kin, strict=True))
            ),
            np.concatenate([self.taubar, other.taubar]),
            EffortPolynomials(
                *(np.concatenate([a, b]) for a, b in zip(self.poly, other.poly, strict=True))
            ),
        )


def five_bar_rows(
    params: FiveBarParams,
    times,
    pose,
    twist,
    acc,
    baseline: str = "none",
    check_crossing: bool = True,
) -> FiveBarRows:
    """Inverse kinematics (with every check, and the crossing of a parallel singularity
    between rows), baseline torques and effort coefficients of every row.

    Args:
        params: The five-bar's parameters.
        times: (N,) row times [s], named in errors.
        pose: (N, 2) end points [m].
        twist: (N, 2) their velocities [m/s].
        acc: (N, 2) their accelerations [m/s^2].
        baseline: ``"none"`` (masses removed) or ``"locked"`` (held at s = 0).
        check_crossing: Refuse a parallel singularity crossed between two rows (False:
            the rows are independent states).

    Raises:
        KinematicsError: The first row unreachable or singular, with its time.
    """
    kin = inverse_kinematics(
        params,
        pose,
        twist,
        acc,
        times=np.asarray(times, dtype=float),
        check_crossing=check_crossing,
    )
    return FiveBarRows(
        kin, baseline_efforts(params, kin, baseline), effort_polynomials(params, kin)
    )


class FiveBarRowAffine:
    """Row k's affine form at a slider state, in scalar arithmetic: the coefficients of
    the optimised rows packed into one float list per row.

    Args:
        poly: The rows' polynomial coefficients.
        rows: Indices of the rows that will be asked for.
    """

    def __init__(self, poly: EffortPolynomials, rows: np.ndarray):
        rows = np.asarray(rows, dtype=int)
        n = rows.shape[0]
        # per row: tau0 (0:2), Ts (2:6), Tss (6:10), Tssd (10:14) row-major [k, j],
        # Tsd (14:16), b (16:18), f0 (18:20), fs (20:22), fsdd (22:24)
        packed = np.concatenate(
            [
                poly.tau0[rows],
                poly.Ts[rows].reshape(n, 4),
                poly.Tss[rows].reshape(n, 4),
                poly.Tssd[rows].reshape(n, 4),
                np.diagonal(poly.Tsd[rows], axis1=1, axis2=2),
                poly.b[rows],
                poly.f0[rows],
                poly.fs[rows],
                poly.fsdd[rows],
            ],
            axis=1,
        ).tolist()
        self.packed: List[Optional[List[float]]] = [None] * len(poly)
        for i, k in enumerate(rows.tolist()):
            self.packed[k] = packed[i]

    def __call__(self, k: int, s: Sequence[float], sd: Sequence[float]) -> Affine:
        """Row k's :class:`~rrr_pin.mechanism.Affine` form at (s, sd) [m, m/s]: B and C
        as diagonals."""
        c = self.packed[k]
        if c is None:
            raise ValueError(f"FiveBarRowAffine: row {k} is not one of the optimised rows")
        s0, s1 = s
        d0, d1 = sd
        q0, q1 = s0 * s0, s1 * s1
        p0, p1 = s0 * d0, s1 * d1
        tau = [
            c[0] + c[2] * s0 + c[3] * s1 + c[6] * q0 + c[7] * q1 + c[10] * p0 + c[11] * p1
            + c[14] * d0,
            c[1] + c[4] * s0 + c[5] * s1 + c[8] * q0 + c[9] * q1 + c[12] * p0 + c[13] * p1
            + c[15] * d1,
        ]  # fmt: skip
        return Affine(tau, c[16:18], [c[18] + c[20] * s0, c[19] + c[21] * s1], c[22:24])
