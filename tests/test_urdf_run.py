"""A mechanism of the user's own URDF through the configuration and the command line
(``[robot] kind = "urdf"``): its keys and their refusals, its result table and summary,
a run folder read back, the generic 3-RRR (examples/generic_3rrr.toml) against the
default 3-RRR, and the commands that refuse it (naming ``robot.kind``)."""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from test_urdf_mechanism import ARM, SERIAL_ARM

from rrr_pin.errors import ConfigError, InputFileError
from rrr_pin.params import Config, RedundancyParams, config_from_dict, load_config
from rrr_pin.robots.three_rrr.model import urdf_string
from rrr_pin.robots.urdf import UrdfMechanism, UrdfParams
from rrr_pin.run import run
from rrr_pin.run_folder import load_run

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "examples" / "generic_3rrr.toml"
#: Bound on one console-script call [s] (a generic run takes about 7 s on the shared
#: machine, mostly imports and figures).
TIMEOUT_S = 300
#: The parameters.robot keys of a urdf robot, in order.
ROBOT_KEYS = ["kind", "urdf", "urdf_sha256", "actuated", "internal", "task_frame", "task", "home"]
#: The generic 3-RRR against the default one, relative to each column's largest value:
#: the generic rows agree with the fast path to 1.9e-13 (tau) and its per-step plan to
#: 1.4e-12 (tests/test_urdf_mechanism.py); 1e-9 leaves room for the plan's branch
#: decisions on rows at a limit while still catching any real difference.
RTOL = 1e-9
#: The columns both tables have (the 3-RRR's theta/beta and the generic q_* differ).
COMMON = ["t", "x", "y", "phi", "xd", "yd", "phid", "xdd", "ydd", "phidd"] + [
    f"{p}{i}" for p in ("s", "sd", "sdd", "tau", "taubar", "f") for i in (1, 2, 3)
]


def _exe() -> str:
    return str(Path(sys.executable).with_name("rrr-pin"))


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [_exe(), *args], capture_output=True, text=True, cwd=cwd, timeout=TIMEOUT_S
    )


def _rel(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = float(np.max(np.abs(b)))
    return float(np.max(np.abs(a - b))) / (scale if scale > 0.0 else 1.0)


def _example_table() -> str:
    """The example's [robot] table with the URDF named relative to a config in a folder
    ``conf/`` beside a copy of the file (``../rrr_paper.urdf``)."""
    text = EXAMPLE.read_text(encoding="utf-8")
    return text.replace('"../models/urdf/rrr_paper.urdf"', '"../rrr_paper.urdf"')


@pytest.fixture()
def conf(tmp_path) -> Path:
    """A configuration conf/g.toml naming ../rrr_paper.urdf (a copy of the shipped file)."""
    (tmp_path / "rrr_paper.urdf").write_text(urdf_string(), encoding="utf-8")
    (tmp_path / "conf").mkdir()
    path = tmp_path / "conf" / "g.toml"
    path.write_text(_example_table(), encoding="utf-8")
    return path


def _robot_table(**changes) -> dict:
    cfg = load_config(EXAMPLE)
    table = {k: v for k, v in cfg.to_dict()["robot"].items() if k != "urdf_sha256"}
    table.update(changes)
    return {k: v for k, v in table.items() if v is not None}


# ---------------------------------------------------------------------------------------
# The keys


def test_the_example_configuration(conf):
    cfg = load_config(conf)
    assert cfg.kind == "urdf" and isinstance(cfg.robot, UrdfParams)
    # the file relative to the configuration, made absolute
    assert cfg.robot.urdf == str((conf.parent.parent / "rrr_paper.urdf").resolve())
    robot = cfg.mechanism
    assert isinstance(robot, UrdfMechanism) and robot.diagonal_inputs
    assert cfg.stroke == robot.stroke == 1.0  # the sliders' URDF limits, -l2 .. l2
    # trajectory.start: the platform's position at the assembled home, which the example
    # gives at the default path's start (1.0, 0.4); Newton closes the loops to 1e-12
    assert cfg.trajectory.start == pytest.approx((1.0, 0.4), abs=1e-12)
    home = robot.model.task_pose(robot.model.home.q)
    assert cfg.trajectory.start == (float(home[0]), float(home[1]))
    # a start given is kept
    given = config_from_dict(
        {"robot": cfg.to_dict()["robot"], "trajectory": {"start": [1.01, 0.41]}}
    )
    assert given.trajectory.start == (1.01, 0.41)


def test_the_summary_parameters_and_reading_them_back(conf):
    cfg = load_config(conf)
    d = cfg.to_dict()
    robot = d["robot"]
    assert list(robot) == ROBOT_KEYS
    assert robot["urdf"] == cfg.robot.urdf
    assert robot["urdf_sha256"] == hashlib.sha256(Path(cfg.robot.urdf).read_bytes()).hexdigest()
    assert robot["task"] == ["x", "y", "phi"] and robot["actuated"][0] == "leg1_theta"
    assert robot["home"]["platform_joint"] == [1.0, 0.4, 0.0]
    assert robot == cfg.mechanism.summary_parameters()
    # the parameters read back (urdf_sha256 accepted and checked) as the same configuration
    assert config_from_dict(d) == cfg
    assert config_from_dict(json.loads(json.dumps(d))) == cfg


def test_a_changed_urdf_is_refused_on_read_back(conf):
    cfg = load_config(conf)
    d = cfg.to_dict()
    path = Path(cfg.robot.urdf)
    path.write_text(path.read_text(encoding="utf-8") + "<!-- edited -->\n", encoding="utf-8")
    with pytest.raises(InputFileError) as e:
        config_from_dict(d, source="summary.json")
    assert e.value.exit_code == 6
    message = str(e.value)
    assert message.startswith(f"{path}: the URDF changed since the run (SHA-256 ")
    assert "\n" not in message and "robot.urdf_sha256 records" in message


def test_a_urdf_named_relative_to_a_sweep_specification(tmp_path):
    from rrr_pin.params import resolve_file_keys

    data = {"robot": {"kind": "urdf", "urdf": "models/a.urdf"}, "redundancy": {}}
    out = resolve_file_keys(data, tmp_path)
    assert out["robot"]["urdf"] == str((tmp_path / "models" / "a.urdf").resolve())
    assert data["robot"]["urdf"] == "models/a.urdf"  # a copy


@pytest.mark.parametrize(
    "changes, key, message",
    [
        ({"urdf": 3}, "robot.urdf", "must be a string, got int 3"),
        ({"actuated": "leg1_theta"}, "robot.actuated", "must be an array of strings, got str"),
        ({"internal": ["leg1_slider", 2]}, "robot.internal", "must be an array of strings"),
        ({"task": "xy"}, "robot.task", "must be an array of strings, got str 'xy'"),
        ({"task": ["x", "z"]}, "robot.task", "must be ['x', 'y'] or ['x', 'y', 'phi']"),
        ({"task_frame": 1.5}, "robot.task_frame", "must be a string, got float 1.5"),
        ({"home": [1.0, 2.0]}, "robot.home", "must be a table of joint = value"),
        ({"home": {"leg1_theta": "a"}}, "robot.home.leg1_theta", "must be a finite number"),
        ({"home": {"leg1_theta": True}}, "robot.home.leg1_theta", "must be a finite number"),
        ({"urdf_sha256": 5}, "robot.urdf_sha256", "must be a string, got int 5"),
        ({"actuated": None}, "robot.actuated", "missing: kind 'urdf' needs urdf, actuated"),
        ({"task_frame": "platfrom"}, "robot.task_frame", "no frame 'platfrom'"),
        ({"actuated": ["leg1_theta", "leg2_theta", "leg9"]}, "robot.actuated", "no joint 'leg9'"),
    ],
)
def test_refused_keys(changes, key, message):
    with pytest.raises(ConfigError) as e:
        config_from_dict({"robot": _robot_table(**changes)}, source="my.toml")
    assert e.value.key == key and e.value.exit_code == 2
    text = str(e.value)
    assert text.startswith(f"my.toml: {key}: ") and message in text and "\n" not in text


def test_an_unknown_key_lists_the_urdf_keys():
    with pytest.raises(ConfigError) as e:
        config_from_dict({"robot": _robot_table(l2=1.0)}, source="my.toml")
    assert str(e.value) == (
        "my.toml: robot.l2: unknown key (known for kind 'urdf': actuated, home, internal, "
        "kind, task, task_frame, urdf, urdf_sha256)"
    )


def test_a_missing_urdf_relative_to_the_configuration(tmp_path):
    path = tmp_path / "my.toml"
    path.write_text(_example_table().replace("../rrr_paper.urdf", "nowhere/arm.urdf"))
    with pytest.raises(ConfigError) as e:
        load_config(path)
    missing = (tmp_path / "nowhere" / "arm.urdf").resolve()
    assert e.value.key == "robot.urdf" and e.value.exit_code == 2
    assert str(e.value) == (
        f"{path}: robot.urdf: cannot read the URDF {missing}: No such file or directory"
    )


# ---------------------------------------------------------------------------------------
# The run


def test_the_result_table_order():
    robot = load_config(EXAMPLE).mechanism
    # every joint of the tree, in Pinocchio's order: each leg's chain, the platform's
    legs = ("theta", "elbow", "slider")
    q = [f"q_leg{i}_{n}" for i in (1, 2, 3) for n in legs] + [
        f"q_platform_joint_{c}" for c in ("x", "y", "phi")
    ]
    assert list(robot.result_columns()) == (
        ["t", "x", "y", "phi", "xd", "yd", "phid", "xdd", "ydd", "phidd"]
        + ["tau1", "tau2", "tau3", "taubar1", "taubar2", "taubar3"]
        + [f"{p}{i}" for p in ("s", "sd", "sdd", "f") for i in (1, 2, 3)]
        + q
        + ["phase"]
    )


def test_the_generic_3rrr_run_is_the_default_3rrr_run():
    """Per step (the default method qp, closed form): every column both tables have."""
    generic = run(load_config(EXAMPLE))
    default = run(Config())
    g, d = generic.columns, default.columns
    assert list(g) == list(load_config(EXAMPLE).mechanism.result_columns())
    assert len(g["t"]) == len(d["t"])
    assert np.array_equal(g["phase"], d["phase"])
    worst = max(_rel(g[c], d[c]) for c in COMMON)
    assert worst <= RTOL, worst
    for key in ("peak_tau", "rms_tau", "peak_taubar", "rms_taubar"):
        assert _rel(generic.summary[key], default.summary[key]) <= RTOL, key
    # the joints the 3-RRR's table names theta_i, beta_i (beta = theta + elbow)
    for i in (1, 2, 3):
        assert _rel(g[f"q_leg{i}_theta"], d[f"theta{i}"]) <= RTOL
        beta = g[f"q_leg{i}_theta"] + g[f"q_leg{i}_elbow"]
        assert np.max(np.abs(np.angle(np.exp(1j * (beta - d[f"beta{i}"]))))) <= 1e-9


@pytest.mark.slow
def test_the_generic_3rrr_global_peak_is_the_default_3rrr_global_peak():
    """The global method's peak objective (with the path's breakpoint samples, which the
    URDF mechanism's task_polynomials give)."""
    red = RedundancyParams(method="global", objective="peak")
    generic = run(dataclasses.replace(load_config(EXAMPLE), redundancy=red))
    default = run(Config(redundancy=red))
    assert generic.summary["converged"] is True
    worst = max(_rel(generic.columns[c], default.columns[c]) for c in COMMON)
    assert worst <= RTOL, worst
    assert _rel(generic.summary["objective"], default.summary["objective"]) <= RTOL


def _arm_config(tmp_path: Path, **redundancy) -> Config:
    (tmp_path / "arm.urdf").write_text(SERIAL_ARM.format(**ARM), encoding="utf-8")
    return config_from_dict(
        {
            "robot": {
                "kind": "urdf",
                "urdf": "arm.urdf",
                "actuated": ["shoulder", "elbow"],
                "internal": ["slider"],
                "task_frame": "tip",
                "task": ["x", "y"],
                "home": {"shoulder": 0.3, "elbow": 1.2},
            },
            "redundancy": redundancy,
        },
        base_dir=tmp_path,
    )


@pytest.mark.slow
def test_a_coupled_mechanism_needs_a_qp_solver(tmp_path):
    """The serial arm of tests/test_urdf_mechanism.py (B 2 x 1): the closed form is
    refused naming redundancy.solver, daqp plans it from the configuration."""
    cfg = _arm_config(tmp_path)
    assert cfg.mechanism.diagonal_inputs is False and cfg.stroke == 0.2
    with pytest.raises(ConfigError) as e:
        run(cfg)
    assert e.value.key == "redundancy.solver"
    result = run(_arm_config(tmp_path, solver="daqp"))
    cols = result.columns
    assert list(cols) == [
        "t", "x", "y", "xd", "yd", "xdd", "ydd", "tau1", "tau2", "taubar1", "taubar2",
        "s1", "sd1", "sdd1", "f1", "q_shoulder", "q_elbow", "q_slider", "phase",
    ]  # fmt: skip
    red = cfg.redundancy
    # every limit on every row (the planner's relative round-off, 1e-9 of the limit)
    assert np.abs(cols["s1"]).max() <= 0.2 * (1 + 1e-9)
    assert np.abs(cols["sd1"]).max() <= red.sdot_max * (1 + 1e-9)
    assert np.abs(cols["sdd1"]).max() <= red.sddot_max * (1 + 1e-9)
    assert cols["phase"][-1] == "hold" and cols["s1"][-1] == 0.0
    # the path starts at the tip's position at home
    assert (cols["x"][0], cols["y"][0]) == cfg.trajectory.start
    # the global method needs the polynomials' form (one slider per motor): refused
    with pytest.raises(ConfigError) as e:
        run(_arm_config(tmp_path, method="global"))
    assert e.value.key == "redundancy.method"


# ---------------------------------------------------------------------------------------
# The command line


@pytest.fixture(scope="module")
def cli_run(tmp_path_factory):
    """``rrr-pin run --config conf/g.toml --out run`` on the example (its URDF a copy
    beside the configuration's folder)."""
    folder = tmp_path_factory.mktemp("urdf_run")
    (folder / "rrr_paper.urdf").write_text(urdf_string(), encoding="utf-8")
    (folder / "conf").mkdir()
    (folder / "conf" / "g.toml").write_text(_example_table(), encoding="utf-8")
    proc = _cli("run", "--config", "conf/g.toml", "--out", "run", cwd=folder)
    assert proc.returncode == 0, proc.stderr
    return folder, proc


@pytest.mark.slow
def test_run_writes_the_urdf_table_and_reads_back(cli_run):
    folder, proc = cli_run
    out = folder / "run"
    assert sorted(p.name for p in out.iterdir()) == [
        "fig2_position.png", "fig3_speed.png", "fig4_torques.png", "fig5_sliders.png",
        "summary.json", "trajectory.csv",
    ]  # fmt: skip
    cfg = load_config(folder / "conf" / "g.toml")
    with open(out / "trajectory.csv", newline="") as fh:
        header = next(csv.reader(fh))
    assert header == list(cfg.mechanism.result_columns())
    summary = json.loads((out / "summary.json").read_text())
    robot = summary["parameters"]["robot"]
    assert list(robot) == ROBOT_KEYS
    assert robot["urdf"] == str((folder / "rrr_paper.urdf").resolve())
    assert "\n   3 " in proc.stdout and "\n   4 " not in proc.stdout
    # the folder read back: its configuration and its own columns
    config, columns = load_run(out)
    assert config == cfg and list(columns) == header
    default = run(Config()).columns
    assert max(_rel(columns[c], default[c]) for c in COMMON) <= RTOL


@pytest.mark.slow
def test_a_run_folder_whose_urdf_changed(cli_run, tmp_path):
    folder, _ = cli_run
    run_dir = tmp_path / "run"
    shutil.copytree(folder / "run", run_dir)
    summary = json.loads((run_dir / "summary.json").read_text())
    edited = tmp_path / "edited.urdf"
    edited.write_text(urdf_string() + "<!-- edited -->\n", encoding="utf-8")
    summary["parameters"]["robot"]["urdf"] = str(edited)
    (run_dir / "summary.json").write_text(json.dumps(summary))
    proc = _cli("viz", str(run_dir), "--html", "v.html", cwd=tmp_path)
    assert proc.returncode == 6, proc.stderr
    assert proc.stderr.strip().startswith(
        f"rrr-pin viz: error: {edited}: the URDF changed since the run (SHA-256 "
    )
    assert not (tmp_path / "v.html").exists()


@pytest.mark.slow
def test_torques_of_a_urdf_robot_give_back_the_run(cli_run):
    """rrr-pin torques on the run's own table: each row's state alone (reached from the
    assembled home, not from the previous row), so the efforts agree to the inverse
    kinematics' round-off rather than to the last bit (measured 1.6e-12)."""
    folder, _ = cli_run
    proc = _cli(
        "torques", "--config", "conf/g.toml", "run/trajectory.csv", "-o", "tq.csv", cwd=folder
    )
    assert proc.returncode == 0, proc.stderr
    with open(folder / "run" / "trajectory.csv", newline="") as fh:
        ran = list(csv.DictReader(fh))
    with open(folder / "tq.csv", newline="") as fh:
        got = list(csv.DictReader(fh))
    assert len(got) == len(ran)
    for c in [f"tau{i}" for i in (1, 2, 3)] + [f"f{i}" for i in (1, 2, 3)] + ["q_leg1_theta"]:
        a = [float(r[c]) for r in got]
        b = [float(r[c]) for r in ran]
        assert _rel(a, b) <= RTOL, c


def test_the_example_home_is_the_3rrr_at_the_path_start():
    """examples/generic_3rrr.toml's home is the default 3-RRR's inverse kinematics at the
    default path's start (each elbow beta_i - theta_i), printed to the last bit, and its
    file the package's own URDF."""
    from rrr_pin.params import RobotParams, TrajectoryParams
    from rrr_pin.robots.three_rrr.kinematics import inverse_kinematics

    cfg = load_config(EXAMPLE)
    assert Path(cfg.robot.urdf).read_text(encoding="utf-8") == urdf_string()
    pose0 = (*TrajectoryParams().start, 0.0)
    kin = inverse_kinematics(RobotParams(), np.array(pose0))
    home = cfg.robot.home_values
    for i in range(3):
        assert home[f"leg{i + 1}_theta"] == float(kin.theta[i])
        assert home[f"leg{i + 1}_elbow"] == float(kin.beta[i] - kin.theta[i])
    assert home["platform_joint"] == pose0
