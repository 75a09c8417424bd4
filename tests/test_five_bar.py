"""The five-bar (2-RRR) with a sliding mass on each distal link: its parameters, inverse
kinematics and refusals, closed-form efforts (against Pinocchio's closed-loop model of
its URDF, a model written separately below, and the energy balance), its diagonal
inputs, its baselines, and a plan of the per-step planner on a rounded square."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest
from numpy.testing import assert_allclose

from rrr_pin import robots
from rrr_pin.errors import (
    ConfigError,
    MechanismError,
    ParallelSingularityError,
    SerialSingularityError,
    UnreachablePoseError,
)
from rrr_pin.mechanism import Sizes
from rrr_pin.params import Config, RedundancyParams, TrajectoryParams
from rrr_pin.redundancy.task_plan import TaskMotion, plan_task
from rrr_pin.robots.five_bar import FiveBar, FiveBarParams, FiveBarRows
from rrr_pin.robots.five_bar.efforts import efforts as direct_efforts
from rrr_pin.robots.five_bar.kinematics import (
    PARALLEL_TOL,
    SERIAL_TOL,
    base_points,
    inverse_kinematics,
)
from rrr_pin.robots.five_bar.model import closed_loop_dynamics, load, tree_motion, urdf_string
from rrr_pin.robots.three_rrr.model import parse_loop_closures
from rrr_pin.trajectory import from_params

#: A five-bar unlike the defaults: other lengths (l1 != l2), masses, inertias, modes.
OTHER = FiveBarParams(
    base_distance=0.7,
    l1=0.9,
    l2=1.1,
    m1=1.3,
    m2=1.7,
    ms=2.2,
    me=0.8,
    I1=0.11,
    I2=0.5,
    working_mode=(1, -1),
)
#: Corner of the default square's box (x 0.165..0.335, y 1.30..1.47) where the path
#: starts: TrajectoryParams' square runs side 0.17 to the left of its start point.
SQUARE_START = (0.335, 1.345)


def e(a):
    return np.stack([np.cos(a), np.sin(a)], axis=-1)


def random_states(params: FiveBarParams, n: int, seed: int):
    """n random reachable states: pose, twist, acc (n, 2) and s, sd, sdd (n, 2)."""
    rng = np.random.default_rng(seed)
    lo, hi = np.array([-0.3, 0.9]), np.array([params.base_distance + 0.3, 1.7])
    pose = []
    while len(pose) < n:
        c = rng.uniform(lo, hi)
        try:
            inverse_kinematics(params, c)
        except (UnreachablePoseError, SerialSingularityError, ParallelSingularityError):
            continue
        pose.append(c)
    pose = np.array(pose)
    twist = rng.normal(0.0, 0.5, (n, 2))
    acc = rng.normal(0.0, 3.0, (n, 2))
    s = rng.uniform(-0.8, 0.8, (n, 2)) * params.l2
    sd = rng.normal(0.0, 0.5, (n, 2))
    sdd = rng.normal(0.0, 3.0, (n, 2))
    return pose, twist, acc, s, sd, sdd


# ---------------------------------------------------------------------------------------
# Parameters, registry, members


def test_registered_and_its_members():
    robot = robots.mechanism("five_bar")
    assert isinstance(robot, FiveBar) and "five_bar" in robots.kinds()
    assert robot.sizes == Sizes(2, 2, 2) and robot.stroke == 1.0 and robot.diagonal_inputs
    assert robot.task_names == ("x", "y")
    assert robots.mechanism("five_bar", OTHER).stroke == 1.1
    assert robot == FiveBar() != FiveBar(OTHER) and hash(robot) == hash(FiveBar())
    with pytest.raises(MechanismError, match="takes rrr_pin.robots.five_bar.FiveBarParams"):
        FiveBar("default")  # type: ignore[arg-type]


def test_defaults_and_summary_parameters():
    p = FiveBarParams()
    assert (p.base_distance, p.l1, p.l2, p.m1, p.m2, p.ms, p.me) == (0.5, 1, 1, 1, 2, 3, 0.5)
    assert p.I1 == pytest.approx(1.0 / 12.0) and p.I2 == pytest.approx(2.0 * 4.0 / 12.0)
    assert p.working_mode == (-1, 1)
    got = FiveBar(OTHER).summary_parameters()
    assert list(got) == [
        "kind", "base_distance", "l1", "l2", "m1", "m2", "ms", "me", "I1", "I2", "working_mode",
    ]  # fmt: skip
    assert got["kind"] == "five_bar" and got["working_mode"] == [1, -1] and got["I2"] == 0.5
    # built from the TOML keys as keyword arguments (a table's lists included)
    assert FiveBarParams(**{"l1": 0.9, "working_mode": [1, -1]}).working_mode == (1, -1)


@pytest.mark.parametrize(
    "changes, key, text",
    [
        ({"l1": 0.0}, "robot.l1", "must be a finite number > 0"),
        ({"base_distance": -0.5}, "robot.base_distance", "must be a finite number > 0"),
        ({"base_distance": 1e300}, "robot.base_distance", "out of range"),
        ({"m2": float("nan")}, "robot.m2", "must be a finite number > 0"),
        ({"ms": -1.0}, "robot.ms", "must be a finite number >= 0"),
        ({"I2": 0.0}, "robot.I2", "must be a finite number > 0"),
        ({"me": "heavy"}, "robot.me", "must be a finite number"),
        ({"working_mode": (1, 0)}, "robot.working_mode", "two values each +1 or -1"),
        ({"working_mode": (1, -1, 1)}, "robot.working_mode", "two values each +1 or -1"),
    ],
)
def test_bad_parameters_name_the_key(changes, key, text):
    with pytest.raises(ConfigError) as ei:
        FiveBarParams(**changes)
    assert ei.value.key == key and ei.value.exit_code == 2
    assert str(ei.value).startswith(f"{key}: ") and text in str(ei.value)


def test_ms_zero_is_the_bare_five_bar():
    assert FiveBarParams(ms=0.0).ms == 0.0
    assert FiveBarParams().with_(ms=0.0).I2 == FiveBarParams().I2
    assert FiveBarParams().with_(l2=0.5).I2 == pytest.approx(2.0 * 1.0 / 12.0)


# ---------------------------------------------------------------------------------------
# Inverse kinematics


@pytest.mark.parametrize("params", [FiveBarParams(), OTHER], ids=["default", "other"])
def test_forward_kinematics_of_the_angles_lands_on_the_pose(params):
    """Each leg's chain G_i + l1 e(theta_i) + l2 e(beta_i) ends on C, to round-off of
    metre-sized coordinates (1e-12 m), and the elbow sits on its working mode's side."""
    pose = random_states(params, 200, seed=1)[0]
    kin = inverse_kinematics(params, pose)
    G = base_points(params)
    for i in range(2):
        B = G[i] + params.l1 * e(kin.theta[:, i])
        assert_allclose(kin.B[:, i], B, atol=1e-12)
        assert_allclose(B + params.l2 * e(kin.beta[:, i]), pose, atol=1e-12, rtol=0)
        gb, gc = B - G[i], pose - G[i]
        z = gb[:, 0] * gc[:, 1] - gb[:, 1] * gc[:, 0]
        assert np.all(np.sign(z) == params.working_mode[i])
    assert_allclose(kin.det, np.sin(kin.beta[:, 1] - kin.beta[:, 0]), atol=0)


def test_working_modes_choose_the_elbows():
    """All four modes reach the same point with the same C; flipping a leg's mode
    mirrors its elbow across G_i C."""
    c = np.array([0.25, 1.385])
    seen = set()
    for wm in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
        kin = inverse_kinematics(FiveBarParams(working_mode=wm), c)
        seen.add(tuple(np.round(kin.theta[0], 9)))
        for i in range(2):
            g = base_points(FiveBarParams())[i]
            gb, gc = kin.B[0, i] - g, c - g
            assert np.sign(gb[0] * gc[1] - gb[1] * gc[0]) == wm[i]
    assert len(seen) == 4


def _smooth_path(t):
    """A smooth end-point path through the workspace and its two derivatives."""
    w = np.array([1.3, 2.1])
    a = np.array([0.12, 0.09])
    c0 = np.array([0.25, 1.38])
    ph = np.array([0.4, -0.7])
    arg = np.outer(t, w) + ph
    return c0 + a * np.sin(arg), a * w * np.cos(arg), -a * w * w * np.sin(arg)


@pytest.mark.parametrize("params", [FiveBarParams(), OTHER], ids=["default", "other"])
def test_rates_are_the_derivatives_of_the_angles(params):
    """thetad, betad (thetadd, betadd) against central differences of the angles (of the
    rates) along a smooth path. Step h = 1e-5 s: the truncation error h^2 x''' / 6 is
    about 1e-10 for these O(10) derivatives and the round-off eps / h about 1e-11, so 1e-8
    (relative to the largest value) holds with room."""
    t = np.linspace(0.0, 3.0, 31)
    h = 1e-5
    kin = [inverse_kinematics(params, *_smooth_path(t + d)) for d in (-h, 0.0, h)]
    for ang, rate in (("theta", "thetad"), ("beta", "betad"), ("thetad", "thetadd")):
        step = getattr(kin[2], ang) - getattr(kin[0], ang)
        if ang in ("theta", "beta"):
            step = np.angle(np.exp(1j * step))  # across the atan2 branch cut
        fd = step / (2 * h)
        got = getattr(kin[1], rate)
        assert_allclose(got, fd, atol=1e-8 * np.abs(got).max(), rtol=0), rate
    fd = (kin[2].betad - kin[0].betad) / (2 * h)
    assert_allclose(kin[1].betadd, fd, atol=1e-8 * np.abs(fd).max(), rtol=0)


def test_unreachable_point_is_refused_with_its_time():
    p = FiveBarParams()
    pose = np.array([[0.25, 1.4], [0.25, 1.41], [0.25, 3.0]])
    with pytest.raises(UnreachablePoseError) as ei:
        inverse_kinematics(p, pose, times=np.array([0.0, 0.01, 0.02]))
    msg = str(ei.value)
    assert msg.startswith("t = 0.02 s, leg 1, pose (x=0.25 m, y=3 m): end point C is ")
    assert "outside the reach [0, 2] m" in msg and ei.value.exit_code == 3
    with pytest.raises(UnreachablePoseError, match="t = 0.5 s, leg 1, .* m from G1"):
        inverse_kinematics(p, [0.0, 0.0], times=np.array([0.5]))  # C on G1
    with pytest.raises(UnreachablePoseError, match=r"t = 0 s, pose .*: end point, its velocity"):
        inverse_kinematics(p, [0.25, 1.4], [np.nan, 0.0], times=np.array([0.0]))
    with pytest.raises(UnreachablePoseError, match="m from G2"):  # leg 2 only
        inverse_kinematics(OTHER, [-1.2, 0.8])


def test_serial_singularity_is_refused_with_its_time():
    p = FiveBarParams()
    stretched = 2.0 * np.array([math.cos(1.4), math.sin(1.4)])  # |G1 C| = l1 + l2
    with pytest.raises(SerialSingularityError) as ei:
        inverse_kinematics(p, [[0.25, 1.4], stretched], times=np.array([0.0, 0.25]))
    assert str(ei.value).startswith("t = 0.25 s, leg 1, pose (x=")
    assert "leg is stretched (|sin(beta - theta)| = " in str(ei.value)
    assert f"< {SERIAL_TOL:g}): serial singularity" in str(ei.value)
    folded = np.array([0.5 + 2e-4, 1e-5])  # 2e-4 m from G2: leg 2 folded onto itself
    with pytest.raises(SerialSingularityError, match="t = 1 s, leg 2, .*leg is folded"):
        inverse_kinematics(p, folded, times=np.array([1.0]))


def _singular_y(params: FiveBarParams, x: float, lo: float, hi: float) -> float:
    """The y of a parallel singularity on the vertical x, det A changing sign in
    [lo, hi] (bisection on det A without the checks)."""

    def det(y):
        try:
            return float(inverse_kinematics(params, [x, y]).det[0])
        except ParallelSingularityError:
            return 0.0

    assert det(lo) * det(hi) < 0
    for _ in range(60):
        mid = (lo + hi) / 2
        if det(mid) == 0.0:
            return mid
        lo, hi = (mid, hi) if det(mid) * det(lo) > 0 else (lo, mid)
    return (lo + hi) / 2


def test_parallel_singularity_is_refused_with_its_time():
    """At (0.25, 0.661) the distal links of the default five-bar align (det A = 0)."""
    p = FiveBarParams()
    y = _singular_y(p, 0.25, 0.64, 0.68)
    pose = np.array([[0.25, 1.0], [0.25, y]])
    with pytest.raises(ParallelSingularityError) as ei:
        inverse_kinematics(p, pose, times=np.array([0.0, 0.125]))
    msg = str(ei.value)
    assert msg.startswith("t = 0.125 s, pose (x=0.25 m, y=0.66")
    assert "the distal links are aligned (|sin(beta2 - beta1)| = " in msg
    assert f"< {PARALLEL_TOL:g}): parallel singularity" in msg and ei.value.exit_code == 3


def test_parallel_singularity_crossed_between_rows_is_refused():
    """Two rows on either side of the singularity, each far enough from it to pass
    alone: the sign change of det A between them is refused, naming both times."""
    p = FiveBarParams()
    pose = np.array([[0.25, 0.70], [0.25, 0.68], [0.25, 0.64], [0.25, 0.62]])
    each = inverse_kinematics(p, pose, check_crossing=False)
    assert np.all(np.abs(each.det) > PARALLEL_TOL) and each.det[1] * each.det[2] < 0
    with pytest.raises(ParallelSingularityError) as ei:
        inverse_kinematics(p, pose, times=np.array([0.0, 0.01, 0.02, 0.03]))
    assert str(ei.value) == (
        "t = 0.02 s, pose (x=0.25 m, y=0.64 m): the path crosses a parallel singularity "
        "between t = 0.01 s and t = 0.02 s (det of the parallel Jacobian, "
        "sin(beta2 - beta1), changes sign)"
    )
    assert ei.value.time == 0.02
    with pytest.raises(ParallelSingularityError, match="t = 0.02 s, .*between t = 0.01 s"):
        FiveBar().rows(np.array([0.0, 0.01, 0.02, 0.03]), pose, 0 * pose, 0 * pose)


# ---------------------------------------------------------------------------------------
# Efforts


def _pinocchio_efforts(tree, kin, k, s, sd, sdd):
    q, v, a = tree_motion(
        tree,
        kin.theta[k],
        kin.beta[k],
        (kin.thetad[k], kin.betad[k]),
        (kin.thetadd[k], kin.betadd[k]),
        s,
        sd,
        sdd,
    )
    return q, v, a, tree.dynamics.solve(q, v, a).u


@pytest.mark.parametrize("params", [FiveBarParams(), OTHER], ids=["default", "other"])
def test_efforts_are_pinocchios_closed_loop_inverse_dynamics(params):
    """The closed-form polynomials against Pinocchio on the generated URDF (rnea on the
    tree, the closure's Jacobian, one solve), at random states: the same equations
    computed two ways, so they agree to round-off: 1e-10 of the state's largest effort
    (efforts O(10), round-off ~1e-14)."""
    pose, twist, acc, s, sd, sdd = random_states(params, 40, seed=2)
    robot = FiveBar(params)
    rows = robot.rows(np.arange(40) * 0.01, pose, twist, acc)
    tau, f = robot.efforts(rows, s, sd, sdd)
    tau_d, f_d = direct_efforts(params, rows.kin, s, sd, sdd)
    tree = closed_loop_dynamics(params)
    worst = 0.0
    for k in range(40):
        q, v, a, u = _pinocchio_efforts(tree, rows.kin, k, s[k], sd[k], sdd[k])
        res = tree.dynamics.residuals(q, v, a)
        assert max(res) < 1e-12, res  # the tree motion closes the loop
        ours = np.concatenate([tau[k], f[k]])
        scale = max(1.0, float(np.abs(u).max()))
        worst = max(worst, float(np.abs(ours - u).max()) / scale)
        assert_allclose(np.concatenate([tau_d[k], f_d[k]]), ours, atol=1e-12 * scale, rtol=0)
    print(f"largest relative difference to Pinocchio: {worst:.2e}")
    assert worst < 1e-10, f"largest relative difference to Pinocchio {worst:.2e}"


def _bodies(params: FiveBarParams, q):
    """A separate model: the bodies' positions and angles from q = (x, y, s1, s2), with
    the inverse position kinematics written again (law of cosines). Returns the point
    masses (7, 2) [m] in the order of :func:`_masses` and the body angles (theta1,
    theta2, beta1, beta2) [rad]."""
    c = np.asarray(q[:2])
    pts, ang = [], []
    G = ((0.0, 0.0), (params.base_distance, 0.0))
    elbows, betas = [], []
    for i in range(2):
        v = c - G[i]
        d = math.hypot(*v)
        gamma = math.acos((params.l1**2 + d * d - params.l2**2) / (2 * params.l1 * d))
        th = math.atan2(v[1], v[0]) - params.working_mode[i] * gamma
        b = np.array(G[i]) + params.l1 * np.array([math.cos(th), math.sin(th)])
        be = math.atan2(c[1] - b[1], c[0] - b[0])
        pts.append(np.array(G[i]) + 0.5 * params.l1 * np.array([math.cos(th), math.sin(th)]))
        elbows.append(b)
        betas.append(be)
        ang.append(th)
    for i in range(2):
        pts.append(elbows[i])  # the distal track's centre of mass
    for i in range(2):
        pts.append(elbows[i] + q[2 + i] * np.array([math.cos(betas[i]), math.sin(betas[i])]))
    pts.append(c)
    return np.array(pts), np.array(ang + betas)


def _masses(params: FiveBarParams):
    m = np.array([params.m1, params.m1, params.m2, params.m2, params.ms, params.ms, params.me])
    return m, np.array([params.I1, params.I1, params.I2, params.I2])


def _virtual_work_efforts(params, q0, qd0, qdd0):
    """tau, f of one state by virtual work on the separate model, every derivative by
    finite differences: the bodies' accelerations from positions along the motion
    q(t) = q0 + qd0 t + qdd0 t^2 / 2 (5-point second difference, step 1e-3 s), the
    partials d r / d q_j and d theta / d C by 4th-order central differences (step 1e-4
    m). Virtual work over (dC, ds): J^T tau = Q_C, f = Q_s, with Q_j the bodies'
    inertial forces dotted into d r / d q_j (no gravity: the plane is horizontal)."""
    m, inertia = _masses(params)

    def at(t):
        return _bodies(params, q0 + qd0 * t + 0.5 * qdd0 * t * t)

    h = 1e-3
    samples = [at(k * h) for k in (-2, -1, 0, 1, 2)]
    w = np.array([-1.0, 16.0, -30.0, 16.0, -1.0]) / (12.0 * h * h)
    acc_pts = sum(wk * s[0] for wk, s in zip(w, samples, strict=True))
    ref = samples[2][1]
    acc_ang = sum(
        wk * np.angle(np.exp(1j * (s[1] - ref))) for wk, s in zip(w, samples, strict=True)
    )
    eps = 1e-4
    d1 = np.array([1.0, -8.0, 8.0, -1.0]) / (12.0 * eps)
    Q = np.zeros(4)
    J = np.zeros((2, 2))  # d theta_i / d C_j
    for j in range(4):
        dq = np.zeros(4)
        dq[j] = eps
        ev = [_bodies(params, q0 + k * dq) for k in (-2, -1, 1, 2)]
        dpts = sum(c * x[0] for c, x in zip(d1, ev, strict=True))
        dang = sum(c * np.angle(np.exp(1j * (x[1] - ref))) for c, x in zip(d1, ev, strict=True))
        Q[j] = np.sum(m * np.einsum("ij,ij->i", acc_pts, dpts)) + np.sum(inertia * acc_ang * dang)
        if j < 2:
            J[:, j] = dang[:2]
    return np.linalg.solve(J.T, Q[:2]), Q[2:]


@pytest.mark.parametrize("params", [FiveBarParams(), OTHER], ids=["default", "other"])
def test_efforts_against_virtual_work_by_finite_differences(params):
    """The closed form against virtual work on a model written here from the bodies'
    positions alone. Its finite differences set the tolerance: the 5-point second
    difference at h = 1e-3 s has round-off ~ 5 eps |r| / h^2 ~ 1e-9 m/s^2 and truncation
    ~ h^4 r^(6) / 90, the 4th-order partials at 1e-4 m round-off ~ eps / 1e-4 ~ 3e-12
    (measured: 6.4e-10 of the largest effort at worst; a step of 1e-3 m in the partials
    gave 1.2e-8, its truncation). 1e-8 holds with room, and a wrong term (O(0.1) N m or
    more) fails by far."""
    pose, twist, acc, s, sd, sdd = random_states(params, 12, seed=3)
    robot = FiveBar(params)
    rows = robot.rows(np.arange(12) * 0.01, pose, twist, acc)
    tau, f = robot.efforts(rows, s, sd, sdd)
    worst = 0.0
    for k in range(12):
        q0 = np.concatenate([pose[k], s[k]])
        qd0 = np.concatenate([twist[k], sd[k]])
        qdd0 = np.concatenate([acc[k], sdd[k]])
        tau_vw, f_vw = _virtual_work_efforts(params, q0, qd0, qdd0)
        ours = np.concatenate([tau[k], f[k]])
        scale = max(1.0, float(np.abs(ours).max()))
        worst = max(worst, float(np.abs(ours - np.concatenate([tau_vw, f_vw])).max()) / scale)
    print(f"largest relative difference to virtual work by finite differences: {worst:.2e}")
    assert worst < 1e-8, f"largest relative difference to virtual work {worst:.2e}"


def _kinetic_energy(params: FiveBarParams, kin, s, sd):
    """Kinetic energy [J] of every row from the bodies' velocities."""
    m1, m2, ms, me, l1 = params.m1, params.m2, params.ms, params.me, params.l1
    I1, I2 = params.inertias
    et, ep_t = e(kin.theta), e(kin.theta + np.pi / 2)
    eb, ep_b = e(kin.beta), e(kin.beta + np.pi / 2)
    vB = l1 * kin.thetad[..., None] * ep_t
    v_slider = vB + sd[..., None] * eb + (s * kin.betad)[..., None] * ep_b
    del et
    ke = 0.5 * (m1 * (l1 / 2) ** 2 + I1) * kin.thetad**2
    ke = ke + 0.5 * m2 * np.sum(vB * vB, axis=-1) + 0.5 * I2 * kin.betad**2
    ke = ke + 0.5 * ms * np.sum(v_slider * v_slider, axis=-1)
    return ke.sum(axis=1) + 0.5 * me * np.sum(kin.twist**2, axis=1)


def test_energy_balance_along_a_smooth_motion():
    """The work of the efforts, the integral of tau . thetad + f . sd (trapezoid rule),
    equals the change of kinetic energy along a smooth motion of the end point and the
    sliders. The trapezoid's error is at most T h^2 max|P''| / 12 (P the power, P''
    from its second differences): the tolerance is twice that, plus round-off."""
    p = FiveBarParams()
    T, n = 2.0, 4001
    t = np.linspace(0.0, T, n)
    h = t[1] - t[0]
    pose, twist, acc = _smooth_path(t)
    a, w, ph = np.array([0.6, -0.5]), np.array([2.3, 1.7]), np.array([0.3, 1.1])
    arg = np.outer(t, w) + ph
    s, sd, sdd = a * np.sin(arg), a * w * np.cos(arg), -a * w * w * np.sin(arg)
    robot = FiveBar(p)
    rows = robot.rows(t, pose, twist, acc)
    tau, f = robot.efforts(rows, s, sd, sdd)
    power = np.sum(tau * rows.kin.thetad, axis=1) + np.sum(f * sd, axis=1)
    work = float(np.sum(0.5 * (power[1:] + power[:-1])) * h)
    ke = _kinetic_energy(p, rows.kin, s, sd)
    change = float(ke[-1] - ke[0])
    p2 = np.abs(np.diff(power, 2)).max() / h**2
    tol = 2.0 * T * h * h * p2 / 12.0 + 1e-12 * np.abs(power).max() * T
    print(f"work {work:.9f} J, kinetic energy change {change:.9f} J, tolerance {tol:.2e} J")
    assert abs(change) > 1.0  # the motion does change the energy
    assert abs(work - change) < tol, (work, change, tol)


def test_inputs_are_diagonal_on_states_they_were_not_derived_on():
    """``diagonal_inputs``: Pinocchio's full B and C (d u / d sdd = P M[:, sliders],
    P the closed loop's effort map, M the tree's inertia) at random states have no
    off-diagonal entries beyond round-off, and their diagonals are the rows' affine
    form's (efforts O(10): 1e-12 absolute is round-off)."""
    for params in (FiveBarParams(), OTHER):
        pose, twist, acc, s, sd, _ = random_states(params, 8, seed=4)
        robot = FiveBar(params)
        rows = robot.rows(np.arange(8) * 0.01, pose, twist, acc)
        affine = robot.row_affine(rows, np.arange(8))
        tree = closed_loop_dynamics(params)
        model, data = tree.dynamics.model, tree.dynamics.data
        sliders = [tree.idx_v["leg1_slider"], tree.idx_v["leg2_slider"]]
        for k in range(8):
            q, v, a, u = _pinocchio_efforts(tree, rows.kin, k, s[k], sd[k], np.zeros(2))
            M = pin.crba(model, data, q)
            M = np.triu(M) + np.triu(M, 1).T
            full = tree.dynamics.effort_map(q) @ M[:, sliders]  # (tau1, tau2, f1, f2) x sdd
            B, C = full[:2], full[2:]
            form = affine(k, s[k].tolist(), sd[k].tolist())
            assert_allclose(B - np.diag(np.diag(B)), 0.0, atol=1e-12)
            assert_allclose(C - np.diag(np.diag(C)), 0.0, atol=1e-12)
            assert_allclose(np.diag(B), form.B, atol=1e-12)
            assert_allclose(np.diag(C), form.C, atol=1e-12)
            assert_allclose(form.tau_c, u[:2], atol=1e-10)
            assert_allclose(form.f_c, u[2:], atol=1e-10)


def test_row_affine_is_the_vectorised_polynomial():
    pose, twist, acc, s, sd, sdd = random_states(OTHER, 30, seed=5)
    robot = FiveBar(OTHER)
    rows = robot.rows(np.arange(30) * 0.01, pose, twist, acc)
    ks = np.array([3, 7, 29])
    affine = robot.row_affine(rows, ks)
    tau, f = robot.efforts(rows, s, sd, sdd)
    for k in ks.tolist():
        tau_c, b, f_c, c = affine(k, s[k].tolist(), sd[k].tolist())
        assert_allclose(np.array(tau_c) + np.array(b) * sdd[k], tau[k], rtol=1e-13, atol=1e-13)
        assert_allclose(np.array(f_c) + np.array(c) * sdd[k], f[k], rtol=1e-13, atol=1e-13)
    with pytest.raises(ValueError, match="row 4 is not one of the optimised rows"):
        affine(4, [0.0, 0.0], [0.0, 0.0])
    with pytest.raises(MechanismError, match="rows are FiveBarRows"):
        robot.efforts(robots.mechanism("3rrr").rows(*_three_rrr_rows()), s, sd, sdd)


def _three_rrr_rows():
    t = np.zeros(1)
    return t, np.array([[1.0, 0.4, 0.0]]), np.zeros((1, 3)), np.zeros((1, 3))


def test_baselines():
    """``none``: the sliders removed, the efforts of FiveBarParams(ms=0) (at s = 0);
    ``locked``: the masses held at s = 0, the five-bar's own efforts there."""
    pose, twist, acc, *_ = random_states(FiveBarParams(), 20, seed=6)
    t = np.arange(20) * 0.01
    zero = np.zeros((20, 2))
    bare = FiveBar(FiveBarParams(ms=0.0))
    robot = FiveBar()
    none = robot.rows(t, pose, twist, acc, "none")
    assert_allclose(none.taubar, bare.efforts(bare.rows(t, pose, twist, acc), zero, zero, zero)[0])
    locked = robot.rows(t, pose, twist, acc, "locked")
    assert_allclose(locked.taubar, robot.efforts(locked, zero, zero, zero)[0], rtol=1e-14)
    assert np.abs(locked.taubar - none.taubar).max() > 1.0  # the masses weigh
    with pytest.raises(ValueError, match="baseline must be 'none' or 'locked'"):
        robot.rows(t, pose, twist, acc, "frozen")


def test_rows_take_and_concat():
    pose, twist, acc, *_ = random_states(FiveBarParams(), 6, seed=8)
    rows = FiveBar().rows(np.arange(6) * 0.01, pose, twist, acc)
    both = rows.take(slice(0, 2)).concat(rows.take(np.array([5, 5])))
    assert isinstance(both, FiveBarRows) and len(both.kin) == 4
    assert_allclose(both.taubar, rows.taubar[[0, 1, 5, 5]])
    assert_allclose(both.poly.Ts, rows.poly.Ts[[0, 1, 5, 5]])


# ---------------------------------------------------------------------------------------
# The URDF


def test_urdf_tree_and_its_one_loop_closure():
    text = FiveBar(OTHER).urdf()
    assert text == urdf_string(OTHER)  # deterministic
    closures = parse_loop_closures(text)
    assert [tuple(c) for c in closures] == [("loop", "point", "leg2_tip", "end_effector")]
    root = ET.fromstring(text)
    joints = {j.get("name"): j.get("type") for j in root.iter("joint")}
    for i in (1, 2):
        assert joints[f"leg{i}_theta"] == joints[f"leg{i}_elbow"] == "revolute"
        assert joints[f"leg{i}_slider"] == "prismatic"
    loaded = load(OTHER)
    assert loaded.model.nq == loaded.model.nv == 6 and len(loaded.constraint_models) == 1
    # the masses: 2 (m1 + m2 + ms) + me in the tree
    assert sum(i.mass for i in loaded.model.inertias) == pytest.approx(
        2 * (OTHER.m1 + OTHER.m2 + OTHER.ms) + OTHER.me
    )


# ---------------------------------------------------------------------------------------
# Planned by the per-step planner


def square_motion() -> TaskMotion:
    """The rounded square of side 0.17 m in x 0.165..0.335, y 1.30..1.47: the package's
    square path (its phi column is zero and dropped)."""
    smp = from_params(TrajectoryParams(start=SQUARE_START)).sample_grid()
    assert np.all(smp.pose[:, 2] == 0) and np.all(smp.twist[:, 2] == 0)
    assert np.all(smp.acc[:, 2] == 0)
    box = (smp.pose[:, :2].min(0), smp.pose[:, :2].max(0))
    assert_allclose(box, [[0.165, 1.30], [0.335, 1.47]], atol=1e-12)
    return TaskMotion(smp.t, smp.pose[:, :2], smp.twist[:, :2], smp.acc[:, :2], smp.phase)


@pytest.mark.parametrize("baseline", ["none", "locked"])
def test_per_step_plan_of_the_square(baseline):
    """The closed-form per-step QP plans the square: limits respected, the masses at rest
    at s = 0 at the end, the objective below the masses-held-at-0 value, and the peaks
    of the baseline, the masses held at 0 and the plan printed."""
    robot = robots.mechanism("five_bar")
    config = Config(redundancy=RedundancyParams(baseline=baseline))
    red = config.redundancy
    result = plan_task(robot, square_motion(), config)
    plan = result.plan
    assert plan.s.shape[1] == 2 and result.tau.shape == (len(result.t), 2)
    assert np.abs(plan.s).max() <= robot.stroke + 1e-12
    assert np.abs(plan.sd).max() <= red.sdot_max * (1 + 1e-9)
    assert np.abs(plan.sdd).max() <= red.sddot_max * (1 + 1e-9)
    assert np.abs(np.concatenate([plan.s[-1], plan.sd[-1]])).max() < 1e-12
    zeros = np.zeros_like(plan.s)
    held_tau, _ = robot.efforts(result.rows, zeros, zeros, zeros)
    opt = np.isin(np.array(plan.labels, dtype=str), ["ramp", "corner"])
    held = float(np.sum((held_tau[opt] - red.lambda_ * result.taubar[opt]) ** 2))
    peaks = {
        f"baseline {baseline} (taubar)": np.abs(result.taubar).max(axis=0),
        "held at 0": np.abs(held_tau).max(axis=0),
        "per-step plan": np.abs(result.tau).max(axis=0),
        "per-step plan, optimised rows": np.abs(result.tau[opt]).max(axis=0),
    }
    text = ", ".join(f"{k} {np.round(v, 4).tolist()} N m" for k, v in peaks.items())
    print(f"peak |tau|: {text}; objective {result.objective:.6g}, held at 0 {held:.6g}")
    assert result.objective is not None and result.objective < held, text
    # on this square the sliders have the authority to reach lambda taubar on every
    # optimised row (|b| = ms l1 |sin(beta - theta)| ~ 3 N m per m/s^2, the accelerations
    # needed inside sddot_max): the objective is round-off, not merely lower
    gap = np.abs(result.tau[opt] - red.lambda_ * result.taubar[opt]).max()
    assert gap < 1e-6, (gap, text)


def test_result_columns_are_the_five_bar_contract():
    """The result table's columns of the five-bar, in file order."""
    from rrr_pin import robots

    assert robots.mechanism("five_bar").result_columns() == tuple(
        "t,x,y,xd,yd,xdd,ydd,theta1,theta2,beta1,beta2,s1,s2,sd1,sd2,sdd1,sdd2,"
        "tau1,tau2,taubar1,taubar2,f1,f2,phase".split(",")
    )
