"""The ``rrr-pin`` console script, run as a user would."""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from rrr_pin.dynamics import RRRDynamics

REPO = Path(__file__).resolve().parent.parent
EXAMPLE = REPO / "examples" / "motion.csv"


def rrr_pin(*args: str, cwd=None) -> subprocess.CompletedProcess:
    exe = Path(sys.executable).with_name("rrr-pin")
    return subprocess.run([str(exe), *args], capture_output=True, text=True, cwd=cwd, timeout=300)


def test_torques_on_example(tmp_path):
    out = tmp_path / "t.csv"
    r = rrr_pin("torques", str(EXAMPLE), "-o", str(out))
    assert r.returncode == 0, r.stderr
    rows = list(csv.DictReader(out.open()))
    src = list(csv.DictReader(EXAMPLE.open()))
    assert len(rows) == len(src) == 51
    header = list(rows[0].keys())
    assert header == list(src[0].keys()) + [
        f"{p}{i}" for p in ("theta", "beta", "tau", "f") for i in (1, 2, 3)
    ]
    # recompute one row through the API
    dyn = RRRDynamics()
    k = 17
    g = {c: float(v) for c, v in src[k].items()}
    res = dyn.inverse_dynamics(
        [g["x"], g["y"], g["phi"]],
        [g["xd"], g["yd"], g["phid"]],
        [g["xdd"], g["ydd"], g["phidd"]],
        [g[f"s{i}"] for i in (1, 2, 3)],
        [g[f"sd{i}"] for i in (1, 2, 3)],
        [g[f"sdd{i}"] for i in (1, 2, 3)],
    )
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


HEADER = ",".join(
    ["t", "x", "y", "phi", "xd", "yd", "phid", "xdd", "ydd", "phidd"]
    + [f"{p}{i}" for p in ("s", "sd", "sdd") for i in (1, 2, 3)]
)
ROW = ",".join(["0.0", "1.0", "0.5", "0.0"] + ["0.0"] * 15)


@pytest.mark.parametrize(
    "content, code, message",
    [
        ("", 6, "empty file"),
        ("x,y\n1,2\n", 6, "missing column"),
        (HEADER + "\n", 6, "no data rows"),
        (HEADER + "\n" + ROW.replace("1.0", "abc", 1) + "\n", 6, "row 1, column 'x': not a number"),
        (HEADER + "\n" + ROW.replace("1.0", "nan", 1) + "\n", 6, "not a finite number"),
        (HEADER + "\n" + ROW + "\n" + ROW + "\n", 6, "row 2, column 't'"),
        (
            HEADER + "\n" + ROW + "\n" + ROW.replace("0.0,1.0,0.5", "0.1,5.0,0.5", 1) + "\n",
            6,
            "row 2: ",
        ),
    ],
)
def test_torques_bad_motion_files(tmp_path, content, code, message):
    src = _write(tmp_path / "m.csv", content)
    out = tmp_path / "out.csv"
    r = rrr_pin("torques", str(src), "-o", str(out))
    assert r.returncode == code, r.stderr
    assert message in r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) <= 3
    assert not out.exists()


def test_torques_missing_config_and_unwritable_output(tmp_path):
    r = rrr_pin(
        "torques",
        str(EXAMPLE),
        "--config",
        str(tmp_path / "no.toml"),
        "-o",
        str(tmp_path / "o.csv"),
    )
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

    documented = {
        int(n) for n in re.findall(r"(\d+) [a-z]", cli.__doc__.split("Exit statuses:")[1])
    }
    for cls in [RRRError, *subclasses(RRRError)]:
        assert cls.exit_code in documented, cls


def test_unexpected_exception_is_one_line(monkeypatch, capsys, tmp_path):
    """A bug inside a command still reaches the user as one line and status 1."""
    import rrr_pin.batch as batch
    from rrr_pin.cli import main

    def broken(*args, **kwargs):
        raise RuntimeError("boom")

    monkeypatch.setattr(batch, "effort_polynomials", broken)
    code = main(["torques", str(EXAMPLE), "-o", str(tmp_path / "o.csv")])
    err = capsys.readouterr().err
    assert code == 1
    assert err.strip() == (
        "rrr-pin torques: internal error: RuntimeError: boom (rerun with --debug for the traceback)"
    )
    assert not (tmp_path / "o.csv").exists()


# ------------------------------------------------------- torques: outputs and inputs


@pytest.mark.slow
def test_torques_refuses_special_outputs_and_its_input(tmp_path):
    """Issue 12 case 6: a character device, a FIFO and the input itself (also through a
    symlink) are refused with a clear error and left untouched."""
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    src = tmp_path / "m.csv"
    shutil.copy(EXAMPLE, src)
    link = tmp_path / "link.csv"
    link.symlink_to(src)
    before = src.read_bytes()
    for out, message in (
        ("/dev/null", "it is a character device"),
        (str(fifo), "it is a FIFO"),
        (str(src), "it is the input file"),
        (str(link), "it is the input file"),
    ):
        r = rrr_pin("torques", str(src), "-o", out)
        assert r.returncode == 7, r.stderr
        assert message in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert src.read_bytes() == before and link.is_symlink()
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode) and stat.S_ISFIFO(os.stat(fifo).st_mode)
    r = rrr_pin("torques", str(src), "-o", "")
    assert r.returncode == 2 and "must not be empty" in r.stderr


def test_torques_writes_through_a_symlink(tmp_path):
    target = tmp_path / "real.csv"
    target.write_text("old\n")
    link = tmp_path / "out.csv"
    link.symlink_to(target)
    r = rrr_pin("torques", str(EXAMPLE), "-o", str(link))
    assert r.returncode == 0, r.stderr
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert target.read_text().startswith("t,x,y,phi,")


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("run") / "D"
    r = rrr_pin("run", "--no-figures", "--out", str(d))
    assert r.returncode == 0, r.stderr
    return d


@pytest.mark.slow
def test_torques_on_a_runs_own_trajectory(paper_run, tmp_path):
    """Issue 12 case 7: the computed columns replace the run's own (no duplicate names);
    the output reads back as input and gives the same file again; the recomputed torques
    are the run's (written in round-trip precision, so equal to the last bit)."""
    out = tmp_path / "t.csv"
    r = rrr_pin("torques", str(paper_run / "trajectory.csv"), "-o", str(out))
    assert r.returncode == 0, r.stderr
    header = out.read_text().splitlines()[0].split(",")
    assert len(header) == len(set(header))
    assert header == (paper_run / "trajectory.csv").read_text().splitlines()[0].split(",")
    again = tmp_path / "t2.csv"
    r = rrr_pin("torques", str(out), "-o", str(again))
    assert r.returncode == 0, r.stderr
    assert again.read_bytes() == out.read_bytes()
    run_rows = list(csv.DictReader((paper_run / "trajectory.csv").open()))
    rows = list(csv.DictReader(out.open()))
    # the same batched arithmetic as the run's (rrr_pin.batch), same inputs: the last bit
    for c in (
        "theta1",
        "beta2",
        "beta3",
        "taubar1",
        "phase",
        "tau1",
        "tau2",
        "tau3",
        "f1",
        "f2",
        "f3",
    ):
        assert [r_[c] for r_ in rows] == [r_[c] for r_ in run_rows], c


def _example_rows():
    lines = EXAMPLE.read_text().splitlines()
    return lines[0].split(","), [ln.split(",") for ln in lines[1:]]


def _with_cell(tmp_path, column, value, row=0):
    header, rows = _example_rows()
    rows[row][header.index(column)] = value
    p = tmp_path / "m.csv"
    p.write_text("\n".join(",".join(r) for r in [header] + rows) + "\n")
    return p


@pytest.mark.parametrize(
    "column, value, message",
    [
        ("sdd1", "1e308", "row 1, column 'sdd1': tau1 = inf: the row's values overflow"),
        ("xdd", "-1e308", "column 'xdd'"),
        ("s1", "5", "row 1, column 's1': s1 = 5.0 m is off the slider track |s| <= l2 = 1.0 m"),
        ("s3", "-1.0000001", "column 's3'"),
        ("x", "3.0", "row 1: leg 1"),  # unreachable: named by row (and leg)
    ],
)
def test_torques_refuses_overflow_and_off_track_rows(tmp_path, column, value, message):
    """Issue 12 case 8: a value whose results overflow (not a NaN row with status 0) and a
    slider off its track are refused naming the row and the column."""
    src = _with_cell(tmp_path, column, value)
    out = tmp_path / "out.csv"
    r = rrr_pin("torques", str(src), "-o", str(out))
    assert r.returncode == 6, r.stderr
    assert message in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not out.exists()


def test_torques_track_end_is_allowed(tmp_path):
    src = _with_cell(tmp_path, "s2", "-1.0")
    r = rrr_pin("torques", str(src), "-o", str(tmp_path / "out.csv"))
    assert r.returncode == 0, r.stderr


@pytest.mark.slow
def test_byte_order_mark_is_stripped(tmp_path):
    """Issue 12 case 9: Excel's "CSV UTF-8" starts with a BOM; the first column is still
    read as ``t`` (a backwards t is caught) or ``x`` (not "missing column x")."""
    text = EXAMPLE.read_text()
    bom = tmp_path / "bom.csv"
    bom.write_text(text, encoding="utf-8-sig")
    out = tmp_path / "out.csv"
    r = rrr_pin("torques", str(bom), "-o", str(out))
    assert r.returncode == 0, r.stderr
    assert out.read_bytes()[:4] == b"t,x,"
    plain = tmp_path / "plain.csv"
    assert rrr_pin("torques", str(EXAMPLE), "-o", str(plain)).returncode == 0
    assert out.read_bytes() == plain.read_bytes()
    header, rows = _example_rows()
    rows[1][0] = "-1.0"  # t goes backwards at row 2
    bad = tmp_path / "back.csv"
    bad.write_text("\n".join(",".join(r_) for r_ in [header] + rows) + "\n", encoding="utf-8-sig")
    r = rrr_pin("torques", str(bad), "-o", str(out))
    assert r.returncode == 6 and "row 2, column 't'" in r.stderr
    assert "np.float64" not in r.stderr
    # x first: no "missing column x"
    order = [1, 0] + list(range(2, len(header)))
    xfirst = tmp_path / "xfirst.csv"
    xfirst.write_text(
        "\n".join(",".join(r_[i] for i in order) for r_ in [header] + rows[:1]) + "\n",
        encoding="utf-8-sig",
    )
    r = rrr_pin("torques", str(xfirst), "-o", str(out))
    assert r.returncode == 0, r.stderr


# ------------------------------------------------------------------ sweep and viz


@pytest.mark.slow
def test_sweep_with_failed_cases_exits_10_without_port_warnings(tmp_path):
    """Issue 12 case 11: a sweep with a failed case exits with status 10 (after writing
    sweep.csv), and its local cluster starts no dashboard: with port 8787 taken (as by a
    second sweep) no port warning is printed."""
    pytest.importorskip("distributed")
    import socket

    spec = tmp_path / "spec.toml"
    spec.write_text(
        "[base.trajectory]\ndt = 0.02\nside = 0.08\nramp_time = 0.1\n"
        '[grid]\n"redundancy.solver" = ["daqp", "nosuchsolver"]\n'
    )
    blocker = socket.socket()
    try:
        blocker.bind(("", 8787))
        blocker.listen()
    except OSError:
        blocker.close()
        blocker = None  # already taken by something else: the check holds all the same
    try:
        r = rrr_pin("sweep", str(spec), "--out", str(tmp_path / "out"), "--workers", "1")
    finally:
        if blocker is not None:
            blocker.close()
    assert r.returncode == 10, r.stderr
    assert "2 cases: 2 run, 0 kept from an earlier sweep, 1 failed" in r.stdout
    assert r.stderr.strip() == (
        f"rrr-pin sweep: error: 1 of 2 cases failed (the status "
        f"column of {tmp_path / 'out' / 'sweep.csv'} says why)"
    )
    rows = list(csv.DictReader((tmp_path / "out" / "sweep.csv").open()))
    assert [row["status"] == "ok" for row in rows] == [True, False]


def test_sweep_cluster_has_no_dashboard():
    distributed = pytest.importorskip("distributed")
    import urllib.error
    import urllib.request

    from rrr_pin.sweep import dask_client

    with dask_client(workers=1) as client:
        assert isinstance(client, distributed.Client)
        # the scheduler's HTTP routes (health, metrics) on a free port, not on 8787
        port = client.scheduler_info()["services"]["dashboard"]
        assert port != 8787
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/health", timeout=10) as r:
            assert r.status == 200
        with pytest.raises(urllib.error.HTTPError) as ei:  # but no dashboard page
            urllib.request.urlopen(f"http://127.0.0.1:{port}/status", timeout=10)
        assert ei.value.code == 404


@pytest.mark.slow
def test_sigkilled_viz_leaves_no_meshcat_server(tmp_path, paper_run):
    """Issue 12 case 11: ``rrr-pin viz`` killed by SIGKILL (no cleanup can run) still
    takes its meshcat server down (the server dies with its parent)."""
    pytest.importorskip("meshcat")
    import signal
    import time

    from children import LineReader, descendants, kill_group, live, spawn

    from rrr_pin.visualization import server_processes

    exe = Path(sys.executable).with_name("rrr-pin")
    p = spawn(
        [str(exe), "viz", str(paper_run)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        LineReader(p.stdout).until("open ", 120)
        # its own server (a descendant of the child), never another viewer on the machine
        servers = set(server_processes())
        mine = {q for q in descendants(p.pid) if q[0] in servers}
        assert mine, "no meshcat server seen"
        p.send_signal(signal.SIGKILL)
        p.wait(timeout=60)
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and live(mine):
            time.sleep(0.05)
        assert not live(mine), "the meshcat server outlived viz"
    finally:
        kill_group(p)


@pytest.mark.parametrize(
    "sig, code, line",
    [
        (signal.SIGTERM, 143, "rrr-pin torques: terminated (SIGTERM)"),
        (signal.SIGINT, 130, "rrr-pin torques: interrupted (SIGINT)"),
    ],
)
def test_signal_turned_into_another_exception_still_ends_as_the_signal(
    monkeypatch, capsys, tmp_path, sig, code, line, terminal_sigint
):
    """A signal whose exception lands inside a C++ extension's argument conversion comes
    out as another exception (seen: matplotlib's Agg gave a TypeError): the command still
    ends with the signal's status and one line, not as an internal error."""
    import rrr_pin.batch as batch
    from rrr_pin.cli import main

    def converted(*args, **kwargs):
        try:
            os.kill(os.getpid(), sig)
            time.sleep(5)  # the handler raises here
        except KeyboardInterrupt as e:
            raise TypeError("incompatible function arguments") from e

    monkeypatch.setattr(batch, "effort_polynomials", converted)
    code_ = main(["torques", str(EXAMPLE), "-o", str(tmp_path / "o.csv")])
    assert code_ == code
    assert capsys.readouterr().err.strip() == line
    assert not (tmp_path / "o.csv").exists()


# ------------------------------------------------------------------ option bounds


def _options(parser, command=""):
    """(command, action) of every optional argument of every (sub)command."""
    import argparse

    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _options(sub, f"{command} {name}".strip())
        elif action.option_strings and command:
            yield command, action


def test_every_numeric_option_has_its_bound():
    """One table (rrr_pin.cli.OPTION_BOUNDS) bounds every numeric option: an option with
    a bare int/float type, or a number default and no bound, fails here; so does a
    default outside its bound or a table entry no option uses."""
    from rrr_pin.cli import OPTION_BOUNDS, build_parser
    from rrr_pin.params import check_number

    seen = set()
    for command, action in _options(build_parser()):
        flag = max(action.option_strings, key=len)
        assert action.type not in (int, float), f"{command} {flag}: a number with no bound"
        key = getattr(action.type, "option_bound", None)
        default = action.default
        values = default if isinstance(default, list) else [default]
        numeric_default = any(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in values
        )
        if key is None:
            assert not numeric_default, f"{command} {flag}: a number default, no bound"
            continue
        assert key == (command, flag)
        seen.add(key)
        if default is not None:
            for v in values:
                check_number(flag, v, OPTION_BOUNDS[key])
    assert seen == set(OPTION_BOUNDS)


def test_an_option_out_of_its_bound_is_refused_naming_it(capsys):
    """Past the upper end of every bounded option: status 2, one error line naming the
    option and the range (a usage error of the parser for the study grids and
    --refine, a configuration error once parsed for the others)."""
    from rrr_pin.cli import OPTION_BOUNDS, main

    positional = {"run": [], "validate": ["R"], "sweep": ["S", "--out", "O"], "track": ["R"]}
    for (command, flag), b in OPTION_BOUNDS.items():
        words = command.split()
        value = str(int(b.hi) + 1) if b.integer else f"{2 * b.hi:g}"
        if flag == "--speeds":
            value = f"{b.hi},{2 * b.hi},{b.hi}"
        extra = positional.get(words[0], ["--out", "O"] if words[0] == "study" else [])
        if words[0] == "track":
            extra = extra + (["--tau-max", "1"] if flag != "--tau-max" else [])
        try:
            status = main([*words, *extra, flag, value])
        except SystemExit as e:
            status = e.code
        assert status == 2, (command, flag)
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1, err
        assert err.startswith(f"rrr-pin {words[0]}"), err
        assert f"{flag}: " in err or f"{flag} (" in err, (command, flag, err)
        assert f"{b.hi:g}" in err, (command, flag, err)
        assert "np." not in err


@pytest.mark.slow
def test_torques_records_its_inputs_by_content(tmp_path):
    """``OUT.csv.inputs.json``: the motion file's and the configuration's SHA-256 as
    read, the robot parameters and the table's own digest (checked with hashlib on the
    files); a new call with another configuration changes the record with the table."""
    import hashlib

    def sha(p):
        return hashlib.sha256(Path(p).read_bytes()).hexdigest()

    motion = Path(__file__).resolve().parents[1] / "examples" / "motion.csv"
    cfg = tmp_path / "c.toml"
    cfg.write_text("[robot]\nms = 2.0\n")
    out = tmp_path / "out.csv"
    for config in (None, cfg):
        args = ["torques", str(motion), "-o", str(out)]
        if config is not None:
            args += ["--config", str(config)]
        r = subprocess.run(
            [sys.executable, "-m", "rrr_pin", *args], capture_output=True, text=True, timeout=120
        )
        assert r.returncode == 0, r.stderr
        rec = json.loads((tmp_path / "out.csv.inputs.json").read_text())
        assert rec["motion"] == {"path": str(motion), "sha256": sha(motion)}
        assert rec["output"] == {"path": str(out), "sha256": sha(out)}
        if config is None:
            assert rec["config"] is None and rec["parameters"]["robot"]["ms"] == 3.0
        else:
            assert rec["config"] == {"path": str(cfg), "sha256": sha(cfg)}
            assert rec["parameters"]["robot"]["ms"] == 2.0
    assert sorted(os.listdir(tmp_path)) == ["c.toml", "out.csv", "out.csv.inputs.json"]


def test_torques_refuses_an_input_that_changes_while_read(tmp_path, monkeypatch, capsys):
    """The motion file's digest is taken before and after it is parsed: a file edited in
    between is refused (status 6), nothing written."""
    import rrr_pin.run_folder as run_folder
    from rrr_pin.cli import main

    motion = tmp_path / "m.csv"
    src = Path(__file__).resolve().parents[1] / "examples" / "motion.csv"
    motion.write_bytes(src.read_bytes())
    real = run_folder.read_motion_csv

    def edited_while_read(path, **kw):
        m = real(path, **kw)
        Path(path).write_bytes(Path(path).read_bytes() + b"\n")
        return m

    monkeypatch.setattr(run_folder, "read_motion_csv", edited_while_read)
    status = main(["torques", str(motion), "-o", str(tmp_path / "o.csv")])
    err = capsys.readouterr().err
    assert status == 6 and "changed while it was read" in err, err
    assert sorted(os.listdir(tmp_path)) == ["m.csv"]
