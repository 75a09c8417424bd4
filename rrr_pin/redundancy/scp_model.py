"""Exact effort polynomials of a platform path, and the SCP's vectorised models of them.

With the platform motion fixed, every row's efforts are polynomials in that row's slider
state (derived from the slider's inertial forces):

    tau_k = tau0_k + sum_j [Ts_kj s_j + Tsd_kj sd_j + Tss_kj s_j^2 + Tssd_kj s_j sd_j] + b_k sdd_k,
    f_j   = f0_j + fs_j s_j + fsdd_j sdd_j,

with coefficients that depend on the row's platform state only. So the whole path's
efforts, their first derivatives and their (constant) second derivatives follow from a few
arrays, evaluated for all rows at once: no per-row model call inside the SCP loop.

The coefficients are the mechanism's (:meth:`Mechanism.task_polynomials
<rrr_pin.mechanism.Mechanism.task_polynomials>`; :class:`PathPolynomials` adds the SCP's
derivatives and curvature to :class:`rrr_pin.robots.polynomials.EffortPolynomials`);
tests/test_scp.py checks them against the full inverse dynamics.
"""

from __future__ import annotations

from typing import NamedTuple, Optional, Sequence, Tuple

import numpy as np

from ..robots.polynomials import EffortPolynomials


class PathPolynomials(EffortPolynomials):
    """Per-row coefficients of the efforts (module docstring); N rows, ns sliders (one
    per effort).

    Attributes:
        tau0: (N, ns) torques with the masses at rest at s = 0 [N m].
        Ts, Tsd, Tss, Tssd: (N, ns, ns) ``[k, j]``: coefficient of s_j, sd_j, s_j^2,
            s_j sd_j in tau_k [N m/m, N m/(m/s), N m/m^2, N m/(m m/s)].
        b: (N, ns) d tau_k / d sdd_k [N m/(m/s^2)] (d tau / d sdd is diagonal).
        f0: (N, ns) slider forces at rest at s = 0 [N].
        fs: (N, ns) d f_j / d s_j [N/m].
        fsdd: (N, ns) d f_j / d sdd_j [N/(m/s^2)].
    """

    __slots__ = ()

    @property
    def n(self) -> int:
        """Number of rows."""
        return self.tau0.shape[0]

    @property
    def sliders(self) -> int:
        """Number of sliders ns (= of efforts)."""
        return int(self.tau0.shape[1])

    def jacobians(self, s: np.ndarray, sd: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """d tau / d(s, sd, sdd) and d f / d(s, sd, sdd), each (N, ns, 3 ns), at (s, sd)."""
        n, ns = self.n, self.sliders
        dtau = np.zeros((n, ns, 3 * ns))
        dtau[:, :, 0:ns], dtau[:, :, ns : 2 * ns] = self.derivatives(s, sd)
        i = np.arange(ns)
        dtau[:, i, 2 * ns + i] = self.b
        df = np.zeros((n, ns, 3 * ns))
        df[:, i, i] = self.fs
        df[:, i, 2 * ns + i] = self.fsdd
        return dtau, df

    def curvature(self, weights: np.ndarray) -> np.ndarray:
        """Second derivatives of ``sum_k weights_k . tau_k`` per row and slider.

        The torques are quadratic in (s_j, sd_j) slider by slider (no cross terms between
        sliders, none with sdd), so this Hessian is block diagonal with one constant 2x2
        block per row and slider.

        Args:
            weights: (N, ns) weight of each torque.

        Returns:
            (N, ns, 2, 2) blocks in (s_j, sd_j).
        """
        w = np.asarray(weights, float)
        hss = 2.0 * np.einsum("ka,kaj->kj", w, self.Tss)
        hsd = np.einsum("ka,kaj->kj", w, self.Tssd)
        out = np.zeros(hss.shape + (2, 2))
        out[..., 0, 0] = hss
        out[..., 0, 1] = out[..., 1, 0] = hsd
        return out


def positive_part(blocks: np.ndarray) -> np.ndarray:
    """The positive semidefinite part of symmetric blocks (..., k, k) (negative
    eigenvalues set to zero), for all blocks at once. 3x3 blocks (the SCP's curvature)
    go to a compiled kernel, in closed form where that is exact to round-off and by
    Jacobi rotations for the ~2 % of blocks where it is not (measured on the paper run's
    2,037 blocks: 0.41-0.49 ms, against 0.93 ms by Jacobi rotations alone and ~4.4 ms by
    batched ``eigh`` and its reconstruction; all agree to round-off, tested), other
    sizes to ``eigh``."""
    blocks = np.asarray(blocks, float)
    if blocks.shape[-2:] == (3, 3) and blocks.size:
        from ..signals import interrupts_deferred
        from ._compiled import psd_part_3x3

        flat = np.ascontiguousarray(blocks.reshape(-1, 3, 3))
        out = np.empty_like(flat)
        with interrupts_deferred():  # (see rrr_pin.signals)
            psd_part_3x3(flat, out)
        return out.reshape(blocks.shape)
    w, V = np.linalg.eigh(blocks)
    return np.einsum("...ij,...j,...kj->...ik", V, np.maximum(w, 0.0), V)


def quadratic_form(blocks: np.ndarray, *steps: np.ndarray) -> float:
    """``sum d^T H d`` over rows and sliders for blocks ``H`` (N, ns, k, k) and the k steps
    ``d = steps`` (each (N, ns): e.g. ds, dsd, dsdd). 3x3 blocks go to a compiled kernel
    (0.03 against 0.3 ms for the einsum on the paper run), other sizes to ``einsum``."""
    blocks = np.asarray(blocks, float)
    if blocks.shape[-2:] == (3, 3) and len(steps) == 3 and blocks.ndim == 4:
        from ..signals import interrupts_deferred
        from ._compiled import block_quadratic

        with interrupts_deferred():  # (see rrr_pin.signals)
            return float(
                block_quadratic(
                    np.ascontiguousarray(blocks),
                    *(np.ascontiguousarray(d, dtype=float) for d in steps),
                )
            )
    d = np.stack(steps, axis=-1)  # (N, ns, k)
    return float(np.einsum("nji,njil,njl->", d, blocks, d))


class _Motion(NamedTuple):
    pose: np.ndarray
    twist: np.ndarray
    acc: np.ndarray


def path_polynomials(
    dynamics, pose: np.ndarray, twist: np.ndarray, acc: np.ndarray, kin: Optional[Sequence] = None
) -> PathPolynomials:
    """The effort coefficients of a task path.

    Args:
        dynamics: The robot: a :class:`~rrr_pin.mechanism.Mechanism` that gives its
            polynomials (:meth:`~rrr_pin.mechanism.Mechanism.task_polynomials`), or a
            model of a configuration's robot whose ``robot`` are its parameters (the
            3-RRR's :class:`~rrr_pin.dynamics.RRRDynamics`): that robot's mechanism.
        pose, twist, acc: (N, task) task motion.
        kin: Unused (kept for the callers' signature; the rows' kinematics are
            recomputed vectorised).

    Raises:
        MechanismError: A mechanism that gives no polynomials.
    """
    from ..mechanism import Mechanism, task_motion

    if not isinstance(dynamics, Mechanism):
        # a model of a configuration's robot (its parameters ``robot``): that robot
        from ..params import Config

        dynamics = Config(robot=dynamics.robot).mechanism
    # a trajectory's (x, y, phi) samples in the robot's task coordinates (the caller has
    # checked the path's kinematics row by row, with times in the errors)
    motion = task_motion(dynamics, _Motion(np.asarray(pose), np.asarray(twist), np.asarray(acc)))
    return PathPolynomials(*dynamics.task_polynomials(*motion))


__all__ = [
    "PathPolynomials",
    "path_polynomials",
    "positive_part",
    "quadratic_form",
]
