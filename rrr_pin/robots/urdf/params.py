"""The parameters of a mechanism read from the user's own URDF (``kind = "urdf"``).

The keys are the ``[robot]`` keys of ``kind = "urdf"`` (read by :mod:`rrr_pin.params`):
the file, which of its joints drive the mechanism (``actuated``, tau1..N) and which move
the sliding masses (``internal``, s1..M), the frame whose pose is the task, the task
coordinates and a guess of one assembly (``home``). Each is checked for its type here, a bad one a
:class:`~rrr_pin.errors.ConfigError` naming ``robot.<key>``; whether the names exist in
the file and make a well-posed mechanism is checked when the mechanism is built
(:class:`~rrr_pin.robots.urdf.UrdfMechanism`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, Mapping, Tuple, Union, cast

from ...errors import ConfigError, format_value

__all__ = ["TASKS", "UrdfParams"]

#: The task coordinates a URDF mechanism may prescribe: the task frame's position in the
#: base's xy plane, and optionally its rotation about z.
TASKS: Tuple[Tuple[str, ...], ...] = (("x", "y"), ("x", "y", "phi"))

#: A home value: one number [rad or m] for a one-coordinate joint, (x, y, phi) [m, m,
#: rad] for a planar joint.
HomeValue = Union[float, Tuple[float, ...]]


def _names(value: Any, key: str, allow_empty: bool = False) -> Tuple[str, ...]:
    if isinstance(value, str) or not isinstance(value, (list, tuple)):
        raise ConfigError(f"must be a list of joint names, got {format_value(value)}", key=key)
    if not value and not allow_empty:
        raise ConfigError("must name at least one joint", key=key)
    for v in value:
        if not isinstance(v, str) or not v:
            raise ConfigError(f"must be a list of joint names, got {format_value(v)}", key=key)
    seen = set()
    for v in value:
        if v in seen:
            raise ConfigError(f"names joint {format_value(v)} twice", key=key)
        seen.add(v)
    return tuple(value)


def _number(value: Any, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f"must be a finite number, got {format_value(value)}", key=key)
    return float(value)


@dataclass(frozen=True)
class UrdfParams:
    """A planar mechanism with internal redundancy described by a URDF file.

    Attributes:
        urdf: Path of the URDF file (its ``<loop_closure>`` elements close the loops).
        actuated: The motor joints (revolute or prismatic), in the order of tau1..N.
        internal: The prismatic joints that move the sliding masses, in the order of
            s1..M (and f1..M).
        task_frame: The frame (a link of the file) whose pose follows the task.
        task: ``("x", "y")`` (the frame origin's position in the base's xy plane [m]) or
            ``("x", "y", "phi")`` (and its rotation about z [rad]).
        home: Joint name -> value, a guess of one assembly from which the loops are
            closed (it picks the working mode, kept along the path): a number [rad, m]
            for a revolute or prismatic joint, ``(x, y, phi)`` [m, m, rad] for a planar
            one; a joint not given starts at 0. Given as a mapping, kept as sorted
            ``(name, value)`` pairs (so that the parameters stay hashable).
    """

    urdf: Union[str, Path]
    actuated: Tuple[str, ...]
    internal: Tuple[str, ...]
    task_frame: str
    task: Tuple[str, ...] = ("x", "y", "phi")
    home: Union[Mapping[str, HomeValue], Tuple[Tuple[str, HomeValue], ...]] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.urdf, (str, Path)) or not str(self.urdf):
            raise ConfigError(
                f"must be the path of a URDF file, got {format_value(self.urdf)}", key="robot.urdf"
            )
        object.__setattr__(self, "urdf", str(self.urdf))
        object.__setattr__(self, "actuated", _names(self.actuated, "robot.actuated"))
        object.__setattr__(self, "internal", _names(self.internal, "robot.internal"))
        if not isinstance(self.task_frame, str) or not self.task_frame:
            raise ConfigError(
                f"must be the name of a frame, got {format_value(self.task_frame)}",
                key="robot.task_frame",
            )
        task = tuple(self.task) if isinstance(self.task, (list, tuple)) else self.task
        if task not in TASKS:
            raise ConfigError(
                f"must be {format_value(list(TASKS[0]))} or {format_value(list(TASKS[1]))}, "
                f"got {format_value(self.task)}",
                key="robot.task",
            )
        object.__setattr__(self, "task", task)
        home = self.home
        items = home.items() if isinstance(home, Mapping) else home
        if not isinstance(items, (tuple, list, type({}.items()))):
            raise ConfigError(
                f"must be a table of joint name = value, got {format_value(home)}",
                key="robot.home",
            )
        pairs: Dict[str, HomeValue] = {}
        for item in items:
            if not (
                isinstance(item, (tuple, list)) and len(item) == 2 and isinstance(item[0], str)
            ):
                raise ConfigError(
                    f"must be a table of joint name = value, got {format_value(home)}",
                    key="robot.home",
                )
            name, value = item
            key = f"robot.home.{name}"
            if isinstance(value, (list, tuple)):
                if len(value) != 3:
                    raise ConfigError(
                        f"must be a number, or [x, y, phi] for a planar joint, got "
                        f"{format_value(value)}",
                        key=key,
                    )
                pairs[name] = tuple(_number(v, key) for v in value)
            else:
                pairs[name] = _number(value, key)
        object.__setattr__(self, "home", tuple(sorted(pairs.items())))

    @property
    def home_pairs(self) -> Tuple[Tuple[str, HomeValue], ...]:
        """``home`` as the sorted ``(joint name, value)`` pairs it is kept as."""
        return cast(Tuple[Tuple[str, HomeValue], ...], self.home)

    @property
    def home_values(self) -> Dict[str, HomeValue]:
        """``home`` as a dict: joint name -> value."""
        return dict(self.home_pairs)
