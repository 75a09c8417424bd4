"""``rrr-pin validate``: replay a run folder in Pinocchio and MuJoCo and judge the result.

Reads ``RUN_DIR/trajectory.csv`` and the configuration (``RUN_DIR/summary.json``'s
``"parameters"``, or a TOML file), recomputes every column it can from each row's own
state (:func:`check_columns`: theta, beta, taubar, tau, f), rebuilds the planned motion
(:class:`~rrr_pin.simulation.PlannedMotion`), checks the forward dynamics row by row
(:func:`~rrr_pin.simulation.pointwise_check`), forward-simulates with both engines on one
shared input schedule, and writes ``RUN_DIR/validation.json`` atomically::

    {"run_dir": ..., "passed": true,
     "pointwise": {"max_acceleration_error": ..., "tolerance": ...},
     "columns": {"passed": true, "checked": ["theta1", ...], "max_error": {...},
                 "worst_row": {...}, "tolerance": {...}, ...},
     "pinocchio": {"max_position_error_m": ..., "max_orientation_error_rad": ...,
                   "max_constraint_violation_m": ..., "wall_time_s": ...,
                   "tolerances": {...}, "passed": true, "settings": {...}, ...},
     "mujoco": {...}}

An engine past one of its tolerances (:data:`~rrr_pin.simulation.PINOCCHIO_TOLERANCES`,
:data:`~rrr_pin.mujoco_model.MUJOCO_TOLERANCES`) makes the report fail; the command then
exits with :class:`~rrr_pin.errors.ValidationError`'s status (9) after writing it.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Dict, List, NamedTuple, Optional, Sequence, Tuple, Union

from . import robots
from .errors import ConfigError, format_value
from .params import Config
from .provenance import RunInputs, check_sources, run_inputs
from .run_folder import load_run
from .simulation import (
    DEFAULT_SUBSTEPS,
    PINOCCHIO_TOLERANCES,
    PlannedMotion,
    SimulationResult,
    Tolerances,
    ValidationError,
    build_schedule,
    pointwise_check,
    simulate_pinocchio,
)

__all__ = [
    "ANGLE_TOLERANCE",
    "ColumnCheck",
    "EFFORT_RTOL",
    "ENGINES",
    "EngineReport",
    "POINTWISE_TOLERANCE",
    "RECOMPUTED_COLUMNS",
    "ValidationReport",
    "check_columns",
    "format_table",
    "load_run",
    "raise_if_failed",
    "recomputed_columns",
    "report_dict",
    "validate_run",
    "write_report",
]

#: Engines, in report order.
ENGINES = ("pinocchio", "mujoco")
#: Largest accepted |a_fd - a_planned| of the pointwise check [m/s^2, rad/s^2]: round-off
#: (KKT condition number ~1e3-1e4 times accelerations of O(10) times machine epsilon).
POINTWISE_TOLERANCE = 1e-9


class EngineReport(NamedTuple):
    """One engine's verdict.

    Attributes:
        result: The simulation compared with the plan.
        tolerances: The tolerances applied.
        failures: One message per metric past its tolerance (empty if passed).
    """

    result: SimulationResult
    tolerances: Tolerances
    failures: List[str]

    @property
    def passed(self) -> bool:
        """Whether every metric is within its tolerance."""
        return not self.failures


class ValidationReport(NamedTuple):
    """The verdict on a run folder.

    Attributes:
        run_dir: The folder.
        pointwise_error: Largest pointwise forward-dynamics acceleration error.
        engines: Engine name -> its report, in :data:`ENGINES` order.
        failures: Every failure message (recomputed columns, pointwise and engines).
        columns: The recomputed columns (:func:`check_columns`).
        trajectory_sha256: Digest of the trajectory.csv judged (None when the columns
            were given), checked again before validation.json is written beside it.
        summary_sha256: Digest of the summary.json beside it (None: none), checked too.
    """

    run_dir: Optional[Path]
    pointwise_error: float
    engines: Dict[str, EngineReport]
    failures: List[str]
    columns: Optional[ColumnCheck] = None
    trajectory_sha256: Optional[str] = None
    summary_sha256: Optional[str] = None

    @property
    def passed(self) -> bool:
        """Whether everything is within tolerance."""
        return not self.failures


#: Columns recomputed from each row's own state by :func:`check_columns`, in check order,
#: of the default robot (the 3-RRR's; any robot's: :func:`recomputed_columns`): computed
#: from its mechanism at each access by the module's ``__getattr__``, declared without a
#: value so that type checkers know it.
RECOMPUTED_COLUMNS: Tuple[str, ...]


def __getattr__(name: str) -> Any:
    # the old name: the default robot's columns, computed at each access
    if name == "RECOMPUTED_COLUMNS":
        return recomputed_columns(robots.mechanism(robots.DEFAULT_KIND))
    raise AttributeError(f"module '{__name__}' has no attribute '{name}'")


def __dir__() -> List[str]:
    # the names __getattr__ serves are the module's too (dir, completion)
    return sorted(set(globals()) | set(("RECOMPUTED_COLUMNS",)))


#: Tolerance of the recomputed angles theta, beta [rad]. The run wrote what the same
#: inverse kinematics gave for the same (round-trip written) pose, so only libm round-off
#: (~1e-15 rad) separates them; 1e-9 rad leaves a wide margin and catches any edit
#: (1 mrad is 1e6 times larger).
ANGLE_TOLERANCE = 1e-9
#: Relative tolerance of the recomputed efforts taubar, tau [N m] and f [N], times the
#: column's peak magnitude (at least 1 N m or 1 N). The run's efforts come from the
#: same closed-loop model through other but exact routes (the QP's affine form
#: tau0 + B sdd, the global method's linearisation at its iterate): measured on the paper
#: run at most 6.3e-16 (qp), 0 (slsqp), 3.4e-15 (global) relative; a 1e-9 relative bound
#: catches a tampered value (10 % is 1e8 times larger) with no false alarm.
EFFORT_RTOL = 1e-9


def recomputed_columns(robot: Any) -> Tuple[str, ...]:
    """The columns :func:`check_columns` recomputes for a mechanism, in check order: its
    joint columns (:meth:`~rrr_pin.mechanism.Mechanism.joint_column_names`), then
    ``taubar``, ``tau`` per actuator and ``f`` per slider (the default robot's, the
    3-RRR's: :data:`RECOMPUTED_COLUMNS`)."""
    n_act, n_int = robot.sizes.actuated, robot.sizes.internal
    return (
        *robot.joint_column_names(),
        *(f"{p}{i}" for p in ("taubar", "tau") for i in range(1, n_act + 1)),
        *(f"f{i}" for i in range(1, n_int + 1)),
    )


class ColumnCheck(NamedTuple):
    """The columns a run derives from its state, recomputed row by row.

    The joint columns (theta, beta) from the inverse kinematics of the row's task pose;
    taubar from the run's baseline (``redundancy.baseline``) at the row's task motion;
    tau and f from the inverse dynamics of the row's task motion and slider state (s,
    sd, sdd of the CSV), by the mechanism's
    :meth:`~rrr_pin.mechanism.Mechanism.recompute_columns` (the 3-RRR's row by row on
    its per-call Pinocchio model, another route than the run's polynomials; by default
    the mechanism's own ``state_rows`` and ``efforts``, the run's model at each row
    alone).

    Attributes:
        max_error: Column -> largest |CSV - recomputed| [rad, N m or N].
        worst_row: Column -> 1-based row of that largest error.
        tolerance: Column -> its tolerance.
        failures: One message per column past its tolerance (or a row that cannot be
            recomputed), naming the column, the row and its time.
        checked: The columns recomputed, in order (:func:`recomputed_columns` of the
            run's mechanism).
        joints: Those of them that are joint columns (the mechanism's
            :meth:`~rrr_pin.mechanism.Mechanism.joint_column_names`, judged by
            :data:`ANGLE_TOLERANCE`).
    """

    max_error: Dict[str, float]
    worst_row: Dict[str, int]
    tolerance: Dict[str, float]
    failures: List[str]
    checked: Tuple[str, ...]
    joints: Tuple[str, ...]

    @property
    def passed(self) -> bool:
        """Whether every recomputed column is within its tolerance."""
        return not self.failures


def check_columns(config: Config, columns: Dict[str, Any]) -> ColumnCheck:
    """Recompute theta, beta, taubar, tau and f of every row and compare (see
    :class:`ColumnCheck`).

    Args:
        config: The run's configuration.
        columns: The run's columns (trajectory.csv read by
            :func:`rrr_pin.figures.read_trajectory_csv`).

    Returns:
        The comparison; it never raises for a bad row (the row is a failure).
    """
    import numpy as np

    mech = config.mechanism
    checked = recomputed_columns(mech)
    joints = tuple(mech.joint_column_names())
    task = tuple(mech.task_names)
    n_int = mech.sizes.internal

    def cols(*names: str) -> np.ndarray:
        return np.column_stack([np.asarray(columns[c], float) for c in names])

    t = np.asarray(columns["t"], float)
    pose, twist, acc = cols(*task), cols(*(c + "d" for c in task)), cols(*(c + "dd" for c in task))
    s, sd, sdd = (cols(*(f"{p}{i}" for i in range(1, n_int + 1))) for p in ("s", "sd", "sdd"))
    failures: List[str] = []
    got, why = mech.recompute_columns(t, pose, twist, acc, s, sd, sdd, config.redundancy.baseline)
    if why is not None:
        failures.append(f"columns: {why}")
    max_error: Dict[str, float] = {}
    worst_row: Dict[str, int] = {}
    tolerance: Dict[str, float] = {}
    if not failures:
        for j, c in enumerate(checked):
            mine = np.asarray(columns[c], float)
            if c in joints:
                tol, unit = ANGLE_TOLERANCE, "rad"
                err = np.abs(mine - got[:, j])
            else:
                scale = max(1.0, float(np.max(np.abs(got[:, j]))))
                tol, unit = EFFORT_RTOL * scale, "N" if c.startswith("f") else "N m"
                err = np.abs(mine - got[:, j])
            err = np.where(np.isnan(err), np.inf, err)  # a NaN cell fails
            k = int(np.argmax(err))
            max_error[c], worst_row[c], tolerance[c] = float(err[k]), k + 1, tol
            if not err[k] <= tol:
                what = (
                    "inverse kinematics"
                    if c in joints
                    else {
                        "taubar": f"baseline ({config.redundancy.baseline})",
                        "tau": "inverse dynamics",
                        "f": "inverse dynamics",
                    }[c.rstrip("0123456789")]
                )
                failures.append(
                    f"columns: {c} row {k + 1} (t = {t[k]:.6g} s) is "
                    f"{format_value(float(mine[k]))} {unit}, the {what} of the row's state "
                    f"gives {format_value(float(got[k, j]))} {unit} (error "
                    f"{float(err[k]):.3g} > tolerance {tol:.3g} {unit})"
                )
    return ColumnCheck(max_error, worst_row, tolerance, failures, checked, joints)


def _judge(res: SimulationResult, tol: Tolerances) -> List[str]:
    m = res.metrics()
    out = []
    for key, limit, unit in (
        ("max_position_error_m", tol.position_m, "m"),
        ("max_orientation_error_rad", tol.orientation_rad, "rad"),
        ("max_constraint_violation_m", tol.constraint_m, "m"),
    ):
        value = m[key]
        if value is None and key == "max_orientation_error_rad":
            continue  # a task without an orientation (null in validation.json)
        if not (value is not None and value <= limit):  # NaN fails too
            out.append(f"{res.engine}: {key} = {value:.3g} {unit} > tolerance {limit:.3g} {unit}")
    return out


def validate_run(
    run_dir: Optional[Union[str, Path]],
    config: Optional[Config] = None,
    columns: Optional[Dict[str, Any]] = None,
    engines: Sequence[str] = ENGINES,
    substeps: int = DEFAULT_SUBSTEPS,
    inputs: Optional[RunInputs] = None,
) -> ValidationReport:
    """Replay a run with the engines and judge it against the tolerances.

    Args:
        run_dir: The run folder (read when ``config`` or ``columns`` is omitted; may be
            None when both are given).
        config: The run's configuration (default: from the folder).
        columns: The run's columns (default: from the folder).
        engines: Subset of :data:`ENGINES`.
        substeps: Integration steps per dt (both engines).
        inputs: Digests of the folder's files as ``config`` and ``columns`` were read
            (:func:`~rrr_pin.provenance.read_run`); default: taken now.

    Raises:
        MissingExtraError: ``"mujoco"`` asked for and not installed.
        ValidationError: The folder is not the plan of its configuration.
        InputFileError: Unreadable folder, or the run's motion file or DXF drawing
            changed since the run (:func:`~rrr_pin.provenance.check_sources`).
        ConfigError: Bad configuration, or a robot without sliding masses (``ms = 0``:
            the replay drives the sliders, which then have no inertia).
    """
    if not (isinstance(substeps, int) and substeps >= 1):
        raise ConfigError(f"must be an integer >= 1, got {format_value(substeps)}", key="substeps")
    bad = [e for e in engines if e not in ENGINES]
    if bad or not engines:
        raise ValueError(
            f"engines must be a non-empty subset of {ENGINES}, got {format_value(engines)}"
        )
    if "mujoco" in engines:  # fail before the long part
        from .mujoco_model import import_mujoco

        import_mujoco()
    if inputs is None and run_dir is not None:
        inputs = run_inputs(run_dir)
    if config is None or columns is None:
        if run_dir is None:
            raise ValueError("validate_run needs run_dir, or both config and columns")
        cfg, cols = load_run(run_dir)
        config = cfg if config is None else config
        columns = cols if columns is None else columns
    ms = getattr(config.robot, "ms", None)
    if ms is not None and not ms > 0.0:
        raise ConfigError(
            f"validate replays the sliders' motion through forward dynamics and needs "
            f"sliding masses, got ms = {format_value(ms)} kg (a run with "
            "ms = 0 is the bare manipulator: its tau equals taubar)",
            key="robot.ms",
        )
    if run_dir is not None:
        check_sources(run_dir, config)
    cc = check_columns(config, columns)
    failures = list(cc.failures)
    plan = PlannedMotion(config, columns)
    pw = pointwise_check(plan)
    if not pw.max_error <= POINTWISE_TOLERANCE:
        failures.append(
            f"pointwise: forward-dynamics acceleration error {pw.max_error:.3g} > "
            f"tolerance {POINTWISE_TOLERANCE:.3g}"
        )
    sched = build_schedule(plan, substeps, "planned")
    reports: Dict[str, EngineReport] = {}
    for name in ENGINES:
        if name not in engines:
            continue
        if name == "pinocchio":
            res, tol = simulate_pinocchio(plan, schedule=sched), PINOCCHIO_TOLERANCES
        else:
            from .mujoco_model import MUJOCO_TOLERANCES, simulate_mujoco

            res, tol = simulate_mujoco(plan, schedule=sched), MUJOCO_TOLERANCES
        f = _judge(res, tol)
        reports[name] = EngineReport(res, tol, f)
        failures += f
    return ValidationReport(
        None if run_dir is None else Path(run_dir),
        pw.max_error,
        reports,
        failures,
        cc,
        None if inputs is None else inputs.trajectory_sha256,
        None if inputs is None else inputs.summary_sha256,
    )


def report_dict(report: ValidationReport) -> Dict[str, Any]:
    """The validation.json content."""
    out: Dict[str, Any] = {
        "run_dir": None if report.run_dir is None else str(report.run_dir),
        "trajectory_csv_sha256": report.trajectory_sha256,
        "summary_json_sha256": report.summary_sha256,
        "passed": report.passed,
        "failures": list(report.failures),
        "pointwise": {
            "max_acceleration_error": report.pointwise_error,
            "tolerance": POINTWISE_TOLERANCE,
        },
    }
    cc = report.columns
    if cc is not None:
        out["columns"] = {
            "passed": cc.passed,
            "checked": list(cc.checked),
            "max_error": cc.max_error,
            "worst_row": cc.worst_row,
            "tolerance": cc.tolerance,
            "angle_tolerance_rad": ANGLE_TOLERANCE,
            "effort_rtol": EFFORT_RTOL,
        }
    for name, er in report.engines.items():
        entry: Dict[str, Any] = dict(er.result.metrics())
        entry["wall_time_s"] = er.result.wall_time_s
        entry["tolerances"] = {
            "position_m": er.tolerances.position_m,
            "orientation_rad": er.tolerances.orientation_rad,
            "constraint_m": er.tolerances.constraint_m,
        }
        entry["passed"] = er.passed
        entry["settings"] = er.result.settings
        out[name] = entry
    return out


def format_table(report: ValidationReport) -> str:
    """A text table of the engines' errors and wall times."""
    lines = [
        f"{'engine':<10} {'max pos err [m]':>16} {'max orient err [rad]':>21} "
        f"{'max loop viol [m]':>18} {'wall [s]':>9}  verdict"
    ]
    for name, er in report.engines.items():
        m = er.result.metrics()
        orient = m["max_orientation_error_rad"]
        orient_text = f"{orient:21.3e}" if orient is not None else f"{'n/a':>21}"
        lines.append(
            f"{name:<10} {m['max_position_error_m']:16.3e} "
            f"{orient_text} "
            f"{m['max_constraint_violation_m']:18.3e} {er.result.wall_time_s:9.3f}  "
            f"{'ok' if er.passed else 'FAIL'}"
        )
        t = er.tolerances
        lines.append(
            f"{'  tol':<10} {t.position_m:16.1e} {t.orientation_rad:21.1e} {t.constraint_m:18.1e}"
        )
    cc = report.columns
    if cc is not None and cc.max_error:
        ang = max(v for c, v in cc.max_error.items() if c in cc.joints)
        eff = max(
            v / cc.tolerance[c] * EFFORT_RTOL for c, v in cc.max_error.items() if c not in cc.joints
        )
        # the 3-RRR's and the five-bar's joint columns are theta, beta; a URDF's q_<joint>
        generic = any(c.startswith("q_") for c in cc.joints)
        joints = "q_<joint>" if generic else "theta, beta"
        what, unit = ("max joint error", "rad or m") if generic else ("max angle error", "rad")
        lines.append(
            f"recomputed columns ({joints}, taubar, tau, f): {what} "
            f"{ang:.3e} {unit} (tolerance {ANGLE_TOLERANCE:.0e}), max relative effort "
            f"error {eff:.3e} (tolerance {EFFORT_RTOL:.0e})  "
            f"{'ok' if cc.passed else 'FAIL'}"
        )
    elif cc is not None:
        lines.append("recomputed columns: FAIL (" + cc.failures[0] + ")")
    lines.append(
        f"pointwise forward-dynamics check: max |a_fd - a_plan| = "
        f"{report.pointwise_error:.3e} (tolerance {POINTWISE_TOLERANCE:.0e})"
    )
    return "\n".join(lines)


def write_report(report: ValidationReport, path: Optional[Union[str, Path]] = None) -> Path:
    """Write validation.json (default ``run_dir/validation.json``) atomically.

    Raises:
        OutputError: The file cannot be written.
    """
    from .errors import OutputError
    from .results import atomic_write_text, folder_lock

    if path is None and report.run_dir is None:
        raise ValueError("write_report needs a path when the report has no run_dir")
    text = json.dumps(report_dict(report), indent=2) + "\n"
    if path is not None:
        p = Path(path)
        atomic_write_text(p, text)
        return p
    assert report.run_dir is not None  # path is None here, so run_dir is set (checked above)
    run_dir = Path(report.run_dir)
    p = run_dir / "validation.json"
    # With the result folder's lock (rrr-pin run takes it to swap a new result in), and
    # only if trajectory.csv is still the one judged: never a verdict beside another run.
    # One file, so its rename is already all-or-nothing: a folder_update would only add
    # linking the run's files into a copy of the folder (track's set is three files, so
    # it needs one).
    with folder_lock(run_dir):
        now = run_inputs(run_dir)
        if report.trajectory_sha256 is not None and (
            now.trajectory_sha256 != report.trajectory_sha256
            or (report.summary_sha256 is not None and now.summary_sha256 != report.summary_sha256)
        ):
            raise OutputError(
                f"{run_dir}/trajectory.csv or summary.json changed while it was validated "
                "(another run wrote there); validation.json not written"
            )
        atomic_write_text(p, text)
    return p


def raise_if_failed(report: ValidationReport) -> None:
    """Raise :class:`ValidationError` naming the first failure (and how many more)."""
    if report.failures:
        more = len(report.failures) - 1
        raise ValidationError(report.failures[0] + (f" (and {more} more)" if more else ""))
