"""``rrr-pin study design``: the grid's files on the paper robot, the five-bar (one of
them on a 2-worker local cluster) and a ``urdf`` robot (the hand-written pen plotter, no
``robot.ms``: its grid over the limits, its rows against separate runs), resumption after
a kill, a design's global peak against a separate ``rrr-pin run``, the held robot never
beating the global plan, --refine and --target (also without a mass axis), and the
refusals (status 2, one line, nothing written)."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
import time
import types
from pathlib import Path

import pytest
from children import kill_group, spawn

ROOT = Path(__file__).resolve().parents[1]
EXE = str(Path(sys.executable).with_name("rrr-pin"))
FIVE_BAR = ROOT / "examples" / "five_bar.toml"
PLOTTER = ROOT / "examples" / "user_five_bar.toml"
FILES = ["design.csv", "design.md", "design.png", "study.json"]


def _study(args, cwd, timeout=300):
    return subprocess.run(
        [EXE, "study", "design", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=cwd,
    )


def _rows(path: Path):
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def _check_held_not_below_global(rows, n):
    # The global peak plan is never worse than holding the masses at s = 0 (a feasible
    # plan): its objective, the peak plus 1e-4 / (N m) x the mean of sum tau_i^2 (< 0.05
    # N m on these robots), is at most the held plan's. The held peak here is taken at
    # the rows only (the objective also counts the path's breakpoints), so 1 % of the
    # held peak covers both terms.
    for r in rows:
        held = max(float(r[f"held_peak_tau{i}"]) for i in range(1, n + 1))
        glob = max(float(r[f"global_peak_tau{i}"]) for i in range(1, n + 1))
        assert glob <= 1.01 * held, r


@pytest.mark.slow
def test_paper_grid_on_two_workers(tmp_path):
    """A 2 x 2 grid on the paper robot on a local cluster of 2 workers: the three files
    and study.json, one row per design with 3 actuators' peaks, the cut as documented."""
    r = _study(["--ms", "1,3", "--sdot-max", "1,3", "--workers", "2", "--out", "d"], tmp_path)
    assert r.returncode == 0, r.stderr
    out = tmp_path / "d"
    assert sorted(os.listdir(out)) == FILES  # the checkpoint went with the swap
    rows = _rows(out / "design.csv")
    assert len(rows) == 4 and all(x["status"] == "ok" and x["source"] == "grid" for x in rows)
    assert {(float(x["ms"]), float(x["sdot_max"])) for x in rows} == {
        (1.0, 1.0),
        (1.0, 3.0),
        (3.0, 1.0),
        (3.0, 3.0),
    }
    assert "global_peak_tau3" in rows[0] and "global_peak_tau4" not in rows[0]
    for x in rows:
        bare = max(float(x[f"bare_peak_tau{i}"]) for i in (1, 2, 3))
        glob = max(float(x[f"global_peak_tau{i}"]) for i in (1, 2, 3))
        # the cut is computed from the same two numbers: round-off only
        assert abs(float(x["cut_percent"]) - 100 * (1 - glob / bare)) < 1e-9
        assert x["converged"] == "true"
        assert x["binding"] in ("sdot_max", "sddot_max", "stroke", "none")
    _check_held_not_below_global(rows, 3)
    rec = json.loads((out / "study.json").read_text())
    assert rec["study"] == "design" and rec["options"]["ms"] == [1.0, 3.0]
    assert rec["options"]["sdot_max"] == [1.0, 3.0] and rec["options"]["refine"] == 0
    md = (out / "design.md").read_text()
    assert "## The best 4 designs" in md and md.count("\n| 1 |") + md.count("\n| 3 |") == 4


@pytest.mark.slow
def test_five_bar_grid_with_refine(tmp_path):
    """The five-bar (2 actuators) from --config, on two local workers; --refine 2 adds
    two designs, each the midpoint of two grid neighbours; the study's four files."""
    r = _study(
        ["--config", str(FIVE_BAR), "--ms", "0.5,1,2", "--refine", "2", "--out", "d"]
        + ["--workers", "2"],
        tmp_path,
    )
    assert r.returncode == 0, r.stderr
    for name in ("design.csv", "design.md", "design.png", "study.json"):
        assert (tmp_path / "d" / name).stat().st_size > 0, name
    rows = _rows(tmp_path / "d" / "design.csv")
    assert "global_peak_tau2" in rows[0] and "global_peak_tau3" not in rows[0]
    grid = [x for x in rows if x["source"] == "grid"]
    refined = [x for x in rows if x["source"] == "refine"]
    assert len(grid) == 3 and len(refined) == 2
    assert {float(x["ms"]) for x in refined} <= {0.75, 1.5}
    _check_held_not_below_global(rows, 2)
    rec = json.loads((tmp_path / "d" / "study.json").read_text())
    assert rec["parameters"]["robot"]["kind"] == "five_bar"
    assert rec["config"]["path"] == str(FIVE_BAR)


@pytest.mark.slow
def test_a_row_matches_a_separate_run(tmp_path):
    """A design's global peaks equal those of ``rrr-pin run`` with that design's
    configuration and the global peak method (summary.json's peak_tau and
    peak_tau_before_rows, the larger): the same computation in another process, so to
    1e-9 N m (round-off; the plans are deterministic)."""
    cfg = tmp_path / "c.toml"
    cfg.write_text(
        "[robot]\nms = 1.5\n[trajectory]\nspeed = 0.18\n"
        "[redundancy]\nsdot_max = 2.0\nsddot_max = 12.0\nstroke = 0.8\n"
    )
    r = _study(["--config", str(cfg), "--out", "d"], tmp_path)
    assert r.returncode == 0, r.stderr
    (row,) = _rows(tmp_path / "d" / "design.csv")
    assert (float(row["ms"]), float(row["speed"]), float(row["stroke"])) == (1.5, 0.18, 0.8)
    run = subprocess.run(
        [EXE, "run", "--config", str(cfg), "--method", "global", "--objective", "peak"]
        + ["--out", "run", "--no-figures"],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
    )
    assert run.returncode == 0, run.stderr
    sm = json.loads((tmp_path / "run" / "summary.json").read_text())
    for i in range(3):
        want = max(sm["peak_tau"][i], sm["peak_tau_before_rows"][i])
        assert abs(float(row[f"global_peak_tau{i + 1}"]) - want) < 1e-9
        assert abs(float(row[f"bare_peak_tau{i + 1}"]) - sm["peak_taubar"][i]) < 1e-9
    assert abs(float(row["sens_ms"]) - sm["global"]["sensitivity"]["ms"]) < 1e-9


@pytest.mark.slow
def test_a_killed_study_resumes(tmp_path):
    """A study killed (SIGKILL) once its checkpoint has rows: the next call keeps those
    rows (verbatim: a marker put in one survives) and plans only the rest."""
    args = ["--ms", "0.5:3:0.5", "--sddot-max", "8,16", "--out", "d"]
    p = spawn(
        [EXE, "study", "design", *args],
        cwd=tmp_path,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    ck = tmp_path / "d" / "design_checkpoint.csv"
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and p.poll() is None:
            if ck.exists() and len(_rows(ck)) >= 2:
                break
            time.sleep(0.05)
    finally:
        kill_group(p)
    kept = _rows(ck)
    assert 2 <= len(kept) < 12, "the study finished before it was killed"
    assert not (tmp_path / "d" / "design.csv").exists()
    # mark one kept row: a kept row is copied, not planned again
    with open(ck, newline="") as fh:
        text = fh.read()
    marked = kept[0]["global_wall_s"]
    ck.write_text(text.replace(marked, "123.5", 1))
    r = _study(args, tmp_path)
    assert r.returncode == 0, r.stderr
    assert f"{12 - len(kept)} planned now, {len(kept)} kept" in r.stdout
    rows = _rows(tmp_path / "d" / "design.csv")
    assert len(rows) == 12 and [x["global_wall_s"] for x in rows].count("123.5") == 1
    assert not ck.exists()


@pytest.mark.slow
def test_target_is_verified_by_a_re_plan(tmp_path):
    """--target: the design found reaches the peak by its own plan, planned here once
    more independently with ``run`` (the same numbers to 1e-9 N m), and is no larger
    than the grid design it started from."""
    from rrr_pin.params import Config, config_from_dict
    from rrr_pin.run import run
    from rrr_pin.studies.design import study_design
    from rrr_pin.studies.design_grid import design_dict
    from rrr_pin.studies.design_search import spec_size

    base = Config()
    res = study_design(base, {"ms": [1.0, 3.0]}, tmp_path / "d", target=6.0)
    (t,) = res.targets
    assert t.reachable and t.best is not None and t.best_row is not None
    assert float(t.best_row["global_peak"]) <= 6.0
    ref = {"ms": 3.0, "sdot_max": 1.0, "sddot_max": 8.0, "stroke": 1.0}
    assert spec_size(t.best, ref) <= spec_size(t.start, ref)
    assert len(t.steps) >= 1
    rep = run(config_from_dict(design_dict(base.to_dict(), t.best, "global"))).report
    peak = max(max(a, b) for a, b in zip(rep.peak_tau, rep.peak_tau_before_rows, strict=True))
    assert abs(peak - float(t.best_row["global_peak"])) < 1e-9 and peak <= 6.0
    # an unreachable target is reported, not an error
    res = study_design(base, {}, tmp_path / "e", target=0.5)
    assert not res.targets[0].reachable and res.targets[0].lowest_peak > 0.5


@pytest.mark.slow
@pytest.mark.parametrize(
    "args, words",
    [
        (["--ms", "a,b"], "--ms"),
        (["--ms", "0:1:1e-9"], "at most 10,000"),
        (["--sdot-max", "-1"], "--sdot-max"),
        (["--ms", "0:9999:1", "--sdot-max", "1:10:1"], "at most 50,000"),
        (["--target", "-1"], "--target"),
        (["--target", "abc"], "--target"),
        (["--refine", "100000"], "--refine"),
        (["--stroke", "2"], "redundancy.stroke"),
        (
            ["--config", str(ROOT / "examples" / "generic_3rrr.toml"), "--ms", "1,2"],
            "--ms: robot kind 'urdf' has no sliding mass robot.ms to vary",
        ),
        (["--config", str(PLOTTER), "--ms", "2.2"], "--ms: robot kind 'urdf' has no sliding"),
    ],
)
def test_refusals(tmp_path, args, words):
    """Bad or unbounded grids, a bad --target, a design the configuration refuses (a
    stroke longer than the track) and --ms for a robot without a sliding mass to vary (a
    ``urdf`` robot's masses are its file's): status 2, one line naming what, nothing
    written."""
    r = _study([*args, "--out", "d"], tmp_path, timeout=120)
    assert r.returncode == 2, r.stderr
    err = r.stderr.strip()
    assert len(err.splitlines()) == 1 and words in err, err
    assert "np." not in err
    assert os.listdir(tmp_path) == []


def test_a_kind_without_the_global_method_is_refused():
    """A mechanism that gives no effort polynomials (the base class's default) is
    refused naming robot.kind, before anything runs."""
    from rrr_pin.errors import ConfigError
    from rrr_pin.mechanism import Mechanism
    from rrr_pin.params import load_config
    from rrr_pin.studies.design_grid import check_design_config

    five = load_config(FIVE_BAR)
    cls = type(five.mechanism)
    toy = type("NoPolynomials", (cls,), {"effort_polynomials": Mechanism.effort_polynomials})
    mech = toy.__new__(toy)
    mech.__dict__.update(five.mechanism.__dict__)
    fake = types.SimpleNamespace(mechanism=mech, robot=five.robot, kind="toy")
    with pytest.raises(ConfigError, match="robot.kind: .*global method"):
        check_design_config(fake, "rrr-pin study design")
    check_design_config(five, "rrr-pin study design")  # the five-bar has it


def test_refine_and_the_option_bound_agree():
    """--refine's bound in the option table is the module's MAX_REFINE_DESIGNS."""
    from rrr_pin.cli import OPTION_BOUNDS
    from rrr_pin.studies.design_grid import MAX_REFINE_DESIGNS

    assert OPTION_BOUNDS[("study design", "--refine")].hi == MAX_REFINE_DESIGNS


def _run_peaks(cwd, out, *args):
    """summary.json of ``rrr-pin run`` on the pen plotter with ``args``."""
    r = subprocess.run(
        [EXE, "run", "--config", str(PLOTTER), *args, "--out", out, "--no-figures"],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=cwd,
    )
    assert r.returncode == 0, r.stderr
    return json.loads((cwd / out / "summary.json").read_text())


@pytest.mark.slow
def test_urdf_plotter_grid_without_a_mass(tmp_path):
    """The pen plotter (``[robot] kind = "urdf"``, no robot.ms) on a 2 x 2 grid over
    --sdot-max and --sddot-max with --refine 1: the four files, ms and sens_ms empty,
    every row's bare, held, per-step and global peaks equal to separate ``rrr-pin run``s
    of its configuration, the held robot never beating the global plan; a second call
    keeps every row (the empty cells read back)."""
    args = ["--config", str(PLOTTER), "--sdot-max", "0.05,1", "--sddot-max", "0.5,8"]
    args += ["--refine", "1", "--out", "d"]
    r = _study(args, tmp_path)
    assert r.returncode == 0, r.stderr
    out = tmp_path / "d"
    assert sorted(os.listdir(out)) == FILES
    rows = _rows(out / "design.csv")
    grid = [x for x in rows if x["source"] == "grid"]
    assert len(grid) == 4 and len(rows) == 5 and all(x["status"] == "ok" for x in rows)
    assert {(float(x["sdot_max"]), float(x["sddot_max"])) for x in grid} == {
        (0.05, 0.5),
        (0.05, 8.0),
        (1.0, 0.5),
        (1.0, 8.0),
    }
    assert all(x["ms"] == "" and x["sens_ms"] == "" for x in rows)
    assert all(x["sens_sdot_max"] != "" and x["converged"] == "true" for x in rows)
    assert "global_peak_tau2" in rows[0] and "global_peak_tau3" not in rows[0]
    # some limit binds on this grid (0.05 m/s and 0.5 m/s^2 are reached) and none at the
    # configuration's own limits (1 m/s, 8 m/s^2)
    binds = {(float(x["sdot_max"]), float(x["sddot_max"])): x["binding"] for x in grid}
    assert binds[(1.0, 8.0)] == "none" and binds[(0.05, 8.0)] == "sdot_max"
    assert binds[(1.0, 0.5)] == "sddot_max"
    _check_held_not_below_global(rows, 2)
    # The same design planned by ``rrr-pin run`` in another process: the same
    # computation, deterministic, so to 1e-9 N m (round-off; the csv holds round-trip
    # floats). The held robot is the run's baseline ``locked`` (the carriages at their
    # home value, 0), the bare one its baseline ``none``.
    locked = _run_peaks(tmp_path, "locked", "--baseline", "locked")
    for k, x in enumerate(grid):
        lim = ["--sdot-max", x["sdot_max"], "--sddot-max", x["sddot_max"], "--baseline", "none"]
        glob = _run_peaks(tmp_path, f"g{k}", *lim, "--method", "global", "--objective", "peak")
        qp = _run_peaks(tmp_path, f"q{k}", *lim)
        for i in range(2):
            want = max(glob["peak_tau"][i], glob["peak_tau_before_rows"][i])
            assert abs(float(x[f"global_peak_tau{i + 1}"]) - want) < 1e-9
            want = max(qp["peak_tau"][i], qp["peak_tau_before_rows"][i])
            assert abs(float(x[f"perstep_peak_tau{i + 1}"]) - want) < 1e-9
            assert abs(float(x[f"bare_peak_tau{i + 1}"]) - glob["peak_taubar"][i]) < 1e-9
            assert abs(float(x[f"held_peak_tau{i + 1}"]) - locked["peak_taubar"][i]) < 1e-9
        assert glob["global"]["sensitivity"]["ms"] is None
        assert abs(float(x["sens_sdot_max"]) - glob["global"]["sensitivity"]["sdot_max"]) < 1e-9
    rec = json.loads((out / "study.json").read_text())
    assert rec["options"]["ms"] is None and rec["options"]["sdot_max"] == [0.05, 1.0]
    assert rec["parameters"]["robot"]["kind"] == "urdf"
    md = (out / "design.md").read_text()
    assert "has no sliding mass robot.ms" in md and "ms [kg]" not in md
    assert "| sdot_max [m/s] | sddot_max [m/s^2] |" in md
    # resumed: every row kept, the empty ms cells read back as none
    r = _study(args, tmp_path)
    assert r.returncode == 0, r.stderr
    assert "0 planned now, 5 kept" in r.stdout
    assert _rows(out / "design.csv") == rows


def test_searches_without_a_mass_axis(tmp_path):
    """A robot without robot.ms (designs' ms None): --refine's midpoints and --target's
    walk never touch ms, the size counts the other three axes, design.md and design.png
    leave the mass out. The plans are a linear model here (the search's logic, not the
    planner's, is under test): peak = 10 - sdot_max - sddot_max / 8 - 2 stroke [N m]."""
    from rrr_pin.studies.design_grid import Design
    from rrr_pin.studies.design_output import design_md_text, draw_figure
    from rrr_pin.studies.design_search import refine_designs, spec_size, target_search

    def row(d):
        peak = 10.0 - d.sdot_max - d.sddot_max / 8 - 2 * d.stroke
        return {
            "ms": None,
            "sdot_max": d.sdot_max,
            "sddot_max": d.sddot_max,
            "stroke": d.stroke,
            "speed": d.speed,
            "status": "ok",
            "converged": "true",
            "global_peak": peak,
            "bare_peak": 10.0,
            "held_peak": 11.0,
            "perstep_peak": peak,
            "cut_percent": 100 * (1 - peak / 10.0),
            "sens_sdot_max": -1.0,
            "sens_sddot_max": -1 / 8,
            "sens_stroke": -2.0,
            "sens_ms": None,
            "binding": "stroke",
        }

    values = {"ms": [None], "sdot_max": [0.5, 1.0], "sddot_max": [8.0], "stroke": [0.9]}
    values["speed"] = [0.2]
    grid = {d: row(d) for d in (Design(None, 0.5, 8.0, 0.9, 0.2), Design(None, 1.0, 8.0, 0.9, 0.2))}
    (mid,) = refine_designs(values, grid, 5)
    assert mid == Design(None, 0.75, 8.0, 0.9, 0.2)
    ref = {"ms": None, "sdot_max": 1.0, "sddot_max": 8.0, "stroke": 0.9}
    assert spec_size(mid, ref) == 0.75 + 1.0 + 1.0  # ms counts nothing
    planned = []

    def plan(d):
        planned.append(d)
        return row(d)

    lower = {"ms": 0.0, "sdot_max": 1e-6, "sddot_max": 1e-6, "stroke": 1e-6}
    res = target_search(8.0, 0.2, grid, values, lower, plan)
    assert res.reachable and res.best is not None and res.best.ms is None
    assert planned and all(d.ms is None for d in planned)
    assert {s.axis for s in res.steps} <= {"sdot_max", "sddot_max", "stroke"}
    # the design taken reaches the target by its own plan, and is smaller than the start
    assert res.best_row["global_peak"] <= 8.0 and spec_size(res.best, ref) < spec_size(
        res.start, ref
    )
    rows = [*grid.values(), row(mid)]
    md = design_md_text(rows, "urdf", 5, 1, [res])
    assert "ms [kg]" not in md and "d/d ms" not in md and "has no sliding mass" in md
    assert "Smallest slider specification found: sdot_max" in md
    fig = draw_figure(rows, values)
    labels = [a.get_xlabel() for a in fig.axes if a.get_visible()]
    # the cut against sdot_max (the only axis with two values) and its Pareto front
    assert labels == ["sdot_max [m/s]", "sdot_max [m/s]"]


@pytest.mark.slow
def test_generic_3rrr_rows_equal_the_built_in(tmp_path):
    """The generic 3-RRR (``examples/generic_3rrr.toml``: the package's own URDF as a
    ``urdf`` robot, its masses the default 3-RRR's 3 kg) against the built-in 3-RRR on
    the same design: every peak, the held robot's included (the URDF kind's ``locked``
    baseline at the sliders' home 0 against the 3-RRR's masses held at s = 0), and the
    limits' sensitivities. Two models of one robot, the URDF one identified from
    Pinocchio: equal to 1e-9 of the bare peak (measured 3e-13 N m; the runs agree to
    4.6e-12 relative, docs/urdf.md)."""
    from rrr_pin.params import Config, load_config
    from rrr_pin.studies.design import study_design

    gen = study_design(
        load_config(ROOT / "examples" / "generic_3rrr.toml"), {"sdot_max": [0.3]}, tmp_path / "g"
    )
    own = study_design(Config(), {"sdot_max": [0.3]}, tmp_path / "r")
    (g,), (r,) = gen.rows, own.rows
    assert g["ms"] is None and r["ms"] == 3.0 and g["status"] == r["status"] == "ok"
    assert g["binding"] == r["binding"] == "sdot_max"
    tol = 1e-9 * r["bare_peak"]
    for case in ("bare", "held", "perstep", "global"):
        for i in (1, 2, 3):
            assert abs(g[f"{case}_peak_tau{i}"] - r[f"{case}_peak_tau{i}"]) < tol, (case, i)
    for k in ("sdot_max", "sddot_max", "stroke"):
        assert abs(g[f"sens_{k}"] - r[f"sens_{k}"]) < 1e-9, k
    assert g["sens_ms"] is None and r["sens_ms"] is not None
