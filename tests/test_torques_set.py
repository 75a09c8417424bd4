"""``rrr-pin torques``' table and its record as one set (results.write_file_set).

In-process tests call :func:`rrr_pin.results.write_file_set` directly (failures, the
lock's timeout, threads taking turns). The console-script tests make the window between
the table's rename and the record's repeatable by holding the first ``rename(2)`` at its
exit with ``strace -e inject=rename:delay_exit=`` (skipped where strace cannot trace):
a second writer started in that window, a signal delivered in it, a SIGKILL in it.
"""

from __future__ import annotations

import errno
import fcntl
import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from children import kill_group, open_files, read_all, spawn

from rrr_pin import results
from rrr_pin.errors import OutputError
from rrr_pin.results import write_file_set

EXE = str(Path(sys.executable).with_name("rrr-pin"))
EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "motion.csv"
#: Longest any one console-script call may take (~2 s here, ~2.3 s under strace; the
#: bound only keeps a hung call from hanging the suite).
TIMEOUT = 180
PAIR = ["out.csv", "out.csv.inputs.json"]


def _working_strace():
    """strace's path if it can trace here (installed, ptrace allowed), else None."""
    exe = shutil.which("strace")
    if exe is None:
        return None
    try:
        r = subprocess.run([exe, "-f", "-qq", "-o", os.devnull, "true"], timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return exe if r.returncode == 0 else None


STRACE = _working_strace()
needs_strace = pytest.mark.skipif(STRACE is None, reason="strace not installed or not allowed")


def sha(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def record(out: Path) -> dict:
    return json.loads(out.with_name(out.name + ".inputs.json").read_text())


def assert_one_set(out: Path, motion: Path) -> None:
    """The record beside ``out`` is the table's own and names ``motion`` by content."""
    rec = record(out)
    assert rec["output"]["sha256"] == sha(out), "the record describes another table"
    assert rec["motion"]["sha256"] == sha(motion), "the table comes from another motion"


def motion_b(folder: Path) -> Path:
    """The example motion with one more column (carried into the table): another
    motion file and another table, same rows."""
    lines = EXAMPLE.read_text().splitlines()
    p = folder / "b.csv"
    p.write_text("\n".join([lines[0] + ",k"] + [f"{r},{i}" for i, r in enumerate(lines[1:])]))
    return p


def torques(motion: Path, out: Path, *, strace: list | None = None) -> subprocess.Popen:
    """``rrr-pin torques MOTION -o OUT`` in its own session, optionally under strace."""
    cmd = [EXE, "torques", str(motion), "-o", str(out)]
    if strace is not None:
        cmd = [STRACE, "-f", "-qq", *strace, *cmd]
    # no .pyc written by the child: its only renames are the two of the set
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    return spawn(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def hold_first_rename(us: int) -> list:
    """strace options: the first rename(2) returns only after ``us`` microseconds."""
    return ["-o", os.devnull, "-e", "trace=rename", "-e", f"inject=rename:delay_exit={us}:when=1"]


def finish(p: subprocess.Popen) -> tuple:
    try:
        err = read_all(p.stderr, TIMEOUT)
        p.wait(timeout=TIMEOUT)
        return p.returncode, err
    finally:
        kill_group(p)


def tracee(p: subprocess.Popen) -> int:
    """PID of the rrr-pin process strace started."""
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        for kid in Path(f"/proc/{p.pid}/task/{p.pid}/children").read_text().split():
            try:
                argv = Path(f"/proc/{kid}/cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            # (strace also forks short-lived probe children, with its own argv)
            if Path(argv[0].decode()).name != "strace" and any(
                a.endswith(b"rrr-pin") for a in argv
            ):
                return int(kid)
        time.sleep(0.01)
    raise AssertionError("strace started no rrr-pin child")


def wait_for(cond, what: str, timeout: float = TIMEOUT):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        got = cond()
        if got:
            return got
        time.sleep(0.005)
    raise AssertionError(f"timed out waiting for {what}")


def new_table(out: Path, before: str):
    """Whether ``out`` holds another table than ``before`` (the set's first rename done)."""
    try:
        return sha(out) != before
    except FileNotFoundError:
        return False


@pytest.fixture(scope="module")
def old_pair(tmp_path_factory):
    """A table and its record from the example motion, made once."""
    d = tmp_path_factory.mktemp("old")
    r = subprocess.run(
        [EXE, "torques", str(EXAMPLE), "-o", str(d / "out.csv")],
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
    )
    assert r.returncode == 0, r.stderr
    return d


def copy_pair(old: Path, dest: Path) -> Path:
    dest.mkdir()
    for n in PAIR:
        shutil.copy2(old / n, dest / n)
    return dest / "out.csv"


# ------------------------------------------------------------------ in-process


def test_the_set_is_written_and_nothing_else(tmp_path):
    (tmp_path / "a.txt").write_text("old a")
    os.chmod(tmp_path / "a.txt", 0o640)
    got = write_file_set([(tmp_path / "a.txt", "new a"), (tmp_path / "b.txt", "new b\r\n")])
    assert got == [tmp_path / "a.txt", tmp_path / "b.txt"]
    assert (tmp_path / "a.txt").read_text() == "new a"
    assert (tmp_path / "b.txt").read_bytes() == b"new b\r\n"  # no newline translation
    assert os.stat(tmp_path / "a.txt").st_mode & 0o777 == 0o640  # kept, as atomic_write
    assert sorted(os.listdir(tmp_path)) == ["a.txt", "b.txt"]  # no lock or temporary file


def test_a_failed_rename_puts_the_earlier_ones_back(tmp_path, monkeypatch):
    """The second rename fails (as on a full or read-only filesystem): the first file is
    put back as it was (an existing one from its hard link, a new one removed)."""
    (tmp_path / "a.txt").write_text("old a")
    (tmp_path / "b.txt").write_text("old b")
    real = os.replace
    calls = []

    def second_fails(src, dst):
        calls.append(dst)
        if len(calls) == 2:
            raise OSError(errno.EROFS, os.strerror(errno.EROFS))
        real(src, dst)

    monkeypatch.setattr(results.os, "replace", second_fails)
    for first in ("a.txt", "new.txt"):
        calls.clear()
        with pytest.raises(OutputError, match="cannot write .*b.txt: Read-only file system"):
            write_file_set([(tmp_path / first, "new"), (tmp_path / "b.txt", "new")])
        # the two renames of the set, then (for an existing file) the undo of the first
        undo = [tmp_path / first] if first == "a.txt" else []
        assert calls == [tmp_path / first, tmp_path / "b.txt", *undo]
        assert (tmp_path / "a.txt").read_text() == "old a"
        assert (tmp_path / "b.txt").read_text() == "old b"
        assert sorted(os.listdir(tmp_path)) == ["a.txt", "b.txt"]


def test_an_unwritable_second_file_writes_nothing(tmp_path):
    (tmp_path / "a.txt").write_text("old a")
    with pytest.raises(OutputError, match="cannot write .*nodir/b.txt: No such file") as e:
        write_file_set([(tmp_path / "a.txt", "new"), (tmp_path / "nodir" / "b.txt", "new")])
    assert e.value.exit_code == 7
    assert (tmp_path / "a.txt").read_text() == "old a"
    assert sorted(os.listdir(tmp_path)) == ["a.txt"]


def test_two_names_of_one_file_are_refused(tmp_path):
    (tmp_path / "a.txt").write_text("old a")
    (tmp_path / "a.txt.inputs.json").symlink_to(tmp_path / "a.txt")
    with pytest.raises(OutputError, match="it is the same file as"):
        write_file_set([(tmp_path / "a.txt", "x"), (tmp_path / "a.txt.inputs.json", "y")])
    assert (tmp_path / "a.txt").read_text() == "old a"
    assert sorted(os.listdir(tmp_path)) == ["a.txt", "a.txt.inputs.json"]


def test_lock_is_refused_after_its_timeout_then_taken_over(tmp_path):
    """Another writer holds the lock of the second file: refused after the timeout,
    nothing written; once it is released (or its holder died, leaving the file) the next
    writer takes the lock file over and removes it."""
    (tmp_path / "a.txt").write_text("old a")
    lock = tmp_path / ".b.txt.rrr-pin-lock"
    fd = os.open(lock, os.O_RDWR | os.O_CREAT)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        with pytest.raises(OutputError, match="another rrr-pin process has been writing") as e:
            write_file_set(
                [(tmp_path / "a.txt", "x"), (tmp_path / "b.txt", "y")], lock_timeout_s=0.2
            )
        assert e.value.exit_code == 7
        assert sorted(os.listdir(tmp_path)) == [".b.txt.rrr-pin-lock", "a.txt"]
    finally:
        os.close(fd)
    write_file_set([(tmp_path / "a.txt", "x"), (tmp_path / "b.txt", "y")], lock_timeout_s=0.2)
    assert sorted(os.listdir(tmp_path)) == ["a.txt", "b.txt"]


def test_writers_in_threads_take_turns(tmp_path):
    """Eight writers of one pair at once: each succeeds and the pair ends as one
    writer's (a file and its twin always hold the same value)."""
    errors = []

    def write(v):
        try:
            write_file_set([(tmp_path / "t.csv", f"{v}\n"), (tmp_path / "t.json", f"{v}\n")])
        except Exception as e:  # pragma: no cover - reported below
            errors.append(e)

    threads = [threading.Thread(target=write, args=(v,)) for v in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=TIMEOUT)
    assert not errors
    assert (tmp_path / "t.csv").read_text() == (tmp_path / "t.json").read_text()
    assert sorted(os.listdir(tmp_path)) == ["t.csv", "t.json"]


# ------------------------------------------------------------------ console script


@pytest.mark.slow
@needs_strace
def test_concurrent_calls_end_with_one_set(tmp_path):
    """A second ``torques -o OUT.csv`` started while the first is between its renames
    (held there 6 s, three times a plain call's ~2 s) waits for the lock (strace shows
    its flock refused) and then writes its whole set: the record is the table's, and
    both are the later call's."""
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    out = out_dir / "out.csv"
    b = motion_b(tmp_path)
    first = torques(EXAMPLE, out, strace=hold_first_rename(6_000_000))
    second = None
    try:
        wait_for(lambda: out.exists() or first.poll() is not None, "the first table")
        assert first.poll() is None, "the first call ended before its window"
        trace = tmp_path / "flock.txt"
        second = torques(b, out, strace=["-o", str(trace), "-e", "trace=flock"])
        code, err = finish(second)
        assert code == 0, err
        assert finish(first) == (0, "")
    finally:
        kill_group(first)
        if second is not None:
            kill_group(second)
    assert_one_set(out, b)
    assert "EAGAIN" in trace.read_text() or "EWOULDBLOCK" in trace.read_text()
    assert out.read_text().splitlines()[0].startswith("t,x,y,phi,")
    assert ",k,theta1," in out.read_text().splitlines()[0]  # motion b's own column
    assert sorted(os.listdir(out_dir)) == PAIR


@pytest.mark.slow
@needs_strace
@pytest.mark.parametrize(
    "sig, code, message",
    [(signal.SIGTERM, 143, "terminated (SIGTERM)"), (signal.SIGINT, 130, "interrupted (SIGINT)")],
)
def test_signal_between_the_renames_does_not_split_the_set(old_pair, tmp_path, sig, code, message):
    """A signal delivered after the new table's rename and before its record's (the
    first rename held 3 s): held back until the record is in place too, then the call
    ends with 128 + N and its one line; the set is the new call's, nothing else left."""
    out = copy_pair(old_pair, tmp_path / "out")
    before = sha(out)
    b = motion_b(tmp_path)
    p = torques(b, out, strace=hold_first_rename(3_000_000))
    try:
        pid = tracee(p)
        wait_for(lambda: new_table(out, before) or p.poll() is not None, "the new table")
        assert p.poll() is None, "the call ended before its window"
        os.kill(pid, sig)
        status, err = finish(p)
    finally:
        kill_group(p)
    assert status == code, err
    assert err.strip() == f"rrr-pin torques: {message}"
    assert_one_set(out, b)
    assert sorted(os.listdir(out.parent)) == PAIR


@pytest.mark.slow
@needs_strace
def test_sigkill_between_the_renames_is_shown_by_the_record(old_pair, tmp_path):
    """Only SIGKILL (or a power loss) can split the set: the earlier record then stands
    beside the new table and its ``output.sha256`` says it is another table's. The next
    call removes the killed one's lock and temporary files and writes a whole set."""
    out = copy_pair(old_pair, tmp_path / "out")
    before = sha(out)
    b = motion_b(tmp_path)
    p = torques(b, out, strace=hold_first_rename(3_000_000))
    try:
        pid = tracee(p)
        wait_for(lambda: new_table(out, before) or p.poll() is not None, "the new table")
        assert p.poll() is None, "the call ended before its window"
        os.kill(pid, signal.SIGKILL)
        finish(p)
    finally:
        kill_group(p)
    rec = record(out)
    assert rec["output"]["sha256"] == before != sha(out)  # the mismatch shows
    assert rec["motion"]["sha256"] == sha(EXAMPLE)
    left = sorted(set(os.listdir(out.parent)) - set(PAIR))
    assert ".out.csv.rrr-pin-lock" in left and len(left) >= 2, left
    p = torques(b, out)
    assert finish(p)[0] == 0
    assert_one_set(out, b)
    assert sorted(os.listdir(out.parent)) == PAIR


@pytest.mark.slow
def test_signal_while_waiting_for_the_lock_writes_nothing(old_pair, tmp_path):
    """A call waiting for another writer's lock (held here by the test) ends on SIGTERM
    with status 143 and its line, the earlier pair untouched, nothing of its own left."""
    out = copy_pair(old_pair, tmp_path / "out")
    before = {n: (out.parent / n).read_bytes() for n in PAIR}
    lock = out.parent / ".out.csv.rrr-pin-lock"
    fd = os.open(lock, os.O_RDWR | os.O_CREAT)
    p = None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        p = torques(motion_b(tmp_path), out)

        def waiting():  # the child has the lock file open: it is in its wait
            if p.poll() is not None:
                return "ended"
            return os.path.realpath(lock) in open_files(p.pid)

        assert wait_for(waiting, "the call waiting for the lock") is True
        os.kill(p.pid, signal.SIGTERM)
        status, err = finish(p)
    finally:
        os.close(fd)
        if p is not None:
            kill_group(p)
    assert status == 143, err
    assert err.strip() == "rrr-pin torques: terminated (SIGTERM)"
    assert {n: (out.parent / n).read_bytes() for n in PAIR} == before
    assert sorted(os.listdir(out.parent)) == [lock.name, *PAIR]  # the test's own lock file
