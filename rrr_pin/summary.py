"""summary.json as a typed record: :class:`Summary`, with :meth:`Summary.to_dict` (the
JSON content, key for key and in the written order) and :meth:`Summary.from_dict`.

A run builds its :class:`Summary` in one place (:func:`rrr_pin.run.run`); readers take
its fields by attribute. Method-specific parts are nested records: the global method's
``global`` block (:class:`GlobalReport`); per-step and global runs alike report their
returns (:class:`ReturnsReport`). Lists of the JSON are tuples here, so a record is
immutable and ``Summary.from_dict(s.to_dict()) == s``.

Key order of the JSON (the result contract; kept byte for byte): ``parameters``,
``lambda``, ``baseline``, ``method``, ``solver``, ``steps``, ``dt``, ``duration_s``,
``end_time_s``, ``unfinished_returns``, ``returns``, the torque statistics,
``optimised_phases``, ``phase_steps``, ``motion``, the planner's report
(``limit_active``, ``limit_active_fraction``, ``objective_name``, ``objective_rows``, the
global method's ``objective``, ``iterations``, ``converged``, ``max_violation``, then
``solver_failures``, ``fallbacks``, ``optimise_time_s``, ``fallback_rule`` when a
fallback happened, and the per-step ``objective`` or the ``global`` block) and
``wall_time_s``, then ``singularity`` (:class:`SingularityStat` per measure, or null).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Dict, Mapping, Optional, Tuple

__all__ = [
    "GlobalReport",
    "PhaseStats",
    "PlannerReport",
    "ReturnsReport",
    "SingularityStat",
    "Summary",
]

Vec3 = Tuple[float, ...]


def _tuple(x: Any) -> Tuple[Any, ...]:
    return tuple(x)


@dataclasses.dataclass(frozen=True)
class ReturnsReport:
    """The returns of the masses to rest (``returns``).

    Attributes:
        rule: Return rule (``smooth`` or ``fastest``).
        count: Returns planned.
        unfinished: Returns cut short by the next optimised phase.
        planning_max_s: Longest planning time of one return [s].
    """

    rule: str
    count: int
    unfinished: int
    planning_max_s: float

    def to_dict(self) -> Dict[str, Any]:
        return {
            "rule": self.rule,
            "count": self.count,
            "unfinished": self.unfinished,
            "planning_max_s": self.planning_max_s,
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ReturnsReport:
        return cls(d["rule"], d["count"], d["unfinished"], d["planning_max_s"])


@dataclasses.dataclass(frozen=True)
class PhaseStats:
    """Torque statistics over the optimised rows (``optimised_phases``) [N m].

    Attributes:
        steps: Optimised rows.
        peak_tau: Largest |tau| per actuator [N m].
        rms_tau: RMS of tau per actuator [N m].
        peak_taubar: Largest |taubar| per actuator [N m].
        rms_taubar: RMS of taubar per actuator [N m].
    """

    steps: int
    peak_tau: Vec3
    rms_tau: Vec3
    peak_taubar: Vec3
    rms_taubar: Vec3

    def to_dict(self) -> Dict[str, Any]:
        return {
            "steps": self.steps,
            "peak_tau": list(self.peak_tau),
            "rms_tau": list(self.rms_tau),
            "peak_taubar": list(self.peak_taubar),
            "rms_taubar": list(self.rms_taubar),
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> PhaseStats:
        return cls(
            d["steps"],
            _tuple(d["peak_tau"]),
            _tuple(d["rms_tau"]),
            _tuple(d["peak_taubar"]),
            _tuple(d["rms_taubar"]),
        )


@dataclasses.dataclass(frozen=True)
class SingularityStat:
    """The closest a run's rows came to one of the mechanism's singularities (an entry
    of ``singularity``), on the convention of
    :class:`~rrr_pin.mechanism.SingularityMeasure`: dimensionless, larger is farther, 0
    at the singularity, rows below ``limit`` refused.

    Attributes:
        name: The measure's name (``serial1``, ..., ``parallel``).
        kind: ``serial`` or ``parallel``.
        definition: Its formula.
        limit: The value below which the mechanism refuses a row [-].
        min: Its smallest value over the run's rows [-] (>= ``limit``).
        t_min: The time of that row (the first one on ties) [s].
    """

    name: str
    kind: str
    definition: str
    limit: float
    min: float
    t_min: float

    def to_dict(self) -> Dict[str, Any]:
        return {
            "name": self.name,
            "kind": self.kind,
            "definition": self.definition,
            "limit": self.limit,
            "min": self.min,
            "t_min": self.t_min,
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> SingularityStat:
        return cls(d["name"], d["kind"], d["definition"], d["limit"], d["min"], d["t_min"])


def _sensitivity_dict(s: Optional[Mapping[str, Any]]) -> Optional[Dict[str, Any]]:
    """A copy of ``global.sensitivity`` (its ``units`` copied too), or None."""
    if s is None:
        return None
    return {k: dict(v) if isinstance(v, Mapping) else v for k, v in s.items()}


@dataclasses.dataclass(frozen=True)
class GlobalReport:
    """The global method's block (``global``).

    Attributes:
        objective: Objective name (``tracking`` or ``peak``).
        terminal: End condition (``rest`` or ``free``).
        tolerance: Stopping tolerance [-].
        max_iterations: Iteration cap.
        stop_reason: Why the iterations stopped.
        violations: Worst violation per constraint family of the final plan.
        inexact_solves: Subproblems accepted from an inexact solve.
        infeasible_trials: Trial steps rejected as infeasible.
        qp_retries: Subproblem retries (tighter options, smaller region, other solver).
        held_mass_objective: Objective of the masses held at s = 0.
        worse_than_held_mass: The final plan is worse than holding the masses.
        qp_time_s: Time in the QP solver [s].
        history: One record per iteration (the optimiser's iteration fields).
        peak_tau_breakpoints: Largest |tau| per actuator at the trajectory's breakpoints
            inside the steps (both sides), where the platform's acceleration jumps [N m]
            (None: the path has none).
        sensitivity: d objective / d limit of the optimum for ``sdot_max``,
            ``sddot_max``, ``stroke`` and d objective / d ``ms``, with their ``units``
            (:mod:`rrr_pin.redundancy.scp_sensitivity`); None when the plan did not
            converge (or for summaries written before it existed).
    """

    objective: str
    terminal: str
    tolerance: float
    max_iterations: int
    stop_reason: str
    violations: Dict[str, Any]
    inexact_solves: int
    infeasible_trials: int
    qp_retries: int
    held_mass_objective: float
    worse_than_held_mass: bool
    qp_time_s: float
    history: Tuple[Dict[str, Any], ...]
    peak_tau_breakpoints: Optional[Tuple[float, ...]] = None
    sensitivity: Optional[Dict[str, Any]] = None

    def to_dict(self) -> Dict[str, Any]:
        return {
            "objective": self.objective,
            "terminal": self.terminal,
            "tolerance": self.tolerance,
            "max_iterations": self.max_iterations,
            "stop_reason": self.stop_reason,
            "violations": dict(self.violations),
            "inexact_solves": self.inexact_solves,
            "infeasible_trials": self.infeasible_trials,
            "qp_retries": self.qp_retries,
            "held_mass_objective": self.held_mass_objective,
            "worse_than_held_mass": self.worse_than_held_mass,
            "qp_time_s": self.qp_time_s,
            "peak_tau_breakpoints": (
                None if self.peak_tau_breakpoints is None else list(self.peak_tau_breakpoints)
            ),
            "sensitivity": _sensitivity_dict(self.sensitivity),
            "history": [dict(h) for h in self.history],
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> GlobalReport:
        return cls(
            d["objective"],
            d["terminal"],
            d["tolerance"],
            d["max_iterations"],
            d["stop_reason"],
            dict(d["violations"]),
            d["inexact_solves"],
            d["infeasible_trials"],
            d["qp_retries"],
            d["held_mass_objective"],
            d["worse_than_held_mass"],
            d["qp_time_s"],
            tuple(dict(h) for h in d["history"]),
            None if d.get("peak_tau_breakpoints") is None else _tuple(d["peak_tau_breakpoints"]),
            _sensitivity_dict(d.get("sensitivity")),
        )


@dataclasses.dataclass(frozen=True)
class PlannerReport:
    """What a planner reports of its plan (its part of the summary).

    Attributes:
        solver: Solver used (``closed-form``, a qpsolvers name, ``scipy-slsqp``).
        limit_active: Rows (slider-steps) with each slider limit active.
        limit_active_fraction: Share of the rows (slider-steps) with a limit active [-].
        objective_name: Objective optimised (``tracking``, ``peak``).
        objective_rows: Rows the objective covers (``optimised`` or ``all``).
        solver_failures: Failed solves.
        fallbacks: Fallback slider-steps.
        optimise_time_s: Time spent optimising [s].
        objective: Objective value (per-step planners: set by the run from the efforts).
        fallback_rule: What a fallback step does (only when one happened).
        iterations: Iterations (global method).
        converged: Whether the iterations converged (global method).
        max_violation: Worst constraint violation of the plan (global method).
        global_: The global method's block.
    """

    solver: str
    limit_active: Dict[str, int]
    limit_active_fraction: float
    objective_name: str
    objective_rows: str
    solver_failures: int
    fallbacks: int
    optimise_time_s: float
    objective: Optional[float] = None
    fallback_rule: Optional[str] = None
    iterations: Optional[int] = None
    converged: Optional[bool] = None
    max_violation: Optional[float] = None
    global_: Optional[GlobalReport] = None


@dataclasses.dataclass(frozen=True)
class Summary:
    """The summary of a run (summary.json).

    Attributes:
        parameters: The whole configuration (``Config.to_dict()``).
        lambda_: Torque ratio target (key ``lambda``) [-].
        baseline: Baseline of taubar.
        method: Planner name.
        steps: Rows of trajectory.csv.
        dt: Time step [s].
        duration_s: Platform motion duration T [s].
        end_time_s: Time of the last row [s].
        returns: The returns' report (``unfinished_returns`` is its ``unfinished``).
        peak_tau: Largest |tau| per actuator [N m].
        rms_tau: RMS of tau per actuator [N m].
        peak_taubar: Largest |taubar| per actuator [N m].
        rms_taubar: RMS of taubar per actuator [N m].
        optimised_phases: Statistics over the optimised rows.
        phase_steps: Rows per phase label.
        motion: The motion's description (trajectory info).
        planner: The planner's report (its fields are also attributes of the summary).
        wall_time_s: Trajectory computation time [s].
        peak_tau_before_rows: Largest |tau| per actuator just before each row, where the
            previous row's acceleration still acts [N m]; with ``peak_tau`` (the rows'
            own values) it bounds the torque jumps of the piecewise-constant slider law.
            None for summaries written before it existed.
        singularity: The closest the rows came to each of the mechanism's singularities,
            one record per measure (:meth:`Mechanism.singularity_measures
            <rrr_pin.mechanism.Mechanism.singularity_measures>`); None for a mechanism
            that gives none (or for summaries written before it existed).
    """

    parameters: Dict[str, Any]
    lambda_: float
    baseline: str
    method: str
    steps: int
    dt: float
    duration_s: float
    end_time_s: float
    returns: ReturnsReport
    peak_tau: Vec3
    rms_tau: Vec3
    peak_taubar: Vec3
    rms_taubar: Vec3
    optimised_phases: PhaseStats
    phase_steps: Dict[str, int]
    motion: Dict[str, Any]
    planner: PlannerReport
    wall_time_s: float
    peak_tau_before_rows: Optional[Vec3] = None
    singularity: Optional[Tuple[SingularityStat, ...]] = None

    # the planner's fields read on the summary (sm.solver, sm.objective, ...)
    @property
    def unfinished_returns(self) -> int:
        return self.returns.unfinished

    @property
    def solver(self) -> str:
        return self.planner.solver

    @property
    def limit_active(self) -> Dict[str, int]:
        return self.planner.limit_active

    @property
    def limit_active_fraction(self) -> float:
        return self.planner.limit_active_fraction

    @property
    def objective(self) -> Optional[float]:
        return self.planner.objective

    @property
    def iterations(self) -> Optional[int]:
        return self.planner.iterations

    @property
    def converged(self) -> Optional[bool]:
        return self.planner.converged

    @property
    def max_violation(self) -> Optional[float]:
        return self.planner.max_violation

    @property
    def optimise_time_s(self) -> float:
        return self.planner.optimise_time_s

    @property
    def global_(self) -> Optional[GlobalReport]:
        return self.planner.global_

    def to_dict(self) -> Dict[str, Any]:
        """The summary.json content, in its key order (lists for tuples)."""
        p = self.planner
        out: Dict[str, Any] = {
            "parameters": self.parameters,
            "lambda": self.lambda_,
            "baseline": self.baseline,
            "method": self.method,
            "solver": p.solver,
            "steps": self.steps,
            "dt": self.dt,
            "duration_s": self.duration_s,
            "end_time_s": self.end_time_s,
            "unfinished_returns": self.returns.unfinished,
            "returns": self.returns.to_dict(),
            "peak_tau": list(self.peak_tau),
            "rms_tau": list(self.rms_tau),
            "peak_taubar": list(self.peak_taubar),
            "rms_taubar": list(self.rms_taubar),
            **(
                {}
                if self.peak_tau_before_rows is None
                else {"peak_tau_before_rows": list(self.peak_tau_before_rows)}
            ),
            "optimised_phases": self.optimised_phases.to_dict(),
            "phase_steps": dict(self.phase_steps),
            "motion": self.motion,
            "limit_active": dict(p.limit_active),
            "limit_active_fraction": p.limit_active_fraction,
            "objective_name": p.objective_name,
            "objective_rows": p.objective_rows,
        }
        if p.global_ is not None:
            out.update(
                objective=p.objective,
                iterations=p.iterations,
                converged=p.converged,
                max_violation=p.max_violation,
            )
        out.update(
            solver_failures=p.solver_failures,
            fallbacks=p.fallbacks,
            optimise_time_s=p.optimise_time_s,
        )
        if p.fallback_rule is not None:
            out["fallback_rule"] = p.fallback_rule
        if p.global_ is None:
            out["objective"] = p.objective
        else:
            out["global"] = p.global_.to_dict()
        out["wall_time_s"] = self.wall_time_s
        out["singularity"] = (
            None if self.singularity is None else [m.to_dict() for m in self.singularity]
        )
        return out

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Summary:
        """The record of a summary.json content (:meth:`to_dict`'s inverse).

        Raises:
            KeyError: A key of the contract is missing.
        """
        g = d.get("global")
        planner = PlannerReport(
            d["solver"],
            dict(d["limit_active"]),
            d["limit_active_fraction"],
            d["objective_name"],
            d["objective_rows"],
            d["solver_failures"],
            d["fallbacks"],
            d["optimise_time_s"],
            d.get("objective"),
            d.get("fallback_rule"),
            d.get("iterations"),
            d.get("converged"),
            d.get("max_violation"),
            None if g is None else GlobalReport.from_dict(g),
        )
        return cls(
            d["parameters"],
            d["lambda"],
            d["baseline"],
            d["method"],
            d["steps"],
            d["dt"],
            d["duration_s"],
            d["end_time_s"],
            ReturnsReport.from_dict(d["returns"]),
            _tuple(d["peak_tau"]),
            _tuple(d["rms_tau"]),
            _tuple(d["peak_taubar"]),
            _tuple(d["rms_taubar"]),
            PhaseStats.from_dict(d["optimised_phases"]),
            dict(d["phase_steps"]),
            d["motion"],
            planner,
            d["wall_time_s"],
            None if d.get("peak_tau_before_rows") is None else _tuple(d["peak_tau_before_rows"]),
            _singularity(d.get("singularity")),
        )


def _singularity(v: Any) -> Optional[Tuple[SingularityStat, ...]]:
    """``singularity``'s records, or None (null, or a summary written before the key)."""
    return None if v is None else tuple(SingularityStat.from_dict(m) for m in v)
