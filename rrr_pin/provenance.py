"""Which run a derived result describes: digests of a run folder's files and its sources.

``rrr-pin track`` and ``validate`` read a run folder and write a result beside it. A new
``rrr-pin run`` may replace the folder meanwhile, and the file the run's platform motion
came from (a motion CSV, a DXF drawing) may have been edited since the run. This module
identifies what was read, so that

* the derived result records the run it describes (:class:`RunInputs`: the SHA-256 of
  ``trajectory.csv`` and of ``summary.json``, keys ``trajectory_csv_sha256`` and
  ``summary_json_sha256``);
* a folder that changed while it was read, or before the result is swapped in, is
  refused (:func:`read_run`, :func:`check_unchanged`: :class:`~rrr_pin.errors.OutputError`,
  status 7, nothing written);
* a source file that changed since the run is named as such
  (:func:`check_sources`: :class:`~rrr_pin.errors.InputFileError`, status 6), instead of
  the plan's rows disagreeing with the rebuilt trajectory.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any, Dict, Mapping, NamedTuple, Optional, Tuple, Union

import numpy as np

from .errors import InputFileError, OutputError
from .params import Config
from .run_folder import SUMMARY_NAME, TRAJECTORY_NAME, load_run

__all__ = [
    "RunInputs",
    "check_read_unchanged",
    "check_sources",
    "check_unchanged",
    "file_sha256",
    "read_run",
    "run_inputs",
    "sha256_of",
    "torques_record",
    "torques_record_path",
]


def sha256_of(path: Union[str, Path]) -> str:
    """SHA-256 (hex) of a file's bytes, read in 1 MiB blocks (a large motion file is not
    held in memory twice).

    Raises:
        OSError: The file cannot be read.
    """
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def file_sha256(path: Union[str, Path]) -> Optional[str]:
    """SHA-256 (hex) of a file's bytes (:func:`sha256_of`), or None when it cannot be
    read."""
    try:
        return sha256_of(path)
    except OSError:
        return None


class RunInputs(NamedTuple):
    """The files of a run folder a command read, by digest.

    Attributes:
        trajectory_sha256: SHA-256 of ``trajectory.csv`` (None: unreadable).
        summary_sha256: SHA-256 of ``summary.json`` (None: absent or unreadable, e.g.
            a run read with ``--config``).
    """

    trajectory_sha256: Optional[str]
    summary_sha256: Optional[str]

    def as_dict(self) -> Dict[str, Optional[str]]:
        """The keys a derived result records (tracking.json)."""
        return {
            "trajectory_csv_sha256": self.trajectory_sha256,
            "summary_json_sha256": self.summary_sha256,
        }


def run_inputs(run_dir: Union[str, Path]) -> RunInputs:
    """The digests of a run folder's ``trajectory.csv`` and ``summary.json`` now."""
    d = Path(run_dir)
    return RunInputs(file_sha256(d / TRAJECTORY_NAME), file_sha256(d / SUMMARY_NAME))


def _changed(run_dir: Union[str, Path], before: RunInputs, after: RunInputs) -> str:
    names = [
        name
        for name, a, b in (
            (TRAJECTORY_NAME, before.trajectory_sha256, after.trajectory_sha256),
            (SUMMARY_NAME, before.summary_sha256, after.summary_sha256),
        )
        if a != b
    ]
    return " and ".join(f"{Path(run_dir) / n}" for n in names)


def read_run(
    run_dir: Union[str, Path], config_path: Optional[Union[str, Path]] = None
) -> Tuple[Config, Dict[str, np.ndarray], RunInputs]:
    """:func:`~rrr_pin.run_folder.load_run` with the digests of what it read.

    The digests are taken before and after the read; a folder another writer replaced
    in between (a new ``rrr-pin run``) would mix two runs, so it is refused.

    Returns:
        ``(config, columns, inputs)``.

    Raises:
        InputFileError, ConfigError: As :func:`~rrr_pin.run_folder.load_run`.
        OutputError: The folder changed while it was read (status 7).
    """
    before = run_inputs(run_dir)
    cfg, columns = load_run(run_dir, config_path)
    after = run_inputs(run_dir)
    if after != before:
        raise OutputError(
            f"{_changed(run_dir, before, after)} changed while it was read (another "
            "rrr-pin run wrote there); nothing written: run the command again"
        )
    return cfg, columns, after


def check_unchanged(run_dir: Union[str, Path], inputs: RunInputs, what: str) -> None:
    """Refuse to write ``what`` beside a run that is no longer the one read.

    Call it with the folder's lock held (:func:`rrr_pin.results.folder_lock`, the lock
    ``rrr-pin run`` takes to swap a new result in), just before the write.

    Raises:
        OutputError: trajectory.csv or summary.json differs from ``inputs`` (status 7).
    """
    now = run_inputs(run_dir)
    if now != inputs:
        raise OutputError(
            f"{_changed(run_dir, inputs, now)} changed while it was read (another "
            f"rrr-pin run replaced the result); {what} not written"
        )


def _recorded_source(summary: Any) -> Optional[Tuple[str, str]]:
    """(kind, sha256) of the motion's source file recorded in a summary, if any."""
    if not isinstance(summary, dict):
        return None
    motion = summary.get("motion")
    if not isinstance(motion, dict):
        return None
    kind, digest = motion.get("kind"), motion.get("sha256")
    if kind in ("file", "dxf") and isinstance(digest, str):
        return str(kind), digest
    return None


def check_sources(run_dir: Union[str, Path], config: Config) -> None:
    """The motion file or DXF drawing of a run must be the one the run was made from.

    summary.json records the source's SHA-256 (``motion.sha256``); the file the
    configuration names now is hashed and compared. Nothing is checked for a run whose
    motion has no source file, or with no readable summary.json.

    Raises:
        InputFileError: The source file is missing or its bytes changed since the run
            (status 6), naming the file and both digests' first characters.
    """
    try:
        summary = json.loads((Path(run_dir) / SUMMARY_NAME).read_text(encoding="utf-8-sig"))
    except (OSError, UnicodeDecodeError, ValueError):
        return
    recorded = _recorded_source(summary)
    if recorded is None:
        return
    kind, digest = recorded
    tp = config.trajectory
    source = tp.motion if kind == "file" else tp.file
    if not source:
        return  # the configuration given has no such source: its plan check decides
    what = "motion file" if kind == "file" else "DXF drawing"
    now = file_sha256(source)
    if now is None:
        raise InputFileError(f"the run's {what} cannot be read (missing?)", path=str(source))
    if now != digest:
        raise InputFileError(
            f"the {what} changed since the run (SHA-256 {now[:12]}..., the run's "
            f"summary.json records {digest[:12]}...): rerun rrr-pin run on it, or restore "
            "the file",
            path=str(source),
        )


def check_read_unchanged(digests: Mapping[str, Optional[str]]) -> None:
    """Refuse input files that changed while they were read.

    Args:
        digests: Path -> SHA-256 taken before the files were read.

    Raises:
        InputFileError: A file's bytes differ now (status 6).
    """
    for path, before in digests.items():
        if file_sha256(path) != before:
            raise InputFileError(
                "the file changed while it was read; nothing written: run the command again",
                path=path,
            )


def torques_record_path(output: Union[str, Path]) -> Path:
    """Where ``rrr-pin torques -o OUT.csv`` records its inputs: ``OUT.csv.inputs.json``."""
    p = Path(output)
    return p.with_name(p.name + ".inputs.json")


def torques_record(
    motion: Union[str, Path],
    config: Optional[Union[str, Path]],
    digests: Mapping[str, Optional[str]],
    cfg: Config,
    output: Union[str, Path],
    text: str,
) -> Dict[str, Any]:
    """The record of which inputs produced a ``rrr-pin torques`` table.

    Args:
        motion: The motion CSV read.
        config: The configuration file read, or None (the defaults).
        digests: Path -> SHA-256 of the files as read (:func:`check_read_unchanged`).
        cfg: The configuration used.
        output: The table's path.
        text: The table's text, as written.

    Returns:
        ``rrr_pin_version``; ``motion`` and ``config`` (``{"path", "sha256"}``, config
        null without a file); ``parameters.robot`` (as summary.json writes it); ``output``
        (``{"path", "sha256"}`` of the table, so a record beside another table shows).
    """
    from ._version import __version__

    def named(p: Union[str, Path]) -> Dict[str, Optional[str]]:
        return {"path": str(p), "sha256": digests[str(p)]}

    return {
        "rrr_pin_version": __version__,
        "motion": named(motion),
        "config": None if config is None else named(config),
        "parameters": {"robot": cfg.to_dict()["robot"]},
        "output": {
            "path": str(output),
            "sha256": hashlib.sha256(text.encode("utf-8")).hexdigest(),
        },
    }
