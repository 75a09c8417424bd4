"""The tests' child processes (tests/children.py) and the rules every test file keeps:
each subprocess call and wait has a timeout, each pipe read goes through a reader with
one, each child starts with the default signal dispositions."""

from __future__ import annotations

import ast
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from children import LineReader, default_signals, descendants, kill_group, live, read_all, spawn

HERE = Path(__file__).parent


def _ignored(pid: int, sig: int) -> bool:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("SigIgn:"):
            return bool(int(line.split()[1], 16) >> (sig - 1) & 1)
    raise AssertionError("no SigIgn line")


def test_spawned_child_has_default_signals_though_the_suite_ignores_them():
    saved = signal.signal(signal.SIGINT, signal.SIG_IGN)  # as under nohup / a CI runner
    try:
        plain = subprocess.Popen(["sleep", "30"], preexec_fn=lambda: None)
        ours = spawn(["sleep", "30"])
    finally:
        signal.signal(signal.SIGINT, saved)
    try:
        assert _ignored(plain.pid, signal.SIGINT)  # what a child inherits
        assert not _ignored(ours.pid, signal.SIGINT)
        ours.send_signal(signal.SIGINT)
        assert ours.wait(timeout=30) == -signal.SIGINT
    finally:
        for p in (plain, ours):
            kill_group(p) if p is ours else (p.kill(), p.wait(timeout=30))


def test_descendants_and_live_track_a_grandchild_by_pid_and_start():
    # a shell that starts a sleep and waits: the sleep is a grandchild of this process
    p = spawn(["sh", "-c", "sleep 30 & echo started; wait"], stdout=subprocess.PIPE, text=True)
    try:
        LineReader(p.stdout).until("started", 30)
        mine = descendants(p.pid)
        assert len(mine) == 1 and live(mine) == mine
        kill_group(p)  # the whole group: the sleep too
        deadline = time.monotonic() + 30
        while live(mine) and time.monotonic() < deadline:
            time.sleep(0.02)
        assert not live(mine)
    finally:
        kill_group(p)
    # a pid with another start time is another process
    ((pid, start),) = mine
    assert not live({(pid, start + 1)})


def test_read_all_has_a_timeout():
    p = spawn([sys.executable, "-c", "import time; time.sleep(30)"], stdout=subprocess.PIPE)
    try:
        with pytest.raises(AssertionError, match="did not close within 0.2 s"):
            read_all(p.stdout, 0.2)
    finally:
        kill_group(p)


def test_default_signals_restores_every_interrupt():
    saved = {s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGHUP)}
    try:
        default_signals()
        assert signal.getsignal(signal.SIGINT) == signal.SIG_DFL
        assert signal.getsignal(signal.SIGHUP) == signal.SIG_DFL
    finally:
        for s, h in saved.items():
            signal.signal(s, h)


# ----------------------------------------------------------------- the rules, over every file

_RUNS = {"run", "check_output", "check_call", "call"}


def _violations(source: str) -> list:
    out = []
    for node in ast.walk(ast.parse(source)):
        if not isinstance(node, ast.Call) or not isinstance(node.func, ast.Attribute):
            continue
        f, kws = node.func, {k.arg for k in node.keywords}
        owner = ast.unparse(f.value)
        if owner == "subprocess" and f.attr in _RUNS and "timeout" not in kws:
            out.append((node.lineno, f"subprocess.{f.attr} without a timeout"))
        if owner == "subprocess" and f.attr == "Popen" and "preexec_fn" not in kws:
            out.append((node.lineno, "Popen without preexec_fn (children.spawn restores signals)"))
        if f.attr in ("communicate", "wait") and "timeout" not in kws and not node.args:
            if owner not in ("event", "cond", "barrier") and not owner.endswith("_event"):
                out.append((node.lineno, f".{f.attr}() without a timeout"))
        if f.attr in ("read", "readline") and owner.split(".")[-1] in ("stdout", "stderr"):
            out.append((node.lineno, f"{owner}.{f.attr}() blocks: children.read_all/LineReader"))
    return out


def test_rules_catch_what_they_name():
    bad = (
        "subprocess.run(['x'])\n"
        "p = subprocess.Popen(['x'])\n"
        "p.wait()\n"
        "p.communicate()\n"
        "p.stderr.read()\n"
        "p.stdout.readline()\n"
    )
    assert [n for n, _ in _violations(bad)] == [1, 2, 3, 4, 5, 6]
    good = (
        "subprocess.run(['x'], timeout=5)\n"
        "p = subprocess.Popen(['x'], preexec_fn=f)\n"
        "p.wait(timeout=5)\n"
        "p.wait(5)\n"
        "p.communicate(timeout=5)\n"
        "read_all(p.stderr, 5)\n"
    )
    assert _violations(good) == []


@pytest.mark.parametrize(
    "name", sorted(p.name for p in HERE.glob("*.py") if p.name != "children.py")
)
def test_every_test_file_bounds_its_children(name):
    # children.py is where the bounded versions live (its reads run on threads)
    assert _violations((HERE / name).read_text(encoding="utf-8")) == []
