"""rrr_pin.bounds: the parameter dataclasses' shared checks (working_mode_signs,
fill_defaults, filled) and the refusals they give through RobotParams and FiveBarParams.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import pytest

from rrr_pin.bounds import fill_defaults, filled, working_mode_signs
from rrr_pin.errors import ConfigError
from rrr_pin.params import RobotParams
from rrr_pin.robots.five_bar.params import FiveBarParams


@pytest.mark.parametrize(
    "value, legs, expected",
    [((1, -1, 1), 3, (1, -1, 1)), ([-1, 1], 2, (-1, 1)), ((1.0, -1.0), 2, (1, -1))],
)
def test_working_mode_signs_accepts_signs(value, legs, expected):
    got = working_mode_signs(value, legs)
    assert got == expected and all(type(w) is int for w in got)


@pytest.mark.parametrize(
    "value, legs, words",
    [
        ((1, 0, 1), 3, "three values"),
        ((1, -1), 3, "three values"),
        ((True, -1), 2, "two values"),  # True == 1, but a bool is not a sign
        ("+-", 2, "two values"),
        ((1, -1, 1, 2), 4, "4 values"),
    ],
)
def test_working_mode_signs_refuses_with_the_key(value, legs, words):
    with pytest.raises(ConfigError) as info:
        working_mode_signs(value, legs, key="robot.working_mode")
    assert info.value.key == "robot.working_mode"
    assert f"must be {words} each +1 or -1" in str(info.value)


@pytest.mark.parametrize(
    "cls, value, words",
    [(RobotParams, (1, -1), "three values"), (FiveBarParams, (1, 1, 1), "two values")],
)
def test_the_robots_refuse_a_working_mode_of_another_leg_count(cls, value, words):
    with pytest.raises(ConfigError, match=f"must be {words} each"):
        cls(working_mode=value)


@dataclass(frozen=True)
class _Link:
    length: float = 2.0
    inertia: Optional[float] = None


def test_fill_defaults_fills_only_none_and_makes_floats():
    link = _Link()
    fill_defaults(link, {"inertia": link.length**2 / 12.0})
    assert link.inertia == 4.0 / 12.0
    given = _Link(inertia=3)
    fill_defaults(given, {"inertia": 99.0})
    assert given.inertia == 3.0 and type(given.inertia) is float
    assert filled(given.inertia, "_Link.inertia") == 3.0


def test_filled_names_a_field_left_none():
    with pytest.raises(AssertionError, match="_Link.inertia"):
        filled(_Link().inertia, "_Link.inertia")


def test_the_robots_inertia_defaults_are_unchanged():
    # the defaults as written in the docstrings: I1 = m1 l1^2 / 12, I2 = m2 (2 l2)^2 / 12,
    # Ie = me platform_radius^2 / 4 (exact in binary for these values: 1/12 rounds once)
    r = RobotParams(l1=0.5, m1=3.0, l2=0.5, m2=6.0, me=4.0, platform_radius=0.5)
    assert (r.I1, r.I2, r.Ie) == (3.0 * 0.25 / 12.0, 6.0 * 1.0 / 12.0, 4.0 * 0.25 / 4.0)
    f = FiveBarParams(l1=0.5, m1=3.0, l2=0.5, m2=6.0, I2=0.7)
    assert (f.I1, f.I2) == (3.0 * 0.25 / 12.0, 0.7)
