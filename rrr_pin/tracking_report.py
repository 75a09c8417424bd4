"""Tracking a run: its plan and both robots' references rebuilt (:func:`prepare_tracking`,
after checking the run's taubar columns, :func:`check_taubar`), both robots simulated and
measured (:func:`run_robot`), the result (:class:`TrackingReport`) of :func:`track` and
:func:`track_run`.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Dict, Mapping, NamedTuple, Optional, Tuple, Union

import numpy as np

from .errors import ConfigError, InputFileError, ValidationError, format_value
from .params import Config
from .provenance import RunInputs, check_sources, read_run
from .simulation import DEFAULT_SUBSTEPS, PlannedMotion, Schedule, build_schedule
from .tracking_metrics import PlannedPath, TrackingMetrics, metrics, planned_path
from .tracking_params import TrackingParams, check_gains
from .tracking_plant import BaselineRobot, Plant
from .tracking_sim import Reference, TrackingResult, _references, simulate_tracking

__all__ = [
    "TAUBAR_TOL",
    "TrackingReport",
    "TrackingSetup",
    "check_taubar",
    "prepare_tracking",
    "run_robot",
    "track",
    "track_run",
]

#: Tolerance of the check that the run's taubar columns are the baseline's inverse
#: dynamics (same arithmetic on the same numbers: round-off only) [N m, relative to
#: max(1, |taubar|)].
TAUBAR_TOL = 1e-9


def check_taubar(
    plan: PlannedMotion,
    columns: Mapping[str, Any],
    baseline: Any,
    path: str = "trajectory.csv",
) -> float:
    """The run's taubar columns must be the baseline's inverse dynamics at the rows.

    Args:
        plan: The planned motion.
        columns: The run's columns.
        baseline: The baseline robot: its ``kind`` and ``torques(pose, twist, acc)``
            [N m] (a :class:`~rrr_pin.tracking_plant.BaselineRobot`, or the 3-RRR's
            :class:`~rrr_pin.robots.three_rrr.dynamics.Baseline`).
        path: Name of the columns' file, for messages.

    Returns:
        The largest difference [N m].

    Raises:
        InputFileError: A row differs by more than :data:`TAUBAR_TOL` (naming the row).
    """
    n_base = plan.tau.shape[1]
    taubar = np.column_stack(
        [np.asarray(columns[f"taubar{i}"], float) for i in range(1, n_base + 1)]
    )
    worst = 0.0
    for k in range(plan.n_rows):
        tb = baseline.torques(plan.pose[k], plan.twist[k], plan.acc[k])
        err = float(np.max(np.abs(tb - taubar[k])))
        worst = max(worst, err)
        if err > TAUBAR_TOL * max(1.0, float(np.max(np.abs(taubar[k])))):
            raise InputFileError(
                "taubar differs from the inverse dynamics of baseline "
                f"{format_value(baseline.kind)} by "
                f"{err:.3g} N m (t = {plan.t[k]:.6g} s): wrong configuration?",
                path=path,
                row=k + 1,
            )
    return worst


class TrackingReport(NamedTuple):
    """Both robots tracked under one controller and limit.

    Attributes:
        params: Gains and limits.
        baseline: Baseline kind (``"none"`` or ``"locked"``).
        sched: The substeps (and the planned pose on them).
        run_t: The run's row times (N,) [s].
        with_masses, baseline_result: The simulations.
        with_masses_metrics, baseline_metrics: Their errors.
        lambda_start: Actuated-space inertia of each robot at the start (for the record).
        taubar_check: Largest |taubar - baseline inverse dynamics| over the rows [N m].
        wall_time_s: References plus both integrations [s].
        path_method: How the path errors were measured (:meth:`PlannedPath.describe`).
        inputs: Digests of the run folder's files tracked (:func:`track_run`), written
            into tracking.json and checked again before the files are swapped in; None
            for columns given directly.
        task_names: The robot's task coordinates (tracking.csv's pose columns).
    """

    params: TrackingParams
    baseline: str
    sched: Schedule
    run_t: np.ndarray
    with_masses: TrackingResult
    baseline_result: TrackingResult
    with_masses_metrics: TrackingMetrics
    baseline_metrics: TrackingMetrics
    lambda_start: Dict[str, np.ndarray]
    taubar_check: float
    wall_time_s: float
    path_method: str = ""
    inputs: Optional[RunInputs] = None
    task_names: Tuple[str, ...] = ("x", "y", "phi")


class TrackingSetup(NamedTuple):
    """Everything about a run that does not depend on the gains and limits.

    Attributes:
        plan: The planned motion.
        sched: The substeps and the plan's feedforward on them.
        plants: Robot label (``"with_masses"``, ``"baseline"``) -> its plant.
        refs: Robot label -> its references on ``sched``.
        baseline: Baseline kind.
        path: The planned geometric path.
        taubar_check: Largest |taubar - baseline inverse dynamics| over the rows [N m].
        build_time_s: Wall time of the setup [s].
    """

    plan: PlannedMotion
    sched: Schedule
    plants: Dict[str, Plant]
    refs: Dict[str, Reference]
    baseline: str
    path: PlannedPath
    taubar_check: float
    build_time_s: float


def prepare_tracking(
    config: Config,
    columns: Mapping[str, Any],
    substeps: int = DEFAULT_SUBSTEPS,
    source: str = "trajectory.csv",
) -> TrackingSetup:
    """Rebuild a run's plan and both robots' references (shared by every rating).

    Args:
        config: The run's configuration.
        columns: The run's columns (the result contract).
        substeps: RK4 substeps per dt.
        source: Name of the columns' file, for messages.

    Raises:
        InputFileError: The columns are not the plan of the configuration.
        ConfigError: The run's robot has no sliding mass.
        MechanismError: The robot has no replay tree (of its baseline).
    """
    t_start = time.perf_counter()
    ms = getattr(config.robot, "ms", None)
    if ms is not None and not ms > 0.0:
        raise ConfigError(
            "tracking needs the run's robot to carry sliding masses, got ms = "
            f"{format_value(ms)} kg",
            key="robot.ms",
        )
    try:
        plan = PlannedMotion(config, columns)
    except ValidationError as e:
        raise InputFileError(str(e), path=source) from e
    kind = config.redundancy.baseline
    baseline = BaselineRobot(kind, plan.robot.baseline_replay_tree(kind))
    plant_m = Plant(plan.replay, lock_sliders=False)
    plant_b = Plant(baseline.tree, lock_sliders=True)
    taubar_err = check_taubar(plan, columns, baseline, source)
    sched = build_schedule(plan, substeps, "planned")
    ref_m, ref_b = _references(plan, sched, plant_m, plant_b, baseline)
    return TrackingSetup(
        plan,
        sched,
        {"with_masses": plant_m, "baseline": plant_b},
        {"with_masses": ref_m, "baseline": ref_b},
        baseline.kind,
        planned_path(plan),
        taubar_err,
        time.perf_counter() - t_start,
    )


def run_robot(
    setup: TrackingSetup, params: TrackingParams, robot: str
) -> Tuple[TrackingResult, TrackingMetrics]:
    """Simulate one robot of a setup under ``params`` and measure its errors.

    Args:
        setup: From :func:`prepare_tracking` (same ``substeps`` as ``params``).
        params: Gains and limits.
        robot: ``"with_masses"`` or ``"baseline"``.

    Raises:
        ValueError: ``params.substeps`` differs from the setup's.
    """
    if int(params.substeps) != int(setup.sched.substeps):
        raise ValueError(
            f"params.substeps = {params.substeps} but the setup was built with "
            f"{setup.sched.substeps}"
        )
    res = simulate_tracking(setup.plants[robot], setup.refs[robot], setup.sched, params, robot)
    return res, metrics(res, setup.sched, setup.path, params.tau_max)


def track(
    config: Config,
    columns: Mapping[str, Any],
    params: TrackingParams,
    source: str = "trajectory.csv",
) -> TrackingReport:
    """Track a run's plan with both robots under the saturated controller.

    Args:
        config: The run's configuration.
        columns: The run's columns (the result contract).
        params: Gains and limits.
        source: Name of the columns' file, for messages.

    Raises:
        InputFileError: The columns are not the plan of the configuration.
        ConfigError: The run's robot has no sliding mass.
    """
    t_start = time.perf_counter()
    check_gains(params, config.trajectory.dt)  # before the set-up's seconds
    setup = prepare_tracking(config, columns, params.substeps, source)
    res_m, met_m = run_robot(setup, params, "with_masses")
    res_b, met_b = run_robot(setup, params, "baseline")
    lam = {
        k: setup.plants[k].actuated_inertia(setup.refs[k].x0, setup.refs[k].xd0)
        for k in ("with_masses", "baseline")
    }
    return TrackingReport(
        params,
        setup.baseline,
        setup.sched,
        setup.plan.t,
        res_m,
        res_b,
        met_m,
        met_b,
        lam,
        setup.taubar_check,
        time.perf_counter() - t_start,
        setup.path.describe(),
        task_names=tuple(setup.plan.robot.task_names),
    )


def track_run(
    run_dir: Union[str, Path],
    params: TrackingParams,
    config_path: Optional[Union[str, Path]] = None,
) -> TrackingReport:
    """:func:`track` on a run folder (trajectory.csv and summary.json, or a TOML file).

    The report records the digests of trajectory.csv and summary.json
    (:func:`~rrr_pin.provenance.read_run`).

    Raises:
        InputFileError: Missing or malformed files, or the run's motion file or DXF
            drawing changed since the run (exit status 6).
        OutputError: The folder changed while it was read (exit status 7).
    """
    cfg, columns, inputs = read_run(run_dir, config_path)
    check_sources(run_dir, cfg)
    rep = track(cfg, columns, params, str(Path(run_dir) / "trajectory.csv"))
    return rep._replace(inputs=inputs)
