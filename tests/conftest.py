"""Shared fixtures and hypothesis strategies.

Session fixtures compute the expensive shared objects once for the whole test run (the
paper's robot model, the paper run); their arrays are read-only so that a test cannot
change what another test sees.
"""

from __future__ import annotations

import sys

import numpy as np
import pytest
from hypothesis import strategies as st

from rrr_pin.dynamics import RRRDynamics
from rrr_pin.errors import KinematicsError
from rrr_pin.kinematics import inverse_kinematics
from rrr_pin.params import Config, RobotParams


def _become_subreaper() -> None:
    """Make this test process the reaper of its orphans (Linux PR_SET_CHILD_SUBREAPER):
    a process a test's child left behind is reparented here instead of to init, so
    ``children.descendants(os.getpid())`` sees everything this run started, and nothing
    that another run or user has running on the machine."""
    if not sys.platform.startswith("linux"):
        return
    import ctypes

    pr_set_child_subreaper = 36
    ctypes.CDLL(None, use_errno=True).prctl(pr_set_child_subreaper, 1, 0, 0, 0)


_become_subreaper()

#: A robot unlike the paper's: other lengths, masses, explicit inertias, mixed modes.
OTHER_ROBOT = RobotParams(
    base_radius=1.2,
    platform_radius=0.3,
    l1=0.8,
    l2=1.1,
    m1=1.7,
    m2=0.9,
    ms=2.2,
    me=1.3,
    I1=0.11,
    I2=0.27,
    Ie=0.05,
    working_mode=(1, -1, 1),
)


@pytest.fixture
def terminal_sigint():
    """SIGINT handled as in a terminal user's Python (``default_int_handler``) for a test
    that sends it to this process: a suite started in the background (``nohup``, a CI
    runner) inherits it ignored, and the command line keeps an ignored signal ignored."""
    import signal

    saved = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, saved)


@pytest.fixture(scope="session")
def paper_dynamics() -> RRRDynamics:
    return RRRDynamics()


@pytest.fixture(scope="session")
def other_dynamics() -> RRRDynamics:
    return RRRDynamics(OTHER_ROBOT)


@pytest.fixture(scope="session")
def paper_run():
    """``rrr_pin.run.run(Config())``: the paper's experiment with the defaults, computed
    once per session; every column is a read-only array."""
    from rrr_pin.run import run

    result = run(Config())
    for column in result.columns.values():
        column.flags.writeable = False
    return result


def _finite(lo: float, hi: float):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


def vec3(lo: float, hi: float):
    return st.tuples(_finite(lo, hi), _finite(lo, hi), _finite(lo, hi)).map(np.array)


@st.composite
def motion_states(draw, robot: RobotParams, centre=(1.0, 0.6)):
    """Random reachable, non-singular state: pose, twist, acc, s, sd, sdd."""
    pose = np.array(
        [
            draw(_finite(centre[0] - 0.3, centre[0] + 0.3)),
            draw(_finite(centre[1] - 0.3, centre[1] + 0.3)),
            draw(_finite(-0.5, 0.5)),
        ]
    )
    try:
        inverse_kinematics(robot, pose)
    except KinematicsError:
        from hypothesis import reject

        reject()
    twist = draw(vec3(-0.5, 0.5))
    acc = draw(vec3(-5.0, 5.0))
    s = draw(vec3(-robot.l2, robot.l2))
    sd = draw(vec3(-1.5, 1.5))
    sdd = draw(vec3(-10.0, 10.0))
    return pose, twist, acc, s, sd, sdd


# ------------------------------------------------------------------ keeping the fast tier fast

#: A test not marked ``slow`` whose setup and call take longer than this [s] is listed at
#: the end of the run, as a candidate for ``@pytest.mark.slow`` (wall time: on a loaded
#: machine everything looks slower, so judge on an idle one).
SLOW_CANDIDATE_S = 1.0
_unmarked_slow: dict = {}


def pytest_runtest_logreport(report):
    if report.when in ("setup", "call") and "slow" not in report.keywords:
        _unmarked_slow[report.nodeid] = _unmarked_slow.get(report.nodeid, 0.0) + report.duration


def pytest_terminal_summary(terminalreporter):
    slow = sorted(((d, n) for n, d in _unmarked_slow.items() if d > SLOW_CANDIDATE_S), reverse=True)
    if slow:
        terminalreporter.section("tests over 1 s not marked slow")
        for d, n in slow:
            terminalreporter.write_line(f"{d:6.2f} s  {n}")
