"""The options of the command line: the range of every numeric option
(:data:`OPTION_BOUNDS`), the argparse types that read them, and their check once the command
line is parsed (:func:`check_options`)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Dict, Tuple

from ..errors import ConfigError, format_value
from ..params import BOUNDS, Bound, check_number

__all__ = [
    "MAX_SUBSTEPS",
    "OPTION_BOUNDS",
    "bounded",
    "bounded_list",
    "check_options",
    "path_type",
]

#: Most integration substeps per dt of ``validate`` and ``track`` (a run of 1000 rows at
#: 64 substeps takes tens of seconds; the default 8 reproduces a plan to ~1e-12 m).
MAX_SUBSTEPS = 64
_SUBSTEPS = Bound(1, MAX_SUBSTEPS, "", positive=True, integer=True)
_WORKERS = Bound(1, 4096, "", positive=True, integer=True)
_TAU = Bound(1e-9, 1e12, "N m")
_FORCE = Bound(1e-9, 1e12, "N")
# Gains: the integrator's stability bounds them further for the run's dt and the substeps
# (rrr_pin.tracking.check_gains, refused with the stable range once the run is read).
_KP = Bound(0.0, 1e12, "1/s^2", positive=False)
_KD = Bound(0.0, 1e6, "1/s", positive=False)

#: The options of ``run`` that override a configuration key: (command, flag) -> the key.
_OVERRIDES: Dict[Tuple[str, str], str] = {
    ("run", "--lambda"): "redundancy.lambda",
    ("run", "--sdot-max"): "redundancy.sdot_max",
    ("run", "--stroke"): "redundancy.stroke",
    ("run", "--sddot-max"): "redundancy.sddot_max",
    ("run", "--force-weight"): "redundancy.force_weight",
    ("run", "--max-iterations"): "redundancy.max_iterations",
}

#: The range of every numeric option of every command: (command, flag) -> its
#: :class:`~rrr_pin.params.Bound`. A value outside it is refused in one line naming the
#: option and the range (status 2); the options that override a configuration key
#: take the key's bound (:data:`rrr_pin.params.BOUNDS`). A list option (``--speeds``,
#: ``--tau-max`` of the studies) bounds each of its values. A new numeric option gets its
#: entry here (tests/test_cli.py walks the parser).
OPTION_BOUNDS: Dict[Tuple[str, str], Bound] = {
    **{option: BOUNDS[key] for option, key in _OVERRIDES.items()},
    ("validate", "--substeps"): _SUBSTEPS,
    ("sweep", "--workers"): _WORKERS,
    ("track", "--tau-max"): _TAU,
    ("track", "--kp"): _KP,
    ("track", "--kd"): _KD,
    ("track", "--f-max"): _FORCE,
    ("track", "--substeps"): _SUBSTEPS,
    ("study torque-limit", "--speeds"): BOUNDS["trajectory.speed"],
    ("study torque-limit", "--tau-max"): _TAU,
    # (= studies.torque_limit.MAX_REFINE, which that module documents; tested equal)
    ("study torque-limit", "--refine"): Bound(0, 50, "", positive=False, integer=True),
    ("study torque-limit", "--workers"): _WORKERS,
    ("study tracking", "--speeds"): BOUNDS["trajectory.speed"],
    ("study tracking", "--tau-max"): _TAU,
    ("study tracking", "--kp"): _KP,
    ("study tracking", "--kd"): _KD,
    ("study tracking", "--f-max"): _FORCE,
    ("study tracking", "--substeps"): _SUBSTEPS,
    ("study tracking", "--threshold"): Bound(1e-12, 1.0, "m"),
    ("study tracking", "--workers"): _WORKERS,
    ("study design", "--ms"): BOUNDS["robot.ms"],
    ("study design", "--sdot-max"): BOUNDS["redundancy.sdot_max"],
    ("study design", "--sddot-max"): BOUNDS["redundancy.sddot_max"],
    ("study design", "--stroke"): BOUNDS["redundancy.stroke"],
    ("study design", "--speeds"): BOUNDS["trajectory.speed"],
    # (= studies.design_grid.MAX_REFINE_DESIGNS; tested equal)
    ("study design", "--refine"): Bound(0, 1000, "", positive=False, integer=True),
    ("study design", "--target"): _TAU,
    ("study design", "--workers"): _WORKERS,
}


#: Options whose range the parser itself checks (a usage error, as before the table):
#: the study grids' lists and the bisection count; every other bound is checked once the
#: command line is parsed (:func:`check_options`: a ConfigError naming the option).
_IN_PARSER = {
    ("study torque-limit", "--refine"),
    ("study torque-limit", "--speeds"),
    ("study torque-limit", "--tau-max"),
    ("study tracking", "--speeds"),
    ("study tracking", "--tau-max"),
    ("study design", "--ms"),
    ("study design", "--sdot-max"),
    ("study design", "--sddot-max"),
    ("study design", "--stroke"),
    ("study design", "--speeds"),
    ("study design", "--refine"),
    ("study design", "--target"),
}


def _check_option(command: str, flag: str, value: object) -> None:
    """Check one value of an option against its bound (ArgumentTypeError, without the
    flag: argparse names it)."""
    try:
        check_number(flag, value, OPTION_BOUNDS[(command, flag)])
    except ConfigError as e:
        raise argparse.ArgumentTypeError(str(e).split(": ", 1)[-1]) from None


def bounded(command: str, flag: str):
    """The argparse type of a numeric option: a number (an integer where its
    OPTION_BOUNDS entry says so); its range is checked by the parser for the options of
    :data:`_IN_PARSER`, else by :func:`check_options`."""
    bound = OPTION_BOUNDS[(command, flag)]

    def convert(text: str):
        try:
            value = int(text) if bound.integer else float(text)
        except ValueError:
            kind = "an integer" if bound.integer else "a number"
            raise argparse.ArgumentTypeError(f"must be {kind}, got {format_value(text)}") from None
        if (command, flag) in _IN_PARSER:
            _check_option(command, flag, value)
        return value

    convert.__name__ = "integer" if bound.integer else "number"
    convert.option_bound = (command, flag)  # type: ignore[attr-defined]
    return convert


#: argparse destinations that are not the flag's name.
_DESTS = {"--lambda": "lam"}


def check_options(args: argparse.Namespace) -> None:
    """Check every numeric option given to the parsed command against its bound.

    Raises:
        ConfigError: A value outside its range, naming the option and the range
            (status 2).
    """
    command = " ".join(c for c in (args.command, getattr(args, "study", None)) if c)
    for (cmd, flag), bound in OPTION_BOUNDS.items():
        if cmd != command or (cmd, flag) in _IN_PARSER:
            continue
        value = getattr(args, _DESTS.get(flag, flag[2:].replace("-", "_")), None)
        # an override names its key too: the message reads as the configuration's would
        name = f"{flag} ({_OVERRIDES[cmd, flag]})" if (cmd, flag) in _OVERRIDES else flag
        for v in value if isinstance(value, list) else [value]:
            if v is not None:
                check_number(name, v, bound)


def bounded_list(command: str, flag: str, parse, what: str):
    """The argparse type of a list option: ``parse(text)``, each value within its bound."""

    def convert(text: str):
        try:
            values = parse(text)
        except ValueError as e:
            raise argparse.ArgumentTypeError(f"{what}: {e}") from None
        for v in values:
            _check_option(command, flag, v)
        return values

    convert.__name__ = what
    convert.option_bound = (command, flag)  # type: ignore[attr-defined]
    return convert


def path_type(text: str) -> Path:
    """argparse type of every path argument: a path, never the empty string (which
    ``Path`` would read as the current folder)."""
    if text == "":
        raise argparse.ArgumentTypeError("must not be empty")
    return Path(text)
