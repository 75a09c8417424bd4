"""The planner interface and registry, and the one solver registry."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest
import qpsolvers
import qpsolvers.solvers

from rrr_pin.errors import ConfigError
from rrr_pin.params import METHODS, Config, RedundancyParams, TrajectoryParams
from rrr_pin.redundancy import scp, solvers
from rrr_pin.redundancy.planner import CONSTANT_ACCELERATION, LAWS, OPTIMISED_PHASES, Plan, Planner
from rrr_pin.redundancy.planners import PLANNERS, get_planner
from rrr_pin.run import run
from rrr_pin.summary import PlannerReport, ReturnsReport

SHORT = TrajectoryParams(side=0.1, corner_radius=0.02, dt=0.01)


# ------------------------------------------------------------------ planner registry


def test_methods_are_the_registry():
    # params (low in the layering) lists the names itself; they must be the registry's
    assert METHODS == tuple(PLANNERS)
    for name, p in PLANNERS.items():
        assert isinstance(p, Planner) and p.name == name
        assert get_planner(name) is p


def test_params_does_not_import_the_planners():
    code = (
        "import sys, rrr_pin.params; "
        "print(any(m == 'rrr_pin.redundancy' or m.startswith('rrr_pin.redundancy.') "
        "for m in sys.modules))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120
    )
    assert out.stdout.strip() == "False"


def test_unknown_planner_names_the_key():
    with pytest.raises(ConfigError, match="unknown method 'nope'") as e:
        get_planner("nope")
    assert e.value.key == "redundancy.method"


def test_dynamics_only_for_the_planners_that_evaluate_it():
    # (the global method reads the mechanism's effort polynomials, not the per-call model)
    assert {n for n, p in PLANNERS.items() if p.needs_dynamics} == {"slsqp"}


class HeldPlanner(Planner):
    """A planner that holds the masses at s = 0 on every grid row."""

    name = "qp"  # registered under an existing name: the configuration accepts it
    needs_dynamics = False

    def __init__(self, law: str = CONSTANT_ACCELERATION):
        self.law = law

    def plan(self, ctx, progress):
        n = ctx.samples.t.shape[0]
        z = np.zeros((n, 3))
        labels = [str(p) for p in ctx.samples.phase]
        report = PlannerReport(
            solver="none",
            limit_active={},
            limit_active_fraction=0.0,
            objective_name="none",
            objective_rows="optimised",
            solver_failures=0,
            fallbacks=0,
            optimise_time_s=0.0,
            objective=0.0,
        )
        return Plan(
            z,
            z.copy(),
            z.copy(),
            labels,
            (self.law,) * n,
            None,
            report,
            ReturnsReport(ctx.config.redundancy.return_rule, 0, 0, 0.0),
        )


def test_require_three_rrr_is_deprecated_and_still_refuses_another_robot():
    """The old guard (no method calls it any more) warns, passes the default robot and
    refuses another one naming the key."""
    from rrr_pin.redundancy.planner import PlanContext, require_three_rrr
    from rrr_pin.robots import mechanism

    ctx = PlanContext(Config(), None, None, None, None, mechanism("3rrr"))
    with pytest.warns(DeprecationWarning, match="require_three_rrr is deprecated"):
        require_three_rrr(ctx, "slsqp")
    other = ctx._replace(mechanism=mechanism("five_bar"))
    with pytest.warns(DeprecationWarning), pytest.raises(ConfigError, match="redundancy.method"):
        require_three_rrr(other, "slsqp")


def test_a_new_planner_is_one_class_and_one_entry(monkeypatch):
    """A planner outside the package, registered by one entry, runs end to end; masses
    held at s = 0 with baseline "locked" (the same robot, masses held) must give
    tau = taubar: the run's efforts (effort polynomials) against the baseline's separate
    generalised-force computation. Both are exact evaluations of the same dynamics in
    float64 on torques of a few N m: 1e-9 N m leaves room for round-off only."""
    monkeypatch.setitem(PLANNERS, "qp", HeldPlanner())
    cfg = Config(trajectory=SHORT, redundancy=RedundancyParams(baseline="locked"))
    res = run(cfg)
    c = res.columns
    for i in (1, 2, 3):
        np.testing.assert_array_equal(c[f"s{i}"], 0.0)
        np.testing.assert_allclose(c[f"tau{i}"], c[f"taubar{i}"], atol=1e-9)
    assert res.report.solver == "none" and res.report.objective == 0.0
    assert res.report.steps == c["t"].shape[0]
    assert np.isin(c["phase"], OPTIMISED_PHASES).any()


def test_a_plan_with_another_law_is_refused(monkeypatch):
    monkeypatch.setitem(PLANNERS, "qp", HeldPlanner(law="cubic"))
    with pytest.raises(ValueError, match="motion law"):
        run(Config(trajectory=SHORT))
    assert "cubic" not in LAWS


def test_registered_planners_plan_constant_acceleration_rows():
    # every row of a shipped planner follows the law the run integrates: the next row's
    # state is the row's state advanced by its acceleration over dt (float round-off of
    # positions <= l2 ~ 0.3 m and speeds ~ 1 m/s: 1e-12)
    cfg = Config(trajectory=SHORT)
    c = run(cfg).columns
    dt = cfg.trajectory.dt
    for i in (1, 2, 3):
        s, sd, u = c[f"s{i}"], c[f"sd{i}"], c[f"sdd{i}"]
        np.testing.assert_allclose(s[1:], s[:-1] + sd[:-1] * dt + 0.5 * u[:-1] * dt**2, atol=1e-12)
        np.testing.assert_allclose(sd[1:], sd[:-1] + u[:-1] * dt, atol=1e-12)


def test_cli_refuses_an_option_of_another_planner(monkeypatch, capsys, tmp_path):
    # the options a planner owns come from the registry (here one more, of a new planner)
    class Extra(HeldPlanner):
        name = "slsqp"
        options = ("return_rule",)

    monkeypatch.setitem(PLANNERS, "slsqp", Extra())
    from rrr_pin import cli

    out = tmp_path / "never-written"
    status = cli.main(
        ["run", "--method", "qp", "--return-rule", "fastest", "--no-figures", "--out", str(out)]
    )
    assert status == 2
    assert (
        "--return-rule applies to --method slsqp only (method is 'qp')" in capsys.readouterr().err
    )
    assert not out.exists()


# ------------------------------------------------------------------ solver registry

#: The 21 solvers of the former hand list (all of them known to qpsolvers).
FORMER_LIST = (
    "daqp",
    "osqp",
    "quadprog",
    "proxqp",
    "clarabel",
    "cvxopt",
    "ecos",
    "highs",
    "piqp",
    "qpalm",
    "scs",
    "gurobi",
    "mosek",
    "cplex",
    "hpipm",
    "qpoases",
    "qpswift",
    "jaxopt_osqp",
    "kvxopt",
    "sip",
    "nppro",
)


def test_known_solvers_are_qpsolvers_own():
    for name in solvers.KNOWN_SOLVERS:
        assert hasattr(qpsolvers.solvers, f"{name}_solve_problem")
    assert set(qpsolvers.available_solvers) <= set(solvers.KNOWN_SOLVERS)
    missing = [n for n in FORMER_LIST if n not in solvers.KNOWN_SOLVERS]
    # cplex left qpsolvers' interfaces; any other name of the former list is still known
    assert set(missing) <= {"cplex"}


def test_packages_of_the_renamed_solvers():
    assert [
        solvers.package_of(n)
        for n in ("proxqp", "highs", "gurobi", "qpswift", "sip", "jaxopt_osqp", "daqp", "quadprog")
    ] == ["proxsuite", "highspy", "gurobipy", "qpSWIFT", "sip-python", "jaxopt", "daqp", "quadprog"]


def test_sparse_solvers_are_the_global_method_options():
    assert solvers.SPARSE_TUNED == tuple(sorted(scp.SOLVER_OPTIONS))
    assert set(scp.TIGHT_OPTIONS) <= set(scp.SOLVER_OPTIONS)
    assert set(scp.FALLBACK_SOLVERS) <= set(solvers.SPARSE_TUNED)
    # and qpsolvers can hand each of them a sparse problem, but the method's own
    # structured solver, whose name is none of qpsolvers'
    assert set(solvers.SPARSE_TUNED) - {solvers.STRUCTURED} <= set(solvers.KNOWN_SOLVERS)
    assert solvers.STRUCTURED in solvers.SPARSE_TUNED
    assert solvers.STRUCTURED not in solvers.KNOWN_SOLVERS


@pytest.mark.parametrize(
    "check,key",
    [
        (solvers.check_step_solver, "redundancy.solver"),
        (solvers.check_global_solver, "redundancy.global_solver"),
    ],
)
def test_a_hidden_solver_names_its_package(monkeypatch, check, key):
    monkeypatch.setattr(
        qpsolvers, "available_solvers", [s for s in qpsolvers.available_solvers if s != "proxqp"]
    )
    with pytest.raises(ConfigError, match="'proxqp' is not installed: pip install proxsuite") as e:
        check("proxqp")
    assert e.value.key == key


def test_the_planners_check_their_solver():
    bad = dataclasses.replace(
        Config(trajectory=SHORT), redundancy=RedundancyParams(solver="nosuch")
    )
    with pytest.raises(ConfigError, match="unknown QP solver 'nosuch'"):
        PLANNERS["qp"].check(bad)
    bad = Config(
        trajectory=SHORT, redundancy=RedundancyParams(method="global", global_solver="daqp")
    )
    with pytest.raises(ConfigError, match="needs a sparse QP solver"):
        PLANNERS["global"].check(bad)
    PLANNERS["slsqp"].check(bad)  # SciPy's: nothing to check
