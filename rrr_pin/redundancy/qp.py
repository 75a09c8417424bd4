"""Per-step QP in the slider accelerations: closed form, or built and solved by qpsolvers.

For a fixed platform motion and slider state the efforts are affine in the slider
accelerations u: ``tau = tau0 + B u``, ``f = f0 + C u``. The step objective is the
paper's (eq. 21) plus optional slider-force weight and a tiny regularisation:

    || tau0 + B u - lambda taubar ||^2 + w_f || f0 + C u ||^2 + eps || u ||^2,

subject to ``lb <= u <= ub`` (:func:`rrr_pin.redundancy.limits.step_bounds`). In
qpsolvers' form ``min 1/2 u^T P u + q^T u`` this is ``P = 2 (B^T B + w_f C^T C + eps I)``
and ``q = 2 (B^T (tau0 - lambda taubar) + w_f C^T f0)``.

For a mechanism whose B and C are diagonal (:attr:`Mechanism.diagonal_inputs
<rrr_pin.mechanism.Mechanism.diagonal_inputs>`; the 3-RRR: slider i's acceleration acts
on base torque i alone, through its own distal link, ``B_ii = ms l1 sin(beta_i -
theta_i)``, and on its own force, ``C_ii = ms``) the objective is a sum of one convex
parabola per slider over a box, whose minimiser is the unconstrained one clipped into the
box:

    u_i = clip(-(b_i r_i + w_f c_i f0_i) / (b_i^2 + w_f c_i^2 + eps), lb_i, ub_i),
    r_i = tau0_i - lambda taubar_i

(:func:`closed_form_step`; ``solver = "closed-form"``, the default). Any qpsolvers solver
(``solver = "daqp"``, ...) solves the same problem through :func:`build_step_problem`
and :func:`solve_step` instead; both give the same u to round-off. A mechanism whose
sliders act on several efforts (full B or C) has no such closed form: its steps need a
qpsolvers solver.
"""

from __future__ import annotations

import math
from typing import List, Optional, Sequence

import numpy as np
import qpsolvers

from ..errors import ConfigError, SolverError, format_value
from ..mechanism import AffineForm
from . import solvers
from .limits import LIMIT_NAMES, ROUND_OFF_GAP, slider_bounds

__all__ = [
    "ACTIVE_TOL",
    "CLOSED_FORM",
    "QPStepper",
    "REGULARISATION",
    "SOLVER_OPTIONS",
    "SOLVER_PACKAGES",
    "StepStats",
    "build_step_problem",
    "check_solver",
    "closed_form_step",
    "count_active",
    "row_bounds",
    "solve_step",
    "step_objective",
]


#: Regularisation eps [(N m)^2 / (m/s^2)^2]: ~1e-10 of ||B||^2 for the paper's robot,
#: small enough not to move the optimum measurably, large enough to make P definite.
REGULARISATION = 1e-9

#: Tolerance for calling a bound active [relative to the bound].
ACTIVE_TOL = 1e-9

#: Options per solver: tolerances tight enough for the 1e-9 limit checks.
SOLVER_OPTIONS = {
    "osqp": {"eps_abs": 1e-12, "eps_rel": 1e-12, "max_iter": 100000, "polishing": True},
    "clarabel": {"tol_gap_abs": 1e-12, "tol_gap_rel": 1e-12, "tol_feas": 1e-12},
    "proxqp": {"eps_abs": 1e-12, "eps_rel": 0.0},
}

#: ``solver`` value of the exact per-slider solution (no QP solver involved).
CLOSED_FORM = solvers.CLOSED_FORM

#: Raise a :class:`ConfigError` naming what to install when a per-step solver is unusable
#: (the registry's check, :func:`rrr_pin.redundancy.solvers.check_step_solver`).
check_solver = solvers.check_step_solver

#: What to ``pip install`` for each solver qpsolvers knows (from the registry,
#: :func:`rrr_pin.redundancy.solvers.package_of`).
SOLVER_PACKAGES = {n: solvers.package_of(n) for n in solvers.KNOWN_SOLVERS}


def build_step_problem(
    form: AffineForm,
    taubar: np.ndarray,
    lam: float,
    lb: np.ndarray,
    ub: np.ndarray,
    force_weight: float = 0.0,
    regularisation: float = REGULARISATION,
) -> qpsolvers.Problem:
    """The step QP as a ``qpsolvers.Problem``.

    Args:
        form: Affine form of the efforts at this step.
        taubar: Baseline torques [N m] (actuated,).
        lam: Torque ratio target lambda in [0, 1].
        lb: Lower bounds on u [m/s^2].
        ub: Upper bounds on u [m/s^2].
        force_weight: Weight of the squared slider forces [(N m)^2 / N^2].
        regularisation: Weight of ||u||^2.
    """
    B, C = form.B, form.C
    r = form.tau0 - lam * np.asarray(taubar)
    P = B.T @ B + regularisation * np.eye(B.shape[1])
    q = B.T @ r
    if force_weight:
        P = P + force_weight * (C.T @ C)
        q = q + force_weight * (C.T @ form.f0)
    return qpsolvers.Problem(2.0 * P, 2.0 * q, lb=np.asarray(lb, float), ub=np.asarray(ub, float))


def step_objective(
    form: AffineForm, taubar: np.ndarray, lam: float, u: np.ndarray, force_weight: float = 0.0
) -> float:
    """The paper's step objective (plus force weight) at u, without regularisation."""
    tau = form.tau0 + form.B @ u
    val = float(np.sum((tau - lam * np.asarray(taubar)) ** 2))
    if force_weight:
        val += force_weight * float(np.sum((form.f0 + form.C @ u) ** 2))
    return val


def solve_step(
    problem: qpsolvers.Problem,
    solver: str,
    time: Optional[float] = None,
    tol: float = 1e-9,
    **options,
) -> np.ndarray:
    """Solve a step QP; the result is clipped into the bounds (solver round-off).

    Raises:
        SolverError: No solution, or one violating the bounds by more than ``tol``;
            the problem is attached for inspection.
    """
    try:
        sol = qpsolvers.solve_problem(problem, solver=solver, **options)
    except Exception as e:  # solver backends raise their own types
        raise SolverError(
            f"QP solver raised {type(e).__name__}: {e}", problem=problem, solver=solver, time=time
        ) from e
    x = sol.x
    if not sol.found or x is None or not np.all(np.isfinite(x)):
        raise SolverError("QP solver found no solution", problem=problem, solver=solver, time=time)
    lb, ub = problem.lb, problem.ub
    if lb is None or ub is None:  # a step QP always has both; the check below needs them
        raise SolverError("QP has no bounds lb, ub", problem=problem, solver=solver, time=time)
    viol = float(np.maximum(lb - x, x - ub).max())
    scale = max(1.0, float(np.abs(ub).max()), float(np.abs(lb).max()))
    if viol > tol * scale:
        raise SolverError(
            f"QP solution violates its bounds by {viol:.3g} m/s^2 (solver tolerance too loose?)",
            problem=problem,
            solver=solver,
            time=time,
        )
    return np.minimum(np.maximum(x, lb), ub)


def closed_form_step(
    tau0: Sequence[float],
    b: Sequence[float],
    f0: Sequence[float],
    c: Sequence[float],
    taubar: Sequence[float],
    lam: float,
    lb: Sequence[float],
    ub: Sequence[float],
    force_weight: float = 0.0,
    regularisation: float = REGULARISATION,
) -> List[float]:
    """Exact minimiser of the step QP with diagonal B and C (module docstring).

    Args:
        tau0: Torques at zero slider acceleration [N m] (one per slider).
        b: Diagonal of B = d tau / d sdd [N m / (m/s^2)].
        f0: Slider forces at zero slider acceleration [N].
        c: Diagonal of C = d f / d sdd [N / (m/s^2)].
        taubar: Baseline torques [N m].
        lam: Torque ratio target lambda in [0, 1].
        lb: Lower bounds on u [m/s^2].
        ub: Upper bounds on u [m/s^2].
        force_weight: Weight of the squared slider forces [(N m)^2 / N^2].
        regularisation: Weight of ||u||^2.

    Returns:
        u [m/s^2], one float per slider.
    """
    out = []
    for i in range(len(b)):
        bi, ci = b[i], c[i]
        num = bi * (tau0[i] - lam * taubar[i]) + force_weight * ci * f0[i]
        den = bi * bi + force_weight * ci * ci + regularisation
        u = -num / den
        lo, hi = lb[i], ub[i]
        out.append(lo if u < lo else hi if u > hi else u)
    return out


class StepStats:
    """Counters shared by the step methods (reported in summary.json)."""

    def __init__(self) -> None:
        self.active = {name: 0 for name in LIMIT_NAMES}
        self.slider_steps = 0
        self.fallbacks = 0
        self.failures = 0

    def active_fraction(self) -> float:
        """Fraction of optimised slider-steps with at least one limit active."""
        return sum(self.active.values()) / self.slider_steps if self.slider_steps else 0.0


def row_bounds(
    s: Sequence[float],
    sd: Sequence[float],
    l2: float,
    sdot_max: float,
    sddot_max: float,
    dt: float,
    stats: StepStats,
):
    """Bounds of a step's slider accelerations, repaired as :func:`admissible` does, in
    scalar arithmetic: ``(lb, ub, lb_kind, ub_kind)`` lists; a slider outside the
    room-to-brake set is counted in ``stats.fallbacks``."""
    lb, ub, lbk, ubk = [], [], [], []
    for i in range(len(s)):
        lo, hi, klo, khi = slider_bounds(s[i], sd[i], l2, sdot_max, sddot_max, dt)
        if lo > hi:  # only outside the room-to-brake set, or round-off on its boundary
            if lo - hi > ROUND_OFF_GAP * sddot_max:
                stats.fallbacks += 1
            v = sd[i]
            lo = hi = -math.copysign(min(sddot_max, abs(v) / dt), v) if v != 0.0 else 0.0
        lb.append(lo)
        ub.append(hi)
        lbk.append(klo)
        ubk.append(khi)
    return lb, ub, lbk, ubk


def count_active(u: Sequence[float], lb, ub, lbk, ubk, stats: StepStats) -> None:
    """Count the limits active at u (within :data:`ACTIVE_TOL`) into ``stats``."""
    active, tol = stats.active, ACTIVE_TOL
    for i in range(len(u)):
        x = u[i]
        b = lb[i]
        if abs(x - b) <= tol * (b if b > 1.0 else -b if b < -1.0 else 1.0):
            active[LIMIT_NAMES[lbk[i]]] += 1
        b = ub[i]
        if abs(x - b) <= tol * (b if b > 1.0 else -b if b < -1.0 else 1.0):
            active[LIMIT_NAMES[ubk[i]]] += 1
    stats.slider_steps += len(u)


def _mechanism(kind: Optional[str]) -> str:
    """``mechanism 'kind'`` as a message names it (``the mechanism`` with no kind)."""
    return "the mechanism" if kind is None else f"mechanism {format_value(kind)}"


class QPStepper:
    """Per-step QP redundancy resolution: the slider accelerations of one optimised row.

    The caller holds the slider state and integrates it (exactly, by the run's law).

    Args:
        red: Redundancy settings (lambda, limits, solver, force weight).
        l2: Track half-length [m] (the mechanism's stroke).
        dt: Time step [s].
        diagonal: B and C come as their diagonals (the mechanism's
            :attr:`~rrr_pin.mechanism.Mechanism.diagonal_inputs`), else as full
            matrices (lists of rows), which the closed form cannot take.
        kind: The mechanism's kind, named when the closed form is refused (None: not
            named).

    Raises:
        ConfigError: The solver is not installed, or it is the closed form and B, C are
            full (key ``redundancy.solver``).
    """

    def __init__(
        self, red, l2: float, dt: float, diagonal: bool = True, kind: Optional[str] = None
    ):
        check_solver(red.solver)
        self.red = red
        self.l2 = l2
        self.dt = dt
        self.diagonal = diagonal
        self.stats = StepStats()
        self.closed_form = red.solver == CLOSED_FORM
        if self.closed_form and not diagonal:
            raise ConfigError(
                f"{format_value(CLOSED_FORM)} solves only mechanisms whose sliders each act "
                f"on one effort; {_mechanism(kind)} couples them: give a QP "
                f"solver (one of {', '.join(solvers.installed())})",
                key="redundancy.solver",
            )
        self.solver_options = SOLVER_OPTIONS.get(red.solver, {})

    def step(
        self,
        t: float,
        s: Sequence[float],
        sd: Sequence[float],
        tau0: Sequence[float],
        b: Sequence[float],
        f0: Sequence[float],
        c: Sequence[float],
        taubar: Sequence[float],
    ) -> List[float]:
        """Slider accelerations [m/s^2] of the row at time t [s].

        Args:
            t: Row time [s] (named in a solver error).
            s: Slider positions [m] on the row.
            sd: Slider velocities [m/s].
            tau0, b, f0, c: The row's efforts at zero slider acceleration and B and C
                at (s, sd) (:class:`~rrr_pin.mechanism.Affine`): their diagonals, or
                full matrices when the stepper is not ``diagonal``.
            taubar: Baseline torques [N m].

        Raises:
            SolverError: A qpsolvers solve failed (the problem attached).
        """
        red, st = self.red, self.stats
        lb, ub, lbk, ubk = row_bounds(s, sd, self.l2, red.sdot_max, red.sddot_max, self.dt, st)
        if self.closed_form:
            u = closed_form_step(tau0, b, f0, c, taubar, red.lambda_, lb, ub, red.force_weight)
        else:
            B, C = (np.diag(b), np.diag(c)) if self.diagonal else (np.array(b), np.array(c))
            form = AffineForm(np.asarray(tau0, float), B, np.asarray(f0, float), C, None)
            problem = build_step_problem(
                form,
                np.asarray(taubar, float),
                red.lambda_,
                np.array(lb),
                np.array(ub),
                red.force_weight,
            )
            u = solve_step(problem, red.solver, time=t, **self.solver_options).tolist()
        count_active(u, lb, ub, lbk, ubk, st)
        return u
