"""Result folders a user can trust: whole-folder swaps, locks, signals, races, kills.

In-process tests call :func:`rrr_pin.results.write_run` directly; the signal, race and
kill tests run the console script as a user would (subprocesses, each bounded by a
timeout). Race windows are made repeatable by slowing the rename system calls with
``strace -e inject=...:delay_enter=`` (skipped where strace is not installed).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from children import default_signals, handles, read_all

from rrr_pin import atomic_files, results
from rrr_pin.errors import OutputError
from rrr_pin.results import is_result_file, output_target, write_run

EXE = str(Path(sys.executable).with_name("rrr-pin"))


def _working_strace():
    """strace's path if it can trace here (installed, ptrace allowed), else None."""
    exe = shutil.which("strace")
    if exe is None:
        return None
    try:
        ok = (
            subprocess.run(
                [exe, "-f", "-qq", "-o", os.devnull, "true"], timeout=30, capture_output=True
            ).returncode
            == 0
        )
    except (OSError, subprocess.TimeoutExpired):
        ok = False
    return exe if ok else None


STRACE = _working_strace()
needs_strace = pytest.mark.skipif(
    STRACE is None, reason="strace not installed or ptrace not allowed"
)
#: Longest any one console-script call may take here (a run with figures takes ~3 s on
#: the 2-core test machine; the bound only keeps a hung call from hanging the suite).
TIMEOUT = 180
FIGURES = ["fig2_position.png", "fig3_speed.png", "fig4_torques.png", "fig5_sliders.png"]
RUN_FILES = sorted(FIGURES + ["summary.json", "trajectory.csv"])


def rrr_pin(*args: str, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([EXE, *args], capture_output=True, text=True, timeout=TIMEOUT, **kw)


def popen(
    *args: str, strace_delay_us: int = 0, syscalls: str = "renameat2", **kw
) -> subprocess.Popen:
    """Start the console script, optionally under strace delaying ``syscalls``."""
    cmd = [EXE, *args]
    if strace_delay_us:
        cmd = [
            STRACE,
            "-f",
            "-qq",
            "-o",
            os.devnull,
            "-e",
            f"trace={syscalls}",
            "-e",
            f"inject={syscalls}:delay_enter={strace_delay_us}",
            *cmd,
        ]
    return subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # a job started in the background by a non-interactive shell inherits SIGINT
        # ignored (and Python keeps it so); a user's terminal delivers it
        preexec_fn=default_signals,
        **kw,
    )


def rrr_pin_pid(proc: subprocess.Popen) -> int:
    """PID of the rrr-pin process itself (the strace child when run under strace)."""
    if Path(proc.args[0]).name != "strace":
        return proc.pid
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:  # strace also forks short-lived probe children
        for task in Path(f"/proc/{proc.pid}/task").iterdir():
            for kid in (task / "children").read_text().split():
                try:
                    argv = Path(f"/proc/{kid}/cmdline").read_bytes().split(b"\0")
                except OSError:
                    continue
                if (
                    argv
                    and Path(argv[0].decode()).name != "strace"
                    and any(a.endswith(b"rrr-pin") for a in argv)
                ):
                    return int(kid)
        time.sleep(0.01)
    raise AssertionError("strace started no rrr-pin child")


def wait_for(cond, timeout=TIMEOUT, what="condition"):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        got = cond()
        if got:
            return got
        time.sleep(0.005)
    raise AssertionError(f"timed out waiting for {what}")


def temp_folders(parent: Path, name: str):
    return sorted(p.name for p in parent.iterdir() if p.name.startswith(f".{name}.rrr-pin-"))


def complete_temp(parent: Path, name: str, files):
    """A build folder of D holding every file of ``files`` (so the swap is next)."""
    for n in temp_folders(parent, name):
        try:
            if set(files) <= set(os.listdir(parent / n)):
                return parent / n
        except FileNotFoundError:
            pass
    return None


def lam_of(folder: Path) -> float:
    return json.loads((folder / "summary.json").read_text())["lambda"]


def tiny_columns(value: float):
    cols = {"t": np.array([0.0, 0.1]), "x": np.array([value, value])}
    return cols, {"value": value}, ["t", "x"]


def fake_figures(names=("fig2_position.png",), fail: bool = False):
    def figures(folder: Path):
        for n in names:
            (folder / n).write_bytes(b"png")
        if fail:
            raise RuntimeError("drawing failed")
        return [folder / n for n in names]

    return figures


# ------------------------------------------------------------------ in-process


def test_new_folder_holds_only_the_result(tmp_path):
    d = tmp_path / "a" / "b" / "D"
    written = write_run(d, *tiny_columns(1.0), figures=fake_figures())
    assert sorted(p.name for p in written) == [
        "fig2_position.png",
        "summary.json",
        "trajectory.csv",
    ]
    assert sorted(os.listdir(d)) == ["fig2_position.png", "summary.json", "trajectory.csv"]
    assert temp_folders(d.parent, "D") == []
    # the usual folder mode, not mkdtemp's 0o700
    umask = os.umask(0)
    os.umask(umask)
    assert (d.stat().st_mode & 0o777) == (0o777 & ~umask)


def test_rewrite_replaces_the_whole_result_and_keeps_foreign_entries(tmp_path):
    """Case 5: --no-figures into an existing D drops the old figures and validation.json;
    a user's own files and folders in D stay."""
    d = tmp_path / "D"
    write_run(d, *tiny_columns(1.0), figures=fake_figures(("fig2_position.png", "fig9_extra.png")))
    (d / "validation.json").write_text('{"passed": true}')
    (d / ".validation.json.123.0123456789ab.tmp").write_text("partial")
    (d / "notes.txt").write_text("mine")
    (d / "global_peak").mkdir()
    (d / "global_peak" / "trajectory.csv").write_text("nested result, kept")
    write_run(d, *tiny_columns(2.0))
    assert sorted(os.listdir(d)) == ["global_peak", "notes.txt", "summary.json", "trajectory.csv"]
    assert json.loads((d / "summary.json").read_text()) == {"value": 2.0}
    assert (d / "notes.txt").read_text() == "mine"
    assert (d / "global_peak" / "trajectory.csv").read_text() == "nested result, kept"
    assert temp_folders(tmp_path, "D") == []


def test_failure_while_building_leaves_the_old_result(tmp_path):
    d = tmp_path / "D"
    write_run(d, *tiny_columns(1.0), figures=fake_figures())
    (d / "notes.txt").write_text("mine")
    before = {n: (d / n).read_bytes() for n in os.listdir(d)}
    with pytest.raises(RuntimeError, match="drawing failed"):  # also a new kind of file
        write_run(d, *tiny_columns(2.0), figures=fake_figures(("plan.json",), fail=True))
    assert {n: (d / n).read_bytes() for n in os.listdir(d)} == before
    assert temp_folders(tmp_path, "D") == []
    # a failed first write leaves nothing, not even the parents it created
    e = tmp_path / "new" / "E"
    with pytest.raises(RuntimeError):
        write_run(e, *tiny_columns(2.0), figures=fake_figures(fail=True))
    assert not (tmp_path / "new").exists()


def test_stale_build_folder_of_a_killed_run_is_removed_and_user_files_rescued(tmp_path):
    d = tmp_path / "D"
    write_run(d, *tiny_columns(1.0))
    stale = tmp_path / ".D.rrr-pin-deadbeef"
    stale.mkdir()
    (stale / "trajectory.csv").write_text("half")
    (stale / "fig3_speed.png").write_text("half")
    (stale / "notes.txt").write_text("carried over by the killed run")
    other = tmp_path / ".E.rrr-pin-deadbeef"  # another folder's: not ours to touch
    other.mkdir()
    write_run(d, *tiny_columns(2.0))
    assert not stale.exists() and other.exists()
    assert (d / "notes.txt").read_text() == "carried over by the killed run"
    assert sorted(os.listdir(d)) == ["notes.txt", "summary.json", "trajectory.csv"]


def test_fallback_without_renameat2(tmp_path, monkeypatch):
    """Where renameat2 is missing (old libc or kernel, some filesystems) two renames are
    used; the result is the same."""
    monkeypatch.setattr(atomic_files, "_libc_renameat2", lambda: None)
    d = tmp_path / "D"
    write_run(d, *tiny_columns(1.0), figures=fake_figures())
    (d / "notes.txt").write_text("mine")
    write_run(d, *tiny_columns(2.0))
    assert sorted(os.listdir(d)) == ["notes.txt", "summary.json", "trajectory.csv"]
    assert json.loads((d / "summary.json").read_text()) == {"value": 2.0}
    assert temp_folders(tmp_path, "D") == []


def test_renameat2_exchange_is_used_here(tmp_path):
    """The machine's libc has renameat2 and the filesystem RENAME_EXCHANGE (else the
    tests above only covered the fallback)."""
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    (a / "x").write_text("a")
    (b / "x").write_text("b")
    if atomic_files._libc_renameat2() is None:
        pytest.skip("libc without renameat2")
    assert atomic_files._renameat2(a, b, atomic_files._RENAME_EXCHANGE)
    assert (a / "x").read_text() == "b" and (b / "x").read_text() == "a"


def _set_files(folder: Path, names, text="new"):
    for n in names:
        (folder / n).write_text(text)


def test_folder_update_replaces_its_set_and_links_another_results_files(tmp_path):
    """A set other than a run's (a study's, track's) in a run folder: the set's file not
    written this time goes, the run's files stay (hard links: the same inode, so D never
    lacked them), a user's file stays."""
    d = tmp_path / "D"
    write_run(d, *tiny_columns(1.0))
    (d / "notes.txt").write_text("mine")
    with results.folder_update(d, ("a.csv", "b.png")) as up:
        _set_files(up.path, ["a.csv", "b.png"], "first")
    assert sorted(p.name for p in up.written) == ["a.csv", "b.png"]
    run_inode = (d / "trajectory.csv").stat().st_ino
    with results.folder_update(d, ["a.csv", "b.png"]) as up:  # b.png not drawn this time
        _set_files(up.path, ["a.csv"], "second")
    assert up.written == [d / "a.csv"]
    assert sorted(os.listdir(d)) == ["a.csv", "notes.txt", "summary.json", "trajectory.csv"]
    assert (d / "a.csv").read_text() == "second" and (d / "notes.txt").read_text() == "mine"
    assert (d / "trajectory.csv").stat().st_ino == run_inode
    assert temp_folders(tmp_path, "D") == []


def test_folder_update_check_runs_before_the_swap_and_can_stop_it(tmp_path):
    d = tmp_path / "D"
    write_run(d, *tiny_columns(1.0))
    (d / "notes.txt").write_text("mine")
    before = {n: (d / n).read_bytes() for n in os.listdir(d)}
    seen = []

    def check():
        # the locks are held and the set is complete, D still the old folder
        seen.append(sorted(os.listdir(up.path)))
        seen.append(sorted(os.listdir(d)))
        raise OutputError("the run changed")

    with pytest.raises(OutputError, match="the run changed"):
        with results.folder_update(d, ["a.csv"], check=check) as up:
            _set_files(up.path, ["a.csv"])
    # the build held the new file, the run's files (links) and the user's file (moved)
    assert seen[0] == ["a.csv", "notes.txt", "summary.json", "trajectory.csv"]
    assert seen[1] == ["summary.json", "trajectory.csv"]
    assert {n: (d / n).read_bytes() for n in os.listdir(d)} == before  # moved back
    assert temp_folders(tmp_path, "D") == []


def test_folder_update_refuses_a_name_outside_its_set(tmp_path):
    """A writer can never replace a user's file: a name it does not own stops the update."""
    d = tmp_path / "D"
    d.mkdir()
    (d / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match="notes.txt is not one of the files"):
        with results.folder_update(d, ["a.csv"]) as up:
            _set_files(up.path, ["a.csv", "notes.txt"])
    assert os.listdir(d) == ["notes.txt"] and (d / "notes.txt").read_text() == "mine"
    assert temp_folders(tmp_path, "D") == []


def test_folder_update_without_create_needs_the_folder(tmp_path):
    with pytest.raises(OutputError, match="not a folder"):
        with results.folder_update(tmp_path / "missing", ["a.csv"], create=False):
            pass  # pragma: no cover - not reached
    assert os.listdir(tmp_path) == []


def test_folder_lock_create_makes_and_removes_its_folders(tmp_path):
    d = tmp_path / "a" / "b"
    with pytest.raises(RuntimeError):
        with results.folder_lock(d, create=True):
            assert d.is_dir()
            raise RuntimeError("the sweep failed")
    assert os.listdir(tmp_path) == []  # nothing written: the folders it made are gone
    with results.folder_lock(d, create=True):
        (d / "sweep.csv").write_text("x")
    assert os.listdir(d) == ["sweep.csv"]
    (tmp_path / "f").write_text("")
    with pytest.raises(OutputError, match="exists and is not a directory"):
        with results.folder_lock(tmp_path / "f", create=True):
            pass  # pragma: no cover - not reached


def test_symlinked_result_folder_is_followed(tmp_path):
    real = tmp_path / "real"
    write_run(real, *tiny_columns(1.0))
    link = tmp_path / "link"
    link.symlink_to(real)
    write_run(link, *tiny_columns(2.0))
    assert link.is_symlink() and os.readlink(link) == str(real)
    assert json.loads((real / "summary.json").read_text()) == {"value": 2.0}


def test_bad_result_folders(tmp_path, monkeypatch):
    with pytest.raises(OutputError, match="empty"):
        write_run("", *tiny_columns(1.0))
    monkeypatch.chdir(tmp_path)
    for here in (".", str(tmp_path), str(tmp_path.parent)):
        with pytest.raises(OutputError, match="current folder"):
            write_run(here, *tiny_columns(1.0))
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(OutputError, match="not a directory"):
        write_run(f, *tiny_columns(1.0))
    with pytest.raises(OutputError, match="cannot create"):
        write_run(f / "D", *tiny_columns(1.0))
    assert sorted(os.listdir(tmp_path)) == ["file"]


def test_lock_is_refused_after_its_timeout(tmp_path):
    d = tmp_path / "D"
    with results.folder_lock(tmp_path):
        t0 = time.monotonic()
        with pytest.raises(OutputError, match="another rrr-pin process"):
            write_run(d, *tiny_columns(1.0), lock_timeout_s=0.2)
        assert time.monotonic() - t0 < 30
    assert not d.exists() and temp_folders(tmp_path, "D") == []


def test_concurrent_writers_in_threads_take_turns(tmp_path):
    """Eight writers of one D at once: every one succeeds, D ends complete."""
    d = tmp_path / "D"
    errors = []

    def write(v):
        try:
            write_run(d, *tiny_columns(float(v)), figures=fake_figures())
        except Exception as e:  # pragma: no cover - the failure reported below
            errors.append(e)

    threads = [threading.Thread(target=write, args=(v,)) for v in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=TIMEOUT)
    assert not errors
    assert sorted(os.listdir(d)) == ["fig2_position.png", "summary.json", "trajectory.csv"]
    v = json.loads((d / "summary.json").read_text())["value"]
    assert (d / "trajectory.csv").read_text().splitlines()[1] == f"0.0,{v!r}"
    assert temp_folders(tmp_path, "D") == []


def test_is_result_file():
    for n in (
        "trajectory.csv",
        "summary.json",
        "validation.json",
        "fig4_torques.png",
        "fig12_new_figure.png",
        ".summary.json.77.0123456789ab.tmp",
    ):
        assert is_result_file(n), n
    for n in ("torques.csv", "notes.txt", "fig.png", "global_peak", ".notes.txt.1.ab.tmp"):
        assert not is_result_file(n), n


def test_output_targets(tmp_path):
    """Case 6: special files, directories and the input itself are refused; symlinks
    are written through."""
    with pytest.raises(OutputError, match="character device"):
        output_target("/dev/null")
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    with pytest.raises(OutputError, match="FIFO"):
        output_target(fifo)
    with pytest.raises(OutputError, match="directory"):
        output_target(tmp_path)
    src = tmp_path / "in.csv"
    src.write_text("x")
    link = tmp_path / "link.csv"
    link.symlink_to(src)
    for p in (src, link):
        with pytest.raises(OutputError, match="input file"):
            output_target(p, inputs=[src])
    target = tmp_path / "target.csv"
    target.write_text("old")
    os.chmod(target, 0o640)
    tl = tmp_path / "tl.csv"
    tl.symlink_to(target)
    assert output_target(tl) == target.resolve()
    results.atomic_write_text(tl, "new")
    assert tl.is_symlink() and target.read_text() == "new"
    assert target.stat().st_mode & 0o777 == 0o640  # the file's mode is kept
    dangling = tmp_path / "dangling"
    dangling.symlink_to(tmp_path / "made.csv")
    results.atomic_write_text(dangling, "made")
    assert dangling.is_symlink() and (tmp_path / "made.csv").read_text() == "made"
    assert os.stat("/dev/null").st_rdev != 0  # still the device


# ------------------------------------------------------------- console script


@pytest.fixture(scope="module")
def old_run(tmp_path_factory):
    """A complete run with figures (lambda 0.5), copied for each test that changes it."""
    d = tmp_path_factory.mktemp("old") / "D"
    r = rrr_pin("run", "--out", str(d))
    assert r.returncode == 0, r.stderr
    assert sorted(os.listdir(d)) == RUN_FILES
    return d


def fresh_copy(old_run: Path, tmp_path: Path) -> Path:
    d = tmp_path / "D"
    shutil.copytree(old_run, d)
    return d


@pytest.mark.slow
def test_sigterm_while_computing_leaves_nothing(tmp_path):
    """Case 1: SIGTERM (kill, timeout, CI cancellation) cleans up: status 143, one line,
    no folder, no temporary folder."""
    d = tmp_path / "D"
    cfg = tmp_path / "slow.toml"  # the global method on a finer grid: seconds of computing
    cfg.write_text(
        "[trajectory]\ndt = 0.0025\n[redundancy]\nmethod = 'global'\nobjective = 'peak'\n"
    )
    p = popen("run", "--config", str(cfg), "--out", str(d))
    # the command's SIGTERM handler is installed right after the imports, before the run
    wait_for(lambda: handles(p.pid, signal.SIGTERM), what="SIGTERM handler")
    time.sleep(0.5)
    assert p.poll() is None
    p.send_signal(signal.SIGTERM)
    out, err = p.communicate(timeout=TIMEOUT)
    assert p.returncode == 143, err
    assert err.strip() == "rrr-pin run: terminated (SIGTERM)"
    assert os.listdir(tmp_path) == ["slow.toml"]


@pytest.mark.slow
def test_sigterm_inside_the_compiled_solver_exits_cleanly(tmp_path):
    """SIGTERM at staggered times through a global run (its subproblems solved by the
    compiled riccati kernels): every run ends with status 143 and its one line, never a
    crash. Before the kernels ran with the interrupts deferred, 2 of 14 such signals
    (0.9-1.4 s in) ended in a segmentation fault (status -11)."""
    cfg = tmp_path / "slow.toml"
    cfg.write_text(
        "[trajectory]\ndt = 0.0025\n[redundancy]\nmethod = 'global'\nobjective = 'peak'\n"
    )
    for k, delay in enumerate((0.1, 0.25, 0.4, 0.55, 0.7, 0.85)):
        d = tmp_path / f"D{k}"
        p = popen("run", "--config", str(cfg), "--out", str(d))
        wait_for(lambda p=p: handles(p.pid, signal.SIGTERM), what="SIGTERM handler")
        time.sleep(delay)
        if p.poll() is not None:  # (finished first: nothing to test for this delay)
            continue
        p.send_signal(signal.SIGTERM)
        out, err = p.communicate(timeout=TIMEOUT)
        assert p.returncode == 143, (delay, p.returncode, err)
        assert err.strip() == "rrr-pin run: terminated (SIGTERM)"
        assert not d.exists()


@pytest.mark.slow
@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_signal_while_writing_keeps_the_old_result(old_run, tmp_path, sig, code):
    """Case 1: a signal while the new result is being built (figures drawn) leaves the
    old result exactly as it was and no temporary folder."""
    d = fresh_copy(old_run, tmp_path)
    before = {n: (d / n).read_bytes() for n in os.listdir(d)}
    # trajectory.csv and summary.json are written first, then the four figures (~1 s);
    # with strace each figure's rename waits 1 s more, so the signal surely lands before
    # the swap however loaded the machine
    p = popen(
        "run",
        "--lambda",
        "0",
        "--out",
        str(d),
        strace_delay_us=1_000_000 if STRACE else 0,
        syscalls="rename",
    )
    pid = rrr_pin_pid(p)

    def drawing():  # a figure being written: the build folder is not swapped in yet
        if p.poll() is not None:
            return "ended"
        for n in temp_folders(tmp_path, "D"):
            try:
                if any(
                    f.startswith(".fig") and f.endswith(".tmp") for f in os.listdir(tmp_path / n)
                ):
                    return "drawing"
            except FileNotFoundError:
                pass
        return None

    if wait_for(drawing, what="a figure being drawn") == "ended":
        assert not STRACE and p.returncode == 0
        pytest.skip("the run ended before a figure was seen (no strace to slow it)")
    os.kill(pid, sig)
    out, err = p.communicate(timeout=TIMEOUT)
    assert p.returncode == code, err
    assert len(err.strip().splitlines()) == 1
    assert {n: (d / n).read_bytes() for n in os.listdir(d)} == before
    assert sorted(os.listdir(tmp_path)) == ["D"]


@pytest.mark.slow
@needs_strace
def test_sigkill_at_the_swap_leaves_old_result_and_one_temp_folder(old_run, tmp_path):
    """Cases 1 and 2: SIGKILL just before the swap (held there by strace): D is the
    complete old result, one hidden folder is left beside it, and the next run into D
    removes it."""
    d = fresh_copy(old_run, tmp_path)
    before = {n: (d / n).read_bytes() for n in os.listdir(d)}
    p = popen("run", "--lambda", "0", "--out", str(d), strace_delay_us=20_000_000)
    pid = rrr_pin_pid(p)
    wait_for(lambda: complete_temp(tmp_path, "D", RUN_FILES), what="complete build folder")
    os.kill(pid, signal.SIGKILL)
    p.communicate(timeout=TIMEOUT)
    assert {n: (d / n).read_bytes() for n in os.listdir(d)} == before
    assert len(temp_folders(tmp_path, "D")) == 1
    r = rrr_pin("run", "--lambda", "0", "--no-figures", "--out", str(d))
    assert r.returncode == 0, r.stderr
    assert temp_folders(tmp_path, "D") == []
    assert sorted(os.listdir(d)) == ["summary.json", "trajectory.csv"] and lam_of(d) == 0.0


@pytest.mark.slow
@needs_strace
def test_reader_never_sees_a_mix(old_run, tmp_path):
    """Case 2: while a run replaces D (every rename slowed by 0.2 s, which made the old
    file-by-file move visible), a reader holding D sees the complete old result or the
    complete new one, never a mix. (A reader that opened D just before the swap holds the
    old folder, which is then emptied: it may see old files vanish, never a new one.)"""
    d = fresh_copy(old_run, tmp_path)
    p = popen(
        "run",
        "--lambda",
        "0",
        "--no-figures",
        "--out",
        str(d),
        strace_delay_us=200_000,
        syscalls="rename,renameat,renameat2",
    )
    seen = set()
    while p.poll() is None:
        try:
            fd = os.open(d, os.O_RDONLY | os.O_DIRECTORY)
        except FileNotFoundError:
            seen.add("absent")
            continue
        try:
            names = tuple(sorted(n for n in os.listdir(fd) if not n.startswith(".")))
            with open("summary.json", opener=lambda n, fl, fd=fd: os.open(n, fl, dir_fd=fd)) as fh:
                lam = json.load(fh)["lambda"]
        except (FileNotFoundError, ValueError):
            names, lam = ("vanished",), None
        finally:
            os.close(fd)
        seen.add((names, lam))
    p.communicate(timeout=TIMEOUT)
    assert p.returncode == 0
    old, new = (tuple(RUN_FILES), 0.5), (("summary.json", "trajectory.csv"), 0.0)
    assert old in seen and new in seen, seen
    for names, lam in seen - {old, new}:  # only the old folder being emptied
        assert names == ("vanished",) or (set(names) < set(RUN_FILES) and lam == 0.5), seen


@pytest.mark.slow
@needs_strace
def test_concurrent_runs_into_one_new_folder_both_succeed(tmp_path):
    """Case 3: two runs into one new D at once (their swaps slowed so the write phases
    overlap) are serialised: both succeed, D holds one complete result."""
    d = tmp_path / "D"
    procs = [
        popen("run", "--lambda", lam, "--no-figures", "--out", str(d), strace_delay_us=500_000)
        for lam in ("0", "1")
    ]
    for p in procs:
        out, err = p.communicate(timeout=TIMEOUT)
        assert p.returncode == 0, err
    assert sorted(os.listdir(d)) == ["summary.json", "trajectory.csv"]
    assert lam_of(d) in (0.0, 1.0)
    assert sorted(os.listdir(tmp_path)) == ["D"]


@pytest.mark.slow
def test_interrupting_a_run_never_deletes_another_runs_result(tmp_path):
    """Case 4: run A is building D when run B starts into D; Ctrl-C on A. B's complete
    result ends in D (A never removes what it did not create)."""
    d = tmp_path / "D"
    a = popen("run", "--lambda", "0", "--out", str(d))
    wait_for(lambda: complete_temp(tmp_path, "D", ["summary.json"]), what="A's build")
    b = popen("run", "--lambda", "1", "--no-figures", "--out", str(d))
    a.send_signal(signal.SIGINT)
    _, err_a = a.communicate(timeout=TIMEOUT)
    _, err_b = b.communicate(timeout=TIMEOUT)
    assert a.returncode in (0, 130), err_a  # 0 only if A had finished already
    assert b.returncode == 0, err_b
    assert sorted(os.listdir(d)) == ["summary.json", "trajectory.csv"] and lam_of(d) == 1.0
    assert sorted(os.listdir(tmp_path)) == ["D"]


@pytest.mark.slow
def test_no_figures_into_an_old_result(old_run, tmp_path):
    """Case 5 through the console script, with a validation.json of the old run."""
    d = fresh_copy(old_run, tmp_path)
    (d / "validation.json").write_text('{"passed": true}\n')
    (d / "torques.csv").write_text("a user's file\n")
    r = rrr_pin("run", "--lambda", "0", "--no-figures", "--out", str(d))
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith(f"wrote 2 files to {d}/")
    assert sorted(os.listdir(d)) == ["summary.json", "torques.csv", "trajectory.csv"]


def test_empty_out_is_a_usage_error(tmp_path):
    """Case 11: ``--out ''`` is refused (it does not write into the current folder)."""
    r = rrr_pin("run", "--out", "", "--no-figures", cwd=tmp_path)
    assert r.returncode == 2 and "--out: must not be empty" in r.stderr
    assert os.listdir(tmp_path) == []
    r = rrr_pin("run", "--out", ".", "--no-figures", cwd=tmp_path)
    assert r.returncode == 7 and "current folder" in r.stderr
    assert os.listdir(tmp_path) == []


def test_closed_output_pipe_ends_quietly(tmp_path):
    """Case 11: ``rrr-pin run | head -c0``: status 141 (the shell's 128 + SIGPIPE), no
    message, the result complete."""
    d = tmp_path / "D"
    p = popen("run", "--no-figures", "--out", str(d))
    p.stdout.close()  # the reader leaves at once
    err = read_all(p.stderr, TIMEOUT)
    p.wait(timeout=TIMEOUT)
    assert p.returncode == 141, err
    assert err == ""
    assert sorted(os.listdir(d)) == ["summary.json", "trajectory.csv"]


def test_temp_file_of_a_killed_writer_is_removed(tmp_path):
    """A single-file writer killed by SIGKILL leaves ``.<name>.<pid>.<hex>.tmp``; the
    next write of that file removes it (only if that process is gone)."""
    dead = subprocess.Popen([sys.executable, "-c", "pass"], preexec_fn=default_signals)
    dead.wait(timeout=TIMEOUT)
    stale = tmp_path / f".out.csv.{dead.pid}.0123456789ab.tmp"
    live = tmp_path / f".out.csv.{os.getpid()}.0123456789ab.tmp"
    other = tmp_path / f".other.csv.{dead.pid}.0123456789ab.tmp"
    for p in (stale, live, other):
        p.write_text("partial")
    results.atomic_write_text(tmp_path / "out.csv", "done")
    assert sorted(os.listdir(tmp_path)) == sorted([live.name, other.name, "out.csv"])
