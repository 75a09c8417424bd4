"""The torque-limit study's cases (bare, per-step, global) at one speed: the configuration
of a run (:func:`case_config`), the runs made and cached per method and speed
(:class:`Runner`, :class:`RunRecord`) and a case's peak torque (:class:`Outcome`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import (
    Any,
    Dict,
    Mapping,
    NamedTuple,
    Optional,
    Tuple,
)

import numpy as np

from ..errors import ConfigError, KinematicsError, RRRError
from ..params import Config
from ..run import run
from ..summary import Summary
from .torque_limit_grid import SPEED_DECIMALS

__all__ = [
    "CASES",
    "CASE_LABELS",
    "CASE_METHOD",
    "Outcome",
    "RunRecord",
    "Runner",
    "case_config",
    "grid_record",
]


#: The cases, in output order.
CASES = ("bare", "per_step", "global")
#: Names of the cases in printed tables and figures.
CASE_LABELS = {"bare": "bare", "per_step": "per-step", "global": "global"}
#: run() method behind each case (bare: the taubar columns of the per-step run).
CASE_METHOD = {"bare": "qp", "per_step": "qp", "global": "global"}


class Outcome(NamedTuple):
    """One case at one speed.

    Attributes:
        peak: max over actuators and rows of |tau_i| [N m]; NaN when the run failed.
        peaks: Per-actuator peak |tau_i| [N m], one per actuator of the robot (NaN when
            failed).
        error: ``"ErrorType: message"`` when the run failed, else ``""``.
        wall_s: ``summary.wall_time_s`` of the run (trajectory computation) [s]; NaN
            for bare (it shares the per-step run) and failed runs.
        call_s: Whole ``run()`` call, model build included [s]; NaN like ``wall_s``.
        info: Extra facts (global: iterations, converged, max_violation; per-step:
            fallbacks, solver_failures; bare: which run gave taubar).
    """

    peak: float
    peaks: Tuple[float, ...]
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
    taubar_peaks: Optional[Tuple[float, ...]]
    error: str
    geometry: bool
    call_s: float


#: The failed peaks of a 3-RRR (a Runner's are one NaN per actuator of its robot).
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
        #: The robot's actuator count: the peaks per actuator.
        self.actuated = base.mechanism.sizes.actuated
        self._nan: Tuple[float, ...] = (math.nan,) * self.actuated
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
            act = range(1, self.actuated + 1)
            taubar = np.column_stack([res.columns[f"taubar{i}"] for i in act])
            peaks = tuple(float(v) for v in np.max(np.abs(taubar), axis=0))
            rec = RunRecord(res.report, peaks, "", False, call_s)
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
                        self._nan,
                        f"qp: {rec.error}; global: {alt.error}",
                        math.nan,
                        math.nan,
                        {},
                    )
            if rec.summary is None:
                return Outcome(math.nan, self._nan, rec.error, math.nan, math.nan, {})
            peaks = rec.taubar_peaks
            assert peaks is not None
            return Outcome(max(peaks), peaks, "", math.nan, math.nan, {"taubar_from": source})
        rec = self.record(CASE_METHOD[case], speed)
        if rec.summary is None:
            return Outcome(math.nan, self._nan, rec.error, math.nan, rec.call_s, {})
        s = rec.summary
        # each row's acceleration acts until the next row: the torque just before a row
        # counts as much as at it
        before = s.peak_tau if s.peak_tau_before_rows is None else s.peak_tau_before_rows
        run_peaks = tuple(float(max(a, b)) for a, b in zip(s.peak_tau, before, strict=True))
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
