"""The typed summary: the same summary.json as the dict it replaced (as numbers), round trips."""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import pytest
from reference import RTOL, assert_json_matches
from summary_cases import CASES

from rrr_pin.results import write_run
from rrr_pin.run import CSV_COLUMNS, run
from rrr_pin.summary import GlobalReport, PlannerReport, ReturnsReport, Summary

REF = Path(__file__).parent / "data" / "summary"
#: Timings differ between any two runs; every other byte of the file must not.
_TIMING = re.compile(r'("(?:[a-z_]*time_s|planning_max_s)": )-?[0-9.e+-]+')


def _untimed(text: str) -> str:
    return _TIMING.sub(r"\g<1>0", text)


def is_timing(key: str) -> bool:
    """The keys whose values are wall-clock times (different in any two runs)."""
    return key.endswith("time_s") or key == "planning_max_s"


#: Relative tolerance of each reference's floats on a machine other than the one that
#: wrote it (tests/reference.py explains the default, RTOL = 1e-11: the closed form, the
#: active-set and interior-point solves carry a few ulps of another CPU's SIMD rounding,
#: measured below 1e-13). SLSQP is the exception: it stops when a step's objective
#: changes by less than its ftol, 1e-12 (N m)^2, which fixes each step's torques only to
#: ~sqrt(1e-12) = 1e-6 N m of torques of 1-20 N m; another BLAS kernel (or OpenBLAS
#: thread count) changes its finite-difference gradients in the last bits and so where it
#: stops (measured up to 2.0e-8 relative): 1e-6 relative.
CASE_RTOL = {name: 1e-6 if name.startswith("slsqp") else RTOL for name in CASES}
#: A global run's per-iteration predicted and actual decreases are differences of two
#: objective values: their round-off scales with the iteration's objective.
DECREASES = {"predicted": "objective", "actual": "objective"}


@pytest.fixture(scope="module")
def runs():
    return {name: run(cfg) for name, cfg in CASES.items()}


@pytest.mark.parametrize("name", sorted(CASES))
def test_summary_json_bytes_unchanged(runs, name, tmp_path):
    """summary.json as written by write_run, against the file the dict-built summary
    wrote for the same run (tests/data/summary/generate.py): the same keys in the same
    order, the same strings and integers, the same floats to the case's tolerance
    (:data:`CASE_RTOL`), every timing present."""
    write_run(tmp_path / "r", runs[name].columns, runs[name].summary, CSV_COLUMNS)
    new = (tmp_path / "r" / "summary.json").read_text(encoding="utf-8")
    assert _TIMING.search(new)  # the timings the comparison leaves out are there
    assert_json_matches(
        new, REF / f"{name}.json", rtol=CASE_RTOL[name], relative_to=DECREASES, ignore=is_timing
    )


def test_summary_json_same_bytes_in_one_process(runs, tmp_path):
    """Bit for bit where it holds: the same run twice in one process writes the same
    summary.json, timings aside (the global method's, with every part of the record)."""
    again = run(CASES["global_peak_free"])
    texts = []
    for k, result in enumerate((runs["global_peak_free"], again)):
        write_run(tmp_path / str(k), result.columns, result.summary, CSV_COLUMNS)
        texts.append(_untimed((tmp_path / str(k) / "summary.json").read_text(encoding="utf-8")))
    assert texts[0] == texts[1]


@pytest.mark.parametrize("name", sorted(CASES))
def test_round_trip(runs, name):
    s = runs[name].report
    assert Summary.from_dict(s.to_dict()) == s
    # through JSON as well: the file's content rebuilds a record that writes it again
    text = (REF / f"{name}.json").read_text(encoding="utf-8")
    back = Summary.from_dict(json.loads(text))
    assert json.dumps(back.to_dict(), indent=2) + "\n" == text


def test_method_parts_are_nested_records(runs):
    g = runs["global_peak_free"].report
    assert isinstance(g.global_, GlobalReport) and g.global_.objective == "peak"
    assert g.global_.terminal == "free" and g.iterations == len(g.global_.history)
    assert isinstance(g.returns, ReturnsReport) and g.returns.rule == "smooth"
    p = runs["qp_paper"].report
    assert p.global_ is None and isinstance(p.planner, PlannerReport)
    assert p.unfinished_returns == p.returns.unfinished
    assert p.solver == "closed-form" and p.objective is not None
    d = p.to_dict()
    assert "global" not in d and "iterations" not in d
    assert list(d)[-3:] == ["objective", "wall_time_s", "singularity"]
    assert list(g.to_dict())[-3:] == ["global", "wall_time_s", "singularity"]


def test_summary_is_immutable(runs):
    s = runs["qp_paper"].report
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.steps = 0  # type: ignore[misc]
    assert isinstance(s.peak_tau, tuple)


def test_fallback_rule_only_when_a_fallback_happened(runs):
    p = runs["qp_paper"].report
    assert p.planner.fallbacks == 0 and "fallback_rule" not in p.to_dict()
    with_rule = dataclasses.replace(
        p, planner=dataclasses.replace(p.planner, fallbacks=2, fallback_rule="braking")
    )
    d = with_rule.to_dict()
    assert d["fallback_rule"] == "braking"
    assert list(d)[list(d).index("optimise_time_s") + 1] == "fallback_rule"
    assert Summary.from_dict(d) == with_rule


def test_missing_key_is_named():
    d = json.loads((REF / "qp_paper.json").read_text(encoding="utf-8"))
    del d["steps"]
    with pytest.raises(KeyError, match="steps"):
        Summary.from_dict(d)
