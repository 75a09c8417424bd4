"""The ``rrr-pin`` console script, run as a user would."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rrr_pin.dynamics import RRRDynamics

REPO = Path(__file__).resolve().parent.parent
EXAMPLE = REPO / "examples" / "motion.csv"


def rrr_pin(*args: str, cwd=None) -> subprocess.CompletedProcess:
    exe = Path(sys.executable).with_name("rrr-pin")
    return subprocess.run([str(exe), *args], capture_output=True, text=True, cwd=cwd,
                          timeout=300)


def test_torques_on_example(tmp_path):
    out = tmp_path / "t.csv"
    r = rrr_pin("torques", str(EXAMPLE), "-o", str(out))
    assert r.returncode == 0, r.stderr
    rows = list(csv.DictReader(out.open()))
    src = list(csv.DictReader(EXAMPLE.open()))
    assert len(rows) == len(src) == 51
    header = list(rows[0].keys())
    assert header == list(src[0].keys()) + [f"{p}{i}" for p in ("theta", "beta", "tau", "f")
                                             for i in (1, 2, 3)]
    # recompute one row through the API
    dyn = RRRDynamics()
    k = 17
    g = {c: float(v) for c, v in src[k].items()}
    res = dyn.inverse_dynamics([g["x"], g["y"], g["phi"]], [g["xd"], g["yd"], g["phid"]],
                               [g["xdd"], g["ydd"], g["phidd"]],
                               [g[f"s{i}"] for i in (1, 2, 3)], [g[f"sd{i}"] for i in (1, 2, 3)],
                               [g[f"sdd{i}"] for i in (1, 2, 3)])
    got = np.array([float(rows[k][f"tau{i}"]) for i in (1, 2, 3)])
    np.testing.assert_array_equal(got, res.tau)  # written in round-trip precision


def test_torques_bare_robot_config(tmp_path):
    cfg = tmp_path / "bare.toml"
    cfg.write_text("[robot]\nms = 0.0\n")
    out = tmp_path / "t.csv"
    r = rrr_pin("torques", str(EXAMPLE), "--config", str(cfg), "-o", str(out))
    assert r.returncode == 0, r.stderr
    rows = list(csv.DictReader(out.open()))
    assert all(float(row["f1"]) == 0.0 for row in rows)


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


HEADER = ",".join(["t", "x", "y", "phi", "xd", "yd", "phid", "xdd", "ydd", "phidd"]
                  + [f"{p}{i}" for p in ("s", "sd", "sdd") for i in (1, 2, 3)])
ROW = ",".join(["0.0", "1.0", "0.5", "0.0"] + ["0.0"] * 15)


@pytest.mark.parametrize("content, code, message", [
    ("", 6, "empty file"),
    ("x,y\n1,2\n", 6, "missing column"),
    (HEADER + "\n", 6, "no data rows"),
    (HEADER + "\n" + ROW.replace("1.0", "abc", 1) + "\n", 6, "row 1, column 'x': not a number"),
    (HEADER + "\n" + ROW.replace("1.0", "nan", 1) + "\n", 6, "not a finite number"),
    (HEADER + "\n" + ROW + "\n" + ROW + "\n", 6, "row 2, column 't'"),
    (HEADER + "\n" + ROW + "\n" + ROW.replace("0.0,1.0,0.5", "0.1,5.0,0.5", 1) + "\n", 6,
     "row 2: "),
])
def test_torques_bad_motion_files(tmp_path, content, code, message):
    src = _write(tmp_path / "m.csv", content)
    out = tmp_path / "out.csv"
    r = rrr_pin("torques", str(src), "-o", str(out))
    assert r.returncode == code, r.stderr
    assert message in r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) <= 3
    assert not out.exists()


def test_torques_missing_config_and_unwritable_output(tmp_path):
    r = rrr_pin("torques", str(EXAMPLE), "--config", str(tmp_path / "no.toml"), "-o",
                str(tmp_path / "o.csv"))
    assert r.returncode == 2 and "not found" in r.stderr
    r = rrr_pin("torques", str(EXAMPLE), "-o", str(tmp_path / "nodir" / "o.csv"))
    assert r.returncode == 7 and "cannot write" in r.stderr and "Traceback" not in r.stderr


def test_exit_statuses_documented():
    """Every error class's exit status is in the CLI's documented list (no drift)."""
    import importlib
    import re

    import rrr_pin.cli as cli
    from rrr_pin.errors import RRRError

    for mod in ("simulation", "sweep", "visualization", "mujoco_model", "validation"):
        importlib.import_module(f"rrr_pin.{mod}")

    def subclasses(c):
        for s in c.__subclasses__():
            yield s
            yield from subclasses(s)

    documented = {int(n) for n in re.findall(r"(\d+) [a-z]", cli.__doc__.split("Exit statuses:")[1])}
    for cls in [RRRError, *subclasses(RRRError)]:
        assert cls.exit_code in documented, cls


def test_unexpected_exception_is_one_line(monkeypatch, capsys, tmp_path):
    """A bug inside a command still reaches the user as one line and status 1."""
    import rrr_pin.dynamics as dynamics
    from rrr_pin.cli import main

    def broken(*args, **kwargs):
        raise RuntimeError("boom")

    monkeypatch.setattr(dynamics.RRRDynamics, "inverse_dynamics", broken)
    code = main(["torques", str(EXAMPLE), "-o", str(tmp_path / "o.csv")])
    err = capsys.readouterr().err
    assert code == 1
    assert err.strip() == ("rrr-pin torques: internal error: RuntimeError: boom "
                           "(rerun with --debug for the traceback)")
    assert not (tmp_path / "o.csv").exists()
