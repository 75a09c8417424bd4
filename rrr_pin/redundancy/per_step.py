"""The per-step planners (paper, section 3): ``qp`` and ``slsqp``.

The masses are optimised row by row while the end effector accelerates (trajectory
phases ``ramp`` and ``corner``); on the other rows they return to rest at s = 0 on the
grid (:mod:`rrr_pin.redundancy.returning`, phase ``return``, rule ``return_rule``) and
then hold (``hold``). A return that cannot end before the next optimised phase is the
fastest admissible one, cut short by that phase, and counted in ``unfinished_returns``.
The objective (paper eq. 21, plus the force weight of ``qp``) is summed by the run over
the optimised rows, from its efforts.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Callable, Iterable, List, Optional, Tuple

import numpy as np

from ..params import Config
from ..summary import PlannerReport
from .planner import (
    CONSTANT_ACCELERATION,
    OPTIMISED_PHASES,
    Plan,
    PlanContext,
    Planner,
    Progress,
    Returns,
    advance_for,
    final_steps,
    finish_at_rest,
    gaps,
    return_block,
    start_return,
)
from .solvers import check_step_solver

if TYPE_CHECKING:
    from .qp import StepStats

__all__ = ["FALLBACK_RULES", "PerStepPlanner", "QPPlanner", "SLSQPPlanner"]

#: What a fallback step does, per method (named in summary.json when one happened).
FALLBACK_RULES = {
    "qp": (
        "a slider outside the room-to-brake set: its acceleration is fixed to the "
        "braking action for that step (the other sliders stay optimised); counted per "
        "slider-step"
    ),
    "slsqp": (
        "a slider outside the room-to-brake set: its acceleration is fixed to the "
        "braking action for that step; counted per slider-step"
    ),
}

#: ``step(k, s, sd) -> sdd``: the optimised accelerations of row k at state (s, sd).
StepFunction = Callable[[int, List[float], List[float]], List[float]]


class PerStepPlanner(Planner):
    """A planner that optimises each row of the optimised phases on its own, and returns
    the masses to rest between them. Subclasses give the row's solve
    (:meth:`stepper`) and the solver's name (:meth:`solver_name`)."""

    def stepper(self, ctx: PlanContext, optimised: np.ndarray) -> Tuple[StepFunction, StepStats]:
        """(step function, the statistics its steps count in) of a run."""
        raise NotImplementedError

    def solver_name(self, config: Config) -> str:
        """``solver`` of the summary."""
        raise NotImplementedError

    def force_weight(self, config: Config) -> float:
        """Weight of the slider forces in the objective."""
        return 0.0

    def objective(self, config, tau, f, taubar, optimised) -> Optional[float]:
        obj = np.sum((tau[optimised] - config.redundancy.lambda_ * taubar[optimised]) ** 2)
        w = self.force_weight(config)
        if w:
            obj += w * np.sum(f[optimised] ** 2)
        return float(obj)

    def plan(self, ctx: PlanContext, progress: Optional[Progress]) -> Plan:
        config, samples = ctx.config, ctx.samples
        dt = config.trajectory.dt
        tphase = [str(p) for p in samples.phase]
        optimised = np.isin(np.asarray(tphase), OPTIMISED_PHASES)
        robot = ctx.robot
        m = robot.sizes.internal
        step, st = self.stepper(ctx, optimised)
        nxt, longest = gaps(optimised)
        returns = Returns(config, final_steps(longest, len(tphase)), ctx.stroke, m)
        n = len(tphase)
        out: Tuple[List[List[float]], ...] = ([], [], [])  # s, sd, sdd per row
        labels: List[str] = []
        s, sd = [0.0] * m, [0.0] * m
        adv = advance_for(m)
        steps: Iterable[int] = range(n)
        if progress is not None:
            steps = progress(steps, n)
        optimise_time = 0.0
        clock = time.perf_counter
        skip = 0
        for k in steps:
            if k < skip:  # a row of the return block already written
                continue
            if optimised[k]:
                t_opt = clock()
                u = step(k, s, sd)
                out[0].append(s)
                out[1].append(sd)
                out[2].append(u)
                labels.append(tphase[k])
                s, sd = adv(s, sd, u, dt)
                optimise_time += clock() - t_opt
                continue
            # first row after an optimised phase (or of the run): the rows to the next
            # optimised one, or to the end of the grid and on until the masses are at rest
            upcoming = nxt[k]
            if upcoming is None:
                finish_at_rest(
                    s, sd, start_return(returns, s, sd, None), out, labels, dt, at_least=n - k
                )
                skip = n
            else:
                plan = start_return(returns, s, sd, upcoming - k)
                s, sd = return_block(s, sd, plan, upcoming - k, out, labels, dt)
                skip = upcoming
        if optimised[n - 1]:  # the last grid row was optimised: return from the next row on
            finish_at_rest(s, sd, start_return(returns, s, sd, None), out, labels, dt)
        report = PlannerReport(
            solver=self.solver_name(config),
            limit_active=dict(st.active),
            limit_active_fraction=st.active_fraction(),
            objective_name="tracking",
            objective_rows="optimised",
            solver_failures=st.failures,
            fallbacks=st.fallbacks,
            optimise_time_s=optimise_time,
            fallback_rule=FALLBACK_RULES[self.name] if st.fallbacks else None,
        )
        shape = (len(labels), m)  # (a plan of no row keeps its columns)
        return Plan(
            np.array(out[0], dtype=float).reshape(shape),
            np.array(out[1], dtype=float).reshape(shape),
            np.array(out[2], dtype=float).reshape(shape),
            labels,
            (CONSTANT_ACCELERATION,) * len(labels),
            None,
            report,
            returns.report(),
        )


class QPPlanner(PerStepPlanner):
    """``qp``: each row's QP in closed form (default) or by a qpsolvers solver, on the
    row's exact affine efforts (no per-call model)."""

    name = "qp"
    needs_dynamics = False

    def check(self, config: Config) -> None:
        check_step_solver(config.redundancy.solver)

    def solver_name(self, config: Config) -> str:
        return config.redundancy.solver

    def force_weight(self, config: Config) -> float:
        return config.redundancy.force_weight

    def stepper(self, ctx, optimised):
        from .qp import QPStepper

        red, dt, robot = ctx.config.redundancy, ctx.config.trajectory.dt, ctx.robot
        affine = robot.row_affine(ctx.rows, np.flatnonzero(optimised))
        stepper = QPStepper(red, ctx.stroke, dt, robot.diagonal_inputs, robot.kind)
        taubar = ctx.rows.taubar.tolist()

        def step(k: int, s: List[float], sd: List[float]) -> List[float]:
            tau0, b, f0, c = affine(k, s, sd)
            return stepper.step(k * dt, s, sd, tau0, b, f0, c, taubar[k])

        return step, stepper.stats


class SLSQPPlanner(PerStepPlanner):
    """``slsqp``: the paper's per-step SLSQP on the mechanism's full inverse dynamics
    (the 3-RRR's per-call closed-loop model; another's :meth:`row_dynamics
    <rrr_pin.mechanism.Mechanism.row_dynamics>`)."""

    name = "slsqp"

    def solver_name(self, config: Config) -> str:
        return "scipy-slsqp"

    def stepper(self, ctx, optimised):
        from .slsqp import slsqp_stepper

        return slsqp_stepper(ctx, self.name)
