"""The structured interior-point solver of the SCP's subproblems (rrr_pin.redundancy.riccati).

Its answers are checked by independent means: Clarabel (a general conic interior-point
solver on the sparse matrices) on the same subproblems, and the SCP's own verification
(primal and dual residuals, multiplier signs, complementarity) on the sparse matrices,
which the Riccati recursion never reads.
"""

from __future__ import annotations

import gc
import weakref

import numpy as np
import pytest
import qpsolvers
import scipy.sparse as sp
from numpy.testing import assert_allclose
from test_scp import SHORT, _motion

from rrr_pin.dynamics import RRRDynamics
from rrr_pin.errors import SolverError
from rrr_pin.params import Config
from rrr_pin.redundancy import riccati, scp

#: Objective agreement with Clarabel on a normalised subproblem (objective 1 at the
#: current plan): both stop at a duality gap <= ~1e-10 (Clarabel's tol_gap_abs 1e-10,
#: riccati's eps_gap 1e-10), so their optima differ by a few 1e-10.
OBJECTIVE_TOL = 1e-8


@pytest.fixture(scope="module")
def dyn():
    return RRRDynamics()


@pytest.fixture(scope="module")
def motion():
    return _motion(Config(trajectory=SHORT))


def _subproblem(dyn, motion, objective, terminal, seed, radius=0.4):
    """A subproblem around a random feasible plan (accelerations within half the limit,
    brought back to rest by the SCP's own clean-up for ``terminal = "rest"``)."""
    cfg = Config(trajectory=SHORT)
    settings = scp.GlobalSettings.from_config(cfg, objective=objective, terminal=terminal)
    n = motion.pose.shape[0]
    rng = np.random.default_rng(seed)
    u = rng.uniform(-0.5, 0.5, (n, 3)) * settings.sddot_max * (seed > 0)
    z = np.concatenate([np.zeros((n, 6)), u], axis=1).ravel()
    plan = scp._plan_from_solution(z, n, settings)
    assert scp._feasible(plan, settings)
    lin = scp.linearise_path(dyn, motion, plan)
    prob = scp.build_problem(settings, motion, plan, lin, radius)
    return prob, scp.iterate_variables(settings, plan, lin, motion)


def _objective(prob, z):
    return 0.5 * float(z @ (prob.P @ z)) + float(prob.q @ z)


CASES = [
    (objective, terminal, seed)
    for objective in ("tracking", "peak", "effort")
    for terminal in ("rest", "free")
    for seed in (0, 1, 2)
]


@pytest.mark.parametrize("objective,terminal,seed", CASES)
def test_matches_clarabel_and_passes_the_checks(dyn, motion, objective, terminal, seed):
    """On real subproblems (every objective and end condition, from rest and from random
    plans): the solution passes the SCP's verification on the sparse matrices and its
    objective equals Clarabel's to OBJECTIVE_TOL; the limits hold to the QP's margin."""
    prob, z0 = _subproblem(dyn, motion, objective, terminal, seed)
    r = riccati.solve(prob, z0=z0)
    assert r.converged
    sol = scp.SubproblemSolution(r.z, r.converged, r.y, r.z_ineq, r.z_box)
    check = scp.verify_solution(prob, sol, z0)
    assert check.ok, check.message
    ref = qpsolvers.solve_problem(prob, solver="clarabel", **scp.SOLVER_OPTIONS["clarabel"])
    assert ref.found
    assert _objective(prob, r.z) == pytest.approx(_objective(prob, ref.x), abs=OBJECTIVE_TOL)
    assert np.all(r.z >= prob.lb - 1e-9) and np.all(r.z <= prob.ub + 1e-9)
    assert_allclose(prob.A @ r.z, prob.b, atol=1e-12)  # the recursion integrates exactly


@pytest.mark.parametrize("objective", ["tracking", "peak"])
def test_stage_form_is_the_matrices(dyn, motion, objective):
    """The stage form the SCP hands over with its problem equals the one read back from
    the sparse matrices (independent code), entry by entry, and both give one solution."""
    prob, z0 = _subproblem(dyn, motion, objective, "rest", 1)
    carried = prob.stages
    read = riccati.stage_problem(prob)
    assert read.dt == carried.dt and read.rest == carried.rest and read.peak == carried.peak
    for name in ("Q", "q", "lb", "ub", "g", "c", "h"):
        assert_allclose(getattr(read, name), getattr(carried, name), rtol=0, atol=1e-15)
    assert np.array_equal(read.g_row, carried.g_row)
    a = riccati.solve(prob, z0=z0)
    b = riccati.solve(scp.qpsolvers.Problem(*prob.unpack()), z0=z0)  # without the stages
    assert_allclose(a.z, b.z, atol=1e-12)


def test_refuses_a_problem_of_another_structure(dyn, motion):
    """A coupling between rows in the objective, or dynamics that are not the exact
    integration, is refused with a SolverError (never misread)."""
    prob, _ = _subproblem(dyn, motion, "tracking", "rest", 0)
    plain = qpsolvers.Problem(*prob.unpack())
    P = sp.lil_matrix(plain.P)
    P[0, 9] = P[9, 0] = 1e-3  # rows 0 and 1 coupled
    with pytest.raises(SolverError, match="objective is not in stage form"):
        riccati.solve(qpsolvers.Problem(P.tocsc(), *plain.unpack()[1:]))
    A = sp.lil_matrix(plain.A)
    A[0, 3] *= 1.5  # a wrong time step in one row only
    args = list(plain.unpack())
    args[4] = A.tocsc()
    with pytest.raises(SolverError, match="equalities is not in stage form"):
        riccati.solve(qpsolvers.Problem(*args))


def test_a_nonconvex_block_raises_with_the_problem(dyn, motion):
    """A row whose accelerations' block is negative definite makes the first Newton
    system indefinite: SolverError with the problem attached (the SCP then retries with
    the next solver)."""
    prob, z0 = _subproblem(dyn, motion, "tracking", "rest", 0)
    st = prob.stages
    Q = st.Q.copy()
    Q[5, 6:9, 6:9] = -1e6 * np.eye(3)
    bad = scp.StagedProblem(*prob.unpack(), stages=st._replace(Q=Q))
    with pytest.raises(SolverError) as e:
        riccati.solve(bad, z0=z0)
    assert e.value.problem is bad


def test_scp_with_riccati_matches_piqp_on_the_paper_grid(dyn):
    """The whole SCP (default solver) against PIQP on the paper run's grid, both
    objectives: the same optimum to 1e-6 relative (each stops at a predicted relative
    decrease <= 1e-5 from a verified step; measured agreement 3e-11 tracking, 1.6e-9
    peak) and every limit to 1e-9."""
    cfg = Config()
    m = _motion(cfg)
    for objective in ("tracking", "peak"):
        vals = {}
        for solver in ("riccati", "piqp"):
            settings = scp.GlobalSettings.from_config(cfg, objective=objective, solver=solver)
            res = scp.optimise(dyn, m, settings)
            assert res.converged, (objective, solver, res.reason)
            assert res.max_violation <= 1e-9
            assert res.retries == 0  # no attempt failed the checks
            vals[solver] = res.objective
        assert vals["riccati"] == pytest.approx(vals["piqp"], rel=1e-6), objective


def test_default_solver_is_riccati():
    assert Config().redundancy.global_solver == "riccati"
    assert scp.GlobalSettings().solver == "riccati"


@pytest.mark.parametrize("dt", [0.001, 0.005, 0.05])
def test_rest_maps_reach_rest_in_two_steps(dt):
    """The end at rest as maps of x_{n-3}: from any state, row n-3 = T3 x and row
    n-2 = T2 x follow the exact integration (row n-2's state is F applied to row n-3)
    and reach x_{n-1} = 0, with the last row's acceleration 0 (to round-off relative
    to the entries' scale, 1/dt^2)."""
    T3, T2, _ = riccati._rest_maps(dt)
    F = riccati.dynamics_matrix(dt)
    x = np.random.default_rng(3).normal(size=(6, 20))
    z3, z2 = T3 @ x, T2 @ x
    assert_allclose(z3[:6], x, atol=0)
    assert_allclose(z2[:6], F @ z3, atol=1e-12 / dt**2)
    assert_allclose(F @ z2, 0.0, atol=1e-12 / dt**2)


def test_both_forms_of_the_end_at_rest_agree(dyn, motion, monkeypatch):
    """The eliminated end at rest (default) and the carried multipliers (its fallback,
    forced here by making the eliminated form report no convergence) give the same
    optimum (OBJECTIVE_TOL) and both pass the checks."""
    prob, z0 = _subproblem(dyn, motion, "peak", "rest", 2)
    a = riccati.solve(prob, z0=z0)
    calls = []
    real = riccati._result

    def unconverged_when_eliminated(problem, st, z, y, lo, up, g, converged, it):
        calls.append(converged)
        return real(problem, st, z, y, lo, up, g, converged and len(calls) > 1, it)

    monkeypatch.setattr(riccati, "_result", unconverged_when_eliminated)
    b = riccati.solve(prob, z0=z0)
    assert len(calls) == 2  # the eliminated form, then the carried multipliers
    for r in (a, b):
        sol = scp.SubproblemSolution(r.z, r.converged, r.y, r.z_ineq, r.z_box)
        assert r.converged and scp.verify_solution(prob, sol, z0).ok
    assert _objective(prob, a.z) == pytest.approx(_objective(prob, b.z), abs=OBJECTIVE_TOL)


def test_rows_not_in_pairs(dyn, motion):
    """The epigraph rows come in pairs (g, -g) and are assembled once per pair; a
    problem whose rows are not (one side of one torque dropped) goes through the
    row-by-row assembly and still equals Clarabel's optimum (OBJECTIVE_TOL)."""
    prob, z0 = _subproblem(dyn, motion, "peak", "rest", 1)
    keep = np.arange(prob.G.shape[0]) != 7
    st = prob.stages
    assert riccati._paired(st)
    sub = scp.StagedProblem(
        prob.P,
        prob.q,
        sp.csc_matrix(prob.G)[keep],
        prob.h[keep],
        prob.A,
        prob.b,
        prob.lb,
        prob.ub,
        stages=st._replace(g=st.g[keep], g_row=st.g_row[keep], c=st.c[keep], h=st.h[keep]),
    )
    assert not riccati._paired(sub.stages)
    r = riccati.solve(sub, z0=z0)
    check = scp.verify_solution(
        sub, scp.SubproblemSolution(r.z, r.converged, r.y, r.z_ineq, r.z_box), z0
    )
    assert r.converged and check.ok, check.message
    ref = qpsolvers.solve_problem(sub, solver="clarabel", **scp.SOLVER_OPTIONS["clarabel"])
    assert _objective(sub, r.z) == pytest.approx(_objective(sub, ref.x), abs=OBJECTIVE_TOL)


def test_paired_cache(dyn, motion, monkeypatch):
    """Whether the rows are paired is scanned once per stage problem by a run's
    :class:`riccati.SolverCache` (by the identity of its rows' arrays); a problem with
    other rows is scanned anew, and the answer is each one's own; without a cache every
    call scans; the cache holds no problem alive."""
    from rrr_pin.redundancy import _compiled

    prob, _ = _subproblem(dyn, motion, "peak", "rest", 1)
    st = prob.stages
    scans = []
    real = _compiled.paired_rows
    monkeypatch.setattr(_compiled, "paired_rows", lambda *a: scans.append(1) or real(*a))
    cache = riccati.SolverCache()
    assert riccati._paired(st, cache) and cache.paired(st)
    assert len(scans) == 1
    keep = np.arange(st.g.shape[0]) != 7
    odd = st._replace(g=st.g[keep], g_row=st.g_row[keep], c=st.c[keep], h=st.h[keep])
    assert not cache.paired(odd) and not cache.paired(odd)
    assert cache.paired(st)
    assert len(scans) == 2
    for _ in range(riccati.PAIRED_MEMO_SIZE):  # other rows push it out
        cache.paired(st._replace(g=st.g.copy()))
    assert cache.paired(st) and len(scans) == 3 + riccati.PAIRED_MEMO_SIZE
    assert riccati._paired(st) and riccati._paired(st)  # (no cache: a scan each)
    assert len(scans) == 5 + riccati.PAIRED_MEMO_SIZE
    # the cache keeps no rows alive: once a problem is gone, so is its rows' array
    other = st._replace(g=st.g.copy())
    cache.paired(other)
    ref = weakref.ref(other.g)
    del other
    gc.collect()
    assert ref() is None


def _dense_riccati(Q, C, alpha, beta, first, Gn):
    """The backward Riccati pass written densely in NumPy (9x9 blocks, the 6x9 dynamics
    matrix, np.linalg.cholesky / solve): the reference of the compiled kernel."""
    n_p = Gn.shape[1]
    F = np.hstack([np.kron(np.array([[alpha[c]], [beta[c]]]), np.eye(3)) for c in range(3)])
    P, Gam = np.zeros((6, 6)), Gn.copy()
    Psi = np.zeros((n_p, n_p))
    out = {}
    for k in range(first, -1, -1):
        H = Q[k] + F.T @ P @ F
        Z = C[k] + F.T @ Gam
        Huu, Hux, Zu = H[6:, 6:], H[6:, :6], Z[6:]
        K = -np.linalg.solve(Huu, Hux)
        M = -np.linalg.solve(Huu, Zu)
        out[k] = (np.linalg.cholesky(Huu), K, M)
        P = H[:6, :6] + H[:6, 6:] @ K
        Gam = Z[:6] + H[:6, 6:] @ M
        Psi = Psi + Zu.T @ M
        out[k] += (P, Gam)
    return out, Psi


@pytest.mark.parametrize("n_params", [0, 1, 7])
def test_factor_kernel_matches_a_dense_riccati_pass(n_params):
    """The generated scalar kernel against the dense pass on random positive definite
    blocks (the carried form of the end at rest: elim off). Tolerance 1e-10 relative:
    both are backward-stable, so over 40 rows of condition ~1e3 they agree to ~1e-12."""
    from rrr_pin.redundancy._compiled import factor

    rng = np.random.default_rng(3)
    n, dt = 40, 0.005
    R = rng.normal(size=(n, 9, 9))
    Q = np.einsum("kij,klj->kil", R, R) + 0.1 * np.eye(9)
    C = rng.normal(size=(n, 9, n_params))
    Gn = rng.normal(size=(6, n_params))
    alpha, beta = np.array([1.0, dt, 0.5 * dt * dt]), np.array([0.0, 1.0, dt])
    first = n - 2
    L, K, M = np.zeros((n, 3, 3)), np.zeros((n, 3, 6)), np.zeros((n, 3, n_params))
    P, Gam = np.zeros((n + 1, 6, 6)), np.zeros((n + 1, 6, n_params))
    Psi, Zw = np.zeros((n_params, n_params)), np.zeros((9, n_params))
    none = np.zeros((9, 6))
    bad = factor(Q, C, alpha, beta, first, Gn, False, none, none, L, K, M, P, Gam, Psi, Zw)
    assert bad == -1
    ref, Psi_ref = _dense_riccati(Q, C, alpha, beta, first, Gn)
    for k in (0, first // 2, first):
        L_ref, K_ref, M_ref, P_ref, G_ref = ref[k]
        for got, want in ((L[k], L_ref), (K[k], K_ref), (M[k], M_ref), (P[k], P_ref)):
            assert_allclose(got, want, rtol=1e-10, atol=1e-10 * np.max(np.abs(want), initial=1))
        assert_allclose(Gam[k], G_ref, rtol=1e-10, atol=1e-10 * np.max(np.abs(G_ref), initial=1))
    assert_allclose(Psi, Psi_ref, rtol=1e-10, atol=1e-10 * np.max(np.abs(Psi_ref), initial=1))
    # a block that is not positive definite is reported by its row
    Q[5, 6:, 6:] = -np.eye(3)
    bad = factor(Q, C, alpha, beta, first, Gn, False, none, none, L, K, M, P, Gam, Psi, Zw)
    assert bad == 5


def test_generated_factor_kernel_is_current():
    """_compiled_factor.py holds what scripts/generate_factor.py writes (no hand edits)."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "scripts" / "generate_factor.py"
    spec = importlib.util.spec_from_file_location("generate_factor", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.current() == mod.generate()


def _verified(prob, r, z0):
    sol = scp.SubproblemSolution(r.z, r.converged, r.y, r.z_ineq, r.z_box)
    return r.converged and scp.verify_solution(prob, sol, z0).ok


def _warm(r, floor):
    return riccati.WarmStart(r.y, r.z_ineq, r.z_box, floor)


@pytest.mark.parametrize("objective,terminal", [("tracking", "rest"), ("peak", "free")])
def test_warm_start_from_its_own_solution_stops_at_once(dyn, motion, objective, terminal):
    """Started from its own solution's multipliers (floor 1e-12), a subproblem is solved
    again in at most 3 iterations (a cold start takes 9 or more here) with the same
    optimum (OBJECTIVE_TOL): the multipliers go from the problem's order back to the
    recursion's without loss (a permuted y leaves a dual residual of the multipliers'
    size, which takes as many iterations as a cold start)."""
    prob, z0 = _subproblem(dyn, motion, objective, terminal, 1)
    cold = riccati.solve(prob, z0=z0)
    again = riccati.solve(prob, z0=cold.z, warm=_warm(cold, 1e-12))
    assert cold.iterations >= 9
    assert again.iterations <= 3
    assert _verified(prob, again, z0)
    assert _objective(prob, again.z) == pytest.approx(_objective(prob, cold.z), abs=OBJECTIVE_TOL)


@pytest.mark.parametrize("objective", ["tracking", "peak", "effort"])
def test_warm_start_on_the_next_subproblem(dyn, motion, objective):
    """The SCP's use: the subproblem around the previous one's solution, started from
    that solution's multipliers (the SCP's floor: the square of the first step's
    predicted relative decrease, clipped) gives Clarabel's optimum (OBJECTIVE_TOL) and
    passes the checks. (From these random plans the first step is large and the warm
    start saves no iterations: 8 against 9 for effort; the SCP's savings are tested on
    a whole run below.)"""
    cfg = Config(trajectory=SHORT)
    settings = scp.GlobalSettings.from_config(cfg, objective=objective)
    prob, z0 = _subproblem(dyn, motion, objective, "rest", 2)
    first = riccati.solve(prob, z0=z0)
    n = motion.pose.shape[0]
    plan = scp._plan_from_solution(first.z, n, settings)
    lin = scp.linearise_path(dyn, motion, plan)
    nxt = scp.build_problem(settings, motion, plan, lin, 0.4)
    z1 = scp.iterate_variables(settings, plan, lin, motion)
    rel = (_objective(prob, z0) - _objective(prob, first.z)) / abs(_objective(prob, z0))
    floor = min(max(rel * rel, scp.WARM_FLOOR_MIN), scp.WARM_FLOOR_MAX)
    warm = riccati.solve(nxt, z0=z1, warm=_warm(first, floor))
    assert _verified(nxt, warm, z1)
    ref = qpsolvers.solve_problem(nxt, solver="clarabel", **scp.SOLVER_OPTIONS["clarabel"])
    assert ref.found
    assert _objective(nxt, warm.z) == pytest.approx(_objective(nxt, ref.x), abs=OBJECTIVE_TOL)


def _next_subproblem(dyn, motion, objective, terminal, seed):
    """A subproblem around the solution of :func:`_subproblem`'s, with that solution's
    multipliers as the warm start (floor 1e-6)."""
    settings = scp.GlobalSettings.from_config(
        Config(trajectory=SHORT), objective=objective, terminal=terminal
    )
    prob, z0 = _subproblem(dyn, motion, objective, terminal, seed)
    first = riccati.solve(prob, z0=z0)
    plan = scp._plan_from_solution(first.z, motion.pose.shape[0], settings)
    lin = scp.linearise_path(dyn, motion, plan)
    nxt = scp.build_problem(settings, motion, plan, lin, 0.4)
    return nxt, scp.iterate_variables(settings, plan, lin, motion), _warm(first, 1e-6)


def _bound_count(prob):
    return int(np.count_nonzero(np.isfinite(prob.lb)) + np.count_nonzero(np.isfinite(prob.ub)))


@pytest.mark.parametrize("objective", ["tracking", "peak", "effort"])
@pytest.mark.parametrize("terminal", ["rest", "free"])
def test_screened_bounds_give_the_optimum_of_all(dyn, motion, objective, terminal):
    """Warm-started with bound_screen 0.2 (the SCP's), most bounds are left out (over
    3/4 here: 80-97 %) and the solution is still the subproblem's: it passes the SCP's checks,
    which read every bound (the left-out ones with multiplier 0), at the optimum of the
    solve with every bound (OBJECTIVE_TOL)."""
    prob, z1, warm = _next_subproblem(dyn, motion, objective, terminal, 1)
    every = riccati.solve(prob, riccati.IpmSettings(), z1, warm)
    screened = riccati.solve(prob, riccati.IpmSettings(bound_screen=0.2), z1, warm)
    assert every.screened == 0 and every.rounds == 1
    assert screened.screened > 0.75 * _bound_count(prob)
    assert _verified(prob, every, z1) and _verified(prob, screened, z1)
    assert _objective(prob, screened.z) == pytest.approx(
        _objective(prob, every.z), abs=OBJECTIVE_TOL
    )


def test_a_bound_a_screened_solution_breaks_joins_the_next_round(dyn, motion, monkeypatch):
    """With nearly every bound left out (bound_screen 1e-9), the first solve's solution
    breaks bounds (by more than 1e-6 here: the join is needed); they join, the rounds go
    on from that solution, and the last one passes the checks at the optimum of the
    solve with every bound (OBJECTIVE_TOL). With BOUND_ROUNDS = 1 the second round has
    every bound."""
    from rrr_pin.redundancy import _compiled

    prob, z1, warm = _next_subproblem(dyn, motion, "peak", "rest", 1)
    real_ipm = _compiled.ipm
    solutions, kept = [], []

    def recorded(*args):
        out = real_ipm(*args)
        solutions.append(args[21].copy())  # (z: the kernel's solution)
        kept.append(args[2].shape[0])  # (the bounds in the solve)
        return out

    monkeypatch.setattr(_compiled, "ipm", recorded)
    every = riccati.solve(prob, riccati.IpmSettings(), z1, warm)
    all_bounds = kept[-1]
    solutions.clear()
    kept.clear()
    r = riccati.solve(prob, riccati.IpmSettings(bound_screen=1e-9), z1, warm)
    broken = np.maximum(prob.lb - solutions[0], solutions[0] - prob.ub)
    assert np.max(broken) > 1e-6
    assert r.rounds >= 2 and len(solutions) >= 2 and kept[1] > kept[0]
    assert _verified(prob, r, z1)
    assert _objective(prob, r.z) == pytest.approx(_objective(prob, every.z), abs=OBJECTIVE_TOL)
    monkeypatch.setattr(riccati, "BOUND_ROUNDS", 1)
    kept.clear()
    capped = riccati.solve(prob, riccati.IpmSettings(bound_screen=1e-9), z1, warm)
    assert capped.rounds == 2 and capped.screened == 0
    assert kept[-1] == all_bounds
    assert _verified(prob, capped, z1)


@pytest.mark.parametrize("objective", ["tracking", "effort"])
@pytest.mark.parametrize("terminal", ["rest", "free"])
def test_cold_screen_from_the_free_minimiser(dyn, motion, objective, terminal):
    """Cold-started with bound_screen 0.2, the bounds kept are those near the start or
    near the objective's minimiser over the equalities alone: here over 80 % are left
    out in one round, and the solution passes the checks at the optimum of the solve
    with every bound (OBJECTIVE_TOL). A screen of 1e-9 keeps fewer, one of these
    subproblems needs a second round (measured: 4-7 more iterations), and it still
    ends at that optimum."""
    prob, z0 = _subproblem(dyn, motion, objective, terminal, 1)
    every = riccati.solve(prob, z0=z0)
    screened = riccati.solve(prob, riccati.IpmSettings(bound_screen=0.2), z0=z0)
    assert screened.screened > 0.8 * _bound_count(prob) and screened.rounds == 1
    assert _verified(prob, screened, z0)
    assert _objective(prob, screened.z) == pytest.approx(
        _objective(prob, every.z), abs=OBJECTIVE_TOL
    )
    tight = riccati.solve(prob, riccati.IpmSettings(bound_screen=1e-9), z0=z0)
    assert tight.screened > screened.screened
    assert _verified(prob, tight, z0)
    assert _objective(prob, tight.z) == pytest.approx(_objective(prob, every.z), abs=OBJECTIVE_TOL)
    if terminal == "free":
        assert tight.rounds == 2


def test_no_cold_screen_for_peak(dyn, motion):
    """peak has no minimiser over the equalities alone (t is unbounded below without the
    rows): a cold start keeps every bound."""
    prob, z0 = _subproblem(dyn, motion, "peak", "rest", 1)
    r = riccati.solve(prob, riccati.IpmSettings(bound_screen=0.2), z0=z0)
    assert r.screened == 0 and r.rounds == 1 and _verified(prob, r, z0)


def test_bound_list_order():
    """The kernel's bound list: by variable, a variable's lower bound first, with each
    variable's start in the list, the bounds' values and (warm) multipliers."""
    from rrr_pin.redundancy._compiled import bound_list

    lo = np.array([True, False, True, False])
    up = np.array([True, True, False, False])
    lb, ub = np.array([-1.0, -2.0, -3.0, -4.0]), np.array([1.0, 2.0, 3.0, 4.0])
    ze_lo, ze_up = np.array([0.1, 0.2, 0.3, 0.4]), np.array([0.5, 0.6, 0.7, 0.8])
    var, low, val, start, ze = bound_list(lo, up, lb, ub, ze_lo, ze_up)
    assert var.tolist() == [0, 0, 1, 2]
    assert low.tolist() == [True, False, False, True]
    assert val.tolist() == [-1.0, 1.0, 2.0, -3.0]
    assert start.tolist() == [0, 2, 3, 4, 4]
    assert ze.tolist() == [0.1, 0.5, 0.6, 0.3]
    cold = bound_list(lo, up, lb, ub, np.zeros(0), np.zeros(0))
    assert cold[4].shape == (0,) and cold[0].tolist() == var.tolist()


def test_warm_start_of_another_size_raises(dyn, motion):
    """Multipliers of another problem's size: SolverError with the problem attached
    (the SCP's retries start cold)."""
    prob, z0 = _subproblem(dyn, motion, "tracking", "rest", 0)
    r = riccati.solve(prob, z0=z0)
    bad = riccati.WarmStart(r.y, r.z_ineq, r.z_box[:-1], 1e-6)
    with pytest.raises(SolverError, match="warm start") as e:
        riccati.solve(prob, z0=z0, warm=bad)
    assert e.value.problem is prob


def test_scp_warm_starts_save_iterations_on_the_paper_grid(dyn, monkeypatch):
    """The whole SCP on the paper run's grid with and without warm starts (forced cold
    by a warm_start that returns None): the same optimum to 1e-6 relative (both stop at a
    predicted relative decrease <= 1e-5), and fewer interior-point iterations in all
    with them (measured: 40 against 48 tracking, 69 against 101 peak)."""
    cfg = Config()
    m = _motion(cfg)
    real = riccati.solve
    iterations = []

    def counted(*args, **kwargs):
        r = real(*args, **kwargs)
        iterations.append(r.iterations)
        return r

    monkeypatch.setattr(riccati, "solve", counted)
    for objective in ("tracking", "peak"):
        settings = scp.GlobalSettings.from_config(cfg, objective=objective)
        out = {}
        for warm in (True, False):
            with monkeypatch.context() as mp:
                if not warm:
                    mp.setattr(scp, "warm_start", lambda *a, **k: None)
                iterations.clear()
                res = scp.optimise(dyn, m, settings)
            assert res.converged and res.retries == 0, (objective, warm, res.reason)
            out[warm] = (res.objective, sum(iterations))
        assert out[True][0] == pytest.approx(out[False][0], rel=1e-6), objective
        assert out[True][1] < out[False][1], (objective, out)


def test_a_failed_warm_start_is_retried_cold(dyn, monkeypatch):
    """A warm-started solve that fails (patched to raise) is retried cold (the tight
    attempt): the run still converges, to the cold run's optimum (1e-6 relative), with
    one retry per warm-started subproblem."""
    cfg = Config()
    m = _motion(cfg)
    settings = scp.GlobalSettings.from_config(cfg)
    cold = scp.optimise(dyn, m, settings)
    real = riccati.solve

    def fails_warm(
        problem, settings=riccati.IpmSettings(), z0=None, warm=None, eliminate=True, cache=None
    ):
        if warm is not None:
            raise SolverError("patched: a warm start fails", problem=problem)
        return real(problem, settings, z0, None, eliminate, cache)

    monkeypatch.setattr(riccati, "solve", fails_warm)
    res = scp.optimise(dyn, m, settings)
    assert res.converged, res.reason
    # every subproblem after the first that was solved (the last iteration stops on the
    # dual bound at the tight solve's multipliers)
    assert res.iterations[-1].dual_bound
    assert res.retries == len(res.iterations) - 2
    assert [it.solver for it in res.iterations[1:-1]] == ["riccati (tight)"] * res.retries
    assert res.objective == pytest.approx(cold.objective, rel=1e-6)


def test_the_carried_form_continues_from_the_eliminated_forms_iterate(dyn, motion, monkeypatch):
    """Where the eliminated end does not converge (forced as above), the carried form
    starts from its best iterate (the kernel called warm, from that iterate's z) instead
    of from the start: here that iterate is the optimum, and the carried form stops
    after at most 5 iterations (the eliminated form from the start takes 9 or more),
    passes the checks and
    gives the optimum found without the forcing (OBJECTIVE_TOL)."""
    from rrr_pin.redundancy import _compiled

    prob, z0 = _subproblem(dyn, motion, "peak", "rest", 2)
    plain = riccati.solve(prob, z0=z0)
    real_result, real_ipm = riccati._result, _compiled.ipm
    calls = []

    def unconverged_when_eliminated(problem, st, z, y, lo, up, g, converged, it):
        return real_result(problem, st, z, y, lo, up, g, converged and len(calls) > 1, it)

    def recorded(*args):
        calls.append((bool(args[14]), bool(args[-4]), args[21].copy()))  # elim, warm, z
        return real_ipm(*args)

    monkeypatch.setattr(riccati, "_result", unconverged_when_eliminated)
    monkeypatch.setattr(_compiled, "ipm", recorded)
    r = riccati.solve(prob, z0=z0)
    assert [c[:2] for c in calls] == [(True, False), (False, True)]
    assert not np.array_equal(calls[1][2], z0)  # (the eliminated form's iterate)
    assert plain.iterations >= 9 and r.iterations <= 5
    assert _verified(prob, r, z0)
    assert _objective(prob, r.z) == pytest.approx(_objective(prob, plain.z), abs=OBJECTIVE_TOL)


def test_a_run_goes_on_in_the_carried_form_once_the_eliminated_one_broke_down(
    dyn, motion, monkeypatch
):
    """Through the SCP's session: after a subproblem whose eliminated end did not converge
    (forced as above), the session remembers it and the next subproblem goes straight to
    the carried form (one kernel call, not eliminated), with the same optimum as a solve
    from scratch (OBJECTIVE_TOL); without that, the eliminated form is tried first."""
    from rrr_pin.redundancy import _compiled

    prob, z0 = _subproblem(dyn, motion, "peak", "rest", 2)
    plain = riccati.solve(prob, z0=z0)
    real_result, real_ipm = riccati._result, _compiled.ipm
    forms = []

    def recorded(*args):
        forms.append(bool(args[14]))  # elim
        return real_ipm(*args)

    def unconverged_when_eliminated(problem, st, z, y, lo, up, g, converged, it):
        return real_result(problem, st, z, y, lo, up, g, converged and not forms[-1], it)

    monkeypatch.setattr(_compiled, "ipm", recorded)
    session = scp.PiqpSession()
    assert session.eliminate_end
    sol = scp.solve_problem(prob, "riccati", 1, session=session, start=z0)
    assert forms == [True]  # converged eliminated: the session keeps it
    assert session.eliminate_end
    monkeypatch.setattr(riccati, "_result", unconverged_when_eliminated)
    forms.clear()
    scp.solve_problem(prob, "riccati", 2, session=session, start=z0)
    assert forms == [True, False] and not session.eliminate_end
    forms.clear()
    sol = scp.solve_problem(prob, "riccati", 3, session=session, start=z0)
    assert forms == [False]
    assert scp.verify_solution(prob, sol, z0).ok
    assert _objective(prob, sol.z) == pytest.approx(_objective(prob, plain.z), abs=OBJECTIVE_TOL)


def _sparse_lagrangian_minimum(prob, zb, mu):
    """The Lagrangian's minimiser over the equalities by one sparse KKT solve on the
    matrices (SuperLU; independent of the recursion and of the stage form), for box
    multipliers ``zb`` (qpsolvers' signs) and row multipliers ``mu`` that make the
    Lagrangian free of t for ``peak`` (t is dropped: the last column)."""
    P, A, q = sp.csc_matrix(prob.P), sp.csc_matrix(prob.A), prob.q + zb
    if prob.G is not None:
        q = q + sp.csr_matrix(prob.G).T @ mu
    nv = P.shape[0]
    keep = np.arange(nv - 1 if prob.stages.peak else nv)
    P, A, q = P[keep][:, keep], A[:, keep], q[keep]
    K = sp.bmat([[P, A.T], [A, None]], format="csc")
    return sp.linalg.spsolve(K, np.concatenate([-q, prob.b]))[: keep.shape[0]]


@pytest.mark.parametrize("objective,terminal,seed", CASES)
def test_dual_bound_at_the_optimal_multipliers_is_the_optimal_decrease(
    dyn, motion, objective, terminal, seed
):
    """Strong duality: at the subproblem's own optimal multipliers the bound equals the
    optimal decrease, Clarabel's (the two solvers' optima differ by OBJECTIVE_TOL), and the
    Lagrangian's minimiser is the solution; it satisfies the equalities as integrated by
    the recursion (1e-12) and equals a sparse KKT solve on the matrices (1e-8: the
    recursion and SuperLU differ by the round-off of a system conditioned ~1e6)."""
    prob, z0 = _subproblem(dyn, motion, objective, terminal, seed)
    r = riccati.solve(prob, z0=z0)
    db = riccati.dual_bound(prob, _warm(r, 0.0), z0)
    assert db is not None
    ref = qpsolvers.solve_problem(prob, solver="clarabel", **scp.SOLVER_OPTIONS["clarabel"])
    optimal = _objective(prob, z0) - _objective(prob, ref.x)
    assert db.decrease == pytest.approx(optimal, abs=OBJECTIVE_TOL)
    assert 0 < db.error < 1e-9
    assert_allclose(prob.A @ db.z, prob.b, atol=1e-12)
    if objective != "peak":
        # (peak's rows have only the curvature and the regularisation as objective, so
        # its minimiser moves ~1e-4 for multipliers ~1e-9 off the optimum: measured 9e-5)
        assert_allclose(db.z, r.z, atol=1e-5)  # (the optimum, to the IPM's 1e-9 gap)


@pytest.mark.parametrize(
    "objective,terminal", [("tracking", "rest"), ("peak", "free"), ("effort", "rest")]
)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_dual_bound_is_never_below_the_optimal_decrease(dyn, motion, objective, terminal, seed):
    """Weak duality, the property the SCP stops on: for multipliers off the optimum
    (the optimal ones times random factors in [0, 3], sign flips of the bounds' included,
    seeded), the bound is at least Clarabel's optimal decrease (less its gap, 1e-9), and
    its minimiser equals the sparse KKT solve on the matrices (1e-8 relative)."""
    prob, z0 = _subproblem(dyn, motion, objective, terminal, 1)
    r = riccati.solve(prob, z0=z0)
    ref = qpsolvers.solve_problem(prob, solver="clarabel", **scp.SOLVER_OPTIONS["clarabel"])
    optimal = _objective(prob, z0) - _objective(prob, ref.x)
    rng = np.random.default_rng(seed)
    zb = r.z_box * rng.uniform(0.0, 3.0, r.z_box.shape)
    zb[rng.uniform(size=zb.shape) < 0.05] *= -1.0  # multipliers of the wrong side
    zi = None if r.z_ineq is None else r.z_ineq * rng.uniform(0.0, 3.0, r.z_ineq.shape)
    warm = riccati.WarmStart(r.y, zi, zb, 0.0)
    db = riccati.dual_bound(prob, warm, z0)
    assert db is not None
    assert db.decrease >= optimal - 1e-9
    assert db.decrease > optimal + 1e-6  # (the perturbation is not negligible)
    # the multipliers the bound used: clipped to their sides, infinite bounds without
    up = np.where(np.isfinite(prob.ub), np.maximum(zb, 0.0), 0.0)
    lo = np.where(np.isfinite(prob.lb), np.maximum(-zb, 0.0), 0.0)
    mu = None
    if zi is not None:
        mu = np.maximum(zi, 0.0)
        if prob.stages.peak:
            up[-1] = lo[-1] = 0.0
            mu = mu * prob.q[-1] / -(sp.csc_matrix(prob.G)[:, -1].T @ mu).item()
    x = _sparse_lagrangian_minimum(prob, up - lo, mu)
    assert_allclose(db.z[: x.shape[0]], x, atol=1e-8 * max(1.0, np.max(np.abs(x))))


def test_dual_bound_without_a_bound(dyn, motion):
    """No bound where the Lagrangian has no minimum in t (``peak`` with no multiplier on
    its rows) or in the accelerations (a block made negative definite); multipliers of
    another size raise SolverError with the problem attached."""
    prob, z0 = _subproblem(dyn, motion, "peak", "rest", 1)
    r = riccati.solve(prob, z0=z0)
    assert riccati.dual_bound(prob, riccati.WarmStart(r.y, 0 * r.z_ineq, r.z_box, 0.0), z0) is None
    st = prob.stages
    Q = st.Q.copy()
    Q[5, 6:9, 6:9] = -1e6 * np.eye(3)
    bad = scp.StagedProblem(*prob.unpack(), stages=st._replace(Q=Q))
    assert riccati.dual_bound(bad, _warm(r, 0.0), z0) is None
    with pytest.raises(SolverError, match="wrong size") as e:
        riccati.dual_bound(prob, riccati.WarmStart(r.y, r.z_ineq, r.z_box[:-1], 0.0), z0)
    assert e.value.problem is prob
