"""Rounding the sharp junctions of a chain of path pieces with circular fillets.

A chain of :class:`~rrr_pin.trajectory.Segment` and :class:`~rrr_pin.trajectory.Arc`
pieces, each starting where the previous one ends, has a *sharp junction* where the
tangent turns by more than :data:`ANGLE_TOL`. :func:`round_corners` replaces every sharp
interior junction by a fillet arc of the given radius, tangent to both pieces, and trims
the pieces to the tangent points, so the path gets a continuous tangent (and a bounded
curvature, 1 / radius). The chain's first and last points are left alone (the platform
starts and stops at rest there, so a corner there needs no rounding).

Geometry: for a turn to the left (``sigma = +1``; right ``-1``) the fillet centre lies at
the distance ``r`` on the left of both pieces: on the line offset by ``r`` for a segment,
on the concentric circle of radius ``R - sigma d r`` for an arc of radius ``R`` turning
``d`` (+1 counter-clockwise). The centre is the intersection of the two offsets nearest
the junction; the tangent points are its feet on the pieces.

Errors (:class:`~rrr_pin.errors.ConfigError`, naming the junction): a reversal (a turn of
pi), a radius that does not fit on a piece or inside an arc.
"""

from __future__ import annotations

import math
from typing import List, NamedTuple, Optional, Sequence, Tuple

import numpy as np

from .errors import ConfigError, format_value
from .paths import Arc, Piece, Segment

__all__ = ["ANGLE_TOL", "Rounded", "round_corners", "turn_angle"]

#: Tangent turns at or below this are smooth junctions (no fillet) [rad].
ANGLE_TOL = 1e-9


class Rounded(NamedTuple):
    """One piece of a rounded chain.

    Attributes:
        piece: The (trimmed) piece or a fillet arc.
        source: Index of the input piece it comes from; None for a fillet.
        junction: For a fillet, the index j of the junction between input pieces j and
            j + 1; None otherwise.
    """

    piece: Piece
    source: Optional[int]
    junction: Optional[int]


def _cross(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def _tangent(piece: Piece, at_end: bool) -> np.ndarray:
    _, dp, _ = piece.evaluate(piece.length if at_end else 0.0)
    return np.asarray(dp, float)


def turn_angle(a: Piece, b: Piece) -> float:
    """Signed tangent turn from the end of ``a`` to the start of ``b`` [rad], > 0 left."""
    ta, tb = _tangent(a, True), _tangent(b, False)
    return math.atan2(_cross(ta, tb), float(np.dot(ta, tb)))


def _offset_line(piece: Segment, sigma: float, r: float) -> Tuple[np.ndarray, np.ndarray]:
    t = piece.tangent
    n = np.array([-t[1], t[0]])
    return np.asarray(piece.start, float) + sigma * r * n, t


def _circle_line(
    center: np.ndarray, radius: float, q0: np.ndarray, t: np.ndarray
) -> List[np.ndarray]:
    w = q0 - center
    b = float(np.dot(w, t))
    disc = b * b - (float(np.dot(w, w)) - radius * radius)
    if disc < 0.0:
        return []
    root = math.sqrt(disc)
    return [q0 + (-b - root) * t, q0 + (-b + root) * t]


def _circle_circle(c1: np.ndarray, r1: float, c2: np.ndarray, r2: float) -> List[np.ndarray]:
    d = float(np.linalg.norm(c2 - c1))
    if d == 0.0 or d > r1 + r2 or d < abs(r1 - r2):
        return []
    a = (r1 * r1 - r2 * r2 + d * d) / (2.0 * d)
    h = math.sqrt(max(r1 * r1 - a * a, 0.0))
    e = (c2 - c1) / d
    m = c1 + a * e
    n = np.array([-e[1], e[0]])
    return [m + h * n, m - h * n]


def _offset(piece: Piece, sigma: float, r: float, where: str):
    """("line", point, tangent) or ("circle", centre, radius) of the offset curve."""
    if isinstance(piece, Segment):
        q0, t = _offset_line(piece, sigma, r)
        return ("line", q0, t)
    rad = piece.radius - sigma * piece.direction * r
    if rad <= 0.0:
        raise ConfigError(
            f"corner radius {r:g} m does not fit inside the arc of radius "
            f"{piece.radius:.6g} m at {where}",
            key="trajectory.corner_radius",
        )
    return ("circle", np.asarray(piece.center, float), rad)


def _foot(piece: Piece, c: np.ndarray, sigma: float, r: float) -> np.ndarray:
    """Tangent point of the fillet centred at c on the piece's carrier curve."""
    if isinstance(piece, Segment):
        t = piece.tangent
        return c - sigma * r * np.array([-t[1], t[0]])
    center = np.asarray(piece.center, float)
    v = c - center
    return center + piece.radius * v / float(np.linalg.norm(v))


def _distance_along(piece: Piece, point: np.ndarray, from_end: bool) -> float:
    """Signed arc length from the piece's start (or back from its end) to a point on its
    carrier curve: small and >= 0 when the point lies on the piece near that end."""
    if isinstance(piece, Segment):
        t = piece.tangent
        if from_end:
            return float(np.dot(np.asarray(piece.end) - point, t))
        return float(np.dot(point - np.asarray(piece.start), t))
    center = np.asarray(piece.center, float)
    ang = math.atan2(point[1] - center[1], point[0] - center[0])
    if from_end:
        ref = piece.start_angle + piece.sweep
        delta = piece.direction * (ref - ang)
    else:
        delta = piece.direction * (ang - piece.start_angle)
    delta = math.remainder(delta, 2.0 * math.pi)  # in [-pi, pi]
    return piece.radius * delta


def _trim(
    piece: Piece, head: float, tail: float, start: Optional[np.ndarray], end: Optional[np.ndarray]
) -> Optional[Piece]:
    """The piece without ``head`` [m] at its start and ``tail`` [m] at its end (None when
    nothing is left); the new end points of a segment are the given tangent points."""
    length = piece.length - head - tail
    if length <= 1e-12 * max(1.0, piece.length):
        return None
    if isinstance(piece, Segment):
        a = np.asarray(piece.start, float) if start is None else start
        b = np.asarray(piece.end, float) if end is None else end
        return Segment(tuple(a), tuple(b))
    d = piece.direction
    return Arc(
        piece.center,
        piece.radius,
        piece.start_angle + d * head / piece.radius,
        d * length / piece.radius,
    )


def round_corners(
    pieces: Sequence[Piece], radius: float, names: Optional[Sequence[str]] = None
) -> List[Rounded]:
    """Replace every sharp interior junction of a chain by a fillet of ``radius``.

    Args:
        pieces: The chain; piece i + 1 starts where piece i ends.
        radius: Fillet radius, > 0 [m].
        names: How to name piece i in messages (default "piece i").

    Returns:
        The rounded chain, in order: trimmed pieces and fillets.

    Raises:
        ConfigError: A reversal, or a radius that does not fit (naming the junction).
    """
    if not (math.isfinite(radius) and radius > 0.0):
        raise ConfigError(
            f"must be > 0, got {format_value(radius)}", key="trajectory.corner_radius"
        )
    n = len(pieces)
    label = (lambda i: names[i]) if names is not None else (lambda i: f"piece {i}")
    head = [0.0] * n
    tail = [0.0] * n
    new_start: List[Optional[np.ndarray]] = [None] * n
    new_end: List[Optional[np.ndarray]] = [None] * n
    fillets: List[Optional[Arc]] = [None] * n  # fillet after piece i
    for i in range(n - 1):
        a, b = pieces[i], pieces[i + 1]
        where = f"the junction of {label(i)} and {label(i + 1)}"
        theta = turn_angle(a, b)
        if abs(theta) <= ANGLE_TOL:
            continue
        if math.pi - abs(theta) <= 1e-9:
            raise ConfigError(
                f"the path reverses at {where} (a turn of pi cannot be rounded)",
                key="trajectory.corner_radius",
            )
        sigma = 1.0 if theta > 0 else -1.0
        r = radius
        oa, ob = _offset(a, sigma, r, where), _offset(b, sigma, r, where)
        junction = np.asarray(b.start, float)
        if oa[0] == "line" and ob[0] == "line":
            trim = r * math.tan(abs(theta) / 2.0)
            ta = _tangent(a, True)
            candidates = [junction - ta * trim + sigma * r * np.array([-ta[1], ta[0]])]
        elif oa[0] == "line":
            candidates = _circle_line(ob[1], ob[2], oa[1], oa[2])
        elif ob[0] == "line":
            candidates = _circle_line(oa[1], oa[2], ob[1], ob[2])
        else:
            candidates = _circle_circle(oa[1], oa[2], ob[1], ob[2])
        if not candidates:
            raise ConfigError(
                f"no fillet of radius {r:g} m fits at {where}", key="trajectory.corner_radius"
            )
        c = min(candidates, key=lambda q: float(np.linalg.norm(q - junction)))
        pa, pb = _foot(a, c, sigma, r), _foot(b, c, sigma, r)
        da = _distance_along(a, pa, from_end=True)
        db = _distance_along(b, pb, from_end=False)
        tol = 1e-12 * max(1.0, a.length, b.length)
        if da < -tol or db < -tol:
            raise ConfigError(
                f"no fillet of radius {r:g} m fits at {where}", key="trajectory.corner_radius"
            )
        tail[i], head[i + 1] = max(da, 0.0), max(db, 0.0)
        new_end[i], new_start[i + 1] = pa, pb
        ang_a = math.atan2(pa[1] - c[1], pa[0] - c[0])
        ang_b = math.atan2(pb[1] - c[1], pb[0] - c[0])
        sweep = sigma * ((sigma * (ang_b - ang_a)) % (2.0 * math.pi))
        fillets[i] = Arc(tuple(c), r, ang_a, sweep)
    out: List[Rounded] = []
    for i, piece in enumerate(pieces):
        if head[i] + tail[i] > piece.length * (1.0 + 1e-12) + 1e-12:
            raise ConfigError(
                f"corner radius {radius:g} m does not fit on {label(i)} (length "
                f"{piece.length:.6g} m, the fillets need {head[i] + tail[i]:.6g} m)",
                key="trajectory.corner_radius",
            )
        trimmed = _trim(piece, head[i], tail[i], new_start[i], new_end[i])
        if trimmed is not None:
            out.append(Rounded(trimmed, i, None))
        fillet = fillets[i]
        if fillet is not None:
            out.append(Rounded(fillet, None, i))
    return out
