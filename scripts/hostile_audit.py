"""Audit of the issue "Every command as trustworthy as `run`": its 21 hostile cases, each
reproduced through the console script in a temporary folder.

Every case builds real inputs (TOML configurations, motion CSVs, DXF drawings written with
ezdxf), runs ``rrr-pin`` as a child process and checks the documented outcome. One line
per case: the verdict (``ok`` / ``FAIL``), the exit status(es) of the decisive
command(s), whether the refused command wrote anything (``wrote=no`` is what a refusal
must say), the child's wall time and peak memory (``os.wait4``'s ``ru_maxrss`` of that
child alone; the largest over a case's commands), and the first stderr line. Two cases
are races or faults a console call cannot make on its own: case 3 injects a new run with
a child Python process that patches ``rrr_pin.tracking_report.track`` (the installed package,
``rrr_pin.cli.main``), case 4 fills a real tmpfs (``mount -t tmpfs -o size=...``, root
only) and says which test covers it when mounting is not permitted.

Usage::

    python scripts/hostile_audit.py                 # every case
    python scripts/hostile_audit.py --cases 5,7,12  # some
    python scripts/hostile_audit.py --json          # one JSON object per case

Exit status 0 when every case holds, 1 otherwise. tests/test_hostile_audit.py runs it.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import dataclasses
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

REPO = Path(__file__).resolve().parent.parent
#: Longest one child may take before the audit kills it and reports it [s].
CHILD_TIMEOUT = 300.0
#: The run folders the track and validate cases use: the paper's square at this dt [s].
DT = 0.02
PLACEMENT = (0.9, 0.4)


@dataclasses.dataclass
class Child:
    """One console-script call: its arguments, exit status, output and resources."""

    args: List[str]
    code: int
    stdout: str
    stderr: str
    seconds: float
    maxrss_mb: float

    @property
    def first_err(self) -> str:
        lines = self.stderr.strip().splitlines()
        return lines[0] if lines else ""

    @property
    def one_line(self) -> bool:
        return len(self.stderr.strip().splitlines()) == 1 and "Traceback" not in self.stderr


@dataclasses.dataclass
class Outcome:
    """A case's verdict and the figures of its line."""

    number: int
    title: str
    ok: bool
    children: List[Child]
    wrote: Optional[bool] = None
    note: str = ""

    def codes(self) -> str:
        return ",".join(str(c.code) for c in self.children) or "-"

    def line(self) -> str:
        sec = max((c.seconds for c in self.children), default=0.0)
        mb = max((c.maxrss_mb for c in self.children), default=0.0)
        wrote = "-" if self.wrote is None else ("yes" if self.wrote else "no")
        first = next((c.first_err for c in reversed(self.children) if c.first_err), "")
        text = self.note or first
        return (
            f"{self.number:2d} {'ok  ' if self.ok else 'FAIL'} exit={self.codes():<9} "
            f"wrote={wrote:<3} t={sec:6.1f}s rss={mb:5.0f}MB  {self.title}: {text}"
        )

    def to_json(self) -> Dict[str, object]:
        return {
            "case": self.number,
            "title": self.title,
            "ok": self.ok,
            "codes": [c.code for c in self.children],
            "wrote": self.wrote,
            "seconds": [round(c.seconds, 3) for c in self.children],
            "maxrss_mb": [round(c.maxrss_mb, 1) for c in self.children],
            "stderr_first": [c.first_err for c in self.children],
            "note": self.note,
        }


class Audit:
    """Runs children and keeps every stderr line (case 19 greps them)."""

    def __init__(self, exe: Path, python: Path, root: Path):
        self.exe, self.python, self.root = exe, python, root
        self.stderr_lines: List[Tuple[int, str]] = []
        self.case = 0

    def _wait(self, proc: subprocess.Popen, timeout: float) -> Tuple[int, float]:
        """Exit status and peak RSS [MB] of one child, by wait4 (its own rusage)."""
        end = time.monotonic() + timeout
        while True:
            pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
            if pid:
                proc.returncode = os.waitstatus_to_exitcode(status)
                return proc.returncode, usage.ru_maxrss / 1024.0
            if time.monotonic() > end:
                proc.kill()
                _, status, usage = os.wait4(proc.pid, 0)
                proc.returncode = -9
                return -9, usage.ru_maxrss / 1024.0
            time.sleep(0.01)

    def spawn(self, args: Sequence[str], cwd: Path, python: bool = False) -> Tuple:
        """Start a child (``rrr-pin ARGS``, or ``python ARGS``); its output to files."""
        argv = [str(self.python if python else self.exe), *args]
        out = tempfile.TemporaryFile(mode="w+")
        err = tempfile.TemporaryFile(mode="w+")
        t0 = time.monotonic()
        proc = subprocess.Popen(argv, cwd=cwd, stdout=out, stderr=err, text=True)
        return proc, argv, out, err, t0

    def finish(self, started: Tuple, timeout: float = CHILD_TIMEOUT) -> Child:
        proc, argv, out, err, t0 = started
        code, rss = self._wait(proc, timeout)
        seconds = time.monotonic() - t0
        out.seek(0)
        err.seek(0)
        child = Child(argv[1:], code, out.read(), err.read(), seconds, rss)
        out.close()
        err.close()
        self.stderr_lines += [(self.case, line) for line in child.stderr.splitlines()]
        return child

    def call(self, *args: str, cwd: Path, python: bool = False, timeout=CHILD_TIMEOUT) -> Child:
        return self.finish(self.spawn(args, cwd, python), timeout)


def _tree(d: Path) -> Dict[str, Tuple[int, int]]:
    """Every file under d with (size, mtime_ns): what a command wrote shows as a change."""
    out = {}
    for p in d.rglob("*"):
        with contextlib.suppress(FileNotFoundError):
            st = p.lstat()
            out[str(p.relative_to(d))] = (st.st_size, st.st_mtime_ns)
    return out


def _wrote(before: Dict[str, Tuple[int, int]], d: Path) -> bool:
    return _tree(d) != before


def _write(path: Path, header: Sequence[str], rows) -> Path:
    with path.open("w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(header)
        w.writerows([[repr(float(v)) if not isinstance(v, str) else v for v in r] for r in rows])
    return path


def _line_motion(path: Path, turn: float, n: int = 61, dt: float = 0.01) -> Path:
    """A rest-to-rest min-jerk line of n rows, the platform turning by ``turn`` [rad]."""
    t = np.arange(n) * dt
    u = t / t[-1]
    sig = u**3 * (10 - 15 * u + 6 * u * u)
    return _write(
        path,
        ["t", "x", "y", "phi"],
        np.column_stack([t, 1 - 0.06 * sig, 0.4 + 0.08 * sig, turn * sig]),
    )


def _dxf(path: Path, build: Callable) -> Tuple[Path, object]:
    import ezdxf

    doc = ezdxf.new()
    doc.header["$INSUNITS"] = 4  # mm
    handle = build(doc.modelspace())
    doc.saveas(path)
    return path, handle


def _dxf_config(d: Path, drawing: Path, **keys) -> Path:
    lines = ['path = "dxf"', f'file = "{drawing.name}"', f"placement = {list(PLACEMENT)}"]
    lines += [f"{k} = {v!r}" for k, v in keys.items()]
    cfg = d / f"{drawing.stem}.toml"
    cfg.write_text("[trajectory]\n" + "\n".join(lines) + "\n")
    return cfg


def _xy(out: Path) -> np.ndarray:
    with (out / "trajectory.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    return np.array([[float(r["x"]), float(r["y"])] for r in rows])


def _refusal(c: Child, code: int, *texts: str) -> bool:
    return c.code == code and c.one_line and all(t in c.first_err for t in texts)


# ---------------------------------------------------------------------------------------
# the cases


def case1(a: Audit, d: Path) -> Outcome:
    ma, mb = _line_motion(d / "a.csv", 0.3), _line_motion(d / "b.csv", 0.3)
    spec = d / "spec.toml"
    spec.write_text(f'[grid]\n"trajectory.motion" = ["{ma}", "{mb}"]\n"robot.ms" = [1.5, 3.0]\n')
    args = ("sweep", str(spec), "--out", str(d / "out"), "--workers", "1")
    first = a.call(*args, cwd=d)
    _line_motion(mb, 0.6)  # edited under the same name
    second = a.call(*args, cwd=d)
    ok = first.code == 0 and second.code == 0 and "4 cases: 2 run, 2 kept" in second.stdout
    note = next((ln for ln in second.stdout.splitlines() if "cases:" in ln), second.first_err)
    return Outcome(
        1, "sweep resume after its motion file is edited", ok, [first, second], None, note
    )


def case2(a: Audit, d: Path) -> Outcome:
    base = '[base.trajectory]\ndt = 0.02\nside = 0.08\nramp_time = 0.1\n\n[grid]\n"robot.ms" = '
    specs = []
    for name, values in (("a", "[1.5, 3.0]"), ("b", "[1.5, 4.5]")):
        p = d / f"{name}.toml"
        p.write_text(base + values + "\n")
        specs.append(p)
    out = d / "out"
    started = [a.spawn(("sweep", str(p), "--out", str(out), "--workers", "1"), d) for p in specs]
    kids = [a.finish(s) for s in started]
    with (out / "sweep.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    ms = sorted(r["robot.ms"] for r in rows)
    whole = ms in (["1.5", "3.0"], ["1.5", "4.5"]) and all(r["status"] == "ok" for r in rows)
    ok = all(k.code == 0 for k in kids) and whole
    return Outcome(
        2, "two sweeps into one --out at once", ok, kids, None, f"sweep.csv robot.ms = {ms}"
    )


#: Child of case 3: track, with a new run written into the folder while it tracks.
RACE = """
import sys
from rrr_pin import tracking_report as tracking  # where track_run looks track up
from rrr_pin.cli import main
from rrr_pin.params import config_from_dict
from rrr_pin.results import write_run
from rrr_pin.run import CSV_COLUMNS, run
d = sys.argv[1]
other = run(config_from_dict({"trajectory": {"dt": 0.02}, "redundancy": {"lambda": 0.7}}))
real = tracking.track
def track_then_new_run(*a, **k):
    rep = real(*a, **k)
    write_run(d, other.columns, other.summary, CSV_COLUMNS)
    return rep
tracking.track = track_then_new_run
sys.exit(main(["track", d, "--tau-max", "9", "--substeps", "1", "--no-figure"]))
"""


def _run_folder(a: Audit, base: Path, d: Path, name: str = "run") -> Path:
    target = d / name
    shutil.copytree(base, target)
    return target


def case3(a: Audit, d: Path, base: Path) -> Outcome:
    run = _run_folder(a, base, d)
    c = a.call("-c", RACE, str(run), cwd=d, python=True)
    names = sorted(p.name for p in run.iterdir())
    lam = json.loads((run / "summary.json").read_text())["lambda"]
    ok = (
        _refusal(c, 7, "changed while it was read")
        and names == ["summary.json", "trajectory.csv"]
        and lam == 0.7
    )
    return Outcome(
        3,
        "track on a folder a new run replaces meanwhile",
        ok,
        [c],
        names != ["summary.json", "trajectory.csv"],
    )


def _tmpfs(path: Path, size: str) -> bool:
    path.mkdir()
    r = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
        capture_output=True,
        timeout=30,
    )
    return r.returncode == 0


def _umount(path: Path) -> None:
    subprocess.run(["umount", str(path)], capture_output=True, timeout=30)


def case4(a: Audit, d: Path, base: Path) -> Outcome:
    kids: List[Child] = []
    notes = []
    ok = True
    wrote = False
    disk = d / "disk"
    if _tmpfs(disk, "400k"):
        try:
            run = disk / "run"
            shutil.copytree(base, run)
            # fill what is left but ~60 kB: the tables fit, the figure does not
            free = shutil.disk_usage(disk).free
            (disk / "filler").write_bytes(b"\0" * max(free - 60_000, 0))
            before = _tree(disk)
            c = a.call("track", str(run), "--tau-max", "9", "--substeps", "1", cwd=d)
            kids.append(c)
            after = sorted(p.name for p in run.iterdir())
            wrote = wrote or _tree(disk) != before
            ok &= _refusal(c, 7, "No space left on device") and after == [
                "summary.json",
                "trajectory.csv",
            ]
            (disk / "filler").unlink()
            s_out = disk / "study"
            (disk / "filler").write_bytes(b"\0" * max(shutil.disk_usage(disk).free - 20_000, 0))
            before = _tree(disk)
            argv = ["study", "torque-limit", "--speeds", "0.2,0.2,0.1", "--tau-max", "10"]
            c = a.call(*argv, "--refine", "0", "--out", str(s_out), cwd=d)
            kids.append(c)
            wrote = wrote or _tree(disk) != before
            ok &= c.code == 7 and c.one_line and not s_out.exists()
            notes.append("tmpfs full: track 7, study 7, earlier sets kept")
        finally:
            _umount(disk)
    else:
        names = [
            "tests/test_track_guarantees.py::test_a_fault_halfway_keeps_the_earlier_set",
            "tests/test_study_outputs.py::test_the_command_on_a_full_disk_keeps_the_earlier_set",
        ]
        found = [n for n in names if n.split("::")[1] in (REPO / n.split("::")[0]).read_text()]
        ok &= found == names
        notes.append("tmpfs not mountable: covered by " + ", ".join(names))
    # --no-figure after a figured call: the old PNG goes with the old set
    run = _run_folder(a, base, d, "run2")
    first = a.call("track", str(run), "--tau-max", "9", "--substeps", "1", cwd=d)
    second = a.call("track", str(run), "--tau-max", "12", "--substeps", "1", "--no-figure", cwd=d)
    kids += [first, second]
    ok &= first.code == 0 and second.code == 0 and not (run / "tracking.png").exists()
    notes.append(f"--no-figure leaves tracking.png: {(run / 'tracking.png').exists()}")
    return Outcome(4, "full disk; --no-figure and an old PNG", ok, kids, wrote, "; ".join(notes))


def _half_circles(msp):
    msp.add_arc((0, 0), 30, 0, 180)
    msp.add_arc((0, -3.0), 30, 180, 360)


def case5(a: Audit, d: Path) -> Outcome:
    drawing, _ = _dxf(d / "halves.dxf", _half_circles)
    speed, dt = 0.1, 0.005
    cfg = _dxf_config(d, drawing, join_tolerance=0.005, corner_radius=0.004, speed=speed, dt=dt)
    c = a.call("run", "--config", str(cfg), "--out", str(d / "out"), "--no-figures", cwd=d)
    note = ""
    ok = c.code == 0
    if ok:
        step = float(np.max(np.linalg.norm(np.diff(_xy(d / "out"), axis=0), axis=1)))
        # consecutive rows at most speed * dt apart (1e-9 m: round-off and joins <= 1 um)
        ok = step <= speed * dt + 1e-9
        note = f"largest step between rows {step * 1e3:.4f} mm (<= speed dt = 0.5 mm)"
    return Outcome(5, "DXF half circles with 3 mm gaps, join_tolerance 0.005", ok, [c], None, note)


def _rectangle(bulge: float):
    def build(msp):
        pts = [(0, 0, bulge), (50, 0, 0), (50, 30, 0), (0, 30, 0)]
        msp.add_lwpolyline(pts, format="xyb", close=True)

    return build


def _first_edge_offset(out: Path) -> Tuple[int, float]:
    xy = _xy(out)
    stop = int(np.argmax(xy[:, 0] >= PLACEMENT[0] + 0.05 - 0.004))
    return stop, float(np.max(np.abs(xy[:stop, 1] - PLACEMENT[1])))


def case6(a: Audit, d: Path) -> Outcome:
    drawing, _ = _dxf(d / "bulge.dxf", _rectangle(1e-15))
    cfg = _dxf_config(d, drawing, corner_radius=0.004)
    c = a.call("run", "--config", str(cfg), "--out", str(d / "out"), "--no-figures", cwd=d)
    ok, note = c.code == 0, ""
    if ok:
        rows, off = _first_edge_offset(d / "out")
        ok = rows > 10 and off <= 1e-12  # the drawn chord, to round-off
        note = f"first edge: {rows} rows, {off:.2e} m off the chord"
    return Outcome(6, "LWPOLYLINE edge with bulge 1e-15", ok, [c], None, note)


def case7(a: Audit, d: Path) -> Outcome:
    motion = _line_motion(d / "short.csv", 0.3, n=41)  # 0.4 s
    cfg = d / "c.toml"
    cfg.write_text(f'[trajectory]\nmotion = "{motion.name}"\ndt = 1.0\n')
    before = _tree(d)
    c = a.call("run", "--config", str(cfg), "--out", str(d / "out"), "--no-figures", cwd=d)
    ok = _refusal(c, 2, "trajectory.dt", "coarser than the motion file's rows")
    return Outcome(7, "0.4 s motion file at trajectory.dt = 1.0", ok, [c], _wrote(before, d))


SINGULAR_PASS = ((0.65, 0.9, 0.87), (1.15, 0.9, 0.87))


def case8(a: Audit, d: Path) -> Outcome:
    p = _write(
        d / "pass.csv", ["t", "x", "y", "phi"], [[0.0, *SINGULAR_PASS[0]], [0.4, *SINGULAR_PASS[1]]]
    )
    before = _tree(d)
    c = a.call("run", "--motion", str(p), "--out", str(d / "out"), "--no-figures", cwd=d)
    ok = _refusal(c, 3, str(p), "between rows 1 and 2", "crosses a parallel singularity")
    return Outcome(8, "singularity crossed twice between two rows", ok, [c], _wrote(before, d))


def _quarter_circle(n: int = 121, duration: float = 1.2) -> np.ndarray:
    t = np.linspace(0.0, duration, n)
    u = t / duration
    sig = u**3 * (10 - 15 * u + 6 * u * u)
    ds = (30 * u**2 - 60 * u**3 + 30 * u**4) / duration
    dds = (60 * u - 180 * u**2 + 120 * u**3) / duration**2
    ang, w, al = 0.5 * math.pi * sig, 0.5 * math.pi * ds, 0.5 * math.pi * dds
    x, y = 0.92 + 0.08 * np.cos(ang), 0.4 + 0.08 * np.sin(ang)
    xd, yd = -0.08 * np.sin(ang) * w, 0.08 * np.cos(ang) * w
    xdd = -0.08 * (np.cos(ang) * w**2 + np.sin(ang) * al)
    ydd = 0.08 * (-np.sin(ang) * w**2 + np.cos(ang) * al)
    return np.column_stack([t, x, y, 0.4 * sig, xd, yd, 0.4 * ds, xdd, ydd, 0.4 * dds])


def case9(a: Audit, d: Path) -> Outcome:
    q = _quarter_circle()
    q[:, [4, 5, 7, 8]] *= 1e3  # mm/s, mm/s^2
    head = ["t", "x", "y", "phi", "xd", "yd", "phid", "xdd", "ydd", "phidd"]
    p = _write(d / "mm.csv", head, q)
    before = _tree(d)
    c = a.call("run", "--motion", str(p), "--out", str(d / "out"), "--no-figures", cwd=d)
    ok = _refusal(c, 6, str(p), "row ", "column 'xd'", "is it in m/s?")
    return Outcome(9, "derivative columns in mm/s", ok, [c], _wrote(before, d))


def case10(a: Audit, d: Path) -> Outcome:
    duration = 0.4
    t = np.linspace(0.0, duration, 41)
    u = t / duration
    z = np.zeros_like(t)
    rows = np.column_stack(
        [
            t,
            1 - 0.05 * (2 * u - u**2),
            0.4 + z,
            z,
            -0.05 * (2 - 2 * u) / duration,
            np.full_like(t, 0.1 / duration**2),
        ]
    )
    p = _write(d / "e.csv", ["t", "x", "y", "phi", "xd", "xdd"], rows)
    r = a.call("run", "--motion", str(p), "--out", str(d / "run"), "--no-figures", cwd=d)
    v = a.call("validate", str(d / "run"), "--engine", "pinocchio", cwd=d)
    note = " | ".join(v.stdout.strip().splitlines()[:2]) or v.first_err
    return Outcome(
        10,
        "motion ending at rest with an acceleration: run, validate",
        r.code == 0 and v.code == 0,
        [r, v],
        None,
        note.strip(),
    )


def _zigzag(msp):
    pts = [((i % 2) * 1e6, i * 1e3) for i in range(1001)]  # 1,000 km in a 1 km square
    msp.add_lwpolyline(pts)


def case11(a: Audit, d: Path) -> Outcome:
    drawing, _ = _dxf(d / "long.dxf", _zigzag)
    cfg = _dxf_config(d, drawing, corner_radius=0.004)
    before = _tree(d)
    kids = [a.call("run", "--config", str(cfg), "--out", str(d / "out"), "--no-figures", cwd=d)]
    ok = _refusal(kids[0], 2, "trajectory.dt", "at most 1,000,000 rows")
    for args, text in (
        (["--speeds", "0.1,0.2,1e-12"], "at most 10,000"),
        (["--tau-max", "1:1e6:1e-6"], "at most 10,000"),
        (["--refine", "100000000"], "--refine: 100000000 is out of range"),
    ):
        c = a.call("study", "torque-limit", *args, "--out", str(d / "study"), cwd=d)
        kids.append(c)
        ok &= _refusal(c, 2, text)
    ok &= all(k.seconds < 30 for k in kids)  # "within seconds": a bound, not a benchmark
    return Outcome(
        11, "1,000 km DXF; --speeds/--tau-max/--refine too many", ok, kids, _wrote(before, d)
    )


def case12(a: Audit, d: Path) -> Outcome:
    big = d / "big.csv"
    with big.open("w") as fh:
        fh.write("t,x,y,phi\n")
        for k0 in range(0, 1_200_000, 10_000):  # in chunks: the audit's own memory stays
            # small (a child's peak RSS counts its parent's pages before exec)
            fh.write("".join(f"{k * 1e-4!r},1.0,0.4,0.0\n" for k in range(k0, k0 + 10_000)))
    before = _tree(d)
    c = a.call("run", "--motion", str(big), "--out", str(d / "out"), "--no-figures", cwd=d)
    ok = (
        _refusal(c, 6, str(big), "more than 1,000,000 data rows")
        and c.seconds < 15
        and c.maxrss_mb < 500
    )
    return Outcome(12, "1.2-million-row motion file", ok, [c], _wrote(before, d))


def case13(a: Audit, d: Path, base: Path) -> Outcome:
    run = _run_folder(a, base, d)
    before = _tree(d)
    kids = [
        a.call("track", str(run), "--tau-max", "9", "--substeps", "1", "--kp", kp, cwd=d)
        for kp in ("1e8", "1e300")
    ]
    ok = _refusal(kids[0], 2, "--kp: 1e+08 1/s^2") and _refusal(kids[1], 2, "--kp: 1e+300 1/s^2")
    return Outcome(13, "track --kp 1e8 / 1e300", ok, kids, _wrote(before, d))


def case14(a: Audit, d: Path) -> Outcome:
    kids, ok, wrote = [], True, False
    for value, shown in ((1e300, "1e+300"), (1e20, "1e+20")):

        def build(msp, value=value):
            msp.add_line((0, 0), (50, 0))
            return msp.add_line((50, 0), (50, value)).dxf.handle

        drawing, handle = _dxf(d / f"far{shown}.dxf", build)
        cfg = _dxf_config(d, drawing, corner_radius=0.004)
        before = _tree(d)
        c = a.call("run", "--config", str(cfg), "--out", str(d / "out"), "--no-figures", cwd=d)
        wrote = wrote or _wrote(before, d)
        kids.append(c)
        ok &= _refusal(c, 6, str(drawing), f"LINE #{handle}: coordinate {shown} mm is out of range")
    # 1e-300 mm: a number like any other; a line that short is absorbed, a drawing of
    # nothing else is empty, naming it (the DXF helper's decision)
    drawing, handle = _dxf(d / "tiny.dxf", lambda m: m.add_line((0, 0), (1e-300, 0)).dxf.handle)
    cfg = _dxf_config(d, drawing)
    before = _tree(d)
    c = a.call("run", "--config", str(cfg), "--out", str(d / "out"), "--no-figures", cwd=d)
    wrote = wrote or _wrote(before, d)
    kids.append(c)
    ok &= _refusal(c, 6, str(drawing), "the drawing is empty", f"LINE #{handle}")
    return Outcome(14, "DXF coordinates 1e300, 1e20, 1e-300 mm", ok, kids, wrote)


def case15(a: Audit, d: Path) -> Outcome:
    def tiny_line(msp):
        msp.add_line((0, 0), (50, 0))
        msp.add_line((50, 0), (50.0005, 0))  # 0.5 um, under the 1 um join tolerance
        msp.add_line((50.0005, 0), (50.0005, 40))

    drawing, _ = _dxf(d / "tiny_line.dxf", tiny_line)
    cfg = _dxf_config(d, drawing, corner_radius=0.004)
    c1 = a.call("run", "--config", str(cfg), "--out", str(d / "out1"), "--no-figures", cwd=d)
    ok = c1.code == 0 and len(_xy(d / "out1")) > 100 if c1.code == 0 else False
    drawing, _ = _dxf(d / "tiny_bulge.dxf", _rectangle(1e-9))
    cfg = _dxf_config(d, drawing, corner_radius=0.004)
    c2 = a.call("run", "--config", str(cfg), "--out", str(d / "out2"), "--no-figures", cwd=d)
    note = ""
    if c2.code == 0:
        rows, off = _first_edge_offset(d / "out2")
        ok &= off <= 1e-12
        note = f"0.5 um line absorbed (run ok); bulge 1e-9 edge {off:.2e} m off the chord"
    else:
        ok = False
    return Outcome(15, "0.5 um LINE under join_tolerance; tiny bulge", ok, [c1, c2], None, note)


def case16(a: Audit, d: Path) -> Outcome:
    argv = ["study", "torque-limit", "--speeds", "1.3,1.4,0.1", "--tau-max", "10", "--refine", "0"]
    c = a.call(*argv, "--out", str(d / "s"), cwd=d)
    ok = c.code == 10 and c.one_line
    return Outcome(16, "study torque-limit where every case fails", ok, [c], None)


def case17(a: Audit, d: Path) -> Outcome:
    cfg = d / "bare.toml"
    cfg.write_text(f"[robot]\nms = 0.0\n[trajectory]\ndt = {DT}\n")
    run = d / "bare"
    r = a.call("run", "--config", str(cfg), "--out", str(run), "--no-figures", cwd=d)
    before = _tree(d)
    v = a.call("validate", str(run), "--engine", "pinocchio", cwd=d)
    ok = r.code == 0 and _refusal(v, 2, "robot.ms", "ms = 0.0 kg")
    return Outcome(17, "validate on an ms = 0 run", ok, [r, v], _wrote(before, d))


def case18(a: Audit, d: Path, base: Path) -> Outcome:
    run = _run_folder(a, base, d)
    before = _tree(d)
    kids = [
        a.call("track", "", "--tau-max", "3", cwd=run),
        a.call("track", str(run), "--tau-max", "3", "--config", "", cwd=run),
        a.call("study", "torque-limit", "--out", "", cwd=run),
    ]
    ok = all(_refusal(k, 2, "must not be empty") for k in kids)
    return Outcome(
        18, "track '' / track RUN --config '' / study --out ''", ok, kids, _wrote(before, d)
    )


def case19(a: Audit, d: Path) -> Outcome:
    bad = [(n, ln) for n, ln in a.stderr_lines if "np." in ln or "float64" in ln]
    cases = sorted({n for n, _ in a.stderr_lines})
    note = f"{len(a.stderr_lines)} stderr lines of cases {cases} grepped"
    if bad:
        note = f"case {bad[0][0]}: {bad[0][1]}"
    return Outcome(19, "no np.float64(...) in any message", not bad, [], None, note)


def case20(a: Audit, d: Path) -> Outcome:
    rows = [
        [str(v) for v in r]
        for r in np.column_stack(
            [np.arange(41) * 0.01, np.full(41, 1.0), np.full(41, 0.4), np.zeros(41)]
        ).tolist()
    ]
    rows[2][1] = "1_000"
    p = d / "cell.csv"
    with p.open("w", newline="") as fh:
        csv.writer(fh, lineterminator="\n").writerows([["t", "x", "y", "phi"], *rows])
    before = _tree(d)
    c1 = a.call("run", "--motion", str(p), "--out", str(d / "out"), "--no-figures", cwd=d)
    ok = _refusal(c1, 6, f"{p}, row 3, column 'x': not a number: '1_000'")
    wrote = _wrote(before, d)
    # sweep.csv: a resume reads the earlier file's cells with the same parser
    spec = d / "spec.toml"
    spec.write_text(
        "[base.trajectory]\ndt = 0.02\nside = 0.08\nramp_time = 0.1\n\n"
        '[grid]\n"robot.ms" = [1.5, 3.0]\n'
    )
    s1 = a.call("sweep", str(spec), "--out", str(d / "sw"), "--workers", "1", cwd=d)
    table = d / "sw" / "sweep.csv"
    kids = [c1, s1]
    if s1.code == 0:
        lines = table.read_text().splitlines()
        col = lines[0].split(",").index("rms_tau2")
        cells = lines[2].split(",")
        cells[col] = "1_000"
        lines[2] = ",".join(cells)
        table.write_text("\n".join(lines) + "\n")
        before = _tree(d)
        s2 = a.call("sweep", str(spec), "--out", str(d / "sw"), "--workers", "1", cwd=d)
        kids.append(s2)
        ok &= _refusal(s2, 6, f"{table}, row 2, column 'rms_tau2': not a number: '1_000'")
        wrote = wrote or _wrote(before, d)
    else:
        ok = False
    return Outcome(20, "a cell 1_000 (motion file; earlier sweep.csv)", ok, kids, wrote)


def case21(a: Audit, d: Path) -> Outcome:
    motion = d / "m.csv"
    shutil.copy(REPO / "examples" / "turning_motion.csv", motion)
    run = d / "run"
    r = a.call("run", "--motion", str(motion), "--out", str(run), "--no-figures", cwd=d)
    with motion.open() as fh:
        rows = list(csv.reader(fh))
    rows[5][1] = repr(float(rows[5][1]) + 1e-4)  # one coordinate moved by 0.1 mm
    with motion.open("w", newline="") as fh:
        csv.writer(fh, lineterminator="\n").writerows(rows)
    before = _tree(d)
    v = a.call("validate", str(run), "--engine", "pinocchio", cwd=d)
    t = a.call("track", str(run), "--tau-max", "50", "--substeps", "1", "--no-figure", cwd=d)
    text = "the motion file changed since the run"
    ok = r.code == 0 and _refusal(v, 6, str(motion), text) and _refusal(t, 6, str(motion), text)
    return Outcome(
        21, "validate and track after the motion file changed", ok, [r, v, t], _wrote(before, d)
    )


def item1(a: Audit, d: Path) -> Outcome:
    """Not one of the 21: the run's row bound counts the rows after the motion (a motion
    file of 999,999 rows, ramp - cruise - ramp, whose run would have 1,999,959 rows)."""
    n, dt, ramp = 999_999, 1e-3, 0.02
    t = np.arange(n) * dt

    def smooth(x):
        x = np.clip(x, 0.0, 1.0)
        return x**3 * (10 - 15 * x + 6 * x * x)

    v = (0.05 / t[-1]) * np.minimum(smooth(t / ramp), smooth((t[-1] - t) / ramp))
    x = 1.0 - np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * dt)])
    phase = np.where((t < ramp) | (t > t[-1] - ramp), "ramp", "cruise")
    p = d / "long.csv"
    with p.open("w") as fh:
        fh.write("t,x,y,phi,phase\n")
        fh.writelines(
            f"{float(a_)!r},{float(b)!r},0.4,0.3,{c}\n"
            for a_, b, c in zip(t, x, phase, strict=True)
        )
    before = _tree(d)
    c = a.call("run", "--motion", str(p), "--out", str(d / "out"), "--no-figures", cwd=d)
    ok = _refusal(c, 6, str(p), "the run could have 1,999,959 rows", "at most 1,000,000 rows")
    return Outcome(
        0, "item 1: 999,999-row motion whose returns double its rows", ok, [c], _wrote(before, d)
    )


CASES: Dict[int, Callable] = {
    1: case1, 2: case2, 3: case3, 4: case4, 5: case5, 6: case6, 7: case7, 8: case8,
    9: case9, 10: case10, 11: case11, 12: case12, 13: case13, 14: case14, 15: case15,
    16: case16, 17: case17, 18: case18, 20: case20, 21: case21, 19: case19,
}  # fmt: skip
#: The cases that track or validate a prepared run folder (made once).
NEEDS_RUN = {3, 4, 13, 18}


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--exe", type=Path, default=Path(sys.executable).with_name("rrr-pin"))
    parser.add_argument("--cases", default="", help="comma-separated case numbers (default all)")
    parser.add_argument(
        "--item1", action="store_true", help="also the 999,999-row motion (~30 s, ~1 GB)"
    )
    parser.add_argument("--json", action="store_true", help="one JSON object per case")
    args = parser.parse_args(argv)
    wanted = [int(c) for c in args.cases.split(",") if c.strip()] or list(CASES)
    order = [n for n in CASES if n in wanted]
    failed = 0
    with tempfile.TemporaryDirectory(prefix="rrr_pin_audit_") as tmp:
        root = Path(tmp)
        audit = Audit(args.exe, Path(sys.executable), root)
        base = None
        if NEEDS_RUN & set(order):
            cfg = root / "base.toml"
            cfg.write_text(f"[trajectory]\ndt = {DT}\n")
            base = root / "base_run"
            c = audit.call(
                "run", "--config", str(cfg), "--out", str(base), "--no-figures", cwd=root
            )
            if c.code != 0:
                print(f"cannot make the run folder the cases use: {c.first_err}", file=sys.stderr)
                return 1
        jobs = [(n, CASES[n]) for n in order] + ([(0, item1)] if args.item1 else [])
        for n, fn in jobs:
            d = root / f"case{n:02d}"
            d.mkdir()
            audit.case = n
            try:
                out = fn(audit, d, base) if n in NEEDS_RUN else fn(audit, d)
            except Exception as e:  # a case that cannot even be set up is a failure
                out = Outcome(
                    n, fn.__name__, False, [], None, f"audit error: {type(e).__name__}: {e}"
                )
            if out.wrote:  # every case whose `wrote` is measured is a refusal
                out.ok = False
            failed += 0 if out.ok else 1
            print(json.dumps(out.to_json()) if args.json else out.line(), flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
