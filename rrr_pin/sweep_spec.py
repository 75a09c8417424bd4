"""Sweep specifications: the TOML file, its grid and the validated cases.

A sweep specification is a TOML file with two tables::

    [base]                      # a normal configuration ...
    config = "paper.toml"       # ... from a file (relative to the spec file), and/or
    [base.trajectory]           # ... inline tables, which override the file's keys
    dt = 0.01

    [grid]                      # dotted keys -> lists of values
    "robot.ms" = [1.5, 3.0]
    "redundancy.method" = ["qp", "slsqp"]

The cases are the Cartesian product of the grid, in a deterministic order (the grid
keys in file order, the last key varying fastest). Every case is validated with
:func:`~rrr_pin.params.config_from_dict` before anything runs.

Case identity: ``case`` is the first 12 hex digits of the SHA-256 of the canonical JSON
of ``Config.to_dict()`` (keys sorted, no whitespace, every integer written as a float so
that ``ms = 3`` and ``ms = 3.0`` are the same case). Two grid points giving the same
configuration are a specification error. A case's inputs are more than its configuration:
the files it names (``trajectory.motion``, ``trajectory.file``) are read when it runs, so
:func:`inputs_key` (sweep.csv's ``inputs_sha256``) digests the configuration together
with the SHA-256 of every such file's bytes; a resumed row is kept only when it is equal.

A grid has at most :data:`MAX_CASES` cases, counted before any is built.

Any robot kind sweeps (the 3-RRR, the five-bar, a ``urdf`` robot): sweep.csv's
per-actuator columns are those of the base robot's actuator count
(``Mechanism.sizes.actuated``), so every case has the base's kind and actuator count; a
grid over ``robot.kind``, or one whose values change the count (a ``urdf`` robot's
``actuated``), is a specification error.

The engine that runs the cases is :mod:`rrr_pin.sweep`.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Mapping, NamedTuple, Optional, Sequence, Tuple, Union

from . import robots
from .errors import ConfigError, format_value
from .params import FILE_KEYS, ROBOT_KIND, read_toml
from .provenance import sha256_of

__all__ = [
    "Case",
    "MAX_CASES",
    "SweepSpec",
    "case_hash",
    "expand_cases",
    "file_digest",
    "input_files",
    "inputs_key",
    "load_spec",
    "spec_from_dict",
]

#: Most cases of a grid (the product of its value lists' lengths, counted before any case
#: is built). Each case is validated before the sweep starts (about 0.1 ms), takes one row
#: of sweep.csv (about 250 bytes) and a run of several milliseconds (6-7 ms for the
#: shortest in scripts/bench_sweep.py, far more for a paper-sized global run): 100,000
#: cases are already about 10 s of validation and hours of runs, so a grid past it is a
#: mistake (more keys or longer lists than meant), refused at once.
MAX_CASES = 100_000

_SPEC_TABLES = ("base", "grid")
_CONFIG_TABLES = ("robot", "trajectory", "redundancy")


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep specification.

    Attributes:
        base: Base configuration as a TOML-shaped dictionary (file and inline tables merged).
        grid: ``(dotted key, values)`` pairs in file order; each values tuple is non-empty.
        source: The specification file, for messages.
        kind: The base robot's ``[robot] kind``; every case has it (default: the
            default robot's, :data:`rrr_pin.params.ROBOT_KIND`).
        actuated: The base robot's actuator count (sweep.csv's ``peak_tau1..N`` ...);
            every case has it (default: the default robot's). :func:`spec_from_dict`
            gives both from the base configuration.
    """

    base: Mapping[str, Any]
    grid: Tuple[Tuple[str, Tuple[Any, ...]], ...]
    source: Optional[str] = None
    kind: str = ROBOT_KIND
    actuated: int = field(
        default_factory=lambda: robots.mechanism(robots.DEFAULT_KIND).sizes.actuated
    )

    @property
    def keys(self) -> Tuple[str, ...]:
        """The grid keys in order."""
        return tuple(k for k, _ in self.grid)

    def cases(self) -> List[Case]:
        """All cases, validated (see :func:`expand_cases`)."""
        return expand_cases(self)


class Case(NamedTuple):
    """One point of the grid.

    Attributes:
        index: 1-based position in the Cartesian product.
        case_id: 12-hex-digit hash of the full configuration.
        indices: Index of each grid key's value in its list.
        values: The grid values, in grid key order.
        config: The full configuration, ``Config.to_dict()`` form (pure data, picklable).
    """

    # shadows tuple.index (a method) on purpose: the field's name is part of the API
    index: int  # type: ignore[assignment]
    case_id: str
    indices: Tuple[int, ...]
    values: Tuple[Any, ...]
    config: Dict[str, Dict[str, Any]]


# --------------------------------------------------------------------------- spec


def _canonical(value: Any) -> Any:
    if isinstance(value, bool):
        return value
    if isinstance(value, int):
        return float(value)
    if isinstance(value, Mapping):
        return {str(k): _canonical(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_canonical(v) for v in value]
    return value


def case_hash(config_dict: Mapping[str, Any]) -> str:
    """First 12 hex digits of the SHA-256 of the canonical JSON of a configuration.

    Args:
        config_dict: ``Config.to_dict()`` output.
    """
    text = json.dumps(
        _canonical(config_dict), sort_keys=True, separators=(",", ":"), allow_nan=False
    )
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:12]


def input_files(config_dict: Mapping[str, Any]) -> Dict[str, str]:
    """The files a configuration names: dotted key -> path, for every non-empty
    ``[trajectory]`` file key (:data:`~rrr_pin.params.FILE_KEYS`).

    Args:
        config_dict: ``Config.to_dict()`` output (file names absolute).
    """
    table = config_dict.get("trajectory")
    if not isinstance(table, Mapping):
        return {}
    return {
        f"trajectory.{k}": table[k] for k in FILE_KEYS if isinstance(table.get(k), str) and table[k]
    }


def file_digest(path: Union[str, Path]) -> str:
    """SHA-256 (hex) of a file's bytes, read in blocks; for a file that cannot be read,
    ``"unreadable: <reason>"`` (a key no run's digest equals, so its row is recomputed).

    Args:
        path: The file.
    """
    try:
        return sha256_of(path)
    except OSError as e:
        return f"unreadable: {e.strerror or e}"


def inputs_key(config_dict: Mapping[str, Any], digests: Mapping[str, str]) -> str:
    """SHA-256 (hex) of everything a case's result depends on: the canonical JSON of its
    configuration (as in :func:`case_hash`) and the digest of each file it names.

    Args:
        config_dict: ``Config.to_dict()`` output.
        digests: Dotted file key (:func:`input_files`) -> SHA-256 of the file's bytes.
    """
    text = json.dumps(
        {"config": _canonical(config_dict), "files": dict(digests)},
        sort_keys=True,
        separators=(",", ":"),
        allow_nan=False,
    )
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _merge(base: Dict[str, Any], over: Mapping[str, Any]) -> Dict[str, Any]:
    out = copy.deepcopy(base)
    for table, value in over.items():
        if isinstance(value, Mapping) and isinstance(out.get(table), Mapping):
            out[table] = {**out[table], **copy.deepcopy(dict(value))}
        else:
            out[table] = copy.deepcopy(value)
    return out


def spec_from_dict(
    data: Mapping[str, Any],
    source: Optional[str] = None,
    base_dir: Optional[Union[str, Path]] = None,
) -> SweepSpec:
    """Build and check a :class:`SweepSpec` from a TOML-shaped dictionary.

    Args:
        data: ``{"base": {...}, "grid": {...}}``.
        source: Specification file name, for messages.
        base_dir: Folder against which ``base.config`` is resolved (default: cwd).

    Raises:
        ConfigError: Unknown table, bad ``base`` (including its configuration file),
            grid key not of the form ``table.key``, empty or non-list value list.
    """
    if not isinstance(data, Mapping):
        raise ConfigError("sweep specification must be a table", source=source)
    for table in data:
        if table not in _SPEC_TABLES:
            raise ConfigError(
                "unknown table (expected base and grid)", key=str(table), source=source
            )
    base_in = data.get("base", {})
    if not isinstance(base_in, Mapping):
        raise ConfigError("must be a table", key="base", source=source)
    base_in = dict(base_in)
    base: Dict[str, Any] = {}
    if "config" in base_in:
        ref = base_in.pop("config")
        if not isinstance(ref, str) or not ref:
            raise ConfigError(
                f"must be a file path, got {format_value(ref)}", key="base.config", source=source
            )
        path = Path(ref)
        if not path.is_absolute() and base_dir is not None:
            path = Path(base_dir) / path
        from .params import config_from_dict, resolve_file_keys

        base = resolve_file_keys(read_toml(path, "base configuration file"), path.parent)

        config_from_dict(base, source=str(path))
    for table in base_in:
        if table not in _CONFIG_TABLES:
            raise ConfigError(
                f"unknown key (expected config, {', '.join(_CONFIG_TABLES)})",
                key=f"base.{table}",
                source=source,
            )
    if base_dir is not None:  # inline file names are relative to the specification
        from .params import resolve_file_keys

        base_in = resolve_file_keys(base_in, base_dir)
    base = _merge(base, base_in)
    from .params import config_from_dict

    try:
        base_cfg = config_from_dict(base)
    except ConfigError as e:
        raise ConfigError(str(e), key="base", source=source) from None
    # sweep.csv's per-actuator columns are the base robot's
    kind, actuated = base_cfg.kind, base_cfg.mechanism.sizes.actuated

    grid_in = data.get("grid", {})
    if not isinstance(grid_in, Mapping):
        raise ConfigError("must be a table", key="grid", source=source)
    grid: List[Tuple[str, Tuple[Any, ...]]] = []
    for key, values in grid_in.items():
        if isinstance(values, Mapping):
            raise ConfigError(
                f'grid keys must be quoted dotted names ("{key}.name" = [...]), not a sub-table',
                key=f"grid.{key}",
                source=source,
            )
        parts = str(key).split(".")
        if len(parts) != 2 or parts[0] not in _CONFIG_TABLES or not parts[1]:
            raise ConfigError(
                f"grid key must be TABLE.KEY with TABLE one of {', '.join(_CONFIG_TABLES)}",
                key=f"grid.{key}",
                source=source,
            )
        if parts == ["robot", "kind"]:
            raise ConfigError(
                "a sweep's cases share one robot kind (sweep.csv has its actuators' "
                f"columns): set [base.robot] kind = {format_value(kind)} and sweep its "
                "other keys, one sweep per kind",
                key=f"grid.{key}",
                source=source,
            )
        if not isinstance(values, list) or not values:
            raise ConfigError(
                f"must be a non-empty list of values, got {format_value(values)}",
                key=f"grid.{key}",
                source=source,
            )
        grid.append((str(key), tuple(values)))
    return SweepSpec(base=base, grid=tuple(grid), source=source, kind=kind, actuated=actuated)


def load_spec(path: Union[str, Path]) -> SweepSpec:
    """Read a sweep specification TOML file (``base.config`` is relative to it).

    Raises:
        ConfigError: Missing or malformed file, bad specification.
    """
    p = Path(path)
    data = read_toml(p, "sweep specification")
    return spec_from_dict(data, source=str(p), base_dir=p.parent)


def _describe(keys: Sequence[str], values: Sequence[Any]) -> str:
    return ", ".join(f"{k}={format_value(v)}" for k, v in zip(keys, values, strict=True))


def expand_cases(spec: SweepSpec) -> List[Case]:
    """The Cartesian product of the grid, every case validated.

    Order: grid keys in file order, the last key varying fastest. An empty grid gives
    one case (the base).

    Raises:
        ConfigError: More than :data:`MAX_CASES` cases (counted first); a case's
            configuration is invalid (the message names the case number, its grid values
            and the key; ``key`` is the offending dotted key); two cases are the same
            configuration; or a case's robot is of another kind or actuator count than
            the base's (key ``grid``).
    """
    from .params import config_from_dict

    keys = spec.keys
    ranges = [range(len(v)) for _, v in spec.grid]
    total = math.prod(len(r) for r in ranges) if ranges else 1
    if total > MAX_CASES:
        sizes = " x ".join(str(len(r)) for r in ranges)
        raise ConfigError(
            f"{sizes} = {total:,} cases; at most {MAX_CASES:,}: shorten the value lists",
            key="grid",
            source=spec.source,
        )
    cases: List[Case] = []
    seen: Dict[str, int] = {}
    bad: List[Tuple[int, ConfigError, Tuple[Any, ...]]] = []
    for n, idx in enumerate(itertools.product(*ranges), start=1):
        values = tuple(spec.grid[j][1][i] for j, i in enumerate(idx))
        data = copy.deepcopy(dict(spec.base))
        for key, value in zip(keys, values, strict=True):
            table, name = key.split(".")
            data.setdefault(table, {})
            data[table] = {**data[table], name: copy.deepcopy(value)}
        try:
            cfg = config_from_dict(data)
        except ConfigError as e:
            bad.append((n, e, values))
            continue
        actuated = cfg.mechanism.sizes.actuated
        if cfg.kind != spec.kind or actuated != spec.actuated:
            raise ConfigError(
                f"case {n} ({_describe(keys, values)}) is a {format_value(cfg.kind)} robot "
                f"with {actuated} actuators, the base a {format_value(spec.kind)} with "
                f"{spec.actuated}: a sweep's cases share its robot's sweep.csv columns",
                key="grid",
                source=spec.source,
            )
        cdict = cfg.to_dict()
        cid = case_hash(cdict)
        if cid in seen:
            raise ConfigError(
                f"cases {seen[cid]} and {n} ({_describe(keys, values)}) are the same configuration",
                key="grid",
                source=spec.source,
            )
        seen[cid] = n
        cases.append(Case(n, cid, tuple(idx), values, cdict))
    if bad:
        first, cause, first_values = bad[0]
        more = f" (and {len(bad) - 1} more bad case(s))" if len(bad) > 1 else ""
        err = ConfigError(
            f"case {first} of {total} ({_describe(keys, first_values)}): {cause}{more}",
            source=spec.source,
        )
        err.key = cause.key
        raise err
    return cases
