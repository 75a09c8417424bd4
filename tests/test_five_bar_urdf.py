"""The five-bar's fast path (``[robot] kind = "five_bar"``) against the generic URDF route
of the same robot (``[robot] kind = "urdf"`` on the URDF the five-bar writes,
:meth:`FiveBar.urdf <rrr_pin.robots.five_bar.FiveBar.urdf>`), run by run: every numeric
column of the per-step, global peak and SLSQP runs."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from rrr_pin.params import config_from_dict, load_config
from rrr_pin.robots.five_bar import FiveBar
from rrr_pin.robots.five_bar import kinematics as five_bar_kinematics
from rrr_pin.run import run

#: Generic route against the fast path, relative to each column's largest magnitude: both
#: are exact formulations of the same dynamics (closed-form inverse kinematics and
#: polynomials written by hand; Newton on the tree and polynomials identified from
#: Pinocchio), so they differ by the Newton residual (<= 1e-12 of the length scale) and
#: round-off carried through the plan (measured: 5.2e-14 per-step, 1.6e-11 global peak).
RTOL = 1e-9
#: SLSQP on either model: each stops within its tolerance of the same step optimum
#: (tests/test_five_bar_run.py: 4e-8 of each column from the closed form), and the two
#: models' 1e-12 differences move its finite-difference iterates by up to that much
#: (measured: 9.4e-10), so the bound is SLSQP's own agreement with the exact step.
SLSQP_RTOL = 1e-6


def _rel(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = float(np.max(np.abs(b)))
    return float(np.max(np.abs(a - b))) / (scale if scale > 0.0 else 1.0)


@pytest.fixture(scope="module")
def urdf_config(tmp_path_factory):
    """The default five-bar as a ``kind = "urdf"`` configuration: its URDF written beside
    the TOML, its motors, sliders and end point named, home the fast path's inverse
    kinematics at the default path's start, the same path."""
    folder = tmp_path_factory.mktemp("five_bar_urdf")
    fast = FiveBar()
    (folder / "five_bar.urdf").write_text(fast.urdf(), encoding="utf-8")
    start = config_from_dict({"robot": {"kind": "five_bar"}}).trajectory.start
    kin = five_bar_kinematics.inverse_kinematics(fast.params, np.asarray([start]))
    home = []
    for i in range(2):
        theta, beta = float(kin.theta[0, i]), float(kin.beta[0, i])
        home += [f"leg{i + 1}_theta = {theta!r}", f"leg{i + 1}_elbow = {beta - theta!r}"]
    (folder / "urdf.toml").write_text(
        "[robot]\n"
        'kind = "urdf"\n'
        'urdf = "five_bar.urdf"\n'
        'actuated = ["leg1_theta", "leg2_theta"]\n'
        'internal = ["leg1_slider", "leg2_slider"]\n'
        'task_frame = "end_effector"\n'
        'task = ["x", "y"]\n'
        f"home = {{ {', '.join(home)} }}\n"
        "[trajectory]\n"
        f"start = [{start[0]!r}, {start[1]!r}]\n",
        encoding="utf-8",
    )
    return load_config(folder / "urdf.toml")


@pytest.mark.slow
@pytest.mark.parametrize(
    "redundancy, rtol",
    [
        ({"method": "qp"}, RTOL),
        ({"method": "global", "objective": "peak"}, RTOL),
        ({"method": "slsqp"}, SLSQP_RTOL),
    ],
    ids=["per-step", "global-peak", "slsqp"],
)
def test_the_urdf_route_runs_the_five_bar_as_its_fast_path(urdf_config, redundancy, rtol):
    fast_cfg = config_from_dict({"robot": {"kind": "five_bar"}, "redundancy": redundancy})
    assert urdf_config.trajectory == fast_cfg.trajectory  # the same path, row for row
    generic = run(dataclasses.replace(urdf_config, redundancy=fast_cfg.redundancy))
    fast = run(fast_cfg)
    a, b = generic.columns, fast.columns
    assert list(a["phase"]) == list(b["phase"])
    # the generic table's joint columns are the tree's coordinates: theta_i, the elbow
    # beta_i - theta_i (relative to the proximal link) and the slider s_i
    joints = {"theta", "beta"}
    shared = [c for c in b if c != "phase" and c.rstrip("12") not in joints]
    assert set(a) - set(b) == {
        f"q_leg{i}_{j}" for i in (1, 2) for j in ("theta", "elbow", "slider")
    }
    worst = {c: _rel(a[c], b[c]) for c in shared}
    for i in (1, 2):
        theta, beta = np.asarray(b[f"theta{i}"]), np.asarray(b[f"beta{i}"])
        worst[f"theta{i}"] = _rel(a[f"q_leg{i}_theta"], theta)
        # the elbow's angle is the same modulo a turn (the tree's joint is not wrapped)
        elbow = np.asarray(a[f"q_leg{i}_elbow"]) - (beta - theta)
        worst[f"beta{i}"] = float(
            np.max(np.abs(np.remainder(elbow + math.pi, 2 * math.pi) - math.pi))
        )
        worst[f"beta{i}"] /= float(np.max(np.abs(beta)))
        assert np.array_equal(a[f"q_leg{i}_slider"], a[f"s{i}"])
    print(redundancy, f"max relative difference {max(worst.values()):.2e}")
    assert max(worst.values()) <= rtol, {c: v for c, v in worst.items() if v > rtol}
    for key in ("peak_tau", "peak_taubar"):
        assert generic.summary[key] == pytest.approx(fast.summary[key], rel=rtol)
