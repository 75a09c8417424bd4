"""One design of the design study, evaluated: the bare, held, per-step and global peak
torques, the cut, the sensitivities and the limit that binds (:func:`evaluate`), a pure
function of picklable data (a task of the sweep engine's workers); the table's columns
(:func:`columns`) and its rows read back (:func:`parse_row`).
"""

from __future__ import annotations

import math
import time
from typing import Any, Dict, List, Mapping, Optional, Sequence

import numpy as np

from ..errors import RRRError
from ..params import Config, config_from_dict
from ..sweep_spec import case_hash, file_digest, input_files, inputs_key
from .design_grid import AXES, Design, design_dict

__all__ = [
    "BINDING_ELASTICITY",
    "CASES",
    "LIMIT_AXES",
    "SENS_KEYS",
    "STATUS_OK",
    "TEXT_COLUMNS",
    "columns",
    "design_key",
    "evaluate",
    "evaluate_chunk",
    "held_peaks",
    "parse_row",
]

#: The four robots of each design, in the columns' order.
CASES = ("bare", "held", "perstep", "global")
#: The sensitivities' columns, ``sens_<key>`` (d global peak / d key).
SENS_KEYS = ("sdot_max", "sddot_max", "stroke", "ms")
#: The limits of the sliders (the axes a ``binding`` limit is one of).
LIMIT_AXES = ("sdot_max", "sddot_max", "stroke")
#: The least |d peak / d limit| x limit / peak of a limit that binds: 1 % more of it
#: lowers the peak by 0.01 % or more. The plans' elasticities fall in two groups (the
#: paper's 1,000-design box: 1e-7 to 1e-3, a limit touched on a few rows at the edge of
#: an optimum it barely moves, and 0.01 to 0.5, a limit that sets the peak); below the
#: bound a limit is not what a designer should pay for.
BINDING_ELASTICITY = 0.01
#: ``status`` of a design whose plans all completed.
STATUS_OK = "ok"
#: Columns that hold text (the others are numbers; empty cell: none).
TEXT_COLUMNS = ("design", "binding", "converged", "source", "status", "inputs_sha256")


def columns(n_actuated: int) -> List[str]:
    """design.csv's header for a robot with ``n_actuated`` actuators."""
    out = ["design", *AXES]
    for case in CASES:
        out += [f"{case}_peak_tau{i + 1}" for i in range(n_actuated)]
    out += ["bare_peak", "held_peak", "perstep_peak", "global_peak"]
    out += ["cut_percent", "perstep_cut_percent", "held_cut_percent"]
    out += [f"sens_{k}" for k in SENS_KEYS]
    out += ["binding", "converged", "iterations", "perstep_wall_s", "global_wall_s"]
    out += ["source", "status", "inputs_sha256"]
    return out


def design_key(base: Mapping[str, Any], d: Design) -> str:
    """The design's ``inputs_sha256``: the SHA-256 of its global plan's configuration and
    of the bytes of every file it names (:func:`rrr_pin.sweep_spec.inputs_key`); a row of
    an earlier table with this key is this design's result."""
    cfg = design_dict(base, d, "global")
    return inputs_key(cfg, {k: file_digest(p) for k, p in input_files(cfg).items()})


def _one_line(e: BaseException) -> str:
    text = " ".join(str(e).split())
    return f"{type(e).__name__}: {text}" if text else type(e).__name__


def _run_peaks(report: Any) -> np.ndarray:
    """Per-actuator peak |tau_i| of a run [N m]: at the rows and just before them (row
    k's acceleration acts until t_k+1)."""
    at = np.asarray(report.peak_tau, float)
    before = report.peak_tau_before_rows
    return at if before is None else np.maximum(at, np.asarray(before, float))


def held_peaks(config: Config) -> np.ndarray:
    """Per-actuator peak |tau_i| [N m] of the held robot along the configuration's path:
    the mechanism's own ``locked`` baseline, its masses present and held still (at s = 0
    on the 3-RRR and the five-bar; at each internal joint's ``home`` value on a ``urdf``
    robot, 0 when the home does not name it), over the path's time grid (after it the
    robot is at rest, its in-plane torques zero: gravity is normal to the plane)."""
    from ..mechanism import task_motion
    from ..trajectory import from_params

    robot = config.mechanism
    traj = from_params(config.trajectory, robot=robot, check=False)
    samples = traj.sample_grid()
    rows = robot.rows(samples.t, *task_motion(robot, samples), "locked")
    return np.max(np.abs(np.asarray(rows.taubar, float)), axis=0)


def _cut(peak: float, bare: float) -> float:
    return 100.0 * (1.0 - peak / bare) if bare > 0 and math.isfinite(peak) else math.nan


def _binding(row: Mapping[str, Any], d: Design, peak: float) -> str:
    """The limit whose next unit is worth most relative to its size: the largest
    |d peak / d limit| x limit / peak (the peak's change in percent per percent of the
    limit, unit-free) among the limits at least :data:`BINDING_ELASTICITY`; ``none`` when
    no limit binds (the mass and the path set the peak); empty when not converged."""
    got = [row.get(f"sens_{k}") for k in LIMIT_AXES]
    if any(v is None or not math.isfinite(v) for v in got):
        return ""
    sens = {k: float(v) for k, v in zip(LIMIT_AXES, got, strict=True) if v is not None}
    elastic = {
        k: e for k, v in sens.items() if (e := abs(v) * getattr(d, k) / peak) >= BINDING_ELASTICITY
    }
    if not elastic:
        return "none"
    return max(elastic, key=lambda k: elastic[k])


def evaluate(
    base: Mapping[str, Any], d: Design, n_actuated: int, source: str = "grid"
) -> Dict[str, Any]:
    """One design's row: its global peak plan, its per-step plan, the bare and held robots.

    It never raises for a failing design: ``status`` is then the first error's one-line
    message (``global: ...``, ``per-step: ...``, ``held: ...``) and the numbers it could
    not compute are None (the other plans' still given).

    Args:
        base: ``Config.to_dict()`` of the configuration every design starts from.
        d: The design.
        n_actuated: The robot's actuators.
        source: How the design came (``grid``, ``refine``, ``target``).

    Returns:
        Column -> value (:func:`columns`; floats, None for none).
    """
    from ..run import run

    glob_dict = design_dict(base, d, "global")
    row: Dict[str, Any] = {c: None for c in columns(n_actuated)}
    row.update(zip(AXES, (None if v is None else float(v) for v in d), strict=True))
    row["design"] = case_hash(glob_dict)
    row["source"] = source
    errors: List[str] = []
    peaks: Dict[str, Optional[np.ndarray]] = dict.fromkeys(CASES)
    try:
        cfg = config_from_dict(glob_dict)
        t0 = time.perf_counter()
        res = run(cfg)
        row["global_wall_s"] = time.perf_counter() - t0
        rep = res.report
        peaks["global"] = _run_peaks(rep)
        peaks["bare"] = np.asarray(rep.peak_taubar, float)  # baseline none: no mass
        row["converged"] = str(bool(rep.converged)).lower()
        row["iterations"] = float(rep.iterations) if rep.iterations is not None else None
        sens = rep.global_.sensitivity if rep.global_ is not None else None
        for k in SENS_KEYS:
            v = None if sens is None else sens.get(k)
            row[f"sens_{k}"] = None if v is None else float(v)
    except RRRError as e:
        errors.append(f"global: {_one_line(e)}")
    try:
        qp = config_from_dict(design_dict(base, d, "qp"))
        t0 = time.perf_counter()
        rep = run(qp).report
        row["perstep_wall_s"] = time.perf_counter() - t0
        peaks["perstep"] = _run_peaks(rep)
        peaks["bare"] = np.asarray(rep.peak_taubar, float)
    except RRRError as e:
        errors.append(f"per-step: {_one_line(e)}")
    try:
        peaks["held"] = held_peaks(config_from_dict(glob_dict))
    except RRRError as e:
        errors.append(f"held: {_one_line(e)}")
    for case, p in peaks.items():
        if p is not None:
            for i in range(n_actuated):
                row[f"{case}_peak_tau{i + 1}"] = float(p[i])
            row[f"{case}_peak"] = float(np.max(p))
    bare = row["bare_peak"]
    if bare is not None:
        for case, col in (("global", "cut_percent"), ("perstep", "perstep_cut_percent")):
            if row[f"{case}_peak"] is not None:
                row[col] = _cut(row[f"{case}_peak"], bare)
        if row["held_peak"] is not None:
            row["held_cut_percent"] = _cut(row["held_peak"], bare)
    if row["global_peak"] is not None:
        row["binding"] = _binding(row, d, row["global_peak"])
    row["status"] = errors[0] if errors else STATUS_OK
    files = {k: file_digest(p) for k, p in input_files(glob_dict).items()}
    row["inputs_sha256"] = inputs_key(glob_dict, files)
    return row


def evaluate_chunk(
    base: Mapping[str, Any], designs: Sequence[Design], n_actuated: int, source: str
) -> List[Dict[str, Any]]:
    """:func:`evaluate` on a chunk of designs, in order (one sweep-engine task)."""
    return [evaluate(base, d, n_actuated, source) for d in designs]


def parse_row(cells: Mapping[str, str]) -> Dict[str, Any]:
    """A row of design.csv read back: numbers as floats (an empty cell: None), the
    text columns as they are.

    Raises:
        ValueError: A number column that is not a number.
    """
    out: Dict[str, Any] = {}
    for k, v in cells.items():
        if k in TEXT_COLUMNS:
            out[k] = v
        else:
            out[k] = None if v == "" else float(v)
    return out
