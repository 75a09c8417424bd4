"""A URDF mechanism's rows along a task motion, and their affine form for the per-step
loop.

:class:`UrdfRows` is what :meth:`UrdfMechanism.rows
<rrr_pin.robots.urdf.UrdfMechanism.rows>` computes once per run (the tree's inverse
kinematics, the baseline efforts and the identified polynomials); :class:`UrdfRowAffine`
evaluates a row's affine form at a slider state in scalar arithmetic on plain float
lists (the per-step planner calls it once per optimised row).
"""

from __future__ import annotations

import operator
from typing import Any, List, NamedTuple, Optional, Sequence, Tuple

import numpy as np

from ...mechanism import Affine
from .efforts import UrdfPolynomials, monomial_pairs
from .kinematics import UrdfKinematics

__all__ = ["UrdfRowAffine", "UrdfRows"]


class UrdfRows(NamedTuple):
    """N rows: the tree's motion, the baseline efforts and the efforts' polynomials.

    Attributes:
        kin: The tree's inverse kinematics.
        taubar: (N, actuated) baseline efforts [N m].
        poly: The efforts' polynomials.
    """

    kin: UrdfKinematics
    taubar: np.ndarray
    poly: UrdfPolynomials

    @property
    def pose(self) -> np.ndarray:
        """(N, task) task coordinates [m, rad]."""
        return self.kin.pose

    @property
    def twist(self) -> np.ndarray:
        """(N, task) their rates [m/s, rad/s]."""
        return self.kin.twist

    @property
    def acc(self) -> np.ndarray:
        """(N, task) their accelerations [m/s^2, rad/s^2]."""
        return self.kin.acc

    def take(self, index: Any) -> UrdfRows:
        """The rows ``index`` (a slice or an integer array: rows may repeat)."""
        return UrdfRows(
            UrdfKinematics(*(a[index] for a in self.kin)),
            self.taubar[index],
            self.poly.take(index),
        )

    def concat(self, other: Any) -> UrdfRows:
        """These rows followed by ``other``'s."""
        return UrdfRows(
            UrdfKinematics(
                *(np.concatenate([a, b]) for a, b in zip(self.kin, other.kin, strict=True))
            ),
            np.concatenate([self.taubar, other.taubar]),
            self.poly.concat(other.poly),
        )


class UrdfRowAffine:
    """Row k's affine form at a slider state, in scalar arithmetic.

    Args:
        poly: The rows' polynomials.
        rows: Indices of the rows that will be asked for.
        diagonal: Hand out B and C as their diagonals (the mechanism's
            ``diagonal_inputs``), else as full matrices (lists of rows).
    """

    def __init__(self, poly: UrdfPolynomials, rows: np.ndarray, diagonal: bool):
        rows = np.asarray(rows, dtype=int)
        self.n_act, self.m = poly.n_act, poly.n_int
        self.pairs = monomial_pairs(self.m)
        self.diagonal = diagonal
        self.packed: List[Optional[Tuple[Any, Any, Any]]] = [None] * len(poly)
        for k in rows.tolist():
            c = poly.c[k].T.tolist()  # per effort: its coefficients of the monomials
            B1 = poly.B1[k]
            # B1 is structurally zero on the planar sliders seen so far: skip it then
            b1 = B1.reshape(B1.shape[0], -1).tolist() if np.any(B1) else None
            self.packed[k] = (c, poly.B0[k].tolist(), b1)

    def __call__(self, k: int, s: Sequence[float], sd: Sequence[float]) -> Affine:
        """Row k's :class:`~rrr_pin.mechanism.Affine` form at (s, sd) [m, m/s]."""
        packed = self.packed[k]
        if packed is None:
            raise ValueError(f"UrdfRowAffine: row {k} is not one of the optimised rows")
        c, B, b1 = packed
        w = list(s) + list(sd)
        mono = [1.0] + w + [w[i] * w[j] for i, j in self.pairs[1 + len(w) :]]
        mul = operator.mul
        u = [sum(map(mul, ce, mono)) for ce in c]
        m, n = self.m, self.n_act
        if b1 is not None:
            ss = list(s)
            B = [
                [B[e][j] + sum(map(mul, b1[e][j * m : (j + 1) * m], ss)) for j in range(m)]
                for e in range(len(B))
            ]
        if self.diagonal:
            return Affine(
                u[:n], [B[i][i] for i in range(m)], u[n:], [B[n + i][i] for i in range(m)]
            )
        return Affine(u[:n], B[:n], u[n:], B[n:])
