"""Bounds of the configuration's numbers: the sane range of every key, the row bound of a
run, and the one check of a number against its range.

The lowest module of the configuration: it knows no table, so the readers of the files a
configuration names (:mod:`rrr_pin.motion_csv`) can use the bounds below
:mod:`rrr_pin.params`, which re-exports every name here.
"""

from __future__ import annotations

import math
from typing import Any, Dict, Mapping, NamedTuple, Optional, Tuple

from .errors import ConfigError, format_value

__all__ = [
    "BOUNDS",
    "Bound",
    "MAX_CORNERS",
    "MAX_ROWS",
    "check_number",
    "fill_defaults",
    "filled",
    "working_mode_signs",
]

#: Most corners of a polygon path (and waypoints of a waypoint path).
MAX_CORNERS = 10_000


def filled(value: Optional[float], name: str) -> float:
    """A parameter dataclass's optional number that its ``__post_init__`` has filled in
    (an inertia defaulted from the masses and lengths), typed as a float.

    Args:
        value: The field's value.
        name: ``Class.field``, named if it is still None.
    """
    if value is None:  # pragma: no cover - every __post_init__ fills each None in
        raise AssertionError(f"{name} was not filled in")
    return value


def fill_defaults(obj: Any, defaults: Mapping[str, float]) -> None:
    """Set a frozen parameter dataclass's optional numbers in its ``__post_init__``: each
    field of ``defaults`` that is None gets its default, every one becomes a float.

    Args:
        obj: The dataclass instance (frozen: set through ``object.__setattr__``).
        defaults: Field name -> its default (e.g. an inertia from a mass and a length).
    """
    for key, default in defaults.items():
        value = getattr(obj, key)
        object.__setattr__(obj, key, float(default if value is None else value))


#: How many legs a ``working_mode`` has, in the words of its message.
_LEG_COUNT_WORDS = {2: "two", 3: "three"}


def working_mode_signs(value: Any, legs: int, key: str = "robot.working_mode") -> Tuple[int, ...]:
    """A mechanism's per-leg branch signs, checked: ``legs`` values each +1 or -1.

    Args:
        value: The configured signs (a tuple or list).
        legs: How many legs the mechanism has.
        key: The configuration key named in the message.

    Returns:
        The signs as a tuple of ints.

    Raises:
        ConfigError: Not a tuple or list of ``legs`` values each +1 or -1 (a bool is
            refused: ``True == 1``).
    """
    if (
        not isinstance(value, (tuple, list))
        or len(value) != legs
        or any(isinstance(w, bool) or w not in (1, -1) for w in value)
    ):
        count = _LEG_COUNT_WORDS.get(legs, str(legs))
        raise ConfigError(f"must be {count} values each +1 or -1, got {_fmt(value)}", key=key)
    return tuple(int(w) for w in value)


def _fmt(value: Any) -> str:
    """A value as it reads in a message (plain numbers, never numpy reprs)."""
    return format_value(value)


class Bound(NamedTuple):
    """Sane range of a configuration number.

    Attributes:
        lo: Smallest accepted value.
        hi: Largest accepted value.
        unit: Unit named in messages.
        positive: The value must also be > 0 (``lo`` is then a floor on how small it
            may get, e.g. 1 micrometre).
        integer: The value must be an integer.
    """

    lo: float
    hi: float
    unit: str = ""
    positive: bool = True
    integer: bool = False


# Sane ranges keep every product and square of the geometry, the masses and the speeds far
# from float overflow (1e308) and underflow, and the run's row count (bounded by
# MAX_ROWS) small enough to allocate: values past them are configuration errors, refused
# before anything is built. Generous for any planar manipulator on a table or a factory
# floor.
_LENGTH = Bound(1e-6, 1e3, "m")
_POSITION = Bound(-1e3, 1e3, "m", positive=False)
_MASS = Bound(1e-6, 1e6, "kg")
_ANGLE = Bound(-1e3, 1e3, "rad", positive=False)
_INERTIA = Bound(1e-20, 1e12, "kg m^2")  # covers m l^2 over the mass and length ranges

#: Dotted key -> :class:`Bound` of every number of the configuration (checked by the
#: dataclasses; a new numeric key gets its entry here). ``trajectory.start`` and
#: ``trajectory.corners`` bound each coordinate.
BOUNDS: Dict[str, Bound] = {
    "robot.base_radius": _LENGTH,
    "robot.platform_radius": _LENGTH,
    "robot.l1": _LENGTH,
    "robot.l2": _LENGTH,
    "robot.m1": _MASS,
    "robot.m2": _MASS,
    "robot.ms": Bound(0.0, 1e6, "kg", positive=False),
    "robot.me": _MASS,
    "robot.I1": _INERTIA,
    "robot.I2": _INERTIA,
    "robot.Ie": _INERTIA,
    "trajectory.start": _POSITION,
    "trajectory.corners": _POSITION,
    "trajectory.side": _LENGTH,
    "trajectory.corner_radius": _LENGTH,
    "trajectory.radius": _LENGTH,
    "trajectory.speed": Bound(1e-6, 1e3, "m/s"),
    "trajectory.ramp_time": Bound(1e-6, 1e4, "s"),
    "trajectory.dt": Bound(1e-6, 1e3, "s"),
    "trajectory.phi": _ANGLE,
    "trajectory.points": _POSITION,  # x, y; phi by _ANGLE
    "trajectory.placement": _POSITION,
    "trajectory.rotation": _ANGLE,
    "trajectory.scale": Bound(1e-9, 1e9, "m"),
    "trajectory.join_tolerance": Bound(1e-12, 1.0, "m"),
    "trajectory.accel_threshold": Bound(0.0, 1e6, "m/s^2", positive=False),
    "redundancy.lambda": Bound(0.0, 1.0, "", positive=False),
    "redundancy.sdot_max": Bound(1e-6, 1e3, "m/s"),
    "redundancy.sddot_max": Bound(1e-6, 1e6, "m/s^2"),
    "redundancy.force_weight": Bound(0.0, 1e12, "(N m)^2 / N^2", positive=False),
    "redundancy.stroke": _LENGTH,
    "redundancy.max_iterations": Bound(1, 10000, "", positive=True, integer=True),
}

#: Most rows a run may have (time grid of the motion and its rest rows): a bound on memory
#: (a few kB per row with the kinematics kept) and time (about 0.1 ms per row).
MAX_ROWS = 1_000_000


def _number_ok(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def check_number(key: str, value: Any, bound: Optional[Bound] = None, what: str = "") -> None:
    """Check one configuration number against its :class:`Bound`.

    Args:
        key: Dotted key (its bound is ``BOUNDS[key]`` unless ``bound`` is given).
        value: The value.
        bound: The bound to use instead.
        what: Which part of the value (e.g. ``"x"`` of ``trajectory.start``), for messages.

    Raises:
        ConfigError: Not a finite number (an integer where one is needed), or outside the
            bound; the message names the key, the range and its unit.
    """
    b = BOUNDS[key] if bound is None else bound
    unit = f" {b.unit}" if b.unit else ""
    part = f"{what} = " if what else ""
    if b.integer:
        if not (isinstance(value, int) and not isinstance(value, bool) and value >= b.lo):
            raise ConfigError(f"{part}must be an integer >= {b.lo:g}, got {_fmt(value)}", key=key)
    elif (b.lo, b.hi, b.positive) == (0.0, 1.0, False):  # a fraction
        if not (_number_ok(value) and 0.0 <= value <= 1.0):
            raise ConfigError(f"{part}must be a number in [0, 1], got {_fmt(value)}", key=key)
    elif not _number_ok(value) or (b.positive and value <= 0) or (b.lo == 0.0 and value < 0):
        cond = " > 0" if b.positive else (" >= 0" if b.lo == 0.0 else "")
        raise ConfigError(f"{part}must be a finite number{cond}, got {_fmt(value)}", key=key)
    if value < b.lo or value > b.hi:
        side = f"at least {b.lo:g}{unit}" if value < b.lo else f"at most {b.hi:g}{unit}"
        raise ConfigError(
            f"{part}{_fmt(value)}{unit} is out of range: must be {side} "
            f"(sane range [{b.lo:g}, {b.hi:g}]{unit})",
            key=key,
        )
