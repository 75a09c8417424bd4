"""Parameter sweeps on Dask (``rrr_pin.sweep`` and ``rrr-pin sweep``)."""

from __future__ import annotations

import csv
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

distributed = pytest.importorskip("distributed")

from children import kill_group, spawn  # noqa: E402

from rrr_pin import sweep as sw  # noqa: E402
from rrr_pin.errors import ConfigError  # noqa: E402
from rrr_pin.params import Config, config_from_dict  # noqa: E402

#: A short trajectory (76 steps of 0.02 s) keeps each case at about 0.1 s.
SHORT = {"trajectory": {"dt": 0.02, "side": 0.08, "ramp_time": 0.1}}


def make_spec(grid, base=None) -> sw.SweepSpec:
    return sw.spec_from_dict({"base": SHORT if base is None else base, "grid": grid})


def write_toml(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


SPEC_TEXT = """
[base.trajectory]
dt = 0.02
side = 0.08
ramp_time = 0.1

[grid]
"robot.ms" = [1.5, 3.0]
"redundancy.sdot_max" = [1.0, 1.2]
"""


@pytest.fixture(scope="module")
def client():
    """An in-process cluster: two single-threaded workers."""
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as c,
    ):
        yield c


def read_rows(path: Path):
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


# ------------------------------------------------------------------ specification


def test_cached_dynamics_is_the_robots_full_model_once_per_thread():
    """The model a sweep's worker reuses is the robot's full_model, one per robot and
    thread, the same for its parameters and its mechanism; None for a robot without."""
    from rrr_pin.params import RobotParams
    from rrr_pin.robots.five_bar.params import FiveBarParams
    from rrr_pin.robots.three_rrr import ThreeRRR

    robot = RobotParams(ms=0.61)  # (a robot no other test of this thread caches)
    model = sw.cached_dynamics(robot)
    assert model.robot == robot
    assert sw.cached_dynamics(ThreeRRR(robot)) is model
    assert sw.cached_dynamics(RobotParams(ms=0.62)) is not model
    assert sw.cached_dynamics(FiveBarParams()) is None


def test_cases_are_the_cartesian_product_in_order():
    spec = make_spec({"robot.ms": [1.5, 3.0], "redundancy.sdot_max": [1.0, 1.2, 1.4]})
    cases = spec.cases()
    assert [c.values for c in cases] == [
        (1.5, 1.0),
        (1.5, 1.2),
        (1.5, 1.4),
        (3.0, 1.0),
        (3.0, 1.2),
        (3.0, 1.4),
    ]
    assert [c.index for c in cases] == list(range(1, 7))
    assert all(re.fullmatch(r"[0-9a-f]{12}", c.case_id) for c in cases)
    assert len({c.case_id for c in cases}) == 6
    assert [c.case_id for c in cases] == [c.case_id for c in spec.cases()]  # deterministic
    # the id is the hash of the full configuration, ints and floats alike
    cfg = config_from_dict(cases[3].config)
    assert cfg.robot.ms == 3.0 and cfg.redundancy.sdot_max == 1.0
    assert sw.case_hash(cfg.to_dict()) == cases[3].case_id
    assert sw.case_hash(config_from_dict({"robot": {"ms": 3}}).to_dict()) == sw.case_hash(
        Config().to_dict()
    )


def test_base_config_file_is_relative_to_the_spec(tmp_path):
    sub = tmp_path / "conf"
    sub.mkdir()
    write_toml(sub / "base.toml", "[robot]\nm1 = 1.25\n[trajectory]\ndt = 0.02\n")
    spec_path = write_toml(
        sub / "spec.toml",
        """
[base]
config = "base.toml"
[base.trajectory]
side = 0.08
[grid]
"robot.ms" = [2.0]
""",
    )
    (case,) = sw.load_spec(spec_path).cases()
    assert case.config["robot"]["m1"] == 1.25
    assert case.config["trajectory"]["dt"] == 0.02
    assert case.config["trajectory"]["side"] == 0.08
    assert case.config["robot"]["ms"] == 2.0


@pytest.mark.parametrize(
    "grid, key, pattern",
    [
        ({"robot.ms": [1.0, -2.0]}, "robot.ms", r"case 2 of 2 \(robot.ms=-2.0\): robot.ms: must"),
        ({"robot.mass": [1.0]}, "robot.mass", r"case 1 of 1 \(robot.mass=1.0\): robot.mass: unkn"),
        ({"redundancy.method": ["qp", "newton"]}, "redundancy.method", r"case 2 .*: must be"),
        ({"redundancy.lambda": [0.5, "high"]}, "redundancy.lambda", r"case 2 .*: must be a numb"),
    ],
)
def test_bad_case_is_reported_with_case_and_key(grid, key, pattern):
    with pytest.raises(ConfigError, match=pattern) as info:
        make_spec(grid).cases()
    assert info.value.key == key
    assert info.value.exit_code == 2


@pytest.mark.parametrize(
    "data, pattern",
    [
        ({"grid": {"ms": [1.0]}}, r"grid.ms: grid key must be TABLE.KEY"),
        ({"grid": {"robot.ms": []}}, r"grid.robot.ms: must be a non-empty list"),
        ({"grid": {"robot.ms": 3.0}}, r"grid.robot.ms: must be a non-empty list"),
        ({"grid": {"robot": {"ms": [1.0]}}}, r"grid.robot: grid keys must be quoted"),
        ({"cases": {}}, r"cases: unknown table"),
        ({"base": {"robot": {"l1": -1}}}, r"base: robot.l1: must be"),
        ({"base": {"robots": {}}}, r"base.robots: unknown key"),
        ({"base": {"config": "missing.toml"}}, r"base configuration file not found"),
    ],
)
def test_bad_spec(data, pattern):
    with pytest.raises(ConfigError, match=pattern):
        sw.spec_from_dict(data).cases()


def test_spec_error_is_reported_before_anything_runs(tmp_path, monkeypatch):
    spec = write_toml(tmp_path / "spec.toml", SPEC_TEXT.replace("[1.0, 1.2]", "[1.0, -1.2]"))

    def no_engine(*a, **k):
        raise AssertionError("the engine must not start")

    monkeypatch.setattr(sw, "dask_client", no_engine)
    monkeypatch.setattr(sw, "run_case", no_engine)
    out = tmp_path / "out"
    with pytest.raises(ConfigError, match=r"case 2 of 4 .*redundancy.sdot_max: must be"):
        sw.sweep(spec, out)
    with pytest.raises(ConfigError, match=r"--heatmap: 'robot.l1' is not a grid key"):
        sw.sweep(write_toml(tmp_path / "ok.toml", SPEC_TEXT), out, heatmap=["robot.l1", "robot.ms"])
    assert not out.exists()


def test_missing_dask_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(sw.SweepDependencyError, match=r"pip install 'rrr-pin\[sweep\]'"):
        with sw.dask_client(workers=1):
            pass


# ------------------------------------------------------------------ engine


def test_dask_sweep_equals_serial_cases(tmp_path, client):
    spec = sw.load_spec(write_toml(tmp_path / "spec.toml", SPEC_TEXT))
    cases = spec.cases()
    outcome = sw.run_sweep(spec, tmp_path / "out", client)
    assert (outcome.ran, outcome.skipped, outcome.failed) == (4, 0, 0)
    rows = read_rows(tmp_path / "out" / "sweep.csv")
    assert list(rows[0]) == [
        "case",
        "robot.ms",
        "redundancy.sdot_max",
        "status",
        *sw.METRIC_COLUMNS,
        "inputs_sha256",  # added after the metrics: the earlier columns stay in place
    ]
    assert rows == outcome.rows
    assert [r["case"] for r in rows] == [c.case_id for c in cases]
    for case, row in zip(cases, rows, strict=True):
        serial = sw.case_row(spec, case, sw.run_case(case.config).row)
        assert row["status"] == "ok"
        assert float(row["robot.ms"]) == case.values[0]
        # the same floats (round-trip text), except the wall time
        assert {k: v for k, v in row.items() if k != "wall_time_s"} == {
            k: v for k, v in serial.items() if k != "wall_time_s"
        }
        assert float(row["wall_time_s"]) > 0
    # more slider speed lowers (or keeps) the peak torques; the mass matters
    assert rows[0]["peak_tau1"] != rows[2]["peak_tau1"]


@given(n=st.integers(0, 2000), workers=st.integers(1, 64))
@settings(max_examples=300, deadline=None)
def test_default_chunks_cover_the_cases_large_first(n, workers):
    sizes = sw.default_chunks(n, workers)
    assert sum(sizes) == n
    assert all(1 <= k <= sw.MAX_CHUNK for k in sizes)
    assert all(k >= sw.MIN_CHUNK for k in sizes[:-1])  # only the last may be smaller
    assert sizes == sorted(sizes, reverse=True)  # large first, shrinking towards the end
    if n:
        assert sw.default_chunk_size(n, workers) == sizes[0]
        # at most a 1/(CHUNKS_PER_WORKER x workers) share of what is left, rounded up
        left = n
        for k in sizes:
            assert k <= max(sw.MIN_CHUNK, -(-left // (sw.CHUNKS_PER_WORKER * workers)))
            left -= k


def test_default_chunks_examples():
    # 200 cases on 2 workers: 32-case chunks first, 4-case chunks last
    assert sw.default_chunks(200, 2) == [32, 32, 32, 26, 20, 15, 11, 8, 6, 5, 4, 4, 4, 1]
    assert sw.default_chunks(3, 2) == [3]
    assert sw.default_chunks(0, 2) == []


@pytest.mark.parametrize("chunk", [1, 2, 5, None])
def test_chunking_does_not_change_the_rows(tmp_path, client, chunk):
    # 6 cases: chunks of 1, 2 (even), 5 (a remainder of 1) and the default
    spec = make_spec({"robot.ms": [1.5, 3.0], "redundancy.sdot_max": [1.0, 1.2, 1.4]})
    cases = spec.cases()
    plain = [sw.case_row(spec, c, sw.run_case(c.config).row) for c in cases]
    seen = []
    outcome = sw.run_sweep(
        spec,
        tmp_path,
        client,
        cases=cases,
        chunk_size=chunk,
        progress=lambda it, n: (seen.append(n), it)[1],
    )
    expected_tasks = len(sw.default_chunks(6, 2)) if chunk is None else -(-6 // chunk)
    assert seen == [expected_tasks]
    assert outcome.ran == 6 and outcome.failed == 0
    strip = [{k: v for k, v in r.items() if k != "wall_time_s"} for r in outcome.rows]
    assert strip == [{k: v for k, v in r.items() if k != "wall_time_s"} for r in plain]
    assert read_rows(tmp_path / "sweep.csv") == outcome.rows


@pytest.mark.parametrize("chunk", [0, -1, 2.0, True, "4"])
def test_bad_chunk_size(tmp_path, client, chunk):
    with pytest.raises(ConfigError, match=r"chunk_size: must be an integer >= 1"):
        sw.run_sweep(make_spec({"robot.ms": [1.5]}), tmp_path, client, chunk_size=chunk)


@pytest.mark.slow
def test_local_cluster_workers_are_single_threaded_processes():
    def probe():
        import os

        import dask

        return (
            os.getpid(),
            {k: os.environ.get(k) for k in sw.WORKER_ENV},
            dask.config.get("distributed.worker.profile.enabled"),
        )

    with sw.dask_client(workers=2) as c:
        info = c.scheduler_info()["workers"].values()
        assert [w["nthreads"] for w in info] == [1, 1]
        assert sw._n_workers(c) == 2
        pids = set()
        for pid, env, profile in c.gather(
            [c.submit(probe, pure=False, workers=[w]) for w in c.scheduler_info()["workers"]]
        ):
            pids.add(pid)
            assert env == dict(sw.WORKER_ENV)
            assert profile is False
        assert len(pids) == 2 and os.getpid() not in pids


def test_failing_cases_are_recorded_not_raised(tmp_path, client):
    spec = make_spec(
        {
            "trajectory.start": [[1.0, 0.4], [3.0, 3.0]],
            "redundancy.solver": ["daqp", "nosuchsolver"],
        }
    )
    outcome = sw.run_sweep(spec, tmp_path, client, save_runs=True)
    rows = read_rows(tmp_path / "sweep.csv")
    assert [r["status"] == "ok" for r in rows] == [True, False, False, False]
    assert outcome.failed == 3
    assert rows[0]["trajectory.start"] == "[1.0, 0.4]"
    assert rows[1]["status"].startswith("redundancy.solver: unknown QP solver 'nosuchsolver'")
    assert rows[2]["status"].startswith("t = 0 s, leg 1, pose (x=3 m, y=3 m")
    assert "outside the reach" in rows[2]["status"]
    assert all(r[c] == "" for r in rows[1:] for c in sw.METRIC_COLUMNS)
    # --save-runs: a run folder per successful case
    ok = rows[0]["case"]
    assert (tmp_path / "runs" / ok / "trajectory.csv").is_file()
    assert (tmp_path / "runs" / ok / "summary.json").is_file()
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == [ok]


def test_resume_skips_finished_cases(tmp_path, client, monkeypatch):
    spec = sw.load_spec(write_toml(tmp_path / "spec.toml", SPEC_TEXT))
    cases = spec.cases()
    sw.run_sweep(spec, tmp_path, client)
    path = tmp_path / "sweep.csv"
    rows = read_rows(path)
    # a distinctive finished row; a failed row; a missing row (as if killed)
    rows[0]["peak_tau1"] = "123.0"
    rows[1]["status"] = "SolverError: something"
    for c in sw.METRIC_COLUMNS:
        rows[1][c] = ""
    del rows[3]
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
    kept = dict(rows[0])

    log = tmp_path / "ran.txt"  # the task is pickled on its way to a worker: log to a file
    real = sw.run_case

    def counting(config, keep_run=False):
        with open(log, "a") as fh:
            fh.write(sw.case_hash(config) + "\n")
        return real(config, keep_run)

    monkeypatch.setattr(sw, "run_case", counting)
    outcome = sw.run_sweep(spec, tmp_path, client)
    assert sorted(log.read_text().split()) == sorted([cases[1].case_id, cases[3].case_id])
    assert (outcome.ran, outcome.skipped) == (2, 2)
    new = read_rows(path)
    assert [r["case"] for r in new] == [c.case_id for c in cases]
    assert new[0] == kept  # kept verbatim
    assert all(r["status"] == "ok" for r in new)


def test_existing_scheduler_is_used_and_left_running(tmp_path, client):
    spec = write_toml(tmp_path / "spec.toml", SPEC_TEXT.replace("[1.0, 1.2]", "[1.0]"))
    address = client.scheduler.address
    report = sw.sweep(spec, tmp_path / "out", scheduler=address)
    assert report.outcome.ran == 2 and report.outcome.failed == 0
    assert report.heatmap is None  # one axis with more than one value
    assert client.submit(abs, -3, pure=False).result() == 3  # the cluster still runs


# ------------------------------------------------------------------ heat map


def test_heatmap_axes_table_and_png(tmp_path, client):
    spec = make_spec(
        {
            "redundancy.lambda": [0.5],
            "robot.ms": [1.5, 3.0],
            "redundancy.solver": ["daqp", "nosuchsolver"],
            "redundancy.sdot_max": [1.0, 1.2],
        }
    )
    assert sw.heatmap_keys(spec) == ("robot.ms", "redundancy.solver")
    assert sw.heatmap_keys(spec, ["redundancy.sdot_max", "robot.ms"]) == (
        "redundancy.sdot_max",
        "robot.ms",
    )
    with pytest.raises(ConfigError, match="--heatmap"):
        sw.heatmap_keys(spec, ["robot.ms", "robot.ms"])
    assert sw.heatmap_keys(make_spec({"robot.ms": [1.5, 3.0]})) is None
    cases = spec.cases()
    outcome = sw.run_sweep(spec, tmp_path, client)
    keys = ("robot.ms", "redundancy.solver")
    table = sw.heatmap_table(spec, cases, outcome.rows, keys)
    assert table.shape == (2, 2)
    # column "nosuchsolver": every case failed; column "daqp": mean over sdot_max
    assert all(v != v for v in table[:, 1])
    for a, ms in enumerate((1.5, 3.0)):
        ratios = [
            sw.torque_ratio(r)
            for c, r in zip(cases, outcome.rows, strict=True)
            if c.values[1] == ms and c.values[2] == "daqp"
        ]
        assert len(ratios) == 2
        assert table[a, 0] == pytest.approx(sum(ratios) / 2)
        assert 0 < table[a, 0] < 3
    png = sw.write_heatmap(spec, cases, outcome.rows, tmp_path / "heatmap.png", keys)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_torque_ratio():
    row = {
        "status": "ok",
        "peak_tau1": "2.0",
        "peak_tau2": "6.0",
        "peak_tau3": "1.0",
        "peak_taubar1": "4.0",
        "peak_taubar2": "8.0",
        "peak_taubar3": "3.0",
    }
    assert sw.torque_ratio(row) == 0.75
    assert sw.torque_ratio({**row, "status": "failed"}) != sw.torque_ratio(row)


# ------------------------------------------------------------------ command line


def rrr_pin(*args: str, cwd=None) -> subprocess.CompletedProcess:
    exe = Path(sys.executable).with_name("rrr-pin")
    return subprocess.run([str(exe), *args], capture_output=True, text=True, cwd=cwd, timeout=300)


@pytest.mark.slow
def test_cli_end_to_end(tmp_path):
    spec = write_toml(tmp_path / "spec.toml", SPEC_TEXT.replace("[1.0, 1.2]", "[1.0]"))
    out = tmp_path / "out"
    r = rrr_pin(
        "sweep",
        str(spec),
        "--out",
        str(out),
        "--workers",
        "1",
        "--heatmap",
        "robot.ms,redundancy.sdot_max",
    )
    assert r.returncode == 0, r.stderr
    assert "2 cases: 2 run, 0 kept" in r.stdout
    rows = read_rows(out / "sweep.csv")
    assert [r_["robot.ms"] for r_ in rows] == ["1.5", "3.0"]
    assert all(r_["status"] == "ok" for r_ in rows)
    assert (out / "heatmap.png").is_file()
    # rerun: nothing to do
    r = rrr_pin("sweep", str(spec), "--out", str(out), "--workers", "1")
    assert r.returncode == 0, r.stderr
    assert "0 run, 2 kept" in r.stdout
    assert read_rows(out / "sweep.csv") == rows
    # a spec error: exit status 2, one line, nothing written
    bad = write_toml(tmp_path / "bad.toml", SPEC_TEXT.replace("robot.ms", "robot.mss"))
    r = rrr_pin("sweep", str(bad), "--out", str(tmp_path / "none"), "--workers", "1")
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0
    assert "case 1 of 4" in r.stderr and "robot.mss: unknown key" in r.stderr
    assert not (tmp_path / "none").exists()


# ------------------------------------------------------------------ trust: resume keys


def _line_motion_csv(path: Path, turn: float) -> Path:
    """A rest-to-rest line of 61 rows of 0.01 s with the platform turning by ``turn``
    [rad] (min-jerk in time): a motion file a case names."""
    lines = ["t,x,y,phi"]
    for k in range(61):
        u = k / 60
        sig = u**3 * (10 - 15 * u + 6 * u * u)
        lines.append(f"{k * 0.01!r},{1.0 - 0.06 * sig!r},{0.4 + 0.08 * sig!r},{turn * sig!r}")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def _motion_spec(tmp_path: Path) -> Path:
    a = _line_motion_csv(tmp_path / "a.csv", 0.3)
    b = _line_motion_csv(tmp_path / "b.csv", 0.3)
    return write_toml(
        tmp_path / "spec.toml",
        f'[grid]\n"trajectory.motion" = ["{a}", "{b}"]\n"robot.ms" = [1.5, 3.0]\n',
    )


@pytest.mark.slow
def test_resume_recomputes_the_cases_whose_motion_file_changed(tmp_path):
    """Case 1: a sweep, then the motion file it names edited under the same name, then
    the same command: the rows of that file's cases are recomputed, the others kept."""
    import hashlib

    spec_path = _motion_spec(tmp_path)
    out = tmp_path / "out"
    r = rrr_pin("sweep", str(spec_path), "--out", str(out), "--workers", "1")
    assert r.returncode == 0, r.stderr
    assert "4 cases: 4 run, 0 kept" in r.stdout
    first = read_rows(out / "sweep.csv")
    assert all(row["status"] == "ok" for row in first)

    _line_motion_csv(tmp_path / "b.csv", 0.6)  # same name, twice the turn
    r = rrr_pin("sweep", str(spec_path), "--out", str(out), "--workers", "1")
    assert r.returncode == 0, r.stderr
    assert "4 cases: 2 run, 2 kept" in r.stdout
    second = read_rows(out / "sweep.csv")
    cases = sw.load_spec(spec_path).cases()
    assert [row["case"] for row in second] == [c.case_id for c in cases]
    for case, before, after in zip(cases, first, second, strict=True):
        motion = case.config["trajectory"]["motion"]
        digest = hashlib.sha256(Path(motion).read_bytes()).hexdigest()
        # the key is the configuration and the bytes the run read, now b.csv's new bytes
        assert after["inputs_sha256"] == sw.inputs_key(case.config, {"trajectory.motion": digest})
        if motion.endswith("a.csv"):
            assert after == before  # kept verbatim
        else:
            assert after["inputs_sha256"] != before["inputs_sha256"]
            # recomputed from the new file: turning twice as far takes other torques
            assert after["peak_tau1"] != before["peak_tau1"]
    r = rrr_pin("sweep", str(spec_path), "--out", str(out), "--workers", "1")
    assert r.returncode == 0, r.stderr
    assert "4 cases: 0 run, 4 kept" in r.stdout
    assert read_rows(out / "sweep.csv") == second


@pytest.mark.slow
def test_rows_from_before_the_inputs_column(tmp_path, client):
    """A sweep.csv written before ``inputs_sha256`` existed: a row of a case that names
    no file is kept (its case id is its configuration's hash); one that names a file is
    recomputed (nothing says which bytes it came from)."""
    plain = make_spec({"robot.ms": [1.5, 3.0]})
    sw.run_sweep(plain, tmp_path / "plain", client)
    files = sw.load_spec(_motion_spec(tmp_path))
    sw.run_sweep(files, tmp_path / "files", client)
    for folder, spec, expected in (("plain", plain, (0, 2, 0)), ("files", files, (4, 0, 4))):
        path = tmp_path / folder / "sweep.csv"
        rows = read_rows(path)
        legacy = [{k: v for k, v in r.items() if k != "inputs_sha256"} for r in rows]
        with path.open("w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(legacy[0]), lineterminator="\n")
            w.writeheader()
            w.writerows(legacy)
        outcome = sw.run_sweep(spec, tmp_path / folder, client)
        assert (outcome.ran, outcome.skipped, outcome.changed) == expected
        again = read_rows(path)
        assert [r["inputs_sha256"] for r in again] == [r["inputs_sha256"] for r in rows]


# ------------------------------------------------------------------ trust: one writer


def test_a_locked_folder_is_refused_after_the_timeout(tmp_path, client):
    from rrr_pin.errors import OutputError
    from rrr_pin.results import folder_lock

    out = tmp_path / "out"
    out.mkdir()
    with folder_lock(out), pytest.raises(OutputError) as e:
        sw.run_sweep(make_spec({"robot.ms": [1.5]}), out, client, lock_timeout_s=0.2)
    assert e.value.exit_code == 7
    assert "another rrr-pin process has been writing" in str(e.value)
    assert os.listdir(out) == []


@pytest.mark.slow
def test_two_sweeps_into_one_folder_take_turns(tmp_path):
    """Case 2: two sweeps of different grids started at once into one --out: one runs,
    the other waits for the folder's lock, then resumes from the first one's table (it
    keeps the shared case); sweep.csv is one whole grid, never a mix."""
    text = SPEC_TEXT.replace('"redundancy.sdot_max" = [1.0, 1.2]\n', "")
    specs = {
        "a": write_toml(tmp_path / "a.toml", text),
        "b": write_toml(tmp_path / "b.toml", text.replace("[1.5, 3.0]", "[1.5, 4.5]")),
    }
    out = tmp_path / "out"
    exe = str(Path(sys.executable).with_name("rrr-pin"))
    procs = {
        k: spawn(
            [exe, "sweep", str(p), "--out", str(out), "--workers", "1"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for k, p in specs.items()
    }
    results = {}
    try:
        for k, proc in procs.items():
            results[k] = (*proc.communicate(timeout=300), proc.returncode)
    finally:
        for proc in procs.values():
            kill_group(proc)
    for _stdout, stderr, code in results.values():
        assert code == 0, stderr
    rows = read_rows(out / "sweep.csv")
    ids = {k: [c.case_id for c in sw.load_spec(p).cases()] for k, p in specs.items()}
    last = next(k for k, v in ids.items() if [r["case"] for r in rows] == v)
    first = "b" if last == "a" else "a"
    assert all(r["status"] == "ok" for r in rows)
    assert "2 cases: 2 run, 0 kept" in results[first][0]
    assert "2 cases: 1 run, 1 kept" in results[last][0]  # ms = 1.5: the other's row


# ------------------------------------------------------------------ trust: bounds


@pytest.mark.slow
def test_a_grid_past_the_case_bound_is_refused_before_any_case(tmp_path):
    """Case 11 (grid): 50 x 50 x 50 = 125,000 cases are counted, not built: exit 2."""
    values = ", ".join(f"{1.0 + k / 100!r}" for k in range(50))
    spec = write_toml(
        tmp_path / "big.toml",
        f'[grid]\n"robot.ms" = [{values}]\n"robot.me" = [{values}]\n'
        f'"redundancy.sdot_max" = [{values}]\n',
    )
    r = rrr_pin("sweep", str(spec), "--out", str(tmp_path / "out"), "--workers", "1")
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0
    assert "grid: 50 x 50 x 50 = 125,000 cases; at most 100,000" in r.stderr
    assert not (tmp_path / "out").exists()


def test_an_earlier_heat_map_never_stands_beside_this_sweep_s_rows(tmp_path, monkeypatch, client):
    """The earlier sweep's heatmap.png is gone before this sweep's first checkpoint of
    sweep.csv, and this sweep's own is written after its finished table."""
    import contextlib

    spec = write_toml(tmp_path / "s.toml", SPEC_TEXT)
    out = tmp_path / "out"
    out.mkdir()
    (out / sw.HEATMAP_NAME).write_bytes(b"an earlier grid's heat map")
    seen = {}
    real = sw._run_sweep_locked

    def checkpointing(*args, **kwargs):
        seen["heatmap_at_start"] = (out / sw.HEATMAP_NAME).exists()
        return real(*args, **kwargs)

    def drawn(spec_, cases, rows, path, keys):
        seen["table_rows_when_drawn"] = len(read_rows(out / "sweep.csv"))
        path.write_bytes(b"this grid's heat map")
        return path

    # the module's cluster (starting one is what dask_client adds)
    monkeypatch.setattr(sw, "dask_client", lambda *a, **k: contextlib.nullcontext(client))
    monkeypatch.setattr(sw, "_run_sweep_locked", checkpointing)
    monkeypatch.setattr(sw, "write_heatmap", drawn)
    report = sw.sweep(spec, out)
    assert seen == {"heatmap_at_start": False, "table_rows_when_drawn": 4}
    assert (out / sw.HEATMAP_NAME).read_bytes() == b"this grid's heat map"
    assert report.heatmap == out / sw.HEATMAP_NAME
