"""The five-bar's motions other than the built-in paths, and ``rrr-pin torques`` of it
(issue 33): motion files of (x, y) (a ``phi`` column only as 0), checked with the
five-bar's own rows at and between the file's rows; waypoints [x, y] (or phi 0); torques
of a five-bar motion CSV with its own arithmetic. Each refusal names what and where,
with its exit status, nothing written."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rrr_pin.errors import (
    ConfigError,
    InputFileError,
    KinematicsError,
    ParallelSingularityError,
    UnreachablePoseError,
)
from rrr_pin.mechanism import Mechanism
from rrr_pin.motion_file import check_reachable, read_platform_motion
from rrr_pin.params import config_from_dict
from rrr_pin.results import atomic_write_text, csv_text
from rrr_pin.robots.five_bar import FiveBar
from rrr_pin.robots.three_rrr import ThreeRRR
from rrr_pin.run import run
from rrr_pin.run_folder import MOTION_COLUMNS, motion_columns, torque_columns
from rrr_pin.trajectory import from_params

EXE = str(Path(sys.executable).with_name("rrr-pin"))
#: Bound on one console-script call [s] (about 2 s idle; it only keeps a hung call from
#: hanging the suite).
TIMEOUT_S = 300
FIVE_BAR = {"robot": {"kind": "five_bar"}}
#: The square's corners inside the five-bar's workspace (its default square: x 0.165 ..
#: 0.335 m, y 1.30 .. 1.47 m).
SQUARE = [[0.17, 1.31], [0.33, 1.31], [0.33, 1.46], [0.17, 1.46]]
#: The columns of a five-bar motion file with every derivative.
TASK = ["t", "x", "y", "xd", "yd", "xdd", "ydd"]


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [EXE, *args], capture_output=True, text=True, cwd=cwd, timeout=TIMEOUT_S, check=False
    )


def _refused(r: subprocess.CompletedProcess, code: int, *parts: str) -> str:
    """The one line of a refusal with exit status ``code`` holding every one of ``parts``."""
    assert r.returncode == code, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    for p in parts:
        assert p in lines[0], lines[0]
    return lines[0]


def _write(path: Path, header, rows) -> Path:
    atomic_write_text(path, csv_text(list(header), rows))
    return path


def _square_file(path: Path, extra=None) -> Path:
    """The five-bar's default square sampled on its run's grid: t, x, y and every
    derivative, in round-trip precision, and the phase labels; ``extra`` (name, value)
    columns appended to every row."""
    smp = from_params(config_from_dict(FIVE_BAR).trajectory).sample_grid()
    extra = extra or []
    rows = [
        [float(smp.t[k])]
        + [float(a[k, j]) for a in (smp.pose, smp.twist, smp.acc) for j in (0, 1)]
        + [v for _, v in extra]
        + [str(smp.phase[k])]
        for k in range(smp.t.shape[0])
    ]
    return _write(path, TASK + [n for n, _ in extra] + ["phase"], rows)


def _line(n: int, dt: float, x0: float, x1: float, y: float) -> np.ndarray:
    """t, x, y of a rest-to-rest straight line in x at height y (smootherstep)."""
    t = np.arange(n) * dt
    u = t / t[-1]
    s = u**3 * (10 - 15 * u + 6 * u**2)
    return np.column_stack([t, x0 + (x1 - x0) * s, np.full(n, y)])


@pytest.fixture(scope="module")
def square_run():
    return run(config_from_dict(FIVE_BAR))


# --------------------------------------------------------------------- motion files


def test_a_motion_file_of_the_square_is_the_square(tmp_path, square_run):
    """The square's own samples as a file (every derivative and the phase given, in
    round-trip precision): the same rows, so the same plan: equal to the last bit."""
    path = _square_file(tmp_path / "square.csv")
    res = run(config_from_dict({**FIVE_BAR, "trajectory": {"motion": str(path)}}))
    assert list(res.columns) == list(square_run.columns)
    for c, ref in square_run.columns.items():
        assert np.array_equal(res.columns[c], ref), c
    motion = res.summary["motion"]
    assert motion["kind"] == "file" and motion["rows"] == 679 and motion["file_dt"] == 0.005
    # the five-bar's derivatives are x's and y's (no phi)
    assert motion["derivatives_given"] == ["xd", "yd", "xdd", "ydd"]
    assert motion["derivatives_computed"] == []


def test_a_phi_column_of_zeros_is_accepted_and_changes_nothing(tmp_path, square_run):
    path = _square_file(tmp_path / "square.csv", [("phi", 0.0), ("phid", 0.0), ("phidd", -0.0)])
    res = run(config_from_dict({**FIVE_BAR, "trajectory": {"motion": str(path)}}))
    for c in ("x", "s1", "tau2", "f1"):
        assert np.array_equal(res.columns[c], square_run.columns[c]), c


def test_computed_derivatives_name_the_task_only(tmp_path):
    rows = _line(41, 0.01, 0.20, 0.30, 1.35)
    path = _write(tmp_path / "line.csv", ["t", "x", "y"], rows.tolist())
    res = run(config_from_dict({**FIVE_BAR, "trajectory": {"motion": str(path)}}))
    motion = res.summary["motion"]
    assert motion["derivatives_given"] == []
    assert motion["derivatives_computed"] == ["xd", "yd", "xdd", "ydd"]
    assert res.columns["phase"][-1] == "hold"


@pytest.mark.parametrize(
    "column, row, value",
    [("phi", 41, "0.1"), ("phid", 1, "-2e-300"), ("phidd", 679, "1")],
)
def test_a_phi_that_is_not_zero_is_refused_naming_the_file_row_and_column(
    tmp_path, column, row, value
):
    path = _square_file(tmp_path / "square.csv", [("phi", 0.0), ("phid", 0.0), ("phidd", 0.0)])
    lines = path.read_text().splitlines()
    cells = lines[row].split(",")
    cells[lines[0].split(",").index(column)] = value
    lines[row] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputFileError) as e:
        read_platform_motion(path, ("x", "y"))
    assert (e.value.path, e.value.row, e.value.column) == (str(path), row, column)
    assert f"{column} = " in str(e.value) and "task is x, y, without phi" in str(e.value)


def test_a_file_without_y_is_refused_naming_the_columns_needed(tmp_path):
    path = _write(tmp_path / "m.csv", ["t", "x"], [[0.0, 0.2], [0.1, 0.2]])
    with pytest.raises(
        InputFileError, match=r"missing column\(s\) y \(a motion file needs t, x, y\)"
    ):
        read_platform_motion(path, ("x", "y"))
    with pytest.raises(InputFileError, match=r"needs t, x, y, phi\)"):
        read_platform_motion(path)


def test_an_unreachable_row_is_named(tmp_path):
    rows = _line(41, 0.01, 0.20, 0.30, 1.35)
    rows[7, 1] = 3.0  # 3 m from G1: out of the reach 2 m
    m = read_platform_motion(
        _write(tmp_path / "far.csv", ["t", "x", "y"], rows.tolist()), ("x", "y")
    )
    with pytest.raises(
        UnreachablePoseError, match=r"far.csv, row 8: end point C is 3.28976 m from G1"
    ) as e:
        check_reachable(m, FiveBar())
    assert e.value.leg == 1 and e.value.time == pytest.approx(0.07)


def test_a_singularity_crossed_between_rows_names_the_rows(tmp_path):
    """Rows on both sides of the distal links' alignment (det A = 0.075, then -0.074 at
    y = 0.70, 0.625 m on x = 0.25 m; it is 0 near y = 0.661 m): each row passes, the step
    between rows 2 and 3 crosses."""
    rows = [[0.0, 0.25, 0.75], [0.1, 0.25, 0.70], [0.2, 0.25, 0.625], [0.3, 0.25, 0.60]]
    m = read_platform_motion(_write(tmp_path / "cross.csv", ["t", "x", "y"], rows), ("x", "y"))
    robot = FiveBar()
    for k in range(4):
        robot.rows(
            m.t[k : k + 1], m.pose[k : k + 1, :2], m.twist[k : k + 1, :2], m.acc[k : k + 1, :2]
        )
    with pytest.raises(ParallelSingularityError, match=r"cross.csv, between rows 2 and 3: "):
        check_reachable(m, robot)


def test_a_singularity_crossed_and_back_between_rows_is_refused(tmp_path):
    """Every row 0.04 m above the alignment (det A >= 0.075); row 30's y velocity, -100
    m/s (built directly: the reader refuses such columns), takes the motion from row 30
    down across the alignment and back up to row 31. The rows alone pass; the samples
    between them do not."""
    rows = _line(61, 0.01, 0.20, 0.30, 0.70)
    good = read_platform_motion(
        _write(tmp_path / "line.csv", ["t", "x", "y"], rows.tolist()), ("x", "y")
    )
    robot = FiveBar()
    check_reachable(good, robot)
    twist = good.twist.copy()
    twist[29, 1] = -100.0
    swing = good._replace(twist=twist)
    robot.rows(swing.t, swing.pose[:, :2], swing.twist[:, :2], swing.acc[:, :2])  # rows pass
    with pytest.raises(ParallelSingularityError, match=r"line.csv, between rows 30 and 31: "):
        check_reachable(swing, robot)


@pytest.mark.slow
def test_run_with_a_motion_file_through_the_console_script(tmp_path):
    """``rrr-pin run --motion`` of the five-bar: the square's file gives the square's
    trajectory.csv byte for byte; a file with a phi, and one out of reach, are refused
    (statuses 6 and 3), nothing written."""
    (tmp_path / "fb.toml").write_text('[robot]\nkind = "five_bar"\n')
    sq = _square_file(tmp_path / "square.csv")
    r = _cli("run", "--config", "fb.toml", "--out", "ref", "--no-figures", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    r = _cli(
        "run", "--config", "fb.toml", "--motion", str(sq), "--out", "file", "--no-figures",
        cwd=tmp_path,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    ref = (tmp_path / "ref" / "trajectory.csv").read_bytes()
    assert (tmp_path / "file" / "trajectory.csv").read_bytes() == ref
    summary = json.loads((tmp_path / "file" / "summary.json").read_text())
    assert summary["motion"]["sha256"] and summary["parameters"]["robot"]["kind"] == "five_bar"

    phi = _square_file(tmp_path / "phi.csv", [("phi", 0.0)])
    lines = phi.read_text().splitlines()
    cells = lines[5].split(",")
    cells[lines[0].split(",").index("phi")] = "0.25"
    lines[5] = ",".join(cells)
    phi.write_text("\n".join(lines) + "\n")
    r = _cli("run", "--config", "fb.toml", "--motion", str(phi), "--out", "phi", cwd=tmp_path)
    _refused(r, 6, f"{phi}, row 5, column 'phi': phi = 0.25: the robot's task is x, y")
    rows = _line(41, 0.01, 0.20, 0.30, 1.35)
    rows[7, 1] = 3.0
    far = _write(tmp_path / "far.csv", ["t", "x", "y"], rows.tolist())
    r = _cli("run", "--config", "fb.toml", "--motion", str(far), "--out", "far", cwd=tmp_path)
    _refused(r, 3, f"motion file {far}, row 8: end point C is")
    assert not (tmp_path / "phi").exists() and not (tmp_path / "far").exists()


# ------------------------------------------------------------------------ waypoints


def _waypoints(points, **robot):
    return config_from_dict(
        {
            "robot": {"kind": "five_bar", **robot},
            "trajectory": {"path": "waypoints", "points": points, "closed": True},
        }
    )


def test_waypoints_of_x_y_or_phi_zero_are_the_same_motion():
    pairs = run(_waypoints(SQUARE)).columns
    zeros = run(_waypoints([p + [0.0] for p in SQUARE])).columns
    for c in pairs:
        assert np.array_equal(pairs[c], zeros[c]), c
    # a closed path, rest to rest, inside the workspace
    assert pairs["phase"][-1] == "hold"
    assert pairs["x"].min() >= 0.17 - 1e-12 and pairs["y"].max() <= 1.46 + 1e-12
    # the configuration keeps the points as given (summary.json reads back as the same)
    cfg = _waypoints(SQUARE)
    assert config_from_dict(cfg.to_dict()) == cfg


def test_a_waypoint_that_turns_phi_is_refused_naming_it():
    points = [SQUARE[0] + [0.0], SQUARE[1] + [0.2], SQUARE[2], SQUARE[3]]
    with pytest.raises(ConfigError) as e:
        _waypoints(points)
    assert e.value.key == "trajectory.points"
    assert str(e.value) == (
        "trajectory.points: point 1 [0.33, 1.31, 0.2] turns phi to 0.2 rad: robot "
        "'five_bar' has no orientation (its task is x, y): give the point as [x, y] or "
        "with phi = 0"
    )


def test_the_3rrr_still_needs_each_phi():
    with pytest.raises(ConfigError) as e:
        config_from_dict({"trajectory": {"path": "waypoints", "points": [[1.0, 0.4], [1.0, 0.5]]}})
    assert e.value.key == "trajectory.points"
    assert "point 0 [1.0, 0.4] has no phi: the task of robot '3rrr' is x, y, phi" in str(e.value)


@pytest.mark.slow
def test_a_waypoint_with_phi_through_the_console_script(tmp_path):
    (tmp_path / "fb.toml").write_text(
        '[robot]\nkind = "five_bar"\n[trajectory]\npath = "waypoints"\nclosed = true\n'
        "points = [[0.17, 1.31], [0.33, 1.31, 0.5], [0.33, 1.46], [0.17, 1.46]]\n"
    )
    r = _cli("run", "--config", "fb.toml", "--out", "run", cwd=tmp_path)
    _refused(r, 2, "fb.toml: trajectory.points: point 1 [0.33, 1.31, 0.5] turns phi to 0.5 rad")
    assert not (tmp_path / "run").exists()


# -------------------------------------------------------------------------- torques


def test_the_columns_of_each_robot():
    assert motion_columns(ThreeRRR()) == MOTION_COLUMNS == motion_columns()
    assert torque_columns(ThreeRRR()) == torque_columns()
    assert motion_columns(FiveBar()) == tuple(
        "x,y,xd,yd,xdd,ydd,s1,s2,sd1,sd2,sdd1,sdd2".split(",")
    )
    assert torque_columns(FiveBar()) == "theta1,theta2,beta1,beta2,tau1,tau2,f1,f2".split(",")


def _states(robot, n, seed):
    """n random reachable states of the five-bar around its square [m, m/s, m/s^2]."""
    rng = np.random.default_rng(seed)
    pose = np.column_stack([rng.uniform(0.17, 0.33, n), rng.uniform(1.31, 1.46, n)])
    return np.arange(n, dtype=float), pose, rng.normal(0, 0.3, (n, 2)), rng.normal(0, 3, (n, 2))


def test_state_rows_are_the_rows_of_each_state_alone():
    """The five-bar's own state_rows (one batch, no check between rows) and the
    interface's default (rows() of each state alone, concatenated) are the same
    arithmetic row by row: the same bits. Across the alignment, rows() refuses the
    step, state_rows takes both states."""
    robot = FiveBar()
    t, pose, twist, acc = _states(robot, 37, seed=3)
    mine = robot.state_rows(t, pose, twist, acc)
    default = Mechanism.state_rows(robot, t, pose, twist, acc)
    for a, b in zip(mine.kin, default.kin, strict=True):
        assert np.array_equal(a, b)
    for a, b in zip(mine.poly, default.poly, strict=True):
        assert np.array_equal(a, b)
    assert np.array_equal(mine.taubar, default.taubar)
    across = np.array([[0.25, 0.70], [0.25, 0.625]])
    zero = np.zeros((2, 2))
    with pytest.raises(ParallelSingularityError, match="crosses a parallel singularity"):
        robot.rows(np.arange(2.0), across, zero, zero)
    assert robot.state_rows(np.arange(2.0), across, zero, zero).kin.det.tolist() == pytest.approx(
        [0.0755, -0.0744], abs=1e-4
    )


def test_the_3rrr_torques_arithmetic_is_the_batch_one():
    """torques computes the 3-RRR's rows with ThreeRRR.state_rows and its efforts: the
    batch arithmetic it used before (rrr_pin.batch), to the last bit."""
    from rrr_pin.batch import effort_polynomials, platform_rows
    from rrr_pin.run_folder import read_motion_csv

    example = Path(__file__).resolve().parents[1] / "examples" / "motion.csv"
    robot = ThreeRRR()
    m = read_motion_csv(example, track=robot.stroke, robot=robot)
    kin = platform_rows(robot.params, m.pose, m.twist, m.acc, check_crossing=False)
    tau, f = effort_polynomials(robot.params, kin).efforts(m.s, m.sd, m.sdd)
    rows = robot.state_rows(np.arange(len(m.rows), dtype=float), m.pose, m.twist, m.acc)
    tau2, f2 = robot.efforts(rows, m.s, m.sd, m.sdd)
    assert np.array_equal(tau, tau2) and np.array_equal(f, f2)
    joints = robot.joint_columns(rows, m.s)
    assert np.array_equal(joints["theta2"], kin.theta[:, 1])
    assert np.array_equal(joints["beta3"], kin.beta[:, 2])


@pytest.fixture(scope="module")
def five_bar_folder(tmp_path_factory):
    """A five-bar run folder written by ``rrr-pin run`` (and its configuration)."""
    folder = tmp_path_factory.mktemp("five_bar_torques")
    (folder / "fb.toml").write_text('[robot]\nkind = "five_bar"\n')
    r = _cli("run", "--config", "fb.toml", "--out", "run", "--no-figures", cwd=folder)
    assert r.returncode == 0, r.stderr
    return folder


@pytest.mark.slow
def test_torques_of_a_five_bar_run_give_its_efforts_back(five_bar_folder, tmp_path):
    """A run's trajectory.csv (round-trip precision) through torques: the computed columns
    replace the run's own, and are the run's to the last bit (the same rows and effort
    polynomials on the same numbers); the output reads back as the same output."""
    src = five_bar_folder / "run" / "trajectory.csv"
    cfg = five_bar_folder / "fb.toml"
    out = tmp_path / "t.csv"
    r = _cli("torques", str(src), "--config", str(cfg), "-o", str(out), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith(f"wrote {out} (799 rows) and {out}.inputs.json")
    assert out.read_text().splitlines()[0] == src.read_text().splitlines()[0]
    ran, got = list(csv.DictReader(src.open())), list(csv.DictReader(out.open()))
    assert len(got) == len(ran) == 799
    for c in torque_columns(FiveBar()) + ["taubar1", "s2", "phase"]:
        assert [row[c] for row in got] == [row[c] for row in ran], c
    record = json.loads((tmp_path / "t.csv.inputs.json").read_text())
    assert record["parameters"]["robot"]["kind"] == "five_bar"
    assert record["config"]["path"] == str(cfg) and record["motion"]["path"] == str(src)
    again = tmp_path / "t2.csv"
    r = _cli("torques", str(out), "--config", str(cfg), "-o", str(again), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert again.read_bytes() == out.read_bytes()


def _five_bar_motion(tmp_path: Path, change=None) -> Path:
    """A five-bar torques input of three rows (t, x, y, their derivatives, the sliders'
    state), one cell changed by ``change = (row, column, text)``."""
    header = ["t", *motion_columns(FiveBar())]
    rows = [
        ["0.0", "0.25", "1.35", "0.1", "0", "0", "0.5", "0.01", "-0.02", "0", "0.1", "1", "-1"],
        ["0.1", "0.26", "1.36", "0.1", "0.1", "0", "0", "0.02", "-0.01", "0.1", "0.1", "0", "0"],
        ["0.2", "0.25", "0.625", "0", "0", "0", "0", "0", "0", "0", "0", "0", "0"],
    ]
    if change is not None:
        r, c, text = change
        if c not in header:
            header.append(c)
            for row in rows:
                row.append("0")
        rows[r - 1][header.index(c)] = text
    path = tmp_path / "m.csv"
    path.write_text("\n".join(",".join(x) for x in [header] + rows) + "\n")
    return path


@pytest.mark.slow
@pytest.mark.parametrize(
    "change, message",
    [
        (None, None),  # the three rows (the last across the alignment from the others)
        ((2, "phi", "0"), None),  # a phi column of zeros
        ((2, "phi", "0.1"), "row 2, column 'phi': phi = 0.1: the robot's task is x, y"),
        ((3, "phidd", "-1"), "row 3, column 'phidd': phidd = -1"),
        ((1, "x", "3"), "row 1: leg 1, pose (x=3 m, y=1.35 m): end point C is"),
        ((2, "ydd", "abc"), "row 2, column 'ydd': not a number"),
        ((2, "s2", "1.5"), "row 2, column 's2': s2 = 1.5 m is off the slider track"),
        ((1, "sdd2", "1e308"), "row 1, column 'sdd2': tau2 = inf: the row's values overflow"),
        ((3, "t", "0.05"), "row 3, column 't': t = 0.05 does not increase"),
    ],
)
def test_torques_of_a_five_bar_motion_and_its_refusals(tmp_path, change, message):
    (tmp_path / "fb.toml").write_text('[robot]\nkind = "five_bar"\n')
    src = _five_bar_motion(tmp_path, change)
    out = tmp_path / "out.csv"
    r = _cli("torques", str(src), "--config", "fb.toml", "-o", str(out), cwd=tmp_path)
    if message is None:
        assert r.returncode == 0, r.stderr
        got = list(csv.DictReader(out.open()))
        assert len(got) == 3 and all(float(row["f1"]) != 0.0 for row in got[:2])
        return
    _refused(r, 6, f"rrr-pin torques: error: {src}, {message}")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fb.toml", "m.csv"]


@pytest.mark.slow
def test_torques_of_a_five_bar_refuse_a_3rrr_file(tmp_path):
    """A 3-RRR motion CSV (examples/motion.csv, a circle turning phi) has every column the
    five-bar needs, and phi's: refused at the first that is not 0."""
    (tmp_path / "fb.toml").write_text('[robot]\nkind = "five_bar"\n')
    example = Path(__file__).resolve().parents[1] / "examples" / "motion.csv"
    out = tmp_path / "out.csv"
    r = _cli("torques", str(example), "--config", "fb.toml", "-o", str(out), cwd=tmp_path)
    _refused(r, 6, f"{example}, row 1, column 'phid': phid = 0.628", "task is x, y, without phi")
    assert not out.exists()


def test_a_kinematics_error_of_torques_names_the_row_not_a_time():
    """torques hands row indices as the states' times so the error names its row: the
    message is the state's alone (leg, pose), without the stand-in time."""
    from rrr_pin.cli.runs import _state_rows
    from rrr_pin.run_folder import Motion

    pose = np.array([[0.25, 1.35], [3.0, 1.35]])
    zero = np.zeros((2, 2))
    robot = FiveBar()
    motion = Motion(
        ["x"], [["0"], ["0"]], None, pose, zero, zero, zero, zero, zero, motion_columns(robot)
    )
    with pytest.raises(InputFileError) as e:
        _state_rows(robot, motion, "m.csv")
    assert e.value.row == 2 and str(e.value).startswith("m.csv, row 2: leg 1, pose (x=3 m,")
    assert "t = " not in str(e.value)
    assert isinstance(e.value.__cause__, KinematicsError)
