"""The entry point: the parsed command run under the signal handlers, and every way it
can end mapped to one line on stderr and the exit status of :mod:`rrr_pin.cli`."""

from __future__ import annotations

import argparse
import signal
import sys
import traceback
from typing import Dict, List, Optional, Sequence

from ..errors import Interrupted, RRRError
from ..signals import TERMINATION_SIGNALS, Handler, extension_imports_deferred, signal_handlers
from .options import check_options
from .parser import build_parser

__all__ = ["EXIT_BROKEN_PIPE", "main"]

#: Exit status when stdout's reader has gone (a shell's 128 + SIGPIPE).
EXIT_BROKEN_PIPE = 141


#: The signal received during this command, if any. A signal raises its exception at the
#: next bytecode, which may be inside a C++ extension's argument conversion (matplotlib's
#: Agg) that turns it into another exception (a TypeError): the record still tells.
_signal_received: List[int] = []


def _on_termination(signum: int, frame: object) -> None:
    _signal_received.append(signum)
    raise Interrupted(signum)


def _on_sigint(signum: int, frame: object) -> None:
    _signal_received.append(signum)
    raise KeyboardInterrupt


def _interrupted_status(command: str) -> Optional[int]:
    """Status and one line for a command ended by a signal, if one was received."""
    if not _signal_received:
        return None
    signum = _signal_received[0]
    if signum == signal.SIGINT:
        print(f"rrr-pin {command}: interrupted (SIGINT)", file=sys.stderr)
    else:
        print(f"rrr-pin {command}: terminated ({signal.Signals(signum).name})", file=sys.stderr)
    return 128 + int(signum)


def _stdout_broken() -> bool:
    """Whether stdout is a pipe whose reader has gone (poll reports an error on it)."""
    import select

    try:
        fd = sys.stdout.fileno()
        poller = select.poll()
        poller.register(fd, select.POLLOUT)
        return any(ev & (select.POLLERR | select.POLLHUP) for _, ev in poller.poll(0))
    except (OSError, ValueError, AttributeError):
        return False


def _silence_stdout() -> None:
    """Point stdout at /dev/null so the interpreter's last flush does not fail again."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):
        pass


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of the ``rrr-pin`` console script; returns the exit status.

    SIGTERM and SIGHUP raise :class:`~rrr_pin.errors.Interrupted` (like Ctrl-C raises
    KeyboardInterrupt), so every command cleans up what it created; the status is then
    128 + the signal number (130 for SIGINT, 143 for SIGTERM, 129 for SIGHUP).
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    _signal_received.clear()
    handlers: Dict[str, Handler] = dict.fromkeys(TERMINATION_SIGNALS, _on_termination)
    handlers["SIGINT"] = _on_sigint
    # Ctrl-C keeps a handler an embedding program set; ours only replaces Python's own.
    # An extension module whose load one of them cuts aborts the interpreter at exit.
    with signal_handlers(handlers, only_over_default=("SIGINT",)):
        with extension_imports_deferred():
            return _run_command(args)


def _run_command(args: argparse.Namespace) -> int:
    """Run the parsed command; errors and signals -> one line on stderr and the status."""
    try:
        check_options(args)
        return int(args.func(args) or 0)
    except RRRError as e:
        status = _interrupted_status(args.command)
        if status is not None:  # a signal surfaced as a wrapped backend error
            return status
        if args.debug:
            traceback.print_exc()
        print(f"rrr-pin {args.command}: error: {e}", file=sys.stderr)
        return e.exit_code
    except KeyboardInterrupt as e:
        if isinstance(e, Interrupted):
            name = signal.Signals(e.signum).name
            print(f"rrr-pin {args.command}: terminated ({name})", file=sys.stderr)
            return e.exit_code
        print(f"rrr-pin {args.command}: interrupted (SIGINT)", file=sys.stderr)
        return 130
    except BrokenPipeError as e:
        status = _interrupted_status(args.command)
        if status is not None:
            return status
        if _stdout_broken():  # the reader of our output left (``| head``): not an error
            _silence_stdout()
            return EXIT_BROKEN_PIPE
        return _internal_error(args, e)
    except Exception as e:  # a bug, not bad input: still one line, the trace on request
        status = _interrupted_status(args.command)
        if status is not None:  # a signal surfaced as another exception
            return status
        return _internal_error(args, e)


def _internal_error(args: argparse.Namespace, e: BaseException) -> int:
    """A bug, not bad input: one line (the traceback with ``--debug``), status 1."""
    if args.debug:
        traceback.print_exc()
    print(
        f"rrr-pin {args.command}: internal error: {type(e).__name__}: {e} "
        "(rerun with --debug for the traceback)",
        file=sys.stderr,
    )
    return 1
