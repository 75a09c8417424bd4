"""Waypoint paths with orientation: ``[trajectory] path = "waypoints"``.

``points = [[x, y, phi], ...]`` [m, m, rad] (a point [x, y] has phi 0: the five-bar's,
whose task has no orientation): straight segments from each point to the next
(and back to the first with ``closed = true``), every interior corner rounded with
``corner_radius`` (:func:`rrr_pin.fillets.round_corners`), travelled with the usual speed
profile (``speed``, ``ramp_time``, ``ramp``) from rest at the first point to rest at the
last (the first point again when closed; the start and end are not rounded).

Orientation: along the straight part of segment i the platform turns from point i's phi
to point i + 1's on a 3-4-5 smootherstep of the arc length
(:class:`~rrr_pin.trajectory.OrientationProfile`), constant on the corner arcs. The
profile is C2 in u, so with the C1 (linear ramp) or C2 (quintic) speed profile
``phid = phi'(u) udot`` and ``phidd = phi''(u) udot^2 + phi'(u) uddot`` are exact.
Angles are taken literally (no wrapping): the platform turns by ``phi_{i+1} - phi_i``.
"""

from __future__ import annotations

import math
from typing import Any, Dict, List, Sequence, Tuple

import numpy as np

from .errors import ConfigError
from .fillets import Rounded, round_corners
from .params import TrajectoryParams
from .trajectory import (
    MotionRobot,
    OrientationProfile,
    Path,
    Segment,
    SpeedProfile,
    Trajectory,
    check_path_reachable,
    register_motion_kind,
)

__all__ = ["waypoint_path", "waypoint_trajectory"]


def waypoint_path(
    points: Sequence[Sequence[float]], corner_radius: float, closed: bool = False
) -> Tuple[Path, OrientationProfile, List[Rounded]]:
    """The rounded path through the waypoints and its orientation profile.

    Args:
        points: Waypoints (x, y, phi) [m, m, rad], at least 2; a point (x, y) has phi 0.
        corner_radius: Radius of the corner arcs [m].
        closed: Return to the first point.

    Returns:
        ``(path, orientation, rounded)``: ``rounded[k]`` says where path piece k comes
        from (``source``: waypoint segment i, from point i to i + 1; ``junction``: the
        corner arc between segments j and j + 1, at point j + 1).

    Raises:
        ConfigError: Fewer than 2 points, two consecutive equal points, a reversal, a
            radius that does not fit, or a segment consumed by its corner arcs while phi
            must change along it (naming ``trajectory.points`` or
            ``trajectory.corner_radius``).
    """
    pts = np.asarray([tuple(p) + (0.0,) * (3 - len(p)) for p in points], dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 2:
        raise ConfigError(
            f"needs at least 2 points [x, y, phi], got shape {pts.shape}", key="trajectory.points"
        )
    if closed:
        pts = np.vstack([pts, pts[:1]])
    m = pts.shape[0] - 1  # segments
    segments = []
    for i in range(m):
        a, b = pts[i, :2], pts[i + 1, :2]
        if math.dist(a, b) <= 0.0:
            j = (i + 1) % (pts.shape[0] - 1) if closed else i + 1
            raise ConfigError(
                f"points {i} and {j} are at the same place {tuple(a)}", key="trajectory.points"
            )
        segments.append(Segment(tuple(a), tuple(b)))
    names = [f"segment {i} (point {i} to {(i + 1) % (m if closed else m + 1)})" for i in range(m)]
    rounded = round_corners(segments, corner_radius, names)
    kept = {r.source for r in rounded if r.source is not None}
    for i in range(m):
        if i not in kept and pts[i, 2] != pts[i + 1, 2]:
            raise ConfigError(
                f"{names[i]} is all corner arc: phi cannot turn from "
                f"{pts[i, 2]:g} to {pts[i + 1, 2]:g} rad along it; reduce "
                f"trajectory.corner_radius",
                key="trajectory.corner_radius",
            )
    pieces = tuple(r.piece for r in rounded)
    path = Path(pieces)
    values = [float(pts[0, 2])]
    for r in rounded:
        if r.source is not None:
            values.append(float(pts[r.source + 1, 2]))
        else:
            values.append(values[-1])
    orientation = OrientationProfile(tuple(float(b) for b in path.breaks), tuple(values))
    return path, orientation, rounded


def waypoint_trajectory(params: TrajectoryParams, robot: MotionRobot = None) -> Trajectory:
    """The ``path = "waypoints"`` trajectory of ``params``.

    Args:
        params: Trajectory parameters (``points``, ``closed``, ``corner_radius``,
            ``speed``, ``ramp_time``, ``ramp``, ``dt``).
        robot: When given (a mechanism, or the 3-RRR's parameters), every point of the
            path is checked for reach and singularity first, and the path between them
            for a singularity crossed (:func:`~rrr_pin.trajectory.check_path_reachable`;
            the error names the waypoint segment or corner).

    Raises:
        ConfigError: Bad geometry (see :func:`waypoint_path`) or ramps longer than the
            path (naming ``trajectory.points``).
        KinematicsError: ``robot`` given and a point of the path is out of reach.
    """
    path, orientation, rounded = waypoint_path(params.points, params.corner_radius, params.closed)
    profile = SpeedProfile(
        path.length, params.speed, params.ramp_time, params.ramp, key="trajectory.points"
    )
    info: Dict[str, Any] = {
        "kind": "waypoints",
        "points": len(params.points),
        "closed": params.closed,
        "length_m": path.length,
        "orientation": "3-4-5 smootherstep in arc length along each "
        "straight part, constant on the corner arcs",
    }
    traj = Trajectory(path, profile, dt=params.dt, orientation=orientation, info=info)
    if robot is not None:
        n = len(params.points)

        def where(u: float) -> str:
            k = int(path.piece_index(u))
            p = path.evaluate(u).p
            at = f"path point ({p[0]:.6g}, {p[1]:.6g}) m"
            i, j = rounded[k].source, rounded[k].junction
            if i is None:
                assert j is not None  # a piece without a source is a fillet at a junction
                return f"{at} on the corner arc at point {(j + 1) % n}"
            return f"{at} on waypoint segment {i} (point {i} to {(i + 1) % n})"

        check_path_reachable(traj, robot, where)
    return traj


def _build(params: TrajectoryParams, robot: MotionRobot = None, check: bool = False) -> Trajectory:
    """The waypoint path for :func:`rrr_pin.trajectory.from_params` (checked only when asked,
    for any robot)."""
    return waypoint_trajectory(params, robot=robot if check else None)


register_motion_kind("waypoints", _build)
