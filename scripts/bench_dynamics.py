"""Median time per call [us] of the kinematics and dynamics layers, side by side.

Measures, on the same random reachable states of the paper's robot: the inverse
kinematics, the Pinocchio closed-loop inverse dynamics, its affine form in the slider
accelerations, the paper's virtual-work model, and one full step (inverse kinematics +
inverse dynamics + affine form, the work of one QP step). Goal: a full step under 25 us.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from rrr_pin import analytic
from rrr_pin.dynamics import RRRDynamics
from rrr_pin.kinematics import inverse_kinematics


def median_us(fn, states, repeat: int) -> float:
    """Median over ``repeat`` passes of the mean time per call over ``states`` [us]."""
    samples = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for st in states:
            fn(*st)
        samples.append((time.perf_counter() - t0) / len(states) * 1e6)
    return statistics.median(samples)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--states", type=int, default=200, help="states per pass")
    parser.add_argument("--repeat", type=int, default=15, help="passes (median taken)")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    dyn = RRRDynamics()
    robot = dyn.robot
    states = []
    for _ in range(args.states):
        pose = np.array([1.0, 0.55, 0.0]) + rng.uniform(-0.15, 0.15, 3)
        states.append((pose, rng.normal(size=3) * 0.3, rng.normal(size=3) * 3,
                       rng.uniform(-0.5, 0.5, 3), rng.normal(size=3), rng.normal(size=3) * 5))
    kins = [inverse_kinematics(robot, p, tw, ac) for p, tw, ac, *_ in states]

    def ik(p, tw, ac, s, sd, sdd):
        inverse_kinematics(robot, p, tw, ac)

    def idyn(p, tw, ac, s, sd, sdd, kin):
        dyn.inverse_dynamics(p, tw, ac, s, sd, sdd, kin=kin)

    def aff(p, tw, ac, s, sd, sdd, kin):
        dyn.affine(p, tw, ac, s, sd, kin=kin)

    def vw(p, tw, ac, s, sd, sdd, kin):
        analytic.inverse_dynamics(robot, p, tw, ac, kin.theta, kin.thetad, kin.thetadd,
                                  kin.beta, kin.betad, kin.betadd, s, sd, sdd)

    def step(p, tw, ac, s, sd, sdd):
        kin = inverse_kinematics(robot, p, tw, ac)
        dyn.affine(p, tw, ac, s, sd, kin=kin)
        dyn.inverse_dynamics(p, tw, ac, s, sd, sdd, kin=kin)

    def step_affine_only(p, tw, ac, s, sd, sdd):
        kin = inverse_kinematics(robot, p, tw, ac)
        form = dyn.affine(p, tw, ac, s, sd, kin=kin)
        form.tau0 + form.B @ sdd  # torques at the chosen sdd from the affine form
        form.f0 + form.C @ sdd

    with_kin = [st + (k,) for st, k in zip(states, kins)]
    rows = [
        ("inverse kinematics", median_us(ik, states, args.repeat)),
        ("Pinocchio closed-loop inverse dynamics", median_us(idyn, with_kin, args.repeat)),
        ("Pinocchio affine form (tau0, B, f0, C)", median_us(aff, with_kin, args.repeat)),
        ("virtual-work model (paper eqs 6-20)", median_us(vw, with_kin, args.repeat)),
        ("full step: IK + inverse dynamics + affine", median_us(step, states, args.repeat)),
        ("full step: IK + affine, efforts from it", median_us(step_affine_only, states,
                                                              args.repeat)),
    ]
    print(f"median us per call over {args.states} states x {args.repeat} passes "
          "(goal: full step < 25 us)")
    for name, us in rows:
        print(f"  {name:<45s} {us:9.2f}")


if __name__ == "__main__":
    main()
