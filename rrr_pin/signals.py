"""Signal handlers installed for the length of a block, the previous ones restored after it.

The command line turns SIGTERM and SIGHUP into exceptions so cleanup runs (and exits with
128 + the signal number), ``rrr-pin viz`` stops its live server on them, and the result
folder writer holds SIGINT, SIGTERM and SIGHUP back while it swaps a result in
(:func:`interrupts_deferred`). All three install their handlers with
:func:`signal_handlers`. The global method's compiled kernels run with the interrupts
deferred too: a SIGTERM whose handler raised while a numba kernel was being entered or
left crashed `rrr-pin run --method global` with a segmentation fault (2 of 14 tries, the
signal 0.9-1.4 s into the run) where it must exit with status 143. So does numba's
import and the building of each kernel: a handler raising inside one of llvmlite's
constructors left a half-built object that failed again at exit.

Inside the command line (and ``rrr-pin viz``'s live server), every C extension module
loads with the interrupts deferred too (:func:`extension_imports_deferred`): the package
imports matplotlib, meshcat, MuJoCo and Dask when a command first needs them, and a
SIGTERM whose handler raised while matplotlib's ``ft2font`` (pybind11) was loading aborted
the interpreter at exit ("Fatal Python error: PyThreadState_Get", status -6; once in CI,
the signal 0.7 s into a global run) where it must exit with status 143.

A signal that is ignored (SIG_IGN) when a block starts stays ignored inside it: POSIX
manners, so ``nohup rrr-pin run`` (SIGHUP ignored) or a job that a shell started in the
background (SIGINT ignored) is not ended by the signal its starter chose to ignore.

Python delivers signals only to the main thread, and :func:`signal.signal` may only be
called there, so outside it :func:`signal_handlers` installs nothing (the block runs with
whatever the process has). Signals the platform lacks (SIGHUP on Windows) are skipped.
"""

from __future__ import annotations

import contextlib
import importlib.machinery
import signal
import sys
import threading
from types import FrameType
from typing import Any, Callable, Collection, Dict, Iterator, List, Mapping, Optional

try:
    # the C functions behind signal.signal and signal.getsignal: those wrap every call in
    # conversions to and from enums, which for a function handler raise and catch a
    # ValueError (measured: 92 against 29 us for an interrupts_deferred block, which
    # the global method enters once per SCP iteration)
    from _signal import getsignal as _getsignal  # type: ignore[import-not-found]
    from _signal import signal as _setsignal
except ImportError:  # another Python implementation
    _getsignal, _setsignal = signal.getsignal, signal.signal

__all__ = [
    "Handler",
    "INTERRUPT_SIGNALS",
    "TERMINATION_SIGNALS",
    "extension_imports_deferred",
    "interrupts_deferred",
    "signal_handlers",
]

#: A Python-level signal handler: ``handler(signum, frame)``.
Handler = Callable[[int, Optional[FrameType]], Any]

#: The signals that ask a process to end (``kill``, a closed terminal, CI cancellation).
TERMINATION_SIGNALS = ("SIGTERM", "SIGHUP")

#: The termination signals and Ctrl-C.
INTERRUPT_SIGNALS = ("SIGINT", *TERMINATION_SIGNALS)


def _python_default(sig: int) -> Any:
    """The handler a signal has when nothing else set one (Python's own for SIGINT)."""
    return signal.default_int_handler if sig == signal.SIGINT else signal.SIG_DFL


@contextlib.contextmanager
def signal_handlers(
    handlers: Mapping[str, Handler], *, only_over_default: Collection[str] = ()
) -> Iterator[Dict[int, Any]]:
    """Install signal handlers inside the block; on leaving it (normally or by an
    exception) put back the handlers that were there before.

    Args:
        handlers: Signal name (``"SIGTERM"``) -> handler. Names the platform lacks are
            skipped.
        only_over_default: Names whose handler is installed only if the signal still has
            Python's default one (``signal.default_int_handler`` for SIGINT, SIG_DFL for
            the others): a handler set by whoever called us (an embedding program, a test
            runner) is left in place. A signal set to be ignored is never replaced,
            whether named here or not.

    Yields:
        Signal number -> the handler it had before, for each signal whose handler was
        replaced (empty outside the main thread).
    """
    old: Dict[int, Any] = {}
    try:
        if threading.current_thread() is threading.main_thread():
            for name, handler in handlers.items():
                sig = getattr(signal, name, None)
                if sig is None:
                    continue
                previous = _getsignal(sig)
                # (==: the raw functions give SIG_DFL / SIG_IGN as plain ints)
                if previous == signal.SIG_IGN:
                    continue
                if name in only_over_default and previous != _python_default(sig):
                    continue
                # recorded before the swap, so a signal arriving between these two lines
                # (whose handler may raise) still leaves the restore below complete
                old[sig] = previous
                _setsignal(sig, handler)
        yield dict(old)
    finally:
        for sig, previous in old.items():
            _setsignal(sig, previous)


#: How many interrupts_deferred blocks the main thread is inside.
_deferring = [0]


@contextlib.contextmanager
def interrupts_deferred() -> Iterator[None]:
    """SIGINT, SIGTERM and SIGHUP wait until the block ends (then take effect: the first
    one is raised again, to the handlers put back), so what the block does is never cut
    in two. A no-op outside the main thread, and inside another such block (whose end
    they then wait for: a nested block costs nothing, where swapping the handlers takes
    ~30 us)."""
    main = threading.current_thread() is threading.main_thread()
    if not main or _deferring[0]:
        yield
        return
    pending: List[int] = []

    def hold(signum: int, frame: Any) -> None:
        pending.append(signum)

    _deferring[0] += 1
    try:
        with signal_handlers(dict.fromkeys(INTERRUPT_SIGNALS, hold)):
            yield
    finally:
        _deferring[0] -= 1
        if pending:
            signal.raise_signal(pending[0])


def _is_extension(spec: Any) -> bool:
    return isinstance(getattr(spec, "loader", None), importlib.machinery.ExtensionFileLoader)


@contextlib.contextmanager
def extension_imports_deferred() -> Iterator[None]:
    """Inside the block, each C extension module imported for the first time is loaded
    with SIGINT, SIGTERM and SIGHUP deferred (:func:`interrupts_deferred`), from its
    initialisation until it is in ``sys.modules``: a handler that raises then takes
    effect in the code that asked for the import. Pure Python modules load as before (an
    interrupted one is simply not imported). A no-op outside the main thread (signals
    reach only the main thread) and in a nested block.

    The deferral must span the whole load, not only the initialisation: matplotlib's
    ``ft2font`` (pybind11) keeps Python objects in a C++ static map, and when a raise
    between its initialisation and its entry in ``sys.modules`` dropped the new module,
    that map's destructor freed them after the interpreter had gone, at the process's
    exit ("Fatal Python error: PyThreadState_Get", status -6). The one step of the
    import system that spans it is ``importlib._bootstrap._load_unlocked(spec)`` (the
    same in Python 3.10 to 3.13), which the import looks up at each call: it is wrapped
    for the block's length and put back after. Where the import system has no such
    function the block does nothing.
    """
    bootstrap = sys.modules.get("_frozen_importlib")
    load = getattr(bootstrap, "_load_unlocked", None)
    if load is None or getattr(load, "_defers_extensions", False):
        yield
        return

    def load_deferring(spec: Any) -> Any:
        if _is_extension(spec):
            with interrupts_deferred():
                return load(spec)
        return load(spec)

    load_deferring._defers_extensions = True  # type: ignore[attr-defined]
    bootstrap._load_unlocked = load_deferring  # type: ignore[union-attr]
    try:
        yield
    finally:
        bootstrap._load_unlocked = load  # type: ignore[union-attr]
