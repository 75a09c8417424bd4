"""``rrr-pin validate``: replay a run folder in Pinocchio and MuJoCo and judge the result.

Reads ``RUN_DIR/trajectory.csv`` and the configuration (``RUN_DIR/summary.json``'s
``"parameters"``, or a TOML file), rebuilds the planned motion
(:class:`~rrr_pin.simulation.PlannedMotion`), checks the forward dynamics row by row
(:func:`~rrr_pin.simulation.pointwise_check`), forward-simulates with both engines on one
shared input schedule, and writes ``RUN_DIR/validation.json`` atomically::

    {"run_dir": ..., "passed": true,
     "pointwise": {"max_acceleration_error": ..., "tolerance": ...},
     "pinocchio": {"max_position_error_m": ..., "max_orientation_error_rad": ...,
                   "max_constraint_violation_m": ..., "wall_time_s": ...,
                   "tolerances": {...}, "passed": true, "settings": {...}, ...},
     "mujoco": {...}}

An engine past one of its tolerances (:data:`~rrr_pin.simulation.PINOCCHIO_TOLERANCES`,
:data:`~rrr_pin.mujoco_model.MUJOCO_TOLERANCES`) makes the report fail; the command then
exits with :class:`~rrr_pin.simulation.ValidationError`'s status (9) after writing it.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Dict, List, NamedTuple, Optional, Sequence, Tuple, Union

from .errors import ConfigError, InputFileError
from .params import Config, config_from_dict, load_config
from .simulation import (DEFAULT_SUBSTEPS, PINOCCHIO_TOLERANCES, PlannedMotion,
                         SimulationResult, Tolerances, ValidationError, build_schedule,
                         pointwise_check, simulate_pinocchio)

__all__ = [
    "ENGINES",
    "EngineReport",
    "POINTWISE_TOLERANCE",
    "ValidationReport",
    "format_table",
    "load_run",
    "raise_if_failed",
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
        failures: Every failure message (pointwise and engines).
    """

    run_dir: Optional[Path]
    pointwise_error: float
    engines: Dict[str, EngineReport]
    failures: List[str]

    @property
    def passed(self) -> bool:
        """Whether everything is within tolerance."""
        return not self.failures


def load_run(run_dir: Union[str, Path], config_path: Optional[Union[str, Path]] = None
             ) -> Tuple[Config, Dict[str, Any]]:
    """The configuration and the columns of a run folder.

    Args:
        run_dir: Folder with ``trajectory.csv`` (and ``summary.json``).
        config_path: TOML configuration to use instead of ``summary.json``'s parameters.

    Raises:
        InputFileError: Missing or malformed trajectory.csv or summary.json.
        ConfigError: Bad configuration.
    """
    from .figures import read_trajectory_csv

    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise InputFileError("run folder not found", path=str(run_dir))
    columns = read_trajectory_csv(run_dir / "trajectory.csv")
    if config_path is not None:
        return load_config(config_path), columns
    sp = run_dir / "summary.json"
    try:
        summary = json.loads(sp.read_text(encoding="utf-8"))
    except FileNotFoundError as e:
        raise InputFileError("summary.json not found (or pass --config)", path=str(sp)) from e
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise InputFileError(f"cannot read summary.json ({e})", path=str(sp)) from e
    if not isinstance(summary, dict) or not isinstance(summary.get("parameters"), dict):
        raise InputFileError("summary.json has no \"parameters\" table (or pass --config)",
                             path=str(sp))
    return config_from_dict(summary["parameters"], source=str(sp)), columns


def _judge(res: SimulationResult, tol: Tolerances) -> List[str]:
    m = res.metrics()
    out = []
    for key, limit, unit in (("max_position_error_m", tol.position_m, "m"),
                             ("max_orientation_error_rad", tol.orientation_rad, "rad"),
                             ("max_constraint_violation_m", tol.constraint_m, "m")):
        if not m[key] <= limit:  # NaN fails too
            out.append(f"{res.engine}: {key} = {m[key]:.3g} {unit} > tolerance {limit:.3g} {unit}")
    return out


def validate_run(run_dir: Optional[Union[str, Path]], config: Optional[Config] = None,
                 columns: Optional[Dict[str, Any]] = None,
                 engines: Sequence[str] = ENGINES, substeps: int = DEFAULT_SUBSTEPS
                 ) -> ValidationReport:
    """Replay a run with the engines and judge it against the tolerances.

    Args:
        run_dir: The run folder (read when ``config`` or ``columns`` is omitted; may be
            None when both are given).
        config: The run's configuration (default: from the folder).
        columns: The run's columns (default: from the folder).
        engines: Subset of :data:`ENGINES`.
        substeps: Integration steps per dt (both engines).

    Raises:
        MissingExtraError: ``"mujoco"`` asked for and not installed.
        ValidationError: The folder is not the plan of its configuration.
        InputFileError, ConfigError: Unreadable folder.
    """
    if not (isinstance(substeps, int) and substeps >= 1):
        raise ConfigError(f"must be an integer >= 1, got {substeps!r}", key="substeps")
    bad = [e for e in engines if e not in ENGINES]
    if bad or not engines:
        raise ValueError(f"engines must be a non-empty subset of {ENGINES}, got {engines!r}")
    if "mujoco" in engines:  # fail before the long part
        from .mujoco_model import import_mujoco

        import_mujoco()
    if config is None or columns is None:
        if run_dir is None:
            raise ValueError("validate_run needs run_dir, or both config and columns")
        cfg, cols = load_run(run_dir)
        config = cfg if config is None else config
        columns = cols if columns is None else columns
    plan = PlannedMotion(config, columns)
    pw = pointwise_check(plan)
    failures = []
    if not pw.max_error <= POINTWISE_TOLERANCE:
        failures.append(f"pointwise: forward-dynamics acceleration error {pw.max_error:.3g} > "
                        f"tolerance {POINTWISE_TOLERANCE:.3g}")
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
    return ValidationReport(None if run_dir is None else Path(run_dir), pw.max_error, reports,
                            failures)


def report_dict(report: ValidationReport) -> Dict[str, Any]:
    """The validation.json content."""
    out: Dict[str, Any] = {
        "run_dir": None if report.run_dir is None else str(report.run_dir),
        "passed": report.passed,
        "failures": list(report.failures),
        "pointwise": {"max_acceleration_error": report.pointwise_error,
                      "tolerance": POINTWISE_TOLERANCE},
    }
    for name, er in report.engines.items():
        entry: Dict[str, Any] = dict(er.result.metrics())
        entry["wall_time_s"] = er.result.wall_time_s
        entry["tolerances"] = {"position_m": er.tolerances.position_m,
                               "orientation_rad": er.tolerances.orientation_rad,
                               "constraint_m": er.tolerances.constraint_m}
        entry["passed"] = er.passed
        entry["settings"] = er.result.settings
        out[name] = entry
    return out


def format_table(report: ValidationReport) -> str:
    """A text table of the engines' errors and wall times."""
    lines = [f"{'engine':<10} {'max pos err [m]':>16} {'max orient err [rad]':>21} "
             f"{'max loop viol [m]':>18} {'wall [s]':>9}  verdict"]
    for name, er in report.engines.items():
        m = er.result.metrics()
        lines.append(f"{name:<10} {m['max_position_error_m']:16.3e} "
                     f"{m['max_orientation_error_rad']:21.3e} "
                     f"{m['max_constraint_violation_m']:18.3e} {er.result.wall_time_s:9.3f}  "
                     f"{'ok' if er.passed else 'FAIL'}")
        t = er.tolerances
        lines.append(f"{'  tol':<10} {t.position_m:16.1e} {t.orientation_rad:21.1e} "
                     f"{t.constraint_m:18.1e}")
    lines.append(f"pointwise forward-dynamics check: max |a_fd - a_plan| = "
                 f"{report.pointwise_error:.3e} (tolerance {POINTWISE_TOLERANCE:.0e})")
    return "\n".join(lines)


def write_report(report: ValidationReport, path: Optional[Union[str, Path]] = None) -> Path:
    """Write validation.json (default ``run_dir/validation.json``) atomically.

    Raises:
        OutputError: The file cannot be written.
    """
    from .results import atomic_write_text

    if path is None and report.run_dir is None:
        raise ValueError("write_report needs a path when the report has no run_dir")
    p = Path(path) if path is not None else Path(report.run_dir) / "validation.json"
    atomic_write_text(p, json.dumps(report_dict(report), indent=2) + "\n")
    return p


def raise_if_failed(report: ValidationReport) -> None:
    """Raise :class:`ValidationError` naming the first failure (and how many more)."""
    if report.failures:
        more = len(report.failures) - 1
        raise ValidationError(report.failures[0] + (f" (and {more} more)" if more else ""))
