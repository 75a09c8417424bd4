"""``rrr-pin study design``: which slider specification cuts the peak torque, and by how much.

A design is a slider specification, the sliding mass ``ms`` [kg] and the limits
``sdot_max`` [m/s], ``sddot_max`` [m/s^2] and ``stroke`` [m], with the path's cruise speed
[m/s]; the grid is the Cartesian product of ``--ms``, ``--sdot-max``, ``--sddot-max``,
``--stroke`` and ``--speeds`` (each ``A,B,C`` or ``MIN:MAX:STEP``; an axis not given
takes the configuration's value), everything else the configuration's (``--config``: the
robot and the path; any robot kind whose mechanism has the global method: the 3-RRR, the
five-bar, a ``urdf`` robot). A robot without a sliding mass ``robot.ms`` (a ``urdf``
robot: its masses are its file's) has no ms axis: ``--ms`` is refused for it (exit status
2), its designs' ``ms`` and ``sens_ms`` are empty, ``--target`` shrinks the other three
axes and design.png has no ms panel. Each design is planned twice, with the global peak plan
(``method = "global"``, ``objective = "peak"``) and the per-step plan (``method = "qp"``,
the configuration's lambda), both with the baseline ``none``, and gives four peaks per
actuator i, the largest |tau_i| over the rows [N m]:

- ``bare``: the robot without sliding masses (the baseline ``none``'s taubar);
- ``held``: the masses present, held still (the mechanism's ``locked`` baseline's torques
  along the same path, over the path's time grid: at s = 0 on the 3-RRR and the five-bar,
  at each internal joint's ``home`` value on a ``urdf`` robot);
- ``perstep`` and ``global``: the plans' tau, at the rows and just before each row (row
  k's slider acceleration acts until t_k+1: summary.json's ``peak_tau`` and
  ``peak_tau_before_rows``, the larger of the two).

The peak of a case is the largest over its actuators; the cut is
``cut_percent = 100 (1 - global peak / bare peak)`` at the design's speed (positive: the
plan lowers the peak motor torque of the bare robot), ``perstep_cut_percent`` and
``held_cut_percent`` likewise. ``sens_<k>`` is summary.json's ``global.sensitivity``:
d global peak objective / d k for ``sdot_max`` [N m/(m/s)], ``sddot_max``
[N m/(m/s^2)], ``stroke`` [N m/m] (each <= 0, exactly 0 for a limit no row reaches) and
``ms`` [N m/kg], read off the converged plan (none when it did not converge): the worth
of the next unit of each. ``binding`` is the limit whose next unit is worth most relative
to its size, the largest |sens_k| x k / global peak (the peak's change in percent per
percent of the limit, unit-free), among the limits with a nonzero sensitivity; ``none``
when no limit is reached.

``--refine N``: after the grid, the midpoints of the N pairs of neighbouring grid designs
(one axis, one step apart) whose cuts differ most, pairs whose designs both planned and
whose cuts differ, by decreasing difference; one round, at most
:data:`~rrr_pin.studies.design_grid.MAX_REFINE_DESIGNS`.

``--target PEAK`` [N m]: at each grid speed, the smallest slider specification whose
global peak is <= PEAK (size: the sum over ms, sdot_max, sddot_max and stroke of the value
over the grid's largest value of that axis). The search starts from the smallest design
evaluated (grid and refined) that reaches PEAK with a converged plan, and walks: each
step shrinks one axis, the one removing most size per unit of peak the sensitivities
predict it adds (an axis predicted to add none first, by half its value), by 90 % of the
slack PEAK - peak at that rate (at most half the value); the design is planned again and
taken when its plan converged with a global peak <= PEAK, else the step is halved (3
times, then the axis is frozen), at most
:data:`~rrr_pin.studies.design_grid.MAX_TARGET_STEPS` plans per speed. The result is a
design verified by its own plan; no design reaching PEAK on the grid is reported as
unreachable, with the lowest global peak found.

Outputs in ``--out DIR``, one set (:func:`rrr_pin.studies.write_study_files`):
``design.csv`` (one row per design: the grid's, the refined, the target search's),
``design.md`` (the best designs and the limit that binds in each; the target's result),
``design.png`` (the cut against each parameter with several values, the Pareto fronts of
the global peak against ms and sdot_max, sdot_max alone without a mass) and
``study.json``. The designs run on the sweep engine
(:mod:`~rrr_pin.studies.design_engine`: ``--workers N`` or ``--scheduler ADDRESS``, chunks
of designs per task, resumable from ``DIR/design_checkpoint.csv``).

Bounds, checked before anything runs (exit status 2): each list at most
:data:`~rrr_pin.studies.torque_limit_grid.MAX_GRID_VALUES` values, each value within its
configuration key's bound, the grid at most :data:`~rrr_pin.studies.design_grid.MAX_DESIGNS`
designs with the refined ones, every design a valid configuration. No design planned:
exit status 10 after the files are written.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Dict, List, Mapping, NamedTuple, Optional, Sequence, Union

from ..bounds import BOUNDS
from ..errors import FailedCasesError
from ..params import Config
from ..results import folder_lock
from . import check_study_folder, study_record, write_study_files
from .design_cases import STATUS_OK
from .design_engine import CHECKPOINT_NAME, CSV_NAME, DesignEngine, Progress
from .design_grid import (
    AXES,
    AXIS_KEYS,
    Design,
    check_design_config,
    check_design_counts,
    check_designs,
    design_grid,
    grid_values,
)
from .design_output import (
    FIGURE_NAME,
    MD_NAME,
    design_csv_text,
    design_md_text,
    draw_figure,
)
from .design_search import TargetResult, refine_designs, target_search

__all__ = [
    "COMMAND",
    "DesignStudy",
    "run_command",
    "study_design",
    "write_outputs",
]

#: The command, named in messages.
COMMAND = "rrr-pin study design"


class DesignStudy(NamedTuple):
    """Everything the study computed.

    Attributes:
        kind: The robot kind.
        values: Axis -> its grid values.
        header: design.csv's columns.
        rows: Every design's row (grid, refined, target search), in that order.
        refine: ``--refine``; ``refined`` the designs it added.
        refined: Designs the refinement added.
        targets: The target search's result per grid speed (empty without ``--target``).
        record: The study's ``study.json`` content.
        ran: Designs planned now; ``kept`` those taken from an earlier table.
        kept: Designs kept from an earlier table (status ok, same inputs).
    """

    kind: str
    values: Dict[str, List[float]]
    header: List[str]
    rows: List[Dict[str, Any]]
    refine: int
    refined: int
    targets: List[TargetResult]
    record: Dict[str, Any]
    ran: int
    kept: int


def study_design(
    base: Config,
    given: Mapping[str, Optional[Sequence[float]]],
    out: Union[str, Path],
    *,
    refine: int = 0,
    target: Optional[float] = None,
    client: Any = None,
    progress: Optional[Progress] = None,
    config_path: Optional[Union[str, Path]] = None,
) -> DesignStudy:
    """Plan the grid's designs (and the refinement's, and the target search's).

    Args:
        base: Configuration every design starts from.
        given: Axis (:data:`~rrr_pin.studies.design_grid.AXES`) -> its values, or None
            for the configuration's value.
        out: The output folder (its checkpoint and earlier table are resumed from).
        refine: Designs to add between the grid's neighbours.
        target: Peak to reach [N m], or None.
        client: A Dask client, or None (every design planned here).
        progress: ``progress(iterable, total, description)`` wrapper.
        config_path: The configuration file ``base`` was read from, or None.

    Raises:
        ConfigError: A robot without the global method, ``ms`` values given for a robot
            without a sliding mass, a grid past its bounds or a design the configuration
            refuses (before anything runs).
        OutputError: ``out`` holds another study's record, or cannot be written.
    """
    check_design_config(base, COMMAND, given)
    values = grid_values(base, given)
    check_design_counts(values, refine)
    designs = design_grid(values)
    bd = base.to_dict()
    check_designs(bd, designs)
    check_study_folder(out, "design")
    # a robot without a sliding mass has no ms axis: null, not [null]
    options: Dict[str, Any] = {a: None if None in values[a] else list(values[a]) for a in AXES}
    options.update(refine=int(refine), target=None if target is None else float(target))
    record = study_record("design", base, options, config_path)
    n = base.mechanism.sizes.actuated
    found: List[Dict[str, Any]] = []
    targets: List[TargetResult] = []
    with folder_lock(out, str(out), create=True):
        engine = DesignEngine(bd, n, Path(out), client, progress)
        grid_rows = engine.plan(designs, "grid")
        found += grid_rows
        by_design: Dict[Design, Dict[str, Any]] = dict(zip(designs, grid_rows, strict=True))
        added = refine_designs(values, by_design, refine) if refine else []
        if added:
            ref_rows = engine.plan(added, "refine")
            found += ref_rows
            by_design.update(zip(added, ref_rows, strict=True))
        if target is not None:
            lower = {a: BOUNDS[AXIS_KEYS[a]].lo for a in AXES}

            def plan_one(d: Design) -> Dict[str, Any]:
                row = engine.plan([d], "target")[0]
                found.append(row)
                by_design[d] = row
                return row

            for v in values["speed"]:
                targets.append(target_search(float(target), v, by_design, values, lower, plan_one))
    rows = list({str(r["inputs_sha256"]): r for r in found}.values())
    return DesignStudy(
        base.kind,
        values,
        engine.header,
        rows,
        int(refine),
        len(added),
        targets,
        record,
        engine.ran,
        engine.kept,
    )


def write_outputs(res: DesignStudy, out: Path, figure: bool = True) -> List[Path]:
    """Write the study's set (design.csv, design.md, study.json, design.png) into ``out``
    as one update; the checkpoint goes with the earlier set."""
    tables = {
        CSV_NAME: design_csv_text(res.header, res.rows),
        MD_NAME: design_md_text(res.rows, res.kind, res.refine, res.refined, res.targets),
    }
    fig = (FIGURE_NAME, lambda: draw_figure(res.rows, res.values)) if figure else None
    return write_study_files(
        Path(out), tables, fig, files=(FIGURE_NAME, CHECKPOINT_NAME), record=res.record
    )


def run_command(
    base: Config,
    given: Mapping[str, Optional[Sequence[float]]],
    out: Path,
    *,
    refine: int = 0,
    target: Optional[float] = None,
    figure: bool = True,
    client: Any = None,
    progress: Optional[Progress] = None,
    config_path: Optional[Path] = None,
) -> List[Path]:
    """The study as ``rrr-pin study design`` runs it: planned, summarised, written.

    Raises:
        FailedCasesError: No design planned (after the files are written; status 10).
    """
    t0 = time.perf_counter()
    res = study_design(
        base,
        given,
        out,
        refine=refine,
        target=target,
        client=client,
        progress=progress,
        config_path=config_path,
    )
    wall = time.perf_counter() - t0
    print(design_md_text(res.rows, res.kind, res.refine, res.refined, res.targets), end="")
    paths = write_outputs(res, Path(out), figure=figure)
    print(
        f"\n{len(res.rows)} designs ({res.ran} planned now, {res.kept} kept from an earlier "
        f"table) in {wall:.1f} s; wrote " + ", ".join(str(p) for p in paths)
    )
    failed = [r for r in res.rows if r.get("status") != STATUS_OK]
    if len(failed) == len(res.rows):
        raise FailedCasesError(
            f"no design planned (the status column of {Path(out) / CSV_NAME} says why)",
            len(failed),
            len(res.rows),
        )
    return paths
