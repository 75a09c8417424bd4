"""``rrr-pin validate`` on the five-bar (issue 33): every column of its table recomputed,
the plan replayed through Pinocchio's forward dynamics of its URDF (one loop closure)
and through MuJoCo's of its MJCF, validation.json written and passing; a tampered cell
fails with status 9 naming the column; the 3-RRR's validate is tests/test_validation.py's.
"""

from __future__ import annotations

import csv
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rrr_pin.params import config_from_dict
from rrr_pin.robots.five_bar import FiveBar
from rrr_pin.run import run
from rrr_pin.simulation import PlannedMotion, pointwise_check, simulate_pinocchio
from rrr_pin.validation import ANGLE_TOLERANCE, EFFORT_RTOL, check_columns, recomputed_columns

EXE = str(Path(sys.executable).with_name("rrr-pin"))
EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "five_bar.toml"
#: Bound on one console-script call [s] (a run and its validate take about 10 s idle).
TIMEOUT_S = 600
#: The five-bar's recomputed columns: every column derived from the row's state.
CHECKED = [
    "theta1", "theta2", "beta1", "beta2", "taubar1", "taubar2", "tau1", "tau2", "f1", "f2"
]  # fmt: skip


def rrr_pin(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([EXE, *args], capture_output=True, text=True, timeout=TIMEOUT_S)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The five-bar's qp run and its global peak run, written by ``rrr-pin run``."""
    base = tmp_path_factory.mktemp("five_bar")
    out = {}
    for name, extra in (("qp", ()), ("peak", ("--method", "global", "--objective", "peak"))):
        d = base / name
        r = rrr_pin("run", "--config", str(EXAMPLE), "--no-figures", "--out", str(d), *extra)
        assert r.returncode == 0, r.stderr
        out[name] = d
    return out


def _judged(report: dict) -> None:
    """A passing validation.json of the five-bar: every column, both engines."""
    assert report["passed"] is True and report["failures"] == []
    cols = report["columns"]
    assert cols["passed"] is True and cols["checked"] == CHECKED
    assert sorted(cols["max_error"]) == sorted(CHECKED)
    for c in CHECKED:
        assert cols["max_error"][c] <= cols["tolerance"][c]
    for engine in ("pinocchio", "mujoco"):
        assert report[engine]["passed"] is True
        # the end point has no orientation: null, not a number that could not fail
        assert report[engine]["max_orientation_error_rad"] is None
    assert report["pointwise"]["max_acceleration_error"] <= report["pointwise"]["tolerance"]
    pin = report["pinocchio"]
    # measured on the default square: 6.3e-13 m (qp); 1e-6 m is the 3-RRR's tolerance
    assert pin["max_position_error_m"] <= 1e-6
    # the energy balance: RK4's error on ~1 J, 2.4e-14 J measured
    assert pin["max_energy_balance_error_J"] <= 1e-9


@pytest.mark.slow
@pytest.mark.parametrize("name", ["qp", "peak"])
def test_validate_passes_on_the_five_bar(runs, name):
    d = runs[name]
    r = rrr_pin("validate", str(d))
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().endswith(f"wrote {d / 'validation.json'}")
    report = json.loads((d / "validation.json").read_text())
    _judged(report)
    assert report["mujoco"]["settings"]["mjcf"] == "mechanism 'five_bar''s own (Mechanism.mjcf)"


@pytest.mark.slow
def test_a_tampered_tau_cell_fails_naming_the_column(runs, tmp_path):
    d = tmp_path / "T"
    shutil.copytree(runs["qp"], d)
    (d / "validation.json").unlink(missing_ok=True)
    p = d / "trajectory.csv"
    with p.open(newline="") as fh:
        table = list(csv.reader(fh))
    j = table[0].index("tau2")
    table[101][j] = repr(float(table[101][j]) + 1e-3)  # row 101, 1e-3 N m
    with p.open("w", newline="") as fh:
        csv.writer(fh, lineterminator="\n").writerows(table)
    r = rrr_pin("validate", str(d), "--engine", "pinocchio")
    assert r.returncode == 9, r.stderr
    line = r.stderr.strip()
    assert "\n" not in line
    assert line.startswith("rrr-pin validate: error: columns: tau2 row 101 (t = 0.5 s) is ")
    assert "the inverse dynamics of the row's state gives" in line
    report = json.loads((d / "validation.json").read_text())  # written before status 9
    assert report["passed"] is False and report["columns"]["passed"] is False
    assert report["columns"]["worst_row"]["tau2"] == 101
    # 1e-3 against a tolerance of 1e-9 times the column's peak (about 11 N m)
    assert report["columns"]["max_error"]["tau2"] == pytest.approx(1e-3, rel=1e-6)
    assert all(report["columns"]["max_error"][c] <= report["columns"]["tolerance"][c]
               for c in CHECKED if c != "tau2")  # fmt: skip


@pytest.mark.slow
def test_the_replay_against_the_plan_from_python():
    """The Pinocchio replay of the default five-bar run from Python: the figures
    validation.json reports, and what they are measured against."""
    cfg = config_from_dict({"robot": {"kind": "five_bar"}})
    cols = run(cfg).columns
    cc = check_columns(cfg, cols)
    assert cc.passed and list(cc.checked) == CHECKED == list(recomputed_columns(FiveBar()))
    # the run wrote what the same polynomials give: round-off only
    assert max(cc.max_error[c] for c in cc.joints) <= ANGLE_TOLERANCE
    plan = PlannedMotion(cfg, cols)
    # the polynomials' efforts drive the URDF's forward dynamics to the planned
    # accelerations: round-off (KKT condition ~1e3 times accelerations of ~10 times eps)
    assert pointwise_check(plan).max_error <= 1e-9
    res = simulate_pinocchio(plan)
    m = res.metrics()
    # measured 6.3e-13 m (RK4 at 8 substeps; the 3-RRR's paper run gives 4.7e-13 m)
    assert m["max_position_error_m"] <= 1e-9
    assert m["max_constraint_violation_m"] <= 1e-12  # measured 1.0e-14 m
    assert m["max_slider_error_m"] <= 1e-9  # measured 9.3e-14 m
    assert res.orientation_error is None and m["max_orientation_error_rad"] is None
    # the task point is Pinocchio's frame on leg 1's chain, not the planner's kinematics:
    # at the first row it sits on the planned end point (the closed-form inverse
    # kinematics placed the tree there) to round-off
    assert np.hypot(*(res.pose[0] - res.pose_planned[0])) <= 1e-12
    assert EFFORT_RTOL == 1e-9  # the tolerance the columns are judged with
