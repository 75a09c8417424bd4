"""The studies on the five-bar (``rrr-pin study torque-limit`` and ``study tracking``
with ``--config`` naming ``[robot] kind = "five_bar"``): two actuators, so two peak
columns per case, and the numbers those of the runs they are made of; and the tracking
study of a URDF robot (``kind = "urdf"``) on its own replay trees."""

from __future__ import annotations

import csv
import math
import subprocess
import sys
from pathlib import Path

import pytest

from rrr_pin.params import load_config
from rrr_pin.run import run
from rrr_pin.studies.torque_limit import case_config

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
EXE = str(Path(sys.executable).with_name("rrr-pin"))
#: Bound on one study [s] (about 5 s idle each).
TIMEOUT_S = 600
#: The five-bar's default configuration at dt = 0.01 s (test speed only: the default
#: is 0.005 s).
CONFIG = '[robot]\nkind = "five_bar"\n[trajectory]\ndt = 0.01\n'


def _study(tmp_path: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [EXE, "study", *args],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=TIMEOUT_S,
    )


def _rows(path: Path):
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def _assert_peaks_are_the_runs(peaks, base) -> None:
    """Each row of a two-actuator robot's peaks.csv against separate runs of its speed:
    the steps, and per case each actuator's peak (per-step and global: the larger of the
    rows' and the just-before-rows' values) to 1e-12 relative, the case's peak their
    maximum, no error."""
    for row in peaks:
        v = float(row["speed"])
        qp = run(case_config(base, "qp", v)).summary
        glob = run(case_config(base, "global", v)).summary
        assert int(row["steps"]) == qp["steps"]
        for case, summary, key in (
            ("bare", qp, "peak_taubar"),
            ("per_step", qp, "peak_tau"),
            ("global", glob, "peak_tau"),
        ):
            want = summary[key]
            if case != "bare":  # each row's acceleration acts until the next row
                before = summary["peak_tau_before_rows"]
                want = [max(a, b) for a, b in zip(want, before, strict=True)]
            got = [float(row[f"{case}_peak{i}"]) for i in (1, 2)]  # two actuators
            assert got == pytest.approx(want, rel=1e-12), (case, v)
            assert float(row[f"{case}_peak"]) == max(got)
            assert row[f"{case}_error"] == ""


@pytest.mark.slow
def test_torque_limit_study_of_the_five_bar(tmp_path):
    """Per case the peak over the two actuators and each one's, equal to those of the
    runs of the same configuration made here (the same deterministic runs, written with
    Python's repr: equal to 1e-12 relative, the round-off of a BLAS that may sum in
    another order), and the grid's speeds inverted from them."""
    (tmp_path / "fb.toml").write_text(CONFIG)
    proc = _study(
        tmp_path,
        "torque-limit",
        *("--config", "fb.toml", "--speeds", "0.1,0.3,0.1", "--tau-max", "8,12"),
        *("--refine", "0", "--out", "tl", "--no-figure"),
    )
    assert proc.returncode == 0, proc.stderr
    peaks = _rows(tmp_path / "tl" / "peaks.csv")
    head = list(peaks[0])
    for case in ("bare", "per_step", "global"):
        assert [c for c in head if c.startswith(f"{case}_peak")] == [
            f"{case}_peak",
            f"{case}_peak1",
            f"{case}_peak2",
        ]
    base = load_config(tmp_path / "fb.toml")
    assert [float(r["speed"]) for r in peaks] == [0.1, 0.2, 0.3]
    _assert_peaks_are_the_runs(peaks, base)
    speeds = _rows(tmp_path / "tl" / "speeds.csv")
    assert [float(r["tau_max"]) for r in speeds] == [8.0, 12.0]
    for r in speeds:
        tau_max = float(r["tau_max"])
        for case in ("bare", "per_step", "global"):
            ok = [float(p[f"{case}_peak"]) <= tau_max for p in peaks]
            n_ok = ok.index(False) if False in ok else len(ok)
            want = float(peaks[n_ok - 1]["speed"]) if n_ok else math.nan
            got = float(r[f"{case}_v_grid"]) if r[f"{case}_v_grid"] else math.nan
            assert got == want or (math.isnan(got) and math.isnan(want)), (case, tau_max)
    # the global peak plan beats the per-step plan at every speed of this grid
    assert all(float(p["global_peak"]) < float(p["per_step_peak"]) for p in peaks)


@pytest.mark.slow
def test_torque_limit_study_of_a_urdf_five_bar(tmp_path):
    """The hand-written pen plotter (``kind = "urdf"``): one peak column per motor, and
    per case the peaks of the runs of the same configuration made here (the same
    deterministic runs, written with Python's repr: 1e-12 relative)."""
    config = EXAMPLES / "user_five_bar.toml"
    proc = _study(
        tmp_path,
        "torque-limit",
        *("--config", str(config), "--speeds", "0.1,0.2,0.1", "--tau-max", "6"),
        *("--refine", "0", "--out", "tl", "--no-figure"),
    )
    assert proc.returncode == 0, proc.stderr
    peaks = _rows(tmp_path / "tl" / "peaks.csv")
    assert [c for c in peaks[0] if c.startswith("global_peak")] == [
        "global_peak",
        "global_peak1",
        "global_peak2",
    ]
    base = load_config(config)
    _assert_peaks_are_the_runs(peaks, base)


@pytest.mark.slow
def test_tracking_study_of_the_five_bar(tmp_path):
    """Unlimited motors track every plan to 1e-6 m (the issue's bound; ~1e-10 m
    measured); at 8 N m the per-step plan (peak 11.6 N m at 0.2 m/s) saturates and the
    bare five-bar (peak 5.9 N m) does not. The row peaks are the runs'."""
    (tmp_path / "fb.toml").write_text(CONFIG)
    proc = _study(
        tmp_path,
        "tracking",
        *("--config", "fb.toml", "--speeds", "0.1,0.2,0.1", "--tau-max", "8,1e9"),
        *("--substeps", "2", "--out", "tr", "--no-figure"),
    )
    assert proc.returncode == 0, proc.stderr
    rows = _rows(tmp_path / "tr" / "tracking_study.csv")
    assert [(float(r["speed"]), float(r["tau_max"])) for r in rows] == [
        (0.1, 8.0),
        (0.2, 8.0),
        (0.1, 1e9),
        (0.2, 1e9),
    ]
    base = load_config(tmp_path / "fb.toml")
    for r in rows:
        v = float(r["speed"])
        qp = run(case_config(base, "qp", v)).summary
        glob = run(case_config(base, "global", v)).summary
        assert float(r["bare_row_peak_Nm"]) == pytest.approx(max(qp["peak_taubar"]), rel=1e-12)
        assert float(r["per_step_row_peak_Nm"]) == pytest.approx(max(qp["peak_tau"]), rel=1e-12)
        assert float(r["global_row_peak_Nm"]) == pytest.approx(max(glob["peak_tau"]), rel=1e-12)
        for case in ("bare", "per_step", "global"):
            assert r[f"{case}_error"] == ""
            if float(r["tau_max"]) == 1e9:
                assert float(r[f"{case}_saturated_fraction"]) == 0.0
                assert float(r[f"{case}_max_path_error_m"]) <= 1e-6
    limited = rows[1]  # 0.2 m/s at 8 N m
    assert float(limited["per_step_saturated_fraction"]) > 0.1
    assert float(limited["per_step_max_path_error_m"]) > 1e-3
    assert float(limited["bare_saturated_fraction"]) == 0.0
    lim = _rows(tmp_path / "tr" / "tracking_limits.csv")
    assert [(r["bare_v_below"], r["per_step_v_below"]) for r in lim] == [
        ("0.2", "0.1"),
        ("0.2", "0.2"),
    ]


@pytest.mark.slow
def test_tracking_study_of_a_urdf_five_bar(tmp_path):
    """The hand-written pen plotter (``kind = "urdf"``, examples/user_five_bar.toml) is
    tracked on its own replay trees: at 20 N m no row saturates, so each plan's
    feedforward on the model it was planned with follows the path to the integrator's
    error (measured 2.0e-10 m with 4 RK4 substeps; 1e-8 m bounds it, 1 mm is the study's
    threshold), and each plan's row peak is that of the run of the same configuration
    (the same deterministic run, written with Python's repr: 1e-12 relative)."""
    proc = _study(
        tmp_path,
        "tracking",
        *("--config", str(EXAMPLES / "user_five_bar.toml"), "--speeds", "0.2,0.2,0.1"),
        *("--tau-max", "20", "--out", "s", "--no-figure"),
    )
    assert proc.returncode == 0, proc.stderr
    (row,) = _rows(tmp_path / "s" / "tracking_study.csv")
    for case in ("bare", "per_step", "global"):
        assert float(row[f"{case}_max_path_error_m"]) < 1e-8, case
        assert float(row[f"{case}_saturated_fraction"]) == 0.0, case
    ran = run(load_config(EXAMPLES / "user_five_bar.toml"))
    assert math.isclose(float(row["bare_row_peak_Nm"]), max(ran.report.peak_taubar), rel_tol=1e-12)
    assert math.isclose(float(row["per_step_row_peak_Nm"]), max(ran.report.peak_tau), rel_tol=1e-12)
