"""``rrr-pin track`` and ``validate`` as trustworthy as ``run``: inputs identified, one set
of files swapped in under the run's lock, bounded options, the documented statuses.

Console-script cases run the installed ``rrr-pin`` (every call bounded by a timeout); the
races and the full disk are made repeatable in-process (``main`` with a monkeypatched
step between the read and the write).
"""

from __future__ import annotations

import csv
import dataclasses
import errno
import hashlib
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rrr_pin import tracking, tracking_output, tracking_report
from rrr_pin.cli import main
from rrr_pin.errors import ConfigError
from rrr_pin.params import Config
from rrr_pin.results import write_run
from rrr_pin.run import CSV_COLUMNS, run
from rrr_pin.tracking import (
    DEFAULT_KD,
    DEFAULT_KP,
    RK4_REAL_LIMIT,
    TRACKING_FILES,
    TrackingParams,
    check_gains,
    gains_stable,
    stable_kp_range,
)

EXE = str(Path(sys.executable).with_name("rrr-pin"))
REPO = Path(__file__).resolve().parents[1]
#: Longest one console-script call may take on the shared 2-core test machine (a track at
#: dt = 0.02 s, 1 substep, takes ~3 s of CPU); the bound only keeps a hang from hanging.
TIMEOUT = 300
#: The small run of these tests: the paper's square at dt = 0.02 s (201 rows).
DT = 0.02


def rrr_pin(*args: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([EXE, *args], capture_output=True, text=True, timeout=TIMEOUT, cwd=cwd)


def _config(dt: float = DT, ms=None) -> Config:
    c = Config()
    robot = c.robot if ms is None else dataclasses.replace(c.robot, ms=ms)
    return dataclasses.replace(c, robot=robot, trajectory=dataclasses.replace(c.trajectory, dt=dt))


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _snapshot(d: Path):
    """Every entry of a folder with its bytes."""
    return {p.name: p.read_bytes() for p in sorted(d.iterdir())}


def _hidden(d: Path):
    """Hidden entries (build folders, temporary files) in d and beside it."""
    return [p.name for p in (*d.iterdir(), *d.parent.iterdir()) if p.name.startswith(".")]


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    """A run folder (qp, dt = 0.02 s) and the columns of a second, different run."""
    base = tmp_path_factory.mktemp("runs")
    d = base / "D"
    res = run(_config())
    write_run(d, res.columns, res.summary, CSV_COLUMNS)
    other = run(
        dataclasses.replace(
            _config(), redundancy=dataclasses.replace(Config().redundancy, lambda_=0.7)
        )
    )
    return d, res, other


def _copy(run_dir: Path, tmp_path: Path) -> Path:
    d = tmp_path / "sub" / "D"
    shutil.copytree(run_dir, d)
    return d


# ------------------------------------------------------------------ case 3: which run


@pytest.mark.slow
def test_track_records_the_run_it_tracked(small_run, tmp_path):
    d = _copy(small_run[0], tmp_path)
    r = rrr_pin("track", str(d), "--tau-max", "9", "--substeps", "1", "--no-figure")
    assert r.returncode == 0, r.stderr
    js = json.loads((d / "tracking.json").read_text())
    assert js["trajectory_csv_sha256"] == _sha(d / "trajectory.csv")
    assert js["summary_json_sha256"] == _sha(d / "summary.json")


@pytest.mark.slow
def test_track_refuses_a_folder_replaced_between_the_read_and_the_write(
    small_run, tmp_path, monkeypatch, capsys
):
    """A new run swaps the folder while the tracking runs: status 7, the new run's
    folder untouched (no tracking.json describing the old plan beside it)."""
    d = _copy(small_run[0], tmp_path)
    _, _, other = small_run
    real_track = tracking.track

    def track_then_new_run(*a, **kw):
        rep = real_track(*a, **kw)
        write_run(d, other.columns, other.summary, CSV_COLUMNS)  # the other run lands
        return rep

    # track_run (tracking_report) calls the track of its own module
    monkeypatch.setattr(tracking_report, "track", track_then_new_run)
    status = main(["track", str(d), "--tau-max", "9", "--substeps", "1", "--no-figure"])
    err = capsys.readouterr().err.strip()
    assert status == 7
    assert len(err.splitlines()) == 1 and "changed while it was read" in err, err
    assert sorted(p.name for p in d.iterdir()) == ["summary.json", "trajectory.csv"]
    assert json.loads((d / "summary.json").read_text())["lambda"] == 0.7
    assert not _hidden(d)


def test_track_refuses_a_folder_replaced_while_it_is_read(small_run, tmp_path, monkeypatch, capsys):
    from rrr_pin import provenance

    d = _copy(small_run[0], tmp_path)
    _, _, other = small_run
    real_load = provenance.load_run

    def load_then_new_run(*a, **kw):
        out = real_load(*a, **kw)
        write_run(d, other.columns, other.summary, CSV_COLUMNS)
        return out

    monkeypatch.setattr(provenance, "load_run", load_then_new_run)
    assert main(["track", str(d), "--tau-max", "9", "--substeps", "1"]) == 7
    assert "changed while it was read" in capsys.readouterr().err
    assert sorted(p.name for p in d.iterdir()) == ["summary.json", "trajectory.csv"]


# ------------------------------------------------------------------ case 4: one set


@pytest.mark.slow
def test_a_fault_halfway_keeps_the_earlier_set(small_run, tmp_path, monkeypatch, capsys):
    """The disk fills while tracking.png is written (tracking.json and tracking.csv of
    the new call already built): status 7 and the earlier set intact, byte for byte."""
    d = _copy(small_run[0], tmp_path)
    (d / "notes.txt").write_text("mine\n")  # a user's file stays
    assert main(["track", str(d), "--tau-max", "9", "--substeps", "1"]) == 0
    before = _snapshot(d)
    assert set(TRACKING_FILES) <= set(before)

    class FullDisk:
        def savefig(self, fh, **kw):
            fh.write(b"\x89PNG half")
            raise OSError(errno.ENOSPC, "No space left on device")

    # write_tracking (tracking_output) draws with the draw_figure of its own module
    monkeypatch.setattr(tracking_output, "draw_figure", lambda rep: FullDisk())
    capsys.readouterr()
    assert main(["track", str(d), "--tau-max", "12", "--substeps", "1"]) == 7
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "No space left on device" in err, err
    assert _snapshot(d) == before
    assert not _hidden(d)


@pytest.mark.slow
def test_no_figure_after_a_figured_call_drops_the_old_figure(small_run, tmp_path):
    d = _copy(small_run[0], tmp_path)
    (d / "notes.txt").write_text("mine\n")
    r = rrr_pin("track", str(d), "--tau-max", "9", "--substeps", "1")
    assert r.returncode == 0, r.stderr
    assert (d / "tracking.png").is_file()
    run_files = {n: (d / n).read_bytes() for n in ("trajectory.csv", "summary.json")}
    r = rrr_pin("track", str(d), "--tau-max", "12", "--substeps", "1", "--no-figure")
    assert r.returncode == 0, r.stderr
    names = sorted(p.name for p in d.iterdir())
    assert names == ["notes.txt", "summary.json", "tracking.csv", "tracking.json", "trajectory.csv"]
    assert json.loads((d / "tracking.json").read_text())["tau_max"] == 12.0
    assert {n: (d / n).read_bytes() for n in run_files} == run_files
    assert (d / "notes.txt").read_text() == "mine\n"
    assert not _hidden(d)


@pytest.mark.slow
def test_track_in_the_current_folder_is_refused(small_run, tmp_path):
    """The set is swapped in with the folder: from inside it the shell would be left in
    the old one, so (as ``run``) the current folder is refused, nothing written."""
    d = _copy(small_run[0], tmp_path)
    r = rrr_pin("track", ".", "--tau-max", "9", "--substeps", "1", cwd=d)
    assert r.returncode == 7
    assert "is the current folder" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert sorted(p.name for p in d.iterdir()) == ["summary.json", "trajectory.csv"]


# ------------------------------------------------------------------ case 13: gains


def test_rk4_real_limit():
    # the classical value of RK4's stability interval on the real axis, [-2.7853, 0]
    assert RK4_REAL_LIMIT == pytest.approx(-2.785293563405, abs=1e-12)


def _rk4_linear_growth(kp: float, kd: float, h: float, steps: int) -> float:
    """|state| after ``steps`` RK4 steps of e'' + kd e' + kp e = 0 from (1, 0), scaled by
    the largest initial-to-now ratio a stable (|R| <= 1) diagonalisable system allows."""
    A = np.array([[0.0, 1.0], [-kp, -kd]])

    def f(y):
        return A @ y

    y = np.array([1.0, 0.0])
    for _ in range(steps):
        k1 = f(y)
        k2 = f(y + 0.5 * h * k1)
        k3 = f(y + 0.5 * h * k2)
        k4 = f(y + h * k3)
        y = y + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return float(np.linalg.norm(y))


@pytest.mark.parametrize("kd", [0.0, DEFAULT_KD, 1000.0, 3000.0])
def test_stable_kp_range_is_where_rk4_stays_bounded(kd):
    """Just inside the range RK4 keeps the error bounded; 1 % past it the error grows
    by orders of magnitude over 5000 steps (|R| - 1 ~ 1e-3 per step)."""
    h = 0.005 / 8
    rng = stable_kp_range(kd, h)
    assert rng is not None
    lo, hi = rng
    assert gains_stable(hi * (1 - 1e-6), kd, h) and not gains_stable(hi * 1.01, kd, h)
    # bounded: the mode's amplitude never exceeds its start by more than the
    # eigenvector conditioning (well below 1e3 here)
    assert _rk4_linear_growth(hi * 0.999, kd, h, 5000) < 1e3
    assert _rk4_linear_growth(hi * 1.01, kd, h, 5000) > 1e6
    if kd == 0.0:
        # undamped: the imaginary-axis limit of RK4, omega h <= 2 sqrt(2)
        assert math.sqrt(hi) * h == pytest.approx(2.0 * math.sqrt(2.0), rel=1e-9)
    if kd == DEFAULT_KD:
        assert hi == pytest.approx(2.0875e7, rel=1e-4)  # the figure documented


def test_default_gains_are_stable_far_inside():
    h = 0.005 / 8
    assert gains_stable(DEFAULT_KP, DEFAULT_KD, h)
    assert DEFAULT_KP < 1e-3 * stable_kp_range(DEFAULT_KD, h)[1]


def test_unstable_gains_are_refused_naming_the_flag_and_the_range():
    with pytest.raises(ConfigError) as e:
        check_gains(TrackingParams(tau_max=5.0, kp=1e8), dt=0.005)
    msg = str(e.value)
    assert msg.startswith("--kp: 1e+08 1/s^2") and "[0, 2.088e+07] 1/s^2" in msg
    assert "--substeps 18 or more" in msg
    assert gains_stable(1e8, DEFAULT_KD, 0.005 / 18)
    assert not gains_stable(1e8, DEFAULT_KD, 0.005 / 17)
    with pytest.raises(ConfigError) as e:
        check_gains(TrackingParams(tau_max=5.0, kp=0.0, kd=1e5), dt=0.005)
    assert str(e.value).startswith("--kd: 100000 1/s")


@pytest.mark.slow
@pytest.mark.parametrize(
    "args, message",
    [
        (["--kp", "1e8"], "--kp: 1e+08 1/s^2 (with --kd 125.664 1/s) makes the closed-loop"),
        (["--kp", "1e300"], "error: --kp: 1e+300 1/s^2 is out of range: must be at most"),
        (["--kd", "1e5"], "--kd: 100000 1/s makes the closed-loop simulation unstable"),
        (["--tau-max", "inf"], "error: --tau-max: must be a finite number > 0, got inf"),
        (["--f-max", "-1"], "error: --f-max: must be a finite number > 0, got -1.0"),
        (["--substeps", "1000"], "error: --substeps: 1000 is out of range: must be at most 64"),
    ],
)
def test_track_gains_and_ratings_refused_in_one_line(small_run, tmp_path, args, message):
    d = _copy(small_run[0], tmp_path)
    argv = ["track", str(d), "--tau-max", "9", "--substeps", "1", *args]
    r = rrr_pin(*argv)
    assert r.returncode == 2, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert message in r.stderr, r.stderr
    assert "Traceback" not in r.stderr and "Warning" not in r.stderr
    assert sorted(p.name for p in d.iterdir()) == ["summary.json", "trajectory.csv"]


@pytest.mark.slow
def test_large_stable_gain_gives_finite_results(small_run, tmp_path):
    """kp at 90 % of its stable bound (dt = 0.02 s, 1 substep: 1.1e4 1/s^2 with the
    default kd) runs and gives finite numbers."""
    d = _copy(small_run[0], tmp_path)
    kp = 0.9 * stable_kp_range(DEFAULT_KD, DT)[1]
    r = rrr_pin(
        "track", str(d), "--tau-max", "9", "--substeps", "1", "--kp", repr(kp), "--no-figure"
    )
    assert r.returncode == 0, r.stderr
    js = json.loads((d / "tracking.json").read_text())
    for block in ("with_masses", "baseline"):
        assert math.isfinite(js[block]["max_path_error_m"])
    rows = list(csv.reader((d / "tracking.csv").open()))
    assert all(math.isfinite(float(v)) for row in rows[1:] for v in row)


# ------------------------------------------------------------------ case 17: ms = 0


@pytest.mark.slow
def test_validate_a_bare_run_is_a_usage_error_naming_ms(tmp_path):
    d = tmp_path / "bare"
    cfg = tmp_path / "bare.toml"
    cfg.write_text("[robot]\nms = 0.0\n[trajectory]\ndt = 0.02\n")
    r = rrr_pin("run", "--config", str(cfg), "--out", str(d), "--no-figures")
    assert r.returncode == 0, r.stderr
    r = rrr_pin("validate", str(d), "--engine", "pinocchio")
    assert r.returncode == 2
    line = r.stderr.strip()
    assert len(line.splitlines()) == 1
    assert line.startswith("rrr-pin validate: error: robot.ms: ") and "ms = 0.0 kg" in line
    assert sorted(p.name for p in d.iterdir()) == ["summary.json", "trajectory.csv"]


# ------------------------------------------------------------------ case 18: empty paths


@pytest.mark.slow
@pytest.mark.parametrize(
    "argv, flag",
    [
        (["track", "", "--tau-max", "3"], "run_dir"),
        (["track", "RUN", "--tau-max", "3", "--config", ""], "--config"),
        (["validate", ""], "run_dir"),
        (["validate", "RUN", "--config", ""], "--config"),
    ],
)
def test_empty_path_arguments_are_usage_errors(small_run, tmp_path, argv, flag):
    d = _copy(small_run[0], tmp_path)
    argv = [str(d) if a == "RUN" else a for a in argv]
    r = rrr_pin(*argv, cwd=d)
    assert r.returncode == 2
    cmd = argv[0]
    assert r.stderr == (
        f"rrr-pin {cmd}: error: argument {flag}: must not be empty (see rrr-pin {cmd} --help)\n"
    )
    assert sorted(p.name for p in d.iterdir()) == ["summary.json", "trajectory.csv"]


# ------------------------------------------------------------------ case 21: source changed


@pytest.mark.slow
def test_a_changed_motion_file_is_an_input_error_for_both(tmp_path):
    motion = tmp_path / "m.csv"
    shutil.copy(REPO / "examples" / "turning_motion.csv", motion)
    d = tmp_path / "run"
    r = rrr_pin("run", "--motion", str(motion), "--out", str(d), "--no-figures")
    assert r.returncode == 0, r.stderr
    rows = list(csv.reader(motion.open()))
    rows[5][1] = repr(float(rows[5][1]) + 1e-4)  # one coordinate moved by 0.1 mm
    with motion.open("w", newline="") as fh:
        csv.writer(fh, lineterminator="\n").writerows(rows)
    for argv in (
        ["validate", str(d), "--engine", "pinocchio"],
        ["track", str(d), "--tau-max", "50", "--substeps", "1", "--no-figure"],
    ):
        r = rrr_pin(*argv)
        assert r.returncode == 6, r.stderr
        line = r.stderr.strip()
        assert len(line.splitlines()) == 1
        assert f"{motion}: the motion file changed since the run (SHA-256 " in line, line
        assert sorted(p.name for p in d.iterdir()) == ["summary.json", "trajectory.csv"]
