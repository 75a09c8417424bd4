"""Command line: ``rrr-pin run``, ``torques``, ``validate``, ``viz``, ``sweep``, ``track``,
``study``.

Argument parsing, mapping errors to exit statuses, progress bars; nothing else. One module
per concern: :mod:`~rrr_pin.cli.options` (the numeric options' ranges and types),
:mod:`~rrr_pin.cli.parser` (the parser), :mod:`~rrr_pin.cli.entry` (``main``: signals and
errors -> status), and the commands by family: :mod:`~rrr_pin.cli.runs` (``torques``,
``run``), :mod:`~rrr_pin.cli.replays` (``validate``, ``viz``, ``track``),
:mod:`~rrr_pin.cli.studies` (``sweep``, ``study``).

Exit statuses: 0 success; 1 other rrr_pin error (missing optional extra, sweep engine);
2 configuration (and usage); 3 kinematics (unreachable pose, singularity); 4 infeasible
limits; 5 solver failure; 6 input file; 7 output cannot be written; 8 model (URDF);
9 validation past its tolerance; 10 sweep finished with failed cases; 129, 130, 143
terminated by SIGHUP, SIGINT (Ctrl-C), SIGTERM (128 + the signal number, after cleaning
up); 141 the reader of the output pipe left early (``rrr-pin run | head``: quiet, the
results are complete). One table of them for every command, what each command
guarantees and the range of every numeric option (:data:`OPTION_BOUNDS`):
docs/commands.md.
"""

from __future__ import annotations

from .entry import EXIT_BROKEN_PIPE, main
from .options import MAX_SUBSTEPS, OPTION_BOUNDS, check_options
from .parser import build_parser

__all__ = [
    "EXIT_BROKEN_PIPE",
    "MAX_SUBSTEPS",
    "OPTION_BOUNDS",
    "build_parser",
    "check_options",
    "main",
]
