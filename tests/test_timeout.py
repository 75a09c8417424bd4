"""Every test is bounded: the project's pytest configuration (pytest-timeout, thread
method) fails a hung test in minutes, names it and shows where it hung, and the rest of
the run goes on. Proved on a test that hangs the way the suite once did: reading a
child's output that never ends."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest

PYPROJECT = Path(__file__).resolve().parents[1] / "pyproject.toml"

HANGING = """
import os, subprocess, sys, time

def test_reads_a_child_that_never_ends(tmp_path):
    child = subprocess.Popen(
        [sys.executable, "-c", "import time; time.sleep(3600)"],
        stdout=subprocess.PIPE, start_new_session=True,
    )
    with open(os.environ["HANG_PID_FILE"], "w") as f:
        f.write(str(child.pid))
    child.stdout.read()  # the child neither writes nor exits: blocks for ever

def test_after_it():
    assert True
"""


@pytest.fixture
def hanging_suite(tmp_path):
    test = tmp_path / "test_hang.py"
    test.write_text(HANGING)
    pid_file = tmp_path / "child.pid"
    yield test, pid_file
    if pid_file.is_file():  # the hung test's child, by its own pid
        try:
            os.killpg(int(pid_file.read_text()), signal.SIGKILL)
        except ProcessLookupError:
            pass


def _run(test: Path, pid_file: Path, *args: str) -> subprocess.CompletedProcess:
    # the project's configuration (-c pyproject.toml: timeout method and all), with the
    # bounds shortened from 290 s (stack dump) and 300 s (end) so the proof takes seconds
    cmd = [sys.executable, "-m", "pytest", "-c", str(PYPROJECT), f"--rootdir={test.parent}"]
    cmd += ["-p", "no:cacheprovider", "-o", "timeout=4", "-o", "faulthandler_timeout=2"]
    cmd += [*args, str(test)]
    env = {**os.environ, "HANG_PID_FILE": str(pid_file)}
    return subprocess.run(
        cmd, cwd=test.parent, env=env, capture_output=True, text=True, timeout=120
    )


def test_configured_bound_is_300_s():
    if sys.version_info >= (3, 11):
        import tomllib
    else:
        import tomli as tomllib

    opts = tomllib.loads(PYPROJECT.read_text())["tool"]["pytest"]["ini_options"]
    assert opts["timeout"] == 300 and opts["timeout_method"] == "thread"
    assert opts["faulthandler_timeout"] == 290


@pytest.mark.slow
def test_a_hung_test_fails_with_its_name_and_stack(hanging_suite):
    test, pid_file = hanging_suite
    r = _run(test, pid_file)
    out = r.stdout + r.stderr
    print(out[-3000:])
    assert r.returncode != 0
    assert "Timeout" in out and "test_reads_a_child_that_never_ends" in out
    assert "child.stdout.read()" in out  # the stack shows where it hung


@pytest.mark.slow
def test_under_xdist_the_run_goes_on(hanging_suite):
    """As `make test` runs the suite: the worker that hung is replaced, the other tests
    still run, the run fails naming the hung test."""
    pytest.importorskip("xdist")
    test, pid_file = hanging_suite
    r = _run(test, pid_file, "-n", "1")
    out = r.stdout + r.stderr
    print(out[-3000:])
    assert r.returncode == 1
    assert "test_reads_a_child_that_never_ends" in out and "crashed" in out
    assert "1 failed, 1 passed" in out
    # faulthandler's dump, before the worker ended: the hung test's frame
    assert re.search(r'test_hang\.py", line 11 in test_reads_a_child_that_never_ends', out)
