"""Whole-trajectory SCP (method "global"): limits, model, convergence, comparison."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import qpsolvers
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rrr_pin.dynamics import RRRDynamics
from rrr_pin.errors import ConfigError, InfeasibleLimitsError, SolverError
from rrr_pin.params import Config, RedundancyParams, TrajectoryParams, load_config
from rrr_pin.redundancy import riccati, scp, scp_model, scp_solve
from rrr_pin.redundancy.global_planner import platform_motion
from rrr_pin.redundancy.limits import integrate
from rrr_pin.run import CSV_COLUMNS, run
from rrr_pin.trajectory import from_params

#: A short path: a 0.1 m square with 0.02 m corners on a 0.01 s grid (~200 rows).
EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
SHORT = TrajectoryParams(side=0.1, corner_radius=0.02, dt=0.01)
#: Limits are linear constraints of every QP and every iterate is re-integrated exactly
#: from clipped accelerations: only solver round-off (~1e-12 measured) separates the plan
#: from its limits and end condition. 1e-9 is the issue's bound.
LIMIT_TOL = 1e-9


def _arr(cols, name):
    return np.column_stack([cols[f"{name}{i}"] for i in (1, 2, 3)])


def _motion(cfg: Config):
    return platform_motion(cfg)


def _settings(cfg: Config, **kw) -> scp.GlobalSettings:
    return scp.GlobalSettings.from_config(cfg, **kw)


def test_settings_from_config():
    cfg = Config(
        trajectory=SHORT,
        redundancy=RedundancyParams(
            objective="peak",
            terminal="free",
            global_solver="clarabel",
            max_iterations=7,
            tolerance=1e-3,
            lambda_=0.25,
            sdot_max=0.5,
            sddot_max=4.0,
            force_weight=0.1,
        ),
    )
    st = scp.GlobalSettings.from_config(cfg, tolerance=1e-4)
    assert (st.objective, st.terminal, st.solver, st.max_iterations, st.tolerance) == (
        "peak",
        "free",
        "clarabel",
        7,
        1e-4,
    )
    assert (st.lambda_, st.sdot_max, st.sddot_max, st.force_weight, st.dt, st.l2) == (
        0.25,
        0.5,
        4.0,
        0.1,
        SHORT.dt,
        cfg.robot.l2,
    )
    # the defaults agree with the configuration's
    assert scp.GlobalSettings.from_config(Config()) == scp.GlobalSettings()


def _check_limits(columns, cfg: Config, terminal: str = "rest"):
    red, l2 = cfg.redundancy, cfg.robot.l2
    s, sd, u = _arr(columns, "s"), _arr(columns, "sd"), _arr(columns, "sdd")
    assert np.max(np.abs(s)) <= l2 + LIMIT_TOL
    assert np.max(np.abs(sd)) <= red.sdot_max + LIMIT_TOL
    assert np.max(np.abs(u)) <= red.sddot_max + LIMIT_TOL
    assert np.max(np.abs(np.r_[s[0], sd[0]])) <= LIMIT_TOL  # start at rest at s = 0
    if terminal == "rest":
        assert np.max(np.abs(np.r_[s[-1], sd[-1], u[-1]])) <= LIMIT_TOL
    # rows follow from the accelerations by exact integration (same formula as the
    # per-step method's)
    dt = cfg.trajectory.dt
    s_next, sd_next = integrate(s[:-1], sd[:-1], u[:-1], dt)
    np.testing.assert_allclose(s[1:], s_next, rtol=0, atol=1e-12)
    np.testing.assert_allclose(sd[1:], sd_next, rtol=0, atol=1e-12)


@pytest.fixture(scope="module")
def short_cfg():
    return Config(trajectory=SHORT)


@pytest.fixture(scope="module")
def short_motion(short_cfg):
    return _motion(short_cfg)


@pytest.fixture(scope="module")
def dyn():
    return RRRDynamics()


# ------------------------------------------------------------------ building blocks


def test_integrate_plan_is_the_per_step_integration():
    rng = np.random.default_rng(7)
    u = rng.uniform(-8, 8, (50, 3))
    plan = scp.integrate_plan(u, 0.005)
    s, sd = np.zeros(3), np.zeros(3)
    for k in range(50):
        np.testing.assert_allclose(plan.s[k], s, rtol=0, atol=1e-13)  # summation order
        np.testing.assert_allclose(plan.sd[k], sd, rtol=0, atol=1e-13)
        s, sd = integrate(s, sd, u[k], 0.005)


def test_problem_equalities_hold_for_integrated_plans(short_cfg, short_motion, dyn):
    """A z = b for any exactly integrated plan that starts (and ends) at rest, and the
    bounds contain the plan the problem is built around (so every subproblem is
    feasible)."""
    n = short_motion.pose.shape[0]
    rng = np.random.default_rng(3)
    u = rng.uniform(-1, 1, (n, 3))
    u[-1] = 0.0
    plan = scp.integrate_plan(u, SHORT.dt)
    for name in ("free", "rest"):
        settings = _settings(short_cfg, terminal=name, objective="peak")
        lin = scp.linearise_path(dyn, short_motion, plan)
        prob = scp.build_problem(settings, short_motion, plan, lin, radius=0.1)
        z = scp.iterate_variables(settings, plan, lin, short_motion)
        res = prob.A @ z - prob.b
        if name == "free":
            assert np.abs(res).max() < 1e-14  # the integration rows, the start
        else:  # the end rows are the plan's end state, which is not at rest here
            m = 9
            np.testing.assert_allclose(
                res[-m:], np.r_[plan.s[-1], plan.sd[-1], plan.u[-1]], rtol=0, atol=1e-14
            )
            assert np.abs(res[:-m]).max() < 1e-14
        assert np.all(prob.lb <= z) and np.all(z <= prob.ub)
        assert np.all(prob.G @ z <= prob.h + 1e-12)


@pytest.mark.parametrize("objective", ["tracking", "peak"])
def test_problem_takes_the_plans_objective(short_cfg, short_motion, dyn, objective):
    """build_problem and iterate_variables given the plan's objective (which the loop
    has) build the same problem and start bit for bit as computing it; the value is
    used: twice the objective halves the subproblem's objective terms."""
    n = short_motion.pose.shape[0]
    u = np.random.default_rng(4).uniform(-1, 1, (n, 3))
    plan = scp.integrate_plan(u, SHORT.dt)
    settings = _settings(short_cfg, objective=objective)
    lin = scp.linearise_path(dyn, short_motion, plan)
    J = scp.plan_objective(settings, short_motion, plan, lin)
    a = scp.build_problem(settings, short_motion, plan, lin, 0.1)
    b = scp.build_problem(settings, short_motion, plan, lin, 0.1, objective=J)
    for x, y in zip(a.stages, b.stages, strict=True):
        assert np.array_equal(x, y)
    assert np.array_equal(a.q, b.q)
    z = scp.iterate_variables(settings, plan, lin, short_motion)
    assert np.array_equal(z, scp.iterate_variables(settings, plan, lin, short_motion, J))
    c = scp.build_problem(settings, short_motion, plan, lin, 0.1, objective=2.0 * J)
    np.testing.assert_allclose(c.stages.Q, 0.5 * a.stages.Q, rtol=1e-15, atol=0)


def test_effort_polynomials_are_the_inverse_dynamics(short_motion, dyn):
    """The per-row polynomials (read off two linearisations, or the batched backend)
    give Pinocchio's closed-loop inverse dynamics at random slider states (positions up
    to the track ends, speeds and accelerations beyond the limits): to 1e-12 of the
    torque scale (round-off of the two evaluations), and their Jacobians equal
    :meth:`RRRDynamics.linearise`'s (analytical RNEA derivatives)."""
    poly = scp.path_polynomials(
        dyn, short_motion.pose, short_motion.twist, short_motion.acc, short_motion.kin
    )
    rng = np.random.default_rng(11)
    n = poly.n
    s, sd, u = rng.uniform(-1, 1, (n, 3)), rng.uniform(-2, 2, (n, 3)), rng.uniform(-10, 10, (n, 3))
    tau, f = poly.efforts(s, sd, u)
    plan = scp.SliderPlan(s, sd, u)
    ref = scp.linearise_path(dyn, short_motion, plan)
    scale = max(np.abs(ref.tau).max(), np.abs(ref.f).max())
    np.testing.assert_allclose(tau, ref.tau, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(f, ref.f, rtol=0, atol=1e-12 * scale)
    lin = scp.linearise_poly(poly, plan)
    np.testing.assert_allclose(lin.dtau, ref.dtau, rtol=0, atol=1e-12 * np.abs(ref.dtau).max())
    np.testing.assert_allclose(lin.df, ref.df, rtol=0, atol=1e-12 * np.abs(ref.df).max())


def test_linearisation_is_the_polynomials(short_motion, dyn):
    """The compiled linearisation's efforts are the polynomials' own evaluation (NumPy's
    batched products), the values just before the rows too, to 1e-13 of the torque scale
    (the same terms summed in another order); every derivative entry is written (arrays
    come uninitialised)."""
    poly = scp.path_polynomials(dyn, short_motion.pose, short_motion.twist, short_motion.acc)
    rng = np.random.default_rng(12)
    n = poly.n
    s, sd, u = rng.uniform(-1, 1, (n, 3)), rng.uniform(-2, 2, (n, 3)), rng.uniform(-10, 10, (n, 3))
    lin = scp.linearise_poly(poly, scp.SliderPlan(s, sd, u))
    tau, f = poly.efforts(s, sd, u)
    tb, fb = poly.efforts_before_rows(s, sd, u)
    dtau, df = poly.jacobians(s, sd)
    scale = max(np.abs(tau).max(), np.abs(f).max())
    for got, ref in ((lin.tau, tau), (lin.f, f), (lin.tau_before, tb), (lin.f_before, fb)):
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-13 * scale)
    for got, ref in ((lin.dtau, dtau), (lin.df, df)):
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-13 * np.abs(ref).max())


def test_samples_are_the_efforts_on_their_steps_law(short_cfg, short_motion, dyn):
    """Each sample's linear model (compiled for the rows and the values just before them)
    is the first-order expansion of its effort as a function of its step's row state
    x = (s, sd, u) alone: on an integrated plan, the value before row k + 1 is row
    k + 1's polynomials at row k's law over dt. Its constant plus J x is the effort at
    x, and J is the central difference of that function (exact for a quadratic up to
    round-off: 1e-7 of the torque scale at h = 1e-4)."""
    settings = _settings(short_cfg, objective="tracking")
    poly = scp.path_polynomials(dyn, short_motion.pose, short_motion.twist, short_motion.acc)
    n, dt = poly.n, settings.dt
    rng = np.random.default_rng(13)
    plan = scp.integrate_plan(rng.uniform(-4.0, 4.0, (n, 3)), dt)  # (rows on the law)
    smp = scp._samples(settings, short_motion, plan, scp.linearise_poly(poly, plan))
    nxt = scp_model.PathPolynomials(*(a[1:] for a in poly))

    def before(x):  # (n - 1, 9) row states -> efforts just before rows 1..n-1
        s, sd, u = x[:, 0:3], x[:, 3:6], x[:, 6:9]
        return nxt.efforts(s + dt * sd + 0.5 * dt * dt * u, sd + dt * u, u)[0]

    x = np.concatenate([plan.s, plan.sd, plan.u], axis=1)
    rows, bef = slice(0, n), slice(n, 2 * n - 1)
    assert np.array_equal(smp.step[bef], np.arange(n - 1))
    scale = np.abs(smp.tau).max()
    np.testing.assert_allclose(smp.tau[bef], before(x[:-1]), rtol=0, atol=1e-13 * scale)
    for part, xs in ((rows, x), (bef, x[:-1])):
        model = smp.c_tau[part] + np.einsum("mai,mi->ma", smp.J_tau[part], xs)
        np.testing.assert_allclose(model, smp.tau[part], rtol=0, atol=1e-12 * scale)
    h = 1e-4
    for i in range(9):
        e = np.zeros(9)
        e[i] = h
        fd = (before(x[:-1] + e) - before(x[:-1] - e)) / (2 * h)
        np.testing.assert_allclose(smp.J_tau[bef][:, :, i], fd, rtol=0, atol=1e-7 * scale)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_clean_up_ends_at_rest_within_the_limits_by_the_least_correction(seed):
    """The clean-up of a subproblem's solution (compiled) clips the accelerations, and at
    rest moves the rows not at a bound by the minimum-norm correction that ends each
    slider at rest: the last row's s and sd to 1e-13 m, m/s, every |u| <= the limit, the
    plan integrated exactly, and the correction equal to NumPy's least-squares solution
    of the same end conditions (1e-12 m/s^2: a 2x2 solve against LAPACK's)."""
    settings = scp.GlobalSettings(dt=0.01, terminal="rest")
    n, a, dt = 300, settings.sddot_max, settings.dt
    rng = np.random.default_rng(seed)
    z = rng.normal(size=(n, 9))
    m = n - 1 - np.arange(n - 1)
    E = np.vstack([dt * dt * (m - 0.5), np.full(n - 1, dt)])  # (s, sd) on the last row
    u = rng.uniform(-0.7 * a, 0.7 * a, (n - 1, 3))
    u -= np.linalg.pinv(E) @ (E @ u)  # at rest (a solution is, to its tolerance)
    z[:-1, 6:9] = u + 1e-3 * a * rng.normal(size=u.shape)
    z[rng.uniform(size=n) < 0.05, 6:9] *= 1.6  # some beyond the limit: clipped
    plan = scp._plan_from_solution(z.ravel(), n, settings)
    assert np.max(np.abs(plan.u)) <= a
    assert np.max(np.abs(plan.s[-1])) <= 1e-13 and np.max(np.abs(plan.sd[-1])) <= 1e-13
    assert np.all(plan.u[-1] == 0.0)
    # integrated exactly: NumPy's running sums of the same steps, bit for bit
    sd_ref = np.concatenate([np.zeros((1, 3)), np.cumsum(plan.u[:-1] * dt, axis=0)])
    s_ref = np.concatenate(
        [np.zeros((1, 3)), np.cumsum(sd_ref[:-1] * dt + 0.5 * dt * dt * plan.u[:-1], axis=0)]
    )
    assert np.array_equal(sd_ref, plan.sd) and np.array_equal(s_ref, plan.s)
    clipped = np.clip(z[:, 6:9], -a, a)
    clipped[-1] = 0.0
    for i in range(3):
        free = np.abs(clipped[:-1, i]) < a * (1.0 - scp.LIMIT_MARGIN)
        du = np.linalg.lstsq(E[:, free], -E @ clipped[:-1, i], rcond=None)[0]
        expect = clipped[:-1, i].copy()
        expect[free] += du
        assert np.max(np.abs(expect)) <= a  # (this data needs no second clip)
        np.testing.assert_allclose(plan.u[:-1, i], expect, rtol=0, atol=1e-12)


def test_weighted_normal_rows_are_the_sums_of_outer_products():
    """The compiled Gauss-Newton sums equal NumPy's (einsum of the outer products, summed
    into the rows by np.add.at) to 1e-13 relative (round-off of ~4 terms per row), with
    zero weights, zero entries and rows that get no sample, called twice into the same
    blocks as build_problem does (torques, then forces); the blocks are exactly
    symmetric."""
    from rrr_pin.redundancy._compiled import weighted_normal_rows

    rng = np.random.default_rng(3)
    n, m = 40, 70
    H, g = np.zeros((n, 9, 9)), np.zeros((n, 9))
    H_ref, g_ref = np.zeros((n, 9, 9)), np.zeros((n, 9))
    for _ in range(2):
        J = rng.normal(size=(m, 3, 9))
        J[rng.uniform(size=J.shape) < 0.2] = 0.0
        r = rng.normal(size=(m, 3))
        w = rng.uniform(size=m)
        w[::7] = 0.0
        step = rng.integers(0, n - 5, size=m)  # (the last 5 rows get none)
        weighted_normal_rows(J, r, w, step, H, g)
        np.add.at(H_ref, step, np.einsum("m,mai,maj->mij", w, J, J))
        np.add.at(g_ref, step, np.einsum("m,mai,ma->mi", w, J, r))
    assert np.array_equal(H, np.swapaxes(H, 1, 2))
    np.testing.assert_allclose(H, H_ref, rtol=0, atol=1e-13 * np.max(np.abs(H_ref)))
    np.testing.assert_allclose(g, g_ref, rtol=0, atol=1e-13 * np.max(np.abs(g_ref)))
    assert not H[n - 5 :].any() and not g[n - 5 :].any()


def test_positive_part_is_the_eigenvalue_clip():
    rng = np.random.default_rng(5)
    B = rng.normal(size=(500, 3, 2, 2))
    B = B + np.swapaxes(B, -1, -2)
    B[:50] = np.abs(B[:50]) * np.array([[1.0, 0.0], [0.0, 1.0]])  # some already PSD
    w, V = np.linalg.eigh(B)
    ref = np.einsum("kaij,kaj,kalj->kail", V, np.maximum(w, 0.0), V)
    np.testing.assert_allclose(scp_model.positive_part(B), ref, rtol=0, atol=1e-13)


@pytest.mark.parametrize("scale", [1e-8, 1.0, 1e8])
def test_positive_part_of_nearly_degenerate_3x3_blocks(scale):
    """The closed form's hard cases, each in 20 random orientations: eigenvalues near zero
    (whose sign the trigonometric formula could get wrong), nearly repeated ones next to
    the isolated one, one of each sign; the kernel's answer equals numpy's eigh
    reconstruction to 1e-13 of the block's scale, as on random blocks."""
    spectra = [
        (1.0, 1e-9, -1e-9),
        (1.0, 1.0, -1e-12),
        (1e-12, -1.0, -1.0),
        (1.0, -1.0 + 1e-10, -1.0),
        (5.0, -1.0, -1.0),
        (1.0, 1.0, -1.0),
        (1.0, 1e-7, -1.0),
        (1.0, 0.0, -1.0),
        (3.0, 2.0, -1e-5),
    ]
    rng = np.random.default_rng(11)
    B = np.empty((len(spectra), 20, 3, 3))
    for i, lam in enumerate(spectra):
        for j in range(20):
            Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
            B[i, j] = scale * (Q * np.array(lam)) @ Q.T
    B = 0.5 * (B + np.swapaxes(B, -1, -2))
    w, V = np.linalg.eigh(B)
    ref = np.einsum("kaij,kaj,kalj->kail", V, np.maximum(w, 0.0), V)
    out = scp_model.positive_part(B)
    worst = np.max(np.abs(out - ref), axis=(-1, -2)) / np.max(np.abs(B), axis=(-1, -2))
    assert float(np.max(worst)) <= 1e-13, np.max(worst, axis=1)


def test_positive_part_of_3x3_blocks_is_the_eigenvalue_clip():
    """The compiled kernel (3x3 blocks, the SCP's curvature) against numpy's eigh
    reconstruction: random blocks of mixed sign, PSD and NSD ones, a zero block, repeated
    eigenvalues and a diagonal one; to 1e-13 of the blocks' scale (the closed form's
    eigenvector passes a residual check at 1e-14 of it, the Jacobi sweeps stop at
    off-diagonal 1e-17; eigh's own error is ~1e-15). The result is PSD and the removed
    part negative semidefinite."""
    rng = np.random.default_rng(7)
    B = rng.normal(size=(400, 3, 3, 3))
    B = B + np.swapaxes(B, -1, -2)
    B[:20] = np.einsum("kaij,kalj->kail", B[:20], B[:20])  # PSD
    B[20:40] = -np.einsum("kaij,kalj->kail", B[20:40], B[20:40])  # NSD
    B[40] = 0.0
    B[41, 0] = np.diag([2.0, 2.0, -1.0])  # repeated eigenvalue, diagonal
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    B[41, 1] = Q @ np.diag([3.0, 3.0, -3.0]) @ Q.T
    B[41, 2] = 1e-8 * B[41, 1]  # tiny scale
    w, V = np.linalg.eigh(B)
    ref = np.einsum("kaij,kaj,kalj->kail", V, np.maximum(w, 0.0), V)
    out = scp_model.positive_part(B)
    scale = np.max(np.abs(B), axis=(-1, -2), keepdims=True)
    worst = float(np.max(np.abs(out - ref) / np.maximum(scale, 1e-300)))
    assert worst <= 1e-13, worst
    assert np.all(out[40] == 0.0)
    assert np.min(np.linalg.eigvalsh(out)) >= -1e-13 * np.max(np.abs(B))
    assert np.max(np.linalg.eigvalsh(B - out)) <= 1e-13 * np.max(np.abs(B))


@pytest.mark.parametrize("objective", scp.OBJECTIVES)
@pytest.mark.parametrize("second_order", [False, True])
def test_subproblem_objective_is_the_model(objective, second_order, short_cfg, short_motion, dyn):
    """The subproblem's matrices (assembled by the compiled kernel) against the model
    evaluated directly (model_value: the linearised efforts sample by sample, plus the
    convex curvature): at three other plans, the QP objective (for ``peak`` with t at
    the model's largest |tau|) differs from the scaled model by one constant (1e-10 of
    the normalised objective, its round-off). The effort term's weights, the force term
    (force_weight 1e-3) and the curvature are all in it."""
    settings = _settings(short_cfg, objective=objective, force_weight=1e-3)
    n = short_motion.pose.shape[0]
    u = 2.0 * np.sin(np.linspace(0, 6, n))[:, None] * np.array([1.0, -0.5, 0.8])
    plan = scp.integrate_plan(u, SHORT.dt)
    lin = scp.linearise_path(dyn, short_motion, plan)
    poly = scp.path_polynomials(dyn, short_motion.pose, short_motion.twist, short_motion.acc)
    J = scp.plan_objective(settings, short_motion, plan, lin)
    curv = None
    if second_order:
        mult = None
        if objective == "peak":  # some multipliers of the epigraph rows
            m = 2 * n - 1
            mult = np.random.default_rng(1).uniform(-1e-3, 1e-3, (m, 3))
        curv = scp.curvature(settings, short_motion, poly, lin, plan, mult)
    prob = scp.build_problem(settings, short_motion, plan, lin, 1.0, curv=curv)
    rng = np.random.default_rng(4)
    gaps = []
    for _ in range(3):
        new = scp.integrate_plan(u + rng.normal(size=u.shape), SHORT.dt)
        z = np.concatenate([new.s, new.sd, new.u], axis=1).ravel()
        model = scp.model_value(settings, short_motion, plan, lin, new, curv)
        if objective == "peak":
            smp = scp._samples(settings, short_motion, plan, lin)
            xn = np.concatenate([new.s, new.sd, new.u], axis=1)[smp.step]
            tau = smp.c_tau + np.einsum("kij,kj->ki", smp.J_tau, xn)
            z = np.append(z, float(np.max(np.abs(tau))) / J)
        qp = 0.5 * float(z @ (prob.P @ z)) + float(prob.q @ z)
        gaps.append(qp - model / J)
    assert max(gaps) - min(gaps) <= 1e-10, gaps


@pytest.mark.parametrize("objective", scp.OBJECTIVES)
def test_model_is_exact_at_the_iterate_and_first_order_around_it(
    objective, short_cfg, short_motion, dyn
):
    """The convex model equals the true objective at the linearisation point, and its
    error along a direction shrinks like eps^2 (exact first derivatives: the efforts are
    linearised with Pinocchio's analytical derivatives)."""
    settings = _settings(short_cfg, objective=objective, force_weight=1e-3)
    n = short_motion.pose.shape[0]
    u = 2.0 * np.sin(np.linspace(0, 6, n))[:, None] * np.array([1.0, -0.5, 0.8])
    plan = scp.integrate_plan(u, SHORT.dt)
    lin = scp.linearise_path(dyn, short_motion, plan)
    J = scp.plan_objective(settings, short_motion, plan, lin)
    assert scp.model_value(settings, short_motion, plan, lin, plan) == pytest.approx(J, rel=1e-12)
    d = np.cos(np.linspace(0, 9, n))[:, None] * np.array([3.0, 1.0, -2.0])
    errs = []
    for eps in (0.4, 0.2, 0.1):
        new = scp.integrate_plan(u + eps * d, SHORT.dt)
        lin_new = scp.linearise_path(dyn, short_motion, new)
        J_new = scp.plan_objective(settings, short_motion, new, lin_new)
        errs.append(abs(J_new - scp.model_value(settings, short_motion, plan, lin, new)))
    # second-order error: halving eps divides it by ~4 (3..5 leaves room for the third-
    # order terms at these step sizes; a wrong derivative would give a ratio ~2)
    for a, b in zip(errs, errs[1:], strict=False):
        assert 3.0 < a / b < 5.0


@pytest.mark.parametrize("objective", ["tracking", "effort"])
def test_second_order_model_error_is_third_order(objective, short_cfg, short_motion, dyn):
    """With the torques' exact curvature (:func:`scp.curvature`, not its convex part) the
    model is the sums of squares' second-order Taylor expansion: its error along a
    direction shrinks like eps^3 (halving eps divides it by ~8; 6..10 leaves room for the
    fourth-order term; a wrong second derivative would give ~4). The truth is Pinocchio's
    inverse dynamics, independent of the polynomials the curvature comes from."""
    settings = _settings(short_cfg, objective=objective, force_weight=1e-3)
    poly = scp.path_polynomials(
        dyn, short_motion.pose, short_motion.twist, short_motion.acc, short_motion.kin
    )
    n = short_motion.pose.shape[0]
    u = 2.0 * np.sin(np.linspace(0, 6, n))[:, None] * np.array([1.0, -0.5, 0.8])
    plan = scp.integrate_plan(u, SHORT.dt)
    lin = scp.linearise_path(dyn, short_motion, plan)
    curv = scp.curvature(settings, short_motion, poly, lin, plan=plan)
    d = np.cos(np.linspace(0, 9, n))[:, None] * np.array([3.0, 1.0, -2.0])
    errs = []
    for eps in (0.2, 0.1, 0.05):
        new = scp.integrate_plan(u + eps * d, SHORT.dt)
        lin_new = scp.linearise_path(dyn, short_motion, new)
        J_new = scp.plan_objective(settings, short_motion, new, lin_new)
        errs.append(
            abs(J_new - scp.model_value(settings, short_motion, plan, lin, new, curv, exact=True))
        )
    for a, b in zip(errs, errs[1:], strict=False):
        assert 6.0 < a / b < 10.0
    # the convex part only removes curvature: the subproblem's model is never below the
    # exact second-order one
    new = scp.integrate_plan(u + 0.1 * d, SHORT.dt)
    assert scp.model_value(settings, short_motion, plan, lin, new, curv) >= scp.model_value(
        settings, short_motion, plan, lin, new, curv, exact=True
    )


def test_model_error_is_the_exact_quadratic_term(short_cfg, dyn):
    """:func:`scp.model_error` (the torque samples at a trial minus their linear model,
    the shift of a second-order correction) is the whole second-order term: the
    efforts are quadratic in the sliders' state, so along a step eps d it is exactly
    eps^2 times the error at eps = 1, for the rows, the values before them and the
    breakpoint samples. The trials' torques are Pinocchio's inverse dynamics
    (independent of the polynomials the model comes from); 1e-9 N m: their round-off
    (~1e-13 relative of torques ~10 N m) times the 16 of eps = 1/4, with room."""
    motion = platform_motion(short_cfg, "peak")
    settings = _settings(short_cfg, objective="peak")
    poly = scp.path_polynomials(dyn, motion.pose, motion.twist, motion.acc, motion.kin)
    n = motion.pose.shape[0]
    u = 2.0 * np.sin(np.linspace(0, 6, n))[:, None] * np.array([1.0, -0.5, 0.8])
    plan = scp.integrate_plan(u, SHORT.dt)
    lin = scp.linearise_poly(poly, plan)
    d = np.cos(np.linspace(0, 9, n))[:, None] * np.array([3.0, 1.0, -2.0])

    def error(eps):
        trial = scp.integrate_plan(u + eps * d, SHORT.dt)
        lin_trial = scp.linearise_path(dyn, motion, trial)
        return scp.model_error(settings, motion, plan, lin, trial, lin_trial)

    full = error(1.0)
    assert full.shape == (2 * n - 1 + motion.extra.step.size, 3)
    assert np.max(np.abs(full)) > 1e-3  # (a real second-order term to compare)
    for eps in (0.5, 0.25):
        np.testing.assert_allclose(error(eps) / eps**2, full, rtol=0, atol=1e-9 / eps**2)


@pytest.mark.slow
def test_rejected_peak_steps_are_corrected(dyn, monkeypatch):
    """On the waypoint example (peak, free end) steps the model over-promised are
    corrected by :func:`scp._corrected_trial` instead of shrinking the radius: the run
    reports corrected steps, takes fewer SCP iterations (measured 7 against 23) and ends
    at the same optimum as without the correction (1e-5 relative: both stop where a
    verified step predicts at most the tolerance 1e-5), within every limit."""
    cfg = load_config(EXAMPLES / "waypoints.toml")
    cfg = dataclasses.replace(
        cfg,
        redundancy=dataclasses.replace(
            cfg.redundancy, method="global", objective="peak", terminal="free"
        ),
    )
    motion = platform_motion(cfg, "peak")
    settings = _settings(cfg)
    with_fix = scp.optimise(dyn, motion, settings)
    monkeypatch.setattr(scp, "SECOND_ORDER_CORRECTION", False)
    without = scp.optimise(dyn, motion, settings)
    assert with_fix.converged and without.converged
    assert any(h.corrected for h in with_fix.iterations)
    assert not any(h.corrected for h in without.iterations)
    for h in with_fix.iterations:
        if h.corrected:
            assert h.accepted and h.actual >= scp.ACCEPT_RATIO * h.predicted
    assert len(with_fix.iterations) < len(without.iterations)
    assert with_fix.objective == pytest.approx(without.objective, rel=1e-5)
    assert max(with_fix.violations.values()) <= 1e-9
    # a correction that fails (its solve, its checks or the limits: None) leaves the
    # rejection as it was without the correction, iteration for iteration
    monkeypatch.setattr(scp, "SECOND_ORDER_CORRECTION", True)
    monkeypatch.setattr(scp, "_corrected_trial", lambda *a, **k: None)
    failed = scp.optimise(dyn, motion, settings)
    assert [h.objective for h in failed.iterations] == [h.objective for h in without.iterations]
    assert failed.objective == without.objective


# ------------------------------------------------------------------ convergence, limits


@pytest.mark.parametrize("objective", scp.OBJECTIVES)
@pytest.mark.parametrize("terminal", scp.TERMINALS)
def test_converges_on_a_short_path_within_limits(objective, terminal):
    cfg = Config(
        trajectory=SHORT,
        redundancy=RedundancyParams(method="global", objective=objective, terminal=terminal),
    )
    res = run(cfg)
    sm = res.summary
    assert sm["converged"], sm["global"]["stop_reason"]
    assert sm["max_violation"] <= LIMIT_TOL
    _check_limits(res.columns, cfg, terminal)
    hist = sm["global"]["history"]
    assert len(hist) == sm["iterations"] <= cfg.redundancy.max_iterations
    objs = [h["objective"] for h in hist]
    # the trust region only accepts descent
    assert all(b <= a for a, b in zip(objs, objs[1:], strict=False))
    assert objs[-1] == sm["objective"]
    for h in hist:
        if h["accepted"]:
            assert h["actual"] >= scp.ACCEPT_RATIO * h["predicted"]


def test_free_end_is_no_worse_than_rest(short_motion, short_cfg, dyn):
    out = {}
    for terminal in scp.TERMINALS:
        out[terminal] = scp.optimise(
            dyn,
            short_motion,
            _settings(short_cfg, objective="effort", terminal=terminal, tolerance=1e-8),
        )
    # the free problem contains the rest problem; both are converged to 1e-8 relative
    assert out["free"].objective <= out["rest"].objective * (1 + 1e-6)
    assert np.abs(out["rest"].plan.s[-1]).max() <= LIMIT_TOL
    assert np.abs(out["free"].plan.s[-1]).max() > 1e-4  # the end condition did bind


def test_tight_limits_are_respected_and_active(short_cfg, short_motion, dyn):
    settings = _settings(short_cfg, objective="peak", sdot_max=0.2, sddot_max=2.0, l2=0.05)
    res = scp.optimise(dyn, short_motion, settings)
    p = res.plan
    assert np.abs(p.s).max() <= 0.05 + LIMIT_TOL
    assert np.abs(p.sd).max() <= 0.2 + LIMIT_TOL
    assert np.abs(p.u).max() <= 2.0 + LIMIT_TOL
    # the limits bind: the plan uses (nearly) all of each of them somewhere
    assert np.abs(p.u).max() >= 2.0 * (1 - 1e-6)
    assert np.abs(p.s).max() >= 0.05 * (1 - 1e-6) or np.abs(p.sd).max() >= 0.2 * (1 - 1e-6)
    assert res.max_violation <= LIMIT_TOL


# 6 random robots / limits on the short path (0.3 s each): never a limit broken.
@settings(
    max_examples=6, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
@given(
    ms=st.floats(0.5, 5.0),
    sdot=st.floats(0.2, 1.5),
    sddot=st.floats(1.0, 12.0),
    objective=st.sampled_from(scp.OBJECTIVES),
)
def test_random_settings_never_break_limits(ms, sdot, sddot, objective):
    cfg = Config(trajectory=SHORT)
    cfg = dataclasses.replace(
        cfg,
        robot=dataclasses.replace(cfg.robot, ms=ms),
        redundancy=RedundancyParams(
            method="global", objective=objective, sdot_max=sdot, sddot_max=sddot
        ),
    )
    res = run(cfg)
    assert res.summary["max_violation"] <= LIMIT_TOL
    _check_limits(res.columns, cfg)


@pytest.mark.parametrize("start", [(1.0, 0.7), (1.0, 0.5)])
def test_another_robot(start):
    """A robot with other lengths, masses, inertias and mixed working modes (conftest's
    OTHER_ROBOT) on the short square at two places: converged, within limits, and the
    peak plan below both the bare robot's and the per-step plan's peaks, at the rows and
    just before them (measured 6.47 / 8.65 / 19.94 and 8.43 / 17.84 / 12.82 N m)."""
    from conftest import OTHER_ROBOT

    traj = dataclasses.replace(SHORT, start=start)
    cfg = Config(
        robot=OTHER_ROBOT,
        trajectory=traj,
        redundancy=RedundancyParams(method="global", objective="peak"),
    )
    res = run(cfg)
    sm = res.summary
    assert sm["converged"] and sm["max_violation"] <= LIMIT_TOL
    _check_limits(res.columns, cfg)
    per_step = run(dataclasses.replace(cfg, redundancy=RedundancyParams())).summary
    assert _peak(sm) < min(max(sm["peak_taubar"]), _peak(per_step))


def test_sparse_solvers_agree_on_a_small_problem(dyn):
    """riccati, PIQP, Clarabel, OSQP and ProxQP on the same SCP (coarse 0.05 s grid, ~40 rows): the
    same optimum up to their tolerances (1e-9 absolute; the objective agrees to 1e-6
    relative, the SCP stopping tolerance being 1e-8)."""
    cfg = Config(trajectory=dataclasses.replace(SHORT, dt=0.05))
    motion = _motion(cfg)
    vals = {}
    for solver in scp.SOLVER_OPTIONS:
        if solver not in qpsolvers.available_solvers and solver != "riccati":
            continue
        res = scp.optimise(
            dyn, motion, _settings(cfg, objective="tracking", solver=solver, tolerance=1e-8)
        )
        assert res.max_violation <= LIMIT_TOL
        vals[solver] = res.objective
    assert {"riccati", "piqp", "clarabel"} <= set(vals)
    ref = vals["piqp"]
    for solver, v in vals.items():
        assert v == pytest.approx(ref, rel=1e-6), solver


# ------------------------------------------------------------------ the paper run


@pytest.fixture(scope="module")
def paper_runs():
    out = {"qp": run(Config()), "qp0": run(Config(redundancy=RedundancyParams(lambda_=0.0)))}
    for objective in scp.OBJECTIVES:
        out[objective] = run(
            Config(redundancy=RedundancyParams(method="global", objective=objective))
        )
    return out


def test_paper_run_converges_within_limits(paper_runs):
    for objective in scp.OBJECTIVES:
        res = paper_runs[objective]
        assert res.summary["converged"], (objective, res.summary["global"]["stop_reason"])
        assert res.summary["max_violation"] <= LIMIT_TOL
        _check_limits(res.columns, Config())
        assert list(res.columns) == CSV_COLUMNS


def test_global_peak_beats_per_step_and_bare(paper_runs):
    """The issue's goal: the largest base torque of the global peak plan, at the rows and
    just before them, is below the per-step method's and the bare manipulator's."""
    res = paper_runs["peak"]
    peak = _peak(res.summary)
    per_step = _peak(paper_runs["qp"].summary)
    bare = max(paper_runs["qp"].summary["peak_taubar"])
    assert peak < per_step and peak < bare
    # the objective is that peak plus its effort term (the mean two-sided sum of tau^2,
    # weighted 1e-4)
    n = res.columns["t"].shape[0]
    expected = peak + scp.PEAK_EFFORT_WEIGHT * _tracking(res.columns, 0.0) / n
    assert res.summary["objective"] == pytest.approx(expected, rel=1e-12)
    # and it is the smallest peak of all the plans computed here
    for name, other in paper_runs.items():
        assert peak <= _peak(other.summary) + 1e-9, name


def _peak(summary):
    """Largest |tau| of a run at the rows and just before them [N m]."""
    return max(max(summary["peak_tau"]), max(summary["peak_tau_before_rows"]))


def _tracking(columns, lam, mask=None):
    """The tracking objective of a run's rows, written from the CSV alone: every row
    counts its torque on both sides, half each (row 0 once), the value just before row k
    being row k's torque with row k-1's acceleration, ``tau_k + b_k (sdd_k-1 - sdd_k)``
    with ``b = ms l1 sin(beta - theta)`` (the slider's inertial force on its link, from
    the geometry: not the polynomials the optimiser uses). ``mask``: the rows counted."""
    robot = Config().robot
    tau, bar = _arr(columns, "tau"), _arr(columns, "taubar")
    b = robot.ms * robot.l1 * np.sin(_arr(columns, "beta") - _arr(columns, "theta"))
    u = _arr(columns, "sdd")
    before = tau[1:] + b[1:] * (u[:-1] - u[1:])
    w = np.full(tau.shape[0], 0.5)
    w[0] = 1.0
    r_row, r_before = (tau - lam * bar) ** 2, (before - lam * bar[1:]) ** 2
    keep = np.ones(tau.shape[0], bool) if mask is None else np.asarray(mask)
    return float(np.sum(w[keep, None] * r_row[keep]) + 0.5 * np.sum(r_before[keep[1:]]))


def test_global_no_worse_than_per_step_on_the_same_objective(paper_runs):
    # tracking, lambda 0.5, over all rows: the per-step plan (with its returns, and its
    # final return past the end of the platform motion) starts and ends at rest within the
    # limits; the global optimum on the platform motion's rows must be lower
    g, q = paper_runs["tracking"], paper_runs["qp"]
    assert g.summary["objective"] == pytest.approx(_tracking(g.columns, 0.5), rel=1e-12)
    assert g.summary["objective"] <= _tracking(q.columns, 0.5)
    # effort (sum tau^2) against the per-step method with lambda 0 (which minimises the
    # same quantity row by row)
    e, q0 = paper_runs["effort"], paper_runs["qp0"]
    assert e.summary["objective"] == pytest.approx(_tracking(e.columns, 0.0), rel=1e-12)
    assert e.summary["objective"] <= _tracking(q0.columns, 0.0)
    # In the optimised phases alone the per-step method is greedy-optimal row by row (on
    # the rows' own values), yet the global plan, which arrives at each corner already
    # moving, tracks better there on both sides of the rows (measured 326.8 vs 950.4
    # (N m)^2). Not a theorem: the bound keeps a 2.9x margin.
    # (the per-step rows go on past the grid until its masses are at rest: compare the
    # grid's rows, the same in both runs)
    n = g.columns["t"].shape[0]
    np.testing.assert_array_equal(q.columns["t"][:n], g.columns["t"])
    q = q._replace(columns={k: v[:n] for k, v in q.columns.items()})
    mask = np.isin(q.columns["phase"], ("ramp", "corner"))
    assert _tracking(g.columns, 0.5, mask) <= _tracking(q.columns, 0.5, mask)


def test_summary_reports_the_breakpoint_peaks(paper_runs):
    """global.peak_tau_breakpoints: for ``peak`` its largest entry, with the rows' and
    the values before them, is the plan's peak: the objective is that peak plus its
    small effort term (1e-4 x the mean of sum tau^2, below 0.01 N m on the paper run);
    for ``tracking`` (which does not bound them) they are reported as well."""
    for name in scp.OBJECTIVES:
        res = paper_runs[name]
        g = res.summary["global"]
        bp = g["peak_tau_breakpoints"]
        assert len(bp) == 3 and min(bp) > 0.0, name
        if name == "peak":
            sm = res.summary
            peak = max(max(sm["peak_tau"]), max(sm["peak_tau_before_rows"]), max(bp))
            assert 0.0 <= sm["objective"] - peak <= 0.01


def test_summary_reports_the_optimisation(paper_runs):
    sm = paper_runs["peak"].summary
    for key in (
        "iterations",
        "objective",
        "max_violation",
        "wall_time_s",
        "converged",
        "optimise_time_s",
    ):
        assert key in sm
    assert sm["method"] == "global" and sm["solver"] == "riccati"
    assert sm["objective_name"] == "peak"
    assert sm["objective"] == pytest.approx(
        np.abs(_arr(paper_runs["peak"].columns, "tau")).max(), abs=0.01
    )  # + effort term
    assert 0 < sm["optimise_time_s"] <= sm["wall_time_s"]
    assert sm["global"]["infeasible_trials"] == 0 and sm["global"]["inexact_solves"] == 0
    assert set(sm["global"]["violations"]) == {
        "sddot_max",
        "sdot_max",
        "position",
        "start",
        "end",
        "integration",
    }
    json.dumps(sm, allow_nan=False)  # strict JSON (no NaN)


@pytest.mark.slow
def test_global_runs_are_reproducible(short_cfg):
    cfg = dataclasses.replace(
        short_cfg, redundancy=RedundancyParams(method="global", objective="peak")
    )
    a, b = run(cfg), run(cfg)
    for c in CSV_COLUMNS:
        assert np.array_equal(a.columns[c], b.columns[c]), c

    def untimed(x):
        if isinstance(x, dict):
            return {k: untimed(v) for k, v in x.items() if not k.endswith("time_s")}
        if isinstance(x, list):
            return [untimed(v) for v in x]
        return x

    # the summary too, bit for bit (json.dumps writes floats by repr), timings aside
    assert json.dumps(untimed(a.summary)) == json.dumps(untimed(b.summary))


# ------------------------------------------------------------------ errors


def test_solver_must_be_sparse_and_installed():
    with pytest.raises(ConfigError, match="needs a sparse QP solver") as e:
        run(
            Config(
                trajectory=SHORT, redundancy=RedundancyParams(method="global", global_solver="daqp")
            )
        )
    assert e.value.key == "redundancy.global_solver"
    with pytest.raises(ConfigError, match="objective"):
        RedundancyParams(objective="fastest")
    with pytest.raises(ConfigError, match="terminal"):
        RedundancyParams(terminal="somewhere")
    with pytest.raises(ConfigError, match="max_iterations"):
        RedundancyParams(max_iterations=0)
    with pytest.raises(ConfigError, match="tolerance"):
        RedundancyParams(tolerance=0.0)


def test_failed_solve_raises_with_the_problem(monkeypatch, short_cfg, short_motion, dyn):
    """The building block raises with the problem attached; the SCP loop, after every
    retry, stops not converged with the reason."""

    def no_solution(problem, solver, **kw):
        return qpsolvers.Solution(problem)  # found = None, x = None

    monkeypatch.setattr(qpsolvers, "solve_problem", no_solution)
    _no_piqp = type(
        "NoPiqp",
        (),
        {"__init__": lambda self: (_ for _ in ()).throw(RuntimeError("PIQP unavailable"))},
    )
    import piqp

    monkeypatch.setattr(piqp, "SparseSolver", _no_piqp)

    def no_riccati(problem, *args, **kwargs):
        raise SolverError("riccati: no solution", problem=problem, solver="riccati")

    monkeypatch.setattr(riccati, "solve", no_riccati)
    settings = _settings(short_cfg)
    n = short_motion.pose.shape[0]
    plan = scp.integrate_plan(np.zeros((n, 3)), SHORT.dt)
    lin = scp.linearise_path(dyn, short_motion, plan)
    prob = scp.build_problem(settings, short_motion, plan, lin, 0.4)
    with pytest.raises(SolverError, match="iteration 1: QP solver found no solution") as e:
        scp.solve_problem(prob, "piqp", 1)
    assert isinstance(e.value.problem, qpsolvers.Problem)
    assert e.value.solver == "piqp"
    res = scp.optimise(dyn, short_motion, settings)
    assert not res.converged
    assert res.reason.startswith("iteration 1: no subproblem solution passed the checks")
    assert "found no solution" in res.reason
    assert res.objective == res.held_objective and np.all(res.plan.s == 0.0)


def _garbage(problem, kind, rng):
    """(x, y, z, z_box) of a wrong answer: any numbers, or the held plan (feasible, not
    the optimum) with zero multipliers."""
    nz = problem.P.shape[0]
    if kind == "random":
        x = rng.normal(size=nz)
    else:
        x = np.zeros(nz)
        if problem.G is not None:
            x[-1] = float(np.max(-problem.h))  # t = max |c|: feasible
    z = None if problem.G is None else np.zeros(problem.G.shape[0])
    return x, np.zeros(problem.A.shape[0]), z, np.zeros(nz)


def _patch_solvers_with_garbage(monkeypatch, kind):
    """Every solver claims success with a wrong answer: qpsolvers (Clarabel, ...), PIQP's
    own interface (the SCP keeps a PIQP solver between iterations) and the structured
    solver (the default)."""
    import piqp

    rng = np.random.default_rng(0)

    def solve(problem, solver, **kw):
        sol = qpsolvers.Solution(problem)
        sol.x, sol.y, sol.z, sol.z_box = _garbage(problem, kind, rng)
        sol.found = True
        return sol

    class FakePiqp:
        def __init__(self):
            self.settings = type("S", (), {})()

        def setup(self, P, c, A, b, G, h_l, h_u, x_l, x_u):
            self.problem = qpsolvers.Problem(P, c, G, h_u, A, b, x_l, x_u)

        def update(self, P=None, c=None, A=None, b=None, G=None, h_u=None, x_l=None, x_u=None):
            self.setup(P, c, A, b, G, None, h_u, x_l, x_u)

        def solve(self):
            x, y, z, zb = _garbage(self.problem, kind, rng)
            self.result = type(
                "R", (), dict(x=x, y=y, z_u=z, z_bu=np.maximum(zb, 0), z_bl=np.maximum(-zb, 0))
            )()
            return piqp.PIQP_SOLVED

    def riccati_solve(problem, *args, **kwargs):
        x, y, z, zb = _garbage(problem, kind, rng)
        return riccati.IpmResult(x, y, z, zb, True, 1)

    monkeypatch.setattr(qpsolvers, "solve_problem", solve)
    monkeypatch.setattr(piqp, "SparseSolver", FakePiqp)
    monkeypatch.setattr(riccati, "solve", riccati_solve)


@pytest.mark.parametrize("kind", ["random", "zero"])
@pytest.mark.parametrize("objective", ["tracking", "peak"])
def test_garbage_solutions_are_never_accepted(
    monkeypatch, kind, objective, short_cfg, short_motion, dyn
):
    """A solver that reports success with a wrong answer (random numbers; or the held
    plan with zero multipliers, feasible but no KKT point) fails the checks on every
    attempt: the run ends ``converged: false`` with the reason, the plan feasible, never
    converged."""
    _patch_solvers_with_garbage(monkeypatch, kind)
    cfg = dataclasses.replace(
        short_cfg, redundancy=RedundancyParams(method="global", objective=objective)
    )
    res = run(cfg)
    sm = res.summary
    assert sm["converged"] is False
    reason = sm["global"]["stop_reason"]
    assert reason.startswith("iteration 1: no subproblem solution passed the checks"), reason
    expected = "primal residual" if kind == "random" else "dual residual"
    assert expected in reason
    assert sm["max_violation"] <= LIMIT_TOL
    assert sm["objective"] == sm["global"]["held_mass_objective"]
    assert sm["global"]["worse_than_held_mass"] is False
    assert sm["global"]["qp_retries"] >= 3  # tight options, smaller radius, other solver
    json.dumps(sm, allow_nan=False)


@pytest.mark.parametrize("objective", ["tracking", "peak", "effort"])
def test_the_loop_stops_on_the_dual_bound(objective, dyn, monkeypatch):
    """On the paper run the last iteration stops on the dual bound at the previous
    subproblem's multipliers instead of solving its subproblem: the bound is at most the
    tolerance's decrease and at least the decrease the solved subproblem predicts (the
    same run with the bound switched off, CERTIFY_BELOW = -1; to 1e-9 of J, the clean-up's
    round-off), and the two runs end on the same plan bit for bit, one solve fewer."""
    cfg = Config()
    motion = _motion(cfg)
    settings = _settings(cfg, objective=objective)
    res = scp.optimise(dyn, motion, settings)
    with monkeypatch.context() as mp:
        mp.setattr(scp, "CERTIFY_BELOW", -1.0)
        off = scp.optimise(dyn, motion, settings)
    assert res.converged and off.converged, (res.reason, off.reason)
    last, solved = res.iterations[-1], off.iterations[-1]
    assert last.dual_bound and last.solver == scp.DUAL_BOUND and "dual bound" in res.reason
    assert not any(it.dual_bound for it in res.iterations[:-1] + off.iterations)
    assert len(res.iterations) == len(off.iterations)
    J = last.objective
    assert J == off.iterations[-1].objective
    assert solved.predicted - 1e-9 * J <= last.predicted <= settings.tolerance * J
    for name in ("s", "sd", "u"):
        assert np.array_equal(getattr(res.plan, name), getattr(off.plan, name))
    assert res.objective == off.objective


def test_early_subproblems_are_solved_looser_but_never_stop_the_loop_on_their_gap(dyn, monkeypatch):
    """The first attempt at a subproblem far from the solution takes EARLY_OPTIONS (the
    retries keep theirs), and its solution passes the same checks. A step solved so ends
    the loop only if its prediction plus its gap tolerance is within the tolerance: on
    the paper run with every subproblem early and no dual bound, a tolerance just above
    a step's predicted relative decrease but below it plus the gap (by half the gap)
    does not stop there, one above both (by twice the gap) does. The runs to the default
    tolerance converge to the default run's objective (1e-6 relative: each stops at a
    predicted relative decrease <= 1e-5 + 2.5e-7); the one stopped early is within twice
    its tolerance of it (the model predicts the decrease to ~5 %)."""
    gap = scp.EARLY_OPTIONS["riccati"]["eps_gap"]
    early, tight = scp._attempts("riccati", early=True), scp._attempts("riccati")
    assert early[0].options["eps_gap"] == gap and early[0].options["eps_dual"] == gap
    assert tight[0].options == scp.SOLVER_OPTIONS["riccati"] and early[1:] == tight[1:]
    cfg = Config()
    motion = _motion(cfg)
    ref = scp.optimise(dyn, motion, _settings(cfg))
    monkeypatch.setattr(scp, "EARLY_ABOVE", -np.inf)
    monkeypatch.setattr(scp, "CERTIFY_BELOW", -1.0)
    base = scp.optimise(dyn, motion, _settings(cfg))
    assert base.converged and not any(it.dual_bound for it in base.iterations)
    # the step before the last: its predicted relative decrease sets the tolerances
    i = len(base.iterations) - 2
    rel = base.iterations[i].predicted / base.iterations[i - 1].objective
    assert rel > 2 * gap
    below = scp.optimise(dyn, motion, _settings(cfg, tolerance=rel + 0.5 * gap))
    above = scp.optimise(dyn, motion, _settings(cfg, tolerance=rel + 2.0 * gap))
    assert below.converged and above.converged
    assert len(below.iterations) > i + 1
    assert len(above.iterations) == i + 1
    for r in (base, below):
        assert abs(r.objective - ref.objective) <= 1e-6 * ref.objective
    # (stopped a step early, by its looser tolerance: within twice that of the optimum)
    J = ref.objective
    assert -1e-6 * J <= above.objective - J <= 2.0 * (rel + 2.0 * gap) * J


def test_random_multipliers_never_stop_the_loop_early(short_cfg, short_motion, dyn, monkeypatch):
    """Multipliers that are no subproblem's (the warm starts' bound multipliers replaced
    by random ones of their size, seeded) give bounds above the tolerance's decrease
    (weak duality): the loop never stops on them, solves every subproblem (warm from
    those multipliers) and converges to the run's optimum (1e-6 relative: both stop at a
    predicted relative decrease <= 1e-5)."""
    settings = _settings(short_cfg)
    ref = scp.optimise(dyn, short_motion, settings)
    rng = np.random.default_rng(7)
    real = scp.warm_start

    def random_warm(sol, floor, scale=1.0):
        w = real(sol, floor, scale)
        if w is None:
            return None
        zb = rng.normal(size=w.z_box.shape) * np.max(np.abs(w.z_box))
        return w._replace(z_box=zb)

    monkeypatch.setattr(scp, "warm_start", random_warm)
    res = scp.optimise(dyn, short_motion, settings)
    assert res.converged, res.reason
    assert not any(it.dual_bound for it in res.iterations)
    assert res.objective == pytest.approx(ref.objective, rel=1e-6)


def test_verify_solution_checks_each_condition(short_cfg, short_motion, dyn):
    """A real solution passes; the same with a perturbed variable, a wrong multiplier or
    replaced by a feasible but worse point fails the matching check."""
    settings = _settings(short_cfg, objective="peak")
    n = short_motion.pose.shape[0]
    plan = scp.integrate_plan(np.zeros((n, 3)), SHORT.dt)
    lin = scp.linearise_path(dyn, short_motion, plan)
    prob = scp.build_problem(settings, short_motion, plan, lin, 0.4)
    z0 = scp.iterate_variables(settings, plan, lin, short_motion)
    sol = scp.solve_problem(prob, "piqp", 1)
    good = scp.verify_solution(prob, sol, z0)
    assert good.ok, good.message
    assert good.primal <= scp.PRIMAL_TOL and good.dual <= scp.DUAL_TOL
    bad_x = sol.z.copy()
    bad_x[9 * 5 + 6] += 1e-3  # an acceleration: breaks the integration equalities
    v = scp.verify_solution(prob, sol._replace(z=bad_x), z0)
    assert not v.ok and "primal residual" in v.message
    bad_y = np.asarray(sol.y) * (1 + 1e-2)
    v = scp.verify_solution(prob, sol._replace(y=bad_y), z0)
    assert not v.ok and "dual residual" in v.message
    # the current plan is feasible but (here) not optimal: its multipliers cannot fit
    v = scp.verify_solution(prob, sol._replace(z=z0), z0)
    assert not v.ok
    # a feasible point worse than the current plan, with the true multipliers
    worse = z0.copy()
    worse[-1] += 1.0  # t above the peak: feasible, objective up
    v = scp.verify_solution(prob, sol._replace(z=worse), z0)
    assert not v.ok and "above the current plan" in v.message


@pytest.mark.parametrize("objective,terminal", [("tracking", "rest"), ("peak", "free")])
def test_verification_by_the_stage_form_is_the_matrices(
    short_cfg, short_motion, dyn, objective, terminal
):
    """verify_solution reads P, G and A through the stage form's blocks, rows and
    dynamics where the problem has one (the sparse matrices are then never built or
    copied): the same figures as on the matrices, to round-off (1e-12: the products sum
    the same ~9 terms per entry in another order), for a good and a perturbed solution;
    the structured solver leaves P, G and A unbuilt, and the stage form's products are
    G's and A's."""
    settings = _settings(short_cfg, objective=objective, terminal=terminal)
    n = short_motion.pose.shape[0]
    u = np.random.default_rng(5).uniform(-0.3, 0.3, (n, 3)) * settings.sddot_max
    z = np.concatenate([np.zeros((n, 6)), u], axis=1).ravel()
    plan = scp._plan_from_solution(z, n, settings)
    lin = scp.linearise_path(dyn, short_motion, plan)
    prob = scp.build_problem(settings, short_motion, plan, lin, 0.4)
    z0 = scp.iterate_variables(settings, plan, lin, short_motion)
    sol = scp.solve_problem(prob, "riccati", 1, start=z0)
    assert callable(prob._P)  # not built by the solver
    bad = sol._replace(z=sol.z + 1e-6 * np.random.default_rng(6).normal(size=sol.z.shape))
    by_stages = [scp.verify_solution(prob, s_, z0) for s_ in (sol, bad)]
    assert callable(prob._P) and callable(prob._A)  # nor by the verification
    rng = np.random.default_rng(8)
    xa, va = rng.normal(size=prob.q.shape), rng.normal(size=prob.b.shape)
    Ax, ATv = (f(a) for f, a in zip(scp._equality_products(prob), (xa, va), strict=True))
    if objective == "peak":
        assert callable(prob._G)
        rng = np.random.default_rng(7)
        x, v = rng.normal(size=prob.q.shape), rng.normal(size=prob.h.shape)
        Gx, GTv = (f(a) for f, a in zip(scp._row_products(prob), (x, v), strict=True))
    matrices = qpsolvers.Problem(*prob.unpack())  # (builds P, G and A)
    np.testing.assert_allclose(Ax, matrices.A @ xa, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ATv, matrices.A.T @ va, rtol=0, atol=1e-12)
    if objective == "peak":
        np.testing.assert_allclose(Gx, matrices.G @ x, rtol=0, atol=1e-12)
        np.testing.assert_allclose(GTv, matrices.G.T @ v, rtol=0, atol=1e-12)
    for s_, a in zip((sol, bad), by_stages, strict=True):
        b = scp.verify_solution(matrices, s_, z0)
        assert a.ok == b.ok and a.message.split(" ")[:2] == b.message.split(" ")[:2]
        for name in ("primal", "dual", "complementarity", "objective_excess"):
            np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-9, atol=1e-12)
    assert by_stages[0].ok and not by_stages[1].ok


@pytest.mark.slow
def test_cli_global_peak_writes_the_contract(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[trajectory]\nside = 0.1\ncorner_radius = 0.02\ndt = 0.01\n")
    out = tmp_path / "out"
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "rrr_pin",
            "run",
            "--config",
            str(cfg),
            "--method",
            "global",
            "--objective",
            "peak",
            "--no-figures",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 0, p.stderr
    assert "global peak: objective" in p.stdout and "converged" in p.stdout
    header = (out / "trajectory.csv").read_text().splitlines()[0]
    assert header == ",".join(CSV_COLUMNS)
    sm = json.loads((out / "summary.json").read_text())
    assert sm["method"] == "global" and sm["parameters"]["redundancy"]["objective"] == "peak"
    # forward simulation driven by the plan's efforts reproduces it (rrr-pin validate's
    # own tolerance, 1e-6 m for Pinocchio; exit 9 past it)
    p = subprocess.run(
        [sys.executable, "-m", "rrr_pin", "validate", str(out), "--engine", "pinocchio"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 0, p.stdout + p.stderr
    report = json.loads((out / "validation.json").read_text())
    assert report["passed"] and report["pinocchio"]["max_position_error_m"] < 1e-6
    # a bad flag value: one line, status 2, no output folder
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "rrr_pin",
            "run",
            "--config",
            str(cfg),
            "--method",
            "global",
            "--max-iterations",
            "0",
            "--out",
            str(tmp_path / "bad"),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 2
    assert "redundancy.max_iterations" in p.stderr and len(p.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "bad").exists()


def test_missing_sparse_solver_names_the_package(monkeypatch):
    monkeypatch.setattr(
        qpsolvers, "available_solvers", [s for s in qpsolvers.available_solvers if s != "piqp"]
    )
    with pytest.raises(ConfigError, match="pip install piqp") as e:
        scp.check_solver("piqp")
    assert e.value.key == "redundancy.global_solver"


def test_iteration_cap_is_reported(short_cfg, short_motion, dyn):
    res = scp.optimise(dyn, short_motion, _settings(short_cfg, objective="peak", max_iterations=1))
    assert not res.converged and res.reason == "iteration cap (1) reached"
    assert len(res.iterations) == 1 and res.max_violation <= LIMIT_TOL
    # still a descent from the masses at rest
    held = scp.integrate_plan(np.zeros_like(short_motion.pose), SHORT.dt)
    rest = scp.linearise_path(dyn, short_motion, held)
    settings = _settings(short_cfg, objective="peak")
    assert res.objective < scp.plan_objective(settings, short_motion, held, rest)


def test_initial_plan_is_checked(short_cfg, short_motion, dyn):
    n = short_motion.pose.shape[0]
    settings = _settings(short_cfg, objective="effort")
    bad = scp.integrate_plan(np.full((n, 3), 9.0), SHORT.dt)  # above sddot_max = 8
    with pytest.raises(InfeasibleLimitsError, match="initial plan"):
        scp.optimise(dyn, short_motion, settings, initial=bad)
    # a feasible start (here: a previous optimum) is accepted and converges at once
    res = scp.optimise(dyn, short_motion, settings)
    again = scp.optimise(dyn, short_motion, settings, initial=res.plan)
    assert again.converged and len(again.iterations) <= 2
    assert again.objective <= res.objective * (1 + 1e-9)


@pytest.mark.slow
def test_cli_global_flags_need_the_global_method(tmp_path):
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "rrr_pin",
            "run",
            "--objective",
            "peak",
            "--out",
            str(tmp_path / "out"),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 2
    assert "--objective applies to --method global only (method is 'qp')" in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------------------ long slow paths

#: The two long paths of issue 14 (slow square, 1 s ramps): 8,696 and 12,943 rows. PIQP
#: stopped there after 1-2 iterations with a negative predicted decrease reported as
#: converged (objectives 0.2387 and 6.436 against Clarabel's 0.0039994 and 0.0011619).
LONG_PATHS = {0.015: 8696, 0.01: 12943}


@pytest.fixture(scope="module")
def long_motions():
    return {
        speed: _motion(Config(trajectory=TrajectoryParams(speed=speed, ramp_time=1.0)))
        for speed in LONG_PATHS
    }


def _long_settings(speed, **kw):
    cfg = Config(trajectory=TrajectoryParams(speed=speed, ramp_time=1.0))
    return scp.GlobalSettings.from_config(cfg, **kw), cfg


@pytest.mark.slow
@pytest.mark.parametrize("speed", sorted(LONG_PATHS))
def test_long_paths_tracking_converge_and_solvers_agree(speed, long_motions, dyn):
    """Both solvers converge (on a verified step or the dual bound), agree to 1e-4
    relative (both stop at a predicted relative decrease <= 1e-5; measured agreement
    ~1e-9), keep every limit and the start and end conditions to 1e-9, and beat the
    held-mass plan by orders of magnitude (the masses move: the old false convergence
    left them at s = 0)."""
    motion = long_motions[speed]
    assert motion.pose.shape[0] == LONG_PATHS[speed]
    out = {}
    for solver in ("riccati", "clarabel"):
        settings, cfg = _long_settings(speed, objective="tracking", solver=solver)
        res = scp.optimise(dyn, motion, settings)
        assert res.converged, (solver, res.reason)
        assert res.reason.startswith("predicted relative decrease")
        assert res.max_violation <= LIMIT_TOL
        assert not res.worse_than_held
        assert res.objective < 1e-2 * res.held_objective
        assert np.abs(res.plan.s).max() > 1e-3
        for it in res.iterations:
            if it.predicted is not None:
                assert it.predicted >= 0.0  # a verified step never predicts an increase
            # solved by the solver under test, no fallback (or the dual bound at its
            # multipliers, the last iteration only)
            assert it.solver == solver or (it.dual_bound and it is res.iterations[-1])
        out[solver] = res.objective
    assert out["riccati"] == pytest.approx(out["clarabel"], rel=1e-4)


@pytest.mark.slow
@pytest.mark.parametrize("speed", [0.015, 0.01])
def test_long_path_peak_below_the_held_mass_plan(speed, long_motions, dyn):
    """The peak plan on the 8,696- and 12,943-row paths: converged (on a verified step or
    the dual bound), within the limits, its objective and its largest torque below the
    held-mass plan's (which is feasible), and the two solvers agree to 1e-4 relative
    (measured 2.8e-6 on the longer path; Clarabel takes ~40 s there)."""
    motion = long_motions[speed]
    assert motion.pose.shape[0] == LONG_PATHS[speed]
    out = {}
    for solver in ("riccati", "clarabel"):
        settings, _ = _long_settings(speed, objective="peak", solver=solver)
        res = scp.optimise(dyn, motion, settings)
        assert res.converged, (solver, res.reason)
        assert res.max_violation <= LIMIT_TOL
        assert res.objective < res.held_objective and not res.worse_than_held
        held = scp.path_polynomials(dyn, motion.pose, motion.twist, motion.acc).tau0
        assert np.abs(res.lin.tau).max() < np.abs(held).max()
        # solved by the solver under test on every iteration (a structured solve that
        # failed its checks would pass to Clarabel and hide here otherwise)
        assert all(
            it.solver == solver or (it.dual_bound and it is res.iterations[-1])
            for it in res.iterations
        ), [it.solver for it in res.iterations]
        out[solver] = res.objective
    assert out["riccati"] == pytest.approx(out["clarabel"], rel=1e-4)


# ------------------------------------------------------------------ breakpoints


def test_breakpoint_samples_are_the_efforts_at_the_jumps(dyn):
    """The paper square's platform acceleration jumps at the ramp ends and the corner
    entries and exits. Every sample sits 1e-10 s from such a breakpoint (on the side of
    its step), and its torque is Pinocchio's closed-loop inverse dynamics of the platform
    there with the sliders on their step's law (independent of the polynomials): to
    1e-9 of the torque scale."""
    cfg = Config()
    traj = from_params(cfg.trajectory)
    grid = traj.sample_grid()
    ex = scp.breakpoint_samples(dyn, traj, grid.t)
    assert ex is not None
    bp = np.asarray(traj.breakpoints)
    t_s = grid.t[ex.step] + ex.offset
    assert np.all(np.min(np.abs(t_s[:, None] - bp[None, :]), axis=1) <= 1e-10 + 1e-15)
    assert np.all((ex.offset > 0) & (ex.offset <= cfg.trajectory.dt + 1e-15))
    # a jump inside a step gives two samples, one on a row one (the row's own is after)
    inside = [b for b in bp if np.min(np.abs(grid.t - b)) > 1e-8 * cfg.trajectory.dt]
    assert len(inside) >= 8 and ex.step.shape[0] >= 2 * len(inside)
    n = grid.t.shape[0]
    rng = np.random.default_rng(4)
    plan = scp.integrate_plan(rng.uniform(-2, 2, (n, 3)), cfg.trajectory.dt)
    motion = scp.PlatformMotion(grid.pose, grid.twist, grid.acc, [None] * n, np.zeros((n, 3)), ex)
    poly = scp.path_polynomials(dyn, grid.pose, grid.twist, grid.acc)
    lin = scp.linearise_poly(poly, plan)
    smp = scp._samples(scp.GlobalSettings(objective="peak"), motion, plan, lin)
    m = ex.step.shape[0]
    tau_ex = smp.tau[-m:]
    at = traj.sample_many(t_s)
    for j in range(m):
        k, o = ex.step[j], ex.offset[j]
        s = plan.s[k] + o * plan.sd[k] + 0.5 * o * o * plan.u[k]
        sd = plan.sd[k] + o * plan.u[k]
        ref = dyn.inverse_dynamics(at.pose[j], at.twist[j], at.acc[j], s, sd, plan.u[k]).tau
        np.testing.assert_allclose(tau_ex[j], ref, rtol=0, atol=1e-9 * max(1.0, np.abs(ref).max()))


@pytest.mark.slow
def test_peak_plan_bounds_its_continuous_time_peak():
    """At 0.25 m/s the square has breakpoints inside steps. The peak plan's largest
    torque in continuous time (the plan's own inverse dynamics at every RK4 stage of
    rrr-pin track's schedule, which splits the steps at the breakpoints: independent of
    the optimiser's samples) exceeds its objective's peak by the smooth variation within
    a step only: measured 10.6677 against 10.6652 N m (2.3e-4 relative; 11.36 N m when
    only the rows and the values just before them were bounded)."""
    from rrr_pin.tracking import prepare_tracking

    cfg = Config(
        trajectory=TrajectoryParams(speed=0.25),
        redundancy=RedundancyParams(method="global", objective="peak"),
    )
    res = run(cfg)
    sampled = max(max(res.summary["peak_tau"]), max(res.summary["peak_tau_before_rows"]))
    ref = prepare_tracking(cfg, res.columns, 8).refs["with_masses"]
    cont = max(np.abs(getattr(ref, a)[:, :3]).max() for a in ("u_start", "u_mid", "u_end"))
    assert sampled <= cont + 1e-9
    assert cont <= sampled * (1.0 + 1e-3)


def test_working_set_holds_the_breakpoints_steps(short_cfg, dyn):
    """The working set of a peak subproblem holds every torque sampled at the steps of
    the trajectory's breakpoints and the steps after them, including ones far below
    the fraction of the peak that selects the others (the test checks that some are)."""
    motion = platform_motion(short_cfg, "peak")
    assert motion.extra is not None and motion.extra.step.size
    settings = _settings(short_cfg, objective="peak")
    n = motion.pose.shape[0]
    plan = scp.integrate_plan(np.zeros((n, 3)), SHORT.dt)
    poly = scp.path_polynomials(dyn, motion.pose, motion.twist, motion.acc, motion.kin)
    lin = scp.linearise_poly(poly, plan)
    keep = scp.working_components(settings, motion, plan, lin).reshape(-1, 3)
    smp = scp._samples(settings, motion, plan, lin)
    at = np.isin(smp.step, np.r_[motion.extra.step, motion.extra.step + 1])
    assert keep[at].all()
    mag = np.abs(smp.tau)
    low = mag < scp.WORKING_SET_FRACTION * mag.max()
    assert (at[:, None] & low).any()  # kept by the breakpoint rule alone
    assert not keep[low & ~at[:, None]].any()  # the rest: the fraction rule


@pytest.mark.parametrize("share, restricted", [(0.0, False), (1.0, True)])
def test_large_working_set_is_solved_whole(short_cfg, dyn, monkeypatch, share, restricted):
    """Where a peak subproblem's working set would hold more than
    ``WORKING_SET_MAX_SHARE`` of the components, the subproblem is solved whole; the
    plan is the same optimum either way (1e-6 relative: the SCP's tolerance 1e-5 on a
    predicted decrease bounds the distance to the optimum's objective)."""
    motion = platform_motion(short_cfg, "peak")
    settings = _settings(short_cfg, objective="peak")
    calls = []
    real = scp_solve.solve_working_set

    def spy(*a, **k):
        calls.append(np.mean(a[1]))
        return real(*a, **k)

    # (patched where the subproblems' solve looks it up: scp_solve._solve)
    monkeypatch.setattr(scp_solve, "solve_working_set", spy)
    monkeypatch.setattr(scp, "WORKING_SET_MAX_SHARE", share)
    res = scp.optimise(dyn, motion, settings)
    assert res.converged
    assert bool(calls) == restricted
    monkeypatch.setattr(scp, "WORKING_SET_MAX_SHARE", 1.0 - share)
    other = scp.optimise(dyn, motion, settings)
    assert other.objective == pytest.approx(res.objective, rel=1e-6)


def test_working_set_solves_the_whole_peak_subproblem(short_cfg, short_motion, dyn):
    """A peak subproblem solved on a working set of its epigraph rows (grown by the
    violated ones) has the whole problem's optimum: its solution passes
    :func:`scp.verify_solution` on the whole problem, with the same objective as the
    whole solve to the solvers' accuracy (1e-7 of the normalised objective, 1 at the
    iterate), whether it starts from the peak's neighbourhood or from one row, by PIQP
    and by the structured solver."""
    settings = _settings(short_cfg, objective="peak")
    n = short_motion.pose.shape[0]
    plan = scp.integrate_plan(np.zeros((n, 3)), SHORT.dt)
    poly = scp.path_polynomials(
        dyn, short_motion.pose, short_motion.twist, short_motion.acc, short_motion.kin
    )
    lin = scp.linearise_poly(poly, plan)
    prob = scp.build_problem(settings, short_motion, plan, lin, 0.4)
    z0 = scp.iterate_variables(settings, plan, lin, short_motion)
    whole = scp.solve_problem(prob, "piqp", 1)

    def obj(z):
        return 0.5 * float(z @ (prob.P @ z)) + float(prob.q @ z)

    near = scp.working_components(settings, short_motion, plan, lin)
    one = np.zeros_like(near)
    one[0] = True
    assert 0 < near.sum() < near.size
    for solver in ("piqp", "riccati"):
        for start in (near, one):
            sol = scp.solve_working_set(prob, start, solver, 1, start=z0)
            check = scp.verify_solution(prob, sol, z0)
            assert check.ok, (solver, check.message)
            assert obj(sol.z) == pytest.approx(obj(whole.z), abs=1e-7), solver
