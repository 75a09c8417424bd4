"""The user's own URDF through the commands on a run folder (``[robot] kind = "urdf"``):
``validate`` (Pinocchio's constrained forward dynamics of the file's tree and MuJoCo from
the MJCF generated from it), ``track`` and ``viz --html``, on the shipped examples: the
generic 3-RRR (examples/generic_3rrr.toml), the hand-written five-bar pen plotter
(examples/user_five_bar.urdf, matched against the built-in five-bar) and the serial arm
(examples/serial_arm.urdf, matched against Lagrange's equations by hand)."""

from __future__ import annotations

import csv
import dataclasses
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rrr_pin.params import load_config
from rrr_pin.robots.five_bar import FiveBar, FiveBarParams
from rrr_pin.robots.urdf import UrdfMechanism
from rrr_pin.run import run

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
EXE = str(Path(sys.executable).with_name("rrr-pin"))
#: Bound on one console-script call [s] (a URDF track takes about 40 s on the shared
#: machine, a validate about 15 s).
TIMEOUT_S = 600

#: The pen plotter's numbers as the built-in five-bar's parameters: its motors 0.4 m
#: apart, upper arms 0.8 m (centre of mass at the middle, 0.09 kg m^2 about it), forearms
#: tracks of half-length 0.9 m centred on the elbow (0.35 kg m^2 about it), 2.2 kg point
#: weights on them, a 0.7 kg point pen; the left elbow folded one way, the right the
#: other (working mode (-1, 1) at the path's start).
PLOTTER = FiveBarParams(
    base_distance=0.4, l1=0.8, l2=0.9, m1=1.4, m2=1.6, ms=2.2, me=0.7, I1=0.09, I2=0.35
)
#: The URDF mechanism against an independent model, relative to each column's peak: the
#: issue's 1e-6. Both are exact formulations of the same dynamics (Pinocchio's rnea on
#: the tree and the closures against the five-bar's closed-form kinematics and
#: virtual-work efforts; Pinocchio against Lagrange's equations with complex-step
#: derivatives); measured ~1e-13, the Newton residual of the inverse kinematics and
#: round-off.
MODEL_RTOL = 1e-6
#: The serial arm against Lagrange by hand: the issue's 1e-9 relative (measured ~1e-14).
ARM_RTOL = 1e-9


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([EXE, *args], capture_output=True, text=True, cwd=cwd, timeout=TIMEOUT_S)


def _rel(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = float(np.max(np.abs(b)))
    return float(np.max(np.abs(a - b))) / (scale if scale > 0.0 else 1.0)


def _copy_example(folder: Path, stem: str) -> Path:
    for name in (f"{stem}.urdf", f"{stem}.toml"):
        shutil.copy(EXAMPLES / name, folder / name)
    if stem == "serial_arm":
        shutil.copytree(EXAMPLES / "meshes", folder / "meshes")
    return folder / f"{stem}.toml"


def _columns(path: Path) -> dict:
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0] if k != "phase"}


@pytest.fixture(scope="module")
def plotter(tmp_path_factory):
    """The pen plotter's folder with a qp run (``run``) and a global run (``global``),
    each through the console script."""
    folder = tmp_path_factory.mktemp("user_five_bar")
    _copy_example(folder, "user_five_bar")
    for out, extra in (("run", ()), ("global", ("--method", "global", "--objective", "peak"))):
        proc = _cli(
            "run", "--config", "user_five_bar.toml", "--out", out, "--no-figure", *extra, cwd=folder
        )
        assert proc.returncode == 0, proc.stderr
    return folder


# ---------------------------------------------------------------------------------------
# The pen plotter against the built-in five-bar


def test_the_plotter_is_the_five_bar_it_maps_onto():
    """Sizes, stroke and the assembled home: the hand-written file's five-bar."""
    robot = load_config(EXAMPLES / "user_five_bar.toml").mechanism
    assert isinstance(robot, UrdfMechanism)
    assert robot.sizes == (2, 2, 2) and robot.stroke == PLOTTER.l2 and robot.diagonal_inputs
    assert robot.result_columns()[-9:] == (
        "q_gantry_x", "q_gantry_y", "q_left_motor", "q_left_elbow", "q_left_carriage",
        "q_right_motor", "q_right_elbow", "q_right_carriage", "phase",
    )  # fmt: skip


@pytest.mark.slow
@pytest.mark.parametrize("method", ["qp", "global"])
@pytest.mark.parametrize("baseline", ["none", "locked"])
def test_plotter_torques_forces_and_baselines_match_the_five_bar(method, baseline):
    """The plotter's run (per-step qp, global peak), each baseline: its tau, f and taubar
    against the built-in five-bar's own model (closed-form kinematics, hand-derived
    efforts) on the same rows and slider motion."""
    config = load_config(EXAMPLES / "user_five_bar.toml")
    red = dataclasses.replace(config.redundancy, method=method, baseline=baseline)
    if method == "global":
        red = dataclasses.replace(red, objective="peak")
    res = run(dataclasses.replace(config, redundancy=red))
    c = res.columns
    pose = np.column_stack([c["x"], c["y"]])
    twist = np.column_stack([c["xd"], c["yd"]])
    acc = np.column_stack([c["xdd"], c["ydd"]])
    s, sd, sdd = (np.column_stack([c[f"{p}{i}"] for i in (1, 2)]) for p in ("s", "sd", "sdd"))
    fast = FiveBar(PLOTTER)
    rows = fast.rows(c["t"], pose, twist, acc, baseline)
    tau, f = fast.efforts(rows, s, sd, sdd)
    errors = {
        "tau": _rel(np.column_stack([c["tau1"], c["tau2"]]), tau),
        "f": _rel(np.column_stack([c["f1"], c["f2"]]), f),
        "taubar": _rel(np.column_stack([c["taubar1"], c["taubar2"]]), rows.taubar),
    }
    print(f"plotter ({method}, baseline {baseline}) vs the five-bar: {errors}")
    assert np.abs(s).max() > 0.05  # the weights move
    assert max(errors.values()) <= MODEL_RTOL
    # the joint columns: the five-bar's absolute angles from the file's relative ones
    assert _rel(c["q_left_motor"], rows.kin.theta[:, 0]) <= MODEL_RTOL
    assert _rel(c["q_right_motor"] + c["q_right_elbow"], rows.kin.beta[:, 1]) <= MODEL_RTOL
    assert np.array_equal(c["q_left_carriage"], c["s1"])


# ---------------------------------------------------------------------------------------
# validate


def _validate(folder: Path, run_dir: str) -> dict:
    before = sorted(p.name for p in (folder / run_dir).iterdir())
    proc = _cli("validate", run_dir, cwd=folder)
    assert proc.returncode == 0, proc.stderr + proc.stdout
    assert sorted(p.name for p in (folder / run_dir).iterdir()) == sorted(
        before + ["validation.json"]
    )
    report = json.loads((folder / run_dir / "validation.json").read_text())
    assert report["passed"] and report["failures"] == []
    print(
        f"{run_dir}: pinocchio {report['pinocchio']['max_position_error_m']:.2e} m, "
        f"mujoco {report['mujoco']['max_position_error_m']:.2e} m, closures "
        f"{report['pinocchio']['max_constraint_violation_m']:.2e} / "
        f"{report['mujoco']['max_constraint_violation_m']:.2e} m, pointwise "
        f"{report['pointwise']['max_acceleration_error']:.2e}"
    )
    return report


#: Replay errors well inside the tolerances, as the 3-RRR's and the five-bar's replays
#: measure them (Pinocchio RK4 in minimal coordinates ~1e-12 m; MuJoCo's held inputs and
#: soft closures ~1e-7 m, validate's documented figures): a replay that picked the wrong
#: joint, sign, axis or inertia misses by millimetres or more.
PINOCCHIO_M = 1e-10
MUJOCO_M = 1e-6


@pytest.mark.slow
@pytest.mark.parametrize("run_dir", ["run", "global"])
def test_validate_the_plotter(plotter, run_dir):
    report = _validate(plotter, run_dir)
    assert report["pinocchio"]["max_position_error_m"] <= PINOCCHIO_M
    assert report["mujoco"]["max_position_error_m"] <= MUJOCO_M
    # a task without an orientation: null, as for the five-bar
    assert report["pinocchio"]["max_orientation_error_rad"] is None
    assert report["columns"]["checked"][:2] == ["q_gantry_x", "q_gantry_y"]
    assert "Mechanism.mjcf" in report["mujoco"]["settings"]["mjcf"]


@pytest.mark.slow
def test_validate_the_generic_3rrr(tmp_path):
    """The 3-RRR's own URDF through the generic route, its platform a planar joint: x, y
    and phi replayed (MuJoCo's two slides and a hinge)."""
    shutil.copy(EXAMPLES / "generic_3rrr.toml", tmp_path / "g.toml")
    text = (tmp_path / "g.toml").read_text(encoding="utf-8")
    urdf = (ROOT / "models" / "urdf" / "rrr_paper.urdf").resolve()
    (tmp_path / "g.toml").write_text(
        text.replace('"../models/urdf/rrr_paper.urdf"', json.dumps(str(urdf))), encoding="utf-8"
    )
    proc = _cli("run", "--config", "g.toml", "--out", "run", "--no-figure", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    report = _validate(tmp_path, "run")
    assert report["pinocchio"]["max_position_error_m"] <= PINOCCHIO_M
    assert report["pinocchio"]["max_orientation_error_rad"] <= PINOCCHIO_M
    assert report["mujoco"]["max_position_error_m"] <= MUJOCO_M
    assert report["mujoco"]["max_orientation_error_rad"] <= MUJOCO_M


@pytest.mark.slow
def test_validate_the_serial_arm(tmp_path):
    """No closures: nothing to project, no closure gap."""
    _copy_example(tmp_path, "serial_arm")
    proc = _cli("run", "--config", "serial_arm.toml", "--out", "run", "--no-figure", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    report = _validate(tmp_path, "run")
    assert report["pinocchio"]["max_constraint_violation_m"] == 0.0
    assert report["pinocchio"]["max_position_error_m"] <= PINOCCHIO_M
    assert report["mujoco"]["max_position_error_m"] <= MUJOCO_M


# ---------------------------------------------------------------------------------------
# track


@pytest.mark.slow
def test_track_the_plotter_unsaturated(plotter, tmp_path):
    """No clipping and no initial error: both robots (the weights following their plan,
    and the bare plotter) reproduce the plan as validate's replay does (the five-bar's
    1e-9 m bound, tests/test_five_bar_track.py)."""
    d = tmp_path / "run"
    shutil.copytree(plotter / "run", d)
    proc = _cli("track", "run", "--tau-max", "20", "--no-figure", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "baseline (none)" in proc.stdout
    js = json.loads((d / "tracking.json").read_text())
    for block in (js["with_masses"], js["baseline"]):
        assert block["max_orientation_error_rad"] is None
        assert block["max_path_error_m"] <= 1e-9 and block["max_time_error_m"] <= 1e-9
        assert block["saturated_fraction"] == 0.0
    # the weights' inertia seen by their own drives is their mass (round-off of the KKT)
    wm = js["with_masses"]
    assert wm["actuated_inertia_diagonal_at_start"][2:] == pytest.approx([2.2, 2.2], rel=1e-9)
    rows = _columns(d / "tracking.csv")
    traj = _columns(d / "trajectory.csv")
    n = len(traj["t"])
    # unclipped, the applied efforts at the first, middle and last rows are the plan's up
    # to the feedback on integration errors (tests/test_five_bar_track.py's bound)
    for k in (0, n // 2, n - 1):
        for i in (1, 2):
            assert rows[f"tau{i}"][k] == pytest.approx(traj[f"tau{i}"][k], abs=1e-5)
            assert rows[f"taubar{i}"][k] == pytest.approx(traj[f"taubar{i}"][k], abs=1e-5)


@pytest.mark.slow
def test_track_the_plotter_locked_and_saturated(plotter, tmp_path):
    """Baseline locked (the weights held at their home value 0 on the file's own tree)
    with a rating under the plan's peaks (7.6 N m with the weights, 4.3 N m without):
    both robots saturate and leave the path."""
    proc = _cli(
        "run", "--config", str(plotter / "user_five_bar.toml"), "--out", "run", "--no-figure",
        "--baseline", "locked", cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    proc = _cli("track", "run", "--tau-max", "2.5", "--no-figure", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    js = json.loads((tmp_path / "run" / "tracking.json").read_text())
    assert js["baseline"]["kind"] == "locked"
    for block in (js["with_masses"], js["baseline"]):
        assert block["saturated_fraction"] > 0.0 and block["max_path_error_m"] > 1e-4


# ---------------------------------------------------------------------------------------
# viz


@pytest.mark.slow
def test_viz_html_of_the_plotter(plotter, tmp_path):
    proc = _cli("viz", str(plotter / "run"), "--html", "plotter.html", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    text = (tmp_path / "plotter.html").read_text(encoding="utf-8")
    # meshcat's viewer and three.js inlined (the scene itself is packed: its nodes are
    # checked by the next test)
    assert "new MeshCat.Viewer" in text and len(text) > 500_000
    assert "<script src" not in text


@pytest.mark.slow
def test_viz_scene_of_the_plotter_and_the_arm(plotter, tmp_path):
    """The scene's tree configurations put both wrists on the table's pen position, and
    every moving visual of the file (boxes, spheres, the pen's cylinder; the arm's mesh)
    is animated."""
    import pinocchio as pin

    from rrr_pin import visualization as viz

    run_data = viz.load_run(plotter / "run")
    model = run_data.mechanism.model.model
    data = model.createData()
    wrists = [model.getFrameId(f) for f in ("left_wrist", "right_wrist", "pen")]
    worst = 0.0
    for k in range(len(run_data.t)):
        pin.framesForwardKinematics(model, data, run_data.q[k])
        for f in wrists:
            worst = max(worst, float(np.abs(data.oMf[f].translation[:2] - run_data.pose[k]).max()))
    # the q_ columns are the inverse kinematics' own, printed round-trip: Newton's
    # tolerance (1e-12 of the 0.9 m length scale)
    assert worst <= 1e-11
    _copy_example(tmp_path, "serial_arm")
    proc = _cli("run", "--config", "serial_arm.toml", "--out", "arm", "--no-figure", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    arm = viz.load_run(tmp_path / "arm")
    for r, moving in ((run_data, 7), (arm, 4)):  # plotter: 2 x 3 + pen; arm: 2 + mass + mesh
        with viz.meshcat_server() as vis:
            info = viz.build_scene(vis, r)
        nodes = [n for n in info["nodes"] if n.startswith(viz.ROBOT_NODE)]
        assert info["frames"] == len(r.t) and len(nodes) == moving, nodes
    assert any("gripper" in n for n in nodes)  # the mesh


# ---------------------------------------------------------------------------------------
# The serial arm against Lagrange's equations by hand


def _arm_mass_matrix(q, p):
    """M(q) (3, 3) of the arm in (theta1, theta2, s) from its bodies' velocity
    Jacobians; complex q welcome (the complex-step derivatives)."""
    th1, th2, s = q
    u = lambda a: np.array([np.cos(a), np.sin(a)])  # noqa: E731
    n = lambda a: np.array([-np.sin(a), np.cos(a)])  # noqa: E731
    p1, p2 = th1, th1 + th2
    rho = p["a"] + s
    zero = np.zeros(2, dtype=complex)
    J1 = np.column_stack([p["c1"] * n(p1), zero, zero])
    J2 = np.column_stack([p["l1"] * n(p1) + p["c2"] * n(p2), p["c2"] * n(p2), zero])
    Jm = np.column_stack([p["l1"] * n(p1) + rho * n(p2), rho * n(p2), u(p2)])
    w1, w2 = np.array([1.0, 0.0, 0.0]), np.array([1.0, 1.0, 0.0])
    M = p["m1"] * J1.T @ J1 + p["m2"] * J2.T @ J2 + p["ms"] * Jm.T @ Jm
    return M + p["I1"] * np.outer(w1, w1) + (p["I2"] + p["Is"]) * np.outer(w2, w2)


def _arm_lagrange(q, qd, qdd, p):
    """Generalised forces (tau1, tau2, f) = M qdd + Mdot qd - 1/2 d(qd' M qd)/dq, the
    derivatives of M by complex step (exact to round-off)."""
    h = 1e-30
    dM = [_arm_mass_matrix(q + 1j * h * np.eye(3)[k], p).imag / h for k in range(3)]  # dM / dq_k
    M = _arm_mass_matrix(q.astype(complex), p).real
    Mdot = sum(dM[k] * qd[k] for k in range(3))
    return M @ qdd + Mdot @ qd - 0.5 * np.array([qd @ dM[k] @ qd for k in range(3)])


#: examples/serial_arm.urdf's numbers: base joint, lengths, centres of mass [m], masses
#: [kg], inertias about the centres of mass [kg m^2]; the slide's origin 0.3 m out.
ARM_EXAMPLE = dict(
    l1=0.7, c1=0.3, c2=0.25, a=0.3, m1=1.2, m2=0.9, ms=1.5, I1=0.05, I2=0.03, Is=0.004
)  # fmt: skip


@pytest.mark.slow
def test_the_serial_arm_example_against_lagrange():
    """examples/serial_arm.toml's run: its tau and f on every row, and taubar of both
    baselines, against Lagrange's equations of the arm written by hand."""
    config = load_config(EXAMPLES / "serial_arm.toml")
    robot = config.mechanism
    res = run(config)
    c = res.columns
    pose = np.column_stack([c["x"], c["y"]])
    twist = np.column_stack([c["xd"], c["yd"]])
    acc = np.column_stack([c["xdd"], c["ydd"]])
    model = robot.model.model
    iv = [int(model.idx_vs[model.getJointId(n)]) for n in ("shoulder", "elbow")]
    got = {b: robot.rows(c["t"], pose, twist, acc, b) for b in ("none", "locked")}
    kin = got["none"].kin
    th, thd, thdd = kin.q[:, iv], kin.v[:, iv], kin.a[:, iv]
    assert np.abs(c["s1"]).max() > 0.01  # the mass moves
    p = ARM_EXAMPLE
    bare = {**p, "ms": 0.0, "Is": 0.0}
    want = np.empty((len(c["t"]), 3))
    want_none = np.empty((len(c["t"]), 2))
    want_locked = np.empty((len(c["t"]), 2))
    for k in range(len(c["t"])):
        q = np.array([th[k, 0], th[k, 1], c["s1"][k]])
        qd = np.array([thd[k, 0], thd[k, 1], c["sd1"][k]])
        qdd = np.array([thdd[k, 0], thdd[k, 1], c["sdd1"][k]])
        want[k] = _arm_lagrange(q, qd, qdd, p)
        q0, qd0, qdd0 = (np.array([x[0], x[1], 0.0]) for x in (q, qd, qdd))
        want_none[k] = _arm_lagrange(q0, qd0, qdd0, bare)[:2]
        want_locked[k] = _arm_lagrange(q0, qd0, qdd0, p)[:2]  # the mass held at s = 0
    errors = {
        "tau": _rel(np.column_stack([c["tau1"], c["tau2"]]), want[:, :2]),
        "f": _rel(c["f1"], want[:, 2]),
        "taubar none": _rel(got["none"].taubar, want_none),
        "taubar locked": _rel(got["locked"].taubar, want_locked),
        "run's taubar": _rel(np.column_stack([c["taubar1"], c["taubar2"]]), want_none),
    }
    print(f"serial arm example vs Lagrange by hand: {errors}")
    assert max(errors.values()) <= ARM_RTOL


# ---------------------------------------------------------------------------------------
# Refusals of the commands


@pytest.mark.slow
def test_a_misspelled_joint_is_refused_by_run(tmp_path):
    """``rrr-pin run`` on the plotter with a carriage misspelled: exit 2, one line naming
    the key and the joint and listing the file's movable joints, nothing written."""
    conf = _copy_example(tmp_path, "user_five_bar")
    conf.write_text(
        conf.read_text(encoding="utf-8").replace('"right_carriage"]', '"right_carrage"]'),
        encoding="utf-8",
    )
    proc = _cli("run", "--config", conf.name, "--out", "run", cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    line = proc.stderr.strip()
    assert "\n" not in line and line.startswith(
        "rrr-pin run: error: user_five_bar.toml: robot.internal: no joint 'right_carrage' in "
        "user_five_bar.urdf "
        "(movable joints: "
    ), line
    assert "right_carriage" in line and "gantry_x" in line
    assert not (tmp_path / "run").exists()


def test_a_slider_without_mass_has_no_replay(tmp_path):
    """The plotter with its left weight of zero mass plans (the slider acts on nothing),
    but its replay, which drives the sliders through forward dynamics, is refused naming
    the joint (exit 2); the bare baseline's tree (no masses by definition) is built."""
    _copy_example(tmp_path, "user_five_bar")
    path = tmp_path / "user_five_bar.urdf"
    text = path.read_text(encoding="utf-8")
    i = text.index('<link name="left_weight">')
    j = text.index('<mass value="2.2"/>', i)
    path.write_text(text[:j] + '<mass value="0"/>' + text[j + 19 :], encoding="utf-8")
    robot = load_config(tmp_path / "user_five_bar.toml").mechanism
    from rrr_pin.errors import ConfigError

    with pytest.raises(ConfigError) as e:
        robot.replay_tree()
    assert str(e.value) == (
        "robot.internal: joint 'left_carriage' moves no mass: the replay drives the "
        "sliders through forward dynamics, which needs a sliding mass on each"
    )
    assert e.value.exit_code == 2
    assert robot.baseline_replay_tree("none").dynamics.model.nv == 8


@pytest.mark.slow
def test_the_plotter_through_torques_and_sweep(plotter, tmp_path):
    """The pen plotter's remaining commands. ``torques`` on its run's own table gives the
    run's efforts back: each row reached alone from the assembled home rather than from
    the previous row, so to the inverse kinematics' round-off (the generic 3-RRR's:
    1.6e-12), bounded here by 1e-9 relative. ``sweep`` with the example as its base
    configuration: each case's peaks equal an in-process run of the same configuration
    (the same deterministic computation, written with Python's repr: 1e-12 relative)."""
    proc = _cli(
        "torques",
        *("--config", "user_five_bar.toml", "run/trajectory.csv", "-o", str(tmp_path / "tq.csv")),
        cwd=plotter,
    )
    assert proc.returncode == 0, proc.stderr
    ran, got = _columns(plotter / "run" / "trajectory.csv"), _columns(tmp_path / "tq.csv")
    for name in ("tau1", "tau2", "f1", "f2"):
        assert _rel(got[name], ran[name]) < 1e-9, name

    spec = tmp_path / "sweep.toml"
    spec.write_text(
        f'[base]\nconfig = "{plotter / "user_five_bar.toml"}"\n[base.trajectory]\ndt = 0.01\n'
        '[grid]\n"redundancy.sdot_max" = [0.5, 1.0]\n',
        encoding="utf-8",
    )
    proc = _cli("sweep", str(spec), "--out", "out", "--workers", "1", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    with open(tmp_path / "out" / "sweep.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["status"] for r in rows] == ["ok", "ok"]
    base = load_config(plotter / "user_five_bar.toml")
    for row in rows:
        cfg = dataclasses.replace(
            base,
            trajectory=dataclasses.replace(base.trajectory, dt=0.01),
            redundancy=dataclasses.replace(
                base.redundancy, sdot_max=float(row["redundancy.sdot_max"])
            ),
        )
        sm = run(cfg).report
        for i in (1, 2):
            assert float(row[f"peak_tau{i}"]) == pytest.approx(sm.peak_tau[i - 1], rel=1e-12)
            assert float(row[f"peak_taubar{i}"]) == pytest.approx(sm.peak_taubar[i - 1], rel=1e-12)
