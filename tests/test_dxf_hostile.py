"""Hostile drawings (issue "Every command as trustworthy as `run`", DXF cases): gaps within
the join tolerance, near-zero bulges, paths too long to sample, extreme coordinates and
entities shorter than the tolerance. Each gives a correct path or a one-line refusal with
its exit status and nothing written, within a time and memory bound."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ezdxf = pytest.importorskip("ezdxf")

from test_dxf import _write  # noqa: E402  (a drawing written by ezdxf)

from rrr_pin import dxf_path  # noqa: E402
from rrr_pin.errors import ConfigError, InputFileError  # noqa: E402
from rrr_pin.params import MAX_ROWS, RobotParams, config_from_dict  # noqa: E402
from rrr_pin.paths import JOIN_TOL, Arc, Segment  # noqa: E402
from rrr_pin.trajectory import from_params  # noqa: E402

PLACEMENT = (0.9, 0.4)
#: A console-script call's bounds: before the fixes, case 11 allocated 7.45 GiB or ran
#: for minutes; a run here takes ~2 s and ~150 MB (the address space of numpy, scipy and
#: pinocchio's libraries is most of the limit).
TIMEOUT = 120
ADDRESS_SPACE = 4 * 1024**3


def _traj(path, **keys):
    base = {"path": "dxf", "file": str(path), "placement": list(PLACEMENT)}
    return config_from_dict({"trajectory": {**base, **keys}}).trajectory


def _limit_memory():  # pragma: no cover - runs in the child
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (ADDRESS_SPACE, ADDRESS_SPACE))


def _run(tmp_path, drawing, **keys):
    """``rrr-pin run --config cfg.toml --out DIR`` on the drawing, bounded in time and
    memory; returns the process and DIR."""
    lines = ['path = "dxf"', f'file = "{drawing.name}"', f"placement = {list(PLACEMENT)}"]
    lines += [f"{k} = {v!r}" for k, v in keys.items()]
    cfg = tmp_path / "cfg.toml"
    cfg.write_text("[trajectory]\n" + "\n".join(lines) + "\n")
    out = tmp_path / "out"
    exe = Path(sys.executable).with_name("rrr-pin")
    r = subprocess.run(
        [str(exe), "run", "--config", str(cfg), "--out", str(out), "--no-figures"],
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
        preexec_fn=_limit_memory if sys.platform.startswith("linux") else None,
    )
    return r, out


def _refused(r, out, status, *texts):
    """Exit status, one line naming what and where, no traceback, nothing written."""
    lines = r.stderr.strip().splitlines()
    assert r.returncode == status, r.stderr
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    for text in texts:
        assert text in lines[0], lines[0]
    assert not out.exists()
    return lines[0]


def _rows(out):
    a = np.genfromtxt(out / "trajectory.csv", delimiter=",", names=True, dtype=None, encoding=None)
    return np.column_stack([a["x"], a["y"]])


def _arc_distance(points, center, radius, a0, sweep):
    """Distance of points [m] to an arc (centre, radius [m], start, signed sweep [rad])."""
    v = points - np.asarray(center)
    ang = np.arctan2(v[:, 1], v[:, 0])
    inside = np.mod((ang - a0) * math.copysign(1.0, sweep), 2 * math.pi) <= abs(sweep)
    ends = [
        np.asarray(center) + radius * np.array([math.cos(a), math.sin(a)]) for a in (a0, a0 + sweep)
    ]
    d_end = np.min([np.linalg.norm(points - e, axis=1) for e in ends], axis=0)
    return np.where(inside, np.abs(np.linalg.norm(v, axis=1) - radius), d_end)


def _first_edge(xy):
    """The rows on the rectangle's first edge, before its corner's 4 mm fillet."""
    return slice(0, int(np.argmax(xy[:, 0] >= PLACEMENT[0] + 0.05 - 0.004)))


def _segment_distance(points, a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    ab = b - a
    s = np.clip(((points - a) @ ab) / (ab @ ab), 0.0, 1.0)
    return np.linalg.norm(points - (a + s[:, None] * ab), axis=1)


# ----------------------------------------------------------- case 5: gaps within tolerance

GAP = 3.0  # [mm]


def _half_circles(msp):
    """Two half circles of radius 30 mm, the second 3 mm below the first: 3 mm gaps at
    both joins, along the circles' common tangent."""
    a = msp.add_arc((0, 0), 30, 0, 180).dxf.handle
    b = msp.add_arc((0, -GAP), 30, 180, 360).dxf.handle
    return a, b


def _half_circle_distance(points):
    c0 = np.asarray(PLACEMENT)
    return np.minimum(
        _arc_distance(points, c0, 0.03, 0.0, math.pi),
        _arc_distance(points, c0 + [0.0, -GAP * 1e-3], 0.03, math.pi, math.pi),
    )


def test_gaps_between_arcs_are_closed(tmp_path):
    path, (a, b) = _write(tmp_path, _half_circles)
    traj = from_params(_traj(path, join_tolerance=0.005, corner_radius=0.004))
    pieces = traj.path.pieces
    # inside the path the two circles cross 1.5 mm from both drawn ends: the arcs meet
    # there (a 0.088 rad corner, rounded); the closing join keeps the path's start where
    # it is drawn, so a 3 mm line bridges it
    assert traj.path.kinds == ("arc", "arc", "arc", "segment") and traj.info["closed"]
    c0 = PLACEMENT
    c1 = (PLACEMENT[0], PLACEMENT[1] - GAP * 1e-3)
    assert (pieces[0].center, pieces[0].radius) == (c0, 0.03)
    assert (pieces[2].center, pieces[2].radius) == (c1, 0.03)
    assert pieces[1].radius == 0.004  # the fillet
    assert pieces[3].length == pytest.approx(GAP * 1e-3, abs=1e-12)
    # every join is continuous (to JOIN_TOL: arc ends are computed from their angles)
    for k in range(len(pieces)):
        assert math.dist(pieces[k - 1].end, pieces[k].start) <= JOIN_TOL
    # the path lies within half the gap of the drawing: the crossing is 1.5 mm from both
    # drawn ends (by symmetry), the bridge's points at most that from one of them, the
    # fillet inside the corner; 1e-12 m is round-off
    u = np.linspace(0.0, traj.path.length, 20001)
    pts = traj.path.evaluate(u).p
    assert np.max(_half_circle_distance(pts)) <= 0.5 * GAP * 1e-3 + 1e-12
    on = np.isin(traj.path.piece_index(u), [0, 2])
    on_circle = np.minimum(
        np.abs(np.linalg.norm(pts - c0, axis=1) - 0.03),
        np.abs(np.linalg.norm(pts - c1, axis=1) - 0.03),
    )
    assert np.max(on_circle[on]) <= 1e-12


def test_gap_along_one_circle_is_closed_on_it(tmp_path):
    # one circle drawn as two arcs with a 3 degree (1.6 mm) gap between them: the first
    # arc is extended along the circle to the second, the path is the whole circle
    def build(msp):
        msp.add_arc((0, 0), 30, 0, 170)
        msp.add_arc((0, 0), 30, 173, 360)

    path, _ = _write(tmp_path, build)
    traj = from_params(_traj(path, join_tolerance=0.002, corner_radius=0.004))
    assert traj.path.kinds == ("arc", "arc") and traj.info["corners_rounded"] == 0
    assert traj.path.length == pytest.approx(2 * math.pi * 0.03, abs=1e-12)
    pts = traj.path.evaluate(np.linspace(0.0, traj.path.length, 2001)).p
    assert np.max(np.abs(np.linalg.norm(pts - PLACEMENT, axis=1) - 0.03)) <= 1e-12


def test_bridge_too_short_for_the_corners_is_named(tmp_path):
    # centres 3 mm apart along the gap: the bridge turns 90 degrees at both ends, and
    # 4 mm fillets do not fit on it
    def build(msp):
        msp.add_arc((0, 0), 30, 0, 180)
        return msp.add_arc((GAP, 0), 30, 180, 360).dxf.handle

    path, _ = _write(tmp_path, build)
    with pytest.raises(ConfigError, match="does not fit on the line bridging the 0.003 m gap"):
        from_params(_traj(path, join_tolerance=0.005, corner_radius=0.004))
    traj = from_params(_traj(path, join_tolerance=0.005, corner_radius=0.001))
    for k in range(1, len(traj.path.pieces)):
        assert math.dist(traj.path.pieces[k - 1].end, traj.path.pieces[k].start) <= JOIN_TOL


@pytest.mark.slow
def test_cli_gap_run_is_continuous(tmp_path):
    path, _ = _write(tmp_path, _half_circles)
    speed, dt = 0.1, 0.005
    r, out = _run(tmp_path, path, join_tolerance=0.005, corner_radius=0.004, speed=speed, dt=dt)
    assert r.returncode == 0, r.stderr
    xy = _rows(out)
    step = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    # the platform never moves faster than `speed` along the path, so consecutive rows
    # are at most speed * dt apart; 1e-9 m covers the joins left unbridged (<= JOIN_TOL)
    # and round-off. Before the fix one step was 3.5 mm (the 3 mm gap plus 0.5 mm)
    assert np.max(step) <= speed * dt + 1e-9
    # every row within half the gap of the drawing (see test_gaps_between_arcs_are_closed)
    d = _half_circle_distance(xy)
    assert np.max(d) <= 0.5 * GAP * 1e-3 + 1e-12
    assert np.count_nonzero(d > 1e-12) >= 3  # rows do cross both gaps


# --------------------------------------------------------------- case 6: near-zero bulges


def _rectangle(bulge):
    def build(msp):
        pts = [(0, 0, bulge), (50, 0, 0), (50, 30, 0), (0, 30, 0)]
        return msp.add_lwpolyline(pts, format="xyb", close=True).dxf.handle

    return build


@pytest.mark.parametrize("bulge", [1e-15, -1e-15, 1e-9, 3e-5])
def test_bulge_within_tolerance_is_straight(tmp_path, bulge):
    # sagittas 2.5e-14, 2.5e-8 and 7.5e-4 mm, all within the default 1e-6 m: the edge is
    # the chord itself, from vertex to vertex exactly
    path, _ = _write(tmp_path, _rectangle(bulge))
    traj = from_params(_traj(path, corner_radius=0.004))
    first = traj.path.pieces[0]
    assert isinstance(first, Segment)
    assert first.start == PLACEMENT
    # its end is the fillet's tangent point, computed (round-off 1e-16 m)
    assert abs(first.end[1] - PLACEMENT[1]) <= 1e-15


def test_bulge_past_tolerance_stays_an_arc(tmp_path):
    # sagitta 2 um over the 50 mm chord (twice the tolerance): an arc, whose middle lies
    # the sagitta off the chord (1e-12 m: round-off of a 156 m radius' arithmetic)
    bulge = 2e-3 / 25.0
    path, _ = _write(tmp_path, _rectangle(bulge))
    traj = from_params(_traj(path, corner_radius=0.004))
    arc = traj.path.pieces[0]  # (its end trimmed by the corner's fillet)
    assert isinstance(arc, Arc)
    assert math.dist(arc.start, PLACEMENT) <= 1e-12
    # the point above the chord's middle, (25 mm, -2 um): a counter-clockwise arc from
    # (0, 0) to (50, 0) runs below its chord
    v = np.array([PLACEMENT[0] + 0.025, 0.0]) - np.asarray(arc.center)
    u = arc.direction * (math.atan2(v[1], v[0]) - arc.start_angle) * arc.radius
    mid = arc.point(u)
    assert mid[0] == pytest.approx(PLACEMENT[0] + 0.025, abs=1e-12)
    assert PLACEMENT[1] - mid[1] == pytest.approx(2e-6, abs=1e-12)


@pytest.mark.slow
def test_cli_near_zero_bulge_runs_on_the_drawing(tmp_path):
    path, _ = _write(tmp_path, _rectangle(1e-15))
    r, out = _run(tmp_path, path, corner_radius=0.004)
    assert r.returncode == 0, r.stderr
    xy = _rows(out)
    # the rows on the first edge (before its corner's fillet, 4 mm) lie on the drawn
    # chord y = 0.4 to round-off (1e-12 m); before the fix they ran 0.39 mm above it and
    # the edge ended 2 mm short (radius 1.25e13 m)
    first = _first_edge(xy)
    assert first.stop > 10
    assert np.max(np.abs(xy[first, 1] - PLACEMENT[1])) <= 1e-12


def test_flat_arc_past_the_arithmetic_is_named(tmp_path):
    # a 2 km chord with a 2 um sagitta: radius 2.5e11 m, its end points computed from the
    # centre miss the vertices by ~1e-4 m, far past the 1e-9 m tolerance asked for
    def build(msp):
        msp.add_lwpolyline([(-1e6, 0, 2e-9), (1e6, 0, 0)], format="xyb")
        return None

    path, _ = _write(tmp_path, build)
    with pytest.raises(InputFileError, match=r"LWPOLYLINE #\w+ edge 0: the arc of bulge") as e:
        from_params(_traj(path, join_tolerance=1e-9))
    assert e.value.exit_code == 6


# ------------------------------------------------------------ case 11: too many rows


def _zigzag(msp):
    """1,000 km of polyline inside a 1 km x 1 km square (1,000 edges of ~1 km)."""
    pts = [((i % 2) * 1e6, i * 1e3) for i in range(1001)]
    return msp.add_lwpolyline(pts).dxf.handle


def test_row_count_refused_before_sampling(tmp_path, monkeypatch):
    path, _ = _write(tmp_path, _zigzag)

    def never(*args, **kwargs):
        raise AssertionError("the path was rounded (and then sampled) before the row bound")

    # the bound comes right after chaining, before the corners, the path and its checks
    monkeypatch.setattr(dxf_path, "round_corners", never)
    with pytest.raises(ConfigError, match=f"at most {MAX_ROWS:,} rows") as e:
        from_params(_traj(path, corner_radius=0.004), RobotParams(), check=True)
    assert e.value.key == "trajectory.dt" and str(path) in str(e.value)
    assert "1e+06 m long" in str(e.value)


@pytest.mark.slow
def test_cli_thousand_km_is_refused(tmp_path):
    path, _ = _write(tmp_path, _zigzag)
    r, out = _run(tmp_path, path, corner_radius=0.004)
    _refused(r, out, 2, "trajectory.dt", str(path), "1e+06 m long", "at most 1,000,000 rows")
    # one 1,000 km LINE lies past the drawing's range: an error of the file, naming it
    line, handle = _write(tmp_path, lambda m: m.add_line((0, 0), (1e9, 0)).dxf.handle, name="l.dxf")
    r, out = _run(tmp_path, line, corner_radius=0.004)
    _refused(r, out, 6, str(line), f"LINE #{handle}: coordinate 1000000000.0 mm is out of range")


def test_row_bound_is_the_run_limit(tmp_path):
    # a 1 km line at 0.2 m/s and dt 5 ms: 1,000,042 rows, just past the limit; at dt = 6 ms
    # (833,369 rows) it is accepted
    path, _ = _write(tmp_path, lambda m: m.add_line((0, 0), (1e6, 0)))
    with pytest.raises(ConfigError, match=r"about 1,000,042 rows; at most 1,000,000"):
        from_params(_traj(path, placement=[0.0, 0.0]))
    traj = from_params(_traj(path, placement=[0.0, 0.0], dt=0.006))
    assert traj.path.length == pytest.approx(1e3, abs=1e-9)


# ------------------------------------------------------- case 14: extreme coordinates


@pytest.mark.slow
@pytest.mark.parametrize(
    "value, shown", [(1e300, "1e+300"), (1e20, "1e+20"), (-1e7, "-10000000.0")]
)
def test_cli_extreme_coordinates_are_refused(tmp_path, value, shown):
    def build(msp):
        msp.add_line((0, 0), (50, 0))
        return msp.add_line((50, 0), (50, value)).dxf.handle

    path, handle = _write(tmp_path, build)
    r, out = _run(tmp_path, path, corner_radius=0.004)
    _refused(r, out, 6, str(path), f"LINE #{handle}: coordinate {shown} mm is out of range")


@pytest.mark.slow
def test_cli_tiny_coordinate(tmp_path):
    # 1e-300 mm is a coordinate like any other: a line of that length is absorbed, and a
    # drawing of nothing else is empty, naming it
    path, handle = _write(tmp_path, lambda m: m.add_line((0, 0), (1e-300, 0)).dxf.handle)
    r, out = _run(tmp_path, path)
    _refused(r, out, 6, str(path), "the drawing is empty", f"LINE #{handle}")

    def build(msp):
        msp.add_line((0, 0), (1e-300, 0))
        msp.add_line((1e-300, 0), (1e-300, 40))

    path, _ = _write(tmp_path, build, name="two.dxf")
    r, out = _run(tmp_path, path)
    assert r.returncode == 0, r.stderr
    xy = _rows(out)
    # the run follows the 40 mm line, x = 0.9 m (1e-303 m is far below round-off; 1e-15
    # m is the round-off of the segment's interpolation between its ends)
    assert np.max(np.abs(xy[:, 0] - PLACEMENT[0])) <= 1e-15
    assert np.max(xy[:, 1]) == pytest.approx(PLACEMENT[1] + 0.04, abs=1e-12)


@pytest.mark.parametrize(
    "kind, message",
    [
        ("arc radius", r"ARC #{h}: coordinate 1e\+20 mm is out of range"),
        ("arc centre", r"CIRCLE #{h}: coordinate -1e\+300 mm is out of range"),
        ("vertex", r"LWPOLYLINE #{h} vertex 1: coordinate 1e\+300 mm is out of range"),
        ("huge bulge", r"LWPOLYLINE #{h} edge 0: the bulge 1e\+300 makes an arc of radius"),
        ("nan bulge", r"LWPOLYLINE #{h} vertex 0 has the bulge nan"),
        ("inf bulge", r"LWPOLYLINE #{h} vertex 0 has the bulge inf"),
    ],
)
def test_extreme_entities_are_named(tmp_path, kind, message):
    def build(msp):
        if kind == "arc radius":
            return msp.add_arc((0, 0), 1e20, 0, 90).dxf.handle
        if kind == "arc centre":
            return msp.add_circle((-1e300, 0), 5).dxf.handle
        if kind == "vertex":
            return msp.add_lwpolyline([(0, 0), (1e300, 0), (0, 30)]).dxf.handle
        b = {"huge bulge": 1e300, "nan bulge": math.nan, "inf bulge": math.inf}[kind]
        return msp.add_lwpolyline([(0, 0, b), (50, 0, 0), (50, 30, 0)], format="xyb").dxf.handle

    path, handle = _write(tmp_path, build)
    with pytest.raises(InputFileError, match=message.format(h=handle)) as e:
        from_params(_traj(path))
    assert e.value.exit_code == 6 and str(path) in str(e.value)


def test_scaled_coordinate_limit(tmp_path):
    # a unitless drawing: the limit is 1e3 m after scaling, so 2e5 units at 1 cm per unit
    # is refused (2 km) and 2e4 units (200 m) is read
    def build(msp, x):
        return msp.add_line((0, 0), (x, 0)).dxf.handle

    far, h = _write(tmp_path, lambda m: build(m, 2e5), units=0, name="far.dxf")
    with pytest.raises(InputFileError, match=rf"LINE #{h}: coordinate 200000.0 unit .*100000 unit"):
        from_params(_traj(far, scale=0.01))
    near, _ = _write(tmp_path, lambda m: build(m, 2e4), units=0, name="near.dxf")
    traj = from_params(_traj(near, scale=0.01, placement=[0.0, 0.0], speed=1.0))
    assert traj.path.length == pytest.approx(200.0, abs=1e-12)


# ------------------------------------------------------ case 15: entities under tolerance


def _with_tiny_line(length_mm):
    def build(msp):
        msp.add_line((0, 0), (50, 0))
        h = msp.add_line((50, 0), (50 + length_mm, 0)).dxf.handle
        msp.add_line((50 + length_mm, 0), (50 + length_mm, 40))
        return h

    return build


def test_tiny_line_is_absorbed(tmp_path):
    path, _ = _write(tmp_path, _with_tiny_line(5e-4))  # 0.5 um, under the 1 um tolerance
    traj = from_params(_traj(path, corner_radius=0.004))
    assert traj.info["entities"] == 2 and not traj.info["closed"]
    assert traj.path.kinds == ("segment", "arc", "segment")
    # the path follows the drawing: the two lines (the second one's start moved 0.5 um
    # onto the first's end) and the corner's fillet (within the corner radius); 1e-12 m
    # is round-off
    pts = traj.path.evaluate(np.linspace(0.0, traj.path.length, 20001)).p
    x0, y0 = PLACEMENT
    d = np.minimum(
        _segment_distance(pts, (x0, y0), (x0 + 0.05, y0)),
        _segment_distance(pts, (x0 + 0.0500005, y0), (x0 + 0.0500005, y0 + 0.04)),
    )
    away = np.linalg.norm(pts - [x0 + 0.05, y0], axis=1) > 0.01
    assert np.max(d[away]) <= 5e-7 + 1e-12
    assert traj.path.end == pytest.approx((x0 + 0.0500005, y0 + 0.04), abs=1e-12)


@pytest.mark.slow
def test_cli_tiny_line_runs(tmp_path):
    path, _ = _write(tmp_path, _with_tiny_line(5e-4))
    r, out = _run(tmp_path, path, corner_radius=0.004)
    assert r.returncode == 0, r.stderr
    assert len(_rows(out)) > 100


def test_absorbed_entities_are_named_in_chain_errors(tmp_path):
    # 0.9 um line with 0.9 um gaps at both ends: once it is absorbed its neighbours are
    # 2.7 um apart, past the tolerance; the gap's message names the absorbed line
    def build(msp):
        msp.add_line((0, 0), (50, 0))
        h = msp.add_line((50.0009, 0), (50.0018, 0)).dxf.handle
        msp.add_line((50.0027, 0), (50.0027, 40))
        return h

    path, handle = _write(tmp_path, build)
    with pytest.raises(InputFileError, match=rf"not one contour.*absorbed .*: LINE #{handle}"):
        from_params(_traj(path, corner_radius=0.004))


def test_tiny_polyline_edge_and_circle(tmp_path):
    # a repeated vertex 0.4 um off inside a polyline is no corner, and a circle of
    # 63 nm circumference next to the part is absorbed
    def build(msp):
        pts = [(0, 0), (50, 0), (50, 0.0004), (50, 30), (0, 30)]
        msp.add_lwpolyline(pts, close=True)
        return msp.add_circle((80, 80), 1e-5).dxf.handle

    path, _ = _write(tmp_path, build)
    traj = from_params(_traj(path, corner_radius=0.004))
    assert traj.info["entities"] == 1 and traj.info["corners_rounded"] == 3
    assert traj.path.kinds.count("segment") == 4


@pytest.mark.slow
def test_cli_tiny_bulge_is_straight(tmp_path):
    path, _ = _write(tmp_path, _rectangle(1e-9))
    r, out = _run(tmp_path, path, corner_radius=0.004)
    assert r.returncode == 0, r.stderr
    xy = _rows(out)
    first = _first_edge(xy)
    assert np.max(np.abs(xy[first, 1] - PLACEMENT[1])) <= 1e-12  # the drawn chord (case 6)


def test_read_drawing_reports_absorbed_entities(tmp_path):
    # the public reader applies the same rules in drawing units, from a tolerance in m
    path, handle = _write(tmp_path, _with_tiny_line(5e-4))
    drawing = dxf_path.read_drawing(str(path), join_tolerance=1e-6)
    assert drawing.absorbed == (f"LINE #{handle}",) and len(drawing.strands) == 2
    assert dxf_path.read_drawing(str(path)).absorbed == ()  # no tolerance: all kept
    with pytest.raises(ConfigError, match="unitless drawings only"):
        dxf_path.read_drawing(str(path), scale=0.01)
