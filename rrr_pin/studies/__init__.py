"""Studies as commands: ``rrr-pin study torque-limit`` and ``rrr-pin study tracking``.

A study's output set (its CSV tables and its figure) is one
:func:`rrr_pin.results.folder_update` of the output folder D, as a run folder is: built
complete in a hidden folder beside D and swapped in whole, under D's
:func:`~rrr_pin.results.folder_lock`, so a reader of D sees the complete earlier set or
the complete new one, never a mix; the earlier set's files go as a whole (a figure not
drawn this time is not left from an earlier call); any other entry of D (a user's file,
a run's result) is carried over.

Each set holds ``study.json`` (:data:`STUDY_JSON`), the record of what produced its
tables (:func:`study_record`): the study, the package version, the configuration file
(none: the studies run the built-in configuration), the SHA-256 of every file the
configuration names, the study's own options and the configuration's tables as
summary.json's ``parameters`` writes them. It is taken before the study runs and
written in the same set, so the record and the tables are replaced together; a named
file whose bytes changed while the study ran is refused (:func:`check_inputs`), and so
is a D whose ``study.json`` records the other study (one record per folder).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable, Collection, Dict, List, Mapping, Optional, Tuple, Union

from ..params import Config

__all__ = [
    "STUDY_CWD_HINT",
    "STUDY_JSON",
    "check_inputs",
    "check_study_folder",
    "study_json_text",
    "study_record",
    "write_study_files",
]

#: File name of a study's record in its output set.
STUDY_JSON = "study.json"

#: The end of the message refusing the current folder as a study's output folder.
STUDY_CWD_HINT = (
    "a study's files replace their earlier set as a whole, so name an output folder "
    "(e.g. --out study)"
)


def _input_digests(parameters: Mapping[str, Any]) -> Dict[str, Dict[str, str]]:
    from ..sweep_spec import file_digest, input_files

    return {
        key: {"path": str(path), "sha256": file_digest(path)}
        for key, path in input_files(parameters).items()
    }


def study_record(
    study: str,
    base: Config,
    options: Mapping[str, Any],
    config_path: Optional[Union[str, Path]] = None,
) -> Dict[str, Any]:
    """The content of a study's ``study.json``: what its tables were computed from.

    Args:
        study: The study's name (``torque-limit``, ``tracking``).
        base: Configuration every run of the study starts from.
        options: The study's own options as parsed (those that change its numbers).
        config_path: The configuration file ``base`` was read from, or None (the
            built-in configuration, without ``--config``).

    Returns:
        ``{"study", "rrr_pin_version", "config": {"path", "sha256"}, "inputs":
        {dotted file key: {"path", "sha256"}}, "options", "parameters"}``; ``parameters``
        is ``base.to_dict()`` (summary.json's ``parameters``), ``inputs`` the SHA-256 of
        the bytes of every file it names (``trajectory.motion``, ``trajectory.file``;
        ``"unreadable: <reason>"`` for one that cannot be read), now.
    """
    from .._version import __version__
    from ..sweep_spec import file_digest

    parameters = base.to_dict()
    return {
        "study": study,
        "rrr_pin_version": __version__,
        "config": {
            "path": None if config_path is None else str(config_path),
            "sha256": None if config_path is None else file_digest(config_path),
        },
        "inputs": _input_digests(parameters),
        "options": dict(options),
        "parameters": parameters,
    }


def check_inputs(record: Mapping[str, Any]) -> None:
    """Refuse to write a study's set when a file it read changed since ``record``.

    The study's runs read the files its configuration names while it runs; tables of a
    file edited meanwhile may mix two versions, and ``study.json`` could not say which.

    Raises:
        InputFileError: A file's SHA-256 now differs from the record's (status 6),
            naming the file.
    """
    from ..errors import InputFileError

    now = _input_digests(record["parameters"])
    for key, then in record["inputs"].items():
        got = now.get(key, {}).get("sha256")
        if got != then["sha256"]:
            raise InputFileError(
                f"{key} changed while the study ran (SHA-256 {str(got)[:12]}..., "
                f"{str(then['sha256'])[:12]}... at its start); nothing written: run the "
                "study again",
                path=then["path"],
            )


def check_study_folder(out_dir: Union[str, Path], study: str) -> None:
    """Refuse a folder whose ``study.json`` records another study: its tables would be
    left with this study's record (one record per folder). Called before a study runs
    and again, under the folder's lock, before its set is swapped in.

    Args:
        out_dir: The study's output folder (need not exist).
        study: This study's name (``torque-limit``, ``tracking``).

    Raises:
        OutputError: ``out_dir/study.json`` names another study (status 7).
    """
    from ..errors import OutputError

    try:
        earlier = json.loads((Path(out_dir) / STUDY_JSON).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return  # none, or not a study's record: replaced with the set
    other = earlier.get("study") if isinstance(earlier, dict) else None
    if isinstance(other, str) and other != study:
        raise OutputError(
            f"{Path(out_dir) / STUDY_JSON} records the {other} study's files; the "
            f"{study} study's are not written there: name another output folder"
        )


def _check_record(out_dir: Path, record: Mapping[str, Any]) -> None:
    check_study_folder(out_dir, str(record["study"]))
    check_inputs(record)


def study_json_text(record: Mapping[str, Any]) -> str:
    """``study.json`` text: indented JSON as summary.json's (no NaN: options are
    validated finite numbers)."""
    from ..run_folder import summary_json_text

    return summary_json_text(record)


def write_study_files(
    out_dir: Path,
    tables: Mapping[str, str],
    figure: Optional[Tuple[str, Callable[[], object]]] = None,
    dpi: int = 120,
    *,
    files: Collection[str] = (),
    lock_timeout_s: Optional[float] = None,
    record: Optional[Mapping[str, Any]] = None,
) -> List[Path]:
    """Write a study's CSV tables and its figure into ``out_dir``, all or nothing.

    One :func:`~rrr_pin.results.folder_update` of ``out_dir`` (D) whose set is the
    study's files (the names in ``tables``, ``figure`` and ``files``): the earlier set's
    files are replaced or, when not written this time, removed; every other entry of D
    stays. On failure or interruption D is untouched and only what this call created is
    removed.

    Args:
        out_dir: The folder (created with its parents if missing; a symlink is followed).
        tables: File name -> CSV text.
        figure: ``(file name, draw)`` of the PNG, ``draw()`` returning the figure; none
            if omitted.
        dpi: Resolution of the PNG [dots per inch].
        files: Every file name the study may write (e.g. its figure's, also when it is
            not drawn this time): an earlier set's file of such a name is removed.
        lock_timeout_s: Longest wait for another writer of D [s] (default
            :data:`~rrr_pin.results.LOCK_TIMEOUT_S`).
        record: The study's record (:func:`study_record`), written as
            :data:`STUDY_JSON` in the set (always one of its names); none if omitted
            (an earlier one is then removed with its set).

    Returns:
        The paths written, at their final place in D (the tables, ``study.json``, then
        the figure).

    Raises:
        InputFileError: A file of ``record``'s inputs changed since it was taken
            (:func:`check_inputs`; status 6), checked under D's lock before the swap.
        OutputError: D's ``study.json`` records another study (two studies cannot share
            a folder: one set's record would describe the other's tables), empty path,
            D is the current folder (or contains it), D exists and is not a folder,
            another writer held D for ``lock_timeout_s``, or the folder or a file cannot
            be written.
    """
    from ..figures import save_png
    from ..results import LOCK_TIMEOUT_S, folder_update

    owned = set(tables) | set(files) | {STUDY_JSON}
    owned |= {figure[0]} if figure is not None else set()
    names = [*tables, *([STUDY_JSON] if record is not None else [])]
    names += [figure[0]] if figure is not None else []
    with folder_update(
        out_dir,
        owned,
        check=None if record is None else (lambda: _check_record(out_dir, record)),
        cwd_hint=STUDY_CWD_HINT,
        lock_timeout_s=LOCK_TIMEOUT_S if lock_timeout_s is None else lock_timeout_s,
    ) as up:
        for name, text in tables.items():
            (up.path / name).write_text(text, encoding="utf-8")
        if record is not None:
            (up.path / STUDY_JSON).write_text(study_json_text(record), encoding="utf-8")
        if figure is not None:
            save_png(figure[1](), up.path / figure[0], dpi=dpi)
    return [up.out / n for n in names]
