"""rrr_pin.signals.signal_handlers: handlers installed inside the block and the previous
ones back after it, whether it ends normally or by an exception; delivery checked with
real signals (SIGUSR1, SIGUSR2: nothing else in the test process uses them)."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading

import pytest
from children import last_json, python_child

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
    out = python_child(_AUDIT, str(tmp_path), timeout_s=600)
    assert out.returncode == 0, out.stderr[-2000:]
    counts = last_json(out)
    assert counts["seen"].get("Dispatcher.compile", 0) > 10, counts
    assert counts["seen"].get("TargetMachine", 0) >= 1, counts
    assert counts["open"] == {}, counts


_EXTENSION_SIGNAL = r"""
import contextlib, importlib, importlib.machinery, json, signal, sys
signal.signal(signal.SIGTERM, signal.SIG_DFL)  # (whatever the suite inherited)
from rrr_pin.signals import extension_imports_deferred, signal_handlers

def extension_init(frame):  # the extension whose ExtensionFileLoader.create_module runs
    while frame is not None:
        code = frame.f_code
        if (
            code.co_name == "create_module"
            and "bootstrap_external" in code.co_filename
            and isinstance(frame.f_locals.get("self"), importlib.machinery.ExtensionFileLoader)
        ):
            return frame.f_locals["spec"].name
        frame = frame.f_back
    return None

class Stop(Exception):
    pass

landed, sent = [], []

def handler(signum, frame):
    landed.append(extension_init(frame))
    raise Stop

def tracer(frame, event, arg):  # the first Python call made by an extension's init
    if event == "call" and not sent and extension_init(frame) == sys.argv[2]:
        sent.append(extension_init(frame))
        sys.settrace(None)
        signal.raise_signal(signal.SIGTERM)
    return None

deferred = extension_imports_deferred() if sys.argv[1] == "1" else contextlib.nullcontext()
raised = None
with signal_handlers({"SIGTERM": handler}), deferred:
    try:
        sys.settrace(tracer)
        importlib.import_module("matplotlib.backends.backend_agg")
    except BaseException as e:
        raised = type(e).__name__
    finally:
        sys.settrace(None)
print(json.dumps({"sent": sent, "landed": landed, "raised": raised}), flush=True)
"""


@pytest.mark.parametrize("deferred", [False, True])
def test_a_signal_never_lands_inside_an_extension_init(deferred):
    """A SIGTERM raised from the first Python call that matplotlib's ``ft2font`` makes
    as it initialises (a pybind11 module, imported fresh in a child). Without
    :func:`extension_imports_deferred` its handler runs inside that initialisation (the
    control: the test does reach the window). With it the handler runs once the module
    is loaded, the import fails with the handler's exception in the importing code, and
    the child exits normally; deferring only the initialisation still aborted at exit
    ("Fatal Python error: PyThreadState_Get", status -6, as in CI)."""
    out = python_child(
        _EXTENSION_SIGNAL, "1" if deferred else "0", "matplotlib.ft2font", timeout_s=120
    )
    if not deferred:
        got = last_json(out) if out.stdout.strip() else {}
        assert got.get("landed") == got.get("sent") or "initialization failed" in out.stderr, (
            out.returncode,
            out.stdout,
            out.stderr[-2000:],
        )
        return
    assert out.returncode == 0, out.stderr[-2000:]
    assert "Fatal Python error" not in out.stderr
    got = last_json(out)
    assert len(got["sent"]) == 1 and got["landed"] == [None], got
    assert got["raised"] == "Stop", got


def test_extension_imports_deferred_puts_the_import_system_back():
    """The block wraps one step of the import system and restores it; a nested block
    wraps nothing more; pure Python modules load unchanged inside."""
    import _frozen_importlib as bootstrap
    import importlib

    from rrr_pin.signals import extension_imports_deferred

    before = bootstrap._load_unlocked
    with extension_imports_deferred():
        wrapped = bootstrap._load_unlocked
        assert wrapped is not before
        with extension_imports_deferred():
            assert bootstrap._load_unlocked is wrapped
        assert bootstrap._load_unlocked is wrapped
        assert importlib.import_module("json.tool").__name__ == "json.tool"
    assert bootstrap._load_unlocked is before


_EXTENSION_AUDIT = r"""
import importlib.machinery, json, sys
from rrr_pin import signals
from rrr_pin.cli import main
from rrr_pin.cli.parser import build_parser

build_parser()  # (its imports run before the command line's handlers are installed)
opened, seen = [], []
original = importlib.machinery.ExtensionFileLoader.create_module

def audited(self, spec):
    seen.append(spec.name)
    if signals._deferring[0] == 0:
        opened.append(spec.name)
    return original(self, spec)

importlib.machinery.ExtensionFileLoader.create_module = audited
out = sys.argv[1]
for argv in (
    ["run", "--method", "global", "--objective", "peak", "--out", out + "/g"],
    ["viz", out + "/g", "--html", out + "/g/scene.html"],
    ["torques", "examples/motion.csv", "-o", out + "/t.csv"],
):
    status = main(argv)
    assert status == 0, (argv, status)
print(json.dumps({"seen": seen, "open": opened}))
"""


@pytest.mark.slow
def test_commands_import_no_extension_with_interrupts_open(tmp_path):
    """Every C extension module first imported while a command runs (matplotlib's for
    the figures, meshcat's for the scene, ...) initialises with SIGINT / SIGTERM / SIGHUP
    deferred: a global run with its figures, its static scene and the inverse dynamics
    of the example motion, in a fresh process. It counts the extensions it saw, so it
    fails if its own instrumentation stops seeing them."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    out = python_child(_EXTENSION_AUDIT, str(tmp_path), timeout_s=600, cwd=root)
    assert out.returncode == 0, out.stderr[-2000:]
    got = last_json(out)
    assert any(name.startswith("matplotlib.") for name in got["seen"]), got
    assert got["open"] == [], got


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
