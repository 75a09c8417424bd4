"""The errors of a tracked motion against its plan: exact distances to the planned path
(segments and arcs, or a dense polyline of planned positions) and the metrics of one
robot's simulation (:class:`TrackingMetrics`; their definitions in :mod:`rrr_pin.tracking`,
section *Errors*).
"""

from __future__ import annotations

import math
from typing import Dict, NamedTuple, Optional

import numpy as np

from .simulation import PlannedMotion, Schedule
from .tracking_params import SAT_TOL
from .tracking_sim import TrackingResult
from .trajectory import Arc, Segment
from .trajectory import Path as GeoPath

__all__ = [
    "POLYLINE_REFINE",
    "PlannedPath",
    "TrackingMetrics",
    "metrics",
    "path_distance",
    "planned_path",
    "polyline_distance",
]


def _segment_distance(seg: Segment, p: np.ndarray) -> np.ndarray:
    a = np.asarray(seg.start)
    d = np.asarray(seg.end) - a
    w = np.clip(((p - a) @ d) / float(d @ d), 0.0, 1.0)
    return np.hypot(*(p - a - w[:, None] * d).T)


def _arc_distance(arc: Arc, p: np.ndarray) -> np.ndarray:
    c = np.asarray(arc.center)
    r = p - c
    rho = np.hypot(r[:, 0], r[:, 1])
    ang = np.arctan2(r[:, 1], r[:, 0])
    rel = np.mod(arc.direction * (ang - arc.start_angle), 2.0 * math.pi)
    inside = rel <= abs(arc.sweep)
    ends = np.minimum(
        np.hypot(*(p - np.asarray(arc.start)).T), np.hypot(*(p - np.asarray(arc.end)).T)
    )
    return np.where(inside, np.minimum(np.abs(rho - arc.radius), ends), ends)


def path_distance(path: GeoPath, points: np.ndarray) -> np.ndarray:
    """Exact distance of points to a path of segments and arcs.

    Args:
        path: The geometric path.
        points: (n, 2) points [m].

    Returns:
        (n,) distances [m]: the minimum over the pieces of the exact point-to-piece
        distance (segment: clamped projection; arc: radial distance where the point's
        polar angle lies within the arc, else the nearer end point).

    Raises:
        TypeError: A piece that is neither a Segment nor an Arc.
    """
    p = np.asarray(points, float).reshape(-1, 2)
    best = np.full(p.shape[0], np.inf)
    for piece in path.pieces:
        if isinstance(piece, Segment):
            d = _segment_distance(piece, p)
        elif isinstance(piece, Arc):
            d = _arc_distance(piece, p)
        else:  # pragma: no cover - the path module builds segments and arcs only
            raise TypeError(f"no exact distance to a {type(piece).__name__}")
        best = np.minimum(best, d)
    return best


def polyline_distance(polyline: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Exact distance of points to a polyline.

    The nearest point of the polyline lies on a segment whose start vertex is within
    (distance to the nearest vertex + longest segment) of the point: only the segments
    at the vertices a k-d tree finds in that ball are measured (clamped projection).

    Args:
        polyline: (K, 2) vertices [m] (repeated vertices allowed).
        points: (n, 2) points [m].

    Returns:
        (n,) distances [m].
    """
    from scipy.spatial import cKDTree

    poly = np.asarray(polyline, float).reshape(-1, 2)
    p = np.asarray(points, float).reshape(-1, 2)
    tree = cKDTree(poly)
    dnn, _ = tree.query(p)
    if poly.shape[0] == 1:
        return dnn
    a, d = poly[:-1], np.diff(poly, axis=0)
    l2 = np.einsum("ij,ij->i", d, d)
    reach = float(np.sqrt(np.max(l2)))
    nseg = a.shape[0]
    out = np.empty(p.shape[0])
    for i in range(p.shape[0]):
        idx = np.asarray(tree.query_ball_point(p[i], dnn[i] + reach * (1 + 1e-12) + 1e-15), int)
        seg = np.unique(np.clip(np.concatenate([idx, idx - 1]), 0, nseg - 1))
        r = p[i] - a[seg]
        w = np.clip(
            np.einsum("ij,ij->i", r, d[seg]) / np.where(l2[seg] > 0, l2[seg], 1.0), 0.0, 1.0
        )
        e = r - w[:, None] * d[seg]
        out[i] = min(float(np.sqrt(np.min(np.einsum("ij,ij->i", e, e)))), float(dnn[i]))
    return out


class PlannedPath(NamedTuple):
    """The planned geometric path errors are measured against.

    Attributes:
        path: The trajectory's path of segments and arcs (exact distances), or None.
        polyline: Otherwise (a motion file) the planned positions sampled densely
            (K, 2) [m].
        chord_error_m: Largest distance of the planned positions halfway between two
            polyline vertices to the polyline [m] (0 for an exact path): the error of the
            polyline as the path.
    """

    path: Optional[GeoPath]
    polyline: Optional[np.ndarray]
    chord_error_m: float

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Distance [m] of (n, 2) points to the path."""
        if self.path is not None:
            return path_distance(self.path, points)
        assert self.polyline is not None
        return polyline_distance(self.polyline, points)

    def describe(self) -> str:
        """How the distance is computed (for tracking.json)."""
        if self.path is not None:
            return (
                "exact: clamped projection on each segment, radial distance within each "
                "arc's angular range, else the nearer end point"
            )
        assert self.polyline is not None
        return (
            f"exact distance to a polyline of {self.polyline.shape[0]} planned positions "
            f"(dt / {POLYLINE_REFINE} apart; chord error {self.chord_error_m:.2g} m)"
        )


#: Planned positions per row step of the polyline of a path without geometry.
POLYLINE_REFINE = 64


def planned_path(plan: PlannedMotion) -> PlannedPath:
    """The geometric path of the plan: exact for segments and arcs, else a polyline."""
    geo = getattr(plan.trajectory, "path", None)
    if isinstance(geo, GeoPath) and all(isinstance(pc, (Segment, Arc)) for pc in geo.pieces):
        return PlannedPath(geo, None, 0.0)
    n = (plan.n_rows - 1) * POLYLINE_REFINE
    t = np.linspace(float(plan.t[0]), float(plan.t[-1]), n + 1)
    poly = plan.platform(t).pose[:, :2]
    mids = plan.platform(0.5 * (t[:-1] + t[1:])).pose[:, :2]
    chord = float(np.max(polyline_distance(poly, mids))) if n > 0 else 0.0
    return PlannedPath(None, poly, chord)


class TrackingMetrics(NamedTuple):
    """Errors of one robot against the plan (see the module docstring).

    Attributes:
        path_error: Distance to the planned path at every substep boundary (M + 1,) [m].
        time_error: Distance to the planned point at the same time (M + 1,) [m].
        orientation_error: |phi - phi_planned| wrapped to [0, pi] (M + 1,) [rad], or
            None for a task without an orientation (the five-bar's end point).
        row_saturated: Some |tau_cmd_i| >= tau_max at the row (N,).
    """

    path_error: np.ndarray
    time_error: np.ndarray
    orientation_error: Optional[np.ndarray]
    row_saturated: np.ndarray

    def summary(self, t: np.ndarray) -> Dict[str, Optional[float]]:
        """The scalar metrics (tracking.json's block keys) on the times t [s]
        (``max_orientation_error_rad`` None for a task without an orientation)."""
        pe = self.path_error
        dur = float(t[-1] - t[0])
        ms = (
            float(np.sum(0.5 * (pe[1:] ** 2 + pe[:-1] ** 2) * np.diff(t)) / dur)
            if dur > 0
            else float(pe[0] ** 2)
        )
        oe = self.orientation_error
        return {
            "max_path_error_m": float(np.max(pe)),
            "rms_path_error_m": math.sqrt(ms),
            "max_time_error_m": float(np.max(self.time_error)),
            "max_orientation_error_rad": None if oe is None else float(np.max(oe)),
            "saturated_fraction": float(np.mean(self.row_saturated)),
        }


def metrics(
    res: TrackingResult, sched: Schedule, path: PlannedPath, tau_max: float
) -> TrackingMetrics:
    """Errors of a simulation against the planned motion on ``sched`` (the task's x, y;
    its phi when it has one)."""
    dp = res.pose[:, :2] - sched.pose[:, :2]
    dphi = None
    if res.pose.shape[1] > 2:
        dphi = np.abs(np.angle(np.exp(1j * (res.pose[:, 2] - sched.pose[:, 2]))))
    sat = np.max(np.abs(res.u_cmd[:, : res.n_base]), axis=1) >= tau_max * (1.0 - SAT_TOL)
    return TrackingMetrics(path.distance(res.pose[:, :2]), np.hypot(dp[:, 0], dp[:, 1]), dphi, sat)
