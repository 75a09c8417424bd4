"""The efforts as exact polynomials in the slider state, row by row, for any number of
sliders n (one per actuator, each acting on its own effort through its acceleration).

Along a fixed task motion, a mechanism whose slider i acts on effort i alone through its
acceleration (B diagonal) has, per row,

    tau_k = tau0_k + sum_j [Ts_kj s_j + Tsd_kj sd_j + Tss_kj s_j^2 + Tssd_kj s_j sd_j]
            + b_k sdd_k,
    f_j   = f0_j + fs_j s_j + fsdd_j sdd_j,

exactly (the 3-RRR, :mod:`rrr_pin.robots.three_rrr.batch`; the five-bar,
:mod:`rrr_pin.robots.five_bar.efforts`). :class:`EffortPolynomials` holds those
coefficients of N rows and evaluates them; the per-step planner's and the global
program's arithmetic is written on them.
"""

from __future__ import annotations

from typing import NamedTuple, Tuple

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["EffortPolynomials"]


class EffortPolynomials(NamedTuple):
    """Coefficients of the efforts' exact polynomial form on N rows (module docstring).

    Attributes:
        tau0: Torques with the masses at rest at s = 0 [N m], (N, n).
        Ts: d tau_k / d s_j at s = sd = 0 [N m / m], (N, n, n).
        Tsd: Coefficient of sd_j in tau_k [N m / (m/s)], (N, n, n) (diagonal).
        Tss: Coefficient of s_j^2 in tau_k [N m / m^2], (N, n, n).
        Tssd: Coefficient of s_j sd_j in tau_k [N m / (m^2/s)], (N, n, n).
        b: d tau_k / d sdd_k [N m / (m/s^2)], (N, n); d tau_k / d sdd_j = 0 for j != k.
        f0: Slider forces at s = 0, sdd = 0 [N], (N, n).
        fs: d f_j / d s_j [N / m], (N, n).
        fsdd: d f_j / d sdd_j [N / (m/s^2)], (N, n) (the sliding mass).
    """

    tau0: np.ndarray
    Ts: np.ndarray
    Tsd: np.ndarray
    Tss: np.ndarray
    Tssd: np.ndarray
    b: np.ndarray
    f0: np.ndarray
    fs: np.ndarray
    fsdd: np.ndarray

    def __len__(self) -> int:
        return int(self.tau0.shape[0])

    def affine(
        self, s: ArrayLike, sd: ArrayLike
    ) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Efforts affine in the accelerations at slider state (s, sd), each (N, n).

        Args:
            s: Slider positions [m], (N, n).
            sd: Slider velocities [m/s], (N, n).

        Returns:
            ``(tau_c, b, f_c, fsdd)`` with ``tau = tau_c + b * sdd`` [N m] and
            ``f = f_c + fsdd * sdd`` [N] (element-wise: both maps are diagonal).
        """
        s = np.asarray(s, float)
        sd = np.asarray(sd, float)
        tau_c = (
            self.tau0
            + _mv(self.Ts, s)
            + _mv(self.Tsd, sd)
            + _mv(self.Tss, s * s)
            + _mv(self.Tssd, s * sd)
        )
        return tau_c, self.b, self.f0 + self.fs * s, self.fsdd

    def efforts(self, s: ArrayLike, sd: ArrayLike, sdd: ArrayLike) -> Tuple[np.ndarray, np.ndarray]:
        """Base torques tau [N m] and slider forces f [N], each (N, n), at (s, sd, sdd)."""
        tau_c, b, f_c, fsdd = self.affine(s, sd)
        sdd = np.asarray(sdd, float)
        return tau_c + b * sdd, f_c + fsdd * sdd

    def efforts_before_rows(
        self, s: ArrayLike, sd: ArrayLike, sdd: ArrayLike
    ) -> Tuple[np.ndarray, np.ndarray]:
        """Efforts just before rows 1 .. N-1, each (N-1, n) [N m], [N].

        The slider acceleration of row k is held over [t_k, t_k+1], so just before
        t_k+1 the platform and the sliders are at row k+1's state while the acceleration
        is still row k's: ``tau(t_k+1^-) = tau_c,k+1(s_k+1, sd_k+1) + b_k+1 sdd_k``. With
        the rows' own efforts (right limits) these bound the effort jumps of the
        piecewise-constant law; a plan whose accelerations jump between rows has its
        largest efforts here, not at the rows.
        """
        s, sd, sdd = (np.asarray(x, float) for x in (s, sd, sdd))
        nxt = EffortPolynomials(*(a[1:] for a in self))
        return nxt.efforts(s[1:], sd[1:], sdd[:-1])

    def derivatives(self, s: ArrayLike, sd: ArrayLike) -> Tuple[np.ndarray, np.ndarray]:
        """``(d tau / d s, d tau / d sd)`` at (s, sd), each (N, n, n) with [n, k, j] =
        d tau_k / d s_j (the derivative in sdd is ``b``, diagonal)."""
        s = np.asarray(s, float)[:, None, :]
        sd = np.asarray(sd, float)[:, None, :]
        return (self.Ts + 2.0 * self.Tss * s + self.Tssd * sd, self.Tsd + self.Tssd * s)

    def row(self, k: int) -> EffortPolynomials:
        """The coefficients of row k as an N = 1 instance (views)."""
        return EffortPolynomials(*(a[k : k + 1] for a in self))


def _mv(M: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Batched matrix-vector product (N, n, n) x (N, n) -> (N, n)."""
    return np.einsum("nkj,nj->nk", M, x)
