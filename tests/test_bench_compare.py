"""scripts/bench_compare.py, two trees of rrr_pin timed side by side: the whole run on
this repository twice (every case in the table, the ratios, identical outputs), its
refusals of a bad --before (one line, status 2, nothing measured), a child whose package
fails or comes from elsewhere, and the outputs' comparison on differing results."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCRIPT = ROOT / "scripts" / "bench_compare.py"


def _script():
    spec = importlib.util.spec_from_file_location("bench_compare", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _run(*args: str, timeout: float = 60):
    return subprocess.run(
        [sys.executable, str(SCRIPT), *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_same_tree_twice_prints_every_case_ratios_and_identical_outputs():
    # 900 s: on a fresh install each child's warm-up may compile the numba kernels
    r = _run(
        "--quick",
        "--repeat",
        "1",
        "--rounds",
        "1",
        "--before",
        str(ROOT),
        "--after",
        str(ROOT),
        timeout=900,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    out = r.stdout.splitlines()
    assert f"before: {ROOT.resolve()} (rrr_pin from {ROOT.resolve() / 'rrr_pin'}" in r.stdout
    assert any(line.startswith("load average (1, 5, 15 min): start ") for line in out)
    mod = _script()
    names = [n for n in mod.CASES if n not in mod.LONG_CASES]
    assert "global peak dt0.0025" not in r.stdout  # --quick leaves the long path out
    header = next(i for i, x in enumerate(out) if x.startswith("case") and "after/before" in x)
    rows = out[header + 1 : header + 1 + 3 * len(names)]
    # each case: its first quantity on the line naming it, then the run's wall time, then
    # the run's CPU time
    for k, name in enumerate(names):
        first, wall, cpu = (rows[3 * k + j].split() for j in range(3))
        assert " ".join(first[: len(name.split())]) == name, rows
        quantity = "us/optimised step" if name.startswith("qp") else "optimise [ms]"
        assert rows[3 * k][23:41].strip() == quantity, rows
        assert wall[:2] == ["run", "[ms]"], rows
        assert cpu[:3] == ["run", "CPU", "[ms]"], rows
        for cols in (first[-4:], wall[-4:], cpu[-4:]):
            before, after, ratio = (float(c) for c in cols[:3])
            assert before > 0 and after > 0
            # the printed ratio is after / before of the printed medians, to the
            # rounding of three decimals each (relative 2e-3 covers medians >= 1)
            assert ratio == pytest.approx(after / before, rel=2e-3, abs=2e-3)
            lo, hi = (float(c) for c in cols[3].split("-"))
            assert lo == hi == ratio  # one round: one ratio
    assert "before, after: medians of 1 samples per case and tree (1 rounds x 1 runs)" in r.stdout
    for name in names:
        # the outputs' table: the case's rows, optimised rows, iterations, objective
        line = next(x for x in out[header + 1 + 3 * len(names) :] if x.startswith(name))
        cols = line[len(name) :].split()
        assert int(cols[0]) > int(cols[1]) > 0
        assert cols[2] == ("-" if name.startswith("qp") else cols[2])
        assert float(cols[3]) > 0
    assert out[-1] == "outputs: identical"


@pytest.mark.parametrize("kind", ["missing", "file", "no package"])
def test_bad_before_is_refused_in_one_line(tmp_path, kind):
    target = tmp_path / "before"
    if kind == "file":
        target.write_text("not a tree\n")
    elif kind == "no package":
        (target / "rrr_pin").mkdir(parents=True)  # a folder, no __init__.py
    r = _run("--before", str(target))
    assert r.returncode == 2, r.stdout + r.stderr
    assert r.stdout == ""  # refused before any child ran
    reason = {
        "missing": "does not exist",
        "file": "is not a directory",
        "no package": "no rrr_pin package in it (no rrr_pin/__init__.py); give the root "
        "of an rrr_pin checkout",
    }[kind]
    assert r.stderr == f"error: --before {target}: {reason}\n"


def test_bad_repeat_is_refused(tmp_path):
    r = _run("--before", str(ROOT), "--repeat", "0")
    assert (r.returncode, r.stdout, r.stderr) == (2, "", "error: --repeat 0: must be >= 1\n")


def test_a_tree_whose_package_fails_to_import_is_named(tmp_path):
    (tmp_path / "rrr_pin").mkdir()
    (tmp_path / "rrr_pin" / "__init__.py").write_text('raise ImportError("broken tree")\n')
    r = _run("--before", str(tmp_path), "--rounds", "1", "--repeat", "1")
    assert r.returncode == 1, r.stdout + r.stderr
    assert r.stdout == ""
    assert r.stderr == (
        f"error: --before {tmp_path.resolve()}: the child failed (exit 1): "
        "ImportError: broken tree\n"
    )


def test_child_refuses_a_package_from_another_tree(tmp_path, capsys):
    # this process's rrr_pin is the repository's, not one under tmp_path
    assert _script().child([str(tmp_path), "1", "qp paper"]) == 2
    (line,) = capsys.readouterr().out.splitlines()
    error = json.loads(line)["error"]
    assert error.startswith("import rrr_pin gave ") and error.endswith(
        f", not a package under {tmp_path.resolve()}"
    )


def _result(objective: float, iterations: int) -> dict:
    out = {"steps": 679, "optimised steps": 238, "iterations": iterations, "objective": objective}
    return {"samples": {"c": {"optimise [ms]": [2.0]}}, "outputs": {"c": [out]}}


def test_report_names_each_output_that_differs():
    mod = _script()
    same = {"before": _result(7.5, 5), "after": _result(7.5, 5)}
    lines, differences = mod.report(["c"], [same], 1)
    assert differences == []
    assert lines[1].split() == ["c", "optimise", "[ms]", "2.000", "2.000", "1.000", "1.000-1.000"]
    other = {"before": _result(7.5, 5), "after": _result(7.500000000000001, 6)}
    _, differences = mod.report(["c"], [same, other], 1)
    assert differences == [
        "c: iterations 5 (before, sample 1) != 6 (after, sample 2)",
        "c: objective 7.5 (before, sample 1) != 7.500000000000001 (after, sample 2)",
    ]
