"""``rrr-pin study torque-limit``: largest cruise speed of the paper's square per rating.

For each actuator rating tau_max [N m] of ``--tau-max``, the largest cruise speed
``trajectory.speed`` [m/s] at which the paper's rounded square (default configuration,
ramp_time 0.2 s, everything but the speed at its default) is tracked with every
|tau_i| <= tau_max over the whole run (every row, every actuator), for three cases:

- ``bare``: the manipulator without sliding masses (baseline ``none``, ms = 0): the
  ``taubar`` columns of the per-step run (of the global run if the per-step run failed);
- ``per-step``: ``method = "qp"`` (the paper's rule, lambda 0.5): the ``tau`` columns
  and the torques just before each row (summary ``peak_tau_before_rows``: row k's
  acceleration acts until t_k+1);
- ``global``: ``method = "global"``, ``objective = "peak"``: likewise.

Method. The peak torque max_i max_k |tau_ik| [N m] of each case is evaluated on the speed
grid ``--speeds MIN,MAX,STEP``. A speed whose run raises an ``RRRError`` (the geometry
refuses it: the ramp distance speed * ramp_time / 2 does not fit on the straight part of
a side; or a kinematics, slider-limit or solver failure) is infeasible for that case, with
the message kept. For each tau_max the reported grid speed ``v_grid`` is the largest grid
speed v_k such that the case ran and had peak <= tau_max (no tolerance) at v_k AND at every
lower grid speed, so a non-monotone curve never reports a speed above a grid speed that
fails. None ("-") when the lowest grid speed already fails; ">=" marks the top of the grid
(every grid speed passes: the true limit may be higher). With ``--refine N`` > 0 and a
failing grid speed v_{k+1} above v_grid, ``v_refined`` is found by N bisection steps on
[v_k, v_{k+1}]: a midpoint passes when its own run has peak <= tau_max. ``v_refined`` is the
lower end of the final bracket: a speed that was evaluated and passes, >= v_grid, within
(v_{k+1} - v_k) / 2^N of a pass/fail transition; it assumes the peak crosses tau_max once
in the bracket (speeds between grid points other than the bisection midpoints are not
evaluated). Without a bracket (no passing grid speed, or the top of the grid) v_refined
equals v_grid.

Outputs in ``--out DIR``: ``peaks.csv`` (every evaluated speed, grid and bisection, with
per-actuator peaks, wall times and error messages), ``speeds.csv`` (the inversion, one row
per tau_max) and ``speed_vs_tau_max.png`` (speed against tau_max, and peak torque against
speed). The median wall time of a run per method is printed.

Bounds, checked before anything is built or run (a configuration error, exit status 2,
naming the limit): a range of ``--speeds`` or ``--tau-max`` has at most
:data:`MAX_GRID_VALUES` values (counted from MIN, MAX and STEP before the list is made),
``--refine`` at most :data:`MAX_REFINE` steps, the study at most :data:`MAX_RUNS` runs
(2 per grid speed and 2 per rating and bisection step), and the lowest grid speed at
most :data:`~rrr_pin.params.MAX_ROWS` rows (the run's own bound on its time grid).

The files are written as one set (:func:`rrr_pin.studies.write_study_files`: built aside
and swapped in whole under the folder's lock); ``--no-figure`` removes an earlier
``speed_vs_tau_max.png``. A case (bare, per-step, global) with no completed run at any grid
speed ends the command with exit status 10 (:class:`~rrr_pin.errors.FailedCasesError`)
after the files are written: its column is only error messages.

Command line: ``rrr-pin study torque-limit [--speeds MIN,MAX,STEP] [--tau-max LIST]
[--refine N] [--out DIR] [--no-figure]`` (:func:`run_command`).
"""

from __future__ import annotations

import dataclasses
import math
import statistics
import time
from pathlib import Path
from typing import (
    Any,
    Callable,
    Dict,
    Iterable,
    List,
    Mapping,
    NamedTuple,
    Optional,
    Sequence,
    Tuple,
)

import numpy as np

from ..errors import ConfigError, FailedCasesError, KinematicsError, RRRError, format_value
from ..params import Config
from ..results import csv_text
from ..run import run
from ..summary import Summary
from . import write_study_files

__all__ = [
    "CASES",
    "CASE_LABELS",
    "CASE_METHOD",
    "DEFAULT_REFINE",
    "DEFAULT_SPEEDS",
    "DEFAULT_TAU_MAX",
    "FIGURE_NAME",
    "Inversion",
    "MAX_GRID_VALUES",
    "MAX_REFINE",
    "MAX_RUNS",
    "Outcome",
    "RunRecord",
    "Runner",
    "SPEED_DECIMALS",
    "StudyResult",
    "bisect_speed",
    "case_config",
    "check_counts",
    "check_speed_rows",
    "draw_figure",
    "failed_cases",
    "grid_record",
    "invert",
    "max_feasible_index",
    "passes",
    "peaks_csv_text",
    "peaks_table_text",
    "rating_list",
    "refine_steps",
    "run_command",
    "speed_grid",
    "speeds_csv_text",
    "speeds_table_text",
    "study",
    "wall_time_stats",
    "write_outputs",
]


#: The cases, in output order.
CASES = ("bare", "per_step", "global")
#: Names of the cases in printed tables and figures.
CASE_LABELS = {"bare": "bare", "per_step": "per-step", "global": "global"}
#: run() method behind each case (bare: the taubar columns of the per-step run).
CASE_METHOD = {"bare": "qp", "per_step": "qp", "global": "global"}
#: Default speed grid MIN, MAX, STEP [m/s].
DEFAULT_SPEEDS = (0.05, 0.60, 0.025)
#: Default actuator ratings [N m].
DEFAULT_TAU_MAX = tuple(float(v) for v in range(2, 21))
#: Default number of bisection steps.
DEFAULT_REFINE = 4
#: Decimals speeds are rounded to (grid generation and cache keys) [m/s].
SPEED_DECIMALS = 12
#: Most values of a ``--speeds`` or ``--tau-max`` range (counted before the list is made).
#: Each grid speed costs two runs (0.01-1 s each), so 10,000 speeds are already hours; a
#: range past it is a slip (a STEP of 1e-12), refused at once instead of exhausting memory.
MAX_GRID_VALUES = 10_000
#: Most bisection steps. A bracket is at most one grid step wide, and a grid step at most
#: 1e3 m/s (the largest trajectory.speed): after 50 halvings it is below 1e-12 m/s, the
#: resolution speeds are rounded to (:data:`SPEED_DECIMALS`), so further midpoints repeat.
MAX_REFINE = 50
#: Most runs of a study (2 per grid speed, at most 2 per rating and bisection step: the
#: bare case shares the per-step run). Every run's record is kept (about 3 kB): 100,000
#: runs are about 300 MB and hours of planning.
MAX_RUNS = 100_000
#: File names of the output set in ``--out DIR``.
FIGURE_NAME = "speed_vs_tau_max.png"
_TABLES = ("peaks.csv", "speeds.csv")


class Outcome(NamedTuple):
    """One case at one speed.

    Attributes:
        peak: max over actuators and rows of |tau_i| [N m]; NaN when the run failed.
        peaks: Per-actuator peak |tau_i| [N m] (NaN when failed).
        error: ``"ErrorType: message"`` when the run failed, else ``""``.
        wall_s: ``summary.wall_time_s`` of the run (trajectory computation) [s]; NaN
            for bare (it shares the per-step run) and failed runs.
        call_s: Whole ``run()`` call, model build included [s]; NaN like ``wall_s``.
        info: Extra facts (global: iterations, converged, max_violation; per-step:
            fallbacks, solver_failures; bare: which run gave taubar).
    """

    peak: float
    peaks: Tuple[float, float, float]
    error: str
    wall_s: float
    call_s: float
    info: Dict[str, Any]

    @property
    def ok(self) -> bool:
        """The run completed (its peak is a number)."""
        return not self.error


class RunRecord(NamedTuple):
    """One ``run()`` call: its summary, or the error it raised.

    Attributes:
        summary: ``RunResult.report`` (the typed summary), or None when the run raised.
        taubar_peaks: max_k |taubar_ik| per actuator from the columns [N m], or None.
        error: ``"ErrorType: message"``, or ``""``.
        geometry: The error is about the speed itself (configuration or kinematics),
            so no other method can run at this speed either.
        call_s: Duration of the ``run()`` call [s].
    """

    summary: Optional[Summary]
    taubar_peaks: Optional[Tuple[float, float, float]]
    error: str
    geometry: bool
    call_s: float


_NAN3 = (math.nan, math.nan, math.nan)


def case_config(base: Config, method: str, speed: float) -> Config:
    """The configuration of one run of the study.

    Args:
        base: Configuration every run starts from (the defaults in the study).
        method: ``"qp"`` or ``"global"`` (the latter with ``objective = "peak"``).
        speed: Cruise speed [m/s].

    Returns:
        ``base`` with ``trajectory.speed`` and the redundancy method replaced.

    Raises:
        ConfigError: The speed is not a finite number > 0.
    """
    red = dataclasses.replace(base.redundancy, method=method)
    if method == "global":
        red = dataclasses.replace(red, objective="peak")
    traj = dataclasses.replace(base.trajectory, speed=float(speed))
    return dataclasses.replace(base, trajectory=traj, redundancy=red)


class Runner:
    """Runs (and caches, per method and speed) the runs of the study.

    Args:
        base: Configuration every run starts from.
    """

    def __init__(self, base: Config) -> None:
        self.base = base
        self._runs: Dict[Tuple[str, float], RunRecord] = {}

    @staticmethod
    def key(speed: float) -> float:
        """Cache key of a speed [m/s]."""
        return round(float(speed), SPEED_DECIMALS)

    def has(self, method: str, speed: float) -> bool:
        """The run of ``method`` at ``speed`` is in the cache."""
        return (method, self.key(speed)) in self._runs

    def record(self, method: str, speed: float) -> RunRecord:
        """The run of ``method`` at ``speed``, from the cache or run now.

        Args:
            method: ``"qp"`` or ``"global"``.
            speed: Cruise speed [m/s].
        """
        k = (method, self.key(speed))
        if k in self._runs:
            return self._runs[k]
        # A speed the geometry refused for one method is refused for the other: no rerun.
        other = self._runs.get(("global" if method == "qp" else "qp", k[1]))
        if other is not None and other.geometry:
            rec = RunRecord(None, None, other.error, True, math.nan)
            self._runs[k] = rec
            return rec
        t0 = time.perf_counter()
        try:
            res = run(case_config(self.base, method, speed))
        except RRRError as e:
            rec = RunRecord(
                None,
                None,
                f"{type(e).__name__}: {e}",
                isinstance(e, (ConfigError, KinematicsError)),
                time.perf_counter() - t0,
            )
        else:
            call_s = time.perf_counter() - t0
            taubar = np.column_stack([res.columns[f"taubar{i}"] for i in (1, 2, 3)])
            peaks = tuple(float(v) for v in np.max(np.abs(taubar), axis=0))
            rec = RunRecord(res.report, peaks, "", False, call_s)  # type: ignore[arg-type]
        self._runs[k] = rec
        return rec

    def outcome(self, case: str, speed: float) -> Outcome:
        """Peak torque of ``case`` at ``speed``.

        Args:
            case: One of :data:`CASES`.
            speed: Cruise speed [m/s].
        """
        if case == "bare":
            rec = self.record("qp", speed)
            source = "qp"
            if rec.summary is None and not rec.geometry:
                # The per-step planner failed, not the speed: the global run has taubar too.
                alt = self.record("global", speed)
                if alt.summary is not None:
                    rec, source = alt, "global"
                else:
                    return Outcome(
                        math.nan,
                        _NAN3,
                        f"qp: {rec.error}; global: {alt.error}",
                        math.nan,
                        math.nan,
                        {},
                    )
            if rec.summary is None:
                return Outcome(math.nan, _NAN3, rec.error, math.nan, math.nan, {})
            peaks = rec.taubar_peaks
            assert peaks is not None
            return Outcome(max(peaks), peaks, "", math.nan, math.nan, {"taubar_from": source})
        rec = self.record(CASE_METHOD[case], speed)
        if rec.summary is None:
            return Outcome(math.nan, _NAN3, rec.error, math.nan, rec.call_s, {})
        s = rec.summary
        # each row's acceleration acts until the next row: the torque just before a row
        # counts as much as at it
        before = s.peak_tau if s.peak_tau_before_rows is None else s.peak_tau_before_rows
        tau1, tau2, tau3 = (float(max(a, b)) for a, b in zip(s.peak_tau, before, strict=True))
        run_peaks = (tau1, tau2, tau3)
        if s.global_ is not None:
            info = {
                "iterations": s.iterations,
                "converged": s.converged,
                "max_violation": s.max_violation,
                "stop_reason": s.global_.stop_reason,
            }
        else:
            info = {"fallbacks": s.planner.fallbacks, "solver_failures": s.planner.solver_failures}
        info["steps"] = s.steps
        return Outcome(max(run_peaks), run_peaks, "", float(s.wall_time_s), rec.call_s, info)

    def records(self) -> Dict[Tuple[str, float], RunRecord]:
        """Every run made so far, keyed by (method, speed)."""
        return dict(self._runs)

    def prefill(self, records: Mapping[Tuple[str, float], RunRecord]) -> None:
        """Add runs made elsewhere (the sweep engine's), keyed by (method, speed)."""
        for (method, speed), rec in records.items():
            self._runs[(method, self.key(speed))] = rec


def grid_record(base: Mapping[str, Any], method: str, speed: float) -> RunRecord:
    """One run of the study as a pure function of picklable data (a sweep-engine task).

    Args:
        base: ``Config.to_dict()`` of the base configuration.
        method: ``"qp"`` or ``"global"``.
        speed: Cruise speed [m/s].
    """
    from ..params import config_from_dict

    return Runner(config_from_dict(dict(base))).record(method, speed)


def passes(outcome_peak: float, tau_max: float) -> bool:
    """A speed passes a rating: the run completed and its peak is <= tau_max.

    Args:
        outcome_peak: Peak |tau| of the run [N m], NaN when it failed.
        tau_max: Actuator rating [N m].
    """
    return math.isfinite(outcome_peak) and outcome_peak <= tau_max


def max_feasible_index(peaks: Sequence[float], tau_max: float) -> int:
    """Index of the largest grid speed that passes together with every lower one.

    Args:
        peaks: Peak |tau| [N m] per grid speed, speeds ascending; NaN for a failed run.
        tau_max: Actuator rating [N m].

    Returns:
        The largest k with ``passes(peaks[j], tau_max)`` for every j <= k; -1 when the
        first grid speed fails.
    """
    k = -1
    for p in peaks:
        if not passes(p, tau_max):
            break
        k += 1
    return k


def bisect_speed(
    peak_at: Callable[[float], float], lo: float, hi: float, tau_max: float, steps: int
) -> Tuple[float, float]:
    """Bisect between a passing and a failing speed.

    Args:
        peak_at: Speed [m/s] -> peak |tau| [N m] (NaN when the run fails).
        lo: A speed that passes [m/s].
        hi: A higher speed that fails [m/s].
        tau_max: Actuator rating [N m].
        steps: Number of bisection steps (one evaluation each).

    Returns:
        The final bracket ``(lo, hi)`` [m/s]: lo passes (or is the given lo), hi fails
        (or is the given hi), ``hi - lo = (hi0 - lo0) / 2^steps``.
    """
    for _ in range(steps):
        mid = round(0.5 * (lo + hi), SPEED_DECIMALS)
        if passes(peak_at(mid), tau_max):
            lo = mid
        else:
            hi = mid
    return lo, hi


class Inversion(NamedTuple):
    """Largest speed of one case for one rating.

    Attributes:
        v_grid: Largest passing grid speed with every lower grid speed passing [m/s];
            NaN when the lowest grid speed fails.
        v_refined: Lower end of the bisection bracket [m/s] (= v_grid without bracket).
        bound: ``"below_grid"`` (no grid speed passes), ``"grid_max"`` (every grid speed
            passes) or ``""``.
        v_fail: The first failing grid speed above v_grid [m/s] (NaN if none).
        fail_reason: Why it fails (``"peak P > tau_max"`` or the run's error).
    """

    v_grid: float
    v_refined: float
    bound: str
    v_fail: float
    fail_reason: str


def invert(
    speeds: Sequence[float],
    outcomes: Sequence[Outcome],
    tau_max: float,
    refine: int = 0,
    peak_at: Optional[Callable[[float], float]] = None,
) -> Inversion:
    """Largest speed for one rating from the grid outcomes of one case.

    Args:
        speeds: Grid speeds, ascending [m/s].
        outcomes: The case's outcome per grid speed (only ``peak`` and ``error`` are used).
        tau_max: Actuator rating [N m].
        refine: Bisection steps between the last passing and the first failing speed.
        peak_at: Speed -> peak [N m] for the bisection (needed when ``refine`` > 0).

    Returns:
        The :class:`Inversion` (see the module docstring for its meaning).
    """
    if len(speeds) != len(outcomes) or len(speeds) == 0:
        raise ValueError("speeds and outcomes must be non-empty and of the same length")
    if any(b <= a for a, b in zip(speeds, speeds[1:], strict=False)):
        raise ValueError("speeds must be strictly increasing")
    peaks = [o.peak for o in outcomes]
    k = max_feasible_index(peaks, tau_max)
    n = len(speeds)
    v_fail, reason = math.nan, ""
    if k + 1 < n:
        v_fail = float(speeds[k + 1])
        o = outcomes[k + 1]
        reason = o.error if o.error else f"peak {o.peak:.4g} > {tau_max:g} N m"
    if k < 0:
        return Inversion(math.nan, math.nan, "below_grid", v_fail, reason)
    v = float(speeds[k])
    if k == n - 1:
        return Inversion(v, v, "grid_max", v_fail, reason)
    v_ref = v
    if refine > 0:
        if peak_at is None:
            raise ValueError("refine > 0 needs peak_at")
        v_ref, _ = bisect_speed(peak_at, v, v_fail, tau_max, refine)
    return Inversion(v, v_ref, "", v_fail, reason)


class StudyResult(NamedTuple):
    """Everything the study measured.

    Attributes:
        speeds: Grid speeds [m/s].
        tau_max: Ratings [N m].
        refine: Bisection steps.
        grid: Case -> outcome per grid speed.
        inversions: Case -> inversion per rating.
        evaluated: Case -> {speed: outcome} for every speed evaluated (grid and bisection).
        records: Every run, keyed by (method, speed).
    """

    speeds: List[float]
    tau_max: List[float]
    refine: int
    grid: Dict[str, List[Outcome]]
    inversions: Dict[str, List[Inversion]]
    evaluated: Dict[str, Dict[float, Outcome]]
    records: Dict[Tuple[str, float], RunRecord]


Progress = Callable[[Iterable, int, str], Iterable]


def _no_progress(iterable: Iterable, total: int, desc: str) -> Iterable:
    return iterable


def study(
    base: Config,
    speeds: Sequence[float],
    tau_max: Sequence[float],
    refine: int = 0,
    progress: Optional[Progress] = None,
    client: Any = None,
) -> StudyResult:
    """Run the study.

    Args:
        base: Configuration every run starts from (only speed and method change).
        speeds: Grid speeds, strictly increasing [m/s].
        tau_max: Actuator ratings [N m].
        refine: Bisection steps per (case, rating) with a bracket.
        progress: ``progress(iterable, total, description)`` wrapper (a progress bar).
        client: A Dask client (:func:`rrr_pin.sweep.dask_client`): the grid's runs are
            made there, one task each (:func:`grid_record`); the bisection, sequential by
            nature, runs here. None: everything here. Same numbers either way.

    Returns:
        The :class:`StudyResult`.

    Raises:
        ConfigError: Too many speeds, ratings, bisection steps or runs
            (:func:`check_counts`), or the lowest speed gives too many rows
            (:func:`check_speed_rows`); before anything runs.
    """
    check_counts(speeds, tau_max, refine)
    check_speed_rows(base, speeds)
    prog = progress or _no_progress
    runner = Runner(base)
    speeds = [float(v) for v in speeds]
    if client is not None:
        from ..sweep import _require_distributed

        as_completed = _require_distributed().as_completed
        bd = base.to_dict()
        jobs = [(m, v) for v in speeds for m in ("qp", "global")]
        futs = [client.submit(grid_record, bd, m, v, pure=False) for m, v in jobs]
        for _ in prog(as_completed(futs), len(futs), "grid runs"):
            pass
        runner.prefill(dict(zip(jobs, client.gather(futs), strict=True)))
    evaluated: Dict[str, Dict[float, Outcome]] = {c: {} for c in CASES}

    def outcome(case: str, v: float) -> Outcome:
        o = runner.outcome(case, v)
        key = Runner.key(v)
        evaluated[case][key] = o
        if case != "bare" and key not in evaluated["bare"] and runner.has("qp", v):
            # the per-step run has the bare peak too: list it in peaks.csv at no cost
            evaluated["bare"][key] = runner.outcome("bare", v)
        return o

    grid: Dict[str, List[Outcome]] = {c: [] for c in CASES}
    for v in prog(speeds, len(speeds), "speed grid"):
        for c in CASES:
            grid[c].append(outcome(c, v))
    inversions: Dict[str, List[Inversion]] = {c: [] for c in CASES}
    jobs = [(c, t) for c in CASES for t in tau_max]
    for c, t in prog(jobs, len(jobs), "bisection") if refine > 0 else jobs:

        def peak_at(v: float, c: str = c) -> float:
            return outcome(c, v).peak

        inversions[c].append(invert(speeds, grid[c], float(t), refine, peak_at))
    return StudyResult(
        speeds, [float(t) for t in tau_max], refine, grid, inversions, evaluated, runner.records()
    )


# ----------------------------------------------------------------------------- output


def _fmt_speed(v: float, bound: str = "") -> str:
    if not math.isfinite(v):
        return "-"
    return (">=" if bound == "grid_max" else "") + f"{v:.4f}"


def _fmt_peak(o: Outcome) -> str:
    return f"{o.peak:.3f}" if o.ok else "failed"


def wall_time_stats(res: StudyResult) -> Dict[str, Dict[str, float]]:
    """Median wall time of a completed run per method.

    Returns:
        ``{method: {"runs": n, "median_wall_s": ..., "median_call_s": ...}}``: ``wall`` is
        the run's ``wall_time_s`` (trajectory computation), ``call`` the whole ``run()``
        call with the model build [s]; NaN when no run of the method completed.
    """
    out: Dict[str, Dict[str, float]] = {}
    for method in ("qp", "global"):
        recs = [r for (m, _), r in res.records.items() if m == method and r.summary]
        walls = [float(r.summary.wall_time_s) for r in recs]  # type: ignore[union-attr]
        calls = [r.call_s for r in recs]
        out[method] = {
            "runs": float(len(recs)),
            "median_wall_s": statistics.median(walls) if walls else math.nan,
            "median_call_s": statistics.median(calls) if calls else math.nan,
        }
    return out


def peaks_table_text(res: StudyResult) -> str:
    """The grid table: speed, peak per case, wall times, errors (printed form)."""
    lines = [
        f"{'speed':>7s} {'steps':>6s} {'bare':>9s} {'per-step':>9s} {'global':>9s} "
        f"{'t qp':>7s} {'t glob':>7s}  notes",
        f"{'[m/s]':>7s} {'':>6s} {'[N m]':>9s} {'[N m]':>9s} {'[N m]':>9s} {'[s]':>7s} {'[s]':>7s}",
    ]
    for j, v in enumerate(res.speeds):
        o = {c: res.grid[c][j] for c in CASES}
        steps = o["per_step"].info.get("steps", o["global"].info.get("steps", ""))
        notes = []
        for c in CASES:
            if not o[c].ok:
                notes.append(f"{CASE_LABELS[c]}: {o[c].error}")
        g = o["global"]
        if g.ok and not g.info.get("converged", True):
            notes.append(f"global not converged ({g.info.get('stop_reason')})")
        if o["per_step"].ok and o["per_step"].info.get("fallbacks"):
            notes.append(f"per-step fallbacks {o['per_step'].info['fallbacks']}")
        wq, wg = o["per_step"].wall_s, g.wall_s
        lines.append(
            f"{v:7.4f} {steps!s:>6s} {_fmt_peak(o['bare']):>9s} "
            f"{_fmt_peak(o['per_step']):>9s} {_fmt_peak(g):>9s} "
            f"{wq:7.3f} {wg:7.3f}  {'; '.join(notes)}".rstrip()
        )
    return "\n".join(lines)


def speeds_table_text(res: StudyResult) -> str:
    """The inversion table: tau_max, largest speed per case (grid, refined)."""
    head = " ".join(f"{CASE_LABELS[c] + ' grid':>14s} {'refined':>8s}" for c in CASES)
    lines = [
        f"{'tau_max':>8s} {head}",
        f"{'[N m]':>8s} " + " ".join(f"{'[m/s]':>14s} {'[m/s]':>8s}" for _ in CASES),
    ]
    for i, t in enumerate(res.tau_max):
        cells = []
        for c in CASES:
            inv = res.inversions[c][i]
            cells.append(
                f"{_fmt_speed(inv.v_grid, inv.bound):>14s} "
                f"{_fmt_speed(inv.v_refined, inv.bound):>8s}"
            )
        lines.append(f"{t:8.3g} " + " ".join(cells))
    return "\n".join(lines)


def peaks_csv_text(res: StudyResult) -> str:
    """``peaks.csv``: one row per evaluated speed (grid and bisection), ascending.

    Columns: ``speed`` [m/s], ``source`` (grid / bisection), ``steps``; per case
    ``{case}_peak`` [N m] (max over actuators), ``{case}_peak1..3`` [N m], ``{case}_error``;
    for the per-step and global cases ``{case}_wall_s`` (trajectory computation) and
    ``{case}_call_s`` (whole run() call) [s]; ``global_iterations``, ``global_converged``,
    ``global_max_violation``, ``per_step_fallbacks``. Empty cells where a case was not
    evaluated at that speed (a bisection evaluates one case) or the value does not apply.
    """
    grid_keys = {Runner.key(v) for v in res.speeds}
    all_speeds = sorted(set().union(*[set(d) for d in res.evaluated.values()]))
    header = ["speed", "source", "steps"]
    for c in CASES:
        header += [f"{c}_peak"] + [f"{c}_peak{i}" for i in (1, 2, 3)]
        if c != "bare":
            header += [f"{c}_wall_s", f"{c}_call_s"]
        header += [f"{c}_error"]
    header += [
        "global_iterations",
        "global_converged",
        "global_max_violation",
        "per_step_fallbacks",
    ]
    rows = []
    for v in all_speeds:
        ev = {c: res.evaluated[c].get(v) for c in CASES}
        steps = next((o.info["steps"] for o in ev.values() if o and "steps" in o.info), "")
        row: List[object] = [v, "grid" if v in grid_keys else "bisection", steps]
        for c in CASES:
            o = ev[c]
            n = 4 + (2 if c != "bare" else 0) + 1
            if o is None:
                row += [""] * n
                continue
            row += [o.peak, *o.peaks] if o.ok else [""] * 4
            if c != "bare":
                row += [o.wall_s if o.ok else "", o.call_s if math.isfinite(o.call_s) else ""]
            row.append(o.error)
        g, p = ev["global"], ev["per_step"]
        row += (
            [g.info["iterations"], g.info["converged"], g.info["max_violation"]]
            if g is not None and g.ok
            else ["", "", ""]
        )
        row.append(p.info["fallbacks"] if p is not None and p.ok else "")
        rows.append(row)
    return csv_text(header, rows)


def speeds_csv_text(res: StudyResult) -> str:
    """``speeds.csv``: one row per rating.

    Columns: ``tau_max`` [N m]; per case ``{case}_v_grid`` and ``{case}_v_refined`` [m/s]
    (empty when no grid speed passes), ``{case}_bound`` (below_grid / grid_max / empty),
    ``{case}_v_fail`` (first failing grid speed above v_grid [m/s], empty if none) and
    ``{case}_fail_reason``; ``refine_steps``.
    """
    header = ["tau_max"]
    for c in CASES:
        header += [f"{c}_v_grid", f"{c}_v_refined", f"{c}_bound", f"{c}_v_fail", f"{c}_fail_reason"]
    header.append("refine_steps")

    def num(x: float) -> object:
        return x if math.isfinite(x) else ""

    rows = []
    for i, t in enumerate(res.tau_max):
        row: List[object] = [t]
        for c in CASES:
            inv = res.inversions[c][i]
            row += [
                num(inv.v_grid),
                num(inv.v_refined),
                inv.bound,
                num(inv.v_fail),
                inv.fail_reason,
            ]
        row.append(res.refine)
        rows.append(row)
    return csv_text(header, rows)


_COLOURS = {"bare": "tab:gray", "per_step": "tab:blue", "global": "tab:orange"}
#: Line widths: the wider lines underneath, so coinciding step lines stay visible.
_WIDTHS = {"bare": 4.0, "per_step": 2.5, "global": 1.2}


def draw_figure(res: StudyResult):
    """Speed against tau_max (left) and peak torque against speed (right).

    Returns:
        A :class:`matplotlib.figure.Figure` with an Agg canvas (no pyplot).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11.0, 4.5), layout="constrained")
    FigureCanvasAgg(fig)
    ax_v, ax_p = fig.subplots(1, 2)
    tau = np.asarray(res.tau_max, float)
    for c in CASES:
        vg = np.array([inv.v_grid for inv in res.inversions[c]], float)
        ax_v.step(
            tau,
            vg,
            where="post",
            color=_COLOURS[c],
            lw=_WIDTHS[c],
            alpha=0.85,
            label=f"{CASE_LABELS[c]} (grid)",
        )
        if res.refine > 0:
            vr = np.array([inv.v_refined for inv in res.inversions[c]], float)
            ax_v.plot(
                tau,
                vr,
                ".",
                color=_COLOURS[c],
                ms=5,
                label=f"{CASE_LABELS[c]} (bisection, {res.refine} steps)",
            )
    ax_v.set_xlabel("actuator rating τ_max [N m]")
    ax_v.set_ylabel("largest cruise speed [m/s]")
    ax_v.set_title(
        "largest speed with every |τ_i| ≤ τ_max\n(no line: below the lowest "
        f"grid speed {res.speeds[0]:g} m/s)",
        fontsize=9,
    )
    ax_v.grid(True, alpha=0.3)
    ax_v.legend(fontsize=7)
    sp = np.asarray(res.speeds, float)
    top = 0.0
    for c in CASES:
        pk = np.array([o.peak for o in res.grid[c]], float)
        ax_p.plot(sp, pk, "o-", ms=3, color=_COLOURS[c], label=CASE_LABELS[c])
        bad = ~np.isfinite(pk)
        if np.any(bad):
            ax_p.plot(
                sp[bad],
                np.zeros(int(bad.sum())),
                "x",
                color=_COLOURS[c],
                label=f"{CASE_LABELS[c]}: run failed",
            )
        if np.any(~bad):
            top = max(top, float(np.nanmax(pk)))
    if len(tau):
        ax_p.axhspan(float(tau.min()), float(tau.max()), color="0.9", zorder=0, label="τ_max range")
    ax_p.set_xlabel("cruise speed [m/s]")
    ax_p.set_ylabel("peak |τ_i| over the run [N m]")
    ax_p.set_title("peak base torque (max over actuators and rows)", fontsize=9)
    ax_p.grid(True, alpha=0.3)
    ax_p.legend(fontsize=7)
    return fig


def write_outputs(res: StudyResult, out_dir: Path, figure: bool = True) -> List[Path]:
    """Write ``peaks.csv``, ``speeds.csv`` and ``speed_vs_tau_max.png`` as one set
    (:func:`~rrr_pin.studies.write_study_files`: the earlier set is replaced whole).

    Args:
        res: The study.
        out_dir: Output directory (created if missing).
        figure: Also draw the PNG (else an earlier one is removed).

    Returns:
        The paths written.

    Raises:
        OutputError: The directory or a file cannot be written.
    """
    return write_study_files(
        out_dir,
        {"peaks.csv": peaks_csv_text(res), "speeds.csv": speeds_csv_text(res)},
        (FIGURE_NAME, lambda: draw_figure(res)) if figure else None,
        files=(*_TABLES, FIGURE_NAME),
    )


# ----------------------------------------------------------------------------- CLI


def _range_count(text: str, lo: float, hi: float, step: float, what: str) -> int:
    """Values MIN, MIN + STEP, ... <= MAX of a range, counted (not listed) and bounded.

    Raises:
        ValueError: More than :data:`MAX_GRID_VALUES` values.
    """
    span = (hi - lo) / step  # finite numbers, STEP > 0: inf only on overflow
    if not math.isfinite(span) or span + 1 > MAX_GRID_VALUES:
        count = f"{math.floor(span) + 1:,}" if math.isfinite(span) else "too many"
        raise ValueError(
            f"{text} gives {count} {what}; at most {MAX_GRID_VALUES:,}: raise STEP "
            "or narrow MIN..MAX"
        )
    return int(math.floor(span + 1e-9)) + 1


def speed_grid(text: str, base: Optional[Config] = None) -> List[float]:
    """Parse ``MIN,MAX,STEP`` [m/s] into the grid MIN, MIN + STEP, ... <= MAX.

    Args:
        text: The argument.
        base: Configuration the study runs from, for the row bound (default: the
            defaults, as the command line runs).

    Raises:
        ValueError: Not three finite numbers with 0 < MIN <= MAX and STEP > 0; more than
            :data:`MAX_GRID_VALUES` speeds; or a run at MIN would have more than
            :data:`~rrr_pin.params.MAX_ROWS` rows (:func:`check_speed_rows`).
    """
    parts = text.split(",")
    if len(parts) != 3:
        raise ValueError(f"expected MIN,MAX,STEP, got {format_value(text)}")
    lo, hi, step = (float(p) for p in parts)
    if not all(math.isfinite(x) for x in (lo, hi, step)):
        raise ValueError(f"values must be finite, got {format_value(text)}")
    if not (lo > 0 and hi >= lo and step > 0):
        raise ValueError(f"needs 0 < MIN <= MAX and STEP > 0, got {format_value(text)}")
    n = _range_count(text, lo, hi, step, "speeds")
    speeds = [round(lo + k * step, SPEED_DECIMALS) for k in range(n)]
    try:
        check_speed_rows(Config() if base is None else base, speeds)
    except ConfigError as e:
        raise ValueError(str(e).removeprefix("--speeds: ")) from None
    return speeds


def rating_list(text: str) -> List[float]:
    """Parse ``A,B,C`` or ``MIN:MAX:STEP`` [N m] into sorted distinct ratings > 0.

    Raises:
        ValueError: Not numbers, a value not finite and > 0, or more than
            :data:`MAX_GRID_VALUES` values.
    """
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise ValueError(f"expected MIN:MAX:STEP, got {format_value(text)}")
        lo, hi, step = (float(p) for p in parts)
        if not (
            math.isfinite(lo)
            and math.isfinite(hi)
            and math.isfinite(step)
            and step > 0
            and hi >= lo
        ):
            raise ValueError(f"needs MAX >= MIN and STEP > 0, got {format_value(text)}")
        n = _range_count(text, lo, hi, step, "ratings")
        values = [round(lo + k * step, 12) for k in range(n)]
    else:
        parts = text.split(",")
        if len(parts) > MAX_GRID_VALUES:
            raise ValueError(f"{len(parts):,} ratings; at most {MAX_GRID_VALUES:,}")
        values = [float(p) for p in parts if p.strip()]
    if not values:
        raise ValueError("no rating given")
    if not all(math.isfinite(v) and v > 0 for v in values):
        raise ValueError(f"ratings must be finite and > 0, got {format_value(text)}")
    return sorted(set(values))


def refine_steps(text: str) -> int:
    """Parse ``--refine N``: an integer in [0, :data:`MAX_REFINE`].

    Raises:
        ValueError: Not an integer, or outside the range.
    """
    v = int(text)
    if not 0 <= v <= MAX_REFINE:
        raise ValueError(f"must be in [0, {MAX_REFINE}] (bisection steps), got {v}")
    return v


def check_counts(speeds: Sequence[float], ratings: Sequence[float], refine: int) -> None:
    """Bound the study's size before anything runs.

    Args:
        speeds: Grid speeds [m/s].
        ratings: Actuator ratings [N m].
        refine: Bisection steps.

    Raises:
        ConfigError: More than :data:`MAX_GRID_VALUES` speeds or ratings, ``refine``
            outside [0, :data:`MAX_REFINE`], or more than :data:`MAX_RUNS` runs (2 per grid
            speed, up to 2 per rating and bisection step).
    """
    for key, values in (("--speeds", speeds), ("--tau-max", ratings)):
        if len(values) > MAX_GRID_VALUES:
            raise ConfigError(f"{len(values):,} values; at most {MAX_GRID_VALUES:,}", key=key)
    if not (isinstance(refine, int) and 0 <= refine <= MAX_REFINE):
        raise ConfigError(
            f"must be an integer in [0, {MAX_REFINE}], got {format_value(refine)}", key="--refine"
        )
    runs = 2 * len(speeds) + 2 * len(ratings) * refine
    if runs > MAX_RUNS:
        raise ConfigError(
            f"{len(speeds):,} speeds x 2 + {len(ratings):,} ratings x {refine} bisection "
            f"steps x 2 = up to {runs:,} runs; at most {MAX_RUNS:,}",
            key="--refine" if refine else "--speeds",
        )


def check_speed_rows(base: Config, speeds: Sequence[float]) -> None:
    """Refuse a grid whose low speeds give runs past the configuration's row bound
    (:data:`~rrr_pin.params.MAX_ROWS`, checked by the configuration itself), before any
    run: the lowest speeds have the most rows, so the check stops at the first that fits.
    A speed outside ``trajectory.speed``'s range is left to its run (infeasible there).

    Args:
        base: Configuration every run starts from.
        speeds: Grid speeds [m/s].

    Raises:
        ConfigError: A speed's run would have more than MAX_ROWS rows (key ``--speeds``).
    """
    for v in sorted(float(x) for x in speeds):
        try:
            dataclasses.replace(base.trajectory, speed=v)
        except ConfigError as e:
            if e.key != "trajectory.dt":  # not the row bound: the run reports it
                continue
            raise ConfigError(f"speed {format_value(v)} m/s: {e}", key="--speeds") from None
        return


def failed_cases(res: StudyResult) -> List[str]:
    """The cases with no completed run at any grid speed (their columns are only errors)."""
    return [c for c in CASES if not any(o.ok for o in res.grid[c])]


def run_command(
    speeds: Sequence[float],
    ratings: Sequence[float],
    refine: int,
    out: Path,
    figure: bool = True,
    base: Optional[Config] = None,
    progress: Optional[Progress] = None,
    client: Any = None,
) -> List[Path]:
    """The study as ``rrr-pin study torque-limit`` runs it: tables printed, files written.

    Args:
        speeds: Grid speeds [m/s] (:func:`speed_grid`).
        ratings: Actuator ratings [N m] (:func:`rating_list`).
        refine: Bisection steps.
        out: Output directory.
        figure: Also draw the PNG.
        base: Configuration every run starts from (default: the defaults).
        progress: Progress-bar wrapper.
        client: A Dask client for the grid's runs, or None.

    Returns:
        The files written.

    Raises:
        ConfigError: The study is too large (:func:`check_counts`, :func:`check_speed_rows`).
        OutputError: A file cannot be written.
        FailedCasesError: A case has no completed run at any grid speed (after the files
            are written; exit status 10).
    """
    t0 = time.perf_counter()
    res = study(base or Config(), speeds, ratings, refine, progress=progress, client=client)
    total = time.perf_counter() - t0
    print(
        "peak |tau| [N m] (max over actuators and rows) per grid speed; t qp / t glob: "
        "the run's wall_time_s [s]"
    )
    print(peaks_table_text(res))
    print()
    print(
        f"largest cruise speed with every |tau_i| <= tau_max (grid: passes with every "
        f"lower grid speed; refined: {res.refine} bisection steps; -: the lowest grid "
        f"speed fails; >=: the top of the grid passes)"
    )
    print(speeds_table_text(res))
    print()
    stats = wall_time_stats(res)
    names = {"qp": "per-step (qp; bare shares it)", "global": "global (peak)"}
    for m, s in stats.items():
        print(
            f"{names[m]}: {int(s['runs'])} runs, median wall_time_s {s['median_wall_s']:.3f} s, "
            f"median run() call {s['median_call_s']:.3f} s"
        )
    paths = write_outputs(res, Path(out), figure=figure)
    print(f"study {total:.1f} s; wrote " + ", ".join(str(p) for p in paths))
    bad = failed_cases(res)
    if bad:
        labels = ", ".join(CASE_LABELS[c] for c in bad)
        raise FailedCasesError(
            f"no run of {labels} completed at any of the {len(res.speeds)} grid speeds "
            f"(the *_error columns of {Path(out) / _TABLES[0]} say why)",
            len(bad),
            len(CASES),
        )
    return paths
