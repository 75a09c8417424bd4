"""The subproblems the Riccati interior point solves, in stage form.

The SCP's subproblem is a QP over the rows' stages (each row's slider state and
acceleration), coupled only through the motion law's equalities x_{k+1} = F z_k. This
module holds that form (:class:`StageProblem`), reads it from the ``qpsolvers.Problem``
the SCP builds, checking that the problem has this structure (:func:`stage_problem`),
and the motion law's matrices (:func:`dynamics_matrix`). The solver itself is
:mod:`rrr_pin.redundancy.riccati`, which re-exports these names.
"""

from __future__ import annotations

from typing import NamedTuple, Tuple

import numpy as np
import qpsolvers
import scipy.sparse as sp

from ..errors import SolverError

__all__ = ["StageProblem", "dynamics_matrix", "stage_problem"]


class StageProblem(NamedTuple):
    """A subproblem in stage form (:func:`stage_problem`).

    The rows have 3 ns variables (s, sd, u) for ns sliders (:attr:`sliders`, read from
    the blocks' size).

    Attributes:
        Q: (n, 3 ns, 3 ns) objective blocks of the rows (``1/2 z_k' Q_k z_k``).
        q: (n, 3 ns) linear terms.
        lb, ub: (n, 3 ns) bounds (may be infinite).
        dt: Time step [s].
        rest: Whether the last row's variables are fixed at 0.
        peak: Whether there is the scalar ``t``.
        q_t: Linear cost of t.
        lb_t, ub_t: Bounds of t.
        g: (m, 3 ns) coefficients of the rows ``g_r . z_k(r) + c_r t <= h_r``.
        g_row: (m,) their row k(r).
        c: (m,) their coefficient of t.
        h: (m,) their right-hand sides.
    """

    Q: np.ndarray
    q: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    dt: float
    rest: bool
    peak: bool
    q_t: float
    lb_t: float
    ub_t: float
    g: np.ndarray
    g_row: np.ndarray
    c: np.ndarray
    h: np.ndarray

    @property
    def sliders(self) -> int:
        """The number of sliders ns (each row's variables are (s, sd, u), 3 ns)."""
        return int(self.Q.shape[1]) // 3


def dynamics_matrix(dt: float, sliders: int = 3) -> np.ndarray:
    """(2 ns, 3 ns) map ``F`` of a row's (s, sd, u) to the next row's (s, sd) [-, s, s^2]
    for ns = ``sliders``."""
    eye = np.eye(sliders)
    zero = np.zeros((sliders, sliders))
    return np.block([[eye, dt * eye, 0.5 * dt * dt * eye], [zero, eye, dt * eye]])


def _coefficients(dt: float) -> Tuple[np.ndarray, np.ndarray]:
    """The kernels' form of :func:`dynamics_matrix`: F = [alpha_c I; beta_c I] per column
    block c of (s, sd, u)."""
    return np.array([1.0, dt, 0.5 * dt * dt]), np.array([0.0, 1.0, dt])


def _expected_equalities(n: int, dt: float, rest: bool, sliders: int = 3) -> sp.csr_matrix:
    """The equalities of :class:`rrr_pin.redundancy.scp_problem._Layout`: for every step k and
    slider i (of ns = ``sliders``) the rows 2 (ns k + i) (s) and 2 (ns k + i) + 1 (sd) of
    ``x_{k+1} - F z_k = 0``, then s_0, sd_0 = 0 and (rest) the last row's 3 ns variables
    = 0. (Built per call: only a problem without its stage form, never one of the SCP's,
    is read this way.)"""
    ns = sliders
    nx, nw = 2 * ns, 3 * ns
    F = dynamics_matrix(dt, ns)
    rows, cols, vals = [], [], []
    for k in range(n - 1):
        for i in range(ns):
            for j, r in ((i, 2 * (ns * k + i)), (ns + i, 2 * (ns * k + i) + 1)):
                rows.append(r)
                cols.append(nw * (k + 1) + j)
                vals.append(1.0)
                for c in range(nw):
                    if F[j, c] != 0.0:
                        rows.append(r)
                        cols.append(nw * k + c)
                        vals.append(-F[j, c])
    r = nx * (n - 1)
    fixed = list(range(nx)) + ([nw * (n - 1) + j for j in range(nw)] if rest else [])
    for f in fixed:
        rows.append(r)
        cols.append(f)
        vals.append(1.0)
        r += 1
    return sp.csr_matrix((vals, (rows, cols)), shape=(r, nw * n))


def stage_problem(problem: qpsolvers.Problem, sliders: int = 3) -> StageProblem:
    """The stage form of a subproblem of the SCP (module docstring).

    The grid's size, time step and end condition are read from the problem (its variable
    count, the coefficient of sd_0 in its first equality, its number of equalities), and
    its equalities are then compared entry by entry with the ones they imply, so a
    problem of another structure is refused, not misread.

    Args:
        problem: The subproblem: variables ``[z_0, ..., z_{n-1}]`` (+ ``t``), equalities as
            :class:`rrr_pin.redundancy.scp_problem._Layout` writes them.
        sliders: The number of sliders ns (3 ns variables per row).

    Raises:
        SolverError: The problem does not have this structure.
    """
    P, q, G, h, A, b, lb, ub = problem.unpack()

    def fail(what: str) -> SolverError:
        return SolverError(
            f"riccati: the subproblem's {what} is not in stage form",
            problem=problem,
            solver="riccati",
        )

    ns = int(sliders)
    nx, nw = 2 * ns, 3 * ns
    n = q.shape[0] // nw
    nz = nw * n
    peak = q.shape[0] == nz + 1
    if ns < 1 or n < 2 or lb is None or ub is None or A is None or b is None:
        raise fail("shape")
    A_csr = sp.csr_matrix(A)
    rest = A_csr.shape[0] == nx * (n - 1) + nx + nw
    dt = -float(A_csr[0, ns])
    if not (dt > 0.0) or A_csr.shape[0] not in (nx * n, nx * n + nw):
        raise fail("equalities")

    Pc = sp.coo_matrix(P)
    pr, pc, pv = Pc.row, Pc.col, Pc.data
    if np.any(pr // nw != pc // nw) or np.any((pr >= nz) & (pv != 0.0)):
        raise fail("objective")
    inside = pr < nz
    Q = np.zeros((n, nw, nw))
    Q[pr[inside] // nw, pr[inside] % nw, pc[inside] % nw] = pv[inside]
    E = _expected_equalities(n, dt, rest, ns)
    if (
        np.any(np.asarray(b) != 0.0)
        or (A_csr[:, :nz] - E).count_nonzero()
        or (peak and A_csr[:, nz:].count_nonzero())
    ):
        raise fail("equalities")
    m = 0 if G is None else G.shape[0]
    g = np.zeros((m, nw))
    g_row = np.zeros(m, dtype=np.int64)
    c = np.zeros(m)
    hh = np.zeros(m) if h is None else np.asarray(h, float)
    if m:
        if not peak:
            raise fail("inequalities")
        Gc = sp.coo_matrix(G)
        gr, gc, gv = Gc.row, Gc.col, Gc.data
        on_t = gc == nz
        c[gr[on_t]] = gv[on_t]
        zr, zc, zv = gr[~on_t], gc[~on_t], gv[~on_t]
        g_row[zr] = zc // nw
        # (a row with entries on two stages keeps the last one's: caught here)
        if np.any(g_row[zr] != zc // nw):
            raise fail("inequalities")
        g[zr, zc % nw] = zv
    return StageProblem(
        Q,
        np.asarray(q[:nz], float).reshape(n, nw),
        np.asarray(lb[:nz], float).reshape(n, nw),
        np.asarray(ub[:nz], float).reshape(n, nw),
        dt,
        rest,
        peak,
        float(q[nz]) if peak else 0.0,
        float(lb[nz]) if peak else 0.0,
        float(ub[nz]) if peak else 0.0,
        g,
        g_row,
        c,
        hh,
    )
