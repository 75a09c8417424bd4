"""The torque-limit study run: every case on the speed grid (here or on the sweep
engine), the inversion per case and rating (:func:`study`), and what it measured
(:class:`StudyResult`).
"""

from __future__ import annotations

from pathlib import Path
from typing import (
    Any,
    Callable,
    Dict,
    Iterable,
    List,
    NamedTuple,
    Optional,
    Sequence,
    Tuple,
    Union,
)

from ..params import Config
from . import study_record
from .torque_limit_cases import CASES, Outcome, Runner, RunRecord, grid_record
from .torque_limit_grid import check_counts, check_speed_rows
from .torque_limit_inversion import Inversion, invert

__all__ = [
    "Progress",
    "StudyResult",
    "failed_cases",
    "study",
]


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
        record: The study's ``study.json`` content
            (:func:`~rrr_pin.studies.study_record`, taken before the runs).
        actuated: The robot's actuator count (the peaks per actuator of each outcome).
    """

    speeds: List[float]
    tau_max: List[float]
    refine: int
    grid: Dict[str, List[Outcome]]
    inversions: Dict[str, List[Inversion]]
    evaluated: Dict[str, Dict[float, Outcome]]
    records: Dict[Tuple[str, float], RunRecord]
    record: Optional[Dict[str, Any]] = None
    actuated: int = 3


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
    config_path: Optional[Union[str, Path]] = None,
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
        config_path: The configuration file ``base`` was read from (recorded in
            study.json with its SHA-256), or None for the built-in configuration.

    Returns:
        The :class:`StudyResult`.

    Raises:
        ConfigError: Too many speeds, ratings, bisection steps or runs
            (:func:`check_counts`), or the lowest speed gives too many rows
            (:func:`check_speed_rows`); before anything runs.
    """
    check_counts(speeds, tau_max, refine)
    check_speed_rows(base, speeds)
    record = study_record(
        "torque-limit",
        base,
        {
            "speeds": [float(v) for v in speeds],
            "tau_max": [float(t) for t in tau_max],
            "refine": int(refine),
        },
        config_path,
    )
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
        speeds,
        [float(t) for t in tau_max],
        refine,
        grid,
        inversions,
        evaluated,
        runner.records(),
        record,
        runner.actuated,
    )


def failed_cases(res: StudyResult) -> List[str]:
    """The cases with no completed run at any grid speed (their columns are only errors)."""
    return [c for c in CASES if not any(o.ok for o in res.grid[c])]
