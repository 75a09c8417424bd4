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
from rrr_pin.params import Config, RobotParams, TrajectoryParams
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
    assert not any("slider" in n for n in names)  # their positions are the s columns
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
    cols = robot.joint_columns(rows)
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
        r"[0-9.e-]+ m left \(length scale [0-9.]+ m\)",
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
    # the same point with the elbow bent the other way, next to the first one: the
    # Newton solve from row 0 stays on its branch, so it is the arm's mirror point
    p0 = base + 0.8 * np.array([np.cos(0.3), np.sin(0.3)])
    times = np.array([0.0, 0.01])
    # a jump across the line through the base, which mirrors the elbow
    p1 = base + 0.8 * np.array([np.cos(0.3 + np.pi), np.sin(0.3 + np.pi)])
    with pytest.raises((SerialSingularityError, UnreachablePoseError)) as e:
        robot.rows(times, np.stack([p0, p1]), np.zeros((2, 2)), np.zeros((2, 2)))
    assert str(e.value).startswith("t = 0.01 s, ")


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
