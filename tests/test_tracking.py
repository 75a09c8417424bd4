"""rrr_pin.tracking and ``rrr-pin track``: torque-limited closed-loop tracking."""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from rrr_pin.cli import main
from rrr_pin.errors import ConfigError, InputFileError
from rrr_pin.params import Config
from rrr_pin.results import write_run
from rrr_pin.run import CSV_COLUMNS, run
from rrr_pin.tracking import (
    TrackingParams,
    csv_columns,
    path_distance,
    polyline_distance,
    prepare_tracking,
    run_robot,
    track,
)
from rrr_pin.trajectory import from_params

#: Substeps of the tests: RK4 at 4 substeps reproduces a plan to ~4e-12 m (validate's
#: measurement), far inside the 1e-6 m the tests ask, at half the cost of 8.
SUB = 4


def _config(speed=0.2, dt=0.005, method="qp", baseline="none", objective=None):
    c = Config()
    red = dataclasses.replace(c.redundancy, method=method, baseline=baseline)
    if objective is not None:
        red = dataclasses.replace(red, objective=objective)
    return dataclasses.replace(
        c, trajectory=dataclasses.replace(c.trajectory, speed=speed, dt=dt), redundancy=red
    )


# ------------------------------------------------------------------ path distance


def test_path_distance_is_exact_on_the_square():
    path = from_params(Config().trajectory).path
    u = np.linspace(0.0, path.length, 2001)
    pp = path.evaluate(u)
    # points on the path: zero to round-off
    assert np.max(path_distance(path, pp.p)) <= 1e-15
    # offsets along the normal, smaller than the corner radius (0.025 m) so the nearest
    # point stays the foot of the normal: the distance is the offset, to round-off
    normal = np.column_stack([-pp.dp[:, 1], pp.dp[:, 0]])
    for delta in (1e-6, 1e-3, -1e-3, 0.01, -0.01):
        d = path_distance(path, pp.p + delta * normal)
        assert_allclose(d, abs(delta), atol=1e-14)
    # against brute force: random points, distance to a dense sampling of the path; the
    # sampling overestimates the distance by at most half its spacing (2.1e-6 m)
    rng = np.random.default_rng(7)
    pts = np.column_stack([rng.uniform(0.8, 1.03, 300), rng.uniform(0.33, 0.55, 300)])
    dense = path.evaluate(np.linspace(0.0, path.length, 150001)).p
    brute = np.array([np.min(np.hypot(*(dense - p).T)) for p in pts])
    exact = path_distance(path, pts)
    assert np.all(exact <= brute + 1e-15)
    assert np.all(brute - exact <= 0.5 * path.length / 150000 + 1e-15)


# ------------------------------------------------------------------ parameters


def test_bad_parameters_name_the_flag():
    for kwargs, flag in (
        ({"tau_max": 0.0}, "--tau-max"),
        ({"tau_max": math.inf}, "--tau-max"),
        ({"tau_max": 1.0, "kp": -1.0}, "--kp"),
        ({"tau_max": 1.0, "kd": math.nan}, "--kd"),
        ({"tau_max": 1.0, "f_max": 0.0}, "--f-max"),
        ({"tau_max": 1.0, "substeps": 0}, "--substeps"),
    ):
        with pytest.raises(ConfigError) as e:
            TrackingParams(**kwargs)
        assert flag in str(e.value)


# ------------------------------------------------------------------ the issue's case


@pytest.fixture(scope="module")
def global_025():
    """The global peak plan at 0.25 m/s (default dt) and its tracking setup."""
    cfg = _config(speed=0.25, method="global", objective="peak")
    res = run(cfg)
    return cfg, res, prepare_tracking(cfg, res.columns, SUB)


def _plan_peak(summary) -> float:
    """Largest |tau_i| of a plan at its rows and just before them [N m]."""
    return max(max(summary["peak_tau"]), max(summary["peak_tau_before_rows"]))


@pytest.mark.slow
def test_plan_peaks_are_the_issue_s(global_025):
    _, res, _ = global_025
    # preconditions of the tests below: the bare peak (the issue's 13.1 N m) and the
    # global peak plan's (10.67 N m at and just before every row and where the platform's
    # acceleration jumps; the issue's 7.95 was
    # its peak at the rows alone, before the plan bounded both sides)
    assert max(res.summary["peak_taubar"]) == pytest.approx(13.1, abs=0.05)
    assert _plan_peak(res.summary) == pytest.approx(10.67, abs=0.01)


@pytest.mark.slow
def test_unlimited_torque_reproduces_the_plan(global_025):
    _, _, setup = global_025
    p = TrackingParams(tau_max=1e9, substeps=SUB)
    for robot in ("with_masses", "baseline"):
        res, met = run_robot(setup, p, robot)
        sm = met.summary(res.t)
        # the issue's bound; measured ~2e-11 m (validate's accuracy)
        assert sm["max_path_error_m"] <= 1e-6
        assert sm["max_time_error_m"] <= 1e-6
        assert sm["max_orientation_error_rad"] <= 1e-6
        assert sm["saturated_fraction"] == 0.0


@pytest.mark.slow
def test_rating_between_the_peaks_only_the_masses_track(global_025):
    """The issue's case: a rating between the global peak plan's peak (10.67 N m) and
    the bare robot's (13.1 N m). The plan never saturates and tracks to the integration
    error (measured 1.9e-11 m); the bare robot saturates (7.6 % of the rows) and leaves
    the path (3.5e-4 m)."""
    _, _, setup = global_025
    p = TrackingParams(tau_max=12.0, substeps=SUB)
    res_m, met_m = run_robot(setup, p, "with_masses")
    res_b, met_b = run_robot(setup, p, "baseline")
    sm, sb = met_m.summary(res_m.t), met_b.summary(res_b.t)
    assert not np.any(res_m.stage_saturated) and sm["saturated_fraction"] == 0.0
    assert sm["max_path_error_m"] <= 1e-6 and sm["max_time_error_m"] <= 1e-6
    assert sb["saturated_fraction"] > 0.0
    assert sb["max_path_error_m"] > 1e-4


@pytest.mark.slow
def test_rating_9_baseline_leaves_the_path(global_025):
    _, _, setup = global_025
    p = TrackingParams(tau_max=9.0, substeps=SUB)
    res_b, met_b = run_robot(setup, p, "baseline")
    res_m, met_m = run_robot(setup, p, "with_masses")
    sb, sm = met_b.summary(res_b.t), met_m.summary(res_m.t)
    # bare peak 13.1 N m > 9: the baseline saturates and rounds the corners
    assert sb["saturated_fraction"] > 0.1
    assert sb["max_path_error_m"] > 1e-4
    # applied torques never exceed the rating (the clip), commands do
    assert np.max(np.abs(res_b.u)) <= 9.0
    assert np.max(np.abs(res_b.u_cmd)) > 9.0
    # The global plan needs 10.67 N m > 9 too: it saturates, on fewer rows than the
    # baseline (measured 15.6 % against 36.8 %), and leaves the path by less (1.9 mm
    # against 3.3 mm)
    assert max(res_m.peak_feedforward[:3]) > 9.0
    assert sm["max_path_error_m"] < sb["max_path_error_m"]
    assert 0.0 < sm["saturated_fraction"] < sb["saturated_fraction"]
    # while the base torques clip, the slider forces are re-solved so that the sliders
    # keep their commanded accelerations: they stay on their plan to well below the
    # platform's error (what remains is the feedforward evaluated on the plan, not on
    # the perturbed state)
    assert np.max(np.abs(res_m.s - setup.sched.s)) < 0.1 * sm["max_path_error_m"]
    # energy balance under clipped inputs: work of the applied efforts = change of kinetic
    # energy; RK4 is first order across the clip's kinks, measured ~3e-7 J, against a
    # kinetic energy of order 0.1 J
    for res in (res_b, res_m):
        de = res.kinetic_energy - res.kinetic_energy[0]
        assert np.max(np.abs(res.work - de)) < 1e-5


@pytest.mark.slow
def test_rating_above_the_continuous_peak_never_saturates(global_025):
    _, _, setup = global_025
    ref = run_robot(setup, TrackingParams(tau_max=1e9, substeps=SUB), "with_masses")[0]
    peak = float(np.max(ref.peak_feedforward[:3]))
    # 2 % above the plan's continuous-time peak: the feedback stays at the integration
    # error (~1e-11 m), far below the margin
    res, met = run_robot(setup, TrackingParams(tau_max=1.02 * peak, substeps=SUB), "with_masses")
    sm = met.summary(res.t)
    assert not np.any(res.stage_saturated)
    assert sm["saturated_fraction"] == 0.0
    assert sm["max_path_error_m"] <= 1e-6


def test_actuated_inertia_gives_the_kinetic_energy(global_025):
    # Independent check of Lambda (the inverse of the actuated block of the KKT inverse):
    # the actuated joints are coordinates of the closed chain, so for any admissible
    # velocity the kinetic energy (Pinocchio's, of the whole tree) is 1/2 qd_a Lambda qd_a.
    _, _, setup = global_025
    plan = setup.plan
    zero = np.zeros(3)
    for robot in ("with_masses", "baseline"):
        plant = setup.plants[robot]
        for k in (10, 120, 300, 450):
            s, sd, sdd = (
                (plan.s[k], plan.sd[k], plan.sdd[k])
                if robot == "with_masses"
                else (zero, zero, zero)
            )
            q, v, _ = plant.fd.tree.state(plan.pose[k], plan.twist[k], plan.acc[k], s, sd, sdd)
            x, xd = plant.fd.from_tree(q, v)
            lam = plant.actuated_inertia(x, xd)
            qd = xd[plant.act]
            ke = plant.fd.kinetic_energy(x, xd)
            # KKT condition number ~1e4 times machine epsilon: 1e-9 relative is ample
            assert 0.5 * qd @ lam @ qd == pytest.approx(ke, rel=1e-9)
            assert_allclose(lam, lam.T, atol=1e-9 * np.max(np.abs(lam)))


# ------------------------------------------------------------------ the command


@pytest.fixture(scope="module")
def qp_run(tmp_path_factory):
    """A per-step run at dt = 0.01 s (half the rows: test speed only) in a folder."""
    d = tmp_path_factory.mktemp("run")
    res = run(_config(dt=0.01))
    write_run(d, res.columns, res.summary, CSV_COLUMNS)
    return d, res


@pytest.mark.slow
def test_track_command_files_keys_and_units(qp_run, capsys):
    d, res = qp_run
    assert main(["track", str(d), "--tau-max", "1e9", "--substeps", str(SUB)]) == 0
    out = capsys.readouterr().out
    assert "with masses" in out and "wrote" in out
    js = json.loads((d / "tracking.json").read_text())
    for key in ("tau_max", "kp", "kd", "with_masses", "baseline"):
        assert key in js
    assert js["tau_max"] == 1e9
    assert js["units"]["kp"] == "1/s^2" and js["units"]["kd"] == "1/s"
    # the default gains: 10 Hz, critically damped
    assert js["kp"] == pytest.approx((2 * math.pi * 10) ** 2, rel=1e-15)
    assert js["kd"] == pytest.approx(2 * 2 * math.pi * 10, rel=1e-15)
    keys = (
        "max_path_error_m",
        "rms_path_error_m",
        "max_time_error_m",
        "max_orientation_error_rad",
        "saturated_fraction",
    )
    for block in ("with_masses", "baseline"):
        for k in keys:
            assert isinstance(js[block][k], float)
        assert js[block]["max_path_error_m"] <= 1e-6  # the issue's bound
        assert js[block]["max_time_error_m"] <= 1e-6
        assert 0.0 <= js[block]["rms_path_error_m"] <= js[block]["max_path_error_m"]
        assert js[block]["saturated_fraction"] == 0.0
    assert js["baseline"]["kind"] == "none"
    rows = list(csv.DictReader(io.StringIO((d / "tracking.csv").read_text())))
    assert list(rows[0].keys()) == csv_columns()
    assert len(rows) == len(res.columns["t"])
    # with no saturation the command is the plan's torque plus the feedback on the
    # integration error: Lambda kp ~ 2.5e4 N m/rad times errors of a few 1e-9 rad, and
    # Lambda kd ~ 800 N m s/rad times rate errors of ~1e-7 rad/s (dt = 0.01 s, 4
    # substeps; measured 4.4e-4 N m): the row's tau and taubar to 1e-3 N m
    tau = np.array([[float(r[f"tau{i}"]) for i in (1, 2, 3)] for r in rows])
    taubar = np.array([[float(r[f"taubar{i}"]) for i in (1, 2, 3)] for r in rows])
    plan_tau = np.column_stack([res.columns[f"tau{i}"] for i in (1, 2, 3)])
    plan_taubar = np.column_stack([res.columns[f"taubar{i}"] for i in (1, 2, 3)])
    assert_allclose(tau, plan_tau, atol=1e-3, rtol=0)
    assert_allclose(taubar, plan_taubar, atol=1e-3, rtol=0)
    assert (d / "tracking.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not [p.name for p in d.iterdir() if p.name.startswith(".")]  # no temp files


def test_track_command_errors(qp_run, tmp_path, capsys):
    d, _ = qp_run
    assert main(["track", str(tmp_path / "nowhere"), "--tau-max", "5"]) == 6
    assert main(["track", str(d), "--tau-max", "-5"]) == 2
    assert "--tau-max" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:  # argparse: not a number
        main(["track", str(d), "--tau-max", "abc"])
    assert e.value.code == 2
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["track", str(empty), "--tau-max", "5"]) == 6
    assert not list(empty.iterdir())


def test_tampered_taubar_is_an_input_error(qp_run):
    _, res = qp_run
    cols = {k: np.array(v, copy=True) for k, v in res.columns.items()}
    cols["taubar2"][5] += 1e-3
    with pytest.raises(InputFileError) as e:
        track(_config(dt=0.01), cols, TrackingParams(tau_max=5.0, substeps=1))
    assert "row 6" in str(e.value) and "taubar" in str(e.value)


@pytest.mark.slow
def test_locked_baseline_and_slider_force_limit():
    cfg = _config(dt=0.01, baseline="locked")
    res = run(cfg)
    rep = track(cfg, res.columns, TrackingParams(tau_max=1e9, f_max=1e9, substeps=SUB))
    sb = rep.baseline_metrics.summary(rep.baseline_result.t)
    assert rep.baseline == "locked"
    assert sb["max_path_error_m"] <= 1e-6  # the issue's bound
    # the locked masses stay exactly at s = 0
    assert np.max(np.abs(rep.baseline_result.s)) == 0.0
    # a tight slider force limit changes the redundant robot only
    tight = track(cfg, res.columns, TrackingParams(tau_max=1e9, f_max=1.0, substeps=SUB))
    assert np.max(np.abs(tight.with_masses.u[:, 3:])) <= 1.0
    assert tight.with_masses_metrics.time_error.max() > 1e-6
    assert_allclose(tight.baseline_result.pose, rep.baseline_result.pose, atol=0.0)


# ------------------------------------------------------------------ paths without geometry


def test_polyline_distance_equals_brute_force():
    rng = np.random.default_rng(11)
    for _ in range(5):
        poly = np.cumsum(rng.normal(size=(40, 2)), axis=0)
        poly[7] = poly[6]  # a zero-length segment
        pts = rng.uniform(poly.min(axis=0) - 1, poly.max(axis=0) + 1, size=(200, 2))
        a, d = poly[:-1], np.diff(poly, axis=0)
        l2 = np.einsum("ij,ij->i", d, d)
        r = pts[:, None, :] - a[None]
        w = np.clip(np.einsum("nkj,kj->nk", r, d) / np.where(l2 > 0, l2, 1.0), 0, 1)
        brute = np.min(np.linalg.norm(r - w[..., None] * d[None], axis=2), axis=1)
        # the same formula on the candidate segments only: equal to round-off
        assert_allclose(polyline_distance(poly, pts), brute, atol=1e-13, rtol=0)


@pytest.mark.slow
def test_motion_file_is_tracked_against_a_polyline(tmp_path):
    from pathlib import Path

    motion = Path(__file__).resolve().parents[1] / "examples" / "turning_motion.csv"
    d = tmp_path / "run"
    assert main(["run", "--motion", str(motion), "--out", str(d), "--no-figures"]) == 0
    assert main(["track", str(d), "--tau-max", "1e9", "--substeps", "2", "--no-figure"]) == 0
    js = json.loads((d / "tracking.json").read_text())
    assert "polyline" in js["settings"]["path_distance"]
    for block in ("with_masses", "baseline"):
        # the issue's bound (measured 1.1e-9 m; the polyline's own chord error 1.5e-9 m)
        assert js[block]["max_path_error_m"] <= 1e-6
        assert js[block]["max_orientation_error_rad"] <= 1e-6
