"""``rrr-pin sweep`` for every robot kind: the five-bar's and a ``urdf`` robot's sweep.csv
(per-actuator columns by the base robot's actuator count), their run folders, the heat
map, and the refusals (a grid over the kind, an earlier table of another robot). The
3-RRR's sweep is tests/test_sweep.py and tests/test_sweep_table.py, unchanged."""

from __future__ import annotations

import csv
import math
import subprocess
import sys
from pathlib import Path

import pytest

distributed = pytest.importorskip("distributed")

from rrr_pin import sweep as sw  # noqa: E402
from rrr_pin.errors import ConfigError, InputFileError  # noqa: E402
from rrr_pin.params import config_from_dict  # noqa: E402
from rrr_pin.robots.three_rrr.model import urdf_string  # noqa: E402
from rrr_pin.run import run  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "examples" / "generic_3rrr.toml"
#: Bound on one console-script call [s] (a sweep of two short cases takes about 4 s on
#: the shared machine, mostly imports and the local cluster's start).
TIMEOUT_S = 300
#: A five-bar sweep over the weight of the per-step objective (qp, 0.02 s steps).
FIVE_BAR_SPEC = """
[base.robot]
kind = "five_bar"
[base.trajectory]
dt = 0.02
[base.redundancy]
method = "qp"
[grid]
"redundancy.lambda" = [0.0, 0.5]
"""
FIVE_BAR_METRICS = [
    "peak_tau1",
    "peak_tau2",
    "rms_tau1",
    "rms_tau2",
    "peak_taubar1",
    "peak_taubar2",
    "limit_active_fraction",
    "wall_time_s",
]


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    exe = str(Path(sys.executable).with_name("rrr-pin"))
    return subprocess.run([exe, *args], capture_output=True, text=True, cwd=cwd, timeout=TIMEOUT_S)


def _rows(path: Path):
    with path.open(newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        return list(reader.fieldnames or []), list(reader)


def _assert_rows_are_direct_runs(spec_path: Path, rows, actuated: int) -> None:
    """Each ok row's metrics equal a direct run() of its case's configuration, bit for
    bit: the cell is the float in round-trip form and the run is deterministic."""
    cases = sw.load_spec(spec_path).cases()
    assert [r["case"] for r in rows] == [c.case_id for c in cases]
    for case, row in zip(cases, rows, strict=True):
        assert row["status"] == "ok", row["status"]
        report = run(config_from_dict(case.config)).report
        for i in range(actuated):
            assert float(row[f"peak_tau{i + 1}"]) == float(report.peak_tau[i])
            assert float(row[f"rms_tau{i + 1}"]) == float(report.rms_tau[i])
            assert float(row[f"peak_taubar{i + 1}"]) == float(report.peak_taubar[i])
        assert float(row["limit_active_fraction"]) == float(report.limit_active_fraction)


@pytest.mark.slow
def test_a_five_bar_sweep_end_to_end(tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text(FIVE_BAR_SPEC, encoding="utf-8")
    r = _cli("sweep", "spec.toml", "--out", "out", "--workers", "1", "--save-runs", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "2 cases: 2 run, 0 kept" in r.stdout
    head, rows = _rows(tmp_path / "out" / "sweep.csv")
    assert head == ["case", "redundancy.lambda", "status", *FIVE_BAR_METRICS, "inputs_sha256"]
    assert [row["redundancy.lambda"] for row in rows] == ["0.0", "0.5"]
    _assert_rows_are_direct_runs(spec, rows, 2)
    # the weight changes the plan: the two rows are not one run twice
    assert rows[0]["peak_tau1"] != rows[1]["peak_tau1"]
    # each case's run folder has the five-bar's own table, as rrr-pin run writes it
    order = list(config_from_dict({"robot": {"kind": "five_bar"}}).mechanism.result_columns())
    for row in rows:
        run_head, _ = _rows(tmp_path / "out" / "runs" / row["case"] / "trajectory.csv")
        assert run_head == order
    # resumed: nothing to do, the table kept byte for byte
    before = (tmp_path / "out" / "sweep.csv").read_bytes()
    r = _cli("sweep", "spec.toml", "--out", "out", "--workers", "1", "--save-runs", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "0 run, 2 kept" in r.stdout
    assert (tmp_path / "out" / "sweep.csv").read_bytes() == before
    # a 3-RRR sweep into the five-bar's folder: another robot's table, refused (exit 6)
    # before any case runs, the table untouched
    other = tmp_path / "rrr.toml"
    other.write_text('[base.trajectory]\ndt = 0.02\n[grid]\n"robot.ms" = [1.5]\n')
    r = _cli("sweep", "rrr.toml", "--out", "out", "--workers", "1", cwd=tmp_path)
    assert r.returncode == 6, r.stderr
    line = r.stderr.strip()
    assert "\n" not in line
    assert line.endswith(
        "out/sweep.csv, column 'peak_tau2': the columns of a robot with 2 actuators, this "
        "sweep's robot has 3 (peak_tau1..peak_tau3): an earlier sweep of another robot; "
        "delete the file or choose another --out"
    ), line
    assert (tmp_path / "out" / "sweep.csv").read_bytes() == before


@pytest.mark.slow
def test_a_urdf_sweep_with_its_urdf_relative_to_the_spec(tmp_path):
    # the example's robot table, its URDF named relative to the spec in specs/
    (tmp_path / "rrr_paper.urdf").write_text(urdf_string(), encoding="utf-8")
    table = EXAMPLE.read_text(encoding="utf-8").replace("[robot]", "[base.robot]")
    table = table.replace('"../models/urdf/rrr_paper.urdf"', '"../rrr_paper.urdf"')
    (tmp_path / "specs").mkdir()
    spec = tmp_path / "specs" / "sweep.toml"
    spec.write_text(
        table + '[base.trajectory]\ndt = 0.02\n[grid]\n"redundancy.lambda" = [0.0, 0.5]\n',
        encoding="utf-8",
    )
    r = _cli(
        "sweep", "specs/sweep.toml", "--out", "out", "--workers", "1", "--save-runs", cwd=tmp_path
    )
    assert r.returncode == 0, r.stderr
    head, rows = _rows(tmp_path / "out" / "sweep.csv")
    # three actuators: the 3-RRR's columns
    assert head == ["case", "redundancy.lambda", "status", *sw.METRIC_COLUMNS, "inputs_sha256"]
    _assert_rows_are_direct_runs(spec, rows, 3)
    cfg = config_from_dict(sw.load_spec(spec).cases()[0].config)
    assert cfg.to_dict()["robot"]["urdf"] == str((tmp_path / "rrr_paper.urdf").resolve())
    order = list(cfg.mechanism.result_columns())
    assert "q_platform_joint_phi" in order
    for row in rows:
        run_head, _ = _rows(tmp_path / "out" / "runs" / row["case"] / "trajectory.csv")
        assert run_head == order


def test_a_grid_over_the_robot_kind_is_refused(tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text('[grid]\n"robot.kind" = ["3rrr", "five_bar"]\n', encoding="utf-8")
    with pytest.raises(ConfigError) as e:
        sw.load_spec(spec)
    assert str(e.value) == (
        f"{spec}: grid.robot.kind: a sweep's cases share one robot kind (sweep.csv has its "
        "actuators' columns): set [base.robot] kind = '3rrr' and sweep its other keys, one "
        "sweep per kind"
    )
    assert e.value.exit_code == 2


def test_a_case_of_another_actuator_count_is_refused_naming_grid():
    # a spec whose base claims two actuators: its 3-RRR case has three (the guard that
    # refuses a grid changing a urdf robot's actuated joints)
    base = sw.spec_from_dict({"grid": {"robot.ms": [1.5]}})
    assert (base.kind, base.actuated) == ("3rrr", 3)
    spec = sw.SweepSpec(base=base.base, grid=base.grid, kind="3rrr", actuated=2)
    with pytest.raises(ConfigError) as e:
        spec.cases()
    assert e.value.key == "grid"
    assert str(e.value) == (
        "grid: case 1 (robot.ms=1.5) is a '3rrr' robot with 3 actuators, the base a '3rrr' "
        "with 2: a sweep's cases share its robot's sweep.csv columns"
    )


@pytest.mark.slow  # matplotlib's import and the PNG: about 1 s
def test_five_bar_cases_in_process_and_the_heat_map(tmp_path):
    spec = sw.spec_from_dict(
        {
            "base": {"robot": {"kind": "five_bar"}, "trajectory": {"dt": 0.02}},
            "grid": {"redundancy.lambda": [0.0, 0.5], "robot.ms": [1.5, 3.0]},
        }
    )
    assert (spec.kind, spec.actuated) == ("five_bar", 2)
    assert sw.header(spec)[4:-1] == FIVE_BAR_METRICS
    cases = spec.cases()
    rows = [sw.case_row(spec, c, sw.run_case(c.config).row) for c in cases]
    table = sw.heatmap_table(spec, cases, rows, ("redundancy.lambda", "robot.ms"))
    for case, row in zip(cases, rows, strict=True):
        rep = run(config_from_dict(case.config)).report
        ratio = max(rep.peak_tau) / max(rep.peak_taubar)
        # the same floats divided the same way: exact; one case per cell, mean of one
        assert sw.torque_ratio(row, 2) == ratio
        assert table[case.indices] == ratio
    # a three-actuator reading of a two-actuator row has no peak_tau3: NaN, not a guess
    assert math.isnan(sw.torque_ratio(rows[0]))
    png = sw.write_heatmap(spec, cases, rows, tmp_path / "h.png", ("redundancy.lambda", "robot.ms"))
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_case_its_robot_refuses_fails_its_case_alone():
    res = sw.run_case(
        {
            "robot": {"kind": "five_bar"},
            "trajectory": {"dt": 0.02},
            "redundancy": {"stroke": 1.5},
        }
    )
    assert res.row["status"] == (
        "redundancy.stroke: must be at most the track's half-length robot.l2 = 1.0 m, got 1.5"
    )
    assert all(res.row[c] is None for c in FIVE_BAR_METRICS)


@pytest.mark.parametrize(
    "write, actuated, column",
    [
        (sw.METRIC_COLUMNS, 2, "peak_tau3"),  # a 3-RRR's table read by a five-bar sweep
        (tuple(FIVE_BAR_METRICS), 3, "peak_tau2"),  # the reverse: its last actuator's
    ],
)
def test_an_earlier_table_of_another_robot_is_refused(tmp_path, write, actuated, column):
    path = tmp_path / "sweep.csv"
    path.write_text(",".join(["case", "status", *write, "inputs_sha256"]) + "\n")
    with pytest.raises(InputFileError) as e:
        sw.read_sweep_csv(path, actuated)
    assert e.value.column == column and e.value.exit_code == 6
    assert f"this sweep's robot has {actuated} (peak_tau1..peak_tau{actuated})" in str(e.value)
    # its own robot reads it
    assert sw.read_sweep_csv(path, 5 - actuated) == {}
