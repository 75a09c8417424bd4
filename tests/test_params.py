"""Parameter dataclasses and TOML loading."""

from __future__ import annotations

import dataclasses

import pytest

from rrr_pin.errors import ConfigError
from rrr_pin.params import Config, RobotParams, config_from_dict, load_config


def test_defaults_follow_design():
    c = Config()
    r = c.robot
    assert (r.l1, r.l2, r.m1, r.m2, r.ms, r.me) == (1.0, 1.0, 1.0, 2.0, 3.0, 0.5)
    assert r.I1 == pytest.approx(1 / 12) and r.I2 == pytest.approx(4 * 2 / 12)
    assert r.Ie == pytest.approx(0.5 * 0.25**2 / 4)
    assert c.trajectory.start == (1.0, 0.4) and c.trajectory.dt == 0.005
    red = c.redundancy
    assert (red.lambda_, red.sdot_max, red.sddot_max, red.baseline, red.method, red.solver) == (
        0.5,
        1.0,
        8.0,
        "none",
        "qp",
        "closed-form",
    )
    assert red.return_rule == "smooth"
    G = r.base_points
    assert G[0].tolist() == [0.0, 0.0] and G[1, 1] == 0.0 and G[2, 1] == 1.5


def test_return_rule_validated():
    from rrr_pin.errors import ConfigError
    from rrr_pin.params import config_from_dict

    assert (
        config_from_dict({"redundancy": {"return_rule": "fastest"}}).redundancy.return_rule
        == "fastest"
    )
    with pytest.raises(ConfigError) as ei:
        config_from_dict({"redundancy": {"return_rule": "slow"}})
    assert ei.value.key == "redundancy.return_rule"


def test_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        RobotParams().l1 = 2.0  # type: ignore[misc]


def test_load_toml(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text(
        "[robot]\nms = 1.5\nworking_mode = [1, -1, 1]\n"
        '[redundancy]\nlambda = 0.0\nsdot_max = 1.2\n[trajectory]\nramp = "quintic"\n'
    )
    c = load_config(p)
    assert c.robot.ms == 1.5 and c.robot.working_mode == (1, -1, 1)
    assert c.redundancy.lambda_ == 0.0 and c.redundancy.sdot_max == 1.2
    assert c.trajectory.ramp == "quintic"
    assert c.to_dict()["redundancy"]["lambda"] == 0.0


@pytest.mark.parametrize(
    "data, key",
    [
        ({"robot": {"lenght": 1.0}}, "robot.lenght"),
        ({"robot": {"l1": "long"}}, "robot.l1"),
        ({"robot": {"l1": True}}, "robot.l1"),
        ({"robot": {"m1": 0.0}}, "robot.m1"),
        ({"robot": {"ms": -1.0}}, "robot.ms"),
        ({"robot": {"working_mode": [1, 0, 1]}}, "robot.working_mode"),
        ({"robot": {"working_mode": 1}}, "robot.working_mode"),
        ({"robot": {"platform_radius": 2.0}}, "robot.platform_radius"),
        ({"trajectory": {"corner_radius": 0.1}}, "trajectory.corner_radius"),
        ({"trajectory": {"ramp": "cubic"}}, "trajectory.ramp"),
        ({"trajectory": {"start": [1.0]}}, "trajectory.start"),
        ({"redundancy": {"lambda": 1.5}}, "redundancy.lambda"),
        ({"redundancy": {"sdot_max": 0.0}}, "redundancy.sdot_max"),
        ({"redundancy": {"sddot_max": -8.0}}, "redundancy.sddot_max"),
        ({"redundancy": {"baseline": "free"}}, "redundancy.baseline"),
        ({"redundancy": {"lambda_": 0.5}}, "redundancy.lambda_"),
        ({"solver": {}}, "solver"),
    ],
)
def test_bad_values_name_the_key(data, key):
    with pytest.raises(ConfigError) as ei:
        config_from_dict(data, source="cfg.toml")
    assert ei.value.key == key
    assert str(ei.value).startswith(f"cfg.toml: {key}: ")


def test_malformed_and_missing_files(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[robot\nl1 = 1")
    with pytest.raises(ConfigError, match="malformed TOML"):
        load_config(p)
    with pytest.raises(ConfigError, match="not found"):
        load_config(tmp_path / "none.toml")


def test_every_number_has_a_sane_range():
    """Table-driven range checks: every numeric key of the three tables is in BOUNDS (a
    new key without a range fails here), and each bound refuses 1e300 and -1e300."""
    from rrr_pin.params import BOUNDS, RedundancyParams, TrajectoryParams

    tables = {"robot": RobotParams, "trajectory": TrajectoryParams, "redundancy": RedundancyParams}
    for table, cls in tables.items():
        for f in dataclasses.fields(cls):
            key = f"{table}.{'lambda' if f.name == 'lambda_' else f.name}"
            default = f.default
            numeric = f.type in ("float", "int", "Optional[float]") or (
                isinstance(default, (int, float)) and not isinstance(default, bool)
            )
            if key in ("redundancy.tolerance",):  # an open interval (0, 1), own check
                continue
            if numeric or key in ("trajectory.start", "trajectory.corners"):
                assert key in BOUNDS, key
    for key in BOUNDS:
        table, name = key.split(".")
        for bad in (1e300, -1e300):
            value = (
                [bad, 0.4]
                if name == "start"
                else ([[bad, 0.0], [0.0, 1.0], [1.0, 1.0]] if name == "corners" else bad)
            )
            extra = {"path": "polygon"} if name == "corners" else {}
            if BOUNDS[key].integer:
                value = int(bad) if bad > 0 else -1
            with pytest.raises(ConfigError) as ei:
                config_from_dict({table: {name: value, **extra}}, source="c.toml")
            assert ei.value.key == key and "c.toml" in str(ei.value), (key, str(ei.value))


def test_range_messages_are_accurate():
    with pytest.raises(ConfigError) as ei:
        config_from_dict({"trajectory": {"start": [1e300, 0.4]}})
    assert str(ei.value) == (
        "trajectory.start: x = 1e+300 m is out of range: must be at "
        "most 1000 m (sane range [-1000, 1000] m)"
    )
    with pytest.raises(
        ConfigError,
        match=r"robot\.l1: 1e-09 m is out of range: must be at "
        r"least 1e-06 m",
    ):
        config_from_dict({"robot": {"l1": 1e-9}})
    with pytest.raises(ConfigError, match="at most 1,000,000 rows"):
        config_from_dict({"trajectory": {"dt": 2e-6}})
    # the limits themselves are accepted
    config_from_dict({"robot": {"ms": 0.0}, "redundancy": {"lambda": 1.0}})


def test_row_rule_of_the_time_step():
    """dt at most ramp_time / 2 (each speed ramp spans two steps) and at most MAX_ROWS."""
    from rrr_pin.params import MAX_ROWS, TrajectoryParams

    TrajectoryParams(dt=0.1)  # exactly ramp_time / 2
    with pytest.raises(ConfigError, match="must span at least 2 steps"):
        TrajectoryParams(dt=0.10000001)
    p = TrajectoryParams()
    rows = p.path_length_bound() / p.speed + p.ramp_time
    ok = rows / (MAX_ROWS - 3)
    TrajectoryParams(dt=ok * 1.0001)
    with pytest.raises(ConfigError, match="rows"):
        TrajectoryParams(dt=ok / 1.01)


def test_messages_print_plain_numbers():
    """Issue 12 case 11: no numpy reprs such as np.float64(0.04) in messages."""
    import numpy as np

    from rrr_pin.errors import format_value

    assert format_value(np.float64(0.04)) == "0.04"
    assert format_value((np.float64(1.0), np.int64(2))) == "(1.0, 2)"
    assert format_value(np.array([0.5, 1.0])) == "[0.5, 1.0]"
    with pytest.raises(ConfigError) as ei:
        config_from_dict({"robot": {"platform_radius": np.float64(2.0)}})
    assert "np." not in str(ei.value)


def test_braking_is_bounded_too():
    """A mass at sdot_max brakes in sdot_max / (sddot_max dt) steps: at most MAX_ROWS."""
    with pytest.raises(ConfigError) as ei:
        config_from_dict(
            {"redundancy": {"sdot_max": 1000.0, "sddot_max": 1e-3}, "trajectory": {"dt": 1e-3}},
            source="c.toml",
        )
    assert str(ei.value).startswith(
        "c.toml: redundancy.sddot_max: 0.001 m/s^2 needs about 1e+09 steps"
    )


def test_robot_params_live_with_the_three_rrr():
    # the 3-RRR's [robot] table is the robot folder's, re-exported by rrr_pin.params and
    # the package (the same class, so isinstance and pickling agree wherever it is named)
    import rrr_pin
    from rrr_pin.robots.three_rrr import RobotParams as in_folder
    from rrr_pin.robots.three_rrr.params import VERTEX_ANGLES_DEG

    assert in_folder is RobotParams is rrr_pin.RobotParams
    assert in_folder.__module__ == "rrr_pin.robots.three_rrr.params"
    from rrr_pin import params

    assert params.VERTEX_ANGLES_DEG is VERTEX_ANGLES_DEG
    assert Config().mechanism.params == in_folder()


def test_three_rrr_robot_is_deprecated():
    from rrr_pin.params import three_rrr_robot

    with pytest.warns(DeprecationWarning, match="config.mechanism"):
        assert three_rrr_robot(Config(), "x") == RobotParams()
    five = config_from_dict({"robot": {"kind": "five_bar"}})
    with pytest.warns(DeprecationWarning), pytest.raises(ConfigError, match="only the 3-RRR"):
        three_rrr_robot(five, "x")
