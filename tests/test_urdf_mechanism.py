"""A planar mechanism from the user's own URDF (``kind = "urdf"``): the 3-RRR and the
five-bar through the generic route against their fast paths, a serial arm against
Newton-Euler written by hand, the identification's residuals, and each refusal."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from rrr_pin import robots
from rrr_pin.errors import (
    ConfigError,
    MechanismError,
    ModelError,
    ParallelSingularityError,
    SerialSingularityError,
    UnreachablePoseError,
)
from rrr_pin.params import Config, RedundancyParams, RobotParams, TrajectoryParams
from rrr_pin.redundancy.task_plan import TaskMotion, plan_task
from rrr_pin.robots.five_bar import FiveBar, FiveBarParams
from rrr_pin.robots.five_bar import kinematics as five_bar_kinematics
from rrr_pin.robots.five_bar import model as five_bar_model
from rrr_pin.robots.three_rrr import ThreeRRR
from rrr_pin.robots.three_rrr import kinematics as rrr_kinematics
from rrr_pin.robots.three_rrr.model import urdf_string
from rrr_pin.robots.urdf import UrdfMechanism, UrdfParams
from rrr_pin.robots.urdf.efforts import VERIFY_RTOL
from rrr_pin.trajectory import from_params

#: Generic route against a fast path, relative to the largest effort: both are exact
#: formulations of the same dynamics; they differ by the generic inverse kinematics'
#: Newton residual (<= 1e-12 of the length scale) and round-off (measured ~1e-12).
RTOL = 1e-9

#: The five-bar's square (tests/test_five_bar.py).
SQUARE_START = (0.335, 1.345)


def _rel(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def _slider_states(n: int, m: int, seed: int, stroke: float):
    rng = np.random.default_rng(seed)
    return (
        rng.uniform(-stroke, stroke, (n, m)),
        rng.uniform(-1.0, 1.0, (n, m)),
        rng.uniform(-8.0, 8.0, (n, m)),
    )


# ---------------------------------------------------------------------------------------
# The 3-RRR through the generic route


def paper_grid():
    return from_params(TrajectoryParams()).sample_grid()


def rrr_params(path: Path, pose0, robot: RobotParams = RobotParams(), **changes) -> UrdfParams:
    """The 3-RRR's URDF with its legs' motors and sliders, the platform's pose as the
    task, and a home a little off the assembly at ``pose0`` (so that closing the loops
    has work to do)."""
    kin = rrr_kinematics.inverse_kinematics(robot, pose0)
    home = {}
    for i in range(3):
        home[f"leg{i + 1}_theta"] = float(kin.theta[i]) + 0.02
        home[f"leg{i + 1}_elbow"] = float(kin.beta[i] - kin.theta[i]) - 0.03
    home["platform_joint"] = [float(pose0[0]) + 0.01, float(pose0[1]), float(pose0[2])]
    args = dict(
        urdf=path,
        actuated=tuple(f"leg{i}_theta" for i in (1, 2, 3)),
        internal=tuple(f"leg{i}_slider" for i in (1, 2, 3)),
        task_frame="platform",
        task=("x", "y", "phi"),
        home=home,
    )
    args.update(changes)
    return UrdfParams(**args)


@pytest.fixture(scope="module")
def rrr_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("urdf") / "rrr_paper.urdf"
    path.write_text(urdf_string(), encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def generic_rrr(rrr_file):
    smp = paper_grid()
    return UrdfMechanism(rrr_params(rrr_file, smp.pose[0])), smp


def test_the_shipped_file_is_the_generated_one(rrr_file):
    """The file the generic route reads is the package's rrr_paper.urdf (written from
    urdf_string(), which tests/test_model.py checks equals the shipped file)."""
    generic = UrdfMechanism(rrr_params(rrr_file, paper_grid().pose[0]))
    assert generic.urdf() == urdf_string()


def test_generic_rrr_members(generic_rrr, rrr_file):
    robot, _ = generic_rrr
    assert robot.kind == "urdf" and robot.sizes == (3, 3, 3)
    assert robot.stroke == RobotParams().l2  # the sliders' limits -l2 .. l2
    assert robot.task_names == ("x", "y", "phi")
    # B, C diagonal and constant in s: found so at construction
    assert robot.diagonal_inputs is True and UrdfMechanism.diagonal_inputs is False
    names = robot.joint_column_names()
    assert names[:2] == ("q_leg1_theta", "q_leg1_elbow")
    assert names[-3:] == ("q_platform_joint_x", "q_platform_joint_y", "q_platform_joint_phi")
    # every joint of the tree, the sliders' too (the result contract: q_<joint> for each)
    assert [n for n in names if "slider" in n] == [f"q_leg{i}_slider" for i in (1, 2, 3)]
    summary = robot.summary_parameters()
    assert list(summary) == [
        "kind", "urdf", "urdf_sha256", "actuated", "internal", "task_frame", "task", "home",
    ]  # fmt: skip
    assert summary["urdf"] == str(rrr_file) and re.fullmatch(
        r"[0-9a-f]{64}", summary["urdf_sha256"]
    )
    assert summary["home"]["platform_joint"] == list(robot.params.home_values["platform_joint"])
    assert summary["home"]["leg1_theta"] == robot.params.home_values["leg1_theta"]
    assert "urdf" in robots.kinds()
    same = robots.mechanism("urdf", robot.params)
    assert isinstance(same, UrdfMechanism) and same == robot and hash(same) == hash(robot)


def test_angular_radius_is_the_task_bodys_reach(generic_rrr, rrr_file, tmp_path):
    # the farthest joint or frame of the task frame's body: from the platform's centre
    # its pivots (the platform radius), from a pivot the other two (the triangle's side,
    # sqrt(3) r); 1e-15 m: the pivots' coordinates are written as decimals in the file
    robot, smp = generic_rrr
    r = RobotParams().platform_radius
    assert abs(robot.angular_radius - r) <= 1e-15
    vertex = UrdfMechanism(rrr_params(rrr_file, smp.pose[0], task_frame="platform_vertex1"))
    assert abs(vertex.angular_radius - math.sqrt(3.0) * r) <= 1e-15
    # a task without phi weighs no angular acceleration
    assert UrdfMechanism(arm_params(arm_file(tmp_path))).angular_radius == 0.0


def test_generic_rrr_equals_the_fast_path(generic_rrr):
    """Rows, baselines and efforts of the generic 3-RRR on the paper's path equal the
    3-RRR's closed forms at random slider states; so do the joint angles, and the
    identified polynomials in the 3-RRR's own form, coefficient by coefficient."""
    robot, smp = generic_rrr
    fast = ThreeRRR()
    for baseline in ("none", "locked"):
        rows = robot.rows(smp.t, smp.pose, smp.twist, smp.acc, baseline)
        ref = fast.rows(smp.t, smp.pose, smp.twist, smp.acc, baseline)
        assert _rel(rows.taubar, ref.taubar) < RTOL
    s, sd, sdd = _slider_states(len(smp.t), 3, 1, robot.stroke)
    tau, f = robot.efforts(rows, s, sd, sdd)
    tau_ref, f_ref = fast.efforts(ref, s, sd, sdd)
    err_tau, err_f = _rel(tau, tau_ref), _rel(f, f_ref)
    print(f"generic vs fast 3-RRR: tau {err_tau:.2e}, f {err_f:.2e} (relative)")
    assert err_tau < RTOL and err_f < RTOL
    cols = robot.joint_columns(rows, s)
    # the slider joints' columns are their planned positions
    assert all(np.array_equal(cols[f"q_leg{i + 1}_slider"], s[:, i]) for i in range(3))
    for i in range(3):
        theta = cols[f"q_leg{i + 1}_theta"]
        beta = theta + cols[f"q_leg{i + 1}_elbow"]
        d = np.angle(np.exp(1j * (theta - ref.kin.theta[:, i])))
        assert np.max(np.abs(d)) < 1e-10  # rad
        d = np.angle(np.exp(1j * (beta - ref.kin.beta[:, i])))
        assert np.max(np.abs(d)) < 1e-10
    poly = robot.effort_polynomials(rows)
    assert poly is not None
    worst = max(_rel(getattr(poly, name), getattr(ref.poly, name)) for name in poly._fields)
    print(f"3-RRR polynomial coefficients: largest relative difference {worst:.2e}")
    assert worst < RTOL
    # the per-step loop's affine form agrees with the vectorised efforts
    affine = robot.row_affine(rows, np.arange(0, len(smp.t), 50))
    for k in range(0, len(smp.t), 50):
        tau_c, b, f_c, c = affine(k, s[k].tolist(), sd[k].tolist())
        assert np.allclose(
            np.asarray(tau_c) + np.asarray(b) * sdd[k], tau[k], rtol=1e-12, atol=1e-12
        )
        assert np.allclose(np.asarray(f_c) + np.asarray(c) * sdd[k], f[k], rtol=1e-12, atol=1e-12)


def test_identification_residuals(generic_rrr):
    """Each row's polynomial checked at random states against the independent closed-loop
    solve: the largest miss, relative to the row's largest effort, is round-off."""
    robot, smp = generic_rrr
    rows = robot.rows(smp.t, smp.pose, smp.twist, smp.acc)
    worst = float(rows.poly.residual.max())
    print(f"identification residual (3-RRR, {len(smp.t)} rows): {worst:.2e}")
    assert rows.poly.residual.shape == (len(smp.t),)
    assert worst < 1e-13 < VERIFY_RTOL  # round-off sits ~1e-15


def test_plan_task_generic_equals_fast_rrr(generic_rrr):
    """plan_task with the generic 3-RRR equals plan_task with ThreeRRR on every column:
    both with the closed-form per-step QP (the generic B is found diagonal)."""
    robot, smp = generic_rrr
    motion = TaskMotion(smp.t, smp.pose, smp.twist, smp.acc, np.asarray(smp.phase))
    config = Config()
    assert config.redundancy.solver == "closed-form"
    a = plan_task(robot, motion, config)
    b = plan_task(ThreeRRR(), motion, config)
    assert list(a.plan.labels) == list(b.plan.labels)
    assert np.array_equal(a.t, b.t)
    worst = 0.0
    for name in ("s", "sd", "sdd"):
        worst = max(worst, _rel(getattr(a.plan, name), getattr(b.plan, name)))
    for name in ("tau", "f", "taubar"):
        worst = max(worst, _rel(getattr(a, name), getattr(b, name)))
    print(f"plan_task generic vs fast 3-RRR: largest relative difference {worst:.2e}")
    assert worst < RTOL
    assert a.objective == pytest.approx(b.objective, rel=RTOL)


@pytest.mark.slow
@pytest.mark.parametrize("objective", ["tracking", "peak"])
def test_global_plan_generic_equals_fast_rrr(generic_rrr, objective):
    """The global method plans the generic 3-RRR from its identified polynomials: the
    same plan as ThreeRRR's. Measured: objectives 2.3e-13 (tracking) and 1.5e-14 (peak)
    apart relative, accelerations 4.7e-13 and 2.7e-11 of their largest. The bounds,
    1e-9 and 1e-8, leave room for the coefficients' 1e-12 differences to move the SCP's
    iterates through its path (the same iterations: the plans agree far inside the
    SCP's own 1e-5 stopping tolerance)."""
    robot, smp = generic_rrr
    motion = TaskMotion(smp.t, smp.pose, smp.twist, smp.acc, np.asarray(smp.phase))
    config = Config(redundancy=RedundancyParams(method="global", objective=objective))
    a = plan_task(robot, motion, config)
    b = plan_task(ThreeRRR(), motion, config)
    assert a.plan.report.converged and b.plan.report.converged
    assert a.objective == pytest.approx(b.objective, rel=1e-9)
    scale = float(np.abs(b.plan.sdd).max())
    assert np.abs(a.plan.sdd - b.plan.sdd).max() <= 1e-8 * scale


# ---------------------------------------------------------------------------------------
# The five-bar through the generic route


def square_motion() -> TaskMotion:
    smp = from_params(TrajectoryParams(start=SQUARE_START)).sample_grid()
    return TaskMotion(smp.t, smp.pose[:, :2], smp.twist[:, :2], smp.acc[:, :2], smp.phase)


def five_bar_params(path: Path, params: FiveBarParams, start) -> UrdfParams:
    kin = five_bar_kinematics.inverse_kinematics(params, np.asarray([start]))
    home = {}
    for i in range(2):
        home[f"leg{i + 1}_theta"] = float(kin.theta[0, i]) - 0.02
        home[f"leg{i + 1}_elbow"] = float(kin.beta[0, i] - kin.theta[0, i]) + 0.02
    return UrdfParams(
        urdf=path,
        actuated=("leg1_theta", "leg2_theta"),
        internal=("leg1_slider", "leg2_slider"),
        task_frame="end_effector",
        task=("x", "y"),
        home=home,
    )


@pytest.mark.parametrize(
    "params",
    [
        FiveBarParams(),
        FiveBarParams(l1=0.9, l2=1.1, m1=1.3, m2=1.7, ms=2.5, me=0.8, I1=0.2, I2=0.5),
    ],
    ids=["defaults", "other"],
)
def test_generic_five_bar_equals_the_fast_path(tmp_path, params):
    path = tmp_path / "five_bar.urdf"
    path.write_text(five_bar_model.urdf_string(params), encoding="utf-8")
    motion = square_motion()
    robot = UrdfMechanism(five_bar_params(path, params, motion.pose[0]))
    fast = FiveBar(params)
    assert robot.sizes == fast.sizes and robot.stroke == fast.stroke and robot.diagonal_inputs
    for baseline in ("none", "locked"):
        rows = robot.rows(motion.t, motion.pose, motion.twist, motion.acc, baseline)
        ref = fast.rows(motion.t, motion.pose, motion.twist, motion.acc, baseline)
        assert _rel(rows.taubar, ref.taubar) < RTOL
    s, sd, sdd = _slider_states(len(motion.t), 2, 2, robot.stroke)
    tau, f = robot.efforts(rows, s, sd, sdd)
    tau_ref, f_ref = fast.efforts(ref, s, sd, sdd)
    err = max(_rel(tau, tau_ref), _rel(f, f_ref))
    print(
        f"generic vs fast five-bar: {err:.2e} (relative); residual {rows.poly.residual.max():.2e}"
    )
    assert err < RTOL
    poly = robot.effort_polynomials(rows)
    assert poly is not None
    assert (
        max(
            _rel(getattr(poly, n), getattr(ref.poly, n))
            for n in poly._fields
            if np.any(getattr(ref.poly, n))
        )
        < RTOL
    )


# ---------------------------------------------------------------------------------------
# Refusals

SERIAL_ARM = """<?xml version="1.0"?>
<robot name="arm">
  <link name="base"/>
  <link name="link1">
    <inertial><origin xyz="{c1} 0 0"/><mass value="{m1}"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="{I1}" iyz="0" izz="{I1}"/></inertial>
  </link>
  <link name="link2">
    <inertial><origin xyz="{c2} 0 0"/><mass value="{m2}"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="{I2}" iyz="0" izz="{I2}"/></inertial>
  </link>
  <link name="mass">
    <inertial><origin xyz="0 0 0"/><mass value="{ms}"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="{Is}" iyz="0" izz="{Is}"/></inertial>
  </link>
  <link name="tip"/>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="link1"/>
    <origin xyz="{bx} {by} 0"/><axis xyz="0 0 1"/>
    <limit effort="100" velocity="10" lower="-6.3" upper="6.3"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="{l1} 0 0"/><axis xyz="0 0 1"/>
    <limit effort="100" velocity="10" lower="-6.3" upper="6.3"/>
  </joint>
  <joint name="slider" type="prismatic">
    <parent link="link2"/><child link="mass"/>
    <origin xyz="{a} 0 0"/><axis xyz="1 0 0"/>
    <limit effort="100" velocity="10" lower="{lo}" upper="{hi}"/>
  </joint>
  <joint name="tip_joint" type="fixed">
    <parent link="link2"/><child link="tip"/>
    <origin xyz="{l2} 0 0"/>
  </joint>
</robot>
"""

ARM = dict(
    bx=0.1, by=-0.2, l1=0.7, l2=0.55, c1=0.3, c2=0.25, m1=1.2, m2=0.9, ms=1.5,
    I1=0.05, I2=0.03, Is=0.004, a=0.3, lo=-0.2, hi=0.25,
)  # fmt: skip


def arm_file(tmp_path: Path, text: str = "", **changes) -> Path:
    path = tmp_path / "arm.urdf"
    path.write_text(text or SERIAL_ARM.format(**{**ARM, **changes}), encoding="utf-8")
    return path


def arm_params(path: Path, **changes) -> UrdfParams:
    args = dict(
        urdf=path,
        actuated=("shoulder", "elbow"),
        internal=("slider",),
        task_frame="tip",
        task=("x", "y"),
        home={"shoulder": 0.3, "elbow": 1.2},
    )
    args.update(changes)
    return UrdfParams(**args)


def _refused(exc, params, pattern: str):
    with pytest.raises(exc) as e:
        UrdfMechanism(params)
    message = str(e.value)
    assert "\n" not in message and re.search(pattern, message), message
    return e.value


def test_refuses_a_missing_file(tmp_path):
    err = _refused(ConfigError, arm_params(tmp_path / "nope.urdf"), r"^robot\.urdf: cannot read")
    assert err.exit_code == 2 and "nope.urdf" in str(err)


def test_refuses_a_file_pinocchio_cannot_build(tmp_path):
    text = (
        "<robot name='x'><link name='a'/><joint name='j' type='revolute'>"
        "<parent link='a'/><child link='missing'/></joint></robot>"
    )
    path = arm_file(tmp_path, text=text)
    err = _refused(ModelError, arm_params(path), r"arm\.urdf: ")
    assert err.exit_code == 8


@pytest.mark.parametrize(
    "changes, key, pattern",
    [
        (
            {"actuated": ("shoulder", "elbo")},
            "robot.actuated",
            r"no joint 'elbo' in arm\.urdf \(movable joints: shoulder, elbow, slider\)",
        ),
        ({"actuated": ("shoulder", "tip_joint")}, "robot.actuated", r"joint 'tip_joint' is fixed"),
        (
            {"internal": ("slidr",)},
            "robot.internal",
            r"no joint 'slidr'.*movable joints: shoulder, elbow, slider",
        ),
        (
            {"internal": ("elbow",), "actuated": ("shoulder", "slider")},
            "robot.internal",
            r"'elbow' is revolute: an internal joint must be prismatic",
        ),
        (
            {"internal": ("slider",), "actuated": ("shoulder", "slider")},
            "robot.internal",
            r"also in robot\.actuated",
        ),
        (
            {"task_frame": "tipp"},
            "robot.task_frame",
            r"no frame 'tipp' in arm\.urdf \(links: base, link1, link2, mass, tip\)",
        ),
        ({"home": {"knee": 0.1}}, "robot.home.knee", r"no joint 'knee'"),
        (
            {"home": {"shoulder": [0, 0, 0]}},
            "robot.home.shoulder",
            r"is revolute: its home is a number",
        ),
    ],
)
def test_refuses_unknown_or_wrong_names(tmp_path, changes, key, pattern):
    err = _refused(ConfigError, arm_params(arm_file(tmp_path), **changes), pattern)
    assert err.key == key and str(err).startswith(key + ": ")


@pytest.mark.parametrize(
    "changes, key",
    [
        ({"task": ("x", "phi")}, "robot.task"),
        ({"actuated": "shoulder"}, "robot.actuated"),
        ({"internal": ()}, "robot.internal"),
        ({"actuated": ("shoulder", "shoulder")}, "robot.actuated"),
        ({"home": {"elbow": math.nan}}, "robot.home.elbow"),
        ({"task_frame": ""}, "robot.task_frame"),
    ],
)
def test_refuses_malformed_parameters(tmp_path, changes, key):
    with pytest.raises(ConfigError) as e:
        arm_params(arm_file(tmp_path), **changes)
    assert e.value.key == key and "\n" not in str(e.value)


def test_refuses_no_parameters():
    with pytest.raises(ConfigError, match=r"^robot\.urdf: a URDF mechanism has no defaults"):
        robots.mechanism("urdf")


def test_refuses_an_internal_joint_that_moves_the_task_frame(tmp_path):
    """The tip rides on the slider: moving it moves the task, kinematic redundancy."""
    text = SERIAL_ARM.format(**ARM).replace(
        '<parent link="link2"/><child link="tip"/>', '<parent link="mass"/><child link="tip"/>'
    )
    _refused(
        ConfigError,
        arm_params(arm_file(tmp_path, text=text)),
        r"^robot\.internal: joint 'slider' moves the task frame 'tip': that is kinematic "
        r"redundancy, not internal redundancy",
    )


def test_refuses_an_internal_joint_that_moves_a_closure(rrr_file, tmp_path):
    """The 3-RRR with leg 1's loop closed at its mass instead of its tip."""
    text = urdf_string().replace('frame1="leg1_tip"', 'frame1="leg1_mass"')
    path = tmp_path / "moved.urdf"
    path.write_text(text, encoding="utf-8")
    _refused(
        ConfigError,
        rrr_params(path, paper_grid().pose[0]),
        r"^robot\.internal: joint 'leg1_slider' moves closure 'loop1'",
    )


def test_refuses_unknowns_that_do_not_match_the_equations(tmp_path):
    err = _refused(
        MechanismError,
        arm_params(arm_file(tmp_path), task=("x", "y", "phi"), actuated=("shoulder", "elbow")),
        r"2 unknown joint velocities \(nv 3 less 1 internal\) for 3 equations \(0 point "
        r"closures x 2 rows \+ 3 task coordinates\)",
    )
    assert err.exit_code == 8


def test_refuses_actuators_that_do_not_match_the_task(rrr_file):
    # two motors and a passive base joint: the counts of the kinematics still match
    _refused(
        MechanismError,
        rrr_params(rrr_file, paper_grid().pose[0], actuated=("leg1_theta", "leg2_theta")),
        r"2 actuated joints for 3 task coordinates",
    )


def test_refuses_a_home_from_which_the_loops_cannot_be_closed(tmp_path):
    """Leg 1's vertex moved 10 m out on the platform: no assembly closes loop 1."""
    text = urdf_string()
    i = text.index('<joint name="platform_vertex1_joint"')
    j = text.index("<origin xyz=", i)
    k = text.index('"', j + len("<origin xyz=") + 1)
    text = text[:j] + '<origin xyz="10.0 0.0 0.0' + text[k:]
    path = tmp_path / "open.urdf"
    path.write_text(text, encoding="utf-8")
    err = _refused(
        ConfigError,
        rrr_params(path, paper_grid().pose[0]),
        r"^robot\.home: the loops cannot be closed from this home: closure residual "
        r"7\.38 m left \(length scale 10 m\)",
    )
    assert err.exit_code == 2


def test_refuses_a_task_frame_the_actuators_cannot_move(tmp_path):
    """The task frame on link 1 alone: the elbow's motor cannot move it."""
    _refused(
        ConfigError,
        arm_params(arm_file(tmp_path), task_frame="link1"),
        r"^robot\.actuated: the actuated joints cannot move the task frame 'link1' in every "
        r"task coordinate at home",
    )


def test_refuses_limits_that_do_not_straddle_zero(tmp_path):
    _refused(
        ConfigError,
        arm_params(arm_file(tmp_path, lo=0.0, hi=0.4)),
        r"^robot\.internal: the limits \[0\.0, 0\.4\] m of joint 'slider' must straddle 0",
    )


def test_refuses_a_joint_out_of_the_plane(tmp_path):
    text = SERIAL_ARM.format(**ARM).replace(
        '<origin xyz="0.7 0 0"/><axis xyz="0 0 1"/>', '<origin xyz="0.7 0 0"/><axis xyz="0 1 0"/>'
    )
    _refused(
        MechanismError,
        arm_params(arm_file(tmp_path, text=text)),
        r"joint 'elbow' moves out of the base's xy plane",
    )


def test_refuses_rows_out_of_reach_and_singular(tmp_path):
    """A pose out of reach, a stretched arm (serial singularity) and the elbow flipping
    between rows (a singularity stepped over), each naming the row's time."""
    robot = UrdfMechanism(arm_params(arm_file(tmp_path)))
    zero = np.zeros((1, 2))
    with pytest.raises(UnreachablePoseError, match=r"^t = 0\.5 s, pose \(x=3 m, y=0 m\): "):
        robot.rows(np.array([0.5]), np.array([[3.0, 0.0]]), zero, zero)
    reach = ARM["l1"] + ARM["l2"]
    base = np.array([ARM["bx"], ARM["by"]])
    with pytest.raises(
        SerialSingularityError, match=r"^t = 0\.25 s, .*serial singularity: condition number"
    ):
        d = np.array([np.cos(0.9), np.sin(0.9)])
        robot.rows(np.array([0.25]), (base + (reach - 1e-9) * d)[None], zero, zero)
    # a grid too coarse for the motion: row 0 near the stretched arm moving outwards at
    # 20 m/s; its prediction for row 1 (the same point) overshoots to the other elbow
    # branch, where Newton converges: the working mode would change
    d = np.array([np.cos(0.3), np.sin(0.3)])
    p0 = base + 1.2 * d
    twist = np.stack([20.0 * d, np.zeros(2)])
    with pytest.raises(
        SerialSingularityError,
        match=r"^t = 0\.01 s, .*: the path crosses a serial singularity between t = 0 s and "
        r"t = 0\.01 s \(det of the map from the actuated rates to the task's changes sign",
    ):
        robot.rows(np.array([0.0, 0.01]), np.stack([p0, p0]), twist, np.zeros((2, 2)))
    # a jump to the point mirrored through the base, which Newton cannot follow
    p1 = base + 0.8 * np.array([np.cos(0.3 + np.pi), np.sin(0.3 + np.pi)])
    p0 = base + 0.8 * np.array([np.cos(0.3), np.sin(0.3)])
    with pytest.raises(UnreachablePoseError, match=r"^t = 0\.01 s, .*from the previous row"):
        robot.rows(np.array([0.0, 0.01]), np.stack([p0, p1]), np.zeros((2, 2)), np.zeros((2, 2)))


def test_refuses_a_parallel_singularity_stepped_over(tmp_path):
    """The default five-bar's distal links align at (0.25, 0.661) m: two rows on either
    side of that point are refused (the Newton solve from the first row lands on the
    other assembly, or the row is singular), naming the second row's time."""
    path = tmp_path / "five_bar.urdf"
    path.write_text(five_bar_model.urdf_string(), encoding="utf-8")
    robot = UrdfMechanism(five_bar_params(path, FiveBarParams(), SQUARE_START))
    times = np.array([0.0, 0.01])
    pose = np.array([[0.25, 0.72], [0.25, 0.60]])
    with pytest.raises(ParallelSingularityError) as e:
        robot.rows(times, pose, np.zeros((2, 2)), np.zeros((2, 2)))
    assert str(e.value).startswith("t = 0.01 s, pose (x=0.25 m, y=0.6 m): ")


def test_rows_of_another_mechanism_are_refused(generic_rrr):
    robot, smp = generic_rrr
    other = ThreeRRR().rows(smp.t[:2], smp.pose[:2], smp.twist[:2], smp.acc[:2])
    zeros = np.zeros((2, 3))
    with pytest.raises(MechanismError, match=r"a URDF mechanism's rows are UrdfRows, got GridRows"):
        robot.efforts(other, zeros, zeros, zeros)


# ---------------------------------------------------------------------------------------
# A serial arm with a slider on its second link, against Newton-Euler by hand


def _u(a):
    return np.stack([np.cos(a), np.sin(a)], axis=-1)


def _cross(p, q):
    return p[..., 0] * q[..., 1] - p[..., 1] * q[..., 0]


def arm_by_hand(th, thd, thdd, s, sd, sdd, p=ARM):
    """Tip position, velocity, acceleration and the efforts (tau1, tau2, f) of the arm,
    written from the bodies' point accelerations (Newton-Euler in the plane), each row
    an (N,) array, for the arm's parameters ``p``. Angles absolute: phi1 = theta1,
    phi2 = theta1 + theta2."""
    b = np.array([p["bx"], p["by"]])
    p1, p2 = th[:, 0], th[:, 0] + th[:, 1]
    w1, w2 = thd[:, 0], thd[:, 0] + thd[:, 1]
    al1, al2 = thdd[:, 0], thdd[:, 0] + thdd[:, 1]
    u1, u2 = _u(p1), _u(p2)
    n1, n2 = _u(p1 + np.pi / 2), _u(p2 + np.pi / 2)
    col = lambda x: x[:, None]  # noqa: E731
    J2 = b + p["l1"] * u1
    J2d = p["l1"] * col(w1) * n1
    J2dd = p["l1"] * (col(al1) * n1 - col(w1**2) * u1)

    def on_link2(rho, rhod, rhodd):
        pos = J2 + col(rho) * u2
        vel = J2d + col(rhod) * u2 + col(rho * w2) * n2
        acc = J2dd + col(rhodd) * u2 + 2 * col(rhod * w2) * n2
        acc = acc + col(rho) * (col(al2) * n2 - col(w2**2) * u2)
        return pos, vel, acc

    zero = np.zeros_like(s)
    tip, tipd, tipdd = on_link2(p["l2"] + zero, zero, zero)
    P1 = b + p["c1"] * u1
    P1dd = p["c1"] * (col(al1) * n1 - col(w1**2) * u1)
    P2, _, P2dd = on_link2(p["c2"] + zero, zero, zero)
    Pm, _, Pmdd = on_link2(p["a"] + s, sd, sdd)
    m1, m2, ms = p["m1"], p["m2"], p["ms"]
    spin2 = (p["I2"] + p["Is"]) * al2
    tau2 = spin2 + m2 * _cross(P2 - J2, P2dd) + ms * _cross(Pm - J2, Pmdd)
    tau1 = p["I1"] * al1 + m1 * _cross(P1 - b, P1dd) + spin2
    tau1 = tau1 + m2 * _cross(P2 - b, P2dd) + ms * _cross(Pm - b, Pmdd)
    f = ms * np.sum(Pmdd * u2, axis=1)
    return (tip, tipd, tipdd), np.stack([tau1, tau2], axis=1), f[:, None]


def arc_motion(n: int = 301, T: float = 1.5) -> TaskMotion:
    """The tip along an arc of radius 0.15 m, a quintic in time from rest to rest."""
    t = np.linspace(0.0, T, n)
    tau = t / T
    g = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    gd = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / T
    gdd = (60 * tau - 180 * tau**2 + 120 * tau**3) / T**2
    centre, r, a0, da = np.array([0.55, 0.45]), 0.15, -0.5, 2.0
    al, ald, aldd = a0 + da * g, da * gd, da * gdd
    pose = centre + r * _u(al)
    twist = r * ald[:, None] * _u(al + np.pi / 2)
    acc = r * (aldd[:, None] * _u(al + np.pi / 2) - (ald**2)[:, None] * _u(al))
    twist[-1] = acc[-1] = 0.0
    phase = np.array(["corner"] * (n - 1) + ["rest"])
    return TaskMotion(t, pose, twist, acc, phase)


def test_serial_arm_against_newton_euler_by_hand(tmp_path):
    """The arm's inverse kinematics (tip position, velocity, acceleration recomputed by
    hand from the joint motion) and efforts at random slider states against the hand
    formulas; B is 2 x 1, so the mechanism is not diagonal."""
    robot = UrdfMechanism(arm_params(arm_file(tmp_path)))
    assert robot.sizes == (2, 1, 2) and robot.stroke == 0.2 and robot.diagonal_inputs is False
    motion = arc_motion()
    rows = robot.rows(motion.t, motion.pose, motion.twist, motion.acc)
    model = robot.model.model
    iv = [int(model.idx_vs[model.getJointId(n)]) for n in ("shoulder", "elbow")]
    th, thd, thdd = rows.kin.q[:, iv], rows.kin.v[:, iv], rows.kin.a[:, iv]
    s, sd, sdd = _slider_states(len(motion.t), 1, 3, robot.stroke)
    (tip, tipd, tipdd), tau_h, f_h = arm_by_hand(th, thd, thdd, s[:, 0], sd[:, 0], sdd[:, 0])
    # the kinematics: exact solutions to Newton's tolerance (1e-12 of the length scale)
    assert np.max(np.abs(tip - motion.pose)) < 1e-11
    assert _rel(tipd, motion.twist) < 1e-10 and _rel(tipdd, motion.acc) < 1e-10
    tau, f = robot.efforts(rows, s, sd, sdd)
    err = max(_rel(tau, tau_h), _rel(f, f_h))
    print(
        f"serial arm vs Newton-Euler by hand: {err:.2e} (relative); "
        f"residual {rows.poly.residual.max():.2e}"
    )
    assert err < RTOL
    # the baselines: none = the mass removed (ms = 0), locked = the mass held at s = 0
    zero = np.zeros_like(s[:, 0])
    _, tau_locked, _ = arm_by_hand(th, thd, thdd, zero, zero, zero)
    locked = robot.rows(motion.t, motion.pose, motion.twist, motion.acc, "locked")
    assert _rel(locked.taubar, tau_locked) < RTOL
    bare = {**ARM, "ms": 0.0, "Is": 0.0}  # the slider's body removed, its spin too
    _, tau_bare, _ = arm_by_hand(th, thd, thdd, zero, zero, zero, bare)
    assert _rel(rows.taubar, tau_bare) < RTOL
    # the affine form hands out full B (2 x 1) and C (1 x 1)
    affine = robot.row_affine(rows, np.array([10, 200]))
    form = affine(200, [s[200, 0]], [sd[200, 0]])
    assert np.shape(form.B) == (2, 1) and np.shape(form.C) == (1, 1)
    u = np.asarray(form.tau_c) + np.asarray(form.B)[:, 0] * sdd[200, 0]
    assert np.allclose(u, tau[200], rtol=1e-12, atol=1e-12)
    with pytest.raises(MechanismError, match="gives no effort polynomials of the global"):
        robot.effort_polynomials(rows)  # two motors, one slider


def test_serial_arm_planned_by_the_qp(tmp_path):
    """The closed form is refused (the slider drives both motors' torques); daqp plans
    it within the limits, and the plan's efforts are the hand formulas'."""
    robot = UrdfMechanism(arm_params(arm_file(tmp_path)))
    motion = arc_motion()
    with pytest.raises(ConfigError, match=r"^redundancy\.solver: 'closed-form' solves only"):
        plan_task(robot, motion, Config())
    config = Config(redundancy=RedundancyParams(solver="daqp", sdot_max=0.5, sddot_max=10.0))
    result = plan_task(robot, motion, config)
    plan = result.plan
    assert np.abs(plan.s).max() <= robot.stroke * (1 + 1e-9)
    assert np.abs(plan.sd).max() <= 0.5 * (1 + 1e-9) and np.abs(plan.sdd).max() <= 10.0 * (1 + 1e-9)
    assert np.abs(plan.s).max() > 0.01  # the mass moves
    rows = result.rows
    model = robot.model.model
    iv = [int(model.idx_vs[model.getJointId(n)]) for n in ("shoulder", "elbow")]
    th, thd, thdd = rows.kin.q[:, iv], rows.kin.v[:, iv], rows.kin.a[:, iv]
    _, tau_h, f_h = arm_by_hand(th, thd, thdd, plan.s[:, 0], plan.sd[:, 0], plan.sdd[:, 0])
    assert _rel(result.tau, tau_h) < RTOL and _rel(result.f, f_h) < RTOL


def test_a_mechanism_that_breaks_the_assumption_is_refused(tmp_path, monkeypatch):
    """The identification's check, made strict enough that round-off fails it: the
    refusal names the first row's time and the miss."""
    from rrr_pin.robots.urdf import efforts

    robot = UrdfMechanism(arm_params(arm_file(tmp_path)))
    motion = arc_motion(11)
    monkeypatch.setattr(efforts, "VERIFY_RTOL", 1e-300)
    with pytest.raises(MechanismError) as e:
        robot.rows(motion.t, motion.pose, motion.twist, motion.acc)
    assert re.match(
        r"^t = 0 s: the efforts are not of the form c\(s, sd\) \+ B\(s\) sdd", str(e.value)
    )
    assert e.value.exit_code == 8
