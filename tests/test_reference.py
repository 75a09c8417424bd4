"""The comparison of stored references (tests/reference.py) has teeth, and the references
hold on other SIMD kernels than the ones that wrote them."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from reference import ATOL, RTOL, ReferenceMismatch, assert_csv_matches, assert_json_matches

REF = Path(__file__).parent / "data" / "summary"
PAPER = REF / "global_peak_free.json"


def _scaled(value, factor: float):
    """Every float of a parsed JSON document multiplied by ``factor``."""
    if isinstance(value, dict):
        return {k: _scaled(v, factor) for k, v in value.items()}
    if isinstance(value, list):
        return [_scaled(v, factor) for v in value]
    if isinstance(value, float):
        return value * factor
    return value


def _doc():
    return json.loads(PAPER.read_text(encoding="utf-8"))


def test_a_few_ulps_pass():
    # 1e-14 relative: ~45 ulps, what another CPU's rounding carried through a planner
    # gives at most (measured below 1e-13 on the reference cases, see the test below)
    assert_json_matches(_scaled(_doc(), 1 + 1e-14), PAPER)


def test_a_real_change_fails():
    # 1e-9 relative: smaller than any change this project made on purpose (2.2e-10 was
    # the smallest, a warm start's; see tests/reference.py), still caught
    with pytest.raises(ReferenceMismatch, match=r"relative 1\.00e-09 > 1e-11"):
        assert_json_matches(_scaled(_doc(), 1 + 1e-9), PAPER)


def test_one_changed_value_is_named():
    d = _doc()
    d["peak_tau"][1] *= 1 + 1e-9
    with pytest.raises(ReferenceMismatch, match=r"(?s)1 difference.*\$\.peak_tau\[1\]"):
        assert_json_matches(d, PAPER)


def test_a_renamed_key_fails():
    d = {("peak_torque" if k == "peak_tau" else k): v for k, v in _doc().items()}
    with pytest.raises(ReferenceMismatch, match="keys"):
        assert_json_matches(d, PAPER)


def test_reordered_keys_fail():
    d = _doc()
    d = {"lambda": d.pop("lambda"), **d}
    with pytest.raises(ReferenceMismatch, match="keys"):
        assert_json_matches(d, PAPER)


def test_integers_strings_and_lengths_exactly():
    for change in (
        lambda d: d.__setitem__("steps", d["steps"] + 1),
        lambda d: d.__setitem__("steps", float(d["steps"])),  # 303.0 is not 303
        lambda d: d.__setitem__("method", "globa1"),
        lambda d: d["peak_tau"].append(1.0),
        lambda d: d["parameters"]["robot"].__setitem__("working_mode", [1, 1, -1]),
    ):
        d = _doc()
        change(d)
        with pytest.raises(ReferenceMismatch):
            assert_json_matches(d, PAPER)


def test_zero_values_have_an_absolute_floor():
    d = _doc()
    # a value that is round-off around zero (an exact 0 or ~1e-16) may move by ATOL
    d["max_violation"] = ATOL / 2
    assert_json_matches(d, PAPER)
    d["max_violation"] = 10 * ATOL
    with pytest.raises(ReferenceMismatch, match="max_violation"):
        assert_json_matches(d, PAPER)


def test_decreases_scale_with_the_objective():
    d = _doc()
    entry = d["global"]["history"][2]
    # 5 RTOL of the objective: inside the tolerance relative to the objective, 40x outside
    # relative to the decrease itself
    entry["predicted"] += 5 * RTOL * entry["objective"]
    relative_to = {"predicted": "objective"}
    assert_json_matches(d, PAPER, rtol=10 * RTOL, relative_to=relative_to)
    with pytest.raises(ReferenceMismatch, match="predicted"):
        assert_json_matches(d, PAPER, rtol=10 * RTOL)


def test_ignored_keys_must_still_be_there():
    d = _doc()
    d["wall_time_s"] = 1e9
    assert_json_matches(d, PAPER, ignore=lambda k: k == "wall_time_s")
    del d["wall_time_s"]
    with pytest.raises(ReferenceMismatch, match="keys"):
        assert_json_matches(d, PAPER, ignore=lambda k: k == "wall_time_s")


def test_csv_compared_as_numbers(tmp_path):
    ref = tmp_path / "ref.csv"
    ref.write_text("t,x,phase\n0.0,1.0,ramp\n0.005,0.30000000000000004,corner\n")
    assert_csv_matches("t,x,phase\n0.0,1.0,ramp\n0.005,0.3,corner\n", ref)  # 1 ulp
    for bad, what in (
        ("t,y,phase\n0.0,1.0,ramp\n0.005,0.3,corner\n", "header"),
        ("t,x,phase\n0.0,1.0,ramp\n0.005,0.3000001,corner\n", "relative"),
        ("t,x,phase\n0.0,1.0,ramp\n0.005,0.3,hold\n", "hold"),
        ("t,x,phase\n0.0,1.0,ramp\n", "items"),
    ):
        with pytest.raises(ReferenceMismatch, match=what):
            assert_csv_matches(bad, ref)


def _dispatched_features():
    """numpy's dispatched SIMD features this CPU has, lowest first (X86_V3 = AVX2, ...)."""
    import numpy._core._multiarray_umath as um

    return [f for f in um.__cpu_dispatch__ if um.__cpu_features__.get(f)]


#: What another machine runs: numpy without its highest kernels (here AVX-512:
#: X86_V4, AVX512_ICL) or without any dispatched one (AVX2 too), OpenBLAS on one thread
#: (its reductions' order depends on the thread count). Only features this CPU has are
#: switched off; OpenBLAS's core type stays as the machine set it (some builds compute
#: wrong results on a forced one).
OTHER_KERNELS = {"below_the_highest": slice(1, None), "baseline_only": slice(0, None)}


@pytest.mark.slow
@pytest.mark.parametrize("kernels", sorted(OTHER_KERNELS))
def test_references_hold_on_other_simd_kernels(kernels):
    """The stored summaries compared as numbers pass where numpy and OpenBLAS round
    differently from the machine that wrote them (the byte comparison they replaced
    failed so, on the global and SLSQP cases)."""
    found = _dispatched_features()
    off = found[OTHER_KERNELS[kernels]]
    env = {**os.environ, "NPY_DISABLE_CPU_FEATURES": " ".join(off), "OPENBLAS_NUM_THREADS": "1"}
    here = Path(__file__).parent
    proc = subprocess.run(
        [sys.executable, "-m", "pytest", "-c", str(here.parent / "pyproject.toml"),
         f"--rootdir={here.parent}", "-q", "-p", "no:cacheprovider",
         "test_summary.py::test_summary_json_bytes_unchanged"],
        cwd=here, env=env, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    print(f"numpy dispatch {found}, switched off {off}")
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-2000:]
    assert "6 passed" in proc.stdout
