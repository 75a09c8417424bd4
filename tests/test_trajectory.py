"""Tests of rrr_pin.trajectory: paths, speed profiles, phases and the paper's square."""

from __future__ import annotations

import ast
import math
import pathlib
from typing import Tuple

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rrr_pin import robots
from rrr_pin.errors import ConfigError
from rrr_pin.params import RobotParams, TrajectoryParams
from rrr_pin.trajectory import (
    PHASES,
    Arc,
    Path,
    Segment,
    SpeedProfile,
    Trajectory,
    circle,
    from_params,
    path_mechanism,
    polygon,
    rounded_square,
    three_rrr_params,
)

DEFAULT = TrajectoryParams()
P1 = np.array([1.0, 0.4])
L_PAPER = 0.48 + 0.05 * math.pi  # docs/conventions.md: 4 (0.17 - 0.05) + 2 pi 0.025 [m]
T_PAPER = L_PAPER / 0.2 + 0.2  # L / v + ramp_time [s], about 3.385


# ------------------------------------------------------------------ independent geometry


def square_box(p: TrajectoryParams) -> Tuple[float, float, float, float]:
    """Sharp-cornered square (xmin, xmax, ymin, ymax) derived from docs/conventions.md.

    p1 is on the side travelled first (+y), the ramp distance d = v t_r / 2 above the
    exit of the last corner, so that side's lower corner arc exits at y1 - d and the
    bottom side is at y1 - d - r. ccw turns left (square to the left of p1, x <= x1).
    """
    x1, y1 = p.start
    d = p.speed * p.ramp_time / 2.0
    ymin = y1 - d - p.corner_radius
    if p.direction == "ccw":
        return x1 - p.side, x1, ymin, ymin + p.side
    return x1, x1 + p.side, ymin, ymin + p.side


def rounded_box_distance(xy: np.ndarray, p: TrajectoryParams) -> np.ndarray:
    """Signed distance of points (N, 2) to the boundary of the rounded square [m]."""
    xmin, xmax, ymin, ymax = square_box(p)
    r = p.corner_radius
    c = np.array([(xmin + xmax) / 2.0, (ymin + ymax) / 2.0])
    half = np.array([(xmax - xmin) / 2.0, (ymax - ymin) / 2.0])
    q = np.abs(xy - c) - (half - r)
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    inside = np.minimum(np.max(q, axis=1), 0.0)
    return outside + inside - r


def on_corner_arc(xy: np.ndarray, p: TrajectoryParams, margin: float = 0.0) -> np.ndarray:
    """True where a point lies in one of the four corner regions of the rounded square.

    ``margin`` [m] > 0 enlarges the regions (closed test), < 0 shrinks them.
    """
    xmin, xmax, ymin, ymax = square_box(p)
    r = p.corner_radius + margin
    in_x = (xy[:, 0] < xmin + r) | (xy[:, 0] > xmax - r)
    in_y = (xy[:, 1] < ymin + r) | (xy[:, 1] > ymax - r)
    return in_x & in_y


# ---------------------------------------------------------------------------- pieces


def test_segment_and_arc_derivatives_match_finite_differences() -> None:
    # Central differences in u with h = 1e-5 m: truncation error <= h^2/6 |p'''| =
    # 1.7e-11 * (1/r^2 = 4 m^-2) for the tangent and h^2/12 |p''''| for the curvature,
    # round-off ~ eps / h = 2e-11 and eps / h^2 = 2e-6; tolerances 1e-8 and 1e-4 [1/m]
    # (the curvature 1/r = 2 m^-1) cover both with margin.
    pieces = [
        Segment((0.0, 0.0), (0.3, -0.4)),
        Arc((0.5, 0.5), 0.5, 0.3, -2.0),
        Arc((0.0, 1.0), 0.5, -1.0, 1.5),
    ]
    h = 1e-5
    for piece in pieces:
        u = np.linspace(2 * h, piece.length - 2 * h, 17)
        p, dp, ddp = piece.evaluate(u)
        pp, _, _ = piece.evaluate(u + h)
        pm, _, _ = piece.evaluate(u - h)
        np.testing.assert_allclose(np.linalg.norm(dp, axis=1), 1.0, atol=1e-14)
        np.testing.assert_allclose((pp - pm) / (2 * h), dp, atol=1e-8)
        np.testing.assert_allclose((pp - 2 * p + pm) / h**2, ddp, atol=1e-4)
    arc = pieces[1]
    # Clockwise arc: curvature vector points to the centre, |.| = 1 / radius.
    p, _, ddp = arc.evaluate(np.array([0.0, 0.7]))
    np.testing.assert_allclose(p + ddp * arc.radius**2, [arc.center, arc.center], atol=1e-15)
    assert arc.length == pytest.approx(1.0, abs=1e-15)
    np.testing.assert_allclose(
        arc.end,
        np.array(arc.center) + 0.5 * np.array([math.cos(0.3 - 2.0), math.sin(0.3 - 2.0)]),
        atol=1e-15,
    )


def test_path_rejects_gaps_and_reports_kinds() -> None:
    a = Segment((0.0, 0.0), (1.0, 0.0))
    with pytest.raises(ConfigError, match="discontinuous between pieces 0 and 1"):
        Path((a, Segment((1.0, 1e-6), (2.0, 0.0))))
    with pytest.raises(ConfigError):
        Path(())
    with pytest.raises(ConfigError):
        Segment((1.0, 1.0), (1.0, 1.0))
    arc = Arc((1.0, 1.0), 1.0, -math.pi / 2, math.pi / 2)
    path = Path((a, arc))
    assert path.length == pytest.approx(1.0 + math.pi / 2, abs=1e-15)
    assert path.kind_at(0.5) == "segment"
    assert path.kind_at(1.0) == "arc"  # a join belongs to the following piece
    assert path.kind_at(path.length) == "arc"
    with pytest.raises(ValueError):
        path.evaluate(path.length + 1e-3)
    with pytest.raises(ValueError):
        path.evaluate(-1e-3)
    p, dp, ddp = path.evaluate(np.array([[0.2, 1.0 + math.pi / 4]]))
    assert p.shape == (1, 2, 2)
    np.testing.assert_allclose(
        p[0, 1], [1.0 + math.sin(math.pi / 4), 1 - math.cos(math.pi / 4)], atol=1e-15
    )


def test_default_path_is_continuous_with_unit_tangent() -> None:
    path = rounded_square(DEFAULT)
    # Joins: position gap (<= 1e-15 m: the pieces are built from the same corner
    # points) and tangent continuity (rounded corners are tangent to both sides).
    for a, b in zip(path.pieces[:-1], path.pieces[1:], strict=True):
        np.testing.assert_allclose(a.end, b.start, atol=1e-15)
        ta = a.evaluate(a.length)[1]
        tb = b.evaluate(0.0)[1]
        np.testing.assert_allclose(ta, tb, atol=1e-14)
    u = np.linspace(0.0, path.length, 20001)
    p, dp, _ = path.evaluate(u)
    np.testing.assert_allclose(np.linalg.norm(dp, axis=1), 1.0, atol=1e-14)
    # Chord between samples <= step: no jumps anywhere along the path.
    assert np.max(np.linalg.norm(np.diff(p, axis=0), axis=1)) <= (u[1] - u[0]) * (1 + 1e-9)
    assert path.is_closed
    assert path.kinds == ("segment", "arc") * 4 + ("segment",)


# ------------------------------------------------------------------- the paper's square


def test_default_path_lies_on_rounded_square() -> None:
    traj = from_params(DEFAULT)
    u = np.linspace(0.0, traj.path.length, 5001)
    xy = traj.path.evaluate(u).p
    # On the boundary to 1e-9 m (the computation is closed-form: errors are ~1e-16).
    np.testing.assert_allclose(rounded_box_distance(xy, DEFAULT), 0.0, atol=1e-9)
    g = traj.sample_grid()
    np.testing.assert_allclose(rounded_box_distance(g.pose[:, :2], DEFAULT), 0.0, atol=1e-9)
    # The square docs/conventions.md implies for the defaults: x in [0.83, 1], y in [0.355, 0.525].
    np.testing.assert_allclose(
        [xy[:, 0].min(), xy[:, 0].max(), xy[:, 1].min(), xy[:, 1].max()],
        [0.83, 1.0, 0.355, 0.525],
        atol=1e-12,
    )


def test_default_length_duration_and_rest_at_p1() -> None:
    traj = from_params(DEFAULT)
    # Exact closed-form quantities, compared to round-off (1e-12).
    assert traj.path.length == pytest.approx(L_PAPER, abs=1e-12)
    assert traj.duration == pytest.approx(T_PAPER, abs=1e-12)
    assert traj.duration == pytest.approx(3.385, abs=1e-3)
    start = traj.sample(0.0)
    end = traj.sample(traj.duration)
    np.testing.assert_allclose(start.pose, [1.0, 0.4, 0.0], atol=1e-12)
    np.testing.assert_allclose(end.pose, [1.0, 0.4, 0.0], atol=1e-12)
    np.testing.assert_allclose(start.twist, 0.0, atol=1e-15)
    np.testing.assert_allclose(end.twist, 0.0, atol=1e-15)
    # First motion along +y.
    early = traj.sample(0.1)
    assert early.twist[1] > 0 and abs(early.twist[0]) < 1e-15
    after = traj.sample(traj.duration + 1.0)
    assert after.phase == "rest"
    np.testing.assert_allclose(after.pose, [1.0, 0.4, 0.0], atol=1e-12)
    np.testing.assert_array_equal(after.twist, 0.0)
    np.testing.assert_array_equal(after.acc, 0.0)
    # phi stays 0 with zero rates throughout.
    g = traj.sample_grid()
    np.testing.assert_array_equal(g.pose[:, 2], 0.0)
    np.testing.assert_array_equal(g.twist[:, 2], 0.0)
    np.testing.assert_array_equal(g.acc[:, 2], 0.0)


def test_time_grid_per_design() -> None:
    traj = from_params(DEFAULT)
    t = traj.time_grid()
    k = np.arange(t.size)
    np.testing.assert_array_equal(t, k * 0.005)  # integer k times dt, bit-exact
    assert t[-1] >= traj.duration > t[-2]
    assert t.size == math.ceil(T_PAPER / 0.005) + 1  # 679 rows, last at 3.39 s
    g = traj.sample_grid()
    assert g.t.shape == (t.size,) and g.pose.shape == (t.size, 3)
    assert g.twist.shape == (t.size, 3) and g.acc.shape == (t.size, 3)
    assert g.phase[-1] == "rest"
    np.testing.assert_allclose(g.pose[-1], [1.0, 0.4, 0.0], atol=1e-12)
    np.testing.assert_array_equal(g.twist[-1], 0.0)
    # A grid landing exactly on T has no rest row: dt = T / 4 is exact by construction.
    t4 = traj.time_grid(traj.duration / 4.0)
    assert t4[-1] >= traj.duration and t4[-2] < traj.duration


def test_cruise_speed_and_corner_acceleration() -> None:
    traj = from_params(DEFAULT)
    g = traj.sample_grid()
    speed = np.linalg.norm(g.twist[:, :2], axis=1)
    steady = (g.phase == "cruise") | (g.phase == "corner")
    # Cruise speed exactly v (closed form; 1e-12 covers round-off).
    np.testing.assert_allclose(speed[steady], 0.2, atol=1e-12)
    acc = np.linalg.norm(g.acc[:, :2], axis=1)
    np.testing.assert_allclose(acc[g.phase == "cruise"], 0.0, atol=1e-12)
    # Centripetal acceleration v^2 / r = 1.6 m/s^2 in the corners.
    np.testing.assert_allclose(acc[g.phase == "corner"], 0.2**2 / 0.025, atol=1e-12)
    assert np.all(speed <= 0.2 * (1 + 1e-12))
    # Linear ramp: constant tangential acceleration +-v / t_r = 1 m/s^2.
    ramp = g.phase == "ramp"
    np.testing.assert_allclose(acc[ramp], 1.0, atol=1e-12)


def test_velocity_and_acceleration_match_finite_differences() -> None:
    # Central differences of the exact positions with h = 1e-4 s, at times more than
    # 2h from every breakpoint (acceleration jumps at arc joins and linear-ramp ends).
    # Truncation: velocity h^2/6 max|jerk|, acceleration h^2/12 max|snap|. Largest
    # jerk: quintic ramp v/t_r^2 max|S''| = 5 * 5.77 = 29 m/s^3, corner v^3/r^2 =
    # 12.8 m/s^3 -> 5e-8 m/s. Largest snap: quintic v/t_r^3 * 60 = 1500 m/s^4, corner
    # v^4/r^3 = 102 m/s^4 -> 1.3e-6 m/s^2. Round-off: ~2 eps |p| / (2h) = 2e-12 m/s and
    # ~4 eps |p| / h^2 = 1e-7 m/s^2. Tolerances 1e-7 m/s and 5e-6 m/s^2.
    h = 1e-4
    for ramp in ("linear", "quintic"):
        traj = from_params(TrajectoryParams(ramp=ramp))
        t = np.linspace(h, traj.duration - h, 4001)
        bp = traj.breakpoints
        t = t[np.min(np.abs(t[:, None] - bp[None, :]), axis=1) > 2 * h]
        s = traj.sample_many(t)
        sp = traj.sample_many(t + h)
        sm = traj.sample_many(t - h)
        np.testing.assert_allclose((sp.pose - sm.pose) / (2 * h), s.twist, atol=1e-7)
        np.testing.assert_allclose((sp.pose - 2 * s.pose + sm.pose) / h**2, s.acc, atol=5e-6)
        # Velocity is the FD of position also across breakpoints (it is C^0 there).
        tb = bp[(bp > h) & (bp < traj.duration - h)]
        sb = traj.sample_many(tb)
        fd = (traj.sample_many(tb + h).pose - traj.sample_many(tb - h).pose) / (2 * h)
        # Across a jump of acceleration the FD error is O(h |jump|) <= 1e-4 * 2.6 m/s^2.
        np.testing.assert_allclose(fd, sb.twist, atol=3e-4)


def test_cw_mirrors_ccw() -> None:
    ccw = from_params(DEFAULT).sample_grid()
    cw_params = TrajectoryParams(direction="cw")
    cw = from_params(cw_params).sample_grid()
    x1 = DEFAULT.start[0]
    mirror = np.array([-1.0, 1.0, -1.0])  # x -> 2 x1 - x, y -> y, phi -> -phi (= 0)
    np.testing.assert_array_equal(cw.t, ccw.t)
    # Both are closed-form with the same arithmetic up to the mirror: 1e-12.
    np.testing.assert_allclose(cw.pose, ccw.pose * mirror + [2 * x1, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(cw.twist, ccw.twist * mirror, atol=1e-12)
    np.testing.assert_allclose(cw.acc, ccw.acc * mirror, atol=1e-12)
    np.testing.assert_array_equal(cw.phase, ccw.phase)
    # The cw square lies on the right of p1 and its corners turn right.
    assert np.all(cw.pose[:, 0] >= x1 - 1e-12)
    np.testing.assert_allclose(rounded_box_distance(cw.pose[:, :2], cw_params), 0.0, atol=1e-9)
    assert all(pc.sweep < 0 for pc in rounded_square(cw_params).pieces if pc.kind == "arc")


def test_phases_where_the_geometry_says() -> None:
    traj = from_params(DEFAULT)
    g = traj.sample_grid()
    assert set(g.phase) <= set(PHASES)
    T = traj.duration
    ramp_expected = (g.t < 0.2) | ((g.t >= T - 0.2) & (g.t <= T))
    np.testing.assert_array_equal(g.phase == "ramp", ramp_expected)
    assert np.all(g.phase[g.t > T] == "rest")
    moving = ~ramp_expected & (g.t <= T)
    xy = g.pose[:, :2]
    # A row exactly at an arc's entry counts as 'corner' (a join belongs to the next
    # piece), so compare with closed / open corner regions (1e-12 m: round-off).
    corner = g.phase == "corner"
    cruise = g.phase == "cruise"
    np.testing.assert_array_equal(corner | cruise, moving)
    assert np.all(on_corner_arc(xy[corner], DEFAULT, margin=1e-12))
    assert not np.any(on_corner_arc(xy[cruise], DEFAULT, margin=-1e-12))
    # On the corner arcs the distance to the nearest arc centre is r (1e-12: closed form).
    xmin, xmax, ymin, ymax = square_box(DEFAULT)
    r = DEFAULT.corner_radius
    centres = np.array(
        [[xmin + r, ymin + r], [xmin + r, ymax - r], [xmax - r, ymin + r], [xmax - r, ymax - r]]
    )
    c = xy[g.phase == "corner"]
    dist = np.min(np.linalg.norm(c[:, None, :] - centres[None], axis=2), axis=1)
    np.testing.assert_allclose(dist, r, atol=1e-12)
    # Each corner takes (pi r / 2) / v = 0.196 s: 39 or 40 rows, four corners.
    n_corner = np.count_nonzero(g.phase == "corner")
    assert 4 * 39 <= n_corner <= 4 * 40
    # The ramp down starts at the exit of the last corner: the last corner row is just
    # before T - 0.2 s and the row after it is a ramp row.
    last = np.flatnonzero(g.phase == "corner")[-1]
    assert g.t[last] < T - 0.2 <= g.t[last + 1] and g.phase[last + 1] == "ramp"
    assert traj.profile.time_at(traj.path.breaks[-2]) == pytest.approx(T - 0.2, abs=1e-12)


def test_quintic_ramp_has_zero_acceleration_at_ramp_ends() -> None:
    traj = from_params(TrajectoryParams(ramp="quintic"))
    T = traj.duration
    for t in (0.0, 0.2, T - 0.2, T):
        s = traj.sample(t)
        # The straight pieces carry the ramps, so acceleration = uddot * tangent; the
        # 3-4-5 profile has S'(0) = S'(1) = 0 exactly; 1e-12 for round-off.
        np.testing.assert_allclose(s.acc, 0.0, atol=1e-12)
    prof = traj.profile
    # Same ramp distance as the linear ramp, same duration.
    assert prof.ramp_distance == pytest.approx(0.02, abs=1e-15)
    assert T == pytest.approx(T_PAPER, abs=1e-12)
    u = prof.evaluate(np.array([0.2, T - 0.2, T]))
    np.testing.assert_allclose(u.u, [0.02, L_PAPER - 0.02, L_PAPER], atol=1e-12)
    np.testing.assert_allclose(u.udot, [0.2, 0.2, 0.0], atol=1e-12)
    # Acceleration continuous through the ramp ends (left/right limits 1e-9 s apart;
    # |jerk| <= 29 m/s^3 there, so the difference is < 1e-7 m/s^2).
    for t in (0.2, T - 0.2):
        a = prof.evaluate(np.array([t - 1e-9, t + 1e-9])).uddot
        np.testing.assert_allclose(a, 0.0, atol=1e-7)
    # Peak |uddot| = 15/8 v / t_r at mid-ramp.
    tt = np.linspace(0.0, 0.2, 2001)
    assert np.max(prof.evaluate(tt).uddot) == pytest.approx(1.875, abs=1e-12)
    assert np.all(np.linalg.norm(traj.sample_grid().twist[:, :2], axis=1) <= 0.2 * (1 + 1e-12))


def test_speed_profile_linear_closed_form() -> None:
    prof = SpeedProfile(1.0, 0.5, 0.4, "linear")
    # a = v / t_r = 1.25 m/s^2; u(0.2) = a 0.2^2 / 2 = 0.025 m; T = 1 / 0.5 + 0.4 = 2.4 s.
    pt = prof.evaluate(np.array([-1.0, 0.2, 1.0, 2.3, 2.4, 3.0]))
    np.testing.assert_allclose(
        pt.u, [0.0, 0.025, 0.1 + 0.5 * 0.6, 1.0 - 0.00625, 1.0, 1.0], atol=1e-15
    )
    np.testing.assert_allclose(pt.udot, [0.0, 0.25, 0.5, 0.125, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(pt.uddot, [0.0, 1.25, 0.0, -1.25, -1.25, 0.0], atol=1e-15)
    for u in (0.0, 0.01, 0.5, 0.95, 1.0):
        assert float(prof.evaluate(prof.time_at(u)).u) == pytest.approx(u, abs=1e-12)


def test_too_short_for_ramps_names_the_key() -> None:
    with pytest.raises(ConfigError) as e:
        SpeedProfile(0.01, 0.2, 0.2)  # needs 0.04 m for the two ramps
    assert e.value.key == "trajectory.side"
    # Ramp distance longer than a straight part of the square: d = 0.05 > 0.12 - 0.1.
    with pytest.raises(ConfigError) as e:
        rounded_square(TrajectoryParams(side=0.12, corner_radius=0.05, speed=0.5))
    assert e.value.key == "trajectory.side"


def test_polygon_and_circle() -> None:
    tri = polygon([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]], 0.1, start_offset=0.05)
    assert tri.is_closed
    assert sum(1 for k in tri.kinds if k == "arc") == 3
    # Total turn 2 pi of arcs with radius 0.1 -> arcs 0.2 pi long; straights are the
    # perimeter minus the tangent lengths r tan(turn/2) of each corner, twice.
    turns = np.array([math.pi / 2, 3 * math.pi / 4, 3 * math.pi / 4])
    expected = 2 + math.sqrt(2) - 2 * np.sum(0.1 * np.tan(turns / 2)) + 0.1 * 2 * math.pi
    assert tri.length == pytest.approx(expected, abs=1e-12)
    np.testing.assert_allclose(tri.start, [0.1 * math.tan(math.pi / 4) + 0.05, 0.0], atol=1e-15)
    with pytest.raises(ConfigError):
        polygon([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]], 1.0)
    c = circle((1.0, 2.0), 0.5, start_angle=math.pi / 2, direction="cw")
    assert c.length == pytest.approx(math.pi, abs=1e-15)
    np.testing.assert_allclose(c.start, [1.0, 2.5], atol=1e-15)
    np.testing.assert_allclose(c.evaluate(0.0).dp, [1.0, 0.0], atol=1e-15)  # cw at the top
    traj = Trajectory.build(c, speed=0.3, ramp_time=0.5, ramp="quintic")
    g = traj.sample_grid()
    assert np.all(g.phase[(g.t >= 0.5) & (g.t < traj.duration - 0.5)] == "corner")
    np.testing.assert_allclose(g.pose[-1, :2], [1.0, 2.5], atol=1e-12)


def test_grid_is_reproducible() -> None:
    a = from_params(DEFAULT).sample_grid()
    b = from_params(DEFAULT).sample_grid()
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)


# ------------------------------------------------------------------------------ property


@st.composite
def square_params(draw: st.DrawFn) -> TrajectoryParams:
    r = draw(st.floats(0.005, 0.2))
    speed = draw(st.floats(0.02, 1.0))
    ramp_time = draw(st.floats(0.02, 1.0))
    d = speed * ramp_time / 2.0
    extra = draw(st.floats(0.0, 0.5))
    side = 2.0 * r + d + extra  # the ramp distance fits on a straight part
    return TrajectoryParams(
        start=(draw(st.floats(-1.0, 2.0)), draw(st.floats(-1.0, 2.0))),
        side=side,
        corner_radius=r,
        speed=speed,
        ramp_time=ramp_time,
        ramp=draw(st.sampled_from(["linear", "quintic"])),
        direction=draw(st.sampled_from(["ccw", "cw"])),
        dt=min(draw(st.floats(0.002, 0.05)), ramp_time / 2.0),
    )  # each ramp >= 2 steps


@settings(max_examples=60, deadline=None)
@given(square_params())
def test_random_squares_close_and_never_exceed_cruise_speed(p: TrajectoryParams) -> None:
    traj = from_params(p)
    L = 4 * (p.side - 2 * p.corner_radius) + 2 * math.pi * p.corner_radius
    # Sums of a few lengths: relative round-off ~1e-15; polygon() drops straight parts
    # shorter than 1e-12 m * max(1, |coordinates|) (<= 3e-12 m here), hence 1e-11 m.
    assert traj.path.length == pytest.approx(L, rel=1e-12, abs=1e-11)
    g = traj.sample_grid()
    # Start and end at p1 and at rest. The end is reached through every piece of the
    # path (positions ~1 m, sums of up to 8 lengths and an arc's cos/sin): hypothesis
    # found an end 1.0000007e-12 m off (~4500 ulps of 1 m), so 1e-11 m; the start is
    # exact to 1e-12.
    np.testing.assert_allclose(g.pose[0, :2], p.start, atol=1e-12)
    np.testing.assert_allclose(traj.sample(traj.duration).pose[:2], p.start, atol=1e-11)
    np.testing.assert_allclose(g.pose[-1, :2], p.start, atol=1e-11)
    np.testing.assert_allclose(g.twist[[0, -1]], 0.0, atol=1e-12)
    speed = np.linalg.norm(g.twist[:, :2], axis=1)
    assert np.all(speed <= p.speed * (1 + 1e-12))
    # And the whole grid lies on the rounded square.
    np.testing.assert_allclose(rounded_box_distance(g.pose[:, :2], p), 0.0, atol=1e-9)


# ------------------------------------------------------------------ the motion kinds


def test_every_path_and_the_motion_file_have_a_builder() -> None:
    # the package imports the modules that register (rrr_pin/__init__), so the table holds
    # every [trajectory] path value and the motion file, each by its own module
    from rrr_pin.params import PATHS
    from rrr_pin.trajectory import MOTION_KINDS

    assert sorted(MOTION_KINDS) == sorted((*PATHS, "motion"))
    homes = {k: b.__module__ for k, b in MOTION_KINDS.items()}
    assert homes["dxf"] == "rrr_pin.dxf_path" and homes["waypoints"] == "rrr_pin.waypoints"
    assert homes["motion"] == "rrr_pin.motion_file"
    assert homes["square"] == homes["circle"] == "rrr_pin.trajectory"


def test_unregistered_kind_is_a_config_error(monkeypatch) -> None:
    from rrr_pin import trajectory

    monkeypatch.delitem(trajectory.MOTION_KINDS, "circle")
    with pytest.raises(ConfigError, match="no builder is registered for 'circle'") as e:
        from_params(TrajectoryParams(path="circle"))
    assert e.value.key == "trajectory.path"


def test_a_second_module_cannot_take_a_kind() -> None:
    from rrr_pin.trajectory import MOTION_KINDS, register_motion_kind

    def _build(params, robot=None, check=False):  # another function than the held one
        raise AssertionError("not called")

    held = MOTION_KINDS["dxf"]
    with pytest.raises(ValueError, match="motion kind 'dxf' is held by rrr_pin.dxf_path._build"):
        register_motion_kind("dxf", _build)
    register_motion_kind("dxf", held)  # the same builder again (a reload) is no clash
    assert MOTION_KINDS["dxf"] is held


def test_three_rrr_params_is_deprecated_and_unused() -> None:
    # still importable and answering as before, with a warning pointing to the member
    small = RobotParams(platform_radius=0.1)
    with pytest.warns(DeprecationWarning, match="angular_radius"):
        assert three_rrr_params(small) is small
    with pytest.warns(DeprecationWarning):
        assert three_rrr_params(robots.mechanism("3rrr", small)) is small
    with pytest.warns(DeprecationWarning):
        assert three_rrr_params(robots.mechanism("five_bar")) is None
    # the package calls it nowhere (the mechanism's angular_radius replaced it)
    package = pathlib.Path(robots.__file__).resolve().parent.parent
    texts = {f: f.read_text(encoding="utf-8") for f in sorted(package.rglob("*.py"))}
    callers = [
        str(f.relative_to(package))
        for f, text in texts.items()
        if "three_rrr_params" in text  # (parse only the files that name it)
        and any(
            isinstance(n, ast.Call)
            and getattr(n.func, "id", getattr(n.func, "attr", None)) == "three_rrr_params"
            for n in ast.walk(ast.parse(text))
        )
    ]
    assert package / "trajectory.py" in texts  # the search sees the package
    assert not callers, callers


def test_path_mechanism_of_none_and_params_is_the_default_kinds() -> None:
    small = RobotParams(platform_radius=0.1)
    assert path_mechanism(None) == robots.mechanism(robots.DEFAULT_KIND)
    assert path_mechanism(small) == robots.mechanism(robots.DEFAULT_KIND, small)
    assert path_mechanism(small).angular_radius == 0.1
    five_bar = robots.mechanism("five_bar")
    assert path_mechanism(five_bar) is five_bar
