"""The global method against the peer a user would pick: the same NLP in CasADi, by IPOPT.

Writes the whole-trajectory problem of ``method = "global"`` directly for IPOPT: the
variables s, sd, sdd of every row (and the epigraph variable of ``peak``), the exact
integration of constant accelerations between rows, the start and end at rest, every
limit with the same relative margin as rrr-pin's subproblems
(:data:`rrr_pin.redundancy.scp.LIMIT_MARGIN`), and the objective on the exact effort
polynomials of the path (:mod:`rrr_pin.batch`, the same model rrr-pin optimises: tested
against Pinocchio to 1e-12), counting each row's efforts on both sides (its own
acceleration and, just before it, the previous row's:
:func:`rrr_pin.redundancy.scp.objective_value`). IPOPT gets exact first and second
derivatives from CasADi's automatic differentiation, MUMPS, ``bound_relax_factor = 0``
(limits kept exactly, no relaxation), ``mu_strategy = adaptive`` and its default tolerance
1e-8 (``--ipopt-tol``).

Both are solved in this process, ``--repeat`` times each (medians; IPOPT cold from the
masses at rest, and warm-started from rrr-pin's plan), and the script prints objectives,
times and the worst limit / start / end / integration violation of each plan side by
side, with the load average. Times: rrr-pin's ``optimise`` (effort polynomials, SCP
iterations); IPOPT's solve (the NLP's construction and CasADi's code generation excluded).

    python scripts/compare_ipopt.py --objective peak --repeat 5
    python scripts/compare_ipopt.py --speed 0.015 --ramp-time 1.0 --objective tracking

Needs ``pip install rrr-pin[bench]`` (casadi).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from typing import Dict, Tuple

import numpy as np

from rrr_pin.dynamics import RRRDynamics
from rrr_pin.errors import RRRError
from rrr_pin.params import Config, RedundancyParams, TrajectoryParams
from rrr_pin.redundancy import scp
from rrr_pin.redundancy.global_planner import platform_motion


def _casadi():
    try:
        import casadi
    except ImportError as e:  # optional dependency
        raise SystemExit("compare_ipopt.py needs casadi: pip install rrr-pin[bench]") from e
    return casadi


def motion_of(cfg: Config) -> scp.PlatformMotion:
    """The platform path of a configuration, with its baseline torques."""
    return platform_motion(cfg)


def for_objective(motion: scp.PlatformMotion, cfg: Config, objective: str) -> scp.PlatformMotion:
    """``motion`` as `rrr-pin run` optimises it for ``objective``: ``peak`` also bounds
    the torques at the trajectory's breakpoints (:func:`scp.breakpoint_samples`)."""
    if objective != "peak":
        return motion
    return motion._replace(extra=platform_motion(cfg, objective).extra)


class IpoptProblem:
    """The NLP of the global method for IPOPT (module docstring), for any number of
    sliders ns (one per effort, read from ``poly``: the 3-RRR's 3, the five-bar's 2;
    tests/test_scp_sizes.py solves the five-bar's)."""

    def __init__(
        self,
        settings: scp.GlobalSettings,
        motion: scp.PlatformMotion,
        poly: scp.PathPolynomials,
        mu_strategy: str = "adaptive",
        tol: float = 1e-8,
    ):
        ca = _casadi()
        n, dt = poly.n, settings.dt
        ns = poly.tau0.shape[1]  # sliders, one per effort (3 on the 3-RRR)
        self.n, self.ns, self.settings, self.motion = n, ns, settings, motion
        peak = settings.objective == "peak"
        S, SD, U = (ca.SX.sym(name, n, ns) for name in ("s", "sd", "u"))
        taus = []
        for k in range(ns):
            tk = ca.DM(poly.tau0[:, k]) + ca.DM(poly.b[:, k]) * U[:, k]
            for j in range(ns):
                tk = tk + (
                    ca.DM(poly.Ts[:, k, j]) * S[:, j]
                    + ca.DM(poly.Tsd[:, k, j]) * SD[:, j]
                    + ca.DM(poly.Tss[:, k, j]) * S[:, j] ** 2
                    + ca.DM(poly.Tssd[:, k, j]) * S[:, j] * SD[:, j]
                )
            taus.append(tk)
        TAU = ca.horzcat(*taus)
        F = ca.DM(poly.f0) + ca.DM(poly.fs) * S + ca.DM(poly.fsdd) * U
        # just before rows 1..n-1: the row's state with the previous row's acceleration
        dU = U[:-1, :] - U[1:, :]
        TAUB = TAU[1:, :] + ca.DM(poly.b[1:]) * dU
        FB = F[1:, :] + ca.DM(poly.fsdd[1:]) * dU
        # every row's two one-sided values, half each (row 0: its own, weight 1)
        half = lambda X: ca.sumsqr(X[0, :]) + 0.5 * ca.sumsqr(X[1:, :])  # noqa: E731
        parts = [ca.vec(S), ca.vec(SD), ca.vec(U)]
        g = [
            ca.vec(S[1:, :] - S[:-1, :] - dt * SD[:-1, :] - 0.5 * dt * dt * U[:-1, :]),
            ca.vec(SD[1:, :] - SD[:-1, :] - dt * U[:-1, :]),
        ]
        lbg = [np.zeros(2 * ns * (n - 1))]
        ubg = [np.zeros(2 * ns * (n - 1))]
        if peak:
            t = ca.SX.sym("t")
            parts.append(t)
            w = scp.PEAK_EFFORT_WEIGHT / n
            f = t + w * (half(TAU) + 0.5 * ca.sumsqr(TAUB))
            both = ca.vertcat(ca.vec(TAU), ca.vec(TAUB))
            ex = motion.extra
            if ex is not None:
                # at the breakpoints inside the steps: the sliders on their step's law
                st, o = ex.step, ex.offset[:, None]
                Se = S[st.tolist(), :] + ca.DM(o) * SD[st.tolist(), :]
                Se = Se + ca.DM(0.5 * o * o) * U[st.tolist(), :]
                SDe = SD[st.tolist(), :] + ca.DM(o) * U[st.tolist(), :]
                Ue = U[st.tolist(), :]
                cols = []
                for k in range(ns):
                    tk = ca.DM(ex.poly.tau0[:, k]) + ca.DM(ex.poly.b[:, k]) * Ue[:, k]
                    for j in range(ns):
                        tk = tk + (
                            ca.DM(ex.poly.Ts[:, k, j]) * Se[:, j]
                            + ca.DM(ex.poly.Tsd[:, k, j]) * SDe[:, j]
                            + ca.DM(ex.poly.Tss[:, k, j]) * Se[:, j] ** 2
                            + ca.DM(ex.poly.Tssd[:, k, j]) * Se[:, j] * SDe[:, j]
                        )
                    cols.append(tk)
                both = ca.vertcat(both, ca.vec(ca.horzcat(*cols)))
            g += [both - t, both + t]
            m = both.shape[0]
            lbg += [np.full(m, -np.inf), np.zeros(m)]
            ubg += [np.zeros(m), np.full(m, np.inf)]
        else:
            target = (
                settings.lambda_ * motion.taubar
                if settings.objective == "tracking"
                else np.zeros((n, ns))
            )
            T = ca.DM(target)
            f = half(TAU - T) + 0.5 * ca.sumsqr(TAUB - T[1:, :])
            if settings.force_weight:
                f = f + settings.force_weight * (half(F) + 0.5 * ca.sumsqr(FB))
        x = ca.vertcat(*parts)
        m = scp.LIMIT_MARGIN
        l2, v, a = settings.l2 * (1 - m), settings.sdot_max * (1 - m), settings.sddot_max
        lbx = np.concatenate([np.full(ns * n, -l2), np.full(ns * n, -v), np.full(ns * n, -a)])
        ubx = -lbx
        # start at rest at s = 0; with terminal = "rest" also the last row (s, sd, sdd)
        fixed = [c * n for c in range(2 * ns)]  # row 0 of every s_i, sd_i
        if settings.terminal == "rest":
            fixed += [c * n + n - 1 for c in range(3 * ns)]
        lbx[fixed] = 0.0
        ubx[fixed] = 0.0
        if peak:
            lbx, ubx = np.append(lbx, 0.0), np.append(ubx, np.inf)
        self.lbx, self.ubx = lbx, ubx
        self.lbg, self.ubg = np.concatenate(lbg), np.concatenate(ubg)
        opts = {
            "ipopt.linear_solver": "mumps",
            "ipopt.bound_relax_factor": 0.0,
            "ipopt.mu_strategy": mu_strategy,
            "ipopt.tol": tol,
            "ipopt.hessian_approximation": "exact",
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "print_time": False,
            "ipopt.max_iter": 3000,
        }
        self.solver = ca.nlpsol("rrr", "ipopt", {"x": x, "f": f, "g": ca.vertcat(*g)}, opts)
        self.peak = peak

    def x0(self, plan: scp.SliderPlan, t: float = 0.0) -> np.ndarray:
        """Decision vector of a plan (column-major per quantity, as in the NLP)."""
        x = np.concatenate([plan.s.T.ravel(), plan.sd.T.ravel(), plan.u.T.ravel()])
        return np.append(x, t) if self.peak else x

    def solve(self, x0: np.ndarray) -> Tuple[scp.SliderPlan, float, str]:
        """Solve from ``x0``: the plan, IPOPT's time [s] and its return status."""
        t0 = time.perf_counter()
        out = self.solver(x0=x0, lbx=self.lbx, ubx=self.ubx, lbg=self.lbg, ubg=self.ubg)
        elapsed = time.perf_counter() - t0
        x = np.asarray(out["x"]).ravel()
        n, ns = self.n, self.ns
        s, sd, u = (x[c * ns * n : (c + 1) * ns * n].reshape(ns, n).T for c in range(3))
        return scp.SliderPlan(s, sd, u), elapsed, self.solver.stats()["return_status"]


def _peak(lin: scp.PathLinearisation) -> float:
    """Largest |tau| at and just before the rows (the epigraph variable's start)."""
    return max(float(np.max(np.abs(lin.tau))), float(np.max(np.abs(lin.tau_before))))


def objective_of(settings, motion, poly, plan) -> float:
    return scp.plan_objective(settings, motion, plan, scp.linearise_poly(poly, plan))


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--objective",
        choices=scp.OBJECTIVES,
        action="append",
        help="objective(s) to compare (default: tracking and peak)",
    )
    parser.add_argument("--repeat", type=int, default=5, help="runs per solver (median)")
    parser.add_argument("--speed", type=float, help="[trajectory] speed [m/s]")
    parser.add_argument("--ramp-time", type=float, help="[trajectory] ramp_time [s]")
    parser.add_argument("--dt", type=float, help="[trajectory] dt [s]")
    parser.add_argument(
        "--tolerance",
        type=float,
        default=None,
        help="rrr-pin's SCP tolerance (default: the configuration's)",
    )
    parser.add_argument(
        "--ipopt-tol",
        type=float,
        default=1e-8,
        help="IPOPT's tolerance (default 1e-8, its own default)",
    )
    parser.add_argument(
        "--mu-strategy",
        default="adaptive",
        choices=("adaptive", "monotone"),
        help="IPOPT's barrier update (default adaptive)",
    )
    args = parser.parse_args()
    if args.repeat < 1:
        parser.error("--repeat must be >= 1")
    traj = {
        k: v
        for k, v in (("speed", args.speed), ("ramp_time", args.ramp_time), ("dt", args.dt))
        if v is not None
    }
    objectives = args.objective or ["tracking", "peak"]
    try:
        base_cfg = Config(trajectory=TrajectoryParams(**traj))
        plain_motion = motion_of(base_cfg)
        motion = plain_motion
        dyn = RRRDynamics(base_cfg.robot)
        poly = scp.path_polynomials(dyn, motion.pose, motion.twist, motion.acc, motion.kin)
        n = poly.n
        print(
            f"{n} rows (dt {base_cfg.trajectory.dt:g} s), limit margin "
            f"{scp.LIMIT_MARGIN:g} (relative) in both, medians of {args.repeat}; "
            f"load average {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f}"
        )
        print(
            f"{'objective':<9s} {'solver':<15s} {'objective value':>17s} {'time [s]':>9s} "
            f"{'iterations':>10s} {'violation':>10s}  status"
        )
        for objective in objectives:
            kw = {} if args.tolerance is None else {"tolerance": args.tolerance}
            cfg = Config(
                trajectory=base_cfg.trajectory,
                redundancy=RedundancyParams(method="global", objective=objective),
            )
            settings = scp.GlobalSettings.from_config(cfg, **kw)
            motion = for_objective(plain_motion, cfg, objective)
            rows: Dict[str, list] = {}
            times, res = [], None
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                res = scp.optimise(dyn, motion, settings)
                times.append(time.perf_counter() - t0)
            J_rrr = res.objective
            print(
                f"{objective:<9s} {'rrr-pin ' + settings.solver:<15s} {J_rrr:17.10g} "
                f"{statistics.median(times):9.3f} {len(res.iterations):10d} "
                f"{res.max_violation:10.1e}  "
                f"{'converged' if res.converged else 'NOT converged'}"
            )
            t_build = time.perf_counter()
            nlp = IpoptProblem(settings, motion, poly, args.mu_strategy, args.ipopt_tol)
            t_build = time.perf_counter() - t_build
            zero = scp.integrate_plan(np.zeros(poly.tau0.shape), settings.dt)
            t_peak = float(np.max(np.abs(poly.tau0)))
            for label, x0 in (
                ("IPOPT cold", nlp.x0(zero, t_peak)),
                ("IPOPT warm", nlp.x0(res.plan, _peak(res.lin))),
            ):
                ts, plan, status = [], None, ""
                for _ in range(args.repeat):
                    plan, el, status = nlp.solve(x0)
                    ts.append(el)
                J = objective_of(settings, motion, poly, plan)
                viol = max(scp.violations(plan, settings).values())
                its = nlp.solver.stats().get("iter_count", -1)
                rows[label] = [J, statistics.median(ts)]
                print(
                    f"{'':<9s} {label:<15s} {J:17.10g} {statistics.median(ts):9.3f} "
                    f"{its:10d} {viol:10.1e}  {status}"
                )
            J_ip, t_ip = rows["IPOPT cold"]
            print(
                f"{'':<9s} rrr-pin vs IPOPT cold: objective {(J_rrr - J_ip) / abs(J_ip):+.2e} "
                f"(relative), {t_ip / statistics.median(times):.1f}x faster "
                f"(NLP build and CasADi setup {t_build:.2f} s, not counted)"
            )
    except RRRError as e:
        print(f"error: {e}", file=sys.stderr)
        return e.exit_code
    return 0


if __name__ == "__main__":
    sys.exit(main())
