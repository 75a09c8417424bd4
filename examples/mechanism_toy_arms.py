"""Adding a mechanism: two swinging arms carrying three sliding masses.

A mechanism of its own, outside the package, planned by rrr_pin's per-step planner
(docs/mechanisms.md walks through it). Two arms turn in a horizontal plane about fixed
pivots, each driven by a motor at its pivot (the task is the two arm angles). Arm 1
carries two sliders, arm 2 one; slider i runs on a track across its arm at distance a_i
from the pivot, at s_i along the track. With I_j the arm's inertia about its pivot and
slider i at (a_i, s_i) in its arm's frame, the angular momentum about pivot j is
``L_j = I_j thd_j + sum_i m_i ((a_i^2 + s_i^2) thd_j + a_i sd_i)``, so the motor torque
``tau_j = dL_j / dt`` is::

    tau_j = I_j thdd_j + sum_i m_i ((a_i^2 + s_i^2) thdd_j + 2 s_i sd_i thd_j + a_i sdd_i)

and the slider's drive force along its track (the track-wise acceleration of the mass
times its mass) is ``f_i = m_i (a_i thdd_j + sdd_i - s_i thd_j^2)``. Both are affine in
the slider accelerations: ``B = d tau / d sdd`` is 2 x 3 (arm 1's row has two entries),
so this mechanism is not ``diagonal_inputs`` and its steps are solved by a QP solver.

Run it: ``python examples/mechanism_toy_arms.py``. It registers the mechanism, checks
its efforts against finite differences of the angular momentum of the point masses
computed from their positions, plans a swing, and checks the plan against the limits and
each optimised step against an independent bounded minimisation.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple, Tuple

import numpy as np

from rrr_pin import robots
from rrr_pin.mechanism import Affine, Mechanism, Sizes
from rrr_pin.params import Config, RedundancyParams
from rrr_pin.redundancy.task_plan import TaskMotion, plan_task

#: Which arm each slider rides on.
ARM_OF = (0, 0, 1)


@dataclass(frozen=True)
class ToyArmsParams:
    """Arm inertias [kg m^2], slider masses [kg], track offsets [m], half-stroke [m]."""

    inertia: Tuple[float, float] = (0.5, 0.3)
    mass: Tuple[float, float, float] = (1.0, 1.5, 2.0)
    offset: Tuple[float, float, float] = (0.4, 0.8, 0.6)
    stroke: float = 0.3


class ToyRows(NamedTuple):
    """The rows of an arm motion: angles, speeds, accelerations (N, 2), baseline."""

    th: np.ndarray
    thd: np.ndarray
    thdd: np.ndarray
    taubar: np.ndarray

    @property
    def pose(self) -> np.ndarray:  # the task: the arm angles
        return self.th

    @property
    def twist(self) -> np.ndarray:
        return self.thd

    @property
    def acc(self) -> np.ndarray:
        return self.thdd

    def take(self, index) -> ToyRows:
        return ToyRows(*(a[index] for a in self))

    def concat(self, other: ToyRows) -> ToyRows:
        return ToyRows(*(np.concatenate([a, b]) for a, b in zip(self, other, strict=True)))


class ToyArms(Mechanism):
    """Two arms, three sliders (``kind = "toy_arms"``)."""

    kind = "toy_arms"

    def __init__(self, params: ToyArmsParams | None = None):
        self._p = ToyArmsParams() if params is None else params

    @property
    def params(self) -> ToyArmsParams:
        return self._p

    @property
    def sizes(self) -> Sizes:
        return Sizes(actuated=2, internal=3, task=2)

    @property
    def stroke(self) -> float:
        return self._p.stroke

    @property
    def task_names(self) -> Tuple[str, ...]:
        return ("theta1", "theta2")

    def _matrices(self):
        p = self._p
        m, a = np.array(p.mass), np.array(p.offset)
        S = np.zeros((2, 3))  # arm-of-slider incidence
        S[ARM_OF, range(3)] = 1.0
        return m, a, S

    def rows(self, times, pose, twist, acc, baseline="none") -> ToyRows:
        m, a, S = self._matrices()
        inertia = np.array(self._p.inertia)
        if baseline == "locked":  # masses held at s = 0: rigidly on the arms
            inertia = inertia + S @ (m * a * a)
        taubar = np.asarray(acc) * inertia  # the bare arms (or with the locked masses)
        return ToyRows(np.asarray(pose), np.asarray(twist), np.asarray(acc), taubar)

    def efforts(self, rows: ToyRows, s, sd, sdd):
        m, a, S = self._matrices()
        thd, thdd = rows.thd[:, ARM_OF], rows.thdd[:, ARM_OF]  # per slider: its arm's
        inertia = np.array(self._p.inertia)
        per_slider = m * ((a * a + s * s) * thdd + 2.0 * s * sd * thd + a * sdd)
        tau = rows.thdd * inertia + per_slider @ S.T
        f = m * (a * thdd + sdd - s * thd * thd)
        return tau, f

    def row_affine(self, rows: ToyRows, optimised):
        m, a, S = self._matrices()
        inertia = np.array(self._p.inertia)
        B = (S * (m * a)).tolist()  # constant: d tau_j / d sdd_i = m_i a_i on i's arm
        C = np.diag(m).tolist()
        thd, thdd = rows.thd.tolist(), rows.thdd.tolist()

        def affine(k, s, sd):
            w, al = thd[k], thdd[k]
            tau = [inertia[0] * al[0], inertia[1] * al[1]]
            f = []
            for i, j in enumerate(ARM_OF):
                tau[j] += m[i] * ((a[i] * a[i] + s[i] * s[i]) * al[j] + 2.0 * s[i] * sd[i] * w[j])
                f.append(m[i] * (a[i] * al[j] - s[i] * w[j] * w[j]))
            return Affine(tau, B, f, C)

        return affine


def swing(dt: float = 0.005, duration: float = 1.0, rest: float = 0.25) -> TaskMotion:
    """Both arms swing out and back (1 - cos profiles), then rest: ``ramp`` while they
    move (optimised), ``hold`` at rest (the masses return)."""
    n_move, n_rest = round(duration / dt), round(rest / dt)
    t = np.arange(n_move + n_rest + 1) * dt
    w = 2.0 * np.pi / duration
    moving = t < duration
    amp = np.array([0.6, -0.9])
    tm = np.where(moving, t, duration)[:, None]
    pose = amp * (1.0 - np.cos(w * tm)) / 2.0
    twist = np.where(moving[:, None], amp * w * np.sin(w * tm) / 2.0, 0.0)
    acc = np.where(moving[:, None], amp * w * w * np.cos(w * tm) / 2.0, 0.0)
    acc[-1] = twist[-1] = 0.0
    phase = np.where(moving, "ramp", "hold")
    return TaskMotion(t, pose, twist, acc, phase)


def momentum_check(robot: ToyArms, seed: int = 0) -> float:
    """Largest relative difference between :meth:`ToyArms.efforts` and central
    differences of the angular momentum (torques) and of the track-wise momentum
    (forces) of the point masses, computed from their world positions on a random
    smooth motion of arms and sliders."""
    rng = np.random.default_rng(seed)
    c = rng.normal(size=(5, 4))  # th1, th2 and three s as low-order polynomials in t
    p = robot.params
    m, a = np.array(p.mass), np.array(p.offset)

    def state(t):
        powers = np.array([1.0, t, t * t, t**3])
        x = c @ powers
        return x[:2], x[2:] * 0.2

    def world(t):  # point mass positions in the plane
        th, s = state(t)
        ang = th[list(ARM_OF)]
        ex, ey = np.stack([np.cos(ang), np.sin(ang)]), np.stack([-np.sin(ang), np.cos(ang)])
        return (a * ex + s * ey).T, ey.T

    def momentum(t, h=1e-5):
        pos = world(t)[0]
        vel = (world(t + h)[0] - world(t - h)[0]) / (2 * h)
        th_dot = (state(t + h)[0] - state(t - h)[0]) / (2 * h)
        L = np.array(p.inertia) * th_dot
        for i, j in enumerate(ARM_OF):
            L[j] += m[i] * (pos[i, 0] * vel[i, 1] - pos[i, 1] * vel[i, 0])
        return L

    worst = 0.0
    h = 1e-4
    for t in np.linspace(0.1, 0.9, 5):
        tau_fd = (momentum(t + h) - momentum(t - h)) / (2 * h)
        # the track-wise force: m (acceleration . track direction)
        acc = (world(t + h)[0] - 2 * world(t)[0] + world(t - h)[0]) / (h * h)
        f_fd = m * np.einsum("ij,ij->i", acc, world(t)[1])
        th = [state(t + d)[0] for d in (-h, 0.0, h)]
        s = [state(t + d)[1] for d in (-h, 0.0, h)]
        rows = ToyRows(
            th[1][None],
            ((th[2] - th[0]) / (2 * h))[None],
            ((th[2] - 2 * th[1] + th[0]) / h**2)[None],
            np.zeros((1, 2)),
        )
        sd = ((s[2] - s[0]) / (2 * h))[None]
        sdd = ((s[2] - 2 * s[1] + s[0]) / h**2)[None]
        tau, f = robot.efforts(rows, s[1][None], sd, sdd)
        scale = max(1.0, float(np.abs(tau).max()), float(np.abs(f).max()))
        worst = max(worst, float(np.abs(tau[0] - tau_fd).max()) / scale)
        worst = max(worst, float(np.abs(f[0] - f_fd).max()) / scale)
    return worst


def step_optimality(robot: ToyArms, result, config: Config, rows_to_check: int = 20) -> float:
    """Largest excess of the planner's step objective over an independent bounded
    minimisation (scipy L-BFGS-B on the same objective and bounds) on some optimised
    rows; <= 0 up to round-off when every checked step is optimal."""
    from scipy.optimize import minimize

    from rrr_pin.redundancy.qp import StepStats, row_bounds

    red, plan = config.redundancy, result.plan
    dt = float(result.t[1] - result.t[0])
    affine = robot.row_affine(result.rows, np.arange(len(plan.labels)))
    picks = [k for k, lab in enumerate(plan.labels) if lab == "ramp"][::7][:rows_to_check]
    worst = -np.inf
    for k in picks:
        s, sd = plan.s[k].tolist(), plan.sd[k].tolist()
        tau_c, B, f_c, C = affine(k, s, sd)
        B, C = np.array(B), np.array(C)
        target = red.lambda_ * result.taubar[k]

        def obj(u, tau_c=tau_c, B=B, f_c=f_c, C=C, target=target):
            r = np.asarray(tau_c) + B @ u - target
            g = np.asarray(f_c) + C @ u
            return r @ r + red.force_weight * (g @ g), 2 * B.T @ r + 2 * red.force_weight * C.T @ g

        # the bounds the planner's step had (the limits, repaired outside the room to brake)
        lb, ub, _, _ = row_bounds(s, sd, robot.stroke, red.sdot_max, red.sddot_max, dt, StepStats())
        bounds = list(zip(lb, ub, strict=True))
        ref = minimize(
            obj,
            np.zeros(3),
            jac=True,
            method="L-BFGS-B",
            bounds=bounds,
            options={"ftol": 1e-15, "gtol": 1e-12},
        )
        mine = obj(plan.sdd[k])[0]
        worst = max(worst, (mine - ref.fun) / max(1.0, abs(ref.fun)))
    return float(worst)


def main() -> None:
    robots.register(ToyArms.kind, ToyArms, replace=True)
    robot = robots.mechanism("toy_arms")
    print(f"mechanism {robot.kind}: sizes {tuple(robot.sizes)}, stroke {robot.stroke} m")
    fd = momentum_check(robot)
    print(f"efforts vs finite differences of the momentum: max relative difference {fd:.3e}")
    config = Config(redundancy=RedundancyParams(solver="daqp", sdot_max=1.0, sddot_max=20.0))
    result = plan_task(robot, swing(), config)
    plan, red = result.plan, config.redundancy
    optimised = int(np.sum(np.asarray(plan.labels) == "ramp"))
    print(f"rows: {len(plan.labels)} ({optimised} optimised)")
    peak, bare = np.abs(result.tau).max(axis=0), np.abs(result.taubar).max(axis=0)
    print(f"peak |tau| [N m]: {peak.round(4).tolist()}, bare arms {bare.round(4).tolist()}")
    held = lambda0(robot, result, config)
    print(f"objective: {result.objective:.6g}, with the masses held at 0: {held:.6g}")
    print(f"largest |s|: {np.abs(plan.s).max():.6f} m (stroke {robot.stroke} m)")
    print(f"largest |sd|: {np.abs(plan.sd).max():.6f} m/s (limit {red.sdot_max} m/s)")
    print(f"largest |sdd|: {np.abs(plan.sdd).max():.6f} m/s^2 (limit {red.sddot_max} m/s^2)")
    end = np.abs(np.concatenate([plan.s[-1], plan.sd[-1]])).max()
    print(f"last row: largest |s|, |sd| {end:.3g}, phase {plan.labels[-1]}")
    excess = step_optimality(robot, result, config)
    print(f"step optimality vs L-BFGS-B: max relative excess {excess:.3e}")


def lambda0(robot: ToyArms, result, config: Config) -> float:
    """The objective of the same rows with the masses held at s = 0 (no redundancy)."""
    zeros = np.zeros_like(result.plan.s)
    tau, _ = robot.efforts(result.rows, zeros, zeros, zeros)
    rows = np.isin(np.array(result.plan.labels), ["ramp"])
    return float(np.sum((tau[rows] - config.redundancy.lambda_ * result.taubar[rows]) ** 2))


if __name__ == "__main__":
    main()
