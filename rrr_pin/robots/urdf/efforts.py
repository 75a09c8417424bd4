"""A URDF mechanism's efforts per row, identified exactly as polynomials in the sliders'
state, from Pinocchio's closed-loop inverse dynamics.

Along a fixed task motion, the efforts of a planar tree whose internal joints are
prismatic and move only masses are, per row,

    u(s, sd, sdd) = c(s, sd) + B(s) sdd,

u = (tau1..N, f1..M), with c a polynomial of total degree <= 2 in (s, sd) and B affine
in s. The reason: the inverse dynamics is linear in the joint accelerations; the
kinetic energy is quadratic in the velocities with coefficients of degree <= 2 in the
prismatic coordinates (a body's position is affine in each), so M(q) a and the
Coriolis terms are of degree <= 2 in (s, sd) together, and d tau / d sdd = P M(q)[:, s]
is affine in s; gravity (Pinocchio's, along -z, normal to the plane) does no work in
the plane. The closure map P (``u = P rnea``, from the closures' Jacobian) does not
depend on s: no internal joint moves a closure.

Per row: P once (:meth:`ConstrainedInverseDynamics.effort_map
<rrr_pin.closed_loop.ConstrainedInverseDynamics.effort_map>`), ``rnea`` at the K design
points of a full quadratic in the 2M scaled variables (s / sigma_s, sd / sigma_v): 0,
+-e_i and e_i + e_j, K = 1 + 4M + M(2M - 1); ``crba`` at s = 0 and s = sigma_s e_i for
B. One linear solve, the same for every row, turns the values of all rows into their
coefficients at once. The assumption is then checked on :data:`VERIFY_STATES` random
states per row, each evaluated by the independent path (:meth:`ConstrainedInverseDynamics.solve
<rrr_pin.closed_loop.ConstrainedInverseDynamics.solve>`: rnea, the closures' Jacobian
and a solve): a row whose polynomial misses by more than :data:`VERIFY_RTOL` of the
row's largest effort is refused, naming the row (a ``MechanismError``).

When the coefficients have the 3-RRR's structure (each slider acting on its own effort
through b, constant in s, and only the terms of
:class:`~rrr_pin.robots.polynomials.EffortPolynomials`), :meth:`UrdfPolynomials.effort_polynomials`
gives them in that form.
"""

from __future__ import annotations

from typing import List, NamedTuple, Optional, Tuple

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ...errors import MechanismError, format_value
from ..polynomials import EffortPolynomials
from .kinematics import UrdfKinematics
from .model import UrdfModel

__all__ = [
    "STRUCTURE_RTOL",
    "UrdfPolynomials",
    "VERIFY_RTOL",
    "VERIFY_STATES",
    "identify",
    "monomial_pairs",
]

#: Random states per row on which the identified polynomial is checked.
VERIFY_STATES = 2
#: Largest accepted miss of the polynomial at a check state, relative to the row's
#: largest effort (the identification's round-off is ~1e-15 of it).
VERIFY_RTOL = 1e-10
#: A coefficient is structurally zero when its largest contribution over the design
#: range is below this fraction of the row's largest effort (round-off sits ~1e-15).
STRUCTURE_RTOL = 1e-10
_SEED = 532


def monomial_pairs(m: int) -> List[Tuple[int, int]]:
    """The monomials of a full quadratic in 2m variables w = (s, sd), in order: ``(-1,
    -1)`` the constant, ``(i, -1)`` w_i, ``(i, j)`` with i <= j w_i w_j."""
    n = 2 * m
    out = [(-1, -1)] + [(i, -1) for i in range(n)]
    out += [(i, j) for i in range(n) for j in range(i, n)]
    return out


def _design(m: int) -> np.ndarray:
    """The design points in scaled w, (K, 2m): 0, +e_i, -e_i, e_i + e_j (i < j)."""
    n = 2 * m
    eye = np.eye(n)
    pts = [np.zeros(n)] + [eye[i] for i in range(n)] + [-eye[i] for i in range(n)]
    pts += [eye[i] + eye[j] for i in range(n) for j in range(i + 1, n)]
    return np.array(pts)


def _monomials(W: np.ndarray, pairs: List[Tuple[int, int]]) -> np.ndarray:
    """The monomials of ``pairs`` at the rows of W, (N, K)."""
    cols = []
    ones = np.ones(W.shape[0])
    for i, j in pairs:
        if i < 0:
            cols.append(ones)
        elif j < 0:
            cols.append(W[:, i])
        else:
            cols.append(W[:, i] * W[:, j])
    return np.stack(cols, axis=1)


class UrdfPolynomials(NamedTuple):
    """The efforts' exact polynomial form on N rows (module docstring).

    ``u = c . monomials(s, sd) + (B0 + B1 s) sdd`` with u = (tau1..N, f1..M).

    Attributes:
        c: (N, K, N_act + M) coefficient of each monomial of :func:`monomial_pairs` in
            each effort [N m or N per unit of the monomial].
        B0: (N, N_act + M, M) d u / d sdd at s = 0 [N m or N per m/s^2].
        B1: (N, N_act + M, M, M) [n, e, j, i] = d^2 u_e / d sdd_j d s_i.
        n_act: Number of actuated efforts (the first rows of u).
        residual: (N,) largest miss of the polynomial at the check states, relative to
            the row's largest effort.
    """

    c: np.ndarray
    B0: np.ndarray
    B1: np.ndarray
    n_act: int
    residual: np.ndarray

    def __len__(self) -> int:
        return int(self.c.shape[0])

    @property
    def n_int(self) -> int:
        """Number of sliders."""
        return int(self.B0.shape[2])

    def take(self, index) -> UrdfPolynomials:
        """The rows ``index`` (a slice or an integer array)."""
        return UrdfPolynomials(
            self.c[index], self.B0[index], self.B1[index], self.n_act, self.residual[index]
        )

    def concat(self, other: UrdfPolynomials) -> UrdfPolynomials:
        """These rows followed by ``other``'s."""
        return UrdfPolynomials(
            np.concatenate([self.c, other.c]),
            np.concatenate([self.B0, other.B0]),
            np.concatenate([self.B1, other.B1]),
            self.n_act,
            np.concatenate([self.residual, other.residual]),
        )

    def inputs(self, s: ArrayLike) -> np.ndarray:
        """d u / d sdd at s, (N, N_act + M, M)."""
        s = np.asarray(s, dtype=float)
        return self.B0 + np.einsum("neji,ni->nej", self.B1, s)

    def efforts(self, s: ArrayLike, sd: ArrayLike, sdd: ArrayLike) -> Tuple[np.ndarray, np.ndarray]:
        """tau (N, N_act) [N m] and f (N, M) [N] at the slider states (each (N, M))."""
        s, sd, sdd = (np.asarray(x, dtype=float) for x in (s, sd, sdd))
        W = np.concatenate([s, sd], axis=1)
        mono = _monomials(W, monomial_pairs(self.n_int))
        u = np.einsum("nk,nke->ne", mono, self.c) + np.einsum("nej,nj->ne", self.inputs(s), sdd)
        return u[:, : self.n_act], u[:, self.n_act :]

    def effort_polynomials(self, rtol: float = STRUCTURE_RTOL) -> Optional[EffortPolynomials]:
        """The coefficients as :class:`~rrr_pin.robots.polynomials.EffortPolynomials`
        when they have its structure on every row (one effort per slider, b diagonal and
        constant in s, only its terms), else None.

        Args:
            rtol: A coefficient outside the structure counts as zero when its largest
                contribution over s, sd in [-1, 1] is below ``rtol`` times the row's
                largest coefficient contribution.
        """
        n, m = self.n_act, self.n_int
        if n != m:
            return None
        pairs = monomial_pairs(m)
        N = len(self)
        keep = np.zeros((len(pairs), n + m), dtype=bool)
        index = {p: k for k, p in enumerate(pairs)}
        for k in range(n):
            keep[index[(-1, -1)], k] = True
            keep[index[(k + m, -1)], k] = True  # sd_k
            for j in range(m):
                keep[index[(j, -1)], k] = True  # s_j
                keep[index[(j, j)], k] = True  # s_j^2
                keep[index[(j, j + m)], k] = True  # s_j sd_j
        for j in range(m):
            keep[index[(-1, -1)], n + j] = True
            keep[index[(j, -1)], n + j] = True
        scale = np.maximum(
            np.max(np.abs(self.c), axis=(1, 2)),
            np.max(np.abs(self.B0), axis=(1, 2)),
        )
        tol = rtol * np.where(scale > 0.0, scale, 1.0)
        off = np.max(np.abs(np.where(keep, 0.0, self.c)), axis=(1, 2), initial=0.0)
        diag = np.eye(m, dtype=bool)
        # slider j acts on tau_j and f_j alone: B0's two square blocks diagonal
        off_b = np.max(
            np.abs(np.where(np.concatenate([diag, diag])[None], 0.0, self.B0)),
            axis=(1, 2),
            initial=0.0,
        )
        off_b1 = np.max(np.abs(self.B1), axis=(1, 2, 3), initial=0.0)
        if np.any(off > tol) or np.any(off_b > tol) or np.any(off_b1 > tol):
            return None
        c = self.c
        cs = np.stack([c[:, index[(j, -1)], :n] for j in range(m)], axis=2)  # (N, k, j)
        css = np.stack([c[:, index[(j, j)], :n] for j in range(m)], axis=2)
        cssd = np.stack([c[:, index[(j, j + m)], :n] for j in range(m)], axis=2)
        tsd = np.zeros((N, n, m))
        for k in range(n):
            tsd[:, k, k] = c[:, index[(k + m, -1)], k]
        return EffortPolynomials(
            tau0=c[:, index[(-1, -1)], :n].copy(),
            Ts=cs,
            Tsd=tsd,
            Tss=css,
            Tssd=cssd,
            b=np.diagonal(self.B0[:, :n], axis1=1, axis2=2).copy(),
            f0=c[:, index[(-1, -1)], n:].copy(),
            fs=np.stack([c[:, index[(j, -1)], n + j] for j in range(m)], axis=1),
            fsdd=np.diagonal(self.B0[:, n:], axis1=1, axis2=2).copy(),
        )


def _inputs(um: UrdfModel, P: np.ndarray, q: np.ndarray) -> np.ndarray:
    """d u / d sdd = P M(q)[:, internal] at q, (N_act + M, M)."""
    M = pin.crba(um.model, um.dynamics.data, q)
    iv = um.internal_v
    # crba fills the upper triangle (at least): the columns' lower part from the rows
    cols = np.where(um.upper_mask, M[:, iv], M[iv, :].T)
    return P @ cols


def identify(
    um: UrdfModel, kin: UrdfKinematics, times: np.ndarray, baseline: str = "none"
) -> Tuple[UrdfPolynomials, np.ndarray]:
    """The rows' polynomials and baseline efforts (module docstring).

    Args:
        um: The mechanism's model.
        kin: The rows' tree motion.
        times: (N,) row times [s], named in a refusal.
        baseline: ``"none"`` (the bodies the internal joints move removed) or
            ``"locked"`` (the internal joints held at their home values).

    Returns:
        ``(poly, taubar)``: the polynomials and the (N, N_act) baseline efforts [N m].

    Raises:
        MechanismError: A row whose efforts are not of the assumed form.
        ValueError: An unknown baseline.
    """
    if baseline not in ("none", "locked"):
        raise ValueError(f"baseline must be 'none' or 'locked', got {format_value(baseline)}")
    model, dyn = um.model, um.dynamics
    data = dyn.data
    n_rows = kin.q.shape[0]
    m, n_act = um.n_int, um.n_act
    n_eff = n_act + m
    pairs = monomial_pairs(m)
    design = _design(m)
    K = design.shape[0]
    sig_s = um.stroke
    sig_v = um.stroke  # the track covered in a second [m/s]: a scale, not a limit
    sigma = np.array([sig_s] * m + [sig_v] * m)
    Dinv = np.linalg.inv(_monomials(design, pairs))
    iq, iv = um.internal_q, um.internal_v
    Y = np.zeros((n_rows, K, n_eff))
    B0 = np.zeros((n_rows, n_eff, m))
    B1 = np.zeros((n_rows, n_eff, m, m))
    taubar = np.zeros((n_rows, n_act))
    rng = np.random.default_rng(_SEED)
    checks = rng.uniform(-1.0, 1.0, (n_rows, VERIFY_STATES, 3 * m))
    actual = np.zeros((n_rows, VERIFY_STATES, n_eff))
    state_s = design[:, :m] * sig_s
    state_v = design[:, m:] * sig_v
    Qd = np.zeros((K, model.nq))
    Vd = np.zeros((K, model.nv))
    R = np.zeros((K, model.nv))
    rnea = pin.rnea
    for k in range(n_rows):
        q0, v0, a0 = kin.q[k], kin.v[k], kin.a[k]
        P = dyn.effort_map(q0)
        Qd[:] = q0
        Qd[:, iq] = state_s
        Vd[:] = v0
        Vd[:, iv] = state_v
        for d in range(K):
            R[d] = rnea(model, data, Qd[d], Vd[d], a0)
        Y[k] = R @ P.T
        q, v = q0.copy(), v0.copy()
        B0[k] = _inputs(um, P, q)
        for i in range(m):
            q[iq] = 0.0
            q[iq[i]] = sig_s
            B1[k, :, :, i] = (_inputs(um, P, q) - B0[k]) / sig_s
        a = a0.copy()
        for r in range(VERIFY_STATES):
            z = checks[k, r]
            q[iq] = z[:m] * sig_s
            v[iv] = z[m : 2 * m] * sig_v
            a[iv] = z[2 * m :] * sig_s  # the track covered in a second squared [m/s^2]
            actual[k, r] = dyn.solve(q, v, a).u
        if baseline == "none":
            taubar[k] = (P @ pin.rnea(um.dynamics_none.model, um.dynamics_none.data, q0, v0, a0))[
                :n_act
            ]
        else:
            q[iq] = um.home_internal
            taubar[k] = (P @ pin.rnea(model, data, q, v0, a0))[:n_act]
    # coefficients of the scaled monomials, then of the physical ones
    Cs = np.einsum("kd,nde->nke", Dinv, Y)
    unscale = np.ones(len(pairs))
    for p, (i, j) in enumerate(pairs):
        if i >= 0:
            unscale[p] /= sigma[i]
        if j >= 0:
            unscale[p] /= sigma[j]
    poly_c = Cs * unscale[None, :, None]
    s = checks[:, :, :m] * sig_s
    sd = checks[:, :, m : 2 * m] * sig_v
    sdd = checks[:, :, 2 * m :] * sig_s
    residual = np.zeros(n_rows)
    poly = UrdfPolynomials(poly_c, B0, B1, n_act, residual)
    for r in range(VERIFY_STATES):
        tau, f = poly.efforts(s[:, r], sd[:, r], sdd[:, r])
        miss = np.max(np.abs(np.concatenate([tau, f], axis=1) - actual[:, r]), axis=1)
        scale = np.maximum(np.max(np.abs(actual[:, r]), axis=1), np.max(np.abs(Y), axis=(1, 2)))
        rel = np.where(scale > 0.0, miss / np.where(scale > 0.0, scale, 1.0), miss)
        residual = np.maximum(residual, rel)
    bad = np.flatnonzero(~(residual <= VERIFY_RTOL))
    if bad.size:
        k = int(bad[0])
        raise MechanismError(
            f"t = {float(times[k]):.6g} s: the efforts are not of the form c(s, sd) + "
            f"B(s) sdd (c quadratic, B affine in the sliders' state) that the identification "
            f"assumes: at a random check state they miss it by {residual[k]:.3g} of the "
            f"row's largest effort (tolerance {VERIFY_RTOL:.0e}); is every internal joint "
            "a slider carrying only masses, and the mechanism planar?"
        )
    return UrdfPolynomials(poly_c, B0, B1, n_act, residual), taubar
