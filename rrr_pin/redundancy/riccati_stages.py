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

    Attributes:
        Q: (n, 9, 9) objective blocks of the rows (``1/2 z_k' Q_k z_k``).
        q: (n, 9) linear terms.
        lb, ub: (n, 9) bounds (may be infinite).
        dt: Time step [s].
        rest: Whether the last row's variables are fixed at 0.
        peak: Whether there is the scalar ``t``.
        q_t: Linear cost of t.
        lb_t, ub_t: Bounds of t.
        g: (m, 9) coefficients of the rows ``g_r . z_k(r) + c_r t <= h_r``.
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


def dynamics_matrix(dt: float) -> np.ndarray:
    """(6, 9) map ``F`` of a row's (s, sd, u) to the next row's (s, sd) [-, s, s^2]."""
    eye = np.eye(3)
    return np.block([[eye, dt * eye, 0.5 * dt * dt * eye], [np.zeros((3, 3)), eye, dt * eye]])


def _coefficients(dt: float) -> Tuple[np.ndarray, np.ndarray]:
    """The kernels' form of :func:`dynamics_matrix`: F = [alpha_c I; beta_c I] per column
    block c of (s, sd, u)."""
    return np.array([1.0, dt, 0.5 * dt * dt]), np.array([0.0, 1.0, dt])


def _expected_equalities(n: int, dt: float, rest: bool) -> sp.csr_matrix:
    """The equalities of :class:`rrr_pin.redundancy.scp_problem._Layout`: for every step k and
    slider i the rows 2 (3k + i) (s) and 2 (3k + i) + 1 (sd) of ``x_{k+1} - F z_k = 0``,
    then s_0, sd_0 = 0 and (rest) the last row's 9 variables = 0. (Built per call: only a
    problem without its stage form, never one of the SCP's, is read this way.)"""
    F = dynamics_matrix(dt)
    rows, cols, vals = [], [], []
    for k in range(n - 1):
        for i in range(3):
            for j, r in ((i, 2 * (3 * k + i)), (3 + i, 2 * (3 * k + i) + 1)):
                rows.append(r)
                cols.append(9 * (k + 1) + j)
                vals.append(1.0)
                for c in range(9):
                    if F[j, c] != 0.0:
                        rows.append(r)
                        cols.append(9 * k + c)
                        vals.append(-F[j, c])
    r = 6 * (n - 1)
    fixed = list(range(6)) + ([9 * (n - 1) + j for j in range(9)] if rest else [])
    for f in fixed:
        rows.append(r)
        cols.append(f)
        vals.append(1.0)
        r += 1
    return sp.csr_matrix((vals, (rows, cols)), shape=(r, 9 * n))


def stage_problem(problem: qpsolvers.Problem) -> StageProblem:
    """The stage form of a subproblem of the SCP (module docstring).

    The grid's size, time step and end condition are read from the problem (its variable
    count, the coefficient of sd_0 in its first equality, its number of equalities), and
    its equalities are then compared entry by entry with the ones they imply, so a
    problem of another structure is refused, not misread.

    Args:
        problem: The subproblem: variables ``[z_0, ..., z_{n-1}]`` (+ ``t``), equalities as
            :class:`rrr_pin.redundancy.scp_problem._Layout` writes them.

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

    n = q.shape[0] // 9
    nz = 9 * n
    peak = q.shape[0] == nz + 1
    if n < 2 or lb is None or ub is None or A is None or b is None:
        raise fail("shape")
    A_csr = sp.csr_matrix(A)
    rest = A_csr.shape[0] == 6 * (n - 1) + 15
    dt = -float(A_csr[0, 3])
    if not (dt > 0.0) or A_csr.shape[0] not in (6 * (n - 1) + 6, 6 * (n - 1) + 15):
        raise fail("equalities")

    Pc = sp.coo_matrix(P)
    pr, pc, pv = Pc.row, Pc.col, Pc.data
    if np.any(pr // 9 != pc // 9) or np.any((pr >= nz) & (pv != 0.0)):
        raise fail("objective")
    inside = pr < nz
    Q = np.zeros((n, 9, 9))
    Q[pr[inside] // 9, pr[inside] % 9, pc[inside] % 9] = pv[inside]
    E = _expected_equalities(n, dt, rest)
    if (
        np.any(np.asarray(b) != 0.0)
        or (A_csr[:, :nz] - E).count_nonzero()
        or (peak and A_csr[:, nz:].count_nonzero())
    ):
        raise fail("equalities")
    m = 0 if G is None else G.shape[0]
    g = np.zeros((m, 9))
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
        g_row[zr] = zc // 9
        # (a row with entries on two stages keeps the last one's: caught here)
        if np.any(g_row[zr] != zc // 9):
            raise fail("inequalities")
        g[zr, zc % 9] = zv
    return StageProblem(
        Q,
        np.asarray(q[:nz], float).reshape(n, 9),
        np.asarray(lb[:nz], float).reshape(n, 9),
        np.asarray(ub[:nz], float).reshape(n, 9),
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
