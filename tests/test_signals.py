"""rrr_pin.signals.signal_handlers: handlers installed inside the block and the previous
ones back after it, whether it ends normally or by an exception; delivery checked with
real signals (SIGUSR1, SIGUSR2: nothing else in the test process uses them)."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading

import pytest

from rrr_pin.signals import (
    INTERRUPT_SIGNALS,
    TERMINATION_SIGNALS,
    interrupts_deferred,
    signal_handlers,
)

pytestmark = pytest.mark.skipif(not hasattr(signal, "SIGUSR1"), reason="POSIX signals")


def _record(into):
    def handler(signum, frame):
        into.append(signum)

    return handler


@pytest.fixture
def usr_handlers():
    """SIGUSR1 and SIGUSR2 set to handlers of this test (distinct objects), put back after."""
    seen = []
    before = {s: _record(seen) for s in (signal.SIGUSR1, signal.SIGUSR2)}
    saved = {s: signal.signal(s, h) for s, h in before.items()}
    yield before, seen
    for s, h in saved.items():
        signal.signal(s, h)


def test_installs_inside_and_restores_after(usr_handlers):
    before, seen_before = usr_handlers
    seen = []
    ours = _record(seen)
    with signal_handlers({"SIGUSR1": ours, "SIGUSR2": ours}) as replaced:
        assert signal.getsignal(signal.SIGUSR1) is ours
        assert signal.getsignal(signal.SIGUSR2) is ours
        assert replaced == before
        signal.raise_signal(signal.SIGUSR1)
    assert seen == [signal.SIGUSR1] and seen_before == []
    for s, h in before.items():
        assert signal.getsignal(s) is h
    signal.raise_signal(signal.SIGUSR2)  # the old handler again
    assert seen == [signal.SIGUSR1] and seen_before == [signal.SIGUSR2]


def test_restores_when_the_block_raises(usr_handlers):
    before, _ = usr_handlers
    with pytest.raises(RuntimeError, match="inside"):
        with signal_handlers({"SIGUSR1": _record([])}):
            raise RuntimeError("inside")
    assert signal.getsignal(signal.SIGUSR1) is before[signal.SIGUSR1]


def test_restores_when_its_own_handler_raises(usr_handlers):
    # what the command line does: the handler raises, cleanup runs, the old one returns
    before, _ = usr_handlers

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    cleaned = []
    with pytest.raises(KeyboardInterrupt):
        with signal_handlers({"SIGUSR1": interrupt}):
            try:
                signal.raise_signal(signal.SIGUSR1)
            finally:
                cleaned.append(True)
    assert cleaned == [True]
    assert signal.getsignal(signal.SIGUSR1) is before[signal.SIGUSR1]


def test_nested_blocks_unwind_in_order(usr_handlers):
    before, _ = usr_handlers
    outer, inner = _record([]), _record([])
    with signal_handlers({"SIGUSR1": outer}):
        with signal_handlers({"SIGUSR1": inner}) as replaced:
            assert replaced == {signal.SIGUSR1: outer}
            assert signal.getsignal(signal.SIGUSR1) is inner
        assert signal.getsignal(signal.SIGUSR1) is outer
    assert signal.getsignal(signal.SIGUSR1) is before[signal.SIGUSR1]


def test_only_over_default_leaves_a_callers_handler():
    # SIGINT's Python default is default_int_handler; a handler set by someone else stays
    saved = signal.getsignal(signal.SIGINT)
    ours = _record([])
    try:
        signal.signal(signal.SIGINT, signal.default_int_handler)
        with signal_handlers({"SIGINT": ours}, only_over_default=("SIGINT",)) as replaced:
            assert signal.getsignal(signal.SIGINT) is ours
            assert replaced == {signal.SIGINT: signal.default_int_handler}
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
        theirs = _record([])
        signal.signal(signal.SIGINT, theirs)
        with signal_handlers({"SIGINT": ours}, only_over_default=("SIGINT",)) as replaced:
            assert signal.getsignal(signal.SIGINT) is theirs
            assert replaced == {}
        assert signal.getsignal(signal.SIGINT) is theirs
    finally:
        signal.signal(signal.SIGINT, saved)


def test_only_over_default_for_other_signals_means_sig_dfl(usr_handlers):
    before, _ = usr_handlers
    ours = _record([])
    with signal_handlers({"SIGUSR1": ours}, only_over_default=("SIGUSR1",)):
        assert signal.getsignal(signal.SIGUSR1) is before[signal.SIGUSR1]  # not SIG_DFL
    signal.signal(signal.SIGUSR1, signal.SIG_DFL)
    with signal_handlers({"SIGUSR1": ours}, only_over_default=("SIGUSR1",)):
        assert signal.getsignal(signal.SIGUSR1) is ours
    assert signal.getsignal(signal.SIGUSR1) is signal.SIG_DFL


def test_unknown_signal_names_are_skipped(usr_handlers):
    ours = _record([])
    with signal_handlers({"SIGNOSUCH": ours, "SIGUSR1": ours}) as replaced:
        assert list(replaced) == [signal.SIGUSR1]


def test_outside_the_main_thread_nothing_is_installed(usr_handlers):
    before, _ = usr_handlers
    result = {}

    def body():
        try:
            with signal_handlers({"SIGUSR1": _record([])}) as replaced:
                result["replaced"] = replaced
                result["inside"] = signal.getsignal(signal.SIGUSR1)
        except Exception as e:  # signal.signal would raise ValueError here
            result["error"] = e

    t = threading.Thread(target=body)
    t.start()
    t.join()
    assert "error" not in result
    assert result["replaced"] == {} and result["inside"] is before[signal.SIGUSR1]


def test_signal_sets():
    assert TERMINATION_SIGNALS == ("SIGTERM", "SIGHUP")
    assert INTERRUPT_SIGNALS == ("SIGINT", "SIGTERM", "SIGHUP")


@pytest.fixture
def term_recorded():
    """SIGTERM set to a recording handler for the test, put back after."""
    seen = []
    saved = signal.signal(signal.SIGTERM, _record(seen))
    yield seen
    signal.signal(signal.SIGTERM, saved)


def test_interrupts_deferred_delivers_after_the_block(term_recorded):
    with interrupts_deferred():
        signal.raise_signal(signal.SIGTERM)
        assert term_recorded == []  # held
    assert term_recorded == [signal.SIGTERM]


def test_nested_interrupts_deferred_wait_for_the_outer_block(term_recorded):
    """A block inside another swaps no handlers: a signal in it waits for the outer
    block's end and is delivered once; the handlers are back after both."""
    before = signal.getsignal(signal.SIGTERM)
    with interrupts_deferred():
        held = signal.getsignal(signal.SIGTERM)
        with interrupts_deferred():
            assert signal.getsignal(signal.SIGTERM) is held
            signal.raise_signal(signal.SIGTERM)
        assert term_recorded == []  # still held after the inner block
    assert term_recorded == [signal.SIGTERM]
    assert signal.getsignal(signal.SIGTERM) is before
    with interrupts_deferred():  # a later block defers again
        signal.raise_signal(signal.SIGTERM)
        assert term_recorded == [signal.SIGTERM]
    assert term_recorded == [signal.SIGTERM] * 2


_AUDIT = r"""
import collections, json, sys
import llvmlite.binding.ffi as ffi
import numba.core.dispatcher as dispatcher
from rrr_pin import signals
from rrr_pin.cli import main

seen = collections.Counter()
open_ = collections.Counter()

def audited(cls, name):
    original = getattr(cls, name)
    def wrapper(self, *args, **kw):
        key = f"{cls.__name__}.{name}" if name == "compile" else type(self).__name__
        seen[key] += 1
        if signals._deferring[0] == 0:
            open_[key] += 1
        return original(self, *args, **kw)
    setattr(cls, name, wrapper)

audited(ffi.ObjectRef, "__init__")
audited(dispatcher.Dispatcher, "compile")
for objective in ("tracking", "peak", "effort"):
    status = main(["run", "--method", "global", "--objective", objective,
                   "--no-figures", "--out", sys.argv[1] + "/" + objective])
    assert status == 0, status
print(json.dumps({"seen": seen, "open": open_}))
"""


def test_numba_builds_nothing_with_interrupts_open(tmp_path):
    """Every LLVM object numba builds (at its import, the first dispatcher's target
    context, each kernel's first call: compiled or loaded from the cache) is built with
    SIGINT / SIGTERM / SIGHUP deferred, through global runs of the three objectives in a
    fresh process. A handler raising inside one of those constructors left a half-built
    object whose ``__del__`` failed at exit (once in CI, after ``rrr-pin run: terminated
    (SIGTERM)``); timing a signal into that window is not repeatable, so the test checks
    the window is closed. It counts the constructions it saw, so it fails if its own
    instrumentation stops seeing them."""
    out = subprocess.run(
        [sys.executable, "-c", _AUDIT, str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    counts = json.loads(out.stdout.strip().splitlines()[-1])
    assert counts["seen"].get("Dispatcher.compile", 0) > 10, counts
    assert counts["seen"].get("TargetMachine", 0) >= 1, counts
    assert counts["open"] == {}, counts


def test_an_ignored_signal_stays_ignored(usr_handlers):
    """POSIX manners: what the process's starter set to be ignored (nohup's SIGHUP, a
    background job's SIGINT) is not replaced, named or not in ``only_over_default``."""
    ours = _record([])
    signal.signal(signal.SIGUSR1, signal.SIG_IGN)
    with signal_handlers({"SIGUSR1": ours, "SIGUSR2": ours}) as replaced:
        assert signal.getsignal(signal.SIGUSR1) == signal.SIG_IGN
        assert signal.getsignal(signal.SIGUSR2) is ours
        assert signal.SIGUSR1 not in replaced
        signal.raise_signal(signal.SIGUSR1)  # ignored: nothing happens
    assert signal.getsignal(signal.SIGUSR1) == signal.SIG_IGN
    with interrupts_deferred():  # the deferral does not take over an ignored signal
        assert signal.getsignal(signal.SIGUSR1) == signal.SIG_IGN


def _ignoring(*sigs):
    def preexec():
        for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            signal.signal(s, signal.SIG_IGN if s in sigs else signal.SIG_DFL)

    return preexec


@pytest.mark.slow
def test_cli_under_nohup_keeps_the_ignored_signals_ignored(tmp_path):
    """``nohup rrr-pin run &`` (SIGHUP and SIGINT ignored by its starter) runs to the end
    through both signals; SIGTERM, which nobody ignored, still ends it with 143 and one
    line."""
    import os
    import time
    from pathlib import Path

    from children import handles, kill_group, read_all, spawn

    exe = str(Path(sys.executable).with_name("rrr-pin"))
    cfg = tmp_path / "c.toml"
    # a run of ~1 s here: long enough for the signals to arrive during it
    cfg.write_text("[trajectory]\nside = 0.3\ndt = 0.001\n")
    out = tmp_path / "out"
    for sigs, last, status in (
        ((signal.SIGHUP, signal.SIGINT), None, 0),
        ((signal.SIGHUP, signal.SIGINT), signal.SIGTERM, 143),
    ):
        p = spawn(
            [exe, "run", "--config", str(cfg), "--no-figures", "--out", str(out)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            preexec_fn=_ignoring(*sigs),
        )
        try:
            # into the run: once the command line has set up its handlers (before that a
            # SIGTERM ends the process as the system's default, with nothing written)
            deadline = time.monotonic() + 120
            while not handles(p.pid, signal.SIGTERM) and time.monotonic() < deadline:
                time.sleep(0.01)
            assert handles(p.pid, signal.SIGTERM)
            for s in sigs:
                os.kill(p.pid, s)
            if last is not None:
                os.kill(p.pid, last)
            assert p.wait(timeout=300) == status, read_all(p.stderr, 10)
            err = read_all(p.stderr, 10)
        finally:
            kill_group(p)
        assert "Traceback" not in err
        if status:
            assert err.strip() == "rrr-pin run: terminated (SIGTERM)"
        else:
            assert (out / "summary.json").is_file()
