"""The 3-RRR's rows along a platform motion, and their affine form for the per-step loop.

:class:`GridRows` is what :meth:`ThreeRRR.rows <rrr_pin.robots.three_rrr.ThreeRRR.rows>`
computes once per run (vectorised inverse kinematics, baseline torques and the efforts'
exact polynomial coefficients, :mod:`rrr_pin.batch`); :class:`RowAffine` evaluates a
row's affine form at a slider state in scalar arithmetic (no small numpy arrays: the
per-step planner calls it once per optimised row).
"""

from __future__ import annotations

from typing import Any, List, NamedTuple, Optional, Sequence

import numpy as np

from . import batch
from .kinematics import LegKinematics

__all__ = ["GridRows", "RowAffine", "concat_rows", "platform_rows"]


class GridRows(NamedTuple):
    """The run's rows: platform motion and leg kinematics, baseline torques and effort
    coefficients of N rows.

    Attributes:
        kin: Vectorised inverse kinematics (:class:`rrr_pin.batch.PlatformRows`).
        taubar: (N, 3) baseline torques [N m].
        poly: The efforts' exact polynomial coefficients per row
            (:class:`rrr_pin.batch.EffortPolynomials`).
    """

    kin: batch.PlatformRows
    taubar: np.ndarray
    poly: batch.EffortPolynomials

    @property
    def pose(self) -> np.ndarray:
        return self.kin.pose

    @property
    def twist(self) -> np.ndarray:
        return self.kin.twist

    @property
    def acc(self) -> np.ndarray:
        return self.kin.acc

    def leg_kinematics(self, k: int) -> LegKinematics:
        """Row k as the per-call :class:`~rrr_pin.kinematics.LegKinematics`."""
        r = self.kin
        return LegKinematics(
            r.theta[k],
            r.beta[k],
            r.thetad[k],
            r.betad[k],
            r.thetadd[k],
            r.betadd[k],
            r.A[k],
            r.B[k],
        )

    def concat(self, other: Any) -> GridRows:
        """These rows followed by ``other``'s (:func:`concat_rows`)."""
        return concat_rows(self, other)

    def take(self, sl: Any) -> GridRows:
        """The rows ``sl`` (a slice or an integer array)."""
        return GridRows(
            batch.PlatformRows(*(a[sl] for a in self.kin)),
            self.taubar[sl],
            batch.EffortPolynomials(*(a[sl] for a in self.poly)),
        )


def platform_rows(
    robot, baseline: str, times, pose, twist, acc, check_crossing: bool = True
) -> GridRows:
    """Inverse kinematics, baseline torques and effort coefficients of every row, with the
    singularity checks (a pose that is unreachable or singular, a parallel singularity
    crossed between two rows unless not ``check_crossing``: independent states): raises
    the :class:`KinematicsError` with its time."""
    kin = batch.platform_rows(robot, pose, twist, acc, times=times, check_crossing=check_crossing)
    return GridRows(
        kin, batch.baseline_torques(robot, kin, baseline), batch.effort_polynomials(robot, kin)
    )


def concat_rows(a: GridRows, b: GridRows) -> GridRows:
    return GridRows(
        batch.PlatformRows(*(np.concatenate([x, y]) for x, y in zip(a.kin, b.kin, strict=True))),
        np.concatenate([a.taubar, b.taubar]),
        batch.EffortPolynomials(
            *(np.concatenate([x, y]) for x, y in zip(a.poly, b.poly, strict=True))
        ),
    )


class RowAffine:
    """The affine form of one row at a slider state in scalar arithmetic (the per-step
    hot loop: no small-array numpy calls), from the row's polynomial coefficients, packed
    into one list per optimised row."""

    def __init__(self, poly: batch.EffortPolynomials, rows: np.ndarray):
        n = rows.shape[0]
        packed = np.concatenate(
            [
                poly.tau0[rows],
                poly.Ts[rows].reshape(n, 9),
                poly.Tss[rows].reshape(n, 9),
                poly.Tssd[rows].reshape(n, 9),
                np.diagonal(poly.Tsd[rows], axis1=1, axis2=2),
                poly.b[rows],
                poly.f0[rows],
                poly.fs[rows],
                poly.fsdd[rows],
            ],
            axis=1,
        ).tolist()
        self.packed: List[Optional[List[float]]] = [None] * poly.tau0.shape[0]
        for i, k in enumerate(rows.tolist()):
            self.packed[k] = packed[i]

    def __call__(self, k: int, s: Sequence[float], sd: Sequence[float]):
        """(tau_c, b, f_c, fsdd) of row k at (s, sd): ``tau = tau_c + b * sdd``."""
        c = self.packed[k]
        if c is None:
            raise ValueError(f"RowAffine: row {k} is not one of the optimised rows")
        s0, s1, s2 = s
        q0, q1, q2 = s0 * s0, s1 * s1, s2 * s2
        p0, p1, p2 = s0 * sd[0], s1 * sd[1], s2 * sd[2]
        tau = [
            c[i]
            + c[3 + 3 * i] * s0
            + c[4 + 3 * i] * s1
            + c[5 + 3 * i] * s2
            + c[12 + 3 * i] * q0
            + c[13 + 3 * i] * q1
            + c[14 + 3 * i] * q2
            + c[21 + 3 * i] * p0
            + c[22 + 3 * i] * p1
            + c[23 + 3 * i] * p2
            + c[30 + i] * sd[i]
            for i in range(3)
        ]
        return (
            tau,
            c[33:36],
            [c[36] + c[39] * s0, c[37] + c[40] * s1, c[38] + c[41] * s2],
            c[42:45],
        )
