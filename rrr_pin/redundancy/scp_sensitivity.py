"""Sensitivities of the global method's optimum (:mod:`rrr_pin.redundancy.scp`): how its
objective moves with the slider limits and with the sliding mass, read off the converged
plan without solving it again (summary.json's ``global.sensitivity``).

At a converged plan the last subproblem, built around it, has a step of (nearly) zero,
so its multipliers are the KKT multipliers of the whole problem's linearisation there:
those of the NLP. With the bounds ``|sd| <= (1 - LIMIT_MARGIN) sdot_max``,
``|u| <= sddot_max`` and ``|s| <= (1 - LIMIT_MARGIN) stroke`` on every row and slider, a
bound's right-hand side growing by one lowers the optimum by its multiplier, so

    d J* / d sdot_max = -(1 - LIMIT_MARGIN) sum nu_sd,    d J* / d sddot_max = -sum nu_u,
    d J* / d stroke   = -(1 - LIMIT_MARGIN) sum nu_s,

the sums over every row and slider and both signs (each nu >= 0: the values are <= 0).
The subproblem's objective is the model divided by the objective at the plan
(:func:`~rrr_pin.redundancy.scp_objectives.problem_scale`), so its multipliers are
multiplied back by that objective. A limit that no row reaches, at the plan or at the
subproblem's solution (within :data:`~rrr_pin.redundancy.scp_settings.ACTIVE_TOL`, as
``limit_active``), reports exactly 0; otherwise every row's multiplier of it counts (the
rows a bound is inactive on carry the interior-point method's ~1e-10 only, and a row the
last step moves onto a bound carries a real one). A position bound cut by the trust
region is the region's, not the stroke's, and does not count.

The sliding mass ``ms`` enters no constraint, only the efforts (affine in ms: the mass is
a point mass, so the inverse dynamics are linear in it; the ``locked`` baseline likewise,
``none`` not at all). By the envelope theorem ``d J* / d ms`` is the partial derivative
of the Lagrangian in ms at the fixed optimal plan and multipliers: for ``tracking`` and
``effort`` the objective's own (:func:`ms_lagrangian`), for ``peak`` the effort term's
plus the epigraph rows' weighted by their multipliers, ``sum_j mu_j d tau_j / d ms``
(the peak's subgradient the optimum picks). The efforts and the targets being affine in
ms, their difference quotients over any mass step are their exact derivatives, so one
recomputation of the rows with the mass moved gives that partial derivative exactly
(:func:`ms_derivative`, round-off aside): no second solve, no truncation error.
"""

from __future__ import annotations

from typing import Dict, NamedTuple, Optional, Tuple

import numpy as np

from .scp_objectives import PEAK_EFFORT_WEIGHT, _positive, plan_objective
from .scp_problem import LIMIT_MARGIN
from .scp_samples import (
    PathLinearisation,
    PlatformMotion,
    SliderPlan,
    _compute_samples,
    _compute_targets,
)
from .scp_settings import ACTIVE_TOL, GlobalSettings
from .scp_verify import SubproblemSolution

__all__ = [
    "LIMITS",
    "OptimumMultipliers",
    "limit_sensitivities",
    "ms_derivative",
    "ms_lagrangian",
    "objective_unit",
    "optimum_multipliers",
    "units",
]

#: The limits of ``global.sensitivity``, in its key order (``stroke`` is the settings'
#: ``l2``, the configuration's ``redundancy.stroke``).
LIMITS = ("sdot_max", "sddot_max", "stroke")


class OptimumMultipliers(NamedTuple):
    """The multipliers of the converged plan's last subproblem, in the objective's units.

    Attributes:
        sdot_max: Sum over rows and sliders of the multipliers of the active bounds
            ``|sd| <= (1 - LIMIT_MARGIN) sdot_max`` [objective / (m/s)].
        sddot_max: The same of ``|u| <= sddot_max`` [objective / (m/s^2)].
        stroke: The same of ``|s| <= (1 - LIMIT_MARGIN) stroke`` [objective / m].
        epigraph: ``peak`` only: (M, ns) the signed multipliers of the torque samples'
            epigraph rows (positive where +tau is at the peak, negative where -tau is;
            their absolute values sum to 1) [-]; None for the other objectives.
    """

    sdot_max: float
    sddot_max: float
    stroke: float
    epigraph: Optional[np.ndarray] = None


def optimum_multipliers(
    settings: GlobalSettings,
    plan: SliderPlan,
    objective: float,
    sol: SubproblemSolution,
    radius: float,
) -> Optional[OptimumMultipliers]:
    """The limits' multipliers of the subproblem ``sol`` solves, built around ``plan``
    (module docstring). None where the solver gave no bound multipliers.

    Args:
        settings: The plan's settings (limits).
        plan: The converged plan the subproblem was built around.
        objective: The objective at ``plan`` (the subproblem's scale).
        sol: The subproblem's solution.
        radius: Its trust radius on the slider positions [m].
    """
    if sol.z_box is None:
        return None
    n, ns = plan.s.shape
    # the subproblem minimises the model / objective: its multipliers times the
    # objective are the model's
    unscale = _positive(objective)
    zb = np.asarray(sol.z_box, float)[: 3 * ns * n].reshape(n, 3 * ns)
    z_s, z_sd, z_u = zb[:, :ns], zb[:, ns : 2 * ns], zb[:, 2 * ns :]
    x = np.asarray(sol.z, float)[: 3 * ns * n].reshape(n, 3 * ns)
    keep = 1.0 - ACTIVE_TOL
    l2m = settings.l2 * (1.0 - LIMIT_MARGIN)
    vm = settings.sdot_max * (1.0 - LIMIT_MARGIN)

    def reached(plan_x: np.ndarray, sol_x: np.ndarray, bound: float) -> bool:
        # the limit reached by some row at the plan or at the subproblem's solution
        # (whose multipliers these are: rows the step takes onto a bound count)
        return bool(np.any(np.abs(plan_x) >= bound * keep) or np.any(np.abs(sol_x) >= bound * keep))

    s = np.asarray(plan.s, float)
    stroke = sdot = sddot = 0.0
    if reached(s, x[:, :ns], l2m):
        # a position bound is the stroke's where the trust region does not cut inside it
        up, lo = s + radius >= l2m, s - radius <= -l2m
        stroke = float(np.sum(np.maximum(z_s, 0.0)[up]) + np.sum(np.maximum(-z_s, 0.0)[lo]))
    if reached(plan.sd, x[:, ns : 2 * ns], vm):
        sdot = float(np.sum(np.abs(z_sd)))
    if reached(plan.u, x[:, 2 * ns :], settings.sddot_max):
        sddot = float(np.sum(np.abs(z_u)))
    epigraph = None
    if settings.objective == "peak" and sol.z_ineq is not None:
        # rows 2r and 2r + 1: +tau_r - t <= 0 and -tau_r - t <= 0, in the subproblem's
        # units (t' = t / objective, the rows likewise), whose multipliers are the model's
        zi = np.asarray(sol.z_ineq, float)
        epigraph = (zi[0::2] - zi[1::2]).reshape(-1, ns)
    return OptimumMultipliers(sdot * unscale, sddot * unscale, stroke * unscale, epigraph)


def limit_sensitivities(m: OptimumMultipliers) -> Dict[str, float]:
    """d J* / d limit for :data:`LIMITS` from the multipliers (module docstring): each
    <= 0 [objective per m/s, m/s^2, m]."""
    # (0.0 - x: an inactive limit reports 0.0, not -0.0)
    return {
        "sdot_max": 0.0 - (1.0 - LIMIT_MARGIN) * m.sdot_max,
        "sddot_max": 0.0 - m.sddot_max,
        "stroke": 0.0 - (1.0 - LIMIT_MARGIN) * m.stroke,
    }


def ms_lagrangian(
    settings: GlobalSettings,
    motion: PlatformMotion,
    plan: SliderPlan,
    lin: PathLinearisation,
    epigraph: Optional[np.ndarray] = None,
) -> float:
    """The part of the Lagrangian that depends on the sliding mass, at a fixed plan and
    fixed multipliers: ``motion`` and ``lin`` (the plan's efforts) computed with the
    mass in question. ``tracking``, ``effort``: the objective (:func:`plan_objective`);
    ``peak``: its effort term plus ``sum_j epigraph_j . tau_j`` over the torque samples
    (the epigraph rows weighted by their multipliers; the peak variable's own terms
    cancel, the multipliers summing to 1) [the objective's unit].

    Raises:
        ValueError: ``peak`` without the epigraph's multipliers, or not one per sample.
    """
    if settings.objective != "peak":
        return plan_objective(settings, motion, plan, lin)
    smp = _compute_samples(settings, motion, plan, lin)
    _check_epigraph(epigraph, smp.tau.shape)
    n = plan.s.shape[0]
    effort = PEAK_EFFORT_WEIGHT * float(np.sum(smp.weight[:, None] * smp.tau**2)) / n
    return effort + float(np.sum(np.asarray(epigraph, float) * smp.tau))


def _check_epigraph(epigraph: Optional[np.ndarray], shape: Tuple[int, ...]) -> None:
    if epigraph is None or np.shape(epigraph) != shape:
        raise ValueError(
            f"peak needs one multiplier per torque sample {shape}, "
            f"got {None if epigraph is None else np.shape(epigraph)}"
        )


def ms_derivative(
    settings: GlobalSettings,
    plan: SliderPlan,
    at: Tuple[PlatformMotion, PathLinearisation],
    moved: Tuple[PlatformMotion, PathLinearisation],
    step: float,
    epigraph: Optional[np.ndarray] = None,
) -> float:
    """d/d ms of :func:`ms_lagrangian` at ms, exactly (module docstring) [objective /
    kg]. The efforts and the targets are affine in ms, so their difference quotients
    between ms and ms + ``step`` are their exact derivatives, and the chain rule on the
    objective's squares (and, for ``peak``, the multipliers' linear terms) gives the
    derivative; round-off only, ~1e-16 |tau| / (step d tau / d ms).

    Args:
        settings: The plan's settings.
        plan: The fixed plan.
        at: The motion (baseline torques, breakpoint samples) and the plan's efforts
            with the sliding mass at ms.
        moved: The same with the mass at ms + ``step``.
        step: The mass step [kg] (> 0).
        epigraph: ``peak``: the epigraph rows' multipliers
            (:attr:`OptimumMultipliers.epigraph`).

    Raises:
        ValueError: ``peak`` without the epigraph's multipliers, or not one per sample.
    """
    s0 = _compute_samples(settings, at[0], plan, at[1])
    s1 = _compute_samples(settings, moved[0], plan, moved[1])
    w = s0.weight[:, None]
    dtau = (s1.tau - s0.tau) / step
    if settings.objective == "peak":
        _check_epigraph(epigraph, s0.tau.shape)
        n = plan.s.shape[0]
        effort = PEAK_EFFORT_WEIGHT * 2.0 * float(np.sum(w * s0.tau * dtau)) / n
        return effort + float(np.sum(np.asarray(epigraph, float) * dtau))
    t0 = _compute_targets(settings, at[0], s0.tau.shape)
    t1 = _compute_targets(settings, moved[0], s1.tau.shape)
    out = 2.0 * float(np.sum(w * (s0.tau - t0) * (dtau - (t1 - t0) / step)))
    if settings.force_weight:
        out += settings.force_weight * 2.0 * float(np.sum(w * s0.f * (s1.f - s0.f) / step))
    return out


def objective_unit(objective: str) -> str:
    """The unit of an objective's value: ``(N m)^2`` (tracking, effort), ``N m`` (peak)."""
    return "N m" if objective == "peak" else "(N m)^2"


def units(objective: str) -> Dict[str, str]:
    """The units of ``global.sensitivity``'s values for an objective."""
    u = objective_unit(objective)
    return {
        "sdot_max": f"{u}/(m/s)",
        "sddot_max": f"{u}/(m/s^2)",
        "stroke": f"{u}/m",
        "ms": f"{u}/kg",
    }
