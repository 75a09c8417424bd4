"""Platform motion files: parsing, derivatives, phases, the run along them, errors."""

from __future__ import annotations

import dataclasses
import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from rrr_pin import robots
from rrr_pin.cli import main
from rrr_pin.errors import ConfigError, InputFileError, KinematicsError
from rrr_pin.motion_file import (
    MotionTrajectory,
    _hermite_coeffs,
    motion_trajectory,
    read_platform_motion,
    time_step,
)
from rrr_pin.params import Config, RobotParams, TrajectoryParams, config_from_dict, load_config
from rrr_pin.results import atomic_write_text, csv_text
from rrr_pin.robots.three_rrr import ThreeRRR
from rrr_pin.run import CSV_COLUMNS, run
from rrr_pin.trajectory import from_params

DERIV = ["xd", "yd", "phid", "xdd", "ydd", "phidd"]


def _write(path: Path, header, rows) -> Path:
    atomic_write_text(path, csv_text(list(header), rows))
    return path


@pytest.fixture(scope="module")
def square_run():
    return run(Config())


def _square_motion(tmp: Path, columns, derivatives: bool, phase: bool) -> Path:
    cols = ["t", "x", "y", "phi"] + (DERIV if derivatives else [])
    traj = from_params(TrajectoryParams())
    labels = traj.phase(columns["t"])
    rows = [
        [float(columns[c][i]) for c in cols] + ([str(labels[i])] if phase else [])
        for i in range(len(columns["t"]))
    ]
    return _write(
        tmp / f"square_{derivatives}_{phase}.csv", cols + (["phase"] if phase else []), rows
    )


@pytest.mark.parametrize("phase", [True, False])
def test_square_with_derivatives_reproduces_the_run(tmp_path, square_run, phase):
    # Same rows, same platform states, same phases: every later computation is the same
    # deterministic function of the same numbers, so the columns agree to round-off
    # (1e-9 is the contract's; they are in fact identical). Without a phase column the
    # accelerating rows are exactly the ramp and corner rows (the square's cruise rows
    # have exactly zero acceleration).
    path = _square_motion(tmp_path, square_run.columns, derivatives=True, phase=phase)
    res = run(config_from_dict({"trajectory": {"motion": str(path)}}))
    ref = square_run.columns
    assert res.columns["phase"].tolist() == ref["phase"].tolist()
    for c in CSV_COLUMNS:
        if c != "phase":
            assert_allclose(res.columns[c], ref[c], atol=1e-9, rtol=0, err_msg=c)
    m = res.summary["motion"]
    assert m["kind"] == "file" and m["derivatives_computed"] == [] and not m["resampled"]


def test_square_without_derivatives(tmp_path, square_run):
    """Positions only: derivatives from the clamped quintic spline.

    Measured (paper square, dt = 0.005 s, linear ramps): the platform velocity differs
    from the exact one by at most 1.06e-3 m/s and the acceleration by at most 1.0 m/s^2,
    both at the rows next to the reference's acceleration jumps (ramp ends, corner entries
    and exits; at t = 0 the clamp imposes a = 0 where the linear ramp starts with 1 m/s^2).
    The reference acceleration is discontinuous there, which no C2 interpolant can
    follow (it takes about half the jump); the error then falls by about 2 per row:
    <= 5.6e-3 m/s^2 five rows away, <= 1.2e-8 m/s^2 (and 7e-11 m/s) twenty rows away.
    That is the interpolation of a non-smooth motion, not an error of the method: a user
    with exact derivatives gives the columns (previous test). The slider plans and the
    torques then differ too (the QP sees other accelerations near the jumps).
    """
    path = _square_motion(tmp_path, square_run.columns, derivatives=False, phase=True)
    res = run(config_from_dict({"trajectory": {"motion": str(path)}}))
    ref = square_run.columns
    for c in ("t", "x", "y", "phi"):
        assert_allclose(res.columns[c], ref[c], atol=1e-15, rtol=0)
    assert res.columns["phase"].tolist() == ref["phase"].tolist()
    traj = from_params(TrajectoryParams())
    t = np.asarray(ref["t"])
    rows_from_jump = np.min(np.abs(t[:, None] - traj.breakpoints[None, :]), axis=1) / 0.005
    dv = np.max([np.abs(res.columns[c] - ref[c]) for c in ("xd", "yd", "phid")], axis=0)
    da = np.max([np.abs(res.columns[c] - ref[c]) for c in ("xdd", "ydd", "phidd")], axis=0)
    assert dv.max() <= 1.1e-3 and da.max() <= 1.0 + 1e-9
    far = rows_from_jump >= 20
    assert dv[far].max() <= 1e-9 and da[far].max() <= 1e-7
    assert res.summary["motion"]["derivative_method"].startswith("quintic interpolating spline")


def test_hermite_reproduces_a_quintic(tmp_path):
    # A quintic motion is reproduced by the quintic Hermite of its rows (same polynomial,
    # so only round-off remains: ~1e-16 / h^k for the k-th derivative, h = 0.1 s).
    t = np.linspace(0.0, 1.0, 11)
    poly = np.polynomial.Polynomial([0.3, -0.2, 0.5, 1.1, -0.7, 0.4])
    # subtract a linear term so the last row's velocity is zero (the motion ends at rest)
    q = poly - np.polynomial.Polynomial([0.0, poly.deriv(1)(1.0)])
    rows = np.column_stack([t, q(t), 0.5 + 0 * t, 0 * t, q.deriv(1)(t), q.deriv(2)(t)])
    path = _write(tmp_path / "q.csv", ["t", "x", "y", "phi", "xd", "xdd"], rows.tolist())
    traj = MotionTrajectory(read_platform_motion(path), 0.1)
    s = np.linspace(0.0, 1.0, 97)
    out = traj.sample_many(s)
    assert_allclose(out.pose[:, 0], q(s), atol=1e-13)
    assert_allclose(out.twist[:, 0], q.deriv(1)(s), atol=1e-11)
    assert_allclose(out.acc[:, 0], q.deriv(2)(s), atol=1e-9)
    h = np.array([0.1])
    a = [np.array([[q.deriv(d)(0.2), 0.0, 0.0]]) for d in (0, 1, 2)]
    b = [np.array([[q.deriv(d)(0.3), 0.0, 0.0]]) for d in (0, 1, 2)]
    k = _hermite_coeffs(h, *a, *b)[0, 0]
    assert_allclose(
        k,
        q.coef[3:]
        + np.array([10 * q.coef[5] * 0.2**2 + 4 * q.coef[4] * 0.2, 5 * q.coef[5] * 0.2, 0.0]),
        atol=1e-9,
    )


def _line_motion(n: int = 61, dt: float = 0.01, turn: float = 0.3):
    """Rest-to-rest motion along a line with the platform turning (min-jerk in time)."""
    t = np.arange(n) * dt
    x = t / t[-1]
    sig = x**3 * (10 - 15 * x + 6 * x * x)
    return t, 1.0 - 0.06 * sig, 0.4 + 0.08 * sig, turn * sig


def test_time_step_and_resampling(tmp_path):
    t, x, y, phi = _line_motion()
    path = _write(
        tmp_path / "m.csv", ["t", "x", "y", "phi"], np.column_stack([t, x, y, phi]).tolist()
    )
    assert time_step(path) == 0.01
    cfg = config_from_dict({"trajectory": {"motion": str(path)}})
    assert cfg.trajectory.dt == 0.01
    rs = config_from_dict({"trajectory": {"motion": str(path), "dt": 0.005}})
    traj = from_params(rs.trajectory)
    grid = traj.time_grid()
    assert grid.shape[0] == 2 * (len(t) - 1) + 1
    s = traj.sample_grid()
    assert_allclose(s.pose[::2], np.column_stack([x, y, phi]), atol=1e-15)
    assert traj.info["resampled"]


def test_relative_to_configuration_file_and_flag(tmp_path, monkeypatch):
    t, x, y, phi = _line_motion()
    sub = tmp_path / "cfg"
    sub.mkdir()
    _write(sub / "m.csv", ["t", "x", "y", "phi"], np.column_stack([t, x, y, phi]).tolist())
    (sub / "c.toml").write_text('[trajectory]\nmotion = "m.csv"\n')
    cfg = load_config(sub / "c.toml")
    assert cfg.trajectory.motion == str((sub / "m.csv").resolve())
    monkeypatch.chdir(sub)
    cfg2 = load_config(None, overrides={"trajectory": {"motion": "m.csv"}})
    assert cfg2.trajectory.motion == cfg.trajectory.motion


@pytest.mark.parametrize(
    "case, rows, message",
    [
        ("decreasing", [[0, 1, 0.4, 0], [0.02, 1, 0.4, 0], [0.01, 1, 0.4, 0]], "row 3, column 't'"),
        (
            "nonuniform",
            [[0, 1, 0.4, 0], [0.01, 1, 0.4, 0], [0.025, 1, 0.4, 0]],
            "row 2, column 't'",
        ),
        (
            "nan",
            [[0, 1, 0.4, 0], [0.01, float("nan"), 0.4, 0], [0.02, 1, 0.4, 0]],
            "row 2, column 'x'",
        ),
        ("start", [[0.5, 1, 0.4, 0], [0.51, 1, 0.4, 0]], "row 1, column 't'"),
        ("one row", [[0, 1, 0.4, 0]], "at least 2 rows"),
    ],
)
def test_bad_files(tmp_path, case, rows, message):
    path = _write(tmp_path / "bad.csv", ["t", "x", "y", "phi"], rows)
    with pytest.raises(InputFileError, match=message.replace("(", r"\(")) as e:
        config_from_dict({"trajectory": {"motion": str(path)}})
    assert e.value.exit_code == 6


def test_bad_columns(tmp_path):
    p = _write(tmp_path / "a.csv", ["t", "x", "phi"], [[0, 1, 0], [0.01, 1, 0]])
    with pytest.raises(InputFileError, match="missing column"):
        read_platform_motion(p)
    p = _write(
        tmp_path / "b.csv",
        ["t", "x", "y", "phi", "phase"],
        [[0, 1, 0.4, 0, "ramp"], [0.01, 1, 0.4, 0, "fly"]],
    )
    with pytest.raises(InputFileError, match="row 2, column 'phase'"):
        read_platform_motion(p)
    p = _write(
        tmp_path / "c.csv",
        ["t", "x", "y", "phi", "xd"],
        [[0, 1, 0.4, 0, 0.0], [0.01, 1, 0.4, 0, 0.2]],
    )
    with pytest.raises(
        InputFileError, match="end at rest.*row 2, column 'xd'|row 2, column 'xd'.*end at rest"
    ):
        read_platform_motion(p)


def test_exclusive_with_path_and_non_uniform_with_dt(tmp_path):
    rows = [[0, 1, 0.4, 0], [0.01, 1, 0.4, 0], [0.025, 1, 0.4, 0]]
    p = _write(tmp_path / "n.csv", ["t", "x", "y", "phi"], rows)
    cfg = config_from_dict({"trajectory": {"motion": str(p), "dt": 0.005}})
    assert from_params(cfg.trajectory).time_grid().shape[0] == 6
    with pytest.raises(ConfigError, match="trajectory.motion"):
        config_from_dict({"trajectory": {"motion": str(p), "dt": 0.005, "path": "circle"}})


def test_unreachable_row_is_named(tmp_path, capsys):
    t, x, y, phi = _line_motion()
    x = x.copy()
    x[7] = 3.0  # far out of reach
    p = _write(
        tmp_path / "far.csv", ["t", "x", "y", "phi"], np.column_stack([t, x, y, phi]).tolist()
    )
    cfg = config_from_dict({"trajectory": {"motion": str(p)}})
    with pytest.raises(KinematicsError, match="row 8"):
        run(cfg)
    assert main(["run", "--motion", str(p), "--out", str(tmp_path / "o"), "--no-figures"]) == 3
    assert "row 8" in capsys.readouterr().err
    bad = _write(tmp_path / "bad.csv", ["t", "x", "y", "phi"], [[0, 1, 0.4, 0], [0, 1, 0.4, 0]])
    assert main(["run", "--motion", str(bad), "--out", str(tmp_path / "o"), "--no-figures"]) == 6
    assert not (tmp_path / "o").exists()


def test_phases_from_acceleration(tmp_path):
    # a straight rest-to-rest line: everything accelerating is a ramp (no curvature); a
    # rotation in place is a ramp too; the threshold decides
    t, x, y, phi = _line_motion()
    p = _write(tmp_path / "m.csv", ["t", "x", "y", "phi"], np.column_stack([t, x, y, phi]).tolist())
    traj = from_params(config_from_dict({"trajectory": {"motion": str(p)}}).trajectory)
    s = traj.sample_grid()
    assert set(s.phase.tolist()) <= {"ramp", "cruise"}
    assert np.count_nonzero(s.phase == "ramp") >= len(t) - 3
    high = from_params(
        config_from_dict({"trajectory": {"motion": str(p), "accel_threshold": 1e3}}).trajectory
    )
    assert set(high.sample_grid().phase.tolist()) == {"cruise"}


class _NoAngle(ThreeRRR):
    """The paper's 3-RRR whose phases weigh no angular acceleration."""

    @property
    def angular_radius(self) -> float:
        return 0.0


def test_phases_weigh_phidd_by_the_mechanisms_angular_radius(tmp_path):
    # a straight slide in x with a larger turn, min-jerk in time, its derivatives given
    # (the rows' accelerations are then the file's, exactly): a row is a ramp where
    # |xdd| > thr or |phidd| r > thr (no curvature: v x a = 0 on a straight)
    n, T, thr = 61, 0.6, 0.1
    t = np.arange(n) * (T / (n - 1))
    tau = t / T
    sig = tau**3 * (10 - 15 * tau + 6 * tau * tau)
    sigd = 30 * tau**2 * (1 - tau) ** 2 / T
    sigdd = 60 * tau * (1 - tau) * (1 - 2 * tau) / T**2
    zero = np.zeros(n)
    cols = [t, 1.0 - 0.01 * sig, zero + 0.4, 0.3 * sig]
    cols += [-0.01 * sigd, zero, 0.3 * sigd, -0.01 * sigdd, zero, 0.3 * sigdd]
    path = _write(tmp_path / "turn.csv", ["t", "x", "y", "phi"] + DERIV, np.column_stack(cols))
    params = TrajectoryParams(motion=str(path), dt=T / (n - 1), accel_threshold=thr)
    lin, phidd = np.abs(cols[7]), np.abs(cols[9])

    def expected(radius: float) -> list:
        # the rule decided far from round-off on every row (1e-9 m/s^2 of the threshold)
        assert np.min(np.abs(lin - thr)) > 1e-9 and np.min(np.abs(phidd * radius - thr)) > 1e-9
        return np.where((lin > thr) | (phidd * radius > thr), "ramp", "cruise").tolist()

    def phases(robot) -> list:
        with warnings.catch_warnings():  # the package no longer reads RobotParams for it
            warnings.filterwarnings("error", "three_rrr_params", DeprecationWarning)
            traj = motion_trajectory(params, robot)
        grid = traj.sample_grid()
        assert_allclose(grid.acc[:, 2], cols[9], rtol=0, atol=0)  # the file's own rows
        return grid.phase.tolist()

    paper = expected(RobotParams().platform_radius)
    for robot in (None, RobotParams(), robots.mechanism("3rrr")):
        assert phases(robot) == paper
    small = dataclasses.replace(RobotParams(), platform_radius=0.1)
    smaller = expected(0.1)
    assert phases(robots.mechanism("3rrr", small)) == phases(small) == smaller
    linear_only = expected(0.0)
    assert phases(_NoAngle()) == linear_only
    # each radius moves the rows: the linear acceleration alone marks fewer
    ramps = [row.count("ramp") for row in (paper, smaller, linear_only)]
    assert ramps[0] > ramps[1] > ramps[2] > 0, ramps


@pytest.fixture(scope="module")
def turning_motion(tmp_path_factory):
    t, x, y, phi = _line_motion()
    d = tmp_path_factory.mktemp("turn")
    return _write(d / "turn.csv", ["t", "x", "y", "phi"], np.column_stack([t, x, y, phi]).tolist())


@pytest.mark.parametrize("method", ["qp", "slsqp", "global"])
def test_three_methods_and_validate(tmp_path, turning_motion, method):
    out = tmp_path / "run"
    assert (
        main(
            [
                "run",
                "--motion",
                str(turning_motion),
                "--method",
                method,
                "--out",
                str(out),
                "--no-figures",
            ]
        )
        == 0
    )
    sm = json.loads((out / "summary.json").read_text())
    assert sm["motion"]["file"] == str(turning_motion.resolve())
    assert sm["parameters"]["trajectory"]["dt"] == 0.01
    from rrr_pin.figures import read_trajectory_csv

    c = read_trajectory_csv(out / "trajectory.csv")
    # limits of every method (round-off above the bounds only)
    for i in (1, 2, 3):
        assert np.max(np.abs(c[f"s{i}"])) <= 1.0 + 1e-9
        assert np.max(np.abs(c[f"sd{i}"])) <= 1.0 + 1e-9
        assert np.max(np.abs(c[f"sdd{i}"])) <= 8.0 + 1e-9
    assert math.isclose(float(np.max(np.abs(c["phi"]))), 0.3, abs_tol=1e-12)
    if method == "qp":
        # validate rebuilds the motion from summary.json's absolute file name
        assert main(["validate", str(out), "--engine", "pinocchio"]) == 0
        v = json.loads((out / "validation.json").read_text())
        assert v["pinocchio"]["max_position_error_m"] <= 1e-6


def test_summary_parameters_rebuild_the_same_motion(tmp_path, turning_motion):
    # summary.json's parameters (absolute file name, explicit dt) give back the same
    # configuration and the same platform rows, from any working directory
    cfg = config_from_dict({"trajectory": {"motion": str(turning_motion)}})
    again = config_from_dict(json.loads(json.dumps(cfg.to_dict())), base_dir=tmp_path)
    assert again == cfg
    a, b = from_params(cfg.trajectory).sample_grid(), from_params(again.trajectory).sample_grid()
    assert np.array_equal(a.pose, b.pose) and np.array_equal(a.acc, b.acc)


def test_sweep_and_viz_find_the_file(tmp_path, turning_motion, monkeypatch):
    from rrr_pin.sweep import expand_cases, load_spec

    (tmp_path / "cfg").mkdir()
    (tmp_path / "cfg" / "m.csv").write_bytes(turning_motion.read_bytes())
    (tmp_path / "cfg" / "base.toml").write_text('[trajectory]\nmotion = "m.csv"\n')
    (tmp_path / "spec.toml").write_text(
        '[base]\nconfig = "cfg/base.toml"\n[grid]\n"redundancy.lambda" = [0.0, 0.5]\n'
    )
    monkeypatch.chdir(turning_motion.parent)  # elsewhere: names are not cwd-relative
    cases = expand_cases(load_spec(tmp_path / "spec.toml"))
    assert {c.config["trajectory"]["motion"] for c in cases} == {
        str((tmp_path / "cfg" / "m.csv").resolve())
    }
    out = tmp_path / "run"
    assert main(["run", "--motion", str(turning_motion), "--out", str(out), "--no-figures"]) == 0
    from rrr_pin.visualization import load_run

    data = load_run(out)
    assert data.config.trajectory.motion == str(turning_motion.resolve())
    assert np.max(np.abs(data.pose[:, 2])) == pytest.approx(0.3, abs=1e-12)


def test_shipped_turning_motion_is_the_script_output():
    import importlib.util

    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location(
        "make_motion_examples", root / "scripts" / "make_motion_examples.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    text = csv_text(["t", "x", "y", "phi"], mod.turning_motion_rows())
    assert (root / "examples" / "turning_motion.csv").read_text() == text
    traj = from_params(
        load_config(
            None,
            overrides={"trajectory": {"motion": str(root / "examples" / "turning_motion.csv")}},
        ).trajectory
    )
    assert traj.duration == pytest.approx(1.2, abs=1e-12)
    assert float(np.max(traj.sample_grid().pose[:, 2])) == pytest.approx(0.4, abs=1e-12)
