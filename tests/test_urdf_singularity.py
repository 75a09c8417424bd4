"""A URDF mechanism's singularity measures (``UrdfMechanism.singularity_measures``):
what each example gives, the matrices rebuilt independently from Pinocchio, the generic
3-RRR's parallel measure against the built-in 3-RRR's platform Jacobian, and the limits
as the rows' refusal thresholds (walks toward a parallel and a serial singularity)."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from test_urdf_mechanism import ARM, arm_file, arm_params, rrr_params

from rrr_pin.errors import (
    MechanismError,
    ParallelSingularityError,
    SerialSingularityError,
)
from rrr_pin.params import RobotParams, load_config
from rrr_pin.robots.three_rrr import ThreeRRR
from rrr_pin.robots.three_rrr import kinematics as rrr_kinematics
from rrr_pin.robots.three_rrr.model import urdf_string
from rrr_pin.robots.urdf import UrdfMechanism
from rrr_pin.robots.urdf.model import PARALLEL_COND_MAX, SERIAL_COND_MAX
from rrr_pin.trajectory import from_params

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"

#: 1/cond of the measure against the matrix rebuilt here, relative. J_cp is the same
#: Pinocchio Jacobian (its rows and columns permuted: cond is invariant), so it agrees
#: to the SVD's round-off; J_fwd is rebuilt as the inverse of a block of the full
#: Jacobian's inverse (another route), off by round-off times cond of the full Jacobian
#: (at most 11 on these rows): ~1e-14 expected, measured 1.3e-15 at most.
REBUILD_RTOL = 1e-12


def _example(stem: str) -> UrdfMechanism:
    mech = load_config(EXAMPLES / f"{stem}.toml").mechanism
    assert isinstance(mech, UrdfMechanism)
    return mech


def _example_rows(stem: str, every: int = 1):
    cfg = load_config(EXAMPLES / f"{stem}.toml")
    mech = cfg.mechanism
    smp = from_params(cfg.trajectory).sample_grid()
    n = mech.sizes.task
    k = slice(None, None, every)
    return mech, mech.rows(smp.t[k], smp.pose[k, :n], smp.twist[k, :n], smp.acc[k, :n])


# ---------------------------------------------------------------------------------------
# The matrices, rebuilt from Pinocchio and the file alone


def rebuilt(mech: UrdfMechanism, q: np.ndarray):
    """``(1 / cond J_cp, 1 / cond J_fwd)`` at q, from the URDF text (its joint types and
    ``<loop_closure>`` frames), the parameters' names and Pinocchio's frame Jacobians:
    the closures' x, y rows and the task's (x, y, phi), positions over the length scale
    (the largest joint or frame offset of the model), translational columns (a prismatic
    joint, a planar joint's x and y) times it; J_fwd^-1 is the actuated rows' task block
    of the full square Jacobian's inverse. None for J_cp without closures."""
    model = mech.model.model
    data = model.createData()
    root = ET.fromstring(mech.urdf())
    types = {j.attrib["name"]: j.attrib["type"] for j in root.iter("joint")}
    closures = [(c.attrib["frame1"], c.attrib["frame2"]) for c in root.iter("loop_closure")]
    p = mech.params
    length = max(
        [float(np.linalg.norm(pl.translation)) for pl in model.jointPlacements[1:]]
        + [float(np.linalg.norm(f.placement.translation)) for f in model.frames]
    )
    col_scale = np.ones(model.nv)
    for j in range(1, model.njoints):
        iv, kind = int(model.idx_vs[j]), types[model.names[j]]
        if kind == "prismatic":
            col_scale[iv] = length
        elif kind == "planar":
            col_scale[iv : iv + 2] = length
    ids = {n: int(model.idx_vs[model.getJointId(n)]) for n in model.names[1:]}
    act = [ids[n] for n in p.actuated]
    passive = [v for v in range(model.nv) if v not in act and v not in {ids[n] for n in p.internal}]
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)

    def jac(frame: str) -> np.ndarray:
        return pin.getFrameJacobian(model, data, model.getFrameId(frame), pin.LOCAL_WORLD_ALIGNED)

    rows = [(jac(a)[:2] - jac(b)[:2]) / length for a, b in closures]
    task = jac(p.task_frame)
    rows.append(task[:2] / length)
    if "phi" in p.task:
        rows.append(task[5:6])
    J = np.vstack(rows) * col_scale
    nc = 2 * len(closures)
    inverse = np.linalg.inv(J[:, act + passive])
    fwd_inverse = inverse[: len(act), nc:]
    parallel = 1.0 / np.linalg.cond(J[:nc, passive]) if nc else None
    return parallel, 1.0 / np.linalg.cond(fwd_inverse)


def _measures(mech, rows):
    return {m.name: m for m in mech.singularity_measures(rows)}


@pytest.fixture(scope="module")
def rrr_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("urdf") / "rrr_paper.urdf"
    path.write_text(urdf_string(), encoding="utf-8")
    return path


# ---------------------------------------------------------------------------------------
# What each example gives


@pytest.mark.parametrize(
    "stem, names",
    [
        ("user_five_bar", ("serial", "parallel")),  # the pen plotter: 2 closures
        ("generic_3rrr", ("serial", "parallel")),  # 3 closures
        ("serial_arm", ("serial",)),  # no closures, no passive joints: no parallel
    ],
)
def test_each_example_gives_its_measures(stem, names):
    mech, rows = _example_rows(stem, every=20)
    measures = mech.singularity_measures(rows)
    assert tuple(m.name for m in measures) == names
    assert tuple(m.kind for m in measures) == names
    limits = {"serial": 1.0 / SERIAL_COND_MAX, "parallel": 1.0 / PARALLEL_COND_MAX}
    for m in measures:
        assert m.limit == limits[m.name] == 1e-4
        assert m.values.shape == (len(rows.kin.q),) and m.values.dtype == float
        # 1 / cond lies in (0, 1]; every row of the rows is at or above the limit
        assert np.all(m.values >= m.limit) and np.all(m.values <= 1.0)
        assert m.definition.startswith("1 / cond(")


@pytest.mark.parametrize("stem", ["user_five_bar", "generic_3rrr", "serial_arm"])
def test_the_measures_are_the_matrices_rebuilt_from_pinocchio(stem):
    """At 5 rows of each example's path: 1/cond of J_cp and of J_fwd, rebuilt here."""
    mech, rows = _example_rows(stem, every=150)
    measures = _measures(mech, rows)
    worst = 0.0
    for k, q in enumerate(rows.kin.q):
        parallel, serial = rebuilt(mech, q)
        worst = max(worst, abs(measures["serial"].values[k] / serial - 1.0))
        if parallel is None:
            assert "parallel" not in measures
        else:
            worst = max(worst, abs(measures["parallel"].values[k] / parallel - 1.0))
    print(f"{stem}: measures vs the matrices rebuilt from Pinocchio: {worst:.2e} (relative)")
    assert worst < REBUILD_RTOL


def test_empty_rows_and_rows_of_another_mechanism():
    mech, rows = _example_rows("user_five_bar", every=20)
    empty = mech.singularity_measures(rows.take(slice(0, 0)))
    assert [m.values.shape for m in empty] == [(0,), (0,)]
    smp = from_params(load_config(EXAMPLES / "generic_3rrr.toml").trajectory).sample_grid()
    other = ThreeRRR().rows(smp.t[:2], smp.pose[:2], smp.twist[:2], smp.acc[:2])
    with pytest.raises(MechanismError, match=r"a URDF mechanism's rows are UrdfRows, got GridRows"):
        mech.singularity_measures(other)


# ---------------------------------------------------------------------------------------
# The generic 3-RRR against the built-in one


def builtin_parallel(pose) -> float:
    """1 / cond of the built-in 3-RRR's dimensionless platform Jacobian (its third
    column over the platform radius), the matrix its rows are checked on."""
    robot = RobotParams()
    kin = rrr_kinematics.inverse_kinematics(robot, pose, check_singularity=False)
    A, _ = rrr_kinematics.platform_jacobians(robot, pose, kin)
    A[:, 2] /= robot.platform_radius
    return 1.0 / float(np.linalg.cond(A))


def rrr_configuration(mech: UrdfMechanism, pose) -> np.ndarray:
    """The 3-RRR URDF's q at a platform pose from the built-in closed-form inverse
    kinematics (the paper's working modes), the sliders at 0."""
    model = mech.model.model
    kin = rrr_kinematics.inverse_kinematics(RobotParams(), pose, check_singularity=False)
    q = pin.neutral(model)
    for i in range(3):
        q[model.idx_qs[model.getJointId(f"leg{i + 1}_theta")]] = kin.theta[i]
        q[model.idx_qs[model.getJointId(f"leg{i + 1}_elbow")]] = kin.beta[i] - kin.theta[i]
    iq = int(model.idx_qs[model.getJointId("platform_joint")])
    q[iq : iq + 4] = (pose[0], pose[1], math.cos(pose[2]), math.sin(pose[2]))
    return q


def _line(x0: float, x1: float, n: int, y: float, phi: float):
    """Rows along x at fixed (y, phi), at rest (the rows need no consistent rates)."""
    times = np.arange(n) * 0.01
    pose = np.column_stack([np.linspace(x0, x1, n), np.full(n, y), np.full(n, phi)])
    return times, pose, np.zeros_like(pose), np.zeros_like(pose)


def test_generic_rrr_parallel_minimum_where_the_builtin_ones_is(rrr_file):
    """A path that nears a parallel singularity and turns back: x from 0.8 to 1.2 m at
    y = 0.4 m, phi = 0.6 + 0.285 sin(pi t) rad (the singular phi is ~0.885-0.895 rad
    across these x). The two parallel measures are of different matrices (the 6 x 6
    closure Jacobian in the elbows and the platform's joint, against the built-in 3 x 3
    platform Jacobian) with the same zero set: their minima fall on the same row of the
    201 (2 mm apart in x; on a grid ten times finer they are measured one row apart),
    two rows past phi's peak (the path is nearest the singularity where x has moved
    on), and both measures are there ten or more times below their values at the ends
    (measured 65 and 78 times)."""
    n = 201
    t = np.linspace(0.0, 1.0, n)
    pose = np.column_stack([0.8 + 0.4 * t, np.full(n, 0.4), 0.6 + 0.285 * np.sin(np.pi * t)])
    zero = np.zeros_like(pose)
    mech = UrdfMechanism(rrr_params(rrr_file, pose[0]))
    generic = _measures(mech, mech.rows(t, pose, zero, zero))["parallel"].values
    builtin = np.array([builtin_parallel(p) for p in pose])
    k = int(np.argmin(generic))
    print(
        f"parallel minima: generic row {k} ({generic[k]:.3g}), built-in row "
        f"{int(np.argmin(builtin))} ({builtin.min():.3g})"
    )
    assert k == int(np.argmin(builtin)) and k != int(np.argmax(pose[:, 2]))
    for values in (generic, builtin):
        assert values[k] * 10 < min(values[0], values[-1])


# ---------------------------------------------------------------------------------------
# The limits are the refusal thresholds


def _refused_row(exc, mech, times, pose, twist, acc) -> int:
    with pytest.raises(exc) as e:
        mech.rows(times, pose, twist, acc)
    assert "condition number" in str(e.value), str(e.value)  # refused on the measure
    assert e.value.time is not None
    return int(np.argmin(np.abs(times - e.value.time)))


def test_the_parallel_limit_is_where_the_rows_refuse(rrr_file):
    """The generic 3-RRR walked along x at phi = 0.895 rad toward the parallel
    singularity in 0.05 mm steps: the last row the rows accept has its parallel measure
    at or above the limit, the first they refuse (ParallelSingularityError on the
    condition number) has 1/cond of J_cp below it, rebuilt here at the configuration of
    the built-in closed-form inverse kinematics."""
    times, pose, twist, acc = _line(0.80, 0.84, 801, 0.4, 0.895)
    mech = UrdfMechanism(rrr_params(rrr_file, pose[0]))
    k = _refused_row(ParallelSingularityError, mech, times, pose, twist, acc)
    assert k > 0
    accepted = mech.rows(times[:k], pose[:k], twist[:k], acc[:k])
    measures = _measures(mech, accepted)
    last = measures["parallel"].values[-1]
    refused, _ = rebuilt(mech, rrr_configuration(mech, pose[k]))
    limit = measures["parallel"].limit
    print(f"parallel walk: row {k} refused, 1/cond {refused:.6g}; last accepted {last:.6g}")
    assert refused < limit <= last
    # the steps are fine: the two rows bracket the limit within 1 % of it
    assert last - refused < 0.01 * limit
    # (the serial measure, the forward map's, falls with it but stays above its limit)
    assert np.all(measures["serial"].values >= measures["serial"].limit)


def arm_serial(q1: float, q2: float) -> float:
    """1 / cond of the two-link arm's tip Jacobian by hand (all columns revolute, all
    rows positions: the scaling is uniform and cond does not see it)."""
    l1, l2 = ARM["l1"], ARM["l2"]
    s1, c1, s12, c12 = math.sin(q1), math.cos(q1), math.sin(q1 + q2), math.cos(q1 + q2)
    J = np.array([[-l1 * s1 - l2 * s12, -l2 * s12], [l1 * c1 + l2 * c12, l2 * c12]])
    return 1.0 / float(np.linalg.cond(J))


def test_the_serial_limit_is_where_the_rows_refuse(tmp_path):
    """The serial arm stretched along a ray from its shoulder, the distance to full
    reach shrinking by 2 % a row: the last row accepted has the serial measure at or
    above the limit, the first refused (SerialSingularityError on the condition number)
    has 1/cond of the tip Jacobian, by hand at the closed-form elbow-up configuration,
    below it."""
    mech = UrdfMechanism(arm_params(arm_file(tmp_path)))
    assert [m.name for m in mech.singularity_measures(mech.rows(*_arm_ray(1)))] == ["serial"]
    times, pose, twist, acc = _arm_ray(1200)
    k = _refused_row(SerialSingularityError, mech, times, pose, twist, acc)
    accepted = mech.rows(times[:k], pose[:k], twist[:k], acc[:k])
    (measure,) = mech.singularity_measures(accepted)
    last = measure.values[-1]
    l1, l2 = ARM["l1"], ARM["l2"]
    r = float(np.linalg.norm(pose[k] - (ARM["bx"], ARM["by"])))
    q2 = math.acos((r * r - l1 * l1 - l2 * l2) / (2 * l1 * l2))  # home's elbow is > 0
    direction = math.atan2(*(pose[k] - (ARM["bx"], ARM["by"]))[::-1])
    q1 = direction - math.atan2(l2 * math.sin(q2), l1 + l2 * math.cos(q2))
    refused = arm_serial(q1, q2)
    print(f"serial walk: row {k} refused, 1/cond {refused:.6g}; last accepted {last:.6g}")
    assert refused < measure.limit <= last
    # sigma_min ~ sqrt(distance): a 2 % step changes the measure by ~1 %
    assert last - refused < 0.02 * measure.limit


def _arm_ray(n: int):
    """The arm's tip along the ray at 0.9 rad from the shoulder, from 1.0 m to within
    0.25 * 0.98^(n-1) m of full reach (l1 + l2 = 1.25 m), at rest."""
    base = np.array([ARM["bx"], ARM["by"]])
    reach = ARM["l1"] + ARM["l2"]
    r = reach - 0.25 * 0.98 ** np.arange(n)
    pose = base + r[:, None] * np.array([math.cos(0.9), math.sin(0.9)])
    times = np.arange(n) * 0.01
    return times, pose, np.zeros_like(pose), np.zeros_like(pose)


# ---------------------------------------------------------------------------------------
# The run's summary


@pytest.mark.slow
@pytest.mark.parametrize("stem, names", [("user_five_bar", ("serial", "parallel"))])
def test_a_urdf_run_reports_its_measures(stem, names):
    # rrr_pin.run.run's summary key "singularity" for a URDF mechanism: each entry the
    # minimum over the run's rows of the member's own values (recomputed here from the
    # rows of the run's task motion: the same configurations, so equal to the bit), at
    # the first row that attains it, and at or above its limit
    from rrr_pin.run import run

    cfg = load_config(EXAMPLES / f"{stem}.toml")
    res = run(cfg)
    stats = res.report.singularity
    assert stats is not None and tuple(s.name for s in stats) == names
    t = np.asarray(res.columns["t"], float)
    mech = cfg.mechanism
    task = mech.task_names
    pose = np.column_stack([res.columns[c] for c in task])
    twist = np.column_stack([res.columns[c + "d"] for c in task])
    acc = np.column_stack([res.columns[c + "dd"] for c in task])
    measures = {m.name: m for m in mech.singularity_measures(mech.rows(t, pose, twist, acc))}
    for s in stats:
        m = measures[s.name]
        assert s.kind == m.kind and s.limit == m.limit and s.limit <= s.min <= 1.0
        # the table's task columns are the run's, written to 17 significant digits and
        # read back: the rows' configurations agree to the IK's tolerance, so the
        # minimum agrees to ~1e-12 relative, not the bit
        assert s.min == pytest.approx(float(np.min(m.values)), rel=1e-9)
        assert s.t_min == pytest.approx(float(t[int(np.argmin(m.values))]), abs=1e-12)
