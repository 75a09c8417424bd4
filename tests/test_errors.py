"""Bad input through the real console script: one clear line, an exit status per kind of
error, no traceback and nothing written. Plus property tests that valid random inputs
never crash nor break a limit."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rrr_pin.errors import KinematicsError
from rrr_pin.params import Config, RedundancyParams, RobotParams, TrajectoryParams
from rrr_pin.run import run


def rrr_pin(*args: str, cwd=None) -> subprocess.CompletedProcess:
    # the timeout keeps a value that would hang (issue 12: dt = 1e-300) from hanging the suite
    exe = Path(sys.executable).with_name("rrr-pin")
    return subprocess.run([str(exe), *args], capture_output=True, text=True, cwd=cwd, timeout=300)


# (config file text or None, extra flags, exit status, text the message must contain)
RUN_CASES = {
    "unknown key": ("[robot]\nlenght = 1.0\n", [], 2, "robot.lenght: unknown key"),
    "unknown table": ("[solver]\nname = 'daqp'\n", [], 2, "solver: unknown table"),
    "wrong type": ("[robot]\nl1 = 'one'\n", [], 2, "robot.l1: must be a number"),
    "malformed toml": ("[robot\nl1 = 1\n", [], 2, "malformed TOML"),
    "negative mass": ("[robot]\nm2 = -2.0\n", [], 2, "robot.m2: must be a finite number > 0"),
    "zero length": ("[robot]\nl2 = 0.0\n", [], 2, "robot.l2: must be a finite number > 0"),
    "nan length": ("[robot]\nl1 = nan\n", [], 2, "robot.l1"),
    "bad working mode": ("[robot]\nworking_mode = [1, 0, 1]\n", [], 2, "robot.working_mode"),
    "lambda out of range": ("[redundancy]\nlambda = -0.1\n", [], 2, "redundancy.lambda"),
    "lambda flag": (None, ["--lambda", "2"], 2, "--lambda"),
    "sdot_max zero": ("[redundancy]\nsdot_max = 0.0\n", [], 2, "redundancy.sdot_max"),
    "sddot_max flag": (None, ["--sddot-max", "-1"], 2, "--sddot-max"),
    "corner radius": (
        "[trajectory]\ncorner_radius = 0.1\n",
        [],
        2,
        "trajectory.corner_radius: 0.1 m does not fit",
    ),
    "start outside workspace": ("[trajectory]\nstart = [3.0, 0.4]\n", [], 3, "t = 0 s, leg 1"),
    "path through a singularity": (
        "[trajectory]\nstart = [1.4, 0.05]\n",
        [],
        3,
        "crosses a parallel singularity between t = ",
    ),
    "unknown solver": (None, ["--solver", "nosuch"], 2, "unknown QP solver 'nosuch'"),
    "bad method": ("[redundancy]\nmethod = 'magic'\n", [], 2, "redundancy.method"),
    # issue 12 case 10: values that hung, ran out of memory or overflowed are refused by
    # their range, before anything is allocated, naming the key and the file
    "dt tiny (hung)": (
        "[trajectory]\ndt = 1e-300\n",
        [],
        2,
        "trajectory.dt: 1e-300 s is out of range: must be at least 1e-06 s",
    ),
    "dt too many rows (MemoryError)": (
        "[trajectory]\ndt = 1e-6\n",
        [],
        2,
        "at most 1,000,000 rows",
    ),
    "dt huge (2-row run)": ("[trajectory]\ndt = 1e300\n", [], 2, "trajectory.dt: 1e+300 s"),
    "dt coarser than the ramps": (
        "[trajectory]\ndt = 0.15\n",
        [],
        2,
        "each speed ramp (trajectory.ramp_time = 0.2 s) must span at least 2 steps",
    ),
    "side huge (hung)": (
        "[trajectory]\nside = 1e300\n",
        [],
        2,
        "trajectory.side: 1e+300 m is out of range",
    ),
    "polygon huge (hung)": (
        "[trajectory]\npath = 'polygon'\ncorners = [[1e300, 0.0], [0.0, 1e300], [0.0, 0.0]]\n",
        [],
        2,
        "trajectory.corners: corner 0 x = 1e+300 m is out of range",
    ),
    "l1 huge (OverflowError)": ("[robot]\nl1 = 1e300\n", [], 2, "robot.l1: 1e+300 m"),
    "l2 huge (OverflowError)": ("[robot]\nl2 = 1e300\n", [], 2, "robot.l2: 1e+300 m"),
    "platform radius huge": (
        "[robot]\nplatform_radius = 1e300\n",
        [],
        2,
        "robot.platform_radius: 1e+300 m",
    ),
    "base radius huge (LinAlgError)": (
        "[robot]\nbase_radius = 1e300\n",
        [],
        2,
        "robot.base_radius: 1e+300 m",
    ),
    "masses huge (solver)": ("[robot]\nm1 = 1e300\n", [], 2, "robot.m1: 1e+300 kg"),
    "slider mass huge": ("[robot]\nms = 1e300\n", [], 2, "robot.ms: 1e+300 kg"),
    "inertia huge": ("[robot]\nI2 = 1e300\n", [], 2, "robot.I2: 1e+300 kg m^2"),
    "start huge": (
        "[trajectory]\nstart = [1e300, 0.4]\n",
        [],
        2,
        "trajectory.start: x = 1e+300 m is out of range",
    ),
    "speed tiny": ("[trajectory]\nspeed = 1e-5\n", [], 2, "at most 1,000,000 rows"),
    "sddot_max huge": ("[redundancy]\nsddot_max = 1e300\n", [], 2, "redundancy.sddot_max"),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(RUN_CASES), ids=sorted(RUN_CASES))
def test_run_bad_input(tmp_path, case):
    text, flags, code, message = RUN_CASES[case]
    args = ["run", "--out", str(tmp_path / "out")]
    if text is not None:
        cfg = tmp_path / "cfg.toml"
        cfg.write_text(text)
        args += ["--config", str(cfg)]
    r = rrr_pin(*args, *flags)
    assert r.returncode == code, r.stderr
    assert message in r.stderr, r.stderr
    if text is not None and code == 2:
        assert f"{cfg}: " in r.stderr  # the file is named
    assert "np.float64" not in r.stderr and "internal error" not in r.stderr
    assert "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) <= 3
    assert not (tmp_path / "out").exists()  # nothing half-written, no folder created


def test_uninstalled_solver_says_what_to_install(tmp_path):
    import qpsolvers

    if "quadprog" in qpsolvers.available_solvers:
        pytest.skip("quadprog is installed here")
    r = rrr_pin("run", "--out", str(tmp_path / "out"), "--solver", "quadprog")
    assert r.returncode == 2 and "pip install quadprog" in r.stderr
    assert not (tmp_path / "out").exists()


def test_missing_config_file(tmp_path):
    r = rrr_pin("run", "--config", str(tmp_path / "none.toml"), "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "configuration file not found" in r.stderr
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_output_directory_cannot_be_written(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    r = rrr_pin("run", "--out", str(blocker / "res"), "--no-figures")
    assert r.returncode == 7 and "cannot create" in r.stderr and "Traceback" not in r.stderr
    r = rrr_pin("run", "--out", str(blocker), "--no-figures")
    assert r.returncode == 7 and "not a directory" in r.stderr
    assert blocker.read_text() == "not a directory"


@pytest.mark.slow
def test_existing_results_are_kept_when_a_run_fails(tmp_path):
    out = tmp_path / "res"
    assert rrr_pin("run", "--out", str(out), "--no-figures").returncode == 0
    before = (out / "trajectory.csv").read_bytes()
    cfg = tmp_path / "far.toml"
    cfg.write_text("[trajectory]\nstart = [3.0, 0.4]\n")
    r = rrr_pin("run", "--out", str(out), "--config", str(cfg))
    assert r.returncode == 3
    assert (out / "trajectory.csv").read_bytes() == before
    assert sorted(p.name for p in out.iterdir()) == ["summary.json", "trajectory.csv"]


def test_debug_shows_the_traceback(tmp_path):
    r = rrr_pin("--debug", "run", "--out", str(tmp_path / "o"), "--lambda", "3")
    assert r.returncode == 2 and "Traceback" in r.stderr


# -------------------------------------------------------------------- property tests


@st.composite
def robots_and_paths(draw):
    f = lambda lo, hi: draw(st.floats(lo, hi, allow_nan=False, allow_infinity=False))  # noqa
    robot = RobotParams(
        l1=f(0.8, 1.2),
        l2=f(0.8, 1.2),
        m1=f(0.5, 2.0),
        m2=f(0.5, 3.0),
        ms=f(0.0, 4.0),
        me=f(0.2, 1.0),
        platform_radius=f(0.15, 0.35),
        working_mode=tuple(draw(st.sampled_from([1, -1])) for _ in range(3)),
    )
    side = f(0.08, 0.2)
    traj = TrajectoryParams(
        start=(f(0.9, 1.1), f(0.45, 0.65)),
        side=side,
        corner_radius=f(0.01, side / 2 - 0.03),
        speed=f(0.1, 0.3),
        ramp_time=0.1,
        dt=0.01,
        ramp=draw(st.sampled_from(["linear", "quintic"])),
        direction=draw(st.sampled_from(["ccw", "cw"])),
    )
    red = RedundancyParams(
        lambda_=f(0.0, 1.0),
        sdot_max=f(0.3, 1.5),
        sddot_max=f(2.0, 12.0),
        baseline=draw(st.sampled_from(["none", "locked"])),
    )
    return Config(robot, traj, red)


# With this seed 23 of the 25 examples run to the end (2 cross a parallel singularity).
@pytest.mark.slow
@settings(
    max_examples=25, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
@given(robots_and_paths())
def test_random_valid_inputs_never_crash_nor_break_a_limit(cfg):
    try:
        r = run(cfg)
    except KinematicsError:
        return  # a random path may leave the workspace: a clean, named error is fine
    c = r.columns
    red = cfg.redundancy
    for name, lim in (("s", cfg.robot.l2), ("sd", red.sdot_max), ("sdd", red.sddot_max)):
        vals = np.column_stack([c[f"{name}{i}"] for i in (1, 2, 3)])
        assert np.max(np.abs(vals)) <= lim + 1e-9  # exact bounds and integration: round-off
    assert np.all(np.isfinite(np.column_stack([c[f"tau{i}"] for i in (1, 2, 3)])))


def test_time_grid_is_bounded_through_the_api():
    """Issue 12 case 10 below the configuration: a Trajectory built directly with a step
    the configuration would refuse raises ConfigError at once (it used to loop forever at
    dt = 1e-300, or to allocate 24.6 TiB at dt = 1e-12)."""
    from rrr_pin.errors import ConfigError
    from rrr_pin.params import MAX_ROWS
    from rrr_pin.trajectory import Trajectory, rounded_square

    traj = Trajectory.build(rounded_square(TrajectoryParams()), 0.2, 0.2)
    for dt in (1e-300, 1e-12, 1e-7):
        with pytest.raises(ConfigError, match=f"at most {MAX_ROWS:,} rows"):
            traj.time_grid(dt)
    g = traj.time_grid(0.005)  # the paper grid: first K with K dt >= T
    assert g[-1] >= traj.duration > g[-2] and len(g) == 679
    with pytest.raises(ConfigError, match="overflows"):
        from rrr_pin.trajectory import polygon

        polygon([[1e300, 0.0], [-1e300, 0.0], [0.0, 1e300]], 0.1)


# ------------------------------------------------------------------ plain numbers


#: Modules whose f-string !r conversions are not yet format_value (none left): nothing
#: in rrr_pin/ may use !r in an f-string.
NOT_YET_CONVERTED: set = set()


@pytest.mark.slow
def test_no_repr_conversion_in_the_package_s_f_strings():
    """``f"{x!r}"`` prints ``np.float64(0.08)`` for a numpy scalar: every message
    formats its values with rrr_pin.errors.format_value (a string still reads quoted)."""
    import ast

    root = Path(__file__).resolve().parents[1] / "rrr_pin"
    found = []
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root).as_posix()
        if rel in NOT_YET_CONVERTED:
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.FormattedValue) and node.conversion == ord("r"):
                found.append(f"{rel}:{node.lineno}")
    assert not found, found


def test_numpy_values_read_as_plain_numbers_in_messages():
    from rrr_pin.errors import ConfigError, InputFileError, SolverError, format_value
    from rrr_pin.tracking import TrackingParams, check_gains

    assert format_value(np.float64(0.08)) == "0.08"
    assert format_value(np.int64(3)) == "3"
    assert format_value(np.array([0.5, 1.0])) == "[0.5, 1.0]"
    assert format_value(np.str_("x")) == "'x'"
    messages = []
    for make in (
        lambda: TrackingParams(tau_max=np.float64(-0.08)),
        lambda: TrackingParams(tau_max=1.0, substeps=np.int64(0)),
        lambda: check_gains(TrackingParams(tau_max=1.0, kp=np.float64(1e9)), dt=np.float64(0.005)),
        lambda: RobotParams(l1=np.float64(-0.08)),
        lambda: RedundancyParams(tolerance=np.float64(2.0)),
        lambda: TrajectoryParams(dt=np.float64(-0.08)),
    ):
        with pytest.raises(ConfigError) as e:
            make()
        messages.append(str(e.value))
    messages.append(str(InputFileError("bad", path="f.csv", row=np.int64(3), column=np.str_("x"))))
    messages.append(str(SolverError("failed", solver=np.str_("osqp"), time=np.float64(0.5))))
    for m in messages:
        assert "np." not in m and "float64" not in m and "int64" not in m, m
    assert "-0.08" in messages[0] and "column 'x'" in messages[-2]
