"""The mechanism seam: the interface, the registry, the 3-RRR as one implementation, and
a mechanism from outside the package planned by the per-step planner."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from rrr_pin import robots
from rrr_pin.dynamics import RRRDynamics
from rrr_pin.errors import ConfigError, MechanismError
from rrr_pin.mechanism import Mechanism, Sizes
from rrr_pin.params import Config, RedundancyParams, RobotParams
from rrr_pin.redundancy.task_plan import TaskMotion, plan_task
from rrr_pin.robots.three_rrr import ThreeRRR
from rrr_pin.run import run
from rrr_pin.trajectory import from_params

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
#: Bound on the child that loads a mechanism through an entry point [s] (~3 s idle).
CHILD_TIMEOUT_S = 300


def _toy_module():
    sys.path.insert(0, str(EXAMPLES))
    try:
        import mechanism_toy_arms
    finally:
        sys.path.remove(str(EXAMPLES))
    return mechanism_toy_arms


# ---------------------------------------------------------------------------------------
# Registry


def test_the_default_kind_is_the_3rrr():
    m = robots.mechanism()
    assert isinstance(m, ThreeRRR) and m.kind == robots.DEFAULT_KIND == "3rrr"
    assert m.params == RobotParams()
    assert "3rrr" in robots.kinds()
    p = RobotParams(l2=0.7)
    assert robots.mechanism("3rrr", p).stroke == 0.7


def test_an_unknown_kind_names_the_registered_ones():
    with pytest.raises(MechanismError) as e:
        robots.mechanism("no_such_robot")
    assert str(e.value).startswith("no mechanism of kind 'no_such_robot' (registered: ")
    assert "3rrr" in str(e.value) and e.value.exit_code == 8


def test_register_and_unregister():
    toy = _toy_module()
    kind = "toy_arms_registry_test"
    robots.register(kind, toy.ToyArms)
    try:
        assert kind in robots.kinds()
        assert isinstance(robots.mechanism(kind), toy.ToyArms)
        with pytest.raises(MechanismError, match="already registered"):
            robots.register(kind, toy.ToyArms)
        robots.register(kind, toy.ToyArms, replace=True)
    finally:
        robots.unregister(kind)
    assert kind not in robots.kinds()
    with pytest.raises(MechanismError, match="built in"):
        robots.unregister("3rrr")
    with pytest.raises(MechanismError, match="letters, digits and underscores"):
        robots.register("has space", toy.ToyArms)


def test_a_factory_that_makes_no_mechanism_is_refused():
    robots.register("not_a_mechanism", lambda params=None: object())
    try:
        with pytest.raises(MechanismError, match="made a object, not a rrr_pin"):
            robots.mechanism("not_a_mechanism")
    finally:
        robots.unregister("not_a_mechanism")


def test_a_mechanism_must_give_the_core_members():
    class Half(Mechanism):
        kind = "half"

    with pytest.raises(TypeError, match="abstract"):
        Half()  # type: ignore[abstract]


# ---------------------------------------------------------------------------------------
# The 3-RRR as a Mechanism


def test_three_rrr_members():
    robot = ThreeRRR(RobotParams(l2=0.9))
    assert robot.sizes == Sizes(3, 3, 3) and robot.stroke == 0.9
    assert robot.task_names == ("x", "y", "phi") and robot.diagonal_inputs
    assert robot == ThreeRRR(RobotParams(l2=0.9)) != ThreeRRR()
    assert "<loop_closure" in robot.urdf()
    assert robot.summary_parameters() == Config(robot=robot.params).to_dict()["robot"]
    with pytest.raises(MechanismError, match="takes rrr_pin.params.RobotParams"):
        ThreeRRR("paper")  # type: ignore[arg-type]


def test_angular_radius_is_the_mechanisms():
    # the 3-RRR's is its platform radius, the same float the motion file's phases read
    # from RobotParams before; the interface's default 0.0 for a task without phi
    assert ThreeRRR().angular_radius == RobotParams().platform_radius == 0.25
    assert ThreeRRR(RobotParams(platform_radius=0.1)).angular_radius == 0.1
    assert robots.mechanism("five_bar").angular_radius == 0.0
    toy = _toy_module().ToyArms()
    assert type(toy).angular_radius is Mechanism.angular_radius and toy.angular_radius == 0.0


def test_the_viewer_members_are_optional():
    """A mechanism without a meshcat scene (the toy arms) refuses each viewer member
    with a MechanismError naming its kind and the member."""
    robot = _toy_module().ToyArms()
    cols = {"t": np.zeros(2)}
    for call, what in (
        (lambda: robot.tree_configurations(cols), "tree configurations"),
        (robot.base_points, "base points"),
        (lambda: robot.workspace_points(cols), "workspace points"),
        (robot.visual_width, "visual width"),
        (robot.torque_marker_radius, "torque marker radius"),
    ):
        with pytest.raises(MechanismError) as e:
            call()
        assert str(e.value) == (
            f"mechanism 'toy_arms' has no {what} (no meshcat scene for rrr-pin viz)"
        )


def test_three_rrr_viewer_members():
    """The 3-RRR's scene: its tree configurations close the three loops (each leg's tip
    on its platform vertex, Pinocchio's forward kinematics), the base points are G_i."""
    import pinocchio as pin

    from rrr_pin.robots.loop_urdf import load_urdf_text

    robot = ThreeRRR()
    cols = {k: np.asarray(v) for k, v in run(Config()).columns.items() if k != "phase"}
    q = robot.tree_configurations(cols)
    model = load_urdf_text(robot.urdf()).model
    data = model.createData()
    assert q.shape == (len(cols["t"]), model.nq)
    worst = 0.0
    for k in range(0, len(q), 7):
        pin.framesForwardKinematics(model, data, q[k])
        for i in (1, 2, 3):
            tip = data.oMf[model.getFrameId(f"leg{i}_tip")].translation
            vertex = data.oMf[model.getFrameId(f"platform_vertex{i}")].translation
            worst = max(worst, float(np.abs(tip - vertex).max()))
    # closed-form inverse kinematics of 1 m links: round-off, ~1e-15 m
    assert worst <= 1e-12
    assert np.array_equal(robot.base_points(), RobotParams().base_points)
    pts = robot.workspace_points(cols)
    assert pts.shape[1] == 2 and np.isin(cols["x"], pts[:, 0]).all()
    assert robot.visual_width() == 0.02 and robot.torque_marker_radius() == 0.3


def test_three_rrr_result_columns_are_the_contract():
    from rrr_pin.run_folder import RESULT_COLUMNS

    robot = ThreeRRR()
    assert robot.result_columns() == RESULT_COLUMNS
    cols = run(Config()).columns
    assert tuple(cols) == RESULT_COLUMNS


def test_toy_arms_result_columns():
    robot = _toy_module().ToyArms()
    assert robot.result_columns() == (
        "t", "theta1", "theta2", "theta1d", "theta2d", "theta1dd", "theta2dd",
        "s1", "s2", "s3", "sd1", "sd2", "sd3", "sdd1", "sdd2", "sdd3",
        "tau1", "tau2", "taubar1", "taubar2", "f1", "f2", "f3", "phase",
    )  # fmt: skip


def test_three_rrr_inputs_are_diagonal_on_states_it_was_not_derived_on():
    """``diagonal_inputs`` is a claim: B and C from the full Pinocchio closed-loop model
    (a second formulation) at random states have no off-diagonal entries beyond
    round-off, and their diagonals are the rows' affine form's."""
    robot = ThreeRRR()
    dyn = RRRDynamics(robot.params)
    rng = np.random.default_rng(7)
    smp = from_params(Config().trajectory, robot=robot.params).sample_grid()
    ks = rng.choice(len(smp.t), size=6, replace=False)
    rows = robot.rows(smp.t, smp.pose, smp.twist, smp.acc)
    affine = robot.row_affine(rows, ks)
    for k in ks.tolist():
        s, sd = rng.uniform(-0.9, 0.9, 3), rng.uniform(-1.0, 1.0, 3)
        form = dyn.affine(smp.pose[k], smp.twist[k], smp.acc[k], s, sd)
        tau_c, b, f_c, c = affine(k, s.tolist(), sd.tolist())
        # efforts of O(10) N m: the two formulations agree to round-off of that size
        assert_allclose(form.B - np.diag(np.diag(form.B)), 0.0, atol=1e-12)
        assert_allclose(form.C - np.diag(np.diag(form.C)), 0.0, atol=1e-12)
        assert_allclose(np.diag(form.B), b, atol=1e-12)
        assert_allclose(np.diag(form.C), c, atol=1e-12)
        assert_allclose(form.tau0, tau_c, atol=1e-10)
        assert_allclose(form.f0, f_c, atol=1e-10)


def test_three_rrr_full_model_is_its_closed_loop_model():
    """The 3-RRR's full model is its RRRDynamics, reused when given and refused when it is
    another robot's; a mechanism without one (the toy arms) has None."""
    robot = ThreeRRR()
    dyn = robot.full_model()
    assert isinstance(dyn, RRRDynamics) and dyn.robot == robot.params
    assert robot.full_model(dyn) is dyn
    with pytest.raises(ValueError, match="not of config.robot"):
        ThreeRRR(RobotParams(ms=0.5)).full_model(dyn)
    with pytest.raises(ValueError, match="not of config.robot"):
        robot.full_model(object())
    toy = _toy_module().ToyArms()
    assert toy.full_model() is None and toy.full_model(dyn) is None


def test_three_rrr_row_dynamics_is_its_model_at_the_rows():
    """row_dynamics evaluates the closed-loop model at each row's platform motion: the
    same efforts as the rows' exact polynomials at random slider states."""
    robot = ThreeRRR()
    rng = np.random.default_rng(11)
    smp = from_params(Config().trajectory, robot=robot.params).sample_grid()
    rows = robot.rows(smp.t, smp.pose, smp.twist, smp.acc)
    at = robot.row_dynamics(rows)
    for k in rng.choice(len(smp.t), size=5, replace=False).tolist():
        s, sd, sdd = rng.uniform(-0.9, 0.9, 3), rng.uniform(-1, 1, 3), rng.uniform(-5, 5, 3)
        u = at(k, s.tolist(), sd.tolist())(sdd)
        tau, f = robot.efforts(rows.take([k]), s[None], sd[None], sdd[None])
        # efforts of O(10) N m by two formulations (Pinocchio, the polynomials): they
        # agree to round-off of that size
        assert u.shape == (6,)
        assert_allclose(u[:3], tau[0], atol=1e-10)
        assert_allclose(u[3:], f[0], atol=1e-10)


def test_plan_task_on_the_3rrr_is_the_run():
    """The generic route (a task motion handed row by row to :func:`plan_task`) plans
    the 3-RRR exactly as :func:`run` does on the paper's path: the same arithmetic, so
    the same bits."""
    cfg = Config()
    result = run(cfg)
    smp = from_params(cfg.trajectory, robot=cfg.robot).sample_grid()
    motion = TaskMotion(smp.t, smp.pose, smp.twist, smp.acc, np.asarray(smp.phase))
    task = plan_task(ThreeRRR(cfg.robot), motion, cfg)
    cols = result.columns
    assert len(task.plan.labels) == len(cols["t"])
    assert list(task.plan.labels) == cols["phase"].tolist()
    for i in range(3):
        for name, a in (("s", task.plan.s), ("sd", task.plan.sd), ("sdd", task.plan.sdd)):
            assert np.array_equal(a[:, i], cols[f"{name}{i + 1}"])
        assert np.array_equal(task.tau[:, i], cols[f"tau{i + 1}"])
        assert np.array_equal(task.f[:, i], cols[f"f{i + 1}"])
        assert np.array_equal(task.taubar[:, i], cols[f"taubar{i + 1}"])
    assert np.array_equal(task.t, cols["t"])
    assert task.objective == result.report.planner.objective


# ---------------------------------------------------------------------------------------
# A mechanism of another shape: the example's two arms with three sliders


def test_toy_arms_through_the_per_step_planner():
    toy = _toy_module()
    robot = toy.ToyArms()
    # the efforts against the momentum of the point masses (finite differences of
    # finite differences, h = 1e-5 and 1e-4: truncation ~1e-8, round-off ~1e-7)
    assert toy.momentum_check(robot) < 1e-5
    cfg = Config(redundancy=RedundancyParams(solver="daqp", sdot_max=1.0, sddot_max=20.0))
    result = plan_task(robot, toy.swing(), cfg)
    plan, red = result.plan, cfg.redundancy
    assert plan.s.shape == plan.sdd.shape == (len(plan.labels), 3)
    assert result.tau.shape == result.taubar.shape == (len(plan.labels), 2)
    # limits within the planner's relative round-off (1e-9 of the limit)
    assert np.abs(plan.s).max() <= robot.stroke * (1 + 1e-9)
    assert np.abs(plan.sd).max() <= red.sdot_max * (1 + 1e-9)
    assert np.abs(plan.sdd).max() <= red.sddot_max * (1 + 1e-9)
    # the limits are reached, so the test sees a constrained plan, not a free one
    assert np.abs(plan.s).max() >= 0.99 * robot.stroke
    assert plan.labels[-1] == "hold" and not np.any(plan.s[-1]) and not np.any(plan.sd[-1])
    # the motion law: each row's state follows from the previous row's
    dt = float(result.t[1])
    assert_allclose(
        plan.s[1:], plan.s[:-1] + plan.sd[:-1] * dt + 0.5 * plan.sdd[:-1] * dt**2, atol=1e-12
    )
    assert_allclose(plan.sd[1:], plan.sd[:-1] + plan.sdd[:-1] * dt, atol=1e-12)
    # the sliders pay: a lower objective than with the masses held at 0
    assert result.objective < 0.7 * toy.lambda0(robot, result, cfg)
    # each checked step is the optimum of its QP (L-BFGS-B's tolerance ~1e-12 relative)
    assert toy.step_optimality(robot, result, cfg) <= 1e-9


def test_closed_form_and_other_methods_refuse_coupled_sliders():
    toy = _toy_module()
    robot, motion = toy.ToyArms(), toy.swing()
    with pytest.raises(ConfigError) as e:
        plan_task(robot, motion, Config())  # the default solver is the closed form
    assert e.value.key == "redundancy.solver"
    assert "mechanism 'toy_arms' couples them" in str(e.value)
    with pytest.raises(ConfigError) as e:
        plan_task(robot, motion, Config(redundancy=RedundancyParams(method="slsqp")))
    assert e.value.key == "redundancy.method"
    assert str(e.value).endswith(
        "method 'slsqp' plans the mechanisms that give their full inverse dynamics: "
        "mechanism 'toy_arms' gives no full inverse dynamics (it has no replay tree); "
        "mechanism 'toy_arms' plans with method 'qp'"
    )
    # the global method plans the mechanisms that give effort polynomials (not this one)
    with pytest.raises(ConfigError) as e:
        plan_task(robot, motion, Config(redundancy=RedundancyParams(method="global")))
    assert e.value.key == "redundancy.method"
    assert str(e.value).endswith(
        "method 'global' plans the mechanisms that give their efforts as polynomials: "
        "mechanism 'toy_arms' gives no effort polynomials; mechanism 'toy_arms' plans with "
        "method 'qp'"
    )


@pytest.mark.parametrize(
    "change, key",
    [
        (lambda m: m._replace(pose=m.pose[:, :1]), "motion.pose"),
        (lambda m: m._replace(t=m.t * 1.0001 ** np.arange(len(m.t))), "motion.t"),
        (lambda m: m._replace(acc=np.vstack([m.acc[:-1], [[1.0, 0.0]]])), "motion.acc"),
        (lambda m: m._replace(phase=m.phase[:-1]), "motion.phase"),
        (lambda m: m._replace(twist=np.where(m.twist > 0.5, np.nan, m.twist)), "motion.twist"),
    ],
)
def test_a_motion_that_does_not_fit_is_refused_naming_it(change, key):
    toy = _toy_module()
    with pytest.raises(ConfigError) as e:
        plan_task(toy.ToyArms(), change(toy.swing()))
    assert e.value.key == key


@pytest.mark.slow
def test_a_mechanism_from_another_package_through_its_entry_point(tmp_path):
    """A package installed beside rrr_pin (its dist-info on the path, as pip leaves it)
    registers its mechanism under the entry-point group; a fresh interpreter finds it by
    kind and plans it."""
    dist = tmp_path / "site"
    info = dist / "toy_arms_robot-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: toy-arms-robot\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(
        f"[{robots.ENTRY_POINT_GROUP}]\ntoy_arms = mechanism_toy_arms:ToyArms\n"
        "broken = no_such_module_anywhere:Thing\n"
    )
    script = """
import json
import numpy as np
from rrr_pin import robots
from rrr_pin.errors import MechanismError
from rrr_pin.params import Config, RedundancyParams
from rrr_pin.redundancy.task_plan import plan_task
import mechanism_toy_arms as toy
robot = robots.mechanism("toy_arms")
try:
    robots.mechanism("broken")
    broken = None
except MechanismError as e:
    broken = str(e)
cfg = Config(redundancy=RedundancyParams(solver="daqp", sdot_max=1.0, sddot_max=20.0))
r = plan_task(robot, toy.swing(), cfg)
print(json.dumps({"kinds": list(robots.kinds()), "type": type(robot).__module__,
    "broken": broken, "objective": r.objective, "held": toy.lambda0(robot, r, cfg),
    "rows": len(r.plan.labels), "smax": float(np.abs(r.plan.s).max())}))
"""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        [str(dist), str(EXAMPLES)] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else [])
    )
    proc = subprocess.run(
        [sys.executable, "-c", script],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
        timeout=CHILD_TIMEOUT_S,
    )
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert {"3rrr", "toy_arms", "broken"} <= set(out["kinds"])
    assert out["type"] == "mechanism_toy_arms"
    assert out["broken"].startswith(
        "mechanism kind 'broken': cannot load no_such_module_anywhere:Thing "
        "(ModuleNotFoundError: No module named 'no_such_module_anywhere')"
    )
    assert out["rows"] == 451 and out["smax"] <= 0.3 * (1 + 1e-9)
    assert out["objective"] < 0.7 * out["held"]


# ---------------------------------------------------------------------------------------
# [robot] kind


def test_robot_kind_3rrr_is_the_default_and_changes_nothing(tmp_path):
    from rrr_pin.params import config_from_dict

    given = config_from_dict({"robot": {"kind": "3rrr", "l2": 0.8}})
    assert given == config_from_dict({"robot": {"l2": 0.8}})
    assert "kind" not in given.to_dict()["robot"]  # a 3-RRR summary as before


@pytest.mark.parametrize(
    "kind, message",
    [
        (3, "robot.kind: must be a string, got int 3"),
        ("five_bars", "robot.kind: unknown mechanism 'five_bars' (registered: 3rrr"),
        (
            "toy_arms_kind_test",
            "robot.kind: mechanism 'toy_arms_kind_test' is registered, but a configuration "
            "runs only the built-in robots (3rrr, five_bar, urdf) so far: plan it with "
            "rrr_pin.redundancy.task_plan.plan_task",
        ),
    ],
)
def test_robot_kind_refusals_name_the_key(kind, message):
    from rrr_pin.params import config_from_dict

    robots.register("toy_arms_kind_test", _toy_module().ToyArms, replace=True)
    try:
        with pytest.raises(ConfigError) as e:
            config_from_dict({"robot": {"kind": kind}}, source="c.toml")
    finally:
        robots.unregister("toy_arms_kind_test")
    assert e.value.key == "robot.kind" and e.value.exit_code == 2
    assert str(e.value).startswith("c.toml: " + message)


def test_unknown_robot_key_lists_kind():
    from rrr_pin.params import config_from_dict

    with pytest.raises(ConfigError, match=r"unknown key \(known: I1, I2, Ie, base_radius, kind,"):
        config_from_dict({"robot": {"colour": "red"}})


# ---------------------------------------------------------------------------------------
# [redundancy] stroke


@pytest.mark.parametrize(
    "method, extra",
    [
        ("qp", {}),
        ("slsqp", {}),
        # (slow: the first global plan of a worker loads, or after an install compiles,
        # the kernels: 50 s measured on a loaded machine)
        pytest.param("global", {"objective": "peak"}, marks=pytest.mark.slow),
    ],
)
def test_stroke_bounds_every_method(method, extra):
    """|s| <= stroke on every row, the bound binding (so the test sees it work), and the
    masses back at rest at 0."""
    from rrr_pin.params import TrajectoryParams

    stroke = 0.02
    cfg = Config(
        trajectory=TrajectoryParams(side=0.1, corner_radius=0.02, dt=0.01),
        redundancy=RedundancyParams(method=method, stroke=stroke, **extra),
    )
    cols = run(cfg).columns
    s = np.column_stack([cols[f"s{i}"] for i in (1, 2, 3)])
    # limits hold to the planners' relative round-off (1e-9 of the limit)
    assert np.abs(s).max() <= stroke * (1 + 1e-9)
    assert np.abs(s).max() >= 0.99 * stroke
    # at rest at 0 on the last row: exactly (per-step), to round-off (global's solve)
    assert_allclose(s[-1], 0.0, atol=1e-12)


def test_stroke_is_checked_against_the_track():
    with pytest.raises(ConfigError) as e:
        Config(robot=RobotParams(l2=0.5), redundancy=RedundancyParams(stroke=0.6))
    assert e.value.key == "redundancy.stroke"
    assert str(e.value) == (
        "redundancy.stroke: must be at most the track's half-length robot.l2 = 0.5 m, got 0.6"
    )
    assert Config(redundancy=RedundancyParams(stroke=0.3)).stroke == 0.3
    assert Config().stroke == 1.0 and Config().to_dict()["redundancy"]["stroke"] is None


def test_stroke_of_another_mechanism_is_checked_against_its_track():
    toy = _toy_module()
    cfg = Config(redundancy=RedundancyParams(solver="daqp", stroke=0.5))
    with pytest.raises(ConfigError) as e:
        plan_task(toy.ToyArms(), toy.swing(), cfg)
    assert e.value.key == "redundancy.stroke"
    assert "track's half-length 0.3 m of mechanism 'toy_arms', got 0.5" in str(e.value)
    cfg = Config(redundancy=RedundancyParams(solver="daqp", stroke=0.1))
    result = plan_task(toy.ToyArms(), toy.swing(), cfg)
    assert 0.099 <= np.abs(result.plan.s).max() <= 0.1 * (1 + 1e-9)
