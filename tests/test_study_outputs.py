"""``rrr-pin study``: bounds refused up front, empty --out, failing studies' status, and
output sets that are old-or-new as a whole."""

from __future__ import annotations

import csv
import errno
import io
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from rrr_pin.cli import main
from rrr_pin.errors import ConfigError, OutputError
from rrr_pin.studies import torque_limit as tls
from rrr_pin.studies import tracking as trs
from rrr_pin.studies import write_study_files

EXE = str(Path(sys.executable).with_name("rrr-pin"))


def rrr_pin(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([EXE, *args], capture_output=True, text=True, cwd=cwd, timeout=300)


def last_line(stderr: str) -> str:
    return stderr.strip().splitlines()[-1]


# ------------------------------------------------------------------ bounds (case 11)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("study", "args", "message"),
    [
        (
            "torque-limit",
            ["--speeds", "0.1,0.2,1e-12"],
            "0.1,0.2,1e-12 gives 100,000,000,001 speeds; at most 10,000",
        ),
        (
            "torque-limit",
            ["--tau-max", "1:1e6:1e-6"],
            "1:1e6:1e-6 gives 999,999,000,001 ratings; at most 10,000",
        ),
        ("torque-limit", ["--refine", "100000000"], "must be at most 50 (sane range [0, 50])"),
        ("torque-limit", ["--speeds", "0.1,0.2,1e-300"], "at most 10,000"),
        # the lowest speed's run would have ~1.3e7 rows of the default dt
        ("torque-limit", ["--speeds", "1e-5,0.2,0.05"], "at most 1,000,000 rows"),
        (
            "torque-limit",
            ["--tau-max", "1:5000:1", "--refine", "50"],
            "up to 500,046 runs; at most 100,000",
        ),
        ("tracking", ["--speeds", "0.1,0.2,1e-12", "--out", "o"], "at most 10,000"),
        (
            "tracking",
            ["--speeds", "0.1,0.4,0.001", "--tau-max", "1:200:1", "--out", "o"],
            "= 181,202 runs and simulations; at most 100,000",
        ),
    ],
)
def test_counts_are_bounded_before_anything_runs(tmp_path, study, args, message):
    r = rrr_pin("study", study, *args, cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert message in last_line(r.stderr)
    assert os.listdir(tmp_path) == []


def test_parsers_count_before_they_list():
    with pytest.raises(ValueError, match="gives too many speeds"):
        tls.speed_grid("1e-300,1e300,1e-300")
    assert len(tls.speed_grid("0.1,1.0999,0.0001")) == 10_000  # the bound itself passes
    with pytest.raises(ValueError, match="10,001 ratings; at most 10,000"):
        tls.rating_list(",".join(["1"] * 10_001))
    assert tls.refine_steps("50") == 50
    with pytest.raises(ValueError, match=r"\[0, 50\]"):
        tls.refine_steps("51")
    # the API checks as the command line does
    with pytest.raises(ConfigError, match="--refine"):
        tls.check_counts([0.2], [10.0], 51)
    with pytest.raises(ConfigError, match="--speeds: speed 1e-05 m/s: .*1,000,000 rows"):
        tls.check_speed_rows(tls.Config(), [1e-5, 0.2])
    tls.check_speed_rows(tls.Config(), [1e-9, 0.2])  # below speed's range: the run refuses


# ------------------------------------------------------------------ empty --out (case 18)


@pytest.mark.slow
@pytest.mark.parametrize("study", ["torque-limit", "tracking"])
def test_empty_out_is_a_usage_error(tmp_path, study):
    r = rrr_pin("study", study, "--out", "", cwd=tmp_path)
    assert r.returncode == 2
    assert "argument --out: must not be empty" in last_line(r.stderr)
    assert os.listdir(tmp_path) == []
    # the current folder cannot be replaced as a whole: refused, nothing written
    r = rrr_pin("study", study, "--out", ".", "--speeds", "0.2,0.2,0.1", cwd=tmp_path)
    assert r.returncode == 7 and "current folder" in last_line(r.stderr)
    assert os.listdir(tmp_path) == []


# ------------------------------------------------------------------ status (case 16)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("study", "table"),
    [("torque-limit", "peaks.csv"), ("tracking", "tracking_study.csv")],
)
def test_a_study_whose_every_run_fails_exits_10(tmp_path, study, table):
    # 1.3 and 1.4 m/s: the ramps do not fit the square's sides, at every speed
    args = ["--speeds", "1.3,1.4,0.1", "--tau-max", "10", "--out", "s"]
    r = rrr_pin(
        "study", study, *args, *(["--refine", "0"] if study == "torque-limit" else []), cwd=tmp_path
    )
    assert r.returncode == 10, r.stderr
    assert r.stderr.strip().count("\n") == 0  # one line
    assert "at any of the 2 grid speeds" in r.stderr or "at none of the 2 speeds" in r.stderr
    rows = list(csv.DictReader(io.StringIO((tmp_path / "s" / table).read_text())))
    assert len(rows) == 2 and all("trajectory.side" in row["global_error"] for row in rows)


@pytest.mark.slow
def test_a_study_with_a_failing_speed_but_results_exits_0(tmp_path):
    # 0.2 m/s runs, 1.3 m/s does not: a finding of the study, not a failure
    args = ["--speeds", "0.2,1.3,1.1", "--tau-max", "10", "--refine", "0", "--out", "s"]
    r = rrr_pin("study", "torque-limit", *args, "--no-figure", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert sorted(os.listdir(tmp_path / "s")) == ["peaks.csv", "speeds.csv", "study.json"]


# ------------------------------------------------------------------ atomic sets (case 4)

OLD = {"peaks.csv": "old peaks\n", "speeds.csv": "old speeds\n", "speed_vs_tau_max.png": "old"}
NAMES = tuple(OLD)


def _old_set(out: Path) -> None:
    out.mkdir()
    for name, text in OLD.items():
        (out / name).write_text(text)
    (out / "notes.txt").write_text("mine")  # a user's file


def _contents(folder: Path) -> dict:
    return {p.name: p.read_text() for p in sorted(folder.iterdir())}


def _draw():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(1, 1))
    FigureCanvasAgg(fig)
    return fig


def test_a_new_set_replaces_the_old_one_whole(tmp_path):
    out = tmp_path / "study"
    _old_set(out)
    tables = {"peaks.csv": "new peaks\n", "speeds.csv": "new speeds\n"}
    paths = write_study_files(out, tables, ("speed_vs_tau_max.png", _draw), files=NAMES)
    assert [p.name for p in paths] == ["peaks.csv", "speeds.csv", "speed_vs_tau_max.png"]
    got = {p.name: p.read_bytes() for p in out.iterdir()}
    assert got["peaks.csv"] == b"new peaks\n" and got["notes.txt"] == b"mine"
    assert got["speed_vs_tau_max.png"][:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(os.listdir(tmp_path)) == ["study"]  # no build folder left
    # no figure this time: the earlier one goes with its set, the user's file stays
    write_study_files(out, tables, None, files=NAMES)
    assert sorted(os.listdir(out)) == ["notes.txt", "peaks.csv", "speeds.csv"]


@pytest.mark.parametrize("fail_at", ["second table", "figure"])
def test_a_failure_halfway_leaves_the_earlier_set_intact(tmp_path, monkeypatch, fail_at):
    out = tmp_path / "study"
    _old_set(out)
    before = _contents(out)
    real_write_text = Path.write_text

    def full_disk(self, *args, **kwargs):
        if fail_at == "second table" and self.name == "speeds.csv":
            real_write_text(self, "half")  # a partial file, then the disk is full
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_write_text(self, *args, **kwargs)

    def full_disk_png(fig, path, dpi=None):
        Path(path).write_bytes(b"\x89PNG half")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(Path, "write_text", full_disk)
    monkeypatch.setattr("rrr_pin.figures.save_png", full_disk_png)
    tables = {"peaks.csv": "new peaks\n", "speeds.csv": "new speeds\n"}
    with pytest.raises(OutputError, match="No space left on device"):
        write_study_files(out, tables, ("speed_vs_tau_max.png", _draw), files=NAMES)
    monkeypatch.undo()
    assert _contents(out) == before
    assert sorted(os.listdir(tmp_path)) == ["study"]


def test_a_failure_writing_a_new_folder_leaves_nothing(tmp_path, monkeypatch):
    def full_disk_png(fig, path, dpi=None):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr("rrr_pin.figures.save_png", full_disk_png)
    with pytest.raises(OutputError):
        write_study_files(tmp_path / "a" / "b", {"peaks.csv": "x"}, ("speed_vs_tau_max.png", _draw))
    assert os.listdir(tmp_path) == []  # the parents it made are gone too


@pytest.mark.slow
def test_the_command_on_a_full_disk_keeps_the_earlier_set(tmp_path, monkeypatch, capsys):
    """Case 4 through the command (in-process: the fault is a patched writer)."""
    out = tmp_path / "study"
    argv = ["study", "torque-limit", "--speeds", "0.2,0.2,0.1", "--tau-max", "10"]
    argv += ["--refine", "0", "--out", str(out)]
    assert main(argv) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert sorted(before) == ["peaks.csv", "speed_vs_tau_max.png", "speeds.csv", "study.json"]

    def full_disk_png(fig, path, dpi=None):
        Path(path).write_bytes(b"\x89PNG half")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr("rrr_pin.figures.save_png", full_disk_png)
    capsys.readouterr()
    assert main([*argv, "--tau-max", "12"]) == 7
    assert "No space left on device" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(os.listdir(tmp_path)) == ["study"]
    monkeypatch.undo()
    # --no-figure: the new tables, and no figure of the earlier call
    assert main([*argv, "--tau-max", "12", "--no-figure"]) == 0
    assert sorted(os.listdir(out)) == ["peaks.csv", "speeds.csv", "study.json"]
    assert json.loads((out / "study.json").read_text())["options"]["tau_max"] == [12.0]
    assert b"12" in (out / "speeds.csv").read_bytes().splitlines()[1]


def test_tracking_outputs_name_their_figure():
    # --no-figure of the tracking study removes tracking_study.png like torque-limit's PNG
    assert trs.FIGURE_NAME == "tracking_study.png"
    assert tls.FIGURE_NAME == "speed_vs_tau_max.png"


def test_the_command_line_bounds_refine_as_the_study_does():
    from rrr_pin.cli import OPTION_BOUNDS

    bound = OPTION_BOUNDS[("study torque-limit", "--refine")]
    assert (bound.lo, bound.hi) == (0, tls.MAX_REFINE)
