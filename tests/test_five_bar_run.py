"""The five-bar through the configuration and the command line (``[robot] kind =
"five_bar"``): its run, its result table and summary, ``viz``'s page, ``validate`` and
``track`` (its motion files, waypoints and torques: tests/test_five_bar_motion.py;
validate's report: tests/test_five_bar_validate.py; track's files:
tests/test_five_bar_track.py)."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rrr_pin.errors import ConfigError
from rrr_pin.params import Config, TrajectoryParams, config_from_dict
from rrr_pin.redundancy.task_plan import TaskMotion, plan_task
from rrr_pin.robots.five_bar import FiveBar, FiveBarParams
from rrr_pin.run import run
from rrr_pin.trajectory import from_params

#: Bound on one console-script call [s] (about 2 s idle).
TIMEOUT_S = 300
#: The five-bar's result table (the contract of its trajectory.csv).
COLUMNS = (
    "t,x,y,xd,yd,xdd,ydd,theta1,theta2,beta1,beta2,s1,s2,sd1,sd2,sdd1,sdd2,"
    "tau1,tau2,taubar1,taubar2,f1,f2,phase"
).split(",")


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "rrr_pin", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=TIMEOUT_S,
    )


@pytest.fixture(scope="module")
def five_bar_run(tmp_path_factory):
    """A five-bar run folder written by ``rrr-pin run`` from a configuration that names
    only the kind."""
    folder = tmp_path_factory.mktemp("five_bar")
    (folder / "five_bar.toml").write_text('[robot]\nkind = "five_bar"\n')
    proc = _cli("run", "--config", "five_bar.toml", "--out", "run", cwd=folder)
    assert proc.returncode == 0, proc.stderr
    return folder, proc


def test_config_of_kind_five_bar():
    cfg = config_from_dict({"robot": {"kind": "five_bar", "ms": 2.0}})
    assert cfg.kind == "five_bar" and isinstance(cfg.robot, FiveBarParams)
    assert cfg.robot.ms == 2.0 and isinstance(cfg.mechanism, FiveBar)
    # the five-bar's default path starts in its own workspace
    assert cfg.trajectory.start == (0.335, 1.345)
    given = config_from_dict({"robot": {"kind": "five_bar"}, "trajectory": {"start": [0.3, 1.3]}})
    assert given.trajectory.start == (0.3, 1.3)
    d = cfg.to_dict()["robot"]
    assert list(d) == [
        "kind", "base_distance", "l1", "l2", "m1", "m2", "ms", "me", "I1", "I2", "working_mode"
    ]  # fmt: skip
    assert d == cfg.mechanism.summary_parameters()
    # a summary's parameters read back as the same configuration
    assert config_from_dict(cfg.to_dict()) == cfg


def test_five_bar_table_refuses_3rrr_keys():
    with pytest.raises(ConfigError) as e:
        config_from_dict({"robot": {"kind": "five_bar", "platform_radius": 0.2}})
    assert e.value.key == "robot.platform_radius"
    assert str(e.value).startswith("robot.platform_radius: unknown key (known: I1, I2, base_")


@pytest.mark.slow
def test_run_writes_the_five_bar_table(five_bar_run):
    folder, proc = five_bar_run
    out = folder / "run"
    with open(out / "trajectory.csv", newline="") as fh:
        header = next(csv.reader(fh))
    assert header == COLUMNS
    assert sorted(p.name for p in out.iterdir()) == [
        "fig2_position.png", "fig3_speed.png", "fig4_torques.png", "fig5_sliders.png",
        "summary.json", "trajectory.csv",
    ]  # fmt: skip
    summary = json.loads((out / "summary.json").read_text())
    assert summary["parameters"]["robot"]["kind"] == "five_bar"
    assert len(summary["peak_tau"]) == len(summary["peak_taubar"]) == 2
    # one line per actuator in the printed table
    assert proc.stdout.count("\n   1 ") == 1 and "\n   2 " in proc.stdout
    assert "\n   3 " not in proc.stdout


def test_run_is_plan_task_on_the_same_motion():
    """The configuration route and the row-by-row route plan the same rows: the same
    arithmetic, so the same bits."""
    cfg = config_from_dict({"robot": {"kind": "five_bar"}})
    cols = run(cfg).columns
    smp = from_params(cfg.trajectory).sample_grid()
    assert not np.any(smp.pose[:, 2]) and not np.any(smp.acc[:, 2])  # the square keeps phi 0
    motion = TaskMotion(smp.t, smp.pose[:, :2], smp.twist[:, :2], smp.acc[:, :2], smp.phase)
    task = plan_task(cfg.mechanism, motion, cfg)
    for i in (1, 2):
        assert np.array_equal(task.plan.s[:, i - 1], cols[f"s{i}"])
        assert np.array_equal(task.tau[:, i - 1], cols[f"tau{i}"])
        assert np.array_equal(task.taubar[:, i - 1], cols[f"taubar{i}"])
    # every limit on every row (the planner's relative round-off, 1e-9 of the limit)
    red = cfg.redundancy
    s = np.column_stack([cols["s1"], cols["s2"]])
    sd = np.column_stack([cols["sd1"], cols["sd2"]])
    sdd = np.column_stack([cols["sdd1"], cols["sdd2"]])
    assert np.abs(s).max() <= cfg.stroke * (1 + 1e-9)
    assert np.abs(sd).max() <= red.sdot_max * (1 + 1e-9)
    assert np.abs(sdd).max() <= red.sddot_max * (1 + 1e-9)
    assert cols["phase"][-1] == "hold" and not np.any(s[-1]) and not np.any(sd[-1])


def test_a_path_that_turns_phi_is_refused():
    cfg = Config(robot=FiveBarParams(), trajectory=TrajectoryParams(start=(0.335, 1.345), phi=0.1))
    with pytest.raises(ConfigError) as e:
        run(cfg)
    assert e.value.key == "trajectory.phi"
    assert (
        "mechanism 'five_bar' has no phi: the motion gives phi = 0.1 at t = 0.0 s; keep it 0"
        in str(e.value)
    )


@pytest.mark.slow
def test_track_follows_the_five_bar(five_bar_run):
    """``rrr-pin track RUN`` no longer refuses the five-bar: it writes tracking.json (and
    its csv) beside the run (tests/test_five_bar_track.py checks what they hold)."""
    folder, _ = five_bar_run
    before = sorted(p.name for p in (folder / "run").iterdir())
    proc = _cli("track", "run", "--tau-max", "20", "--no-figure", cwd=folder)
    assert proc.returncode == 0, proc.stderr
    report = json.loads((folder / "run" / "tracking.json").read_text())
    assert report["with_masses"]["max_orientation_error_rad"] is None
    assert report["with_masses"]["saturated_fraction"] == 0.0
    for name in ("tracking.json", "tracking.csv"):  # the folder as the other tests expect
        (folder / "run" / name).unlink()
    assert sorted(p.name for p in (folder / "run").iterdir()) == before


@pytest.mark.slow
def test_validate_judges_the_five_bar(five_bar_run):
    """``rrr-pin validate RUN`` no longer refuses the five-bar: it writes validation.json
    beside the run and passes (tests/test_five_bar_validate.py checks what it holds)."""
    folder, _ = five_bar_run
    proc = _cli("validate", "run", "--engine", "pinocchio", cwd=folder)
    assert proc.returncode == 0, proc.stderr
    report = json.loads((folder / "run" / "validation.json").read_text())
    assert report["passed"] is True and report["failures"] == []
    (folder / "run" / "validation.json").unlink()  # the folder as the other tests expect


@pytest.mark.slow
def test_viz_draws_the_five_bar(five_bar_run):
    """``rrr-pin viz RUN --html`` writes the five-bar's page and nothing in the run
    (tests/test_visualization.py renders it and checks the drawing)."""
    pytest.importorskip("meshcat", reason="meshcat is not installed (pip install 'rrr-pin[viz]')")
    folder, _ = five_bar_run
    before = sorted(p.name for p in (folder / "run").iterdir())
    proc = _cli("viz", "run", "--html", "view.html", cwd=folder)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "wrote view.html (self-contained page, plays offline)"
    text = (folder / "view.html").read_text(encoding="utf-8")
    assert "new MeshCat.Viewer" in text and "<script src" not in text
    assert sorted(p.name for p in (folder / "run").iterdir()) == before


@pytest.mark.slow
@pytest.mark.parametrize(
    "redundancy",
    [
        {},  # the default run: the sliders cancel the torque error, no limit active
        {"lambda": 0.0, "sddot_max": 1.0},  # the acceleration limit active on most rows
    ],
)
def test_slsqp_agrees_with_the_closed_form(redundancy):
    """The paper's method on the five-bar: SLSQP on Pinocchio's closed-loop inverse
    dynamics of the five-bar's tree at every evaluation (finite-difference gradients),
    and the per-step closed form on the exact affine form, solve the same step problem.

    Tolerance: SLSQP stops at ``SLSQP_FTOL`` = 1e-12 (N m)^2 on the objective, so each
    step's torques may sit up to sqrt(1e-12) = 1e-6 N m from the exact optimum's, and
    its accelerations as far as the torques' slope (ms l1 sin(beta - theta) ~ 1 N m per
    m/s^2) allows: every column to 1e-6 of its largest magnitude (measured: 4e-8 at most,
    on sdd and tau of the default run), and the objectives to the same, plus
    SLSQP_FTOL per optimised row (the default's objective is ~1e-16 for the closed form)."""
    from rrr_pin.redundancy.slsqp import SLSQP_FTOL

    base = {"robot": {"kind": "five_bar"}}
    qp = run(config_from_dict({**base, "redundancy": redundancy}))
    sl = run(config_from_dict({**base, "redundancy": {**redundancy, "method": "slsqp"}}))
    assert sl.summary["solver"] == "scipy-slsqp" and sl.summary["solver_failures"] == 0
    assert list(sl.columns) == list(qp.columns) == COLUMNS
    assert list(sl.columns["phase"]) == list(qp.columns["phase"])
    for name in COLUMNS[1:-1]:
        a, b = np.asarray(qp.columns[name]), np.asarray(sl.columns[name])
        assert np.abs(a - b).max() <= 1e-6 * max(np.abs(a).max(), 1.0), name
    rows = int(np.isin(np.asarray(qp.columns["phase"]), ("ramp", "corner")).sum())
    j_qp, j_sl = qp.summary["objective"], sl.summary["objective"]
    assert abs(j_sl - j_qp) <= 1e-6 * j_qp + SLSQP_FTOL * rows
    assert sl.summary["limit_active"] == qp.summary["limit_active"]
    if redundancy:  # the constrained case is one: the limit is active on most rows
        assert qp.summary["limit_active"]["sddot_max"] > rows // 2


@pytest.mark.slow
def test_global_peak_from_the_configuration():
    """The global peak plan of the default five-bar through run(): every limit on every
    row, at rest at the end, and its peak (rows, just before them and at the path's
    breakpoints, as the objective counts them) no worse than the masses held at s = 0,
    a feasible plan (the SCP's stopping tolerance, 1e-5 relative, as the margin)."""
    cfg = config_from_dict(
        {"robot": {"kind": "five_bar"}, "redundancy": {"method": "global", "objective": "peak"}}
    )
    result = run(cfg)
    cols, summary = result.columns, result.summary
    assert summary["converged"] is True
    red = cfg.redundancy
    for p, limit in (("s", cfg.stroke), ("sd", red.sdot_max), ("sdd", red.sddot_max)):
        values = np.column_stack([cols[f"{p}1"], cols[f"{p}2"]])
        assert np.abs(values).max() <= limit * (1 + 1e-9)
    held = config_from_dict({"robot": {"kind": "five_bar"}, "redundancy": {"baseline": "locked"}})
    held_peak = max(run(held).summary["peak_taubar"])
    assert summary["objective"] <= held_peak * (1 + 1e-5)
    assert max(summary["peak_tau"]) <= summary["objective"] * (1 + 1e-9)


def test_the_example_configuration_is_the_default_five_bar():
    """examples/five_bar.toml spells out the defaults: the same configuration as the
    kind alone."""
    from rrr_pin.params import load_config

    example = Path(__file__).resolve().parent.parent / "examples" / "five_bar.toml"
    assert load_config(example) == config_from_dict({"robot": {"kind": "five_bar"}})
