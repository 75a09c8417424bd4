"""The design study's grid: its five axes (``--ms``, ``--sdot-max``, ``--sddot-max``,
``--stroke``, ``--speeds``), their parsing, the designs' configurations and the bounds
checked before anything runs (:mod:`rrr_pin.studies.design`, *Bounds*).
"""

from __future__ import annotations

import copy
import itertools
import math
from typing import Any, Dict, List, Mapping, NamedTuple, Optional, Sequence

from ..errors import ConfigError, RRRError, format_value
from ..params import Config, config_from_dict
from .torque_limit_grid import MAX_GRID_VALUES, MAX_RUNS, number_list

__all__ = [
    "AXES",
    "AXIS_FLAGS",
    "AXIS_KEYS",
    "AXIS_UNITS",
    "Design",
    "MAX_DESIGNS",
    "MAX_REFINE_DESIGNS",
    "MAX_TARGET_STEPS",
    "check_design_config",
    "check_design_counts",
    "check_designs",
    "design_dict",
    "design_grid",
    "grid_values",
    "has_mass",
    "value_list",
]

#: The grid's axes, in the columns' order.
AXES = ("ms", "sdot_max", "sddot_max", "stroke", "speed")
#: The command-line flag of each axis.
AXIS_FLAGS = {
    "ms": "--ms",
    "sdot_max": "--sdot-max",
    "sddot_max": "--sddot-max",
    "stroke": "--stroke",
    "speed": "--speeds",
}
#: The configuration key each axis sets (its bound is that key's).
AXIS_KEYS = {
    "ms": "robot.ms",
    "sdot_max": "redundancy.sdot_max",
    "sddot_max": "redundancy.sddot_max",
    "stroke": "redundancy.stroke",
    "speed": "trajectory.speed",
}
#: Unit of each axis.
AXIS_UNITS = {"ms": "kg", "sdot_max": "m/s", "sddot_max": "m/s^2", "stroke": "m", "speed": "m/s"}
#: Most designs of a study's grid: two plans each (per-step and global), so
#: :data:`~rrr_pin.studies.torque_limit_grid.MAX_RUNS` runs (hours of planning).
MAX_DESIGNS = MAX_RUNS // 2
#: Most designs ``--refine`` adds (each costs the two plans of a grid design).
MAX_REFINE_DESIGNS = 1_000
#: Most re-plans of the ``--target`` search per grid speed.
MAX_TARGET_STEPS = 40


class Design(NamedTuple):
    """One design: the sliders' specification and the task's speed.

    Attributes:
        ms: Sliding mass of each slider [kg] (``robot.ms``); None for a robot without
            one (a ``urdf`` robot's masses are its file's: the axis is not varied).
        sdot_max: Slider speed limit [m/s].
        sddot_max: Slider acceleration limit [m/s^2].
        stroke: Slider travel, ``|s_i| <= stroke`` [m].
        speed: Cruise speed of the path [m/s].
    """

    ms: Optional[float]
    sdot_max: float
    sddot_max: float
    stroke: float
    speed: float


def value_list(text: str) -> List[float]:
    """Parse ``A,B,C`` or ``MIN:MAX:STEP`` into sorted distinct finite values
    (:func:`~rrr_pin.studies.torque_limit_grid.number_list`).

    Raises:
        ValueError: Not numbers, not finite, a bad range, or more than
            :data:`~rrr_pin.studies.torque_limit_grid.MAX_GRID_VALUES` values (a range
            counted before its list is made).
    """
    return number_list(text, "values", "value", False, "finite MAX >= MIN and STEP > 0")


def grid_values(
    base: Config, given: Mapping[str, Optional[Sequence[float]]]
) -> Dict[str, List[float]]:
    """Each axis's values: the given list, else the configuration's one value.

    Args:
        base: Configuration every design starts from.
        given: Axis -> its values, or None (not given).

    Returns:
        Axis -> its sorted values; ``ms`` is ``[None]`` for a robot without a sliding
        mass ``robot.ms`` (:func:`check_design_config` refuses ``--ms`` for it).
    """
    robot_ms = getattr(base.robot, "ms", None)
    default = {
        "ms": robot_ms,
        "sdot_max": base.redundancy.sdot_max,
        "sddot_max": base.redundancy.sddot_max,
        "stroke": base.stroke,
        "speed": base.trajectory.speed,
    }
    out: Dict[str, List[float]] = {}
    for axis in AXES:
        values, value = given.get(axis), default[axis]
        if values is None:
            # None only for ms: a robot without a sliding mass has no ms axis
            out[axis] = [None if value is None else float(value)]  # type: ignore[list-item]
        else:
            out[axis] = sorted({float(v) for v in values})
    return out


def check_design_counts(values: Mapping[str, Sequence[float]], refine: int = 0) -> int:
    """Bound the study's size before anything runs.

    Args:
        values: Axis -> its values.
        refine: Designs ``--refine`` adds.

    Returns:
        The grid's number of designs.

    Raises:
        ConfigError: An axis with more than ``MAX_GRID_VALUES`` values, a grid of more
            than :data:`MAX_DESIGNS` designs (grid and refinement), or ``refine`` outside
            [0, :data:`MAX_REFINE_DESIGNS`].
    """
    for axis in AXES:
        if len(values[axis]) > MAX_GRID_VALUES:
            raise ConfigError(
                f"{len(values[axis]):,} values; at most {MAX_GRID_VALUES:,}", key=AXIS_FLAGS[axis]
            )
    if not (isinstance(refine, int) and 0 <= refine <= MAX_REFINE_DESIGNS):
        raise ConfigError(
            f"must be an integer in [0, {MAX_REFINE_DESIGNS:,}] (designs added), got "
            f"{format_value(refine)}",
            key="--refine",
        )
    n = math.prod(len(values[a]) for a in AXES)
    if n + refine > MAX_DESIGNS:
        sizes = " x ".join(f"{len(values[a]):,}" for a in AXES)
        raise ConfigError(
            f"the grid has {sizes} = {n:,} designs (+ {refine:,} refined); at most "
            f"{MAX_DESIGNS:,} (2 plans each): narrow a list",
            key="--refine" if n <= MAX_DESIGNS else "--ms",
        )
    return n


def design_grid(values: Mapping[str, Sequence[float]]) -> List[Design]:
    """The grid's designs, the Cartesian product of the axes (the last, speed, fastest)."""
    return [Design(*p) for p in itertools.product(*(values[a] for a in AXES))]


def has_mass(base: Config) -> bool:
    """Whether the configuration's robot has a sliding mass ``robot.ms`` to vary (the
    3-RRR and the five-bar; a ``urdf`` robot's masses are its file's)."""
    ms = getattr(base.robot, "ms", None)
    return isinstance(ms, (int, float)) and not isinstance(ms, bool)


def check_design_config(
    base: Config, what: str, given: Optional[Mapping[str, Optional[Sequence[float]]]] = None
) -> None:
    """Refuse a robot the design study cannot plan: one whose mechanism gives no effort
    polynomials (no global method); and ``--ms`` for a robot without a sliding mass
    ``robot.ms`` (such a robot runs over the other four axes).

    Args:
        base: The configuration.
        what: The command, named in the message.
        given: Axis -> its values, or None (not given); None: nothing given.

    Raises:
        ConfigError: Key ``robot.kind``, or ``--ms`` (exit status 2).
    """
    from ..mechanism import Mechanism

    mech = base.mechanism
    if type(mech).effort_polynomials is Mechanism.effort_polynomials:
        raise ConfigError(
            f"{what} plans every design with the global method, which robot kind "
            f"{format_value(base.kind)} does not have (its mechanism gives no effort "
            "polynomials)",
            key="robot.kind",
        )
    if given is not None and given.get("ms") is not None and not has_mass(base):
        raise ConfigError(
            f"robot kind {format_value(base.kind)} has no sliding mass robot.ms to vary: "
            f"its masses are its model file's (leave --ms out: {what} then varies "
            "sdot_max, sddot_max, stroke and speed)",
            key="--ms",
        )


def design_dict(base: Mapping[str, Any], d: Design, method: str) -> Dict[str, Any]:
    """``Config.to_dict()`` of one design's plan.

    Args:
        base: ``Config.to_dict()`` of the configuration every design starts from.
        d: The design.
        method: ``"qp"`` (the per-step plan) or ``"global"`` (objective ``peak``).

    Returns:
        ``base`` with ``robot.ms`` (unless ``d.ms`` is None), ``redundancy.sdot_max``,
        ``sddot_max``, ``stroke``, ``trajectory.speed`` set, the method set and the
        baseline ``none`` (the bare robot's torques are the baseline's).
    """
    out = copy.deepcopy(dict(base))
    if d.ms is not None:
        out["robot"] = {**out["robot"], "ms": float(d.ms)}
    out["trajectory"] = {**out["trajectory"], "speed": float(d.speed)}
    red = {
        **out["redundancy"],
        "sdot_max": float(d.sdot_max),
        "sddot_max": float(d.sddot_max),
        "stroke": float(d.stroke),
        "method": method,
        "baseline": "none",
    }
    if method == "global":
        red["objective"] = "peak"
    out["redundancy"] = red
    return out


def check_designs(base: Mapping[str, Any], designs: Sequence[Design]) -> None:
    """Validate every design's configuration before anything runs.

    Raises:
        ConfigError: A design the configuration refuses, naming it (exit status 2).
    """
    for d in designs:
        try:
            config_from_dict(design_dict(base, d, "global"))
        except RRRError as e:
            shown = ", ".join(
                f"{a} {format_value(v)}" for a, v in zip(AXES, d, strict=True) if v is not None
            )
            raise ConfigError(f"design ({shown}): {e}") from None
