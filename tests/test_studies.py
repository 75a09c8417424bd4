"""rrr_pin.studies.tracking (``rrr-pin study tracking``) on a small grid."""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math

import pytest

from rrr_pin.cli import main
from rrr_pin.params import Config
from rrr_pin.run import run
from rrr_pin.studies import tracking as trs
from rrr_pin.studies.torque_limit import case_config
from rrr_pin.tracking import TrackingParams, track

#: dt = 0.01 s and 2 substeps: test speed only (the study's defaults are 0.005 s and 4).
FAST = dataclasses.replace(Config(), trajectory=dataclasses.replace(Config().trajectory, dt=0.01))
SUB = 2
SPEEDS = [0.2, 0.3, 1.3]  # 1.3 m/s: the ramps do not fit the square's sides
RATINGS = [9.0, 1e9]


@pytest.fixture(scope="module")
def small():
    return trs.study_tracking(FAST, SPEEDS, RATINGS, substeps=SUB)


@pytest.mark.slow
def test_table_matches_direct_tracking(small):
    # the study's numbers are those of rrr_pin.tracking.track on the same run (same
    # deterministic computation: equal to round-off of a non-bitwise backend, 1e-9 rel)
    cfg = case_config(FAST, "qp", 0.3)
    res = run(cfg)
    rep = track(cfg, res.columns, TrackingParams(tau_max=9.0, substeps=SUB))
    bare = small.results["bare"][0][1]
    per_step = small.results["per_step"][0][1]
    sb = rep.baseline_metrics.summary(rep.baseline_result.t)
    sm = rep.with_masses_metrics.summary(rep.with_masses.t)
    assert bare.max_path_error_m == pytest.approx(sb["max_path_error_m"], rel=1e-9)
    assert bare.saturated_fraction == sb["saturated_fraction"]
    assert per_step.max_path_error_m == pytest.approx(sm["max_path_error_m"], rel=1e-9)
    assert per_step.row_peak == pytest.approx(max(res.summary["peak_tau"]), rel=1e-12)
    assert bare.row_peak == pytest.approx(max(res.summary["peak_taubar"]), rel=1e-12)
    # the continuous-time peak is a maximum over more instants than the rows' (which
    # are among them, up to the 1e-10 s one-sided evaluation next to a row)
    assert per_step.continuous_peak >= per_step.row_peak - 1e-6


@pytest.mark.slow
def test_unlimited_rating_tracks_every_plan(small):
    for c in trs.CASES:
        for r in small.results[c][1][:2]:
            assert r.ok and r.saturated_fraction == 0.0
            # the bound (measured ~1e-8 m at dt = 0.01 s, 2 substeps)
            assert r.max_path_error_m <= 1e-6
        assert trs.speed_below(small, c, 1) == 0.3  # 1.3 m/s failed


@pytest.mark.slow
def test_failure_is_recorded_and_limits_follow_the_table(small):
    for c in trs.CASES:
        for i in range(len(RATINGS)):
            bad = small.results[c][i][2]
            assert not bad.ok and math.isnan(bad.max_path_error_m)
            assert "ConfigError" in bad.error and "trajectory.side" in bad.error
            errs = [r.max_path_error_m for r in small.results[c][i]]
            v = trs.speed_below(small, c, i)
            if math.isnan(v):
                assert not errs[0] <= small.threshold_m
            else:
                k = SPEEDS.index(v)
                assert all(e <= small.threshold_m for e in errs[: k + 1])
                assert not errs[k + 1] <= small.threshold_m
    # a plan whose row peak exceeds the rating saturates at that row; one whose
    # continuous-time peak stays below it never does (no error ever arises)
    seen = set()
    for c in trs.CASES:
        for r in small.results[c][0][:2]:
            if r.row_peak > 9.0:
                assert r.saturated_fraction > 0
                seen.add("above")
            if r.continuous_peak < 9.0:
                assert r.saturated_fraction == 0 and r.max_path_error_m <= 1e-6
                seen.add("below")
    assert seen == {"above", "below"}  # the grid exercises both


@pytest.mark.slow
def test_files(small, tmp_path):
    paths = trs.write_outputs(small, tmp_path / "s")
    assert sorted(p.name for p in paths) == [
        "study.json",
        "tracking_limits.csv",
        "tracking_study.csv",
        "tracking_study.png",
    ]
    # study.json: the options the study ran with and the configuration it started from
    rec = json.loads((tmp_path / "s" / "study.json").read_text())
    assert rec["study"] == "tracking" and rec["inputs"] == {}
    assert rec["options"] == {
        "speeds": SPEEDS,
        "tau_max": RATINGS,
        "kp": small.params.kp,
        "kd": small.params.kd,
        "f_max": None,
        "substeps": SUB,
        "threshold_m": trs.DEFAULT_THRESHOLD_M,
    }
    assert rec["parameters"] == json.loads(json.dumps(FAST.to_dict()))
    assert rec["parameters"]["trajectory"]["dt"] == 0.01  # FAST's, not the default's
    rows = list(csv.DictReader(io.StringIO((tmp_path / "s" / "tracking_study.csv").read_text())))
    assert len(rows) == len(SPEEDS) * len(RATINGS)
    r = rows[1]
    assert (float(r["speed"]), float(r["tau_max"])) == (0.3, 9.0)
    # written with repr: reads back exactly
    assert float(r["global_max_path_error_m"]) == small.results["global"][0][1].max_path_error_m
    assert rows[2]["bare_max_path_error_m"] == "" and rows[2]["bare_error"]
    lim = list(csv.DictReader(io.StringIO((tmp_path / "s" / "tracking_limits.csv").read_text())))
    assert [float(x["tau_max"]) for x in lim] == RATINGS
    assert float(lim[1]["per_step_v_below"]) == 0.3


def test_command_errors(tmp_path, capsys):
    out = tmp_path / "o"
    assert (
        main(
            [
                "study",
                "tracking",
                "--out",
                str(out),
                "--speeds",
                "0.2,0.2,0.1",
                "--tau-max",
                "5",
                "--threshold",
                "-1",
            ]
        )
        == 2
    )
    assert "--threshold" in capsys.readouterr().err
    assert (
        main(
            [
                "study",
                "tracking",
                "--out",
                str(out),
                "--speeds",
                "0.2,0.2,0.1",
                "--tau-max",
                "5",
                "--kp",
                "-1",
            ]
        )
        == 2
    )
    for argv in (["--speeds", "0.3,0.1,0.1"], ["--tau-max", "0"]):
        with pytest.raises(SystemExit) as e:
            main(["study", "tracking", "--out", str(out), *argv])
        assert e.value.code == 2
    assert not out.exists()


# ------------------------------------------------------------------ the sweep engine

#: A short trajectory (76 steps of 0.02 s): about 0.1 s per case.
SHORT = {"trajectory": {"dt": 0.02, "side": 0.08, "ramp_time": 0.1}}


def _strip(rows):
    return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in rows]


@pytest.mark.slow
def test_engine_gives_the_plain_loop_s_rows_chunked_or_not(tmp_path, small):
    distributed = pytest.importorskip("distributed")
    from rrr_pin import sweep as sw
    from rrr_pin.studies import torque_limit as tls

    # two robots x both baselines x two limits: the per-worker model cache is keyed on
    # the robot and the baseline, and the rows must not depend on which case built it
    spec = sw.spec_from_dict(
        {
            "base": SHORT,
            "grid": {
                "robot.ms": [1.5, 3.0],
                "redundancy.baseline": ["none", "locked"],
                "redundancy.sdot_max": [1.0, 1.2],
            },
        }
    )
    cases = spec.cases()
    plain = [sw.case_row(spec, c, sw.run_case(c.config, reuse_models=False).row) for c in cases]
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        for chunk in (1, 3, None):
            out = sw.run_sweep(spec, tmp_path / f"chunk{chunk}", client, chunk_size=chunk)
            assert out.failed == 0
            # the same floats (round-trip text), except the wall time
            assert _strip(out.rows) == _strip(plain)
        # the studies on the engine: the same numbers as in this process
        st = trs.study_tracking(FAST, [0.2], [9.0], substeps=SUB, client=client)
        for c in trs.CASES:
            assert st.results[c][0][0] == small.results[c][0][0]
        here = tls.study(FAST, [0.2, 1.3], [10.0], refine=1)
        there = tls.study(FAST, [0.2, 1.3], [10.0], refine=1, client=client)
        for c in tls.CASES:
            assert [o.peak for o in there.grid[c]][:1] == [o.peak for o in here.grid[c]][:1]
            assert there.grid[c][1].error == here.grid[c][1].error
            assert there.inversions[c] == here.inversions[c]
