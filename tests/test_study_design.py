"""``rrr-pin study design``: the grid's files on the paper robot and the five-bar (one of
them on a 2-worker local cluster), resumption after a kill, a design's global peak
against a separate ``rrr-pin run``, the held robot never beating the global plan,
--refine and --target, and the refusals (status 2, one line, nothing written)."""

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
    """The five-bar (2 actuators) from --config, in this process; --refine 2 adds two
    designs, each the midpoint of two grid neighbours."""
    r = _study(
        ["--config", str(FIVE_BAR), "--ms", "0.5,1,2", "--refine", "2", "--out", "d"], tmp_path
    )
    assert r.returncode == 0, r.stderr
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
        (["--config", str(ROOT / "examples" / "generic_3rrr.toml")], "robot.kind"),
    ],
)
def test_refusals(tmp_path, args, words):
    """Bad or unbounded grids, a bad --target, a design the configuration refuses (a
    stroke longer than the track) and a robot without a sliding mass ms to vary: status
    2, one line naming what, nothing written."""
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
