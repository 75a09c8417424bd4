"""Motion files from a hostile-but-realistic user: each case a correct result or a one-line
refusal with the documented status, nothing written (through the console script).

Cases (the issue "Every command as trustworthy as `run`"): a dt that steps over the
motion (7), a parallel singularity crossed and crossed back between two rows (8),
derivative columns in the wrong units (9), a motion ending at rest with a nonzero
acceleration and its own validation (10), a file over the row limit (12), cells that
Python's float() reads but that are not plain numbers (20).
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from rrr_pin import run_folder as rf
from rrr_pin.errors import ConfigError, InputFileError, KinematicsError
from rrr_pin.kinematics import inverse_kinematics, platform_det
from rrr_pin.motion_file import (
    DERIVATIVE_COLUMNS,
    MotionTrajectory,
    check_derivatives,
    read_platform_motion,
)
from rrr_pin.params import MAX_ROWS, RobotParams
from rrr_pin.results import atomic_write_text, csv_text

REPO = Path(__file__).resolve().parent.parent
EXE = Path(sys.executable).with_name("rrr-pin")
POSE = ["t", "x", "y", "phi"]


def rrr_pin(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(EXE), *args], capture_output=True, text=True, timeout=timeout, check=False
    )


def _refused(r: subprocess.CompletedProcess, code: int, *parts: str) -> str:
    """The one-line message of a refusal with exit status ``code`` containing ``parts``."""
    assert r.returncode == code, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    for p in parts:
        assert p in lines[0], lines[0]
    return lines[0]


def _write(path: Path, header, rows) -> Path:
    atomic_write_text(path, csv_text(list(header), rows))
    return path


def _line(n: int, dt: float):
    """Rest-to-rest min-jerk motion along a line, the platform turning 0.3 rad."""
    t = np.arange(n) * dt
    u = t / t[-1]
    sig = u**3 * (10 - 15 * u + 6 * u * u)
    return np.column_stack([t, 1.0 - 0.06 * sig, 0.4 + 0.08 * sig, 0.3 * sig])


def _quarter_circle(n: int = 121, duration: float = 1.2):
    """examples/turning_motion.csv's motion (scripts/make_motion_examples.py) with its
    exact derivatives: rows (n, 10) t, x, y, phi, xd, yd, phid, xdd, ydd, phidd."""
    t = np.linspace(0.0, duration, n)
    u = t / duration
    sig = u**3 * (10 - 15 * u + 6 * u * u)
    ds = (30 * u**2 - 60 * u**3 + 30 * u**4) / duration
    dds = (60 * u - 180 * u**2 + 120 * u**3) / duration**2
    ang, w, al = 0.5 * math.pi * sig, 0.5 * math.pi * ds, 0.5 * math.pi * dds
    x, y = 0.92 + 0.08 * np.cos(ang), 0.4 + 0.08 * np.sin(ang)
    xd, yd = -0.08 * np.sin(ang) * w, 0.08 * np.cos(ang) * w
    xdd = -0.08 * (np.cos(ang) * w**2 + np.sin(ang) * al)
    ydd = 0.08 * (-np.sin(ang) * w**2 + np.cos(ang) * al)
    return np.column_stack([t, x, y, 0.4 * sig, xd, yd, 0.4 * ds, xdd, ydd, 0.4 * dds])


# ---------------------------------------------------------------------------------------
# case 7: a dt that steps over the motion


@pytest.mark.slow
def test_dt_coarser_than_the_rows_is_refused_naming_dt(tmp_path):
    motion = _write(tmp_path / "short.csv", POSE, _line(41, 0.01).tolist())  # 0.4 s
    cfg = tmp_path / "c.toml"
    cfg.write_text(f'[trajectory]\nmotion = "{motion.name}"\ndt = 1.0\n')
    out = tmp_path / "out"
    r = rrr_pin("run", "--config", str(cfg), "--out", str(out), "--no-figures")
    _refused(r, 2, "trajectory.dt", "1.0 s is coarser than the motion file's rows", "0.01 s")
    assert not out.exists()


def test_dt_up_to_the_mean_spacing_is_accepted(tmp_path):
    path = _write(tmp_path / "m.csv", POSE, _line(41, 0.01).tolist())
    m = read_platform_motion(path)
    # the file's own step, finer, and the step written with round-off (1e-12 relative)
    for dt in (0.01, 0.004, 0.01 * (1 + 1e-12)):
        assert MotionTrajectory(m, dt).time_grid().shape[0] >= 41
    for dt in (0.0101, 0.4, 1.0):
        with pytest.raises(ConfigError, match="trajectory.dt: .* is coarser"):
            MotionTrajectory(m, dt)
    # non-uniform rows: the mean spacing (0.4 s / 3 intervals) is the bound
    rows = [[0, 1, 0.4, 0], [0.05, 1, 0.4, 0], [0.1, 1, 0.4, 0], [0.4, 1, 0.4, 0]]
    m = read_platform_motion(_write(tmp_path / "n.csv", POSE, rows))
    MotionTrajectory(m, 0.4 / 3)
    with pytest.raises(ConfigError, match="trajectory.dt"):
        MotionTrajectory(m, 0.2)


# ---------------------------------------------------------------------------------------
# case 8: a parallel singularity crossed twice between two rows

#: A translation along x at y = 0.9 m, phi = 0.87 rad, over which the paper robot's
#: det A_p changes sign twice (found by scanning det A_p over the workspace: at this
#: height and orientation the singular orientation is 0.843 rad at x = 0.9 m and rises
#: to ~0.9 at x = 0.65 and 1.15 m). The test below checks the crossings, not this note.
SINGULAR_PASS = ((0.65, 0.9, 0.87), (1.15, 0.9, 0.87))


def _det(robot: RobotParams, pose) -> float:
    kin = inverse_kinematics(robot, pose, check_singularity=False)
    return platform_det(robot, pose, kin)


def test_the_singular_pass_really_crosses_twice_and_its_rows_do_not_see_it(tmp_path):
    from scipy.optimize import brentq

    from rrr_pin import batch

    robot = RobotParams()
    a, b = (np.array(p) for p in SINGULAR_PASS)
    f = lambda s: _det(robot, a + s * (b - a))  # noqa: E731
    s = np.linspace(0.0, 1.0, 2001)
    d = np.array([f(v) for v in s])
    flips = np.flatnonzero(np.sign(d[1:]) != np.sign(d[:-1]))
    assert flips.size == 2 and d[0] < 0 and d[-1] < 0
    roots = [brentq(f, s[i], s[i + 1], xtol=1e-14) for i in flips]
    # a real zero of det A_p at each crossing (not a jump of a branch): |det| falls to
    # round-off there and the Jacobian's smallest singular value with it
    for r in roots:
        assert abs(f(r)) < 1e-12
    # the two rows alone pass every check of the run, the crossing check included
    batch.platform_rows(robot, np.vstack([a, b]), check_crossing=True)
    # and the motion the run samples between them (rest to rest, 0.4 s) is positive in
    # the middle: it goes over the singularity and comes back
    path = _write(tmp_path / "pass.csv", POSE, [[0.0, *a], [0.4, *b]])
    traj = MotionTrajectory(read_platform_motion(path), 0.4)
    mid = traj.sample_many([0.2]).pose[0]
    assert _det(robot, mid) > 0


@pytest.mark.slow
def test_a_singularity_crossed_and_back_between_rows_is_refused(tmp_path):
    a, b = SINGULAR_PASS
    path = _write(tmp_path / "pass.csv", POSE, [[0.0, *a], [0.4, *b]])
    out = tmp_path / "out"
    r = rrr_pin("run", "--motion", str(path), "--out", str(out), "--no-figures")
    _refused(r, 3, str(path), "between rows 1 and 2", "crosses a parallel singularity")
    assert not out.exists()


def test_between_row_check_names_the_row_or_the_rows(tmp_path):
    from rrr_pin.motion_file import check_reachable

    robot = RobotParams()
    rows = _line(61, 0.01)
    rows[7, 1] = 3.0  # a row far out of reach: named as the row, not the interval before
    m = read_platform_motion(_write(tmp_path / "far.csv", POSE, rows.tolist()))
    with pytest.raises(KinematicsError, match=r"far.csv, row 8: "):
        check_reachable(m, robot)
    # every row inside the workspace, the motion between two of them out of reach: row
    # 30's x velocity (3000 m/s, built directly: the file reader refuses such columns)
    # swings the Hermite metres out on both intervals next to it
    good = read_platform_motion(_write(tmp_path / "line.csv", POSE, _line(61, 0.01).tolist()))
    twist = good.twist.copy()
    twist[29, 0] = 3000.0
    swing = good._replace(twist=twist)
    with pytest.raises(KinematicsError, match=r"line.csv, between rows 29 and 30: "):
        check_reachable(swing, robot)
    check_reachable(good, robot)


# ---------------------------------------------------------------------------------------
# case 9: derivative columns that contradict the positions


def test_shipped_and_test_motions_pass_the_derivative_check_with_margin():
    # examples/motion.csv (a circle at dt = 0.02 s, every derivative given): drift
    # measured 1.3e-3 of the range; asserted 1e-2, a 50-fold margin under the tolerance.
    table = rf.read_motion_csv(REPO / "examples" / "motion.csv")
    from rrr_pin.motion_csv import _integrated

    for y, dy in ((table.pose, table.twist), (table.twist, table.acc)):
        integral, scale = _integrated(table.t, y, dy)
        assert np.max(np.abs(y - integral) / scale) <= 1e-2
    check_derivatives(table.t, table.pose, table.twist, table.acc, DERIVATIVE_COLUMNS, "m")
    # the quarter circle of examples/turning_motion.csv with its exact derivatives
    q = _quarter_circle()
    check_derivatives(q[:, 0], q[:, 1:4], q[:, 4:7], q[:, 7:10], DERIVATIVE_COLUMNS, "q")


def test_a_runs_own_rows_pass_at_the_coarsest_dt():
    # A run's trajectory.csv is a valid motion file: its accelerations jump inside steps
    # (ramp ends, corners), the worst at the coarsest dt accepted (ramp_time / 2), where
    # the drift measured 0.25 of the velocity range: under the tolerance 0.5.
    from rrr_pin.params import config_from_dict
    from rrr_pin.run import run

    res = run(config_from_dict({"trajectory": {"dt": 0.02, "ramp_time": 0.04}}))
    c = res.columns
    stack = lambda names: np.column_stack([c[n] for n in names])  # noqa: E731
    t, pose = c["t"], stack(["x", "y", "phi"])
    twist, acc = stack(DERIVATIVE_COLUMNS[:3]), stack(DERIVATIVE_COLUMNS[3:])
    check_derivatives(t, pose, twist, acc, DERIVATIVE_COLUMNS, "run")
    with pytest.raises(InputFileError, match=r"row \d+, column 'xdd': xdd contradicts xd"):
        check_derivatives(t, pose, twist, 2.0 * acc, DERIVATIVE_COLUMNS, "run")


@pytest.mark.parametrize(
    "scale, column",
    [
        ((1e3, 1e3, 1.0, 1e3, 1e3, 1.0), "xd"),  # mm/s and mm/s^2 (the file)
        ((1.0, 1.0, 180 / math.pi, 1.0, 1.0, 1.0), "phid"),  # deg/s
        ((1.0, -1.0, 1.0, 1.0, -1.0, 1.0), "yd"),  # a sign
        ((1.0, 1.0, 1.0, 0.0, 1.0, 1.0), "xdd"),  # zeros
    ],
)
def test_wrong_derivative_columns_are_named(tmp_path, scale, column):
    q = _quarter_circle()
    q[:, 4:] *= np.array(scale)
    path = _write(tmp_path / "q.csv", POSE + list(DERIVATIVE_COLUMNS), q.tolist())
    with pytest.raises(InputFileError, match=rf"q.csv, row \d+, column '{column}': "):
        read_platform_motion(path)


@pytest.mark.slow
def test_derivatives_in_mm_per_s_are_refused(tmp_path):
    q = _quarter_circle()
    good = _write(tmp_path / "good.csv", POSE + list(DERIVATIVE_COLUMNS), q.tolist())
    q[:, [4, 5, 7, 8]] *= 1e3
    bad = _write(tmp_path / "mm.csv", POSE + list(DERIVATIVE_COLUMNS), q.tolist())
    out = tmp_path / "out"
    r = rrr_pin("run", "--motion", str(bad), "--out", str(out), "--no-figures")
    msg = _refused(r, 6, str(bad), "column 'xd': xd contradicts x", "is it in m/s?")
    assert "row " in msg
    assert not out.exists()
    # the same motion in SI units runs, with the peak torques of the shipped file (its
    # positions only, derivatives from the spline): 1e-5 relative, measured 6.6e-8 (the
    # spline's derivatives of this smooth motion against the exact ones); the issue's
    # file in mm/s had 128 kN m
    from rrr_pin.params import config_from_dict
    from rrr_pin.run import run

    r = rrr_pin("run", "--motion", str(good), "--out", str(out), "--no-figures")
    assert r.returncode == 0, r.stderr
    peak = rf.read_summary(out / "summary.json")["peak_tau"]
    shipped = run(
        config_from_dict({"trajectory": {"motion": str(REPO / "examples" / "turning_motion.csv")}})
    )
    assert_allclose(peak, shipped.summary["peak_tau"], rtol=1e-5)


# ---------------------------------------------------------------------------------------
# case 10: a motion ending at rest with a nonzero acceleration validates


def _ends_accelerating(n: int = 41, duration: float = 0.4):
    """x = 1 - 0.05 (2u - u^2): at rest at T with x'' = 0.1 / T^2 = 0.625 m/s^2 there."""
    t = np.linspace(0.0, duration, n)
    u = t / duration
    z = np.zeros_like(t)
    x = 1.0 - 0.05 * (2 * u - u**2)
    xd = -0.05 * (2 - 2 * u) / duration
    xdd = np.full_like(t, 0.1 / duration**2)
    return np.column_stack([t, x, 0.4 + z, z, xd, xdd])


def test_rest_after_the_end_is_strict(tmp_path):
    path = _write(tmp_path / "e.csv", [*POSE, "xd", "xdd"], _ends_accelerating().tolist())
    traj = MotionTrajectory(read_platform_motion(path), 0.01)
    s = traj.sample_many([0.4 - 1e-10, 0.4, 0.4 + 1e-10, 0.5])
    # at T and just before: the motion's acceleration; any time after T: at rest
    assert_allclose(s.acc[:2, 0], 0.625, rtol=1e-12)
    assert np.all(s.acc[2:] == 0.0) and np.all(s.twist[2:] == 0.0)
    assert np.all(s.pose[2:] == s.pose[1])


@pytest.mark.slow
def test_a_motion_ending_with_an_acceleration_validates(tmp_path):
    # Before: exit 0, then validate failed (6.2e-5 m > 1e-6 m): the input just after T
    # was the last row's (snapped within 1e-9 s) instead of the rest. Measured after the
    # fix: 4.8e-15 m.
    path = _write(tmp_path / "e.csv", [*POSE, "xd", "xdd"], _ends_accelerating().tolist())
    out = tmp_path / "run"
    r = rrr_pin("run", "--motion", str(path), "--out", str(out), "--no-figures")
    assert r.returncode == 0, r.stderr
    r = rrr_pin("validate", str(out), "--engine", "pinocchio")
    assert r.returncode == 0, r.stdout + r.stderr


# ---------------------------------------------------------------------------------------
# case 12: a file over the row limit

#: Runs the CLI in this process and prints its own peak RSS [kB] (Linux ru_maxrss).
#: Runs the command line and prints its peak memory. VmHWM is the high-water mark of this
#: program's own memory map; getrusage's ru_maxrss is not: Linux carries it across exec, so
#: a child forked by a 1 GB test worker reports the worker's 1 GB (seen under xdist).
RSS_WRAPPER = """
import sys
from rrr_pin.cli import main
try:
    rc = main(sys.argv[1:])
except SystemExit as e:
    rc = e.code
with open("/proc/self/status") as f:
    hwm = next(line.split()[1] for line in f if line.startswith("VmHWM:"))
print(f"maxrss_kb={hwm}", file=sys.stderr)
sys.exit(rc)
"""


@pytest.mark.slow
def test_a_file_over_the_row_limit_is_refused_in_bounded_memory(tmp_path):
    n = 1_200_000
    big = tmp_path / "big.csv"
    with big.open("w") as f:
        f.write("t,x,y,phi\n")
        f.write("".join(f"{k * 1e-4!r},1.0,0.4,0.0\n" for k in range(n)))
    for args in (
        ["run", "--motion", str(big), "--out", str(tmp_path / "out"), "--no-figures"],
        ["torques", str(big), "-o", str(tmp_path / "out.csv")],
    ):
        r = subprocess.run(
            [sys.executable, "-c", RSS_WRAPPER, *args],
            capture_output=True,
            text=True,
            timeout=120,
            check=False,
        )
        assert r.returncode == 6, r.stderr
        err = r.stderr.strip().splitlines()
        assert err[0].endswith(f"{big}: more than {MAX_ROWS:,} data rows (the most a run may have)")
        # measured 125 MB (the imports alone: 122 MB): the rows are counted, not read
        rss_mb = int(err[-1].split("=")[1]) / 1024
        assert rss_mb < 500, rss_mb
    assert not (tmp_path / "out").exists() and not (tmp_path / "out.csv").exists()


# ---------------------------------------------------------------------------------------
# case 20: one cell parser, plain numbers only


@pytest.mark.slow
@pytest.mark.parametrize("cell", ["1_000", "0x1", "١"])
def test_non_plain_cells_are_refused_by_every_reader(tmp_path, cell):
    rows = [[str(v) for v in r] for r in _line(41, 0.01).tolist()]
    rows[2][1] = cell
    motion = _write(tmp_path / "m.csv", POSE, rows)
    out = tmp_path / "out"
    r = rrr_pin("run", "--motion", str(motion), "--out", str(out), "--no-figures")
    _refused(r, 6, f"{motion}, row 3, column 'x': not a number: {cell!r}")
    assert not out.exists()
    # rrr-pin torques' reader (examples/motion.csv with one cell replaced)
    lines = (REPO / "examples" / "motion.csv").read_text().splitlines()
    head = lines[0].split(",")
    cells = lines[5].split(",")
    cells[head.index("sd2")] = cell
    lines[5] = ",".join(cells)
    src = tmp_path / "t.csv"
    src.write_text("\n".join(lines) + "\n")
    r = rrr_pin("torques", str(src), "-o", str(tmp_path / "o.csv"))
    _refused(r, 6, f"{src}, row 5, column 'sd2': not a number: {cell!r}")
    assert not (tmp_path / "o.csv").exists()
