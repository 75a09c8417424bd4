"""The ``[trajectory]`` table: :class:`TrajectoryParams`, the paths it names, and the
check of a parameter dataclass's numbers against their bounds (:func:`check_fields`).

Below :mod:`rrr_pin.params` (which re-exports every name here), so that the motion and
its readers need not import the whole configuration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, Optional, Tuple

from .bounds import (
    _ANGLE,
    _POSITION,
    BOUNDS,
    MAX_CORNERS,
    MAX_ROWS,
    _fmt,
    _number_ok,
    check_number,
)
from .errors import ConfigError, format_value

__all__ = ["FILE_KEYS", "PATHS", "TrajectoryParams", "check_fields"]

#: Paths of the ``[trajectory]`` table (``path = ...``); a motion file (``motion = ...``)
#: replaces the path.
PATHS = ("square", "polygon", "circle", "waypoints", "dxf")
#: ``[trajectory]`` keys holding file names, resolved against the configuration file's
#: folder when relative.
FILE_KEYS = ("file", "motion")


def check_fields(obj: Any, table: str, skip: Tuple[str, ...] = ()) -> None:
    """Check every field of ``obj`` that has a bound in :data:`~rrr_pin.bounds.BOUNDS`
    (None is accepted where it is the field's default, e.g. an inertia computed from the
    body model).

    Args:
        obj: A parameter dataclass.
        table: Its TOML table (``robot``, ``trajectory``, ``redundancy``): the keys are
            ``table.field`` (``lambda`` for ``lambda_``).

    Raises:
        ConfigError: A number out of its bound, naming the key.
    """
    for f in fields(obj):
        key = f"{table}.{'lambda' if f.name == 'lambda_' else f.name}"
        value = getattr(obj, f.name)
        if key in BOUNDS and f.name not in skip and not (value is None and f.default is None):
            check_number(key, value)


@dataclass(frozen=True)
class TrajectoryParams:
    """The rounded-square reference trajectory of the paper (docs/configuration.md).

    Attributes:
        start: Start and stop point p1 (x, y) [m].
        side: Square side [m].
        corner_radius: Corner radius [m].
        speed: Cruise speed [m/s].
        ramp_time: Time to reach the cruise speed from rest, and to stop [s].
        ramp: Speed ramp shape, ``"linear"`` or ``"quintic"``.
        direction: ``"ccw"`` (corners turned to the left) or ``"cw"``.
        dt: Time step [s].
        path: ``"square"`` (the paper's rounded square, default), ``"polygon"`` (a closed
            polygon of ``corners`` rounded with ``corner_radius``; it starts the ramp
            distance after the exit of the arc at ``corners[0]``, on the side towards
            ``corners[1]``, and ``start``, ``side`` and ``direction`` are not used) or
            ``"circle"`` (radius ``radius`` through ``start``, first motion along +y,
            turning as ``direction`` says).
        corners: Polygon corners [[x, y], ...] [m] (``path = "polygon"``).
        radius: Circle radius [m] (``path = "circle"``).
        phi: Constant platform orientation of the square, polygon, circle and DXF paths
            [rad].
        points: Waypoints [[x, y, phi], ...] [m, m, rad] (``path = "waypoints"``):
            straight segments between the points, corners rounded with
            ``corner_radius``, phi following a C2 profile along each straight part from
            its start point's phi to its end point's (constant on the arcs). A point
            may be [x, y] (phi 0): a robot without an orientation (the five-bar) takes
            its points so, or with phi = 0; the 3-RRR needs every phi
            (:class:`~rrr_pin.params.Config` checks the points against the robot).
        closed: ``path = "waypoints"``: the path returns to the first point.
        file: ``path = "dxf"``: the drawing (an absolute path once loaded; in a
            configuration file relative to that file).
        placement: ``path = "dxf"``: where the drawing's origin lands in the base frame
            (x, y) [m].
        rotation: ``path = "dxf"``: rotation of the drawing about its origin [rad].
        scale: ``path = "dxf"``: metres per drawing unit, for a drawing without units
            ($INSUNITS = 0) only; None otherwise [m].
        join_tolerance: ``path = "dxf"``: largest gap between chained entities [m].
        motion: A platform motion CSV (columns ``t, x, y, phi`` and optionally
            ``xd..phidd``, ``phase``; for a robot without an orientation, the five-bar,
            ``t, x, y``, optionally ``xd, yd, xdd, ydd``, a phi only as 0; an absolute
            path once loaded, in a configuration file relative to that file); it
            replaces the path. Empty: no motion file.
            :func:`config_from_dict` (and so every configuration file) sets ``dt`` to the
            file's step when it is not given; constructed directly, the motion is
            resampled on ``dt``.
        accel_threshold: Motion files without a ``phase`` column: the masses are
            optimised on the rows where the linear acceleration, or the angular one
            times the robot's :attr:`~rrr_pin.mechanism.Mechanism.angular_radius` (the
            3-RRR's ``platform_radius``), exceeds this [m/s^2].
    """

    start: Tuple[float, float] = (1.0, 0.4)
    side: float = 0.17
    corner_radius: float = 0.025
    speed: float = 0.2
    ramp_time: float = 0.2
    ramp: str = "linear"
    direction: str = "ccw"
    dt: float = 0.005
    path: str = "square"
    corners: Tuple[Tuple[float, float], ...] = ()
    radius: float = 0.1
    phi: float = 0.0
    points: Tuple[Tuple[float, ...], ...] = ()
    closed: bool = False
    file: str = ""
    placement: Tuple[float, float] = (0.0, 0.0)
    rotation: float = 0.0
    scale: Optional[float] = None
    join_tolerance: float = 1e-6
    motion: str = ""
    accel_threshold: float = 1e-6

    def __post_init__(self) -> None:
        st = self.start
        if not (isinstance(st, (tuple, list)) and len(st) == 2 and all(map(_number_ok, st))):
            raise ConfigError(
                f"must be two finite numbers [x, y], got {_fmt(st)}", key="trajectory.start"
            )
        for name, v in zip("xy", st, strict=True):
            check_number("trajectory.start", v, what=name)
        object.__setattr__(self, "start", (float(st[0]), float(st[1])))
        check_fields(self, "trajectory", skip=("start", "corners", "points", "placement"))
        if self.ramp not in ("linear", "quintic"):
            raise ConfigError(
                f"must be 'linear' or 'quintic', got {_fmt(self.ramp)}", key="trajectory.ramp"
            )
        if self.direction not in ("ccw", "cw"):
            raise ConfigError(
                f"must be 'ccw' or 'cw', got {_fmt(self.direction)}", key="trajectory.direction"
            )
        if self.path not in PATHS:
            raise ConfigError(
                f"must be one of {', '.join(map(repr, PATHS))}, got {_fmt(self.path)}",
                key="trajectory.path",
            )
        corners = self.corners
        ok = isinstance(corners, (tuple, list)) and all(
            isinstance(c, (tuple, list)) and len(c) == 2 and all(map(_number_ok, c))
            for c in corners
        )
        if not ok:
            raise ConfigError(
                f"must be a list of [x, y] pairs of finite numbers, got {_fmt(corners)}",
                key="trajectory.corners",
            )
        if len(corners) > MAX_CORNERS:
            raise ConfigError(
                f"at most {MAX_CORNERS} corners, got {len(corners)}", key="trajectory.corners"
            )
        for i, c in enumerate(corners):
            for name, v in zip("xy", c, strict=True):
                check_number("trajectory.corners", v, what=f"corner {i} {name}")
        object.__setattr__(self, "corners", tuple((float(c[0]), float(c[1])) for c in corners))
        if self.path == "polygon" and len(self.corners) < 3:
            raise ConfigError(
                f"path = 'polygon' needs at least 3 corners, got {len(self.corners)}",
                key="trajectory.corners",
            )
        if self.path == "square" and 2.0 * self.corner_radius > self.side:
            raise ConfigError(
                f"{_fmt(self.corner_radius)} m does not fit a side of {_fmt(self.side)} m "
                f"(needs 2 r <= side)",
                key="trajectory.corner_radius",
            )
        self._check_motion_keys()
        self._check_rows()

    def _check_motion_keys(self) -> None:
        """Checks of the keys of the waypoint, DXF and motion-file trajectories."""
        for key in ("phi", "rotation"):  # ranges checked by BOUNDS
            object.__setattr__(self, key, float(getattr(self, key)))
        pts = self.points
        ok = isinstance(pts, (tuple, list)) and all(
            isinstance(p, (tuple, list)) and len(p) in (2, 3) and all(map(_number_ok, p))
            for p in pts
        )
        if not ok:
            raise ConfigError(
                f"must be a list of [x, y, phi] (or [x, y]) points of finite numbers, got "
                f"{_fmt(pts)}",
                key="trajectory.points",
            )
        if len(pts) > MAX_CORNERS:
            raise ConfigError(
                f"at most {MAX_CORNERS} points, got {len(pts)}", key="trajectory.points"
            )
        for i, p in enumerate(pts):
            names, bounds = ("x", "y", "phi")[: len(p)], (_POSITION, _POSITION, _ANGLE)[: len(p)]
            for name, v, b in zip(names, p, bounds, strict=True):
                check_number("trajectory.points", v, bound=b, what=f"point {i} {name}")
        object.__setattr__(self, "points", tuple(tuple(float(v) for v in p) for p in pts))
        if self.path == "waypoints" and len(self.points) < 2:
            raise ConfigError(
                f"path = 'waypoints' needs at least 2 points, got {len(self.points)}",
                key="trajectory.points",
            )
        if not isinstance(self.closed, bool):
            raise ConfigError(
                f"must be true or false, got {_fmt(self.closed)}", key="trajectory.closed"
            )
        pl = self.placement
        if (
            not isinstance(pl, (tuple, list))
            or len(pl) != 2
            or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                for v in pl
            )
        ):
            raise ConfigError(
                f"must be two finite numbers [x, y], got {_fmt(pl)}", key="trajectory.placement"
            )
        for name, v in zip("xy", pl, strict=True):
            check_number("trajectory.placement", v, what=name)
        object.__setattr__(self, "placement", (float(pl[0]), float(pl[1])))
        if self.scale is not None:  # range checked by BOUNDS
            object.__setattr__(self, "scale", float(self.scale))
        for key in ("file", "motion"):
            if not isinstance(getattr(self, key), str):
                raise ConfigError(
                    f"must be a file name, got {_fmt(getattr(self, key))}", key=f"trajectory.{key}"
                )
        if self.path == "dxf" and not self.file:
            raise ConfigError(
                "path = 'dxf' needs the drawing: trajectory.file = \"part.dxf\"",
                key="trajectory.file",
            )
        if self.motion and self.path != "square":
            raise ConfigError(
                f"a motion file replaces the path: remove trajectory.path = "
                f"{format_value(self.path)} or trajectory.motion",
                key="trajectory.motion",
            )

    def path_length_bound(self) -> Optional[float]:
        """Length of the path [m] from the parameters alone: exact for the square and the
        circle, the sharp corners' perimeter (an upper bound of the rounded path) for a
        polygon or waypoints; None for a DXF drawing or a motion file (their files tell)."""
        if self.motion or self.path == "dxf":
            return None
        if self.path == "square":
            r = self.corner_radius
            return 4.0 * (self.side - 2.0 * r) + 2.0 * math.pi * r
        if self.path == "circle":
            return 2.0 * math.pi * self.radius
        c = self.corners if self.path == "polygon" else [p[:2] for p in self.points]
        closed = self.path == "polygon" or self.closed
        n = len(c) if closed else len(c) - 1
        return sum(math.dist(c[i], c[(i + 1) % len(c)]) for i in range(max(n, 0)))

    def _check_rows(self) -> None:
        """The time step's rules: each speed ramp spans at least two steps, so the run
        resolves its accelerations (and has rows enough to mean something), and the run
        has at most :data:`MAX_ROWS` rows (a DXF path or a motion file: checked once its
        file is read, on the time grid)."""
        if not self.motion and self.dt > self.ramp_time / 2.0:
            raise ConfigError(
                f"{_fmt(self.dt)} s is too coarse: each speed ramp (trajectory.ramp_time = "
                f"{_fmt(self.ramp_time)} s) must span at least 2 steps, so dt <= "
                f"{self.ramp_time / 2.0:g} s",
                key="trajectory.dt",
            )
        length = self.path_length_bound()
        if length is None:
            return
        duration = length / self.speed + self.ramp_time
        rows = duration / self.dt + 2.0
        if rows > MAX_ROWS:
            raise ConfigError(
                f"{_fmt(self.dt)} s gives about {rows:.3g} rows over the {duration:.6g} s "
                f"motion; at most {MAX_ROWS:,} rows: increase trajectory.dt (or "
                f"trajectory.speed)",
                key="trajectory.dt",
            )
