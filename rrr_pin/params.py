"""Parameters: frozen dataclasses with the defaults of docs/configuration.md, and TOML loading.

Three tables, ``[robot]``, ``[trajectory]`` and ``[redundancy]``; every key is
optional. Unknown keys, wrong types and out-of-range values raise
:class:`~rrr_pin.errors.ConfigError` naming the dotted key.

The bounds of the numbers (:data:`BOUNDS`, :data:`MAX_ROWS`, :func:`check_number`) are
:mod:`rrr_pin.bounds`'s, re-exported here; a motion file's time step, the run's dt when the
configuration gives none, is read by :func:`rrr_pin.motion_csv.time_step`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, Mapping, Optional, Tuple, Type, Union

# the bounds live below this module (the motion file reader uses them); re-exported here
from .bounds import (
    BOUNDS,
    MAX_CORNERS,
    MAX_ROWS,
    Bound,
    _fmt,
    check_number,
)
from .errors import ConfigError, InputFileError, format_value
from .mechanism import Mechanism
from .motion_csv import COORDINATES, time_step
from .redundancy_params import (
    METHODS,
    OBJECTIVES,
    RETURN_RULES,
    TERMINALS,
    RedundancyParams,
)
from .robots.five_bar.params import TRAJECTORY_DEFAULTS as FIVE_BAR_TRAJECTORY
from .robots.five_bar.params import FiveBarParams

# the 3-RRR's parameters live with the robot; a configuration's [robot] table holds them
from .robots.three_rrr.params import VERTEX_ANGLES_DEG, RobotParams
from .robots.urdf.params import UrdfParams
from .trajectory_params import FILE_KEYS, PATHS, TrajectoryParams, check_fields

_check_fields = check_fields  # (its name here before it moved below)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

__all__ = [
    "BOUNDS",
    "Bound",
    "Config",
    "FILE_KEYS",
    "MAX_CORNERS",
    "MAX_ROWS",
    "METHODS",
    "OBJECTIVES",
    "PATHS",
    "RETURN_RULES",
    "ROBOT_KIND",
    "ROBOT_TABLES",
    "ROBOT_TRAJECTORY_DEFAULTS",
    "RedundancyParams",
    "RobotParams",
    "RobotTable",
    "TERMINALS",
    "TrajectoryParams",
    "URDF_KEYS",
    "VERTEX_ANGLES_DEG",
    "check_number",
    "check_robot_kind",
    "config_from_dict",
    "load_config",
    "read_toml",
    "resolve_file_keys",
    "three_rrr_robot",
]

#: ``[robot] kind`` of the 3-RRR, the default (a configuration may omit it).
ROBOT_KIND = "3rrr"
#: The ``[robot]`` table of each built-in robot, by kind (``"urdf"``: a mechanism of the
#: user's own URDF, its keys :data:`URDF_KEYS`).
ROBOT_TABLES: Dict[str, Type[Any]] = {
    ROBOT_KIND: RobotParams,
    "five_bar": FiveBarParams,
    "urdf": UrdfParams,
}
#: ``[trajectory]`` defaults that depend on the robot, by kind, each the robot's own
#: (e.g. the five-bar's start, :data:`rrr_pin.robots.five_bar.params.TRAJECTORY_DEFAULTS`;
#: the 3-RRR's are the table's). A ``urdf`` robot's start is computed when the
#: configuration is read: the task frame's position at the assembled home
#: (:func:`config_from_dict`).
ROBOT_TRAJECTORY_DEFAULTS: Dict[str, Dict[str, Any]] = {"five_bar": FIVE_BAR_TRAJECTORY}
#: The keys of ``[robot]`` for ``kind = "urdf"`` (:class:`~rrr_pin.robots.urdf.UrdfParams`'
#: fields, then ``urdf_sha256``: a summary's record of the file's bytes, accepted on read
#: and checked against the file), and whether each must be given.
URDF_KEYS: Dict[str, bool] = {
    "urdf": True,
    "actuated": True,
    "internal": True,
    "task_frame": True,
    "task": False,
    "home": False,
    "urdf_sha256": False,
}
#: The parameters a configuration's ``[robot]`` holds (:data:`ROBOT_TABLES`).
RobotTable = Union[RobotParams, FiveBarParams, UrdfParams]


@dataclass(frozen=True)
class Config:
    """A whole configuration: robot, trajectory and redundancy settings."""

    robot: RobotTable = field(default_factory=RobotParams)
    trajectory: TrajectoryParams = field(default_factory=TrajectoryParams)
    redundancy: RedundancyParams = field(default_factory=RedundancyParams)

    def __post_init__(self) -> None:
        if not isinstance(self.robot, tuple(ROBOT_TABLES.values())):
            raise ConfigError(
                f"must be the parameters of a built-in robot ({', '.join(ROBOT_TABLES)}), "
                f"got {type(self.robot).__name__}",
                key="robot",
            )
        red, dt = self.redundancy, self.trajectory.dt
        if red.stroke is not None and red.stroke > self._track:
            track = (
                "the internal joints' limits allow"
                if isinstance(self.robot, UrdfParams)
                else "robot.l2 ="
            )
            raise ConfigError(
                f"must be at most the track's half-length {track} {_fmt(self._track)} m, "
                f"got {_fmt(red.stroke)}",
                key="redundancy.stroke",
            )
        # A mass at full speed brakes to rest in sdot_max / sddot_max seconds, planned step
        # by step: bounded like the rows of the run.
        steps = red.sdot_max / (red.sddot_max * dt)
        if steps > MAX_ROWS:
            raise ConfigError(
                f"{_fmt(red.sddot_max)} m/s^2 needs about {steps:.3g} steps of "
                f"trajectory.dt = {_fmt(dt)} s to stop a mass at redundancy.sdot_max = "
                f"{_fmt(red.sdot_max)} m/s; at most {MAX_ROWS:,}",
                key="redundancy.sddot_max",
            )
        if self.trajectory.path == "waypoints":
            self._check_points()

    def _check_points(self) -> None:
        """The waypoints against the robot's task: a robot with an orientation (the
        3-RRR) needs each point's phi, one without (the five-bar) takes [x, y] or phi 0
        (a path that turns phi otherwise is refused at run time, naming
        ``trajectory.phi``: this names the point)."""
        task = self.task_names
        for i, p in enumerate(self.trajectory.points):
            shown = "[" + ", ".join(_fmt(v) for v in p) + "]"
            if "phi" in task and len(p) < 3:
                raise ConfigError(
                    f"point {i} {shown} has no phi: the task of robot "
                    f"{format_value(self.kind)} is {', '.join(task)}: give each point as "
                    "[x, y, phi]",
                    key="trajectory.points",
                )
            if "phi" not in task and len(p) > 2 and p[2] != 0.0:
                raise ConfigError(
                    f"point {i} {shown} turns phi to {_fmt(p[2])} rad: robot "
                    f"{format_value(self.kind)} has no orientation (its task is "
                    f"{', '.join(task)}): give the point as [x, y] or with phi = 0",
                    key="trajectory.points",
                )

    @property
    def kind(self) -> str:
        """``[robot] kind``: which robot :attr:`robot` describes."""
        return next(k for k, cls in ROBOT_TABLES.items() if isinstance(self.robot, cls))

    @property
    def mechanism(self) -> Mechanism:
        """The robot as a :class:`~rrr_pin.mechanism.Mechanism` (its registry entry)."""
        from .robots import mechanism  # (the registry: below the configuration)

        return mechanism(self.kind, self.robot)

    @property
    def task_names(self) -> Tuple[str, ...]:
        """The robot's task coordinates (a ``urdf`` robot's ``task``, without building
        it)."""
        if isinstance(self.robot, UrdfParams):
            return tuple(self.robot.task)
        return self.mechanism.task_names

    @property
    def _track(self) -> float:
        """The whole track's half-length [m]: ``robot.l2``, or a ``urdf`` robot's
        :attr:`~rrr_pin.mechanism.Mechanism.stroke` (its internal joints' limits)."""
        if isinstance(self.robot, UrdfParams):
            return self.mechanism.stroke
        return self.robot.l2

    @property
    def stroke(self) -> float:
        """The sliders' travel [m]: ``|s_i| <= stroke`` (``redundancy.stroke``, else the
        whole track: ``robot.l2``, or a ``urdf`` robot's internal joints' limits)."""
        red = self.redundancy.stroke
        return self._track if red is None else red

    def to_dict(self) -> Dict[str, Dict[str, Any]]:
        """Plain dictionary with the TOML key names (``lambda``, not ``lambda_``)."""
        out: Dict[str, Dict[str, Any]] = {}
        for name in ("robot", "trajectory", "redundancy"):
            if name == "robot" and isinstance(self.robot, UrdfParams):
                # kind, urdf (absolute), urdf_sha256 (of the bytes read), actuated, ...
                out[name] = self.mechanism.summary_parameters()
                continue
            table = dataclasses.asdict(getattr(self, name))
            if name == "redundancy":
                table["lambda"] = table.pop("lambda_")
            if name == "robot" and self.kind != ROBOT_KIND:
                # another robot names its kind first (a 3-RRR's table is as it always was)
                table = {"kind": self.kind, **table}
            out[name] = {k: list(v) if isinstance(v, tuple) else v for k, v in table.items()}
        return out


_Table = Union[
    Type[RobotParams], Type[FiveBarParams], Type[TrajectoryParams], Type[RedundancyParams]
]
_TABLES: Dict[str, _Table] = {
    "robot": RobotParams,
    "trajectory": TrajectoryParams,
    "redundancy": RedundancyParams,
}
_RENAMES: Dict[Tuple[str, str], str] = {("redundancy", "lambda"): "lambda_"}

# Expected TOML type per key: numbers accept int or float; tuples accept arrays.
_NUMBER = (int, float)


def _expected_type(cls: _Table, name: str) -> Any:
    default = cls.__dataclass_fields__[name].default
    if isinstance(default, bool):
        return bool
    if isinstance(default, str):
        return str
    if isinstance(default, tuple):
        return list
    return _NUMBER


def _kind_of(data: Mapping[str, Any]) -> str:
    """The ``[robot] kind`` a TOML-shaped configuration gives (checked when its table is
    read), the 3-RRR's when none."""
    robot = data.get("robot")
    kind = robot.get("kind", ROBOT_KIND) if isinstance(robot, Mapping) else ROBOT_KIND
    return kind if isinstance(kind, str) else ROBOT_KIND


def three_rrr_robot(config: Config, what: str) -> RobotParams:
    """``config.robot`` when it is the 3-RRR's, for what only the 3-RRR had.

    Deprecated: every command now runs any mechanism through
    :class:`~rrr_pin.mechanism.Mechanism` (``config.mechanism``), and the package no
    longer calls this; it warns (:class:`DeprecationWarning`) and will be removed.

    Args:
        config: The configuration.
        what: What needs the 3-RRR, named in the message (e.g. ``"rrr-pin validate"``).

    Raises:
        ConfigError: Another robot (key ``robot.kind``).
    """
    import warnings

    warnings.warn(
        "rrr_pin.params.three_rrr_robot is deprecated: use config.mechanism (every "
        "command runs any mechanism)",
        DeprecationWarning,
        stacklevel=2,
    )
    if isinstance(config.robot, RobotParams):
        return config.robot
    raise ConfigError(
        f"{what} supports only the 3-RRR so far, not {format_value(config.kind)}",
        key="robot.kind",
    )


def check_robot_kind(kind: Any, source: Optional[str] = None) -> None:
    """Refuse a ``[robot] kind`` that a configuration cannot run.

    The 3-RRR (``"3rrr"``, the default) runs from a configuration; another registered
    mechanism (:mod:`rrr_pin.robots`) is planned through
    :func:`rrr_pin.redundancy.task_plan.plan_task` so far.

    Raises:
        ConfigError: Not a string, not a registered kind, or not the 3-RRR (key
            ``robot.kind``).
    """
    if not isinstance(kind, str):
        raise ConfigError(
            f"must be a string, got {type(kind).__name__} {format_value(kind)}",
            key="robot.kind",
            source=source,
        )
    if kind in ROBOT_TABLES:
        return
    from .robots import kinds  # (the registry: below the configuration, imported late)

    known = kinds()
    if kind not in known:
        raise ConfigError(
            f"unknown mechanism {format_value(kind)} (registered: {', '.join(known)})",
            key="robot.kind",
            source=source,
        )
    raise ConfigError(
        f"mechanism {format_value(kind)} is registered, but a configuration runs only "
        f"the built-in robots ({', '.join(ROBOT_TABLES)}) so far: plan it with "
        "rrr_pin.redundancy.task_plan.plan_task",
        key="robot.kind",
        source=source,
    )


def config_from_dict(
    data: Mapping[str, Any],
    source: Optional[str] = None,
    base_dir: Optional[Union[str, Path]] = None,
) -> Config:
    """Build a :class:`Config` from a mapping shaped like the TOML file.

    File names (``trajectory.motion``, ``trajectory.file``) are made absolute: relative
    ones are taken from ``base_dir`` (the configuration file's folder), so the
    configuration (and a run's summary.json) names them wherever it is used from. With a
    motion file and no ``trajectory.dt``, dt is the file's time step
    (:func:`rrr_pin.motion_file.time_step`).

    Args:
        data: ``{"robot": {...}, "trajectory": {...}, "redundancy": {...}}``; all optional.
        source: File name to mention in errors.
        base_dir: Folder of relative file names (default: the working directory).

    Raises:
        ConfigError: Unknown table or key, wrong type, out-of-range value.
        InputFileError: The motion file cannot be read or its t is not uniform.
    """
    if not isinstance(data, Mapping):
        raise ConfigError("configuration must be a table", source=source)
    parts: Dict[str, Any] = {}
    kind = _kind_of(data)
    # a urdf robot is read first: its task and assembled home give the trajectory's
    # defaults (the other robots' tables are read in the file's order, as always)
    items = list(data.items())
    if kind == "urdf":
        items.sort(key=lambda kv: kv[0] != "robot")
    home_start: Optional[Tuple[float, float]] = None
    for table, value in items:
        if table not in _TABLES:
            raise ConfigError(
                f"unknown table (expected one of {sorted(_TABLES)})", key=str(table), source=source
            )
        if not isinstance(value, Mapping):
            raise ConfigError("must be a table", key=table, source=source)
        cls = _TABLES[table]
        kwargs: Dict[str, Any] = {}
        entries: Mapping[str, Any] = value  # a TOML table: string keys
        if table == "robot" and "kind" in value:
            entries = {k: v for k, v in value.items() if k != "kind"}
            check_robot_kind(value["kind"], source)
            if value["kind"] == "urdf":
                parts[table], home_start = _urdf_table(entries, source, base_dir)
                continue
            cls = ROBOT_TABLES[value["kind"]]
        for key, v in entries.items():
            name = _RENAMES.get((table, key), key)
            if name not in cls.__dataclass_fields__ or name.endswith("_") and key == name:
                known = sorted(
                    {_RENAMES.get((table, f), f) for f in cls.__dataclass_fields__}
                    | ({"lambda"} if table == "redundancy" else set())
                    | ({"kind"} if table == "robot" else set())
                )
                known = [k for k in known if k != "lambda_"]
                raise ConfigError(
                    f"unknown key (known: {', '.join(known)})", key=f"{table}.{key}", source=source
                )
            expected = _expected_type(cls, name)
            if expected is _NUMBER:
                if v is not None and (isinstance(v, bool) or not isinstance(v, _NUMBER)):
                    raise ConfigError(
                        f"must be a number, got {type(v).__name__} {format_value(v)}",
                        key=f"{table}.{key}",
                        source=source,
                    )
            elif expected is bool:
                if not isinstance(v, bool):
                    raise ConfigError(
                        f"must be true or false, got {type(v).__name__} {format_value(v)}",
                        key=f"{table}.{key}",
                        source=source,
                    )
            elif expected is str:
                if not isinstance(v, str):
                    raise ConfigError(
                        f"must be a string, got {type(v).__name__} {format_value(v)}",
                        key=f"{table}.{key}",
                        source=source,
                    )
            elif expected is list:
                if not isinstance(v, (list, tuple)):
                    raise ConfigError(
                        f"must be an array, got {type(v).__name__} {format_value(v)}",
                        key=f"{table}.{key}",
                        source=source,
                    )
                v = tuple(v)
            kwargs[name] = v
        if table == "trajectory":
            _resolve_files(kwargs, base_dir, _task_of(kind, parts.get("robot")))
            for key, default in _trajectory_defaults(kind, home_start).items():
                kwargs.setdefault(key, default)
        try:
            parts[table] = cls(**kwargs)
        except ConfigError as e:
            raise ConfigError(
                str(e).split(": ", 1)[-1] if e.key else str(e), key=e.key, source=source
            ) from None
    defaults = _trajectory_defaults(kind, home_start)
    if defaults and "trajectory" not in parts:
        try:
            parts["trajectory"] = TrajectoryParams(**defaults)
        except ConfigError as e:  # a urdf robot's home outside the bounds of a start
            raise ConfigError(
                str(e).split(": ", 1)[-1] if e.key else str(e), key=e.key, source=source
            ) from None
    try:
        return Config(**parts)
    except ConfigError as e:  # a rule across tables
        raise ConfigError(
            str(e).split(": ", 1)[-1] if e.key else str(e), key=e.key, source=source
        ) from None


def resolve_file_keys(data: Mapping[str, Any], base_dir: Union[str, Path]) -> Dict[str, Any]:
    """A copy of a TOML-shaped configuration with its relative ``[trajectory]`` file names
    (:data:`FILE_KEYS`), and a ``urdf`` robot's ``[robot] urdf``, taken from ``base_dir``
    (made absolute), for callers that merge raw tables from several files before
    :func:`config_from_dict` (e.g. sweeps)."""
    out = dict(data)
    robot = out.get("robot")
    if isinstance(robot, Mapping) and robot.get("kind") == "urdf":
        v = robot.get("urdf")
        if isinstance(v, str) and v and not Path(v).expanduser().is_absolute():
            out["robot"] = {**robot, "urdf": str((Path(base_dir) / Path(v).expanduser()).resolve())}
    table = out.get("trajectory")
    if isinstance(table, Mapping):
        table = dict(table)
        for key in FILE_KEYS:
            v = table.get(key)
            if isinstance(v, str) and v and not Path(v).expanduser().is_absolute():
                table[key] = str((Path(base_dir) / Path(v).expanduser()).resolve())
        out["trajectory"] = table
    return out


def _task_of(kind: str, robot: Any = None) -> Tuple[str, ...]:
    """The task coordinates of a built-in robot's kind (a ``urdf`` robot's from its table
    ``robot``, read first; the 3-RRR's for any other kind: its ``[robot]`` table refuses
    that kind)."""
    from .robots import mechanism  # (the registry: below the configuration)

    if isinstance(robot, UrdfParams):
        return tuple(robot.task)
    return mechanism(kind).task_names if kind in ROBOT_TABLES and kind != "urdf" else COORDINATES


def _trajectory_defaults(kind: str, home_start: Optional[Tuple[float, float]]) -> Dict[str, Any]:
    """The ``[trajectory]`` defaults of the robot ``kind``: :data:`ROBOT_TRAJECTORY_DEFAULTS`,
    or for a ``urdf`` robot its path's start at the task frame's position at the
    assembled home (``home_start``, computed when its table was read)."""
    if kind == "urdf" and home_start is not None:
        return {"start": home_start}
    return dict(ROBOT_TRAJECTORY_DEFAULTS.get(kind, {}))


def _urdf_table(
    entries: Mapping[str, Any], source: Optional[str], base_dir: Optional[Union[str, Path]]
) -> Tuple[UrdfParams, Tuple[float, float]]:
    """The ``[robot]`` table of ``kind = "urdf"`` (:data:`URDF_KEYS`), checked and built.

    The file name is taken from ``base_dir`` when relative (made absolute, so a summary
    names it wherever it is read from); the mechanism is built, so that a key that does
    not fit the file is refused when the configuration is read. A ``urdf_sha256`` (a
    summary's record) must be the file's SHA-256.

    Returns:
        The parameters, and the task frame's position (x, y) at the assembled home [m]
        (the default ``trajectory.start``).

    Raises:
        ConfigError: A missing, unknown or mistyped key, or one that does not fit the
            file (naming ``robot.<key>``).
        InputFileError: ``urdf_sha256`` is not the file's: it changed since the run.
        ModelError, MechanismError: The file is not a planar mechanism Pinocchio builds.
    """

    def fail(message: str, key: str) -> ConfigError:
        return ConfigError(message, key=f"robot.{key}", source=source)

    def shown(v: Any) -> str:
        return f"{type(v).__name__} {format_value(v)}"

    for key in entries:
        if key not in URDF_KEYS:
            known = ", ".join(sorted([*URDF_KEYS, "kind"]))
            raise fail(f"unknown key (known for kind 'urdf': {known})", str(key))
    missing = [k for k, required in URDF_KEYS.items() if required and k not in entries]
    if missing:
        needed = [k for k, required in URDF_KEYS.items() if required]
        raise fail(
            f"missing: kind 'urdf' needs {', '.join(needed[:-1])} and {needed[-1]}", missing[0]
        )
    for key in ("urdf", "task_frame", "urdf_sha256"):
        if key in entries and not isinstance(entries[key], str):
            raise fail(f"must be a string, got {shown(entries[key])}", key)
    for key in ("actuated", "internal", "task"):
        v = entries.get(key, [])
        if not isinstance(v, (list, tuple)) or not all(isinstance(x, str) for x in v):
            raise fail(f"must be an array of strings, got {shown(v)}", key)
    home = entries.get("home", {})
    if not isinstance(home, Mapping):
        raise fail(
            f"must be a table of joint = value (e.g. {{ j1 = 0.5 }}), got {shown(home)}", "home"
        )
    path = Path(entries["urdf"]).expanduser()
    if entries["urdf"] and not path.is_absolute() and base_dir is not None:
        path = Path(base_dir) / path
    kwargs = {k: v for k, v in entries.items() if k != "urdf_sha256"}
    if entries["urdf"]:
        kwargs["urdf"] = str(path.resolve())
    for key in ("actuated", "internal", "task"):
        if key in kwargs:
            kwargs[key] = tuple(kwargs[key])
    from .robots import mechanism  # (the registry: below the configuration)

    try:
        params = UrdfParams(**kwargs)
        recorded = entries.get("urdf_sha256")
        if recorded is not None:
            try:
                now = hashlib.sha256(Path(params.urdf).read_bytes()).hexdigest()
            except OSError:
                now = None  # the mechanism names the file it cannot read
            if now is not None and now != recorded:
                raise InputFileError(
                    f"the URDF changed since the run (SHA-256 {now[:12]}..., robot.urdf_sha256 "
                    f"records {recorded[:12]}...): rerun rrr-pin run on it, or restore the file",
                    path=str(params.urdf),
                )
        robot = mechanism("urdf", params)
    except ConfigError as e:
        raise ConfigError(
            str(e).split(": ", 1)[-1] if e.key else str(e), key=e.key, source=source
        ) from None
    model = getattr(robot, "model")  # noqa: B009 - a UrdfMechanism's (the registry's Mechanism)
    x, y = (float(v) for v in model.task_pose(model.home.q)[:2])
    return params, (x, y)


def _resolve_files(
    kwargs: Dict[str, Any], base_dir: Optional[Union[str, Path]], task: Tuple[str, ...]
) -> None:
    """Make the ``[trajectory]`` file names absolute and take dt from a motion file (of
    a robot whose task is ``task``: the columns the file has)."""
    for key in FILE_KEYS:
        v = kwargs.get(key)
        if isinstance(v, str) and v:
            p = Path(v).expanduser()
            if not p.is_absolute() and base_dir is not None:
                p = Path(base_dir) / p
            kwargs[key] = str(p.resolve())
    if isinstance(kwargs.get("motion"), str) and kwargs["motion"] and "dt" not in kwargs:
        kwargs["dt"] = time_step(kwargs["motion"], task)


def load_config(
    path: Optional[Union[str, Path]] = None,
    overrides: Optional[Mapping[str, Mapping[str, Any]]] = None,
) -> Config:
    """Load a configuration TOML file; ``None`` gives the defaults.

    Args:
        path: Path of the TOML file.
        overrides: Keys replacing the file's, ``{"trajectory": {"motion": ...}}`` (file
            names in it relative to the working directory).

    Raises:
        ConfigError: Missing or unreadable file, malformed TOML, bad key or value.
        InputFileError: A motion file cannot be read.
    """
    data: Dict[str, Any] = {}
    base_dir = None
    if path is not None:
        p = Path(path)
        data = read_toml(p, "configuration file")
        base_dir = p.parent
    for table, keys in (overrides or {}).items():
        current = data.get(table, {})
        if isinstance(current, Mapping):
            given = {k: v for k, v in keys.items()}
            if table == "trajectory":  # relative to the working directory, not the file
                for k in FILE_KEYS:
                    if isinstance(given.get(k), str) and given[k]:
                        given[k] = str(Path(given[k]).expanduser().resolve())
            data[table] = {**current, **given}
    if path is None and not overrides:
        return Config()
    return config_from_dict(data, source=None if path is None else str(path), base_dir=base_dir)


def read_toml(path: Union[str, Path], what: str) -> Dict[str, Any]:
    """Parse a TOML file.

    Args:
        path: The file.
        what: What it is, for messages (e.g. ``"configuration file"``).

    Raises:
        ConfigError: Missing or unreadable file, or malformed TOML (naming the file).
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError as e:
        raise ConfigError(f"{what} not found", source=str(p)) from e
    except (OSError, UnicodeDecodeError) as e:
        raise ConfigError(f"cannot read {what} ({e})", source=str(p)) from e
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"malformed TOML: {e}", source=str(p)) from e
