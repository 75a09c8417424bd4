"""Paths from CAD drawings: ``[trajectory] path = "dxf"`` (the ``dxf`` extra, ezdxf).

The drawing's model space must hold one contour made of LINE, ARC, CIRCLE, LWPOLYLINE
and (2-D) POLYLINE entities, polyline bulges included (a bulge b on a vertex makes the
segment to the next vertex a circular arc of included angle 4 atan(b), counter-clockwise
for b > 0). Any other entity (SPLINE, ELLIPSE, TEXT, DIMENSION, ...) is an error that
names its type and handle.

Reading (tolerances after scaling): every coordinate (points, centres, radii) must be
finite and within +-:data:`COORD_LIMIT` (1e3 m), checked before any arithmetic on it;
past that the entity is an error naming it. An entity, or a polyline edge, no longer
than ``join_tolerance`` is absorbed (left out; a polyline's next edge starts where the
absorbed one started), and the errors of the chaining name the absorbed entities. A
bulge whose sagitta (|b| times half the chord) is within ``join_tolerance`` is a
straight edge, exactly; an arc whose end points, computed from its centre and radius,
would miss its vertices by more than the tolerance, or whose radius (past a half circle)
leaves the drawing's range, is an error naming the entity and edge.

Chaining: entities are chained end to start within ``join_tolerance`` [m, after
scaling], an entity reversed where its drawn direction runs the other way. The path
starts with the first entity of the drawing in its drawn direction: for a closed contour
at that entity's start point, for an open one at the free end reached by walking back
from it. At a join with a gap, a segment's end point is moved onto the neighbouring
piece. Between two arcs, a gap of more than :data:`~rrr_pin.paths.JOIN_TOL` (1 nm) is
closed on their circles where they cross (or coincide) within ``join_tolerance`` of both
ends (inside the path; the first point stays where it is drawn), else by a bridging
segment (named "the line bridging the ... gap between ... and ..."). So the platform
never jumps, and the path stays within ``join_tolerance`` of the drawing there. Gaps
(an end with no neighbour within tolerance while entities remain), branches (an end
shared by three or more entities), several contours, and empty drawings are errors of
the file (exit status 6). The run's row count, from the chained path's length, is
bounded by :data:`~rrr_pin.params.MAX_ROWS` before anything is sampled (a configuration
error naming ``trajectory.dt``, exit status 2).

Units: the drawing's ``$INSUNITS`` (1 inch, 4 mm, 5 cm, 6 m); a unitless drawing (0)
needs ``scale`` [m per drawing unit], which is an error for a drawing with units.
Placement: a drawing point q lands at ``placement + R(rotation) scale q`` in the base
frame. Sharp junctions (including those inside a polyline) are rounded with
``corner_radius`` (:func:`rrr_pin.fillets.round_corners`); the first and last points are
not (the platform is at rest there). The orientation is the constant ``phi``; the speed
profile is the usual one (``speed``, ``ramp_time``, ``ramp``).

ezdxf is imported only here; without it :class:`DxfMissingError` says what to install.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path as FilePath
from typing import Any, Dict, List, NamedTuple, Optional, Sequence, Tuple

import numpy as np

from .errors import ConfigError, InputFileError, MissingExtraError, format_value
from .fillets import round_corners
from .params import BOUNDS, MAX_ROWS, TrajectoryParams
from .paths import JOIN_TOL
from .trajectory import (
    Arc,
    MotionRobot,
    Path,
    Piece,
    Segment,
    SpeedProfile,
    Trajectory,
    check_path_reachable,
    register_motion_kind,
)

__all__ = [
    "COORD_LIMIT",
    "Drawing",
    "DxfMissingError",
    "INSTALL_HINT",
    "SUPPORTED",
    "Strand",
    "UNITS",
    "chain",
    "dxf_trajectory",
    "read_drawing",
]

#: Message of :class:`DxfMissingError`.
INSTALL_HINT = "ezdxf is not installed: pip install 'rrr-pin[dxf]'"
#: Supported entity types.
SUPPORTED = ("LINE", "ARC", "CIRCLE", "LWPOLYLINE", "POLYLINE")
#: Largest |coordinate| of a drawing (points, centres, radii) after scaling [m]: the
#: configuration's range of positions, which keeps every product far from overflow.
COORD_LIMIT = BOUNDS["trajectory.placement"].hi
#: Metres per drawing unit, by $INSUNITS code, with the unit's name.
UNITS: Dict[int, Tuple[float, str]] = {
    1: (0.0254, "inch"),
    4: (0.001, "mm"),
    5: (0.01, "cm"),
    6: (1.0, "m"),
}


#: ezdxf (the ``dxf`` extra) is not installed: the package's one missing-extra error.
DxfMissingError = MissingExtraError


def _import_ezdxf():
    try:
        import ezdxf
    except ImportError as e:
        raise DxfMissingError(INSTALL_HINT) from e
    return ezdxf


class Strand(NamedTuple):
    """The pieces of one entity, in drawing units and in its drawn direction.

    Attributes:
        name: Entity type and handle, e.g. ``"LINE #1F"``.
        pieces: Its pieces in order (a polyline has one per vertex pair).
        closed: A closed polyline or a circle (a contour by itself).
    """

    name: str
    pieces: Tuple[Piece, ...]
    closed: bool


class Drawing(NamedTuple):
    """A drawing's supported entities.

    Attributes:
        path: The file.
        strands: One per entity, in drawing order.
        units: $INSUNITS code.
        sha256: SHA-256 of the file's bytes.
        absorbed: Names of the entities left out as no longer than the join tolerance.
    """

    path: str
    strands: Tuple[Strand, ...]
    units: int
    sha256: str
    absorbed: Tuple[str, ...] = ()


def _bulge_piece(
    p: np.ndarray, q: np.ndarray, bulge: float, bd: _Bounds, where: str, path: str
) -> Optional[Piece]:
    """The edge from p to q with included angle 4 atan(bulge), in drawing units.

    None for an edge no longer than the tolerance ``bd.tol`` (absorbed); a straight
    segment for a bulge whose sagitta |bulge| |q - p| / 2 is at most ``bd.tol``, so a
    near-zero bulge never becomes an arc whose radius swamps the arithmetic.

    Raises:
        InputFileError: An arc of more than half a circle whose radius is past the
            drawing's range ``bd.limit``, or an arc that cannot be computed within the
            tolerance (its end points, recomputed from centre and radius, miss the
            vertices by more).
    """
    tol = bd.tol
    chord = float(np.linalg.norm(q - p))
    # |b| c / 2 is the sagitta (b = tan(theta / 4)); a bulge past 1 is more than half a
    # circle, whose sagitta exceeds the half chord, so the product cannot overflow first
    if bulge == 0.0 or (abs(bulge) <= 1.0 and 0.5 * chord * abs(bulge) <= tol):
        return Segment(tuple(p), tuple(q)) if chord > tol else None
    if chord == 0.0:
        return None  # a bulge on coincident vertices: no arc
    theta = 4.0 * math.atan(bulge)
    left = np.array([-(q - p)[1], (q - p)[0]]) / chord
    # the centre lies c (1 - b^2) / (4 b) from the chord's middle; past half a circle
    # (|b| > 1) the arc reaches about twice that from the chord, so that distance is held
    # to the drawing's range (which also keeps b^2 from overflowing)
    offset = 0.5 * chord * (1.0 - bulge * bulge) / (2.0 * bulge)
    if abs(bulge) > 1.0 and not abs(offset) + 0.5 * chord <= bd.limit:
        raise InputFileError(
            f"{where}: the bulge {format_value(bulge)} makes an arc of radius about "
            f"{0.25 * chord * abs(bulge):.3g} {bd.unit}, out of range (a drawing lies "
            f"within +-{bd.limit:g} {bd.unit} of its origin, +-{COORD_LIMIT:g} m)",
            path=path,
        )
    if not math.isfinite(offset):
        raise _flat(where, bulge, path)
    center = 0.5 * (p + q) + left * offset
    radius = float(np.linalg.norm(p - center))
    if radius * abs(theta) <= tol:
        return None
    a0 = math.atan2(p[1] - center[1], p[0] - center[0])
    arc = Arc(tuple(center), radius, a0, theta)
    if not max(math.dist(arc.start, p), math.dist(arc.end, q)) <= tol:
        raise _flat(where, bulge, path)
    return arc


def _flat(where: str, bulge: float, path: str) -> InputFileError:
    return InputFileError(
        f"{where}: the arc of bulge {format_value(bulge)} cannot be computed within "
        f"join_tolerance (its centre lies too far away for the arithmetic); redraw the edge",
        path=path,
    )


def _vertices_pieces(
    name: str, pts: Sequence[Tuple[float, float, float]], closed: bool, path: str, bd: _Bounds
) -> Tuple[Piece, ...]:
    """A polyline's edges; an edge no longer than ``tol`` is absorbed (the next edge starts
    where it started), so a repeated vertex is no corner."""
    n = len(pts)
    if n < 2:
        raise InputFileError(f"{name} has {n} vertex: nothing to follow", path=path)
    pieces: List[Piece] = []
    last = n if closed else n - 1
    p = np.array(pts[0][:2], float)
    for i in range(last):
        b = pts[i][2]
        q = np.array(pts[(i + 1) % n][:2], float)
        piece = _bulge_piece(p, q, float(b), bd, f"{name} edge {i}", path)
        if piece is not None:
            pieces.append(piece)
            p = q
    return tuple(pieces)


def _check_plane(entity, name: str, path: str) -> None:
    ext = getattr(entity.dxf, "extrusion", None)
    if ext is not None and not (abs(ext[0]) < 1e-12 and abs(ext[1]) < 1e-12 and ext[2] > 0):
        raise InputFileError(
            f"{name} is not drawn in the XY plane (extrusion "
            f"{tuple(ext)}); mirror or flatten it in the CAD tool",
            path=path,
        )


def _open(path: str) -> Tuple[Any, int, str]:
    """The parsed document, its $INSUNITS and the SHA-256 of the file's bytes."""
    ezdxf = _import_ezdxf()
    p = FilePath(path)
    try:
        raw = p.read_bytes()
    except FileNotFoundError as e:
        raise InputFileError("DXF file not found", path=str(p)) from e
    except OSError as e:
        raise InputFileError(f"cannot read DXF file ({e})", path=str(p)) from e
    try:
        doc = ezdxf.readfile(str(p))
    except (OSError, ezdxf.DXFError) as e:
        raise InputFileError(f"not a readable DXF drawing ({e})", path=str(p)) from e
    return doc, int(doc.header.get("$INSUNITS", 0)), hashlib.sha256(raw).hexdigest()


class _Bounds(NamedTuple):
    """The reader's limits in drawing units: coordinates and the join tolerance."""

    limit: float
    tol: float
    unit: str
    metres: float

    def check(self, name: str, path: str, values: Sequence[float]) -> None:
        """Every coordinate finite and within ``limit`` (before any arithmetic on it)."""
        for v in values:
            if not (math.isfinite(v) and abs(v) <= self.limit):
                raise InputFileError(
                    f"{name}: coordinate {format_value(float(v))} {self.unit} is out of "
                    f"range: a drawing lies within +-{self.limit:g} {self.unit} of its "
                    f"origin (+-{COORD_LIMIT:g} m)",
                    path=path,
                )


def _entity_pieces(
    ent, kind: str, name: str, path: str, bd: _Bounds
) -> Tuple[Tuple[Piece, ...], bool]:
    """One entity's pieces in drawing units (none when it is absorbed: no longer than
    the tolerance) and whether it is closed by itself."""
    if kind == "LINE":
        a, b = ent.dxf.start, ent.dxf.end
        bd.check(name, path, (a[0], a[1], b[0], b[1]))
        if math.hypot(b[0] - a[0], b[1] - a[1]) <= bd.tol:
            return (), False
        return (Segment((a[0], a[1]), (b[0], b[1])),), False
    if kind in ("ARC", "CIRCLE"):
        c, r = ent.dxf.center, float(ent.dxf.radius)
        bd.check(name, path, (c[0], c[1], r))
        if not r > 0.0:
            raise InputFileError(f"{name} has radius {format_value(r)}", path=path)
        if kind == "CIRCLE":
            start, sweep = 0.0, 2.0 * math.pi
        else:
            a0, a1 = float(ent.dxf.start_angle), float(ent.dxf.end_angle)
            if not (math.isfinite(a0) and math.isfinite(a1)):
                raise InputFileError(
                    f"{name} has the angles {format_value(a0)}, {format_value(a1)} deg", path=path
                )
            # an angle past a turn (in degrees) is reduced first: its radians would carry
            # no precision left for the point's position
            start = math.radians(a0 if abs(a0) <= 360.0 else a0 % 360.0)
            sweep = math.radians((a1 - a0) % 360.0) or 2.0 * math.pi
        if r * sweep <= bd.tol:
            return (), False
        return (Arc((c[0], c[1]), r, start, sweep),), kind == "CIRCLE"
    if kind == "LWPOLYLINE":
        pts = [(float(x), float(y), float(b)) for x, y, b in ent.get_points("xyb")]
        closed = bool(ent.closed)
    else:
        pts = [
            (
                float(v.dxf.location[0]),
                float(v.dxf.location[1]),
                float(v.dxf.get("bulge", 0.0)),
            )
            for v in ent.vertices
        ]
        closed = bool(ent.is_closed)
    for i, (x, y, b) in enumerate(pts):
        bd.check(f"{name} vertex {i}", path, (x, y))
        if not math.isfinite(b):
            raise InputFileError(f"{name} vertex {i} has the bulge {format_value(b)}", path=path)
    return _vertices_pieces(name, pts, closed, path, bd), closed


def _strands(doc, path: str, bd: _Bounds) -> Tuple[List[Strand], List[str]]:
    """The model space's strands and the names of the entities absorbed."""
    strands: List[Strand] = []
    absorbed: List[str] = []
    for ent in doc.modelspace():
        kind = ent.dxftype()
        name = f"{kind} #{ent.dxf.handle}"
        if kind not in SUPPORTED:
            raise InputFileError(
                f"unsupported entity {name} (supported: {', '.join(SUPPORTED)})", path=path
            )
        if kind == "POLYLINE" and not ent.is_2d_polyline:
            raise InputFileError(
                f"unsupported entity {name}: a 3-D polyline or mesh (only 2-D polylines)",
                path=path,
            )
        _check_plane(ent, name, path)
        try:
            pieces, closed = _entity_pieces(ent, kind, name, path, bd)
        except ConfigError as err:  # degenerate geometry from the piece constructors
            raise InputFileError(f"{name}: {err}", path=path) from err
        if not pieces:
            absorbed.append(name)
            continue
        strands.append(Strand(name, pieces, closed))
    if not strands:
        raise InputFileError(
            "the drawing is empty (no LINE, ARC, CIRCLE, LWPOLYLINE or "
            "POLYLINE in its model space" + _absorbed_note(absorbed) + ")",
            path=path,
        )
    return strands, absorbed


def _absorbed_note(absorbed: Sequence[str]) -> str:
    if not absorbed:
        return ""
    return f"; absorbed as no longer than join_tolerance: {', '.join(absorbed[:5])}" + (
        f" and {len(absorbed) - 5} more" if len(absorbed) > 5 else ""
    )


def _metres_per_unit(units: int, scale: Optional[float], path: str) -> Tuple[float, str]:
    """Metres per drawing unit and the unit's name, from $INSUNITS and ``scale``."""
    if units == 0:
        if scale is None:
            raise ConfigError(
                f"{path} has no units ($INSUNITS = 0): give trajectory.scale [m per drawing unit]",
                key="trajectory.scale",
            )
        return scale, "unit"
    if units in UNITS:
        if scale is not None:
            raise ConfigError(
                f"{path} is drawn in {UNITS[units][1]} "
                f"($INSUNITS = {units}): trajectory.scale applies to "
                f"unitless drawings only; remove it",
                key="trajectory.scale",
            )
        return UNITS[units]
    raise InputFileError(
        f"unsupported drawing units $INSUNITS = {units} "
        f"(supported: 0 with trajectory.scale, "
        f"{', '.join(f'{k} {v[1]}' for k, v in UNITS.items())})",
        path=path,
    )


def read_drawing(path: str, scale: Optional[float] = None, join_tolerance: float = 0.0) -> Drawing:
    """Read a DXF file's model space into strands (drawing units).

    Args:
        path: The file.
        scale: Metres per drawing unit of a unitless drawing ($INSUNITS = 0); a drawing
            with units must not have one. Unset for a unitless drawing: coordinates are
            bounded as if in metres.
        join_tolerance: Entities and polyline edges no longer than this are absorbed,
            bulges whose sagitta is at most this are straight [m].

    Raises:
        DxfMissingError: ezdxf is not installed.
        ConfigError: ``scale`` given for a drawing with units.
        InputFileError: Unreadable or malformed file, unsupported entity (type and
            handle), degenerate entity, a coordinate out of range, no entity.
    """
    doc, units, sha = _open(path)
    if units == 0 and scale is None:
        metres, unit = 1.0, "unit"
    else:
        metres, unit = _metres_per_unit(units, scale, path)
    bd = _Bounds(COORD_LIMIT / metres, join_tolerance / metres, unit, metres)
    strands, absorbed = _strands(doc, path, bd)
    return Drawing(path, tuple(strands), units, sha, tuple(absorbed))


# ------------------------------------------------------------------ placement and chain


def _transform_piece(piece: Piece, scale: float, rot: float, offset: np.ndarray) -> Piece:
    c, s = math.cos(rot), math.sin(rot)
    R = np.array([[c, -s], [s, c]])

    def tf(q) -> Tuple[float, float]:
        v = offset + R @ (scale * np.asarray(q, float))
        return (float(v[0]), float(v[1]))

    if isinstance(piece, Segment):
        return Segment(tf(piece.start), tf(piece.end))
    return Arc(tf(piece.center), piece.radius * scale, piece.start_angle + rot, piece.sweep)


def _reverse(piece: Piece) -> Piece:
    if isinstance(piece, Segment):
        return Segment(piece.end, piece.start)
    return Arc(piece.center, piece.radius, piece.start_angle + piece.sweep, -piece.sweep)


def _snap(prev: Piece, nxt: Piece) -> Tuple[Piece, Piece]:
    """Close the (sub-tolerance) gap at a join by moving a segment's end point."""
    if isinstance(nxt, Segment):
        return prev, Segment(prev.end, nxt.end)
    if isinstance(prev, Segment):
        return Segment(prev.start, nxt.start), nxt
    return prev, nxt


class _Placed(NamedTuple):
    name: str
    pieces: Tuple[Piece, ...]
    closed: bool

    @property
    def start(self) -> np.ndarray:
        return np.asarray(self.pieces[0].start, float)

    @property
    def end(self) -> np.ndarray:
        return np.asarray(self.pieces[-1].end, float)

    def reversed(self) -> _Placed:
        return _Placed(self.name, tuple(_reverse(pc) for pc in reversed(self.pieces)), self.closed)


def _meet(a: Arc, b: Arc, tol: float) -> Optional[Tuple[Arc, Arc]]:
    """Arc ``a``'s end and ``b``'s start moved along their circles onto a common point
    within ``tol`` of both: a crossing of the two circles, or ``b``'s start when both lie
    on one circle. None when there is no such point (or a sweep would leave (0, 2 pi])."""
    ca, cb = np.asarray(a.center, float), np.asarray(b.center, float)
    end, start = np.asarray(a.end, float), np.asarray(b.start, float)
    d = float(np.linalg.norm(cb - ca))
    if d + abs(a.radius - b.radius) <= JOIN_TOL:
        points = [start]
    elif d == 0.0 or d > a.radius + b.radius or d < abs(a.radius - b.radius):
        return None
    else:  # the two crossings of the circles
        x = (a.radius**2 - b.radius**2 + d * d) / (2.0 * d)
        h = math.sqrt(max(a.radius**2 - x * x, 0.0))
        e = (cb - ca) / d
        m = ca + x * e
        n = np.array([-e[1], e[0]])
        points = [m + h * n, m - h * n]
    near = [q for q in points if max(math.dist(q, end), math.dist(q, start)) <= tol]
    if not near:
        return None
    q = min(near, key=lambda q: math.dist(q, end) + math.dist(q, start))
    da = math.remainder(
        math.atan2(q[1] - ca[1], q[0] - ca[0]) - (a.start_angle + a.sweep), 2.0 * math.pi
    )
    db = math.remainder(math.atan2(q[1] - cb[1], q[0] - cb[0]) - b.start_angle, 2.0 * math.pi)
    sweep_a, sweep_b = a.sweep + da, b.sweep - db
    for old, new in ((a.sweep, sweep_a), (b.sweep, sweep_b)):
        if not (new * old > 0.0 and abs(new) <= 2.0 * math.pi):
            return None
    return (
        Arc(a.center, a.radius, a.start_angle, sweep_a),
        Arc(b.center, b.radius, b.start_angle + db, sweep_b),
    )


def _join(pieces: List[Piece], names: List[str], nxt: Piece, name: str, tol: float) -> Piece:
    """Close the gap between the last piece and ``nxt`` (within the join tolerance).

    A segment's end point is moved onto the other piece. Between two arcs a gap of more
    than :data:`JOIN_TOL` is closed on their circles where they cross (or coincide)
    within ``tol`` of both ends (:func:`_meet`), else by a bridging segment; so the path
    never jumps.

    Returns:
        ``nxt``, or the piece that replaces it.
    """
    prev = pieces[-1]
    gap = math.dist(prev.end, nxt.start)
    if gap == 0.0:
        return nxt
    if isinstance(prev, Segment) or isinstance(nxt, Segment):
        pieces[-1], nxt = _snap(prev, nxt)
    elif gap > JOIN_TOL:
        met = _meet(prev, nxt, tol)
        if met is not None:
            pieces[-1], nxt = met
        else:
            pieces.append(Segment(prev.end, nxt.start))
            names.append(f"the line bridging the {gap:.3g} m gap between {names[-1]} and {name}")
    return nxt


def chain(
    strands: Sequence[_Placed], tol: float, path: str, absorbed: Sequence[str] = ()
) -> Tuple[List[Piece], List[str], bool]:
    """Chain the placed strands into one contour (module docstring).

    Args:
        strands: The entities, placed [m].
        tol: Join tolerance [m].
        path: The file, for messages.
        absorbed: Entities left out as shorter than ``tol``, named in the messages.

    Returns:
        ``(pieces, names, closed)``: the pieces in path order, the entity name of each,
        whether the contour is closed.

    Raises:
        InputFileError: Branch, gap, several contours (naming entities and points).
    """
    note = _absorbed_note(absorbed)
    from scipy.spatial import cKDTree

    ends = [
        (k, which, st.start if which == "start" else st.end)
        for k, st in enumerate(strands)
        for which in ("start", "end")
    ]
    tree = cKDTree(np.array([q for _, _, q in ends]))

    def fmt(q: np.ndarray) -> str:
        return f"({q[0]:.6g}, {q[1]:.6g}) m"

    def near(i: int) -> List[int]:
        """Indices of the other entity ends within tol of end i."""
        return [j for j in tree.query_ball_point(ends[i][2], tol) if j != i]

    # branches: an end point shared by three or more entity ends
    for i, (k, which, q) in enumerate(ends):
        others = near(i)
        if len(others) >= 2:
            met = ", ".join(f"{strands[ends[j][0]].name} {ends[j][1]}" for j in others)
            raise InputFileError(
                f"the drawing branches at {fmt(q)}: {strands[k].name} {which} meets {met}" + note,
                path=path,
            )
    closed_alone = [st for st in strands if st.closed]
    if closed_alone and len(strands) > 1:
        raise InputFileError(
            f"{closed_alone[0].name} is a closed contour by itself, and "
            f"the drawing has {len(strands) - 1} other entities: one "
            f"contour per drawing{note}",
            path=path,
        )
    used = [False] * len(strands)
    used[0] = True
    order: List[_Placed] = [strands[0]]

    def neighbour(k: int, which: str) -> Optional[Tuple[int, str]]:
        """The unused entity end that meets end ``which`` of strand k, if any."""
        for j in near(2 * k + (0 if which == "start" else 1)):
            if not used[ends[j][0]]:
                return ends[j][0], ends[j][1]
        return None

    closed = strands[0].closed
    # the original (strand, end) at the chain's current tail and head
    tails: List[Tuple[int, str]] = [(0, "end")]
    heads: List[Tuple[int, str]] = [(0, "start")]
    if not closed:
        while True:  # forward from the first entity's end
            if float(np.linalg.norm(order[-1].end - order[0].start)) <= tol:
                closed = True
                break
            nb = neighbour(*tails[-1])
            if nb is None:
                break
            j, w = nb
            used[j] = True
            order.append(strands[j] if w == "start" else strands[j].reversed())
            tails.append((j, "end" if w == "start" else "start"))
        while not closed:  # backward from its start
            nb = neighbour(*heads[0])
            if nb is None:
                break
            j, w = nb
            used[j] = True
            order.insert(0, strands[j] if w == "end" else strands[j].reversed())
            heads.insert(0, (j, "start" if w == "end" else "end"))
    if not all(used):
        free = [order[-1].end] if closed else [order[0].start, order[-1].end]
        best: Optional[Tuple[float, str, str, np.ndarray, np.ndarray]] = None
        for j, st in enumerate(strands):
            if used[j]:
                continue
            for w, r in (("start", st.start), ("end", st.end)):
                for q in free:
                    d = float(np.linalg.norm(r - q))
                    if best is None or d < best[0]:
                        best = (d, st.name, w, r, q)
        assert best is not None  # some strand is unused, and each has two ends
        d, name, w, r, q = best
        missing = [strands[j].name for j in range(len(strands)) if not used[j]]
        raise InputFileError(
            f"the drawing is not one contour: {', '.join(missing)} not connected to "
            f"{strands[0].name}; the nearest gap is {d:.3g} m between the contour's end "
            f"{fmt(q)} and {name} {w} {fmt(r)} (join_tolerance {tol:g} m){note}",
            path=path,
        )
    pieces: List[Piece] = []
    names: List[str] = []
    for st in order:
        for pc in st.pieces:
            if pieces:
                pc = _join(pieces, names, pc, st.name, tol)
            pieces.append(pc)
            names.append(st.name)
    gap = math.dist(pieces[-1].end, pieces[0].start)
    if closed and gap > 0.0:  # back onto the first point, which stays where it is drawn
        if isinstance(pieces[-1], Segment):
            pieces[-1] = Segment(pieces[-1].start, pieces[0].start)
        elif gap > JOIN_TOL:
            pieces.append(Segment(pieces[-1].end, pieces[0].start))
            names.append(
                f"the line bridging the {gap:.3g} m gap between {names[-1]} and {names[0]}"
            )
    return pieces, names, closed


def _check_rows(length: float, params: TrajectoryParams, path: str) -> None:
    """The run's row count, from the chained path's length (the rounded path is no
    longer), bounded by :data:`~rrr_pin.params.MAX_ROWS` before anything is sampled."""
    duration = length / params.speed + params.ramp_time
    rows = duration / params.dt + 2.0
    if not rows <= MAX_ROWS:
        raise ConfigError(
            f"{path}: the drawing's path is {length:.6g} m long, {duration:.6g} s at "
            f"{format_value(params.speed)} m/s: dt = {format_value(params.dt)} s gives "
            f"about {rows:,.0f} rows; at most {MAX_ROWS:,} rows: increase trajectory.dt "
            f"or trajectory.speed",
            key="trajectory.dt",
        )


def dxf_trajectory(params: TrajectoryParams, robot: MotionRobot = None) -> Trajectory:
    """The ``path = "dxf"`` trajectory of ``params`` (module docstring).

    Args:
        params: Trajectory parameters (``file``, ``placement``, ``rotation``, ``scale``,
            ``join_tolerance``, ``corner_radius``, ``phi``, ``speed``, ``ramp_time``,
            ``ramp``, ``dt``).
        robot: When given (a mechanism, or the 3-RRR's parameters), the path is checked
            for reach first (:func:`~rrr_pin.trajectory.check_path_reachable`); the
            error names the first unreachable point (in the drawing and in the base
            frame), its entity and the leg.

    Raises:
        DxfMissingError: ezdxf is not installed.
        InputFileError: The drawing (see :func:`read_drawing`, :func:`chain`).
        ConfigError: Units and ``scale``, or a corner radius that does not fit.
        KinematicsError: ``robot`` given and a point is out of reach.
    """
    file = str(FilePath(params.file))
    doc, units, sha = _open(file)
    scale, unit = _metres_per_unit(units, params.scale, file)
    bounds = _Bounds(COORD_LIMIT / scale, params.join_tolerance / scale, unit, scale)
    strands, absorbed = _strands(doc, file, bounds)
    drawing = Drawing(file, tuple(strands), units, sha, tuple(absorbed))
    offset = np.asarray(params.placement, float)
    placed = []
    for st in drawing.strands:
        try:
            moved = tuple(_transform_piece(pc, scale, params.rotation, offset) for pc in st.pieces)
        except ConfigError as err:  # a piece degenerate once placed (round-off)
            raise InputFileError(f"{st.name}: {err}", path=file) from err
        placed.append(_Placed(st.name, moved, st.closed))
    pieces, names, closed = chain(placed, params.join_tolerance, file, drawing.absorbed)
    _check_rows(math.fsum(pc.length for pc in pieces), params, file)
    rounded = round_corners(pieces, params.corner_radius, names)
    # every join is now within JOIN_TOL (snapped or bridged)
    path = Path(tuple(r.piece for r in rounded), tol=max(params.join_tolerance, JOIN_TOL))
    profile = SpeedProfile(
        path.length, params.speed, params.ramp_time, params.ramp, key="trajectory.file"
    )
    info: Dict[str, Any] = {
        "kind": "dxf",
        "file": drawing.path,
        "sha256": drawing.sha256,
        "units": unit,
        "metres_per_unit": scale,
        "entities": len(drawing.strands),
        "closed": closed,
        "length_m": path.length,
        "corners_rounded": sum(1 for r in rounded if r.source is None),
    }
    traj = Trajectory(path, profile, dt=params.dt, phi=params.phi, info=info)
    if robot is not None:
        c, s = math.cos(params.rotation), math.sin(params.rotation)

        def where(u: float) -> str:
            k = int(path.piece_index(u))
            p = path.evaluate(u).p
            v = np.array([[c, s], [-s, c]]) @ (p - offset) / scale
            r = rounded[k]
            if r.source is not None:
                entity = names[r.source]
            else:
                assert r.junction is not None  # a piece without a source is a fillet
                entity = (
                    f"the corner rounded between {names[r.junction]} and {names[r.junction + 1]}"
                )
            return (
                f"{drawing.path}: drawing point ({v[0]:.6g}, {v[1]:.6g}) {unit} on "
                f"{entity}, placed at ({p[0]:.6g}, {p[1]:.6g}) m"
            )

        check_path_reachable(traj, robot, where)
    return traj


def _build(params: TrajectoryParams, robot: MotionRobot = None, check: bool = False) -> Trajectory:
    """The DXF path for :func:`rrr_pin.trajectory.from_params` (checked only when asked, for
    any robot)."""
    return dxf_trajectory(params, robot=robot if check else None)


register_motion_kind("dxf", _build)
