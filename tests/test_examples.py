"""The scripts in examples/ run as a user would run them and print what they claim.

Each example asserts its own checks; here each one runs in a fresh interpreter (so it
cannot lean on this test session's imports or state) and its printed figures are read
back and judged again, so an example that silently stopped checking would still fail.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
#: Generous bound on one example's run time [s] (about 1 s each on an idle 2-core machine).
TIMEOUT_S = 300


def run_example(name: str) -> str:
    """Run ``examples/<name>`` from a scratch directory and return its stdout."""
    path = EXAMPLES / name
    assert path.is_file(), f"missing example {path}"
    r = subprocess.run(
        [sys.executable, str(path)],
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
        cwd=EXAMPLES.parent / "tests",
    )
    assert r.returncode == 0, f"{name} failed:\n{r.stdout}\n{r.stderr}"
    return r.stdout


def number_after(text: str, label: str) -> float:
    """The first number printed after ``label``."""
    m = re.search(re.escape(label) + r"[^0-9+-]*([-+]?[0-9.]+(?:e[-+]?[0-9]+)?)", text)
    assert m, f"no number after {label!r} in:\n{text}"
    return float(m.group(1))


def test_every_example_is_tested():
    tested = {"backend_api.py", "custom_robot.py", "custom_path.py", "mechanism_toy_arms.py"}
    assert {p.name for p in EXAMPLES.glob("*.py")} == tested


def test_backend_api():
    out = run_example("backend_api.py")
    tau = [float(v) for v in re.search(r"tau \[N m\]:\s*\[([^\]]*)\]", out).group(1).split()]
    assert len(tau) == 3 and max(abs(v) for v in tau) > 0.1  # a real, non-trivial state
    # the affine form is exact and B is the hand-derived diagonal: round-off of O(10) N m
    assert number_after(out, "affine form vs direct call: max difference") <= 1e-12
    assert number_after(out, "on the diagonal: max difference") <= 1e-12
    # the efforts are quadratic in (s, sd) and affine in sdd, so central differences have
    # no truncation error: only round-off / h (about 1e-16 * 10 / 1e-6) remains
    assert number_after(out, "max relative difference") <= 1e-7
    # two formulations (closed-form polynomials, Pinocchio) on 200 states of O(10) efforts
    assert number_after(out, "vs one call each: max difference") <= 1e-9


def test_custom_robot():
    out = run_example("custom_robot.py")
    for i in (1, 2, 3):
        assert f"closure loop{i}: leg{i}_tip == platform_vertex{i} (point)" in out
    assert "nq = 13, nv = 12" in out
    m = re.search(r"closure residuals: ([0-9.e+-]+) m, ([0-9.e+-]+) m/s, ([0-9.e+-]+) m/s\^2", out)
    assert m and max(float(g) for g in m.groups()) <= 1e-12  # round-off of O(1) values
    peaks = re.findall(r"actuator \d: ([0-9.]+) / ([0-9.]+)", out)
    assert len(peaks) == 3
    # with lambda 0.5 the masses cut every optimised-row peak below the locked robot's
    assert all(float(tau) < float(bar) for tau, bar in peaks)
    assert number_after(out, "largest |s|") <= 1.1


def test_custom_path():
    out = run_example("custom_path.py")
    assert re.search(r"^triangle: \d+ rows", out, re.M)
    assert re.search(r"^circle: \d+ rows", out, re.M)
    assert number_after(out, "start-to-end gap of the platform centre:") <= 1e-12
    assert number_after(out, "from the circle:") <= 1e-12
    # lambda 0.3 on the triangle: the optimised rows' peaks are below the bare robot's
    line = re.search(r"triangle:.*\n\s*optimised rows, [^:]*: (.*)", out).group(1)
    pairs = re.findall(r"([0-9.]+) / ([0-9.]+)", line)
    assert len(pairs) == 3 and all(float(a) < float(b) for a, b in pairs)


def test_example_motion_is_kept():
    # `make demo` and the README run `rrr-pin torques examples/motion.csv`
    assert (EXAMPLES / "motion.csv").is_file()


def test_mechanism_toy_arms():
    """The worked example of docs/mechanisms.md: a mechanism from outside the package,
    registered and planned by the per-step planner."""
    out = run_example("mechanism_toy_arms.py")
    assert "mechanism toy_arms: sizes (2, 3, 2), stroke 0.3 m" in out
    # nested central differences (h = 1e-5, 1e-4) of O(10) efforts: ~1e-7 of round-off
    assert number_after(out, "momentum: max relative difference") <= 1e-5
    assert "rows: 451 (200 optimised)" in out
    objective = number_after(out, "objective:")
    assert objective < 0.7 * number_after(out, "held at 0:")
    # the limits hold to the planner's relative round-off, and are reached
    for label, limit in (("largest |s|:", 0.3), ("largest |sd|:", 1.0), ("largest |sdd|:", 20.0)):
        assert 0.99 * limit <= number_after(out, label) <= limit * (1 + 1e-9)
    assert number_after(out, "largest |s|, |sd|") == 0.0 and "phase hold" in out
    # L-BFGS-B stops at ~1e-12 relative of the QP optimum: the planner is not worse
    assert number_after(out, "max relative excess") <= 1e-9
