"""The global method's objectives and their models (:mod:`rrr_pin.redundancy.scp`): the
true objective of a plan over every effort sample (:func:`plan_objective`), the convex
model of a subproblem around an iterate (:func:`model_value`, with the torques' curvature,
:func:`curvature`), the model's error at a trial, the held-mass plan's objective, and the
subproblem's scale."""

from __future__ import annotations

from typing import NamedTuple, Optional, Tuple

import numpy as np

from ..signals import interrupts_deferred
from .scp_model import PathPolynomials, positive_part, quadratic_form
from .scp_samples import (
    PathLinearisation,
    PlatformMotion,
    SliderPlan,
    _sample_products,
    _stack_samples,
    linearise_poly,
    sample_polynomials,
    sample_weights,
)
from .scp_settings import GlobalSettings
from .scp_workspace import ScpWorkspace, _samples, _targets

__all__ = [
    "Curvature",
    "curvature",
    "held_objective",
    "model_error",
    "model_value",
    "objective_value",
    "plan_objective",
    "problem_scale",
]

#: Weight [1 / (N m)] of the mean of sum_i tau_i^2 in the ``peak`` objective. Lowering the
#: peak by 1 N m is worth 1e4 (N m)^2 of mean squared torque: the peak dominates.
PEAK_EFFORT_WEIGHT = 1e-4


def _sample_objective(
    settings: GlobalSettings,
    tau: np.ndarray,
    f: np.ndarray,
    target: np.ndarray,
    weight: np.ndarray,
    n: int,
) -> float:
    """The objective of effort samples (M, ns) with weights (M,) in the sums (every sample
    counts in the peak); ``n`` rows."""
    w = weight[:, None]
    if settings.objective == "peak":
        return float(np.max(np.abs(tau))) + PEAK_EFFORT_WEIGHT * float(np.sum(w * tau**2)) / n
    r = tau - target
    val = float(np.sum(w * r**2))
    if settings.force_weight:
        val += settings.force_weight * float(np.sum(w * f**2))
    return val


def objective_value(
    settings: GlobalSettings,
    tau: np.ndarray,
    f: np.ndarray,
    taubar: np.ndarray,
    tau_before: Optional[np.ndarray] = None,
    f_before: Optional[np.ndarray] = None,
) -> float:
    """The configured objective of efforts ``tau``, ``f`` (n, ns) (without regularisation).

    The accelerations are piecewise constant, so the efforts jump at the rows where the
    acceleration does; the objective counts both one-sided values of every row: the
    row's own and the one just before it (``tau_before``, ``f_before``: (n - 1, ns), for
    rows 1..n-1; None: equal to the rows', a plan without jumps). ``tracking`` and
    ``effort`` sum the squares of both, half each (:func:`sample_weights`; (N m)^2);
    ``peak`` is the largest |tau| of either side (N m) plus its small effort term
    (:data:`PEAK_EFFORT_WEIGHT`). (:func:`plan_objective` adds the samples of
    :attr:`PlatformMotion.extra` to the peak.)
    """
    n = tau.shape[0]
    taus, fs = _stack_samples(tau, tau_before), _stack_samples(f, f_before)
    target = (
        settings.lambda_ * _stack_samples(taubar, None)
        if settings.objective == "tracking"
        else np.zeros_like(taus)
    )
    return _sample_objective(settings, taus, fs, target, sample_weights(n), n)


def plan_objective(
    settings: GlobalSettings,
    motion: PlatformMotion,
    plan: SliderPlan,
    lin: PathLinearisation,
    workspace: Optional[ScpWorkspace] = None,
) -> float:
    """The objective the optimisation minimises, at a plan with efforts ``lin``: the
    rows and the values just before them (:func:`objective_value`), and for ``peak``
    also the samples of :attr:`PlatformMotion.extra`. ``workspace``: the plan's
    (:class:`~rrr_pin.redundancy.scp_workspace.ScpWorkspace`), if any."""
    smp = _samples(settings, motion, plan, lin, workspace)
    return _sample_objective(
        settings,
        smp.tau,
        smp.f,
        _targets(settings, motion, smp, workspace),
        smp.weight,
        plan.s.shape[0],
    )


def _weights(settings: GlobalSettings, n: int) -> Tuple[float, float]:
    """(w_tau, w_f): the objective is sum_j weight_j (w_tau ||tau_j - target_j||^2 +
    w_f ||f_j||^2) over the samples (+ the peak for ``peak``)."""
    if settings.objective == "peak":
        return PEAK_EFFORT_WEIGHT / n, 0.0
    return 1.0, settings.force_weight


class Curvature(NamedTuple):
    """Second-order term of the SQP model (:func:`curvature`): (n, ns, 3, 3) blocks in
    (s_j, sd_j, sdd_j) of row k per row and slider, the exact ones and their positive
    parts."""

    exact: np.ndarray
    convex: np.ndarray


def curvature(
    settings: GlobalSettings,
    motion: PlatformMotion,
    poly: PathPolynomials,
    lin: PathLinearisation,
    plan: SliderPlan,
    multipliers: Optional[np.ndarray] = None,
    stacked: Optional[PathPolynomials] = None,
    workspace: Optional[ScpWorkspace] = None,
) -> Curvature:
    """Second-order term of the SQP model at the iterate ``lin`` was taken at.

    The first-order model (:func:`model_value`) linearises the torques; what it leaves
    out is the torques' own curvature weighted by the objective's sensitivity to them:
    ``2 w_tau weight_j (tau_j - target_j)`` for the sums of squares, plus the epigraph
    constraints' multipliers (signed, from the previous subproblem) for ``peak``. Each
    sample's torque is quadratic in the sliders' (s, sd) at its instant, an affine map
    of its row's (s_k, sd_k, u_k): one 3x3 block per row and slider. That term is exact
    but may be indefinite; its positive part per block keeps every subproblem convex.

    Args:
        settings: Objective.
        motion: Platform motion (the baseline torques of ``tracking``, the extra samples).
        poly: Effort polynomials of the path's rows.
        lin: Efforts at the iterate.
        plan: The iterate.
        multipliers: (M, ns) multipliers of the ``peak`` constraints ``|tau_j| <= t`` (in
            the order of the samples: rows, before-rows, extra) in the objective's units
            (None: first iteration, none known yet).
        stacked: :func:`sample_polynomials` of ``poly`` and ``motion``, if computed
            (the same for every iteration of a run).
        workspace: The plan's :class:`~rrr_pin.redundancy.scp_workspace.ScpWorkspace`,
            if any.
    """
    n = lin.tau.shape[0]
    smp = _samples(settings, motion, plan, lin, workspace)
    w_tau, _ = _weights(settings, n)
    target = _targets(settings, motion, smp, workspace)
    weights = 2.0 * w_tau * smp.weight[:, None] * (smp.tau - target)
    if multipliers is not None:
        weights = weights + multipliers
    if stacked is None:
        stacked = sample_polynomials(poly, motion)
    # each sample's curvature in its own (s_j, sd_j) (stacked.curvature(weights)), then
    # through s = s_k + o sd_k + o^2/2 u_k, sd = sd_k + o u_k: M^T H M, M = [[1, o, o^2/2],
    # [0, 1, o]], in the row's (s_j, sd_j, u_j), summed into the rows (compiled: 0.1
    # against 0.9 ms in NumPy on the paper run)
    from ._compiled import sample_curvature_rows

    exact = np.zeros((n, lin.tau.shape[1], 3, 3))  # (per row and slider)
    with interrupts_deferred():
        sample_curvature_rows(
            np.ascontiguousarray(weights, dtype=float),
            np.ascontiguousarray(stacked.Tss, dtype=float),
            np.ascontiguousarray(stacked.Tssd, dtype=float),
            np.ascontiguousarray(smp.offset, dtype=float),
            np.ascontiguousarray(smp.step),
            exact,
        )
    return Curvature(exact, positive_part(exact))


def model_value(
    settings: GlobalSettings,
    motion: PlatformMotion,
    plan: SliderPlan,
    lin: PathLinearisation,
    new: SliderPlan,
    curv: Optional[Curvature] = None,
    exact: bool = False,
    workspace: Optional[ScpWorkspace] = None,
) -> float:
    """The model's value at ``new`` (same units as :func:`plan_objective`).

    Without ``curv``: the objective of the linearised efforts (first-order model, exact
    value and gradient at ``plan``). With ``curv``: plus its second-order term, the
    convex part (what the subproblem minimises) or, with ``exact``, the whole of it (then
    the model is the objective's second-order Taylor expansion for the sums of squares).
    ``workspace``: the plan's (:class:`~rrr_pin.redundancy.scp_workspace.ScpWorkspace`),
    if any.
    """
    n = plan.s.shape[0]
    smp = _samples(settings, motion, plan, lin, workspace)
    xn = np.concatenate([new.s, new.sd, new.u], axis=1)
    tau = smp.c_tau + _sample_products(smp.J_tau, xn, smp.step)
    f = smp.c_f + _sample_products(smp.J_f, xn, smp.step) if settings.force_weight else smp.c_f
    target = _targets(settings, motion, smp, workspace)
    val = _sample_objective(settings, tau, f, target, smp.weight, n)
    if curv is not None:
        blocks = curv.exact if exact else curv.convex
        val += 0.5 * quadratic_form(blocks, new.s - plan.s, new.sd - plan.sd, new.u - plan.u)
    return val


def model_error(
    settings: GlobalSettings,
    motion: PlatformMotion,
    plan: SliderPlan,
    lin: PathLinearisation,
    trial: SliderPlan,
    lin_trial: PathLinearisation,
    workspace: Optional[ScpWorkspace] = None,
) -> np.ndarray:
    """(M, ns) the torque samples at ``trial`` minus their linear model around ``plan``
    (:class:`_Samples`: the same samples, the same order) [N m]. The efforts are
    quadratic in the sliders' state, so this is the model's whole second-order term
    at the trial step. ``workspace``: the plan's
    (:class:`~rrr_pin.redundancy.scp_workspace.ScpWorkspace`), if any."""
    smp = _samples(settings, motion, plan, lin, workspace)
    x = np.concatenate([trial.s, trial.sd, trial.u], axis=1)
    return _samples(settings, motion, trial, lin_trial, workspace).tau - (
        smp.c_tau + _sample_products(smp.J_tau, x, smp.step)
    )


def held_objective(
    settings: GlobalSettings,
    motion: PlatformMotion,
    poly: PathPolynomials,
    workspace: Optional[ScpWorkspace] = None,
) -> float:
    """The objective with the masses held at s = 0 (always feasible). ``workspace``: the
    plan's (:class:`~rrr_pin.redundancy.scp_workspace.ScpWorkspace`), if any."""
    z = np.zeros(poly.tau0.shape)
    held = SliderPlan(z, z, z)
    return plan_objective(settings, motion, held, linearise_poly(poly, held), workspace)


def _positive(J: float) -> float:
    return J if J > 0.0 else 1.0


def problem_scale(
    settings: GlobalSettings,
    lin: PathLinearisation,
    motion: PlatformMotion,
    plan: SliderPlan,
    objective: Optional[float] = None,
    workspace: Optional[ScpWorkspace] = None,
) -> float:
    """Factor of the subproblem's objective: 1 / (objective at the iterate ``plan``), so
    that the QP's objective is 1 at the current plan (for a zero objective: 1).
    ``objective``: that objective where the caller has it (:func:`plan_objective`'s
    value; computed if None, with the plan's ``workspace`` if any)."""
    if objective is None:
        objective = plan_objective(settings, motion, plan, lin, workspace)
    return 1.0 / _positive(objective)
