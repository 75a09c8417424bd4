"""The global method's sensitivities of the optimum (``global.sensitivity``,
rrr_pin/redundancy/scp_sensitivity.py): d objective / d limit from the multipliers,
d objective / d ms by the envelope theorem, checked against finite differences of plans
solved again with the limit (or the mass) moved."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from rrr_pin.params import Config, FiveBarParams, RedundancyParams, TrajectoryParams
from rrr_pin.redundancy import scp, scp_sensitivity
from rrr_pin.redundancy.global_planner import platform_motion
from rrr_pin.run import run
from rrr_pin.summary import GlobalReport, Summary

#: The other path: the short square of the reference summaries (tests/summary_cases.py).
SHORT = TrajectoryParams(side=0.1, corner_radius=0.02, dt=0.01)

#: Limits tight enough that every one of them is active somewhere on both paths.
TIGHT = {"sddot_max": 2.0, "sdot_max": 0.2, "stroke": 0.05}

#: The finite differences' step, relative to the limit or mass (the brief's 2 %), and
#: the smaller one tried where the first does not resolve the derivative.
STEP, SMALL_STEP = 0.02, 0.002

#: Agreement with a finite difference: 5 % relative or this much absolute per unit of
#: the limit. The plans are solved to a relative predicted decrease of 1e-8 (TOLERANCE),
#: so each objective is within ~1e-8 J of its optimum and a difference over a 2 % step
#: carries ~1e-8 J / (0.02 limit) of that error, far inside these bounds; what is left is
#: the difference's own truncation error (the value function's curvature over the step).
REL_TOL, ABS_TOL = 0.05, 0.02

#: The SCP's stopping tolerance of these plans (1e-5 by default).
TOLERANCE = 1e-8


def _config(traj, objective, kind="three_rrr", **limits):
    red = RedundancyParams(
        method="global",
        objective=objective,
        tolerance=TOLERANCE,
        max_iterations=200,
        **limits,
    )
    robot = FiveBarParams() if kind == "five_bar" else Config().robot
    return Config(robot=robot, trajectory=traj, redundancy=red)


def _objective(config):
    rep = run(config).report
    assert rep.converged, rep.global_.stop_reason
    return rep.objective


def _moved(config, key, value):
    if key == "ms":
        return dataclasses.replace(config, robot=config.robot.with_(ms=value))
    return dataclasses.replace(
        config, redundancy=dataclasses.replace(config.redundancy, **{key: value})
    )


def _agrees(value, fd):
    return abs(value - fd) <= max(REL_TOL * abs(fd), ABS_TOL)


def _check(config, key, value, J0):
    """``value`` against finite differences of re-solved plans; returns how it passed.

    ``central``: the central difference over +-2 % agrees. ``central small``: the one over
    +-0.2 % does (the value function bends over 2 %: active rows enter and leave the
    limit). ``kink``: the value function has a kink there (the one-sided differences
    over 0.2 % differ by more than the tolerance: a degenerate optimum with a set of
    multipliers, usual for ``peak``), so no derivative exists; the multipliers then give
    one element of the set of one-sided slopes, between the backward and the forward
    difference (within the tolerance). Where the limit cannot grow (the stroke at the
    whole track), the backward difference alone.
    """
    track = config.mechanism.stroke  # (the sliders' whole track)
    if key == "stroke":
        v = track if config.redundancy.stroke is None else config.redundancy.stroke
    else:
        v = getattr(config.robot if key == "ms" else config.redundancy, key)
        track = np.inf
    if v * (1 + STEP) > track:
        fd = (J0 - _objective(_moved(config, key, v * (1 - STEP)))) / (STEP * v)
        assert _agrees(value, fd), (key, value, fd)
        return "backward", fd
    for step, name in ((STEP, "central"), (SMALL_STEP, "central small")):
        h = step * v
        Jp, Jm = (_objective(_moved(config, key, v + d)) for d in (h, -h))
        fd = (Jp - Jm) / (2 * h)
        if _agrees(value, fd):
            return name, fd
    fwd, bwd = (Jp - J0) / h, (J0 - Jm) / h
    assert not _agrees(fwd, bwd), (key, value, fwd, bwd)  # (a kink: else no excuse)
    lo, hi = min(fwd, bwd), max(fwd, bwd)
    slack = max(REL_TOL * max(abs(lo), abs(hi)), ABS_TOL)
    assert lo - slack <= value <= hi + slack, (key, value, bwd, fwd)
    return "kink", (bwd, fwd)


def _sensitivities(config):
    rep = run(config).report
    assert rep.converged, rep.global_.stop_reason
    sens = rep.global_.sensitivity
    assert sens is not None
    return rep, sens


def _check_all(config, inactive=()):
    rep, sens = _sensitivities(config)
    out = {}
    for key in ("sdot_max", "sddot_max", "stroke", "ms"):
        out[key] = _check(config, key, sens[key], rep.objective)
        if key in scp_sensitivity.LIMITS:
            # an active upper limit can only lower the objective as it grows
            assert sens[key] <= 0.0
    active = {"sdot_max": "sdot_max", "sddot_max": "sddot_max", "stroke": "position"}
    for key in inactive:
        assert rep.limit_active[active[key]] == 0
        assert sens[key] == 0.0  # exactly: no row reaches the limit
        assert out[key][0] in ("central", "backward") and abs(out[key][1]) <= ABS_TOL
    print(config.trajectory.side, config.redundancy.objective, sens, out)
    return sens, out


@pytest.mark.slow
@pytest.mark.parametrize("objective", ["tracking", "peak"])
def test_paper_square_default_limits(objective):
    """The paper's square, default limits (sddot_max and sdot_max active on a few rows,
    the stroke nowhere: its value exactly 0 and the backward difference 0)."""
    _check_all(_config(TrajectoryParams(), objective), inactive=("stroke",))


@pytest.mark.slow
@pytest.mark.parametrize("objective", ["tracking", "peak"])
def test_paper_square_tight_limits(objective):
    """The paper's square with every limit active."""
    _check_all(_config(TrajectoryParams(), objective, **TIGHT))


@pytest.mark.slow
@pytest.mark.parametrize("objective", ["tracking", "peak"])
def test_short_square_tight_limits(objective):
    """Another path (the 0.1 m square, 0.01 s steps) with every limit active."""
    _check_all(_config(SHORT, objective, **TIGHT))


@pytest.mark.slow
def test_short_square_inactive_speed_limit():
    """The short square's tracking plan reaches neither the speed limit nor the stroke:
    both exactly 0, their differences ~0; the acceleration limit's and the mass's agree."""
    _check_all(_config(SHORT, "tracking"), inactive=("sdot_max", "stroke"))


@pytest.mark.slow
def test_locked_baseline_mass():
    """With the ``locked`` baseline the tracking target lambda taubar depends on ms too
    (the masses held at s = 0): its d J / d ms still agrees with re-solved plans."""
    cfg = _config(SHORT, "tracking", **TIGHT)
    cfg = dataclasses.replace(
        cfg, redundancy=dataclasses.replace(cfg.redundancy, baseline="locked")
    )
    rep, sens = _sensitivities(cfg)
    assert _check(cfg, "ms", sens["ms"], rep.objective)[0] == "central"


@pytest.mark.slow
def test_five_bar():
    """The five-bar's global plan (its own polynomials) with tight limits."""
    cfg = _config(TrajectoryParams(), "tracking", kind="five_bar", sddot_max=2.0, sdot_max=0.2)
    _check_all(cfg)


@pytest.mark.slow
def test_summary_key_and_round_trip():
    """Every converged global plan writes ``global.sensitivity`` (the four values and
    their units, in the objective's unit), which survives summary.json's round trip."""
    cfg = _config(SHORT, "peak", **TIGHT)
    res = run(cfg)
    d = json.loads(json.dumps(res.summary))
    sens = d["global"]["sensitivity"]
    assert list(sens) == ["sdot_max", "sddot_max", "stroke", "ms", "units"]
    assert sens["units"] == {
        "sdot_max": "N m/(m/s)",
        "sddot_max": "N m/(m/s^2)",
        "stroke": "N m/m",
        "ms": "N m/kg",
    }
    assert all(isinstance(sens[k], float) and np.isfinite(sens[k]) for k in list(sens)[:4])
    back = Summary.from_dict(d)
    assert back.global_.sensitivity == sens and back.to_dict() == d
    assert list(GlobalReport.from_dict(d["global"]).to_dict()) == list(d["global"])
    assert scp_sensitivity.units("tracking")["stroke"] == "(N m)^2/m"


@pytest.mark.slow
@pytest.mark.parametrize(("objective", "baseline"), [("tracking", "locked"), ("peak", "none")])
def test_ms_derivative_is_exact(objective, baseline):
    """d J / d ms from one recomputation of the efforts (their difference quotient, exact
    for efforts affine in ms) equals the three-point difference of the Lagrangian's ms
    part at the fixed plan (exact for its quadratic) over a 10x larger step, and the
    same over a 30x smaller one: 1e-9 relative, round-off over these steps (the
    efforts' ~1e-16 relative divided by the steps' 3e-3 .. 1e-1 relative)."""
    cfg = _config(SHORT, objective, **TIGHT)
    cfg = dataclasses.replace(
        cfg, redundancy=dataclasses.replace(cfg.redundancy, baseline=baseline)
    )
    settings = scp.GlobalSettings.from_config(cfg, l2=cfg.stroke)
    res = scp.optimise(cfg.mechanism, platform_motion(cfg, objective), settings)
    assert res.converged and res.multipliers is not None
    epi = res.multipliers.epigraph
    ms = cfg.robot.ms

    def at(mass):
        c = _moved(cfg, "ms", mass)
        m = platform_motion(c, objective)
        poly = scp.path_polynomials(c.mechanism, m.pose, m.twist, m.acc)
        return m, scp.linearise_poly(poly, res.plan)

    base = at(ms)
    exact = [
        scp_sensitivity.ms_derivative(settings, res.plan, base, at(ms + h), h, epi)
        for h in (0.01, 0.3)
    ]
    h = 1.0
    g = [
        scp_sensitivity.ms_lagrangian(settings, m, res.plan, lin, epi)
        for m, lin in (at(ms + k * h) for k in range(3))
    ]
    three_point = (-3.0 * g[0] + 4.0 * g[1] - g[2]) / (2.0 * h)
    for d in exact:
        assert abs(d - three_point) <= 1e-9 * abs(three_point), (exact, three_point)


def test_old_summary_without_the_key():
    """A global block written before the key existed reads as ``sensitivity = None``."""
    g = GlobalReport.from_dict(
        {
            "objective": "tracking",
            "terminal": "rest",
            "tolerance": 1e-5,
            "max_iterations": 50,
            "stop_reason": "x",
            "violations": {},
            "inexact_solves": 0,
            "infeasible_trials": 0,
            "qp_retries": 0,
            "held_mass_objective": 1.0,
            "worse_than_held_mass": False,
            "qp_time_s": 0.0,
            "history": [],
        }
    )
    assert g.sensitivity is None and g.to_dict()["sensitivity"] is None
