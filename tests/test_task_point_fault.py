"""``Mechanism.task_point_fault``, the one route of every robot's path and motion-file
checks: waypoint and DXF paths of the five-bar and of the URDF kind are checked along the
path before a run, their refusals naming the waypoint segment or the drawing entity as
the 3-RRR's do (exit 3, nothing written); the default member (on ``rows``) finds what the
five-bar's and the 3-RRR's closed-form overrides find on the same points."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_five_bar_motion import _cli, _refused  # the console script's call and refusal

from rrr_pin.errors import KinematicsError, ParallelSingularityError, UnreachablePoseError
from rrr_pin.mechanism import Mechanism
from rrr_pin.params import config_from_dict
from rrr_pin.robots.five_bar import FiveBar
from rrr_pin.robots.three_rrr import ThreeRRR
from rrr_pin.trajectory import from_params

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
#: A five-bar waypoint path whose segment 1 runs out of reach: the default five-bar's
#: legs (l1 = l2 = 1 m from G1 = (0, 0), G2 = (0.5, 0)) reach at most 2 m, and (2.5, 1.31)
#: is 2.83 m from G1.
FAR_POINTS = [[0.17, 1.31], [0.33, 1.31], [2.5, 1.31]]


class _RowsOnly(FiveBar):
    """The five-bar with the default (rows-based) member instead of its override."""

    task_point_fault = Mechanism.task_point_fault


class _RowsOnly3(ThreeRRR):
    """The 3-RRR with the default member."""

    task_point_fault = Mechanism.task_point_fault


def _run_refused(tmp_path: Path, toml: str, *parts: str) -> None:
    """``rrr-pin run --config`` of ``toml`` exits 3 with ``parts`` in its one line, and
    writes no output folder."""
    (tmp_path / "cfg.toml").write_text(toml)
    r = _cli("run", "--config", "cfg.toml", "--out", "out", "--no-figures", cwd=tmp_path)
    _refused(r, 3, *parts)
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_five_bar_waypoint_out_of_reach_is_refused_naming_the_segment(tmp_path):
    _run_refused(
        tmp_path,
        '[robot]\nkind = "five_bar"\n[trajectory]\npath = "waypoints"\n'
        f"points = {FAR_POINTS}\ncorner_radius = 0.01\n",
        "on waypoint segment 1 (point 1 to 2)",
        "leg 1, pose (x=",
        "outside the reach [0, 2] m",
    )


@pytest.mark.slow
def test_five_bar_dxf_part_out_of_reach_is_refused_naming_the_entity(tmp_path):
    # the part (about 0.1 m across) placed at x = 2.5 m: beyond the legs' 2 m
    _run_refused(
        tmp_path,
        '[robot]\nkind = "five_bar"\n[trajectory]\npath = "dxf"\n'
        f'file = "{EXAMPLES / "part.dxf"}"\nplacement = [2.5, 1.3]\ncorner_radius = 0.008\n'
        "speed = 0.1\n",
        f"{EXAMPLES / 'part.dxf'}: drawing point (",
        ") mm on LINE #",
        ", placed at (",
        "outside the reach",
    )


@pytest.mark.slow
def test_urdf_pen_plotter_waypoint_out_of_reach_is_refused_naming_the_segment(tmp_path):
    text = (EXAMPLES / "user_five_bar.toml").read_text()
    head = text.split("[trajectory]")[0].replace(
        'urdf = "user_five_bar.urdf"', f'urdf = "{EXAMPLES / "user_five_bar.urdf"}"'
    )
    _run_refused(
        tmp_path,
        head + '[trajectory]\npath = "waypoints"\npoints = [[0.30, 1.10], [0.34, 1.10], '
        "[3.0, 1.10]]\ncorner_radius = 0.01\n",
        "on waypoint segment 1 (point 1 to 2)",
        "the closures and the task cannot be solved",
    )


def test_five_bar_path_through_its_parallel_singularity_is_named():
    """x = 0.25 m from y = 0.75 down to 0.60 m passes the distal links' alignment near
    y = 0.661 m: the point checked there (1 mm apart) is refused, naming the segment."""
    cfg = config_from_dict(
        {
            "robot": {"kind": "five_bar"},
            "trajectory": {"path": "waypoints", "points": [[0.25, 0.75], [0.25, 0.60]]},
        }
    )
    with pytest.raises(ParallelSingularityError) as e:
        from_params(cfg.trajectory, cfg.mechanism, check=True)
    # (the point within 1 mm of the alignment: |det A| < PARALLEL_TOL there)
    assert str(e.value).startswith("pose (x=0.25 m, y=0.661")
    assert "on waypoint segment 0 (point 0 to 1): the distal links are aligned" in str(e.value)
    assert e.value.exit_code == 3 and e.value.time is None


def _line(a, b, n):
    return np.linspace(a, b, n)


#: Five-bar end points in path order and what the first fault is (point, type, crossed):
#: all reachable; out of reach from point 35 on (y = 2.0 m: |G1 C| = 2.016 m > l1 + l2);
#: points 1 mm apart through the parallel singularity at y = 0.661 m (the point there is
#: refused: |det A| < PARALLEL_TOL); 5 mm apart across it (each point passes, det A
#: changes sign between y = 0.665 and 0.660 m: found at the point after it); across it,
#: then out of reach (the point's fault comes first).
FIVE_BAR_CASES = {
    "reachable": (_line((0.17, 1.31), (0.33, 1.46), 40), None),
    "out of reach": (_line((0.25, 1.30), (0.25, 2.30), 51), (35, UnreachablePoseError, False)),
    "through": (_line((0.25, 0.75), (0.25, 0.60), 151), (89, ParallelSingularityError, False)),
    "crossing": (_line((0.25, 0.75), (0.25, 0.60), 31), (18, ParallelSingularityError, True)),
    "crossing, then out of reach": (
        np.vstack([_line((0.25, 0.75), (0.25, 0.60), 31), [[3.0, 0.6]]]),
        (31, UnreachablePoseError, False),
    ),
}


@pytest.mark.parametrize("case", sorted(FIVE_BAR_CASES))
def test_default_member_agrees_with_the_five_bar_override(case):
    pose, expected = FIVE_BAR_CASES[case]
    fast, plain = FiveBar().task_point_fault(pose), _RowsOnly().task_point_fault(pose)
    if expected is None:
        assert fast is None and plain is None
        return
    for fault in (fast, plain):
        assert fault is not None
        assert (fault.point, type(fault.error), fault.crossed) == expected, case
        assert fault.error.time is None
    # the point's own error is the inverse kinematics' in both (the same message)
    if not expected[2]:
        assert fast.error._message == plain.error._message
    # without crossings the points are independent: the crossing is not a fault
    if case == "crossing":
        assert FiveBar().task_point_fault(pose, crossing=False) is None
        assert _RowsOnly().task_point_fault(pose, crossing=False) is None


def test_default_member_agrees_with_the_three_rrr_override():
    """The paper's robot turning to phi = 1.5 rad on the spot crosses a parallel
    singularity near 0.917 rad; then a pose 2.3 m from G1 is out of reach."""
    turn = np.column_stack([np.full(301, 1.0), np.full(301, 0.45), np.linspace(0.0, 1.5, 301)])
    far = np.vstack([turn, [[2.5, 0.4, 0.0]]])
    for pose in (turn, far):
        fast, plain = ThreeRRR().task_point_fault(pose), _RowsOnly3().task_point_fault(pose)
        assert fast is not None and plain is not None
        assert (fast.point, type(fast.error), fast.crossed) == (
            plain.point,
            type(plain.error),
            plain.crossed,
        )
        assert fast.error.leg == plain.error.leg
    assert fast.point == 301 and isinstance(fast.error, UnreachablePoseError)


def test_member_on_no_points_and_on_a_non_finite_point():
    assert FiveBar().task_point_fault(np.zeros((0, 2))) is None
    fault = ThreeRRR().task_point_fault(np.array([[1.0, 0.4, 0.0], [np.nan, 0.4, 0.0]]))
    assert fault is not None and fault.point == 1 and isinstance(fault.error, KinematicsError)
