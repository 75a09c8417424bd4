"""The experiment end to end: limits, path, phases, result contract, reproducibility."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rrr_pin.params import Config, RedundancyParams, TrajectoryParams
from rrr_pin.run import CSV_COLUMNS, run

DESIGN_HEADER = (
    "t,x,y,phi,xd,yd,phid,xdd,ydd,phidd,theta1,theta2,theta3,beta1,beta2,beta3,"
    "s1,s2,s3,sd1,sd2,sd3,sdd1,sdd2,sdd3,tau1,tau2,tau3,taubar1,taubar2,taubar3,"
    "f1,f2,f3,phase"
)


def _cfg(**red) -> Config:
    return Config(redundancy=RedundancyParams(**red))


@pytest.fixture(scope="module")
def paper_run():
    return run(Config())


def _arr(cols, name):
    return np.column_stack([cols[f"{name}{i}"] for i in (1, 2, 3)])


def _check_limits(result, cfg: Config):
    c = result.columns
    red, l2 = cfg.redundancy, cfg.robot.l2
    # The bounds are computed in closed form and the state integrated exactly; only
    # round-off (~1e-16 relative) separates the values from the limits.
    assert np.max(np.abs(_arr(c, "s"))) <= l2 + 1e-9
    assert np.max(np.abs(_arr(c, "sd"))) <= red.sdot_max + 1e-9
    assert np.max(np.abs(_arr(c, "sdd"))) <= red.sddot_max + 1e-9


def test_contract_header_matches_design():
    assert ",".join(CSV_COLUMNS) == DESIGN_HEADER


@pytest.mark.parametrize("lam", [0.0, 0.5, 1.0])
@pytest.mark.parametrize("baseline", ["none", "locked"])
def test_limits_hold(lam, baseline):
    cfg = _cfg(lambda_=lam, baseline=baseline)
    r = run(cfg)
    _check_limits(r, cfg)
    assert r.summary["fallbacks"] == 0 and r.summary["solver_failures"] == 0


def test_limits_hold_randomised():
    rng = np.random.default_rng(11)
    for _ in range(4):
        cfg = _cfg(
            lambda_=float(rng.uniform(0, 1)),
            sdot_max=float(rng.uniform(0.2, 1.5)),
            sddot_max=float(rng.uniform(1.0, 12.0)),
        )
        r = run(cfg)
        _check_limits(r, cfg)
        _check_law(r, cfg)


def test_limits_active_when_tight():
    cfg = _cfg(lambda_=0.0, sdot_max=0.3, sddot_max=3.0)
    r = run(cfg)
    _check_limits(r, cfg)
    _check_law(r, cfg)
    assert r.summary["limit_active"]["sdot_max"] + r.summary["limit_active"]["sddot_max"] > 0


def test_path_on_rounded_square_at_cruise_speed(paper_run):
    c = paper_run.columns
    x, y = c["x"], c["y"]
    tp = TrajectoryParams()
    r = tp.corner_radius
    # square [x1 - a, x1] x [y1 - d - r, y1 - d - r + a] (d = ramp distance 0.02 m)
    d = tp.speed * tp.ramp_time / 2
    x0, x1 = tp.start[0] - tp.side, tp.start[0]
    y0 = tp.start[1] - d - r
    y1 = y0 + tp.side
    # distance to the rounded-square boundary = distance of the point to the inner square
    # [x0 + r, x1 - r] x [y0 + r, y1 - r] minus r
    dx = np.maximum.reduce([x0 + r - x, np.zeros_like(x), x - (x1 - r)])
    dy = np.maximum.reduce([y0 + r - y, np.zeros_like(y), y - (y1 - r)])
    dist = np.hypot(dx, dy) - r
    assert np.max(np.abs(dist)) <= 1e-9
    speed = np.hypot(c["xd"], c["yd"])
    T = (0.48 + 0.05 * math.pi) / 0.2 + 0.2
    cruise = np.isin(c["phase"], ["return", "hold", "corner"]) & (c["t"] < T)
    np.testing.assert_allclose(speed[cruise], 0.2, atol=1e-12)
    assert speed[0] == 0.0 and speed[-1] == 0.0
    np.testing.assert_allclose([x[0], y[0]], tp.start, atol=1e-15)
    np.testing.assert_allclose([x[-1], y[-1]], tp.start, atol=1e-12)
    # the platform motion ends at T: the row at the first t_k >= T is at rest at p1, and
    # so is every row after it (the masses finishing their return)
    K = int(np.flatnonzero(c["t"] >= T)[0])
    assert c["t"][K - 1] < T
    assert paper_run.summary["duration_s"] == pytest.approx(T, abs=1e-12)
    for name in ("xd", "yd", "phid", "xdd", "ydd", "phidd"):
        np.testing.assert_array_equal(c[name][K:], 0.0)
    np.testing.assert_allclose(x[K:], tp.start[0], atol=1e-12)
    np.testing.assert_allclose(y[K:], tp.start[1], atol=1e-12)


def test_phases_where_the_geometry_says(paper_run):
    c = paper_run.columns
    ph, t = c["phase"], c["t"]
    T = (0.48 + 0.05 * math.pi) / 0.2 + 0.2
    assert set(ph) <= {"ramp", "corner", "return", "hold"}
    ramp = ph == "ramp"
    np.testing.assert_array_equal(ramp, (t < 0.2 - 1e-12) | ((t >= T - 0.2 - 1e-12) & (t <= T)))
    # corner rows lie on the arcs: |acc| = v^2 / r = 1.6 m/s^2
    acc = np.hypot(c["xdd"], c["ydd"])
    np.testing.assert_allclose(acc[ph == "corner"], 0.2**2 / 0.025, rtol=1e-12)
    np.testing.assert_allclose(acc[np.isin(ph, ["return", "hold"]) & (t < T)], 0.0, atol=1e-12)
    assert 4 * 0.025 * math.pi / 2 / 0.2 == pytest.approx(
        (ph == "corner").sum() * 0.005, abs=4 * 0.005
    )


def test_lambda_one_locked_keeps_masses_home():
    r = run(_cfg(lambda_=1.0, baseline="locked"))
    c = r.columns
    np.testing.assert_allclose(_arr(c, "s"), 0.0, atol=1e-12)
    # taubar is the same model at s = 0: equal to round-off of the QP's u ~ 1e-16
    np.testing.assert_allclose(_arr(c, "tau"), _arr(c, "taubar"), atol=1e-9)
    np.testing.assert_allclose(_arr(c, "sdd"), 0.0, atol=1e-9)


def test_redundancy_halves_optimised_torques(paper_run):
    """lambda 0.5: where the masses are optimised and unconstrained tau ~ taubar / 2."""
    o = paper_run.summary["optimised_phases"]
    for i in range(3):
        assert o["rms_tau"][i] < 0.75 * o["rms_taubar"][i]


def test_summary_contents(paper_run):
    s = paper_run.summary
    for key in (
        "parameters",
        "lambda",
        "baseline",
        "method",
        "peak_tau",
        "rms_tau",
        "peak_taubar",
        "rms_taubar",
        "limit_active",
        "solver_failures",
        "wall_time_s",
    ):
        assert key in s
    c = paper_run.columns
    np.testing.assert_allclose(s["peak_tau"], np.max(np.abs(_arr(c, "tau")), axis=0))
    np.testing.assert_allclose(s["rms_taubar"], np.sqrt(np.mean(_arr(c, "taubar") ** 2, axis=0)))


def _check_law(result, cfg: Config):
    """The motion law on every interval (1e-12: the run integrates the rows in exactly
    this arithmetic; the snap to rest at a return's end is below 1e-15) and rest at the
    end (last row s = sd = sdd = 0, phase hold, to 1e-12)."""
    c = result.columns
    dt = cfg.trajectory.dt
    s, sd, u = _arr(c, "s"), _arr(c, "sd"), _arr(c, "sdd")
    np.testing.assert_allclose(
        s[1:], s[:-1] + sd[:-1] * dt + 0.5 * u[:-1] * dt * dt, rtol=0, atol=1e-12
    )
    np.testing.assert_allclose(sd[1:], sd[:-1] + u[:-1] * dt, rtol=0, atol=1e-12)
    for a in (s, sd, u):
        np.testing.assert_allclose(a[-1], 0.0, rtol=0, atol=1e-12)
    assert c["phase"][-1] == "hold"
    np.testing.assert_array_equal(c["t"], np.arange(c["t"].shape[0]) * dt)
    sm = result.summary
    assert sm["end_time_s"] == c["t"][-1] >= sm["duration_s"]
    # hold rows are exactly at rest
    hold = c["phase"] == "hold"
    if cfg.redundancy.method != "global":
        for a in (s, sd, u):
            np.testing.assert_array_equal(a[hold], 0.0)


def _runs_between(phase, name):
    """Lengths of the runs of rows labelled ``name``."""
    out, n = [], 0
    for p in list(phase) + [None]:
        if p == name:
            n += 1
        elif n:
            out.append(n)
            n = 0
    return out


def test_paper_run_law_rest_and_hold_rows(paper_run):
    _check_law(paper_run, Config())
    _check_limits(paper_run, Config())
    c, sm = paper_run.columns, paper_run.summary
    ph = c["phase"]
    # every return finishes before the next optimised phase: a hold row right before each
    # corner and before nothing else but the end
    assert sm["unfinished_returns"] == 0 and sm["returns"]["count"] == 5
    assert _runs_between(ph, "hold") == [1] * 5
    for k in np.flatnonzero(ph == "hold")[:-1]:
        assert ph[k + 1] == "corner" and ph[k - 1] == "return"
    assert sm["phase_steps"]["hold"] == 5
    # return planning at a phase switch: recorded (a goal of <= 1 ms, not asserted)
    assert sm["returns"]["planning_max_s"] > 0.0


@pytest.mark.parametrize("rule", ["smooth", "fastest"])
def test_square_half_metre_returns_finish_and_hold(rule):
    cfg = Config(
        trajectory=TrajectoryParams(side=0.5), redundancy=RedundancyParams(return_rule=rule)
    )
    r = run(cfg)
    _check_law(r, cfg)
    _check_limits(r, cfg)
    sm = r.summary
    assert sm["unfinished_returns"] == 0
    holds = _runs_between(r.columns["phase"], "hold")
    assert len(holds) == 5
    if rule == "fastest":  # the masses are home long before the next corner
        assert min(holds[:-1]) > 100
    else:  # the smooth return uses the whole straight but the last row
        assert holds == [1] * 5


def test_unfinished_returns_are_counted_and_keep_the_limits():
    # short straights (0.03 m between corners of a 0.08 m square at 0.2 m/s: 30 rows of
    # 5 ms) with slow sliders: the returns cannot finish before the next corner
    cfg = Config(
        trajectory=TrajectoryParams(side=0.1, corner_radius=0.02, ramp_time=0.1),
        redundancy=RedundancyParams(lambda_=0.0, sdot_max=1.0, sddot_max=2.0),
    )
    r = run(cfg)
    _check_law(r, cfg)
    _check_limits(r, cfg)
    assert r.summary["unfinished_returns"] > 0
    assert r.summary["fallbacks"] == 0


@pytest.mark.parametrize(
    "cfg",
    [
        _cfg(),
        _cfg(lambda_=0.0),
        _cfg(lambda_=0.3, sdot_max=0.4, sddot_max=3.0, force_weight=0.2),
        _cfg(lambda_=0.8, sdot_max=1.3, sddot_max=11.0, baseline="locked"),
    ],
    ids=["paper", "lambda0", "tight", "loose-locked"],
)
def test_closed_form_and_qpsolvers_agree_on_whole_runs(cfg):
    """The closed-form step and daqp on the same QPs give the same run: 1e-12 on every
    slider quantity (both exact to round-off; the state is a Lipschitz function of the
    earlier steps' accelerations with modest constants over a few hundred steps)."""
    import dataclasses

    a = run(cfg)
    b = run(dataclasses.replace(cfg, redundancy=dataclasses.replace(cfg.redundancy, solver="daqp")))
    assert a.summary["solver"] == "closed-form" and b.summary["solver"] == "daqp"
    assert list(a.columns["phase"]) == list(b.columns["phase"])
    for name in ("s", "sd", "sdd"):
        np.testing.assert_allclose(_arr(a.columns, name), _arr(b.columns, name), rtol=0, atol=1e-12)
    np.testing.assert_allclose(_arr(a.columns, "tau"), _arr(b.columns, "tau"), rtol=0, atol=1e-10)
    _check_law(a, cfg)


@pytest.mark.slow
def test_global_method_law_and_rest_for_both_terminals():

    short = TrajectoryParams(side=0.16, corner_radius=0.01, ramp_time=0.1, dt=0.01)
    for terminal in ("rest", "free"):
        cfg = Config(
            trajectory=short,
            redundancy=RedundancyParams(method="global", objective="peak", terminal=terminal),
        )
        r = run(cfg)
        _check_law(r, cfg)
        _check_limits(r, cfg)
        n_grid = int(math.ceil(r.summary["duration_s"] / 0.01 - 1e-9)) + 1
        if terminal == "free":  # the masses moved on the last planned row: a return
            assert r.summary["steps"] > n_grid
            assert "return" in set(r.columns["phase"][n_grid - 1 :])
        else:
            assert r.summary["steps"] == n_grid


def test_summary_peaks_equal_the_csv_maxima(tmp_path):
    out = tmp_path / "res"
    r = _cli("run", "--out", str(out), "--no-figures")
    assert r.returncode == 0, r.stderr
    sm = json.loads((out / "summary.json").read_text())
    rows = list(csv.DictReader((out / "trajectory.csv").open()))
    for name, key in (("tau", "peak_tau"), ("taubar", "peak_taubar")):
        a = np.array([[float(row[f"{name}{i}"]) for i in (1, 2, 3)] for row in rows])
        # the CSV holds the same doubles (repr round trip): equal to the last bit
        np.testing.assert_array_equal(np.max(np.abs(a), axis=0), sm[key])
        np.testing.assert_allclose(np.sqrt(np.mean(a**2, axis=0)), sm["rms_" + key[5:]], rtol=1e-14)
    assert sm["steps"] == len(rows) and sm["end_time_s"] == float(rows[-1]["t"])
    for key in ("duration_s", "end_time_s", "unfinished_returns", "optimise_time_s", "wall_time_s"):
        assert key in sm
    assert sm["optimised_phases"]["steps"] > 0


@pytest.mark.slow
def test_validate_passes_on_the_paper_run(tmp_path):
    out = tmp_path / "res"
    assert _cli("run", "--out", str(out), "--no-figures").returncode == 0
    r = _cli("validate", str(out), "--engine", "pinocchio", "--substeps", "4")
    assert r.returncode == 0, r.stdout + r.stderr
    rep = json.loads((out / "validation.json").read_text())
    assert rep["pinocchio"]["max_position_error_m"] <= 1e-6


def _cli(*args, cwd=None):
    exe = Path(sys.executable).with_name("rrr-pin")
    return subprocess.run([str(exe), *args], capture_output=True, text=True, cwd=cwd, timeout=600)


@pytest.mark.slow
def test_cli_run_writes_contract_and_torques_recompute(tmp_path):
    out = tmp_path / "res"
    r = _cli("run", "--out", str(out), "--lambda", "0.5")
    assert r.returncode == 0, r.stderr
    for f in (
        "trajectory.csv",
        "summary.json",
        "fig2_position.png",
        "fig3_speed.png",
        "fig4_torques.png",
        "fig5_sliders.png",
    ):
        assert (out / f).is_file(), f
    assert not [p for p in out.iterdir() if p.name.startswith(".")]
    lines = (out / "trajectory.csv").read_text().splitlines()
    assert lines[0] == DESIGN_HEADER
    summary = json.loads((out / "summary.json").read_text())
    assert summary["lambda"] == 0.5 and summary["method"] == "qp"
    # torques in the CSV equal a recomputation through `rrr-pin torques`
    motion = tmp_path / "motion.csv"
    rows = list(csv.DictReader((out / "trajectory.csv").open()))
    cols = ["t", "x", "y", "phi", "xd", "yd", "phid", "xdd", "ydd", "phidd"] + [
        f"{p}{i}" for p in ("s", "sd", "sdd") for i in (1, 2, 3)
    ]
    with motion.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for row in rows:
            w.writerow([row[c] for c in cols])
    tq = tmp_path / "tq.csv"
    r = _cli("torques", str(motion), "-o", str(tq))
    assert r.returncode == 0, r.stderr
    again = list(csv.DictReader(tq.open()))
    a = np.array([[float(row[f"tau{i}"]) for i in (1, 2, 3)] for row in rows])
    b = np.array([[float(row[f"tau{i}"]) for i in (1, 2, 3)] for row in again])
    # QP rows use the affine form, the recomputation the direct inverse dynamics:
    # equal to round-off (tested at 1e-10 relative in test_dynamics)
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-9 * max(1.0, np.max(np.abs(a))))


@pytest.mark.slow
def test_two_runs_give_identical_csv(tmp_path):
    for name in ("a", "b"):
        r = _cli("run", "--out", str(tmp_path / name), "--no-figures")
        assert r.returncode == 0, r.stderr
    assert (tmp_path / "a" / "trajectory.csv").read_bytes() == (
        tmp_path / "b" / "trajectory.csv"
    ).read_bytes()


def test_cli_overrides_validated(tmp_path):
    r = _cli("run", "--out", str(tmp_path / "x"), "--lambda", "1.5")
    # the option's range is checked once parsed, naming the option and the key it overrides
    assert r.returncode == 2
    assert r.stderr.strip() == (
        "rrr-pin run: error: --lambda (redundancy.lambda): must be a number in [0, 1], got 1.5"
    )
    assert not (tmp_path / "x").exists()


def test_slsqp_reference_method(paper_run):
    cfg = _cfg(method="slsqp")
    r = run(cfg)
    _check_limits(r, cfg)
    _check_law(r, cfg)
    # Both solve the same step problem (same bounds, same objective); the closed form
    # exactly, SLSQP with finite-difference gradients of the full inverse dynamics (1e-12
    # objective tolerance), so the runs agree closely: 1e-3 relative on the summed
    # objective allows for the gradient error moving the state a little at every step.
    q = paper_run.summary["objective"]
    assert q == pytest.approx(r.summary["objective"], rel=1e-3)


def test_quintic_ramp_and_cw_direction():
    cfg = Config(trajectory=TrajectoryParams(ramp="quintic", direction="cw"))
    r = run(cfg)
    _check_limits(r, cfg)
    assert r.columns["x"].max() > 1.0 + 0.1  # cw square lies to the right of p1


def test_polygon_and_circle_paths():
    poly = TrajectoryParams(
        path="polygon", corners=((1.0, 0.45), (1.1, 0.6), (0.9, 0.65)), corner_radius=0.02
    )
    cfg = Config(trajectory=poly)
    r = run(cfg)
    _check_limits(r, cfg)
    _check_law(r, cfg)
    c = r.columns
    np.testing.assert_allclose([c["x"][0], c["y"][0]], [c["x"][-1], c["y"][-1]], atol=1e-12)
    assert (c["phase"] == "corner").sum() > 0
    circ = TrajectoryParams(path="circle", radius=0.05)
    r = run(Config(trajectory=circ))
    _check_law(r, Config(trajectory=circ))
    c = r.columns
    # on the circle through p1 with centre p1 - (r, 0), to round-off
    np.testing.assert_allclose(np.hypot(c["x"] - 0.95, c["y"] - 0.4), 0.05, atol=1e-12)
    assert c["yd"][1] > 0 and abs(c["xd"][1]) < 1e-3  # first motion along +y


@pytest.mark.parametrize(
    "table, key",
    [
        ({"path": "spiral"}, "trajectory.path"),
        ({"path": "polygon", "corners": [[1.0, 0.5], [1.1, 0.5]]}, "trajectory.corners"),
        (
            {"path": "polygon", "corners": [[1.0, 0.5], [1.1, "a"], [1.0, 0.6]]},
            "trajectory.corners",
        ),
        ({"path": "circle", "radius": -0.1}, "trajectory.radius"),
    ],
)
def test_bad_path_configs(table, key):
    from rrr_pin.errors import ConfigError
    from rrr_pin.params import config_from_dict

    with pytest.raises(ConfigError) as ei:
        config_from_dict({"trajectory": table})
    assert ei.value.key == key


def test_row_affine_equals_the_batch_and_pinocchio():
    """The hot loop's scalar affine form (packed coefficients) against the batched
    polynomials (same coefficients, numpy: 1e-12 relative, round-off of a different
    summation order) and against Pinocchio's per-call affine form (an independent model:
    1e-9 relative, as the batch's own tests)."""
    from rrr_pin import batch
    from rrr_pin.dynamics import RRRDynamics
    from rrr_pin.run import _platform_rows, _RowAffine
    from rrr_pin.trajectory import from_params

    cfg = Config()
    smp = from_params(cfg.trajectory).sample_grid()
    rows = _platform_rows(cfg.robot, "none", smp.t, smp.pose, smp.twist, smp.acc)
    picks = np.arange(0, smp.t.shape[0], 37)
    aff = _RowAffine(rows.poly, picks)
    dyn = RRRDynamics(cfg.robot)
    rng = np.random.default_rng(4)
    for k in picks.tolist():
        s, sd = rng.uniform(-0.8, 0.8, 3), rng.uniform(-1, 1, 3)
        tau_c, b, f_c, c = (np.array(x) for x in aff(k, s.tolist(), sd.tolist()))
        ref = rows.poly.row(k).affine(s[None, :], sd[None, :])
        scale = 1.0 + np.abs(ref[0]).max()
        np.testing.assert_allclose(tau_c, ref[0][0], rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(b, ref[1][0], rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(f_c, ref[2][0], rtol=0, atol=1e-12 * (1 + np.abs(f_c).max()))
        np.testing.assert_allclose(c, ref[3][0], rtol=0, atol=1e-15)
        form = dyn.affine(smp.pose[k], smp.twist[k], smp.acc[k], s, sd, kin=rows.leg_kinematics(k))
        np.testing.assert_allclose(tau_c, form.tau0, rtol=0, atol=1e-9 * scale)
        np.testing.assert_allclose(b, np.diag(form.B), rtol=0, atol=1e-9 * scale)
        np.testing.assert_allclose(f_c, form.f0, rtol=0, atol=1e-9 * (1 + np.abs(f_c).max()))
    assert isinstance(rows.kin, batch.PlatformRows)


def test_motion_file_optimised_throughout_returns_over_its_length():
    """No time between optimised phases to measure a return by: the final smooth return
    spreads over the motion's own length (120 steps of the 121-row example), not the
    fastest return, and ends at rest."""
    from rrr_pin.params import config_from_dict

    root = Path(__file__).resolve().parents[1]
    cfg = config_from_dict(
        {"trajectory": {"motion": str(root / "examples" / "turning_motion.csv")}}
    )
    r = run(cfg)
    _check_law(r, cfg)
    _check_limits(r, cfg)
    sm = r.summary
    assert sm["returns"]["count"] == 1 and sm["unfinished_returns"] == 0
    assert sm["phase_steps"]["return"] == 120 and sm["steps"] == 241


def test_peak_before_rows_is_the_held_acceleration_peak(paper_dynamics):
    """summary.peak_tau_before_rows is the largest |tau| at t_k+1 under row k's held
    acceleration, recomputed here with Pinocchio's per-call inverse dynamics from the
    CSV columns (1e-9 relative: the run's batched arithmetic against Pinocchio, both at
    round-off; a wrong row pairing changes it by N m). Checked on the per-step run, where
    it is close to the rows' peak, and on the global peak plan, where it is not."""
    from rrr_pin.params import RedundancyParams

    for red in (RedundancyParams(), RedundancyParams(method="global", objective="peak")):
        res = run(Config(redundancy=red))
        c = res.columns
        col = lambda *names, c=c: np.column_stack([c[n] for n in names])  # noqa: E731
        pose, tw, ac = col("x", "y", "phi"), col("xd", "yd", "phid"), col("xdd", "ydd", "phidd")
        s, sd, sdd = col("s1", "s2", "s3"), col("sd1", "sd2", "sd3"), col("sdd1", "sdd2", "sdd3")
        peak = np.zeros(3)
        for k in range(len(c["t"]) - 1):
            r = paper_dynamics.inverse_dynamics(
                pose[k + 1], tw[k + 1], ac[k + 1], s[k + 1], sd[k + 1], sdd[k]
            )
            peak = np.maximum(peak, np.abs(r.tau))
        np.testing.assert_allclose(res.summary["peak_tau_before_rows"], peak, rtol=1e-9)


# ---------------------------------------------------------------------------------------
# The bound on a run's rows, those after the motion included (rrr_pin.run.rows_bound)


def _ramp_cruise_ramp(path: Path, n: int, dt: float = 1e-3) -> Path:
    """A motion file of n rows: 20 ``ramp`` rows at each end, ``cruise`` between (x
    creeping by 1 mm in all, so any n stays in reach). The smooth return after the last
    ramp is spread over the cruise's length: the run has about 2 n rows."""
    from rrr_pin.results import atomic_write_text, csv_text

    t = np.arange(n) * dt
    ramp = 20 * dt

    def smooth(x):
        x = np.clip(x, 0.0, 1.0)
        return x**3 * (10 - 15 * x + 6 * x * x)

    v = (1e-3 / t[-1]) * np.minimum(smooth(t / ramp), smooth((t[-1] - t) / ramp))
    x = 1.0 - np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * dt)])
    phase = np.where((t < ramp) | (t > t[-1] - ramp), "ramp", "cruise")
    rows = [
        [repr(float(a)), repr(float(b)), "0.4", "0.3", p]
        for a, b, p in zip(t, x, phase, strict=True)
    ]
    atomic_write_text(path, csv_text(["t", "x", "y", "phi", "phase"], rows))
    return path


def _motion_cfg(motion: Path, **red) -> Config:
    return Config(
        trajectory=TrajectoryParams(motion=str(motion), dt=1e-3),
        redundancy=RedundancyParams(**red),
    )


def test_rows_bound_is_the_smooth_runs_rows_and_bounds_the_fastest(tmp_path):
    """The smooth return after the last ramp takes exactly the longest gap (the cruise),
    then one hold row: the bound is the run's row count; under ``fastest`` it bounds it."""
    from rrr_pin.run import rows_bound
    from rrr_pin.trajectory import from_params

    motion = _ramp_cruise_ramp(tmp_path / "m.csv", 2001)
    for rule in ("smooth", "fastest"):
        cfg = _motion_cfg(motion, return_rule=rule)
        phase = np.asarray(from_params(cfg.trajectory).sample_grid().phase)
        n_grid, most = rows_bound(cfg, phase)
        res = run(cfg)
        assert n_grid == 2001
        if rule == "smooth":  # the gap (1,961 rows) is longer than any fastest return
            assert res.summary["steps"] == most == 2 * 2001 - 39
        else:
            assert 2001 < res.summary["steps"] <= most


def test_longest_return_steps_bounds_every_fastest_return():
    """From states spread over the admissible box (seeded; the edges included), with
    limits from a small to a large share of one step, no fastest return is longer."""
    from rrr_pin.errors import InfeasibleLimitsError
    from rrr_pin.redundancy.returning import longest_return_steps, plan_slider

    rng = np.random.default_rng(7)
    for _ in range(6):
        l2, v, a = 10 ** rng.uniform(-2, 0), 10 ** rng.uniform(-2, 0.5), 10 ** rng.uniform(0, 2)
        dt = (l2 / v + 2 * v / a) / rng.uniform(3, 60)  # 3 to 60 rows per return
        bound = longest_return_steps(l2, v, a, dt)
        longest = 0
        for s0 in np.linspace(-l2, l2, 5):
            for v0 in np.linspace(-v, v, 5):
                try:
                    p = plan_slider(float(s0), float(v0), None, l2, v, a, dt, "fastest")
                except InfeasibleLimitsError:  # no room to brake from this state
                    continue
                longest = max(longest, len(p.u))
        assert 0 < longest <= bound, (l2, v, a, dt)


def test_a_run_past_the_row_bound_is_refused_before_any_row(tmp_path, monkeypatch):
    """With MAX_ROWS lowered in-process (the proxy of a 999,999-row file's 1,999,960
    rows): the motion file's own rows are refused naming the file (exit status 6), a
    resampled grid naming trajectory.dt (2), before the reachability check, the grid
    rows' kinematics or the planner; at the bound itself the run goes through."""
    import rrr_pin.motion_file as motion_file
    import rrr_pin.run as run_module
    from rrr_pin.errors import ConfigError, InputFileError
    from rrr_pin.robots.three_rrr import ThreeRRR

    motion = _ramp_cruise_ramp(tmp_path / "m.csv", 2001)
    most = 2 * 2001 - 39
    monkeypatch.setattr(run_module, "MAX_ROWS", most - 1)

    def never(*args, **kwargs):
        raise AssertionError("computed before the row bound was checked")

    with monkeypatch.context() as m:
        m.setattr(ThreeRRR, "rows", never)
        m.setattr(motion_file, "check_reachable", never)
        with pytest.raises(InputFileError) as e:
            run(_motion_cfg(motion))  # dt = the file's step: the rows are the file's
        assert e.value.exit_code == 6
        assert str(e.value) == (
            f"{motion}: the run could have {most:,} rows (the motion's 2,001, then up to "
            f"{most - 2001:,} while the masses return to rest, return_rule = 'smooth'); at "
            f"most {most - 1:,} rows (the most a run may have)"
        )
        resampled = Config(trajectory=TrajectoryParams(motion=str(motion), dt=0.999e-3))
        with pytest.raises(ConfigError, match=r"^trajectory\.dt: the run could have 3,96"):
            run(resampled)
    monkeypatch.setattr(run_module, "MAX_ROWS", most)
    assert run(_motion_cfg(motion)).summary["steps"] == most


@pytest.mark.slow
def test_cli_refuses_a_run_past_the_row_bound_naming_dt(tmp_path):
    """A square at 2 mm/s, dt = 0.35 ms: 886,000 grid rows (inside the configuration's
    own bound) and about 170,000 after them (the return spread over a side's cruise):
    refused with status 2 naming trajectory.dt, nothing written."""
    cfg = tmp_path / "slow.toml"
    cfg.write_text("[trajectory]\nspeed = 0.002\ndt = 0.00035\n")
    out = tmp_path / "res"
    r = _cli("run", "--config", str(cfg), "--out", str(out), "--no-figures")
    assert r.returncode == 2, r.stderr
    err = r.stderr.strip().splitlines()
    assert len(err) == 1 and "trajectory.dt: the run could have 1," in err[0]
    assert err[0].endswith("at most 1,000,000 rows: increase trajectory.dt"), err[0]
    assert not out.exists()
