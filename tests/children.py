"""Child processes of the tests: started with default signal dispositions, read and
waited on with timeouts, counted by ancestry (never by name over the whole machine),
and killed by their own process group when a test leaves them behind.

A suite started in the background (``nohup make test &``, a CI runner) inherits SIGINT
(and under nohup SIGHUP) ignored, and an ignored disposition survives ``exec``: a child
that a test means to stop with Ctrl-C would keep running. :func:`default_signals`
restores the defaults in the child before it runs.
"""

from __future__ import annotations

import json
import os
import queue
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import IO, Any, Iterable, List, Optional, Set, Tuple

__all__ = [
    "LineReader",
    "default_signals",
    "descendants",
    "handles",
    "kill_group",
    "live",
    "last_json",
    "open_files",
    "python_child",
    "read_all",
    "spawn",
]

#: What a test may send to a child, and what nohup or a background shell may have
#: set to "ignore" before the suite started.
_RESTORED = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT)


def default_signals() -> None:
    """``preexec_fn``: the default disposition of SIGINT, SIGTERM, SIGHUP and SIGQUIT in
    the child, whatever the suite inherited (a terminal user's Ctrl-C reaches it)."""
    for sig in _RESTORED:
        signal.signal(sig, signal.SIG_DFL)


def spawn(argv: List[str], **kw: Any) -> subprocess.Popen:
    """``subprocess.Popen`` in its own session (so :func:`kill_group` reaches everything
    it starts), with the default signal dispositions (:func:`default_signals`)."""
    kw.setdefault("start_new_session", True)
    kw.setdefault("preexec_fn", default_signals)
    return subprocess.Popen(argv, **kw)


def handles(pid: int, sig: int) -> bool:
    """Whether process ``pid`` has installed a handler for ``sig`` (/proc SigCgt)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("SigCgt:"):
            return bool(int(line.split()[1], 16) >> (sig - 1) & 1)
    return False


def python_child(
    script: str, *args: str, timeout_s: float, cwd: Optional[Path] = None
) -> subprocess.CompletedProcess:
    """``python -c script args...`` in this interpreter (a fresh process: nothing
    imported yet), its output captured, waited on with a timeout."""
    return subprocess.run(
        [sys.executable, "-c", script, *args],
        capture_output=True,
        text=True,
        timeout=timeout_s,
        check=False,
        cwd=cwd,
    )


def last_json(out: subprocess.CompletedProcess) -> Any:
    """The JSON a :func:`python_child` script printed last (its report)."""
    return json.loads(out.stdout.strip().splitlines()[-1])


def open_files(pid: int) -> Set[str]:
    """The paths process ``pid`` has open (/proc fd links), empty once it has gone. A
    descriptor closed while the links are read is skipped: the child runs meanwhile (a
    path resolved after its fd closed raised FileNotFoundError and failed a test)."""
    try:
        fds = list(os.scandir(f"/proc/{pid}/fd"))
    except OSError:
        return set()
    out: Set[str] = set()
    for fd in fds:
        try:
            out.add(os.readlink(fd.path))
        except OSError:
            continue
    return out


def kill_group(proc: subprocess.Popen, timeout_s: float = 30.0) -> None:
    """SIGKILL the child's process group (its session, as :func:`spawn` starts it) and
    reap the child; nothing else on the machine is touched."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    try:
        proc.communicate(timeout=timeout_s)
    except (subprocess.TimeoutExpired, ValueError):  # ValueError: pipes already closed
        proc.wait(timeout=timeout_s)


def read_all(stream: IO[Any], timeout_s: float) -> Any:
    """Everything a pipe gives until it closes, or an AssertionError after ``timeout_s``
    (a grandchild that kept the pipe open must not hang the test)."""
    out: queue.Queue[Any] = queue.Queue()
    threading.Thread(target=lambda: out.put(stream.read()), daemon=True).start()
    try:
        return out.get(timeout=timeout_s)
    except queue.Empty:
        raise AssertionError(f"the pipe did not close within {timeout_s} s") from None


class LineReader:
    """Reads a child's output stream on a thread, so every wait for a line has a
    timeout."""

    def __init__(self, stream: IO[str]):
        self._q: queue.Queue[Optional[str]] = queue.Queue()
        self.lines: List[str] = []
        self._thread = threading.Thread(target=self._pump, args=(stream,), daemon=True)
        self._thread.start()

    def _pump(self, stream: IO[str]) -> None:
        for line in stream:
            self._q.put(line)
        self._q.put(None)

    def until(self, needle: str, timeout_s: float) -> str:
        """The first line containing ``needle``; AssertionError after ``timeout_s`` or
        when the stream closes first."""
        end = time.monotonic() + timeout_s
        while True:
            try:
                line = self._q.get(timeout=max(0.01, end - time.monotonic()))
            except queue.Empty:
                break
            if line is None:
                break
            self.lines.append(line)
            if needle in line:
                return line
        raise AssertionError(f"no {needle!r} within {timeout_s} s; got {self.lines!r}")

    def rest(self, timeout_s: float = 30.0) -> str:
        """Everything after the lines read so far, once the stream closes."""
        self._thread.join(timeout_s)
        while not self._q.empty():
            line = self._q.get()
            if line is not None:
                self.lines.append(line)
        return "".join(self.lines)


#: A process as (pid, start time in clock ticks since boot): a pid the kernel reuses
#: for a later process is a different key.
Process = Tuple[int, int]


def _start_time(pid: int) -> Optional[int]:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = stat.rsplit(")", 1)[-1].split()
    if fields[0] == "Z":  # exited, only its parent's wait is missing
        return None
    return int(fields[19])  # field 22 of stat(5), counted after the name


def descendants(pid: int) -> Set[Process]:
    """The live descendants of ``pid`` (children, theirs, ...), from /proc."""
    out: Set[Process] = set()
    todo = [pid]
    while todo:
        p = todo.pop()
        try:
            tasks = list(Path(f"/proc/{p}/task").iterdir())
        except OSError:
            continue
        for task in tasks:
            try:
                kids = (task / "children").read_text().split()
            except OSError:
                continue
            for k in map(int, kids):
                start = _start_time(k)
                if start is not None and (k, start) not in out:
                    out.add((k, start))
                    todo.append(k)
    return out


def live(processes: Iterable[Process]) -> Set[Process]:
    """Those of ``processes`` still running (the same pid with the same start time)."""
    return {(p, s) for p, s in processes if _start_time(p) == s}
