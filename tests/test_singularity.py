"""Singularity measures (``Mechanism.singularity_measures``) of the 3-RRR and the
five-bar, and the run's summary key ``singularity``.

Each measure is checked against a second route to the same quantity (the triangle of a
leg by Heron's formula, finite differences of the inverse kinematics, the elbows as
circle intersections), and its limit against the rows' refusals: along a walk toward
each singularity, ``rows()`` accepts exactly the poses whose measure is at or above the
limit.
"""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from rrr_pin.errors import ParallelSingularityError, SerialSingularityError
from rrr_pin.mechanism import Mechanism, SingularityMeasure
from rrr_pin.params import Config, TrajectoryParams, config_from_dict
from rrr_pin.redundancy.planner import task_motion
from rrr_pin.robots.five_bar import FiveBar
from rrr_pin.robots.three_rrr import ThreeRRR
from rrr_pin.robots.three_rrr.kinematics import (
    PARALLEL_COND_MAX,
    SERIAL_TOL,
    inverse_kinematics,
    platform_jacobians,
)
from rrr_pin.run import run, singularity_stats
from rrr_pin.summary import SingularityStat, Summary
from rrr_pin.trajectory import from_params

REF = Path(__file__).parent / "data" / "summary"
#: Bound on one console-script call [s] (about 3 s idle).
TIMEOUT_S = 300
#: Levels of a walk toward a singularity, as multiples of the limit: from 1.5 down to
#: 0.5 by 1 % steps, so the first refused pose is about 1 % of the limit below it, far
#: outside the round-off of either route (1e-9 of the limit at most, below).
LEVELS = 1.5 - 0.01 * np.arange(101)


def _grid_rows(robot: Mechanism, config: Config):
    traj = from_params(config.trajectory, robot=robot)
    smp = traj.sample_grid()
    return smp.t, robot.rows(smp.t, *task_motion(robot, smp), "none")


def _at_rest(robot: Mechanism, pose) -> object:
    """``robot.rows`` of one pose at rest (raises the refusal's KinematicsError)."""
    pose = np.atleast_2d(np.asarray(pose, float))
    zero = np.zeros_like(pose)
    return robot.rows(np.zeros(1), pose, zero, zero)


def _heron_sin(l1: float, l2: float, d: np.ndarray) -> np.ndarray:
    """|sin| of the angle at the elbow of the triangle with sides l1, l2 (at the elbow)
    and d (base to end), by Heron's formula in Kahan's stable form: 2 area / (l1 l2)."""
    d = np.asarray(d, float)
    sides = np.sort(np.stack(np.broadcast_arrays(l1, l2, d), axis=-1), axis=-1)[..., ::-1]
    a, b, c = sides[..., 0], sides[..., 1], sides[..., 2]
    prod = (a + (b + c)) * (c - (a - b)) * (c + (a - b)) * (a + (b - c))
    return 0.5 * np.sqrt(np.maximum(prod, 0.0)) / (l1 * l2)


def _by_name(measures) -> dict:
    return {m.name: m for m in measures}


# ---------------------------------------------------------------------------------------
# 3-RRR


def _three_rrr_parallel_fd(robot: ThreeRRR, pose: np.ndarray, h: float = 1e-6) -> float:
    """1 / cond of the dimensionless platform Jacobian from central differences of the
    inverse kinematics: J = d theta / d pose, A = D J with D = diag(l1 sin(beta_i -
    theta_i)) (dotting the leg's closure rate with u_i: u_i . Ad_i = l1 sin(beta_i -
    theta_i) thetad_i), then A's third column over the platform radius."""
    p = robot.params
    J = np.empty((3, 3))
    for j in range(3):
        e = np.zeros(3)
        e[j] = h
        tp = inverse_kinematics(p, pose + e, check_singularity=False).theta
        tm = inverse_kinematics(p, pose - e, check_singularity=False).theta
        J[:, j] = np.angle(np.exp(1j * (tp - tm))) / (2.0 * h)  # the difference wrapped
    kin = inverse_kinematics(p, pose, check_singularity=False)
    A = np.diag(p.l1 * np.sin(kin.beta - kin.theta)) @ J
    return float(1.0 / np.linalg.cond(A @ np.diag([1.0, 1.0, 1.0 / p.platform_radius])))


def _three_rrr_parallel_one_row(robot: ThreeRRR, pose) -> float:
    """1 / cond by the one-row path: the scalar inverse kinematics (no parallel check)
    and ``platform_jacobians``' A, its third column over the platform radius."""
    p = robot.params
    kin = inverse_kinematics(p, pose, check_singularity=False)
    A, _ = platform_jacobians(p, pose, kin)
    return float(1.0 / np.linalg.cond(A @ np.diag([1.0, 1.0, 1.0 / p.platform_radius])))


#: Poses from the paper's path's centre rotated toward its parallel singularity
#: (phi* = 0.8957 rad at (0.866, 0.5) m): 1 / cond from 0.76 down to 1.2e-3.
NEAR_PARALLEL_PHI = (0.0, 0.5, 0.8, 0.85, 0.88, 0.89, 0.895)


def test_three_rrr_measures_cross_checked():
    """On the paper run's grid rows and on poses near a parallel singularity: serial_i
    equals |sin(beta_i - theta_i)| of the scalar row-by-row inverse kinematics (1e-13:
    the same angle by Python floats instead of numpy, a few ulps of values of order 1)
    and the elbow angle of the leg's triangle by Heron's formula (1e-10 relative: the
    elbow angle from |G_i A_i| alone, its round-off ~1e-15 over sin values >= 0.5 here);
    parallel equals 1 / cond from finite differences of the inverse kinematics
    (h = 1e-6: J's entries err by ~eps / h + h^2 = 2e-10 relative, which moves sigma_min
    by as much of sigma_max (Weyl), so 1 / cond by ~2e-10 (1 + cond) relative; allowed
    1e-8 (1 + cond))."""
    robot = ThreeRRR()
    p = robot.params
    t, rows = _grid_rows(robot, Config())
    near = np.array([[0.8660254037844386, 0.5, phi] for phi in NEAR_PARALLEL_PHI])
    zero = np.zeros_like(near)
    extra = robot.rows(np.arange(len(near), dtype=float), near, zero, zero)
    G = p.base_points[:, :2]
    worst = {"ik": 0.0, "heron": 0.0, "fd": 0.0}
    for r, stride in ((rows, 7), (extra, 1)):
        m = _by_name(robot.singularity_measures(r))
        assert list(m) == ["serial1", "serial2", "serial3", "parallel"]
        pose = r.pose
        for k in range(0, len(pose), stride):
            kin = inverse_kinematics(p, pose[k], check_singularity=False)
            ik = np.abs(np.sin(kin.beta - kin.theta))
            heron = _heron_sin(p.l1, p.l2, np.linalg.norm(kin.A - G, axis=1))
            for i in range(3):
                value = m[f"serial{i + 1}"].values[k]
                worst["ik"] = max(worst["ik"], abs(value - ik[i]))
                worst["heron"] = max(worst["heron"], abs(value - heron[i]) / heron[i])
            fd = _three_rrr_parallel_fd(robot, pose[k])
            value = m["parallel"].values[k]
            rel = abs(value - fd) / fd
            assert rel <= 1e-8 * (1.0 + 1.0 / fd), (k, value, fd)
            worst["fd"] = max(worst["fd"], rel)
        assert np.all(m["parallel"].values > 0) and np.all(m["parallel"].values <= 1)
    assert worst["ik"] <= 1e-13 and worst["heron"] <= 1e-10, worst
    # the walk toward the singularity reached 1 / cond ~ 1e-3 (cond ~ 1e3)
    assert _by_name(robot.singularity_measures(extra))["parallel"].values[-1] < 2e-3


def test_three_rrr_measures_name_their_limits():
    robot = ThreeRRR()
    _, rows = _grid_rows(robot, Config())
    m = _by_name(robot.singularity_measures(rows))
    for i in (1, 2, 3):
        s = m[f"serial{i}"]
        assert (s.kind, s.limit, s.definition) == (
            "serial",
            SERIAL_TOL,
            f"|sin(beta{i} - theta{i})|",
        )
        assert s.values.shape == (len(rows.pose),)
    par = m["parallel"]
    assert par.kind == "parallel" and par.limit == 1.0 / PARALLEL_COND_MAX
    assert "1 / cond" in par.definition and "platform_radius" in par.definition
    # every row of rows() is at or above every limit (or rows() would have refused it)
    assert all(np.all(x.values >= x.limit) for x in m.values())


def _walk(robot: Mechanism, poses, formula, name: str, error: type):
    """rows() of each pose at rest: accepted exactly where ``formula`` >= the measure's
    limit; returns (last accepted's measure, first refused's formula value, limit)."""
    accepted, values, limit = [], [], None
    for pose in poses:
        f = formula(pose)
        try:
            m = _by_name(robot.singularity_measures(_at_rest(robot, pose)))[name]
        except error:
            accepted.append(False)
            values.append(f)
            continue
        limit = m.limit
        # the measure is the formula's quantity: 1e-9 relative (round-off, amplified by at
        # most 1e4 near the parallel limit, or by the elbow's acos near a stretched leg)
        assert abs(m.values[0] - f) <= 1e-9 * f, (pose, m.values[0], f)
        accepted.append(True)
        values.append(float(m.values[0]))
    assert limit is not None
    acc = np.array(accepted)
    first = int(np.argmin(acc))
    assert acc[0] and not acc[first] and acc[:first].all() and not acc[first:].any()
    assert all((v >= limit) == a for v, a in zip(values, acc, strict=True))
    return values[first - 1], values[first], limit


def test_three_rrr_serial_limit_is_the_refusal():
    """Leg 1 stretched: the platform moved (phi = 0) along G_1 A_1 away from G_1, |G_1
    A_1| = d(eps) = sqrt(l1^2 + l2^2 + 2 l1 l2 cos(eps)) for sin(eps) at LEVELS of the
    limit; the formula: the elbow's |sin| by Heron's formula from |G_1 A_1|."""
    robot = ThreeRRR()
    p = robot.params
    g1, a1 = p.base_points[0, :2], p.platform_points[0]
    centre = np.array([0.8660254037844386, 0.5])
    u = (centre + a1 - g1) / np.linalg.norm(centre + a1 - g1)
    poses = []
    for q in LEVELS * SERIAL_TOL:
        d = math.sqrt(p.l1**2 + p.l2**2 + 2.0 * p.l1 * p.l2 * math.sqrt(1.0 - q * q))
        poses.append(np.array([*(g1 + d * u - a1), 0.0]))

    def heron(pose):
        return float(_heron_sin(p.l1, p.l2, np.linalg.norm(pose[:2] + a1 - g1)))

    last, first, limit = _walk(robot, poses, heron, "serial1", SerialSingularityError)
    assert limit == SERIAL_TOL and last >= limit > first
    with pytest.raises(SerialSingularityError) as e:
        _at_rest(robot, poses[51])
    assert e.value.leg == 1


def test_three_rrr_parallel_limit_is_the_refusal():
    """The platform at the path's centre turned toward phi* (det A = 0 between
    NEAR_PARALLEL_PHI's last pose and 0.9 rad, found by bisection), at 1 / cond ~ LEVELS
    of the limit (phi* - level / slope, the slope by a difference 1e-3 rad before phi*);
    the formula: 1 / cond by the one-row path (its round-off ~eps cond relative, 1e-12
    at the limit)."""
    robot = ThreeRRR()
    p = robot.params
    x, y = 0.8660254037844386, 0.5

    def det(phi):
        kin = inverse_kinematics(p, [x, y, phi], check_singularity=False)
        return float(np.linalg.det(platform_jacobians(p, [x, y, phi], kin)[0]))

    lo, hi = NEAR_PARALLEL_PHI[-1], 0.9
    assert det(lo) * det(hi) < 0
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if det(mid) * det(hi) < 0 else (lo, mid)
    slope = _three_rrr_parallel_one_row(robot, [x, y, lo - 1e-3]) / 1e-3
    limit = 1.0 / PARALLEL_COND_MAX
    poses = [np.array([x, y, lo - q / slope]) for q in LEVELS * limit]

    last, first, got = _walk(
        robot,
        poses,
        lambda pose: _three_rrr_parallel_one_row(robot, pose),
        "parallel",
        ParallelSingularityError,
    )
    assert got == limit and last >= limit > first
    assert 0.95 * limit < last and first > 0.95 * limit  # the walk's 1 % steps, ~linear


# ---------------------------------------------------------------------------------------
# five-bar


def _five_bar_elbows(robot: FiveBar, C: np.ndarray) -> np.ndarray:
    """(N, 2, 2) elbows B_i as the intersection of the circles |B - G_i| = l1 and |B - C|
    = l2 (the radical line), the one on the leg's working-mode side: z((B_i - G_i) x (C -
    G_i)) has the sign of w_i."""
    p = robot.params
    G = np.array([[0.0, 0.0], [p.base_distance, 0.0]])
    out = np.empty((len(C), 2, 2))
    for i in range(2):
        v = C - G[i]
        d = np.linalg.norm(v, axis=1)
        e = v / d[:, None]
        a = (p.l1**2 - p.l2**2 + d * d) / (2.0 * d)
        h = np.sqrt(p.l1**2 - a * a)
        perp = np.stack([-e[:, 1], e[:, 0]], axis=1)
        # (B - G) x (C - G) = -h d for B on the +perp side
        side = -float(p.working_mode[i])
        out[:, i] = G[i] + a[:, None] * e + side * h[:, None] * perp
    return out


def _five_bar_formulas(robot: FiveBar, C: np.ndarray):
    """(serial (N, 2), parallel (N,)) from the elbows of :func:`_five_bar_elbows`:
    |z((B_i - G_i) x (C - B_i))| / (l1 l2) and |z((C - B_1) x (C - B_2))| / l2^2."""
    p = robot.params
    G = np.array([[0.0, 0.0], [p.base_distance, 0.0]])
    B = _five_bar_elbows(robot, C)
    prox = B - G[None]
    dist = C[:, None, :] - B

    def cross(a, b):
        return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]

    serial = np.abs(cross(prox, dist)) / (p.l1 * p.l2)
    parallel = np.abs(cross(dist[:, 0], dist[:, 1])) / p.l2**2
    return serial, parallel


def test_five_bar_measures_cross_checked():
    """The five-bar's run rows: serial_i and parallel equal the elbows' cross products
    (circle intersections, a construction independent of the inverse kinematics' atan2
    and acos) to 1e-12 (values of order 0.1-1 from a dozen operations on lengths of order
    1), serial_i Heron's elbow angle too (1e-10 relative, as the 3-RRR's)."""
    robot = FiveBar()
    config = config_from_dict({"robot": {"kind": "five_bar"}})
    _, rows = _grid_rows(robot, config)
    m = _by_name(robot.singularity_measures(rows))
    assert list(m) == ["serial1", "serial2", "parallel"]
    assert [x.kind for x in m.values()] == ["serial", "serial", "parallel"]
    serial, parallel = _five_bar_formulas(robot, rows.pose)
    err_s = max(np.max(np.abs(m[f"serial{i + 1}"].values - serial[:, i])) for i in range(2))
    err_p = float(np.max(np.abs(m["parallel"].values - parallel)))
    assert err_s <= 1e-12 and err_p <= 1e-12, (err_s, err_p)
    p = robot.params
    G = np.array([[0.0, 0.0], [p.base_distance, 0.0]])
    for i in range(2):
        heron = _heron_sin(p.l1, p.l2, np.linalg.norm(rows.pose - G[i], axis=1))
        assert np.max(np.abs(m[f"serial{i + 1}"].values - heron) / heron) <= 1e-10
    assert m["parallel"].limit == 1e-3 and "dimensionless" in m["parallel"].definition
    assert m["serial1"].definition == "|sin(beta1 - theta1)|"
    assert all(np.all(x.values >= x.limit) for x in m.values())


def test_five_bar_serial_limit_is_the_refusal():
    """Leg 1 stretched: C along G_1 -> the default start, |G_1 C| = d(eps) at LEVELS."""
    robot = FiveBar()
    p = robot.params
    u = np.array([0.335, 1.345]) / np.hypot(0.335, 1.345)
    poses = []
    for q in LEVELS * 1e-3:
        d = math.sqrt(p.l1**2 + p.l2**2 + 2.0 * p.l1 * p.l2 * math.sqrt(1.0 - q * q))
        poses.append(d * u)

    def heron(pose):
        return float(_heron_sin(p.l1, p.l2, np.linalg.norm(pose)))

    last, first, limit = _walk(robot, poses, heron, "serial1", SerialSingularityError)
    assert limit == 1e-3 and last >= limit > first


def test_five_bar_parallel_limit_is_the_refusal():
    """The distal links aligned near (0.25, 0.661) m: C down the line x = 0.25 toward
    the y* where they align (bisection on the cross product's sign), at LEVELS of the
    limit (linear in y - y* there)."""
    robot = FiveBar()
    x = 0.5 * robot.params.base_distance

    def signed(y):
        B = _five_bar_elbows(robot, np.array([[x, y]]))[0]
        a, b = np.array([x, y]) - B[0], np.array([x, y]) - B[1]
        return float(a[0] * b[1] - a[1] * b[0])

    lo, hi = 0.9, 0.5
    assert signed(lo) * signed(hi) < 0
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if signed(mid) * signed(hi) < 0 else (lo, mid)
    assert abs(lo - 0.661) < 1e-3  # the documented place
    slope = _five_bar_formulas(robot, np.array([[x, lo + 1e-3]]))[1][0] / 1e-3
    poses = [np.array([x, lo + q / slope]) for q in LEVELS * 1e-3]
    last, first, limit = _walk(
        robot,
        poses,
        lambda pose: float(_five_bar_formulas(robot, pose[None])[1][0]),
        "parallel",
        ParallelSingularityError,
    )
    assert limit == 1e-3 and last >= limit > first


# ---------------------------------------------------------------------------------------
# The summary's key


def test_paper_run_reports_its_measures(paper_run):
    """Four entries, each the minimum over the run's rows (those after the motion too)
    of the measure recomputed from the result table, at its time."""
    entries = paper_run.report.singularity
    assert entries is not None and [e.name for e in entries] == [
        "serial1",
        "serial2",
        "serial3",
        "parallel",
    ]
    c = paper_run.columns
    t = np.asarray(c["t"])
    robot = ThreeRRR()
    rows = robot.rows(
        t, *(np.column_stack([c[k + d] for k in ("x", "y", "phi")]) for d in ("", "d", "dd"))
    )
    assert len(rows.pose) == paper_run.report.steps
    for e, m in zip(entries, robot.singularity_measures(rows), strict=True):
        assert isinstance(e, SingularityStat)
        assert (e.name, e.kind, e.definition, e.limit) == (m.name, m.kind, m.definition, m.limit)
        assert e.min >= e.limit and e.min == float(m.values.min())
        assert e.t_min in t and e.t_min == t[int(np.argmin(m.values))]
    d = paper_run.summary
    assert list(d)[-2:] == ["wall_time_s", "singularity"]
    assert d["singularity"][3] == entries[3].to_dict()
    assert set(d["singularity"][0]) == {"name", "kind", "definition", "limit", "min", "t_min"}


def test_singularity_stats_takes_the_first_of_equal_minima():
    class Flat(ThreeRRR):
        def singularity_measures(self, rows):
            return (SingularityMeasure("m", "serial", np.array([0.5, 0.2, 0.3, 0.2]), 0.1, "f"),)

    got = singularity_stats(Flat(), None, np.array([0.0, 0.1, 0.2, 0.3]))
    assert got == (SingularityStat("m", "serial", "f", 0.1, 0.2, 0.1),)


def test_five_bar_run_reports_three_measures():
    short = {"side": 0.1, "corner_radius": 0.02, "dt": 0.01}
    res = run(config_from_dict({"robot": {"kind": "five_bar"}, "trajectory": short}))
    entries = res.report.singularity
    assert [e.name for e in entries] == ["serial1", "serial2", "parallel"]
    assert all(e.min >= e.limit for e in entries)
    assert all(e.t_min in res.columns["t"] for e in entries)


SHORT = TrajectoryParams(side=0.08, corner_radius=0.02, speed=0.1, dt=0.01)


def test_a_mechanism_without_measures_writes_null(monkeypatch):
    """The default member (MechanismError) gives null, the rest of the summary as ever."""
    monkeypatch.setattr(ThreeRRR, "singularity_measures", Mechanism.singularity_measures)
    res = run(Config(trajectory=SHORT))
    assert res.report.singularity is None and res.summary["singularity"] is None
    assert list(res.summary)[-2:] == ["wall_time_s", "singularity"]
    assert Summary.from_dict(json.loads(json.dumps(res.summary))) == res.report


def test_measures_are_outside_the_runs_clock(monkeypatch):
    """wall_time_s does not hold the measures' time: a clock that advances 1 s per
    reading, and 1e6 s more while the measures are computed."""
    clock = [0.0]

    def fake() -> float:
        clock[0] += 1.0
        return clock[0]

    measures = ThreeRRR.singularity_measures

    def slow(self, rows):
        clock[0] += 1e6
        return measures(self, rows)

    monkeypatch.setattr(time, "perf_counter", fake)
    monkeypatch.setattr(ThreeRRR, "singularity_measures", slow)
    res = run(Config(trajectory=SHORT))
    assert clock[0] > 1e6 and res.report.singularity is not None
    assert res.report.wall_time_s < 1e6


def test_an_older_summary_without_the_key_loads():
    d = json.loads((REF / "qp_paper.json").read_text(encoding="utf-8"))
    full = Summary.from_dict(d)
    assert full.singularity is not None and len(full.singularity) == 4
    del d["singularity"]
    old = Summary.from_dict(d)
    assert old.singularity is None and old == dataclasses.replace(full, singularity=None)


@pytest.mark.slow
def test_rrr_pin_run_writes_the_key(tmp_path):
    exe = Path(sys.executable).with_name("rrr-pin")
    proc = subprocess.run(
        [str(exe), "run", "--out", str(tmp_path / "r")],
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
    )
    assert proc.returncode == 0, proc.stderr
    d = json.loads((tmp_path / "r" / "summary.json").read_text(encoding="utf-8"))
    assert list(d)[-1] == "singularity" and len(d["singularity"]) == 4
    back = Summary.from_dict(d)
    assert back.singularity is not None and back.singularity[3].name == "parallel"
    assert [e.to_dict() for e in back.singularity] == d["singularity"]
    assert all(e["min"] >= e["limit"] for e in d["singularity"])
