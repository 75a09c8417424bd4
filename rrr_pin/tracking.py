"""Torque-limited tracking: closed-loop forward simulation of a run with saturated actuators.

A run plans the platform motion and the sliding masses by inverse dynamics, with no
limit on the base torques. A real actuator saturates: :func:`track` drives the
closed-loop multibody model (the KKT forward dynamics and the RK4 integrator of
:mod:`rrr_pin.simulation`, the ones ``rrr-pin validate`` uses) with a feedback controller
whose base torques are clipped at ``+-tau_max``, and measures how far the platform leaves
its planned path. The same controller and limit drive the run's *baseline* manipulator
(no sliding mass for baseline ``none``, masses locked at s = 0 for ``locked``) along the
same platform path, so the two can be compared.

Any mechanism with a replay tree (:meth:`~rrr_pin.mechanism.Mechanism.replay_tree`, the
tree ``validate`` replays) is tracked so: the 3-RRR below, the five-bar with its two
motors and two sliders (its baseline from
:meth:`~rrr_pin.mechanism.Mechanism.baseline_replay_tree`; its task x, y has no
orientation, so its orientation error is None and tracking.json's is null). The counts
(base actuators, sliders, task coordinates) are the robot's; the numbers below are the
paper's 3-RRR.

Controller (the same law for both robots)
    The actuated joints are the base angles theta_i and, on the redundant robot, the
    slider coordinates s_i (6 joints: together they fix the whole closed-loop
    configuration away from singularities). Their references are the plan's:
    theta_i(t) by inverse kinematics of the planned platform pose, s_i(t) by the run's
    slider law. The command is

        u_cmd = u_ff(t) + Lambda(q) (kp e + kd de/dt),   e = q_a,ref(t) - q_a,

    ``u_ff`` the plan's own inverse-dynamics efforts at time t (the run's ``tau``/``f``
    for the redundant robot; the baseline's own inverse dynamics, i.e. the run's
    ``taubar``, for the baseline; both recomputed exactly at every RK4 stage time, as
    ``validate`` does), and ``Lambda(q)`` the inertia of the closed-loop mechanism seen by
    the actuated joints at the *current* state (from the same KKT system as the forward
    dynamics: ``Lambda^-1`` is the actuated block of its inverse). This is the
    computed-torque law linearised about the plan: with no saturation the actuated
    errors obey ``e'' + kd e' + kp e = O(e^2)``, one pair of gains gives the same error
    dynamics on every joint (rad or m) and on both robots, whatever their inertia, so
    the comparison is fair. The applied base torques are ``clip(u_cmd, -tau_max,
    tau_max)`` per actuator; the slider forces ``clip(f_cmd, -f_max, f_max)`` when
    ``f_max`` is given. The controller is continuous-time (evaluated at every RK4 stage).

Gains (:data:`DEFAULT_KP`, :data:`DEFAULT_KD`)
    ``kp = omega^2``, ``kd = 2 zeta omega`` with bandwidth ``omega = 2 pi 10 Hz`` and
    ``zeta = 1`` (critically damped: no overshoot at a corner). 10 Hz sits above the
    content of the reference (a corner of the paper's square lasts 0.2 s, a ramp 0.2 s)
    and well below the rate at which the plan is sampled (dt = 5 ms: omega dt = 0.31)
    and the integrator's substep (omega h = 0.04 at 8 substeps, far inside RK4's
    stability region). On the paper's robot at p1, ``Lambda``'s diagonal on the base
    joints is 3.0-3.5 kg m^2 for the bare robot and 6.0-6.5 kg m^2 with the masses at
    s = 0 (3 kg at l1 = 1 m from each base joint), and 3 kg on the sliders: the default
    is an effective stiffness of 12-26 kN m/rad (12 kN/m on a slider) and a damping of
    380-820 N m s/rad.

Accuracy
    With no saturation and no initial error the feedback stays at the integration error
    and the simulation reproduces ``validate``'s accuracy (about 1e-12 m on the paper
    run). Clipping makes the right-hand side non-smooth where an actuator enters or
    leaves saturation; RK4 is first order across such an instant, which is far below the
    path errors that saturation causes (1e-4 m and more). The kinetic-energy balance
    (work of the applied efforts against the change of kinetic energy) is integrated
    along as a check.

Errors (:class:`TrackingMetrics`), at every integration substep boundary
    ``path error``: distance of the simulated platform centre to the nearest point of
    the planned geometric path, computed exactly against its straight segments and
    circular arcs (:func:`path_distance`: projection onto each segment, radial distance
    to each arc within its angular range, and the pieces' end points; no sampling).
    ``time error``: distance to the planned point at the same time. The RMS path error
    is the time-RMS (trapezoid rule over the substep boundaries).
    ``saturated_fraction``: share of the run's rows at which some base torque is clipped
    (the command at the row's state, ``|tau_cmd_i| >= tau_max``).

Stability (:func:`gains_stable`, :func:`check_gains`)
    Unsaturated, every actuated error obeys ``e'' + kd e' + kp e = 0``; one RK4 substep h
    multiplies its modes by R(h lambda), lambda^2 + kd lambda + kp = 0. Gains with some
    |R(h lambda)| > 1 diverge in the simulation, not in the robot, and are refused with
    the stable range of kp at the given kd (:func:`stable_kp_range`; 0 to 2.088e7 1/s^2
    at the default kd, dt = 5 ms and 8 substeps).

Files (:func:`write_tracking`): ``tracking.json`` (with the digests of the run's
trajectory.csv and summary.json), ``tracking.csv`` (one row per run row: planned pose,
both simulated poses, commanded and applied efforts, errors) and ``tracking.png``, one
set swapped in with the run folder under ``rrr-pin run``'s lock.

Modules (each name below stays importable from here, re-exported)
    :mod:`~rrr_pin.tracking_params` (:class:`TrackingParams`, the default gains, the RK4
    stability check), :mod:`~rrr_pin.tracking_plant` (:class:`Plant`, :class:`BaselineRobot`),
    :mod:`~rrr_pin.tracking_sim` (:class:`Reference`, :func:`simulate_tracking`),
    :mod:`~rrr_pin.tracking_metrics` (path distances, :class:`TrackingMetrics`),
    :mod:`~rrr_pin.tracking_report` (:func:`prepare_tracking`, :func:`track`,
    :func:`track_run`, :class:`TrackingReport`) and :mod:`~rrr_pin.tracking_output` (the
    files and the figure, :func:`write_tracking`).
"""

from __future__ import annotations

# (every name this module held before its split into the tracking_* modules stays
# importable from here)
from .tracking_metrics import (  # noqa: F401
    POLYLINE_REFINE,
    PlannedPath,
    TrackingMetrics,
    _arc_distance,
    _segment_distance,
    metrics,
    path_distance,
    planned_path,
    polyline_distance,
)
from .tracking_output import (  # noqa: F401
    TRACKING_FILES,
    _block,
    csv_columns,
    csv_rows,
    draw_figure,
    tracking_dict,
    tracking_target,
    write_tracking,
)
from .tracking_params import (  # noqa: F401
    DEFAULT_BANDWIDTH_HZ,
    DEFAULT_DAMPING,
    DEFAULT_KD,
    DEFAULT_KP,
    RK4_REAL_LIMIT,
    SAT_TOL,
    TrackingParams,
    _rk4_amplification,
    check_gains,
    gains_stable,
    stable_kp_range,
)
from .tracking_plant import BaselineRobot, Plant
from .tracking_report import (  # noqa: F401
    TAUBAR_TOL,
    TrackingReport,
    TrackingSetup,
    check_taubar,
    prepare_tracking,
    run_robot,
    track,
    track_run,
)
from .tracking_sim import (  # noqa: F401
    Reference,
    TrackingResult,
    _references,
    _stage_times,
    simulate_tracking,
)

__all__ = [
    "BaselineRobot",
    "DEFAULT_BANDWIDTH_HZ",
    "DEFAULT_DAMPING",
    "DEFAULT_KD",
    "DEFAULT_KP",
    "POLYLINE_REFINE",
    "PlannedPath",
    "Plant",
    "RK4_REAL_LIMIT",
    "Reference",
    "TRACKING_FILES",
    "TrackingMetrics",
    "TrackingParams",
    "TrackingReport",
    "TrackingResult",
    "TrackingSetup",
    "check_gains",
    "check_taubar",
    "csv_columns",
    "csv_rows",
    "draw_figure",
    "gains_stable",
    "metrics",
    "path_distance",
    "planned_path",
    "polyline_distance",
    "prepare_tracking",
    "run_robot",
    "simulate_tracking",
    "stable_kp_range",
    "track",
    "track_run",
    "tracking_dict",
    "tracking_target",
    "write_tracking",
]
