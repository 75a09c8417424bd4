"""The whole-trajectory planner ``global`` (:mod:`rrr_pin.redundancy.scp`).

Every row's slider acceleration is chosen at once. Rows keep the trajectory's ``ramp`` /
``corner`` label; other rows are labelled ``hold`` where the masses are at rest at s = 0
(within :data:`~rrr_pin.redundancy.planner.REST_TOL`) and ``return`` elsewhere. With
``terminal = "free"`` the masses may still move on its last row: a return is appended.
The efforts of the grid rows are the optimiser's own (its linearisation at the final
iterate).
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any, Dict, Optional, Tuple

import numpy as np

from ..errors import ConfigError, MechanismError, format_value
from ..mechanism import Mechanism
from ..params import Config
from ..summary import GlobalReport, PlannerReport, Summary
from . import scp, scp_model, scp_sensitivity, scp_settings
from .planner import (
    CONSTANT_ACCELERATION,
    OPTIMISED_PHASES,
    REST_TOL,
    Plan,
    PlanContext,
    Planner,
    Progress,
    Returns,
    advance,
    final_steps,
    finish_at_rest,
    gaps,
    start_return,
)
from .solvers import check_global_solver

__all__ = ["GlobalPlanner", "platform_motion"]


def platform_motion(config: Config, objective: Optional[str] = None) -> scp.PlatformMotion:
    """The task path of a configuration as the global method optimises it, for scripts
    and tests that call :func:`rrr_pin.redundancy.scp.optimise` directly: the grid rows'
    task motion and baseline efforts (:meth:`Mechanism.rows
    <rrr_pin.mechanism.Mechanism.rows>` of the configuration's mechanism, as
    :func:`rrr_pin.run.run` computes them) and, for ``objective = "peak"``, the breakpoint
    samples (:func:`~rrr_pin.redundancy.scp.breakpoint_samples`). Its ``kin`` is empty:
    what needs a row's kinematics recomputes them.

    Args:
        config: Robot, trajectory and baseline.
        objective: The objective the motion is for (``None``: no breakpoint samples).

    Raises:
        KinematicsError: A row unreachable or singular.
    """
    from ..mechanism import task_motion
    from ..trajectory import from_params
    from . import scp

    robot = config.mechanism
    traj = from_params(config.trajectory, robot=robot, check=not config.trajectory.motion)
    grid = traj.sample_grid()
    t = np.asarray(grid.t, float)
    rows = robot.rows(t, *task_motion(robot, grid), config.redundancy.baseline)
    extra = scp.breakpoint_samples(robot, traj, t) if objective == "peak" else None
    return scp.PlatformMotion(
        np.asarray(rows.pose), np.asarray(rows.twist), np.asarray(rows.acc), (), rows.taubar, extra
    )


def _polynomials(robot: Mechanism, rows: Any, method: str) -> scp_model.PathPolynomials:
    """The rows' effort polynomials (:meth:`Mechanism.effort_polynomials
    <rrr_pin.mechanism.Mechanism.effort_polynomials>`), checked against the rows.

    Raises:
        ConfigError: The mechanism gives none, or they do not fit its sizes (key
            ``redundancy.method``).
    """
    try:
        poly = scp_model.PathPolynomials(*robot.effort_polynomials(rows))
    except MechanismError as e:
        raise ConfigError(
            f"method {format_value(method)} plans the mechanisms that give their efforts "
            f"as polynomials: {e}; mechanism {format_value(robot.kind)} plans with "
            "method 'qp'",
            key="redundancy.method",
        ) from e
    n, ns = np.asarray(rows.taubar).shape
    sizes = robot.sizes
    if (
        sizes.actuated != sizes.internal
        or poly.tau0.shape != (n, ns)
        or poly.Ts.shape != (n, ns, ns)
        or ns != sizes.internal
    ):
        raise ConfigError(
            f"method {format_value(method)} needs one slider per effort; mechanism "
            f"{format_value(robot.kind)} has {sizes.actuated} efforts and "
            f"{sizes.internal} sliders, its polynomials {poly.tau0.shape} for "
            f"{n} rows",
            key="redundancy.method",
        )
    return poly


#: The sliding-mass step of ``global.sensitivity``'s d J / d ms, relative to ms (0.01 kg
#: for a massless slider): the efforts are affine in ms, so the difference quotient over
#: it is exact (:func:`~rrr_pin.redundancy.scp_sensitivity.ms_derivative`) and the step
#: sets only the round-off, ~1e-16 |tau| / (0.01 ms d tau / d ms).
MS_STEP_REL = 1e-2


def _ms_sensitivity(
    ctx: PlanContext,
    settings: scp.GlobalSettings,
    motion: scp.PlatformMotion,
    res: scp.GlobalResult,
    epigraph: Optional[np.ndarray],
) -> Optional[float]:
    """d J* / d ms by the envelope theorem (:mod:`~rrr_pin.redundancy.scp_sensitivity`):
    the plan and its multipliers fixed, the rows' efforts (and the ``locked`` baseline)
    computed once more with the mass at ms + h [objective / kg]. None for a mechanism
    whose parameters have no sliding mass ``ms``."""
    from ..robots import mechanism

    robot, rows = ctx.robot, ctx.rows
    params = robot.params
    if (
        not dataclasses.is_dataclass(params)
        or isinstance(params, type)
        or not hasattr(params, "ms")
    ):
        return None
    ms = float(params.ms)
    h = MS_STEP_REL * ms if ms > 0 else MS_STEP_REL
    t = np.asarray(ctx.samples.t, float)
    other = mechanism(robot.kind, dataclasses.replace(params, ms=ms + h))
    r = other.rows(t, rows.pose, rows.twist, rows.acc, ctx.config.redundancy.baseline)
    extra = (
        scp.breakpoint_samples(other, ctx.traj, t)
        if motion.extra is not None and ctx.traj is not None
        else None
    )
    moved = scp.PlatformMotion(r.pose, r.twist, r.acc, (), r.taubar, extra)
    lin = scp.linearise_poly(_polynomials(other, r, GlobalPlanner.name), res.plan)
    return scp_sensitivity.ms_derivative(
        settings, res.plan, (motion, res.lin), (moved, lin), h, epigraph
    )


def _sensitivity(
    ctx: PlanContext,
    settings: scp.GlobalSettings,
    motion: scp.PlatformMotion,
    res: scp.GlobalResult,
) -> Optional[Dict[str, Any]]:
    """``global.sensitivity``: d J* / d limit for ``sdot_max``, ``sddot_max``,
    ``stroke`` and d J* / d ms, with their units; None when the plan did not converge
    (its multipliers are then no optimum's)."""
    m = res.multipliers
    if m is None:
        return None
    out: Dict[str, Any] = dict(scp_sensitivity.limit_sensitivities(m))
    out["ms"] = _ms_sensitivity(ctx, settings, motion, res, m.epigraph)
    out["units"] = scp_sensitivity.units(settings.objective)
    return out


class GlobalPlanner(Planner):
    """``global``: sequential convex programming over the whole trajectory."""

    name = "global"
    # (the efforts come from the mechanism's polynomials: no per-call model)
    needs_dynamics = False
    options = ("objective", "terminal", "global_solver", "max_iterations")

    def check(self, config: Config) -> None:
        check_global_solver(config.redundancy.global_solver)

    def prepare(self, progress: Optional[Progress] = None) -> None:
        from . import _compiled

        _compiled.load(progress)

    def progress_label(self, config: Config) -> Tuple[str, str]:
        return f"global {config.redundancy.objective} (SCP, stops when converged)", "iteration"

    def title(self, config: Config) -> str:
        return f"global ({config.redundancy.objective})"

    def describe(self, summary: Summary) -> Optional[str]:
        g = summary.global_
        assert g is not None
        return (
            f"global {g.objective}: objective {summary.objective:.6g}, "
            f"{summary.iterations} iterations, "
            f"{'converged' if summary.converged else 'NOT converged'} "
            f"({g.stop_reason}), worst violation {summary.max_violation:.2e}, "
            f"optimisation {summary.optimise_time_s:.3f} s"
        )

    def plan(self, ctx: PlanContext, progress: Optional[Progress]) -> Plan:
        from . import scp

        config, samples, rows, robot = ctx.config, ctx.samples, ctx.rows, ctx.robot
        red, dt = config.redundancy, config.trajectory.dt
        poly = _polynomials(robot, rows, self.name)
        settings = scp.GlobalSettings.from_config(config, l2=ctx.stroke)

        def breakpoints() -> Optional[scp.StepSamples]:
            # the samples just inside the steps where the task's acceleration jumps (the
            # trajectory's breakpoints; none for a motion given row by row, plan_task)
            if ctx.traj is None:
                return None
            return scp.breakpoint_samples(robot, ctx.traj, np.asarray(samples.t, float))

        # peak: also bound the torques where the platform's acceleration jumps inside a
        # step (the rows and the values just before them bound the rest)
        extra = breakpoints() if red.objective == "peak" else None
        motion = scp.PlatformMotion(rows.pose, rows.twist, rows.acc, (), rows.taubar, extra)
        t0 = time.perf_counter()
        res = scp.optimise(None, motion, settings, progress=progress, poly=poly)
        optimise_time = time.perf_counter() - t0
        plan = res.plan
        # the torques where the platform's acceleration jumps inside a step (both sides),
        # for every objective (peak bounds them; the rows' columns do not show them)
        bp = extra if red.objective == "peak" else breakpoints()
        peak_bp: Optional[Tuple[float, ...]] = None
        if bp is not None and bp.step.size:
            m = np.max(np.abs(scp.step_sample_efforts(bp, plan)[0]), axis=0)
            peak_bp = tuple(float(v) for v in m)
        phase = np.asarray(samples.phase).astype(str)
        optimised = np.isin(phase, OPTIMISED_PHASES)
        at_rest = np.all(
            (np.abs(plan.s) <= REST_TOL)
            & (np.abs(plan.sd) <= REST_TOL)
            & (np.abs(plan.u) <= REST_TOL),
            axis=1,
        )
        labels = [str(x) for x in np.where(optimised, phase, np.where(at_rest, "hold", "return"))]
        out = tuple(np.asarray(x, float).tolist() for x in (plan.s, plan.sd, plan.u))
        returns = Returns(config, final_steps(gaps(optimised)[1], optimised.shape[0]))
        if not at_rest[-1]:  # terminal = "free": a return after the last row
            labels[-1] = "return" if not optimised[-1] else labels[-1]
            s, sd = advance(out[0][-1], out[1][-1], out[2][-1], dt)
            finish_at_rest(s, sd, start_return(returns, s, sd, None), out, labels, dt)
        tol = scp_settings.ACTIVE_TOL
        active = {
            "sddot_max": np.abs(plan.u) >= red.sddot_max * (1.0 - tol),
            "sdot_max": np.abs(plan.sd) >= red.sdot_max * (1.0 - tol),
            "position": np.abs(plan.s) >= settings.l2 * (1.0 - tol),
        }
        any_active = active["sddot_max"] | active["sdot_max"] | active["position"]
        report = PlannerReport(
            solver=red.global_solver,
            limit_active={k: int(np.count_nonzero(v)) for k, v in active.items()},
            limit_active_fraction=float(np.count_nonzero(any_active)) / any_active.size,
            objective_name=red.objective,
            objective_rows="all",
            solver_failures=0,
            fallbacks=0,
            optimise_time_s=optimise_time,
            objective=res.objective,
            iterations=len(res.iterations),
            converged=res.converged,
            max_violation=res.max_violation,
            global_=GlobalReport(
                objective=red.objective,
                terminal=red.terminal,
                tolerance=red.tolerance,
                max_iterations=red.max_iterations,
                stop_reason=res.reason,
                violations=res.violations,
                inexact_solves=res.inexact_solves,
                infeasible_trials=res.infeasible_trials,
                qp_retries=res.retries,
                held_mass_objective=res.held_objective,
                worse_than_held_mass=res.worse_than_held,
                qp_time_s=float(sum(it.qp_time_s for it in res.iterations)),
                peak_tau_breakpoints=peak_bp,
                sensitivity=_sensitivity(ctx, settings, motion, res),
                history=tuple(it._asdict() for it in res.iterations),
            ),
        )
        return Plan(
            np.array(out[0]),
            np.array(out[1]),
            np.array(out[2]),
            labels,
            (CONSTANT_ACCELERATION,) * len(labels),
            (res.lin.tau, res.lin.f),
            report,
            returns.report(),
        )
