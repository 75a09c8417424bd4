"""Studies as commands: ``rrr-pin study torque-limit`` and ``rrr-pin study tracking``.

A study's output set (its CSV tables and its figure) is one
:func:`rrr_pin.results.folder_update` of the output folder D, as a run folder is: built
complete in a hidden folder beside D and swapped in whole, under D's
:func:`~rrr_pin.results.folder_lock`, so a reader of D sees the complete earlier set or
the complete new one, never a mix; the earlier set's files go as a whole (a figure not
drawn this time is not left from an earlier call); any other entry of D (a user's file,
another study's set, a run's result) is carried over.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable, Collection, List, Mapping, Optional, Tuple

__all__ = ["STUDY_CWD_HINT", "write_study_files"]

#: The end of the message refusing the current folder as a study's output folder.
STUDY_CWD_HINT = (
    "a study's files replace their earlier set as a whole, so name an output folder "
    "(e.g. --out study)"
)


def write_study_files(
    out_dir: Path,
    tables: Mapping[str, str],
    figure: Optional[Tuple[str, Callable[[], object]]] = None,
    dpi: int = 120,
    *,
    files: Collection[str] = (),
    lock_timeout_s: Optional[float] = None,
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

    Returns:
        The paths written, at their final place in D (the tables, then the figure).

    Raises:
        OutputError: Empty path, D is the current folder (or contains it), D exists and
            is not a folder, another writer held D for ``lock_timeout_s``, or the folder
            or a file cannot be written.
    """
    from ..figures import save_png
    from ..results import LOCK_TIMEOUT_S, folder_update

    owned = set(tables) | set(files) | ({figure[0]} if figure is not None else set())
    names = [*tables, *([figure[0]] if figure is not None else [])]
    with folder_update(
        out_dir,
        owned,
        cwd_hint=STUDY_CWD_HINT,
        lock_timeout_s=LOCK_TIMEOUT_S if lock_timeout_s is None else lock_timeout_s,
    ) as up:
        for name, text in tables.items():
            (up.path / name).write_text(text, encoding="utf-8")
        if figure is not None:
            save_png(figure[1](), up.path / figure[0], dpi=dpi)
    return [up.out / n for n in names]
