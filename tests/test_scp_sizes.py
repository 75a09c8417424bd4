"""The global method for any number of sliders: the sizes read from the effort
polynomials in the SCP and its kernels, and the five-bar (2 sliders) planned by it.

Checked by independent means: the compiled linearisation of 2 sliders against
EffortPolynomials' NumPy arithmetic, the structured interior point (its generated
factor_2 and the passes' loops) against Clarabel on the same SCP, the plans' limits,
terminal rest and objective recomputed from the mechanism's own efforts, and the SCP's
optimum against IPOPT on the same NLP (scripts/compare_ipopt.py's, n sliders).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from test_five_bar import square_motion

from rrr_pin import robots
from rrr_pin.errors import ConfigError
from rrr_pin.params import Config, RedundancyParams
from rrr_pin.redundancy import riccati, scp
from rrr_pin.redundancy.task_plan import TaskMotion, plan_task
from rrr_pin.robots.polynomials import EffortPolynomials

SCRIPTS = Path(__file__).resolve().parents[1] / "scripts"


def _script(name: str):
    spec = importlib.util.spec_from_file_location(name, SCRIPTS / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_factor_sizes_match_the_generator():
    """The structured solver admits the sizes the generator writes kernels for."""
    assert riccati.FACTOR_SIZES == _script("generate_factor").SIZES


def _random_polynomials(rng, n: int, ns: int) -> EffortPolynomials:
    def a(*shape):
        return rng.normal(size=shape)

    diag = np.zeros((n, ns, ns))
    diag[:, np.arange(ns), np.arange(ns)] = a(n, ns)
    return EffortPolynomials(
        a(n, ns), a(n, ns, ns), diag, a(n, ns, ns), a(n, ns, ns), a(n, ns), a(n, ns),
        a(n, ns), a(n, ns),
    )  # fmt: skip


@pytest.mark.parametrize("ns", [2, 3])
def test_compiled_linearisation_against_numpy(ns):
    """The compiled rows' linearisation (loops over ns) equals EffortPolynomials' NumPy
    efforts, derivatives and values just before the rows, to round-off (1e-13 of the
    largest: a few ulps of sums of ~10 terms of order 1)."""
    rng = np.random.default_rng(31 + ns)
    n = 40
    poly = scp.PathPolynomials(*_random_polynomials(rng, n, ns))
    plan = scp.SliderPlan(*(rng.normal(size=(n, ns)) for _ in range(3)))
    lin = scp.linearise_poly(poly, plan)
    tau, f = poly.efforts(plan.s, plan.sd, plan.u)
    dtau, df = poly.jacobians(plan.s, plan.sd)
    tb, fb = poly.efforts_before_rows(plan.s, plan.sd, plan.u)
    for got, want in ((lin.tau, tau), (lin.f, f), (lin.dtau, dtau), (lin.df, df)):
        assert got.shape == want.shape
        assert_allclose(got, want, rtol=0, atol=1e-13 * np.abs(want).max())
    assert_allclose(lin.tau_before, tb, rtol=0, atol=1e-13 * np.abs(tb).max())
    assert_allclose(lin.f_before, fb, rtol=0, atol=1e-13 * np.abs(fb).max())


def _short_square(rows: int = 120) -> TaskMotion:
    """The square's first ``rows`` rows, brought to rest on its last row (the ramp)."""
    m = square_motion()
    t, pose, twist, acc, phase = (np.asarray(a)[:rows].copy() for a in m)
    twist[-1] = acc[-1] = 0.0
    return TaskMotion(t, pose, twist, acc, phase)


def _five_bar_problem(motion: TaskMotion, objective: str, solver: str = "riccati"):
    robot = robots.mechanism("five_bar")
    config = Config(
        redundancy=RedundancyParams(method="global", objective=objective, global_solver=solver)
    )
    rows = robot.rows(motion.t, motion.pose, motion.twist, motion.acc, "none")
    dt = float(motion.t[1] - motion.t[0])
    settings = scp.GlobalSettings.from_config(config, l2=robot.stroke, dt=dt)
    poly = scp.PathPolynomials(*robot.effort_polynomials(rows))
    pm = scp.PlatformMotion(rows.pose, rows.twist, rows.acc, (), rows.taubar)
    return robot, settings, pm, poly


@pytest.mark.parametrize("objective", ["tracking", "peak"])
def test_riccati_of_two_sliders_against_clarabel(objective):
    """The structured interior point on 2 sliders (the generated factor_2, the passes'
    loops, the end at rest eliminated) reaches Clarabel's SCP optimum on the same
    subproblems, built as sparse matrices: to 1e-6 relative, the SCP's own stopping
    tolerance (1e-5 predicted decrease) being what separates two converged runs."""
    pytest.importorskip("clarabel")
    motion = _short_square()
    out = {}
    for solver in ("riccati", "clarabel"):
        _, settings, pm, poly = _five_bar_problem(motion, objective, solver)
        res = scp.optimise(None, pm, settings, poly=poly)
        assert res.converged, res.reason
        assert res.plan.s.shape == (motion.t.shape[0], 2)
        out[solver] = res.objective
    assert out["riccati"] == pytest.approx(out["clarabel"], rel=1e-6)


def test_riccati_refuses_a_size_without_a_kernel():
    """A slider count without a generated factorisation is refused in one line."""
    st = riccati.StageProblem(
        np.zeros((4, 12, 12)), np.zeros((4, 12)), np.zeros((4, 12)), np.zeros((4, 12)),
        0.01, True, False, 0.0, 0.0, 0.0, np.zeros((0, 12)), np.zeros(0, np.int64),
        np.zeros(0), np.zeros(0),
    )  # fmt: skip

    class Problem:
        stages = st

    with pytest.raises(Exception, match="no factorisation kernel for 4 sliders"):
        riccati.solve(Problem())  # type: ignore[arg-type]


def test_global_refuses_a_mechanism_without_polynomials():
    """A mechanism that gives no effort polynomials is refused naming redundancy.method."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
    try:
        import mechanism_toy_arms as toy
    finally:
        sys.path.pop(0)
    motion = toy.swing()
    config = Config(redundancy=RedundancyParams(method="global"))
    with pytest.raises(ConfigError, match="gives no effort polynomials") as e:
        plan_task(toy.ToyArms(), motion, config)
    assert e.value.key == "redundancy.method"


def _both_sides(robot, result):
    """The efforts at the rows and just before rows 1..n-1, from the mechanism's rows
    (NumPy, :meth:`EffortPolynomials.efforts_before_rows`)."""
    poly = robot.effort_polynomials(result.rows)
    plan = result.plan
    tau, f = poly.efforts(plan.s, plan.sd, plan.sdd)
    tb, fb = poly.efforts_before_rows(plan.s, plan.sd, plan.sdd)
    return tau, f, tb, fb


def _objective(objective, lam, tau, tb, taubar):
    """The global objective written out from its definition (scp module docstring):
    every row's two one-sided values, half each (row 0 its own, weight 1)."""
    n = tau.shape[0]
    w = np.full(n, 0.5)
    w[0] = 1.0
    if objective == "peak":
        peak = max(np.abs(tau).max(), np.abs(tb).max())
        return (
            peak + scp.PEAK_EFFORT_WEIGHT * (np.sum(w[:, None] * tau**2) + 0.5 * np.sum(tb**2)) / n
        )
    target = lam * taubar
    return float(np.sum(w[:, None] * (tau - target) ** 2) + 0.5 * np.sum((tb - target[1:]) ** 2))


@pytest.mark.parametrize("objective", ["tracking", "peak"])
def test_five_bar_global_plans_of_the_square(objective):
    """plan_task plans the five-bar's square with method "global": every limit within
    its tolerance on every row, the masses at rest at s = 0 on the last row, the
    objective (recomputed from the mechanism's efforts) the report's and below the
    masses held at s = 0; the peaks printed (bare, held at 0, per-step, global)."""
    robot = robots.mechanism("five_bar")
    motion = square_motion()
    red = RedundancyParams(method="global", objective=objective)
    result = plan_task(robot, motion, Config(redundancy=red))
    plan, report = result.plan, result.plan.report
    n = motion.t.shape[0]
    assert len(plan.labels) == n  # (terminal = "rest": at rest on the grid's last row)
    assert report.converged, report.global_.stop_reason
    # limits: the SCP's clean-up clips the accelerations and re-integrates exactly, its
    # bounds sit LIMIT_MARGIN inside the others; 1e-12 covers the re-integration's
    # round-off (measured violation ~1e-15)
    assert np.abs(plan.sdd).max() <= red.sddot_max
    assert np.abs(plan.sd).max() <= red.sdot_max + 1e-12
    assert np.abs(plan.s).max() <= robot.stroke + 1e-12
    # the rows follow the constant-acceleration law (integrated independently here)
    dt = float(motion.t[1] - motion.t[0])
    sd_next = plan.sd[:-1] + dt * plan.sdd[:-1]
    s_next = plan.s[:-1] + dt * plan.sd[:-1] + 0.5 * dt * dt * plan.sdd[:-1]
    assert_allclose(plan.sd[1:], sd_next, rtol=0, atol=1e-12)
    assert_allclose(plan.s[1:], s_next, rtol=0, atol=1e-12)
    # terminal rest: start and end at rest at s = 0 (END_TOL, the clean-up's round-off)
    assert np.abs(np.concatenate([plan.s[0], plan.sd[0]])).max() == 0.0
    assert np.abs(np.concatenate([plan.s[-1], plan.sd[-1], plan.sdd[-1]])).max() <= 1e-12
    tau, f, tb, fb = _both_sides(robot, result)
    assert_allclose(result.tau, tau, rtol=0, atol=1e-12 * np.abs(tau).max())
    J = _objective(objective, red.lambda_, tau, tb, result.taubar)
    # the report's objective is the compiled kernels' sums of the same terms: 1e-12
    # relative, their round-off
    assert report.objective == pytest.approx(J, rel=1e-12)
    zero = np.zeros_like(plan.s)
    held_poly = robot.effort_polynomials(result.rows)
    h_tau, _ = held_poly.efforts(zero, zero, zero)
    h_tb, _ = held_poly.efforts_before_rows(zero, zero, zero)
    J_held = _objective(objective, red.lambda_, h_tau, h_tb, result.taubar)
    assert report.global_.held_mass_objective == pytest.approx(J_held, rel=1e-12)
    assert J < J_held
    step = plan_task(robot, motion, Config())
    peaks = {
        "bare (taubar)": np.abs(result.taubar).max(axis=0),
        "held at 0": np.maximum(np.abs(h_tau).max(0), np.abs(h_tb).max(0)),
        "per-step plan": np.abs(step.tau).max(axis=0),
        f"global {objective}": np.maximum(np.abs(tau).max(0), np.abs(tb).max(0)),
    }
    print(f"\nfive-bar square, global {objective}: objective {J:.6g} (held at 0 {J_held:.6g})")
    for name, p in peaks.items():
        print(f"  peak |tau| {name}: {p[0]:.3f}, {p[1]:.3f} N m")
    if objective == "peak":
        # the peak plan's largest torque is the epigraph's t: both actuators at it
        assert peaks["global peak"].max() < peaks["held at 0"].max()
        assert peaks["global peak"].max() < peaks["per-step plan"].max()


@pytest.mark.slow
@pytest.mark.parametrize("objective", ["tracking", "peak"])
def test_five_bar_scp_against_ipopt(objective):
    """The SCP's optimum on the five-bar's square against IPOPT on the same NLP
    (scripts/compare_ipopt.py's, written directly in CasADi with exact derivatives,
    started cold from rest). Tolerance 1e-5 relative: the SCP stops where a verified
    step predicts at most that relative decrease; IPOPT's own tolerance is 1e-8."""
    pytest.importorskip("casadi")
    ipopt = _script("compare_ipopt")
    motion = square_motion()
    _, settings, pm, poly = _five_bar_problem(motion, objective)
    res = scp.optimise(None, pm, settings, poly=poly)
    assert res.converged, res.reason
    nlp = ipopt.IpoptProblem(settings, pm, poly)
    zero = scp.integrate_plan(np.zeros(poly.tau0.shape), settings.dt)
    plan, _, status = nlp.solve(nlp.x0(zero, float(np.max(np.abs(poly.tau0)))))
    assert status == "Solve_Succeeded"
    J_ip = ipopt.objective_of(settings, pm, poly, plan)
    assert max(scp.violations(plan, settings).values()) <= 1e-8
    rel = (res.objective - J_ip) / abs(J_ip)
    print(f"\nfive-bar {objective}: SCP {res.objective:.10g}, IPOPT {J_ip:.10g}, {rel:+.2e}")
    assert abs(rel) <= 1e-5
