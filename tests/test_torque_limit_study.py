"""rrr_pin.studies.torque_limit (``rrr-pin study torque-limit``): the inversion logic on
synthetic tables, and a tiny study."""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math

import numpy as np
import pytest

from rrr_pin.cli import main
from rrr_pin.errors import SolverError
from rrr_pin.params import Config
from rrr_pin.run import run
from rrr_pin.studies import torque_limit as tls
from rrr_pin.studies import torque_limit_cases

# Every test here plans whole runs per speed and rating: the full tier only.
pytestmark = pytest.mark.slow

#: dt = 0.01 s halves the rows of a run (speed of the test only; the study's contract is
#: the default dt).
FAST = dataclasses.replace(Config(), trajectory=dataclasses.replace(Config().trajectory, dt=0.01))


def _outcomes(peaks):
    """Synthetic outcomes: NaN peak = a failed run."""
    return [
        tls.Outcome(
            p,
            (p, p, p),
            "" if math.isfinite(p) else "SolverError: synthetic",
            math.nan,
            math.nan,
            {},
        )
        for p in peaks
    ]


def _no_call(v):
    raise AssertionError(f"bisection evaluated {v} without a bracket")


# ------------------------------------------------------------------ pure inversion logic
# The comparisons peak <= tau_max are exact by definition (no tolerance), and the
# synthetic speeds are returned as given, so these assertions are exact equalities.

SPEEDS = [0.1, 0.2, 0.3, 0.4, 0.5]


def test_monotone_table():
    peaks = [1.0, 2.0, 3.0, 4.0, 5.0]
    assert tls.max_feasible_index(peaks, 3.5) == 2
    assert tls.max_feasible_index(peaks, 3.0) == 2  # equality passes
    assert tls.max_feasible_index(peaks, 0.5) == -1
    assert tls.max_feasible_index(peaks, 10.0) == 4
    inv = tls.invert(SPEEDS, _outcomes(peaks), 3.5)
    assert (inv.v_grid, inv.v_refined, inv.bound, inv.v_fail) == (0.3, 0.3, "", 0.4)
    assert inv.fail_reason == "peak 4 > 3.5 N m"
    top = tls.invert(SPEEDS, _outcomes(peaks), 10.0, refine=3, peak_at=_no_call)
    assert (top.v_grid, top.v_refined, top.bound) == (0.5, 0.5, "grid_max")
    assert math.isnan(top.v_fail)


def test_non_monotone_table_stops_at_first_failure():
    # 0.4 and 0.5 pass tau_max = 4 again, but 0.2 fails: the answer is 0.1, not 0.5.
    peaks = [1.0, 5.0, 4.5, 2.0, 3.0]
    assert tls.max_feasible_index(peaks, 4.0) == 0
    inv = tls.invert(SPEEDS, _outcomes(peaks), 4.0)
    assert (inv.v_grid, inv.v_fail) == (0.1, 0.2)
    # a failed run in the middle counts as infeasible, whatever the peaks above it
    peaks_nan = [1.0, 2.0, math.nan, 1.0, 1.0]
    inv = tls.invert(SPEEDS, _outcomes(peaks_nan), 100.0)
    assert (inv.v_grid, inv.v_fail, inv.fail_reason) == (0.2, 0.3, "SolverError: synthetic")


def test_all_infeasible_table():
    out = _outcomes([math.nan] * 5)
    for tau in (1.0, 1e9):
        inv = tls.invert(SPEEDS, out, tau, refine=4, peak_at=_no_call)
        assert inv.bound == "below_grid"
        assert math.isnan(inv.v_grid) and math.isnan(inv.v_refined)
        assert inv.v_fail == 0.1 and inv.fail_reason == "SolverError: synthetic"
    # all peaks above the rating: same, with the peak as the reason
    inv = tls.invert(SPEEDS, _outcomes([7.0, 8.0, 9.0, 9.5, 9.9]), 5.0)
    assert inv.bound == "below_grid" and inv.fail_reason == "peak 7 > 5 N m"


def test_bisection_on_a_known_curve():
    # peak = 100 v^2 [N m] crosses tau_max = 5 N m at v* = sqrt(0.05) ~ 0.2236 m/s, not a
    # bisection midpoint (an exact crossing would hinge on the rounding of 100 v^2).
    calls = []

    def peak_at(v):
        calls.append(v)
        return 100.0 * v * v

    v_star = math.sqrt(0.05)
    speeds = [0.05, 0.15, 0.25, 0.35]
    out = _outcomes([peak_at(v) for v in speeds])
    calls.clear()
    inv = tls.invert(speeds, out, 5.0, refine=10, peak_at=peak_at)
    assert len(calls) == 10  # one evaluation per step
    assert inv.v_grid == 0.15 and inv.v_fail == 0.25
    # lower end of the bracket: passes, and lies within the final bracket width
    # (0.25 - 0.15) / 2^10 ~ 9.8e-5 m/s below v* (+1e-12 for the 12-decimal rounding of
    # the midpoints)
    width = 0.1 / 2**10
    assert peak_at(inv.v_refined) <= 5.0
    assert v_star - width - 1e-12 <= inv.v_refined <= v_star
    lo, hi = tls.bisect_speed(peak_at, 0.15, 0.25, 5.0, 10)
    assert lo == inv.v_refined and abs((hi - lo) - width) <= 1e-12  # same 1e-12 rounding
    assert peak_at(hi) > 5.0


def test_grids_and_bad_arguments(capsys):
    # 12-decimal rounding of MIN + k STEP gives the decimal values exactly
    assert tls.speed_grid("0.05,0.6,0.025") == [round(0.05 + 0.025 * k, 12) for k in range(23)]
    assert tls.speed_grid("0.05,0.6,0.025")[-1] == 0.6
    assert tls.rating_list("2:5:1") == [2.0, 3.0, 4.0, 5.0]
    assert tls.rating_list("5,2,2") == [2.0, 5.0]
    for argv in (
        ["--speeds", "0.5,0.1,0.1"],
        ["--speeds", "0.1,0.5"],
        ["--tau-max", "-1"],
        ["--refine", "-2"],
        ["--tau-max", "abc"],
    ):
        with pytest.raises(SystemExit) as e:
            main(["study", "torque-limit", *argv])
        assert e.value.code == 2
        assert "error:" in capsys.readouterr().err


# ------------------------------------------------------------------ a tiny real study


@pytest.fixture(scope="module")
def tiny():
    # 1.3 m/s: ramp distance 0.13 m > the 0.12 m straight of a side -> ConfigError
    return tls.study(FAST, [0.2, 0.3, 1.3], [1.0, 10.0], refine=1)


def test_geometry_refusal_is_infeasible(tiny):
    for c in tls.CASES:
        o = tiny.grid[c][2]
        assert not o.ok and math.isnan(o.peak)
        assert o.error.startswith("ConfigError") and "trajectory.side" in o.error


def test_bare_and_per_step_peaks_match_the_runs(tiny):
    cfg = tls.case_config(FAST, "qp", 0.2)
    assert cfg.trajectory.speed == 0.2 and cfg.trajectory.dt == 0.01
    assert cfg.trajectory.ramp_time == Config().trajectory.ramp_time
    res = run(cfg)
    taubar = np.column_stack([res.columns[f"taubar{i}"] for i in (1, 2, 3)])
    tau = np.column_stack([res.columns[f"tau{i}"] for i in (1, 2, 3)])
    # Same configuration, same deterministic computation, and max / abs are exact in
    # floating point: 1e-12 relative only allows for a non-bitwise-reproducible backend.
    assert tiny.grid["bare"][0].peak == pytest.approx(np.max(np.abs(taubar)), rel=1e-12)
    assert tiny.grid["bare"][0].peak == pytest.approx(max(res.summary["peak_taubar"]), rel=1e-12)
    # the plans' peaks count the torques just before each row too (row k's acceleration
    # acts until t_k+1): tau_k + b_k (sdd_k-1 - sdd_k), b = ms l1 sin(beta - theta)
    sdd = np.column_stack([res.columns[f"sdd{i}"] for i in (1, 2, 3)])
    theta = np.column_stack([res.columns[f"theta{i}"] for i in (1, 2, 3)])
    beta = np.column_stack([res.columns[f"beta{i}"] for i in (1, 2, 3)])
    rb = cfg.robot
    before = tau[1:] + rb.ms * rb.l1 * np.sin(beta - theta)[1:] * (sdd[:-1] - sdd[1:])
    both = max(np.max(np.abs(tau)), np.max(np.abs(before)))
    assert tiny.grid["per_step"][0].peak == pytest.approx(both, rel=1e-12)
    # the global run solves the peak objective
    g = run(tls.case_config(FAST, "global", 0.2))
    assert g.summary["method"] == "global" and g.summary["objective_name"] == "peak"
    # SCP iterates reproduce to solver round-off; 1e-6 relative of a peak of a few N m
    g_peak = max(max(g.summary["peak_tau"]), max(g.summary["peak_tau_before_rows"]))
    assert tiny.grid["global"][0].peak == pytest.approx(g_peak, rel=1e-6)


def test_inversion_is_consistent_with_the_grid(tiny):
    for c in tls.CASES:
        peaks = [o.peak for o in tiny.grid[c]]
        for t, inv in zip(tiny.tau_max, tiny.inversions[c], strict=True):
            k = tls.max_feasible_index(peaks, t)
            if k < 0:
                assert inv.bound == "below_grid" and math.isnan(inv.v_refined)
                continue
            assert inv.v_grid == tiny.speeds[k]
            # one bisection step: lo stays or moves to the midpoint, which then passes
            assert inv.v_refined in (
                tiny.speeds[k],
                round(0.5 * (tiny.speeds[k] + tiny.speeds[k + 1]), 12),
            )
            if inv.v_refined != inv.v_grid:
                assert tiny.evaluated[c][inv.v_refined].peak <= t


def test_files_are_written(tiny, tmp_path):
    out = tmp_path / "study"
    paths = tls.write_outputs(tiny, out)
    assert sorted(p.name for p in paths) == [
        "peaks.csv",
        "speed_vs_tau_max.png",
        "speeds.csv",
        "study.json",
    ]
    rec = json.loads((out / "study.json").read_text())
    assert rec["study"] == "torque-limit"
    assert rec["options"] == {"speeds": [0.2, 0.3, 1.3], "tau_max": [1.0, 10.0], "refine": 1}
    assert rec["parameters"] == json.loads(json.dumps(FAST.to_dict()))
    assert sorted(p.name for p in out.iterdir()) == sorted(p.name for p in paths)  # no temp
    rows = list(csv.DictReader(io.StringIO((out / "peaks.csv").read_text())))
    speeds = [float(r["speed"]) for r in rows]
    assert speeds == sorted(speeds) and {0.2, 0.3, 1.3} <= set(speeds)
    grid_row = next(r for r in rows if float(r["speed"]) == 0.2)
    # written with repr: the float reads back exactly
    assert float(grid_row["bare_peak"]) == tiny.grid["bare"][0].peak
    bad = next(r for r in rows if float(r["speed"]) == 1.3)
    assert bad["global_peak"] == "" and bad["global_error"].startswith("ConfigError")
    srows = list(csv.DictReader(io.StringIO((out / "speeds.csv").read_text())))
    assert [float(r["tau_max"]) for r in srows] == tiny.tau_max
    assert (out / "speed_vs_tau_max.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_failed_planner_is_recorded_and_bare_falls_back(monkeypatch):
    def fake_run(config, progress=None):
        if config.redundancy.method == "qp":
            raise SolverError("synthetic failure")
        return run(config, progress)

    # the Runner (torque_limit_cases) calls the run of its own module
    monkeypatch.setattr(torque_limit_cases, "run", fake_run)
    runner = tls.Runner(FAST)
    p = runner.outcome("per_step", 0.2)
    assert not p.ok and p.error == "SolverError: synthetic failure"
    b = runner.outcome("bare", 0.2)
    assert b.ok and b.info["taubar_from"] == "global"
    ref = run(tls.case_config(FAST, "qp", 0.2))
    # taubar does not depend on the method (baseline "none"): same numbers to 1e-12
    # relative (same exact computation; see test_bare_and_per_step_peaks_match_the_runs)
    assert b.peak == pytest.approx(max(ref.summary["peak_taubar"]), rel=1e-12)
