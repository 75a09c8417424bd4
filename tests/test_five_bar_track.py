"""``rrr-pin track`` on a five-bar run folder: the closed-loop forward dynamics of the
five-bar's replay tree under the saturated controller, with the masses following their
plan and on the bare five-bar (baseline ``none``), through the console script; and the
baseline trees the plant is built on."""

from __future__ import annotations

import csv
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rrr_pin.errors import MechanismError, ValidationError
from rrr_pin.forward_dynamics import ForwardDynamics
from rrr_pin.mechanism import Mechanism
from rrr_pin.robots.five_bar import FiveBar
from rrr_pin.robots.three_rrr import ThreeRRR
from rrr_pin.tracking_plant import BaselineRobot, Plant

EXE = str(Path(sys.executable).with_name("rrr-pin"))
#: Bound on one console-script call [s] (a five-bar track takes about 6 s idle).
TIMEOUT_S = 300
#: The five-bar's tracking.csv (its task x, y; two actuators, two sliders).
COLUMNS = (
    "t,x_plan,y_plan,x,y,xbar,ybar,s1,s2,tau_cmd1,tau_cmd2,tau1,tau2,f_cmd1,f_cmd2,f1,f2,"
    "taubar_cmd1,taubar_cmd2,taubar1,taubar2,path_error,path_error_bar,time_error,"
    "time_error_bar,saturated,saturated_bar"
).split(",")
#: Path error of an unsaturated track [m]. With no clipping and no initial error the
#: feedback only sees the integration error, so the plant reproduces the plan as
#: ``validate``'s replay does (RK4, 8 substeps; measured 1.2e-11 m for both robots,
#: validate's open-loop replay 6.3e-13 m): 1e-9 m leaves two decades for round-off
#: growth and is six decades below the millimetres a saturating rating costs.
UNSATURATED_PATH_ERROR_M = 1e-9


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([EXE, *args], capture_output=True, text=True, cwd=cwd, timeout=TIMEOUT_S)


@pytest.fixture(scope="module")
def five_bar_run(tmp_path_factory):
    """A five-bar qp run folder written by ``rrr-pin run --config examples/five_bar.toml``."""
    folder = tmp_path_factory.mktemp("five_bar_track")
    example = Path(__file__).parent.parent / "examples" / "five_bar.toml"
    shutil.copy(example, folder / "five_bar.toml")
    proc = _cli("run", "--config", "five_bar.toml", "--out", "run", cwd=folder)
    assert proc.returncode == 0, proc.stderr
    return folder / "run"


def _copy(run: Path, tmp_path: Path) -> Path:
    d = tmp_path / "run"
    shutil.copytree(run, d)
    return d


def _csv(path: Path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.mark.slow
def test_track_of_the_five_bar_with_an_unsaturating_rating(five_bar_run, tmp_path):
    d = _copy(five_bar_run, tmp_path)
    before = sorted(p.name for p in d.iterdir())
    r = _cli("track", "run", "--tau-max", "20", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert r.stderr == "" and "with masses" in r.stdout and "baseline (none)" in r.stdout
    assert sorted(p.name for p in d.iterdir()) == sorted(
        before + ["tracking.csv", "tracking.json", "tracking.png"]
    )
    js = json.loads((d / "tracking.json").read_text())
    assert js["tau_max"] == 20.0 and js["baseline"]["kind"] == "none"
    for block in (js["with_masses"], js["baseline"]):
        # no orientation in the five-bar's task: null, as validate reports it
        assert block["max_orientation_error_rad"] is None
        assert block["max_path_error_m"] <= UNSATURATED_PATH_ERROR_M
        assert block["max_time_error_m"] <= UNSATURATED_PATH_ERROR_M
        assert block["saturated_fraction"] == 0.0 and block["saturated_substep_fraction"] == 0.0
        # the closures held to round-off by the projection at every row (measured 4e-14 m)
        assert block["max_constraint_violation_m"] <= 1e-10
    # per actuator and slider: tau1, tau2, f1, f2 with the masses; tau1, tau2 baseline
    wm, base = js["with_masses"], js["baseline"]
    assert len(wm["peak_command"]) == 4 and len(base["peak_command"]) == 2
    assert len(wm["actuated_inertia_diagonal_at_start"]) == 4
    # the sliders' inertia is their mass, ms = 3 kg (round-off of the KKT inverse)
    assert wm["actuated_inertia_diagonal_at_start"][2:] == pytest.approx([3.0, 3.0], rel=1e-9)
    # the plan's peak torques stay under the rating (the run's peak |tau| is 11.6 N m)
    assert max(wm["peak_feedforward"][:2]) < 20.0 and max(base["peak_feedforward"]) < 20.0
    rows = _csv(d / "tracking.csv")
    assert list(rows[0].keys()) == COLUMNS
    traj = _csv(d / "trajectory.csv")
    assert len(rows) == len(traj)
    # unclipped, the applied torques are the commands, which are the plan's efforts up to
    # the feedback on integration errors (Lambda kp ~ 3e4 N m/rad times ~1e-11 rad)
    for k in (0, len(rows) // 2, len(rows) - 1):
        for i in (1, 2):
            assert float(rows[k][f"tau{i}"]) == float(rows[k][f"tau_cmd{i}"])
            assert float(rows[k][f"tau{i}"]) == pytest.approx(float(traj[k][f"tau{i}"]), abs=1e-5)
            assert float(rows[k][f"taubar{i}"]) == pytest.approx(
                float(traj[k][f"taubar{i}"]), abs=1e-5
            )
    assert (d / "tracking.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_track_of_the_five_bar_with_a_low_rating_saturates(five_bar_run, tmp_path):
    """At 3 N m both robots saturate (the plan's peaks: 11.6 N m with the masses, 5.9 N m
    baseline) and leave the path by millimetres or more (measured 0.51 m with the masses,
    17 mm baseline)."""
    d = _copy(five_bar_run, tmp_path)
    r = _cli("track", "run", "--tau-max", "3", "--no-figure", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    js = json.loads((d / "tracking.json").read_text())
    for block in (js["with_masses"], js["baseline"]):
        assert block["saturated_fraction"] > 0.0
        assert block["max_path_error_m"] > 1e-3  # a thousand times the unsaturated bound
        assert block["max_time_error_m"] >= block["max_path_error_m"]
        assert block["max_orientation_error_rad"] is None
        assert max(block["peak_command"][:2]) >= 3.0
    rows = _csv(d / "tracking.csv")
    for i in (1, 2):
        assert max(abs(float(row[f"tau{i}"])) for row in rows) <= 3.0  # clipped
        assert max(abs(float(row[f"taubar{i}"])) for row in rows) <= 3.0
    assert any(row["saturated"] == "1" for row in rows)
    assert not (d / "tracking.png").exists()


@pytest.mark.slow
def test_unstable_gains_are_refused_for_the_five_bar(five_bar_run, tmp_path):
    d = _copy(five_bar_run, tmp_path)
    before = sorted(p.name for p in d.iterdir())
    r = _cli("track", "run", "--tau-max", "20", "--kp", "1e8", cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "--kp: 1e+08 1/s^2 (with --kd 125.664 1/s) makes the closed-loop" in r.stderr
    assert sorted(p.name for p in d.iterdir()) == before


def test_baseline_trees_of_the_five_bar():
    mech = FiveBar()
    bare, locked = mech.baseline_replay_tree("none"), mech.baseline_replay_tree("locked")
    for tree in (bare, locked):
        plant = Plant(tree, lock_sliders=True)
        assert plant.n_base == 2 and plant.n_act == 2
        assert list(plant.act) == list(tree.actuated[:2])
    # the bare five-bar's sliders carry no mass; the locked ones carry ms
    masses = [
        [float(t.dynamics.model.inertias[j].mass) for j in range(t.dynamics.model.njoints)]
        for t in (bare, locked)
    ]
    assert sum(masses[1]) - sum(masses[0]) == pytest.approx(2 * mech.params.ms, rel=1e-12)
    plant = Plant(mech.replay_tree(), lock_sliders=False)
    assert plant.n_base == 2 and plant.n_act == 4
    # the baseline torques at a state are the rows' taubar of the same baseline
    pose, twist, acc = np.array([[0.3, 1.4]]), np.array([[0.1, -0.2]]), np.array([[1.0, 2.0]])
    for kind, tree in (("none", bare), ("locked", locked)):
        rows = mech.rows(np.zeros(1), pose, twist, acc, baseline=kind)
        # the same polynomials on the same numbers (round-off only)
        np.testing.assert_allclose(
            BaselineRobot(kind, tree).torques(pose[0], twist[0], acc[0]),
            rows.taubar[0],
            rtol=0,
            atol=1e-12,
        )
    assert ForwardDynamics(bare).nv == ForwardDynamics(locked).nv


class _NoBareTree(ThreeRRR):
    """The 3-RRR without its own baseline trees: the Mechanism's default."""

    kind = "no_bare_tree"
    baseline_replay_tree = Mechanism.baseline_replay_tree


def test_a_mechanism_without_a_bare_tree_refuses_baseline_none():
    with pytest.raises(MechanismError) as e:
        _NoBareTree().baseline_replay_tree("none")
    assert str(e.value) == (
        "mechanism 'no_bare_tree' has no replay tree of baseline 'none' (no torque-limited "
        "tracking for rrr-pin track)"
    )
    assert _NoBareTree().baseline_replay_tree("locked").sliders.shape == (3,)


def test_the_three_rrr_bare_tree_is_its_ms_0_model():
    # the 3-RRR's "none" tree (what track drives, issue 31: behind the Mechanism member
    # now) has massless sliders, which the forward dynamics refuses unless they are locked,
    # and its efforts at s = sd = sdd = 0 are the rows' taubar of baseline "none"
    robot = ThreeRRR()
    bare = robot.baseline_replay_tree("none")
    assert bare.massless_sliders and not robot.replay_tree().massless_sliders
    with pytest.raises(ValidationError, match="needs a sliding mass ms > 0"):
        ForwardDynamics(bare)
    assert ForwardDynamics(bare, massless_sliders=True).nv == ForwardDynamics(robot).nv
    pose = np.array([[0.05, -0.02, 0.1], [0.0, 0.03, -0.05]])
    twist = np.array([[0.1, 0.0, 0.2], [0.0, -0.1, 0.0]])
    acc = np.array([[0.5, -0.3, 1.0], [0.0, 0.2, -0.4]])
    rows = robot.state_rows(np.array([0.0, 0.005]), pose, twist, acc, "none")
    tau = BaselineRobot("none", bare).torques_many(pose, twist, acc)
    # the same closed-loop model by two routes (per call vs polynomials): round-off
    np.testing.assert_allclose(tau, rows.taubar, rtol=0, atol=1e-10)
