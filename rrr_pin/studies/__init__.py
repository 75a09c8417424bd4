"""Studies as commands: ``rrr-pin study torque-limit`` and ``rrr-pin study tracking``.

A study's output set (its CSV tables and its figure) is written like a run folder
(:func:`rrr_pin.results.write_run`): built complete in a hidden folder beside the output
folder D and swapped in whole, under D's :func:`~rrr_pin.results.folder_lock`, so a reader
of D sees the complete earlier set or the complete new one, never a mix; the earlier set's
files go as a whole (a figure not drawn this time is not left from an earlier call); any
other entry of D (a user's file, another study's set, a run's result) is carried over.
"""

from __future__ import annotations

import contextlib
import os
import stat
from pathlib import Path
from typing import Callable, Collection, List, Mapping, Optional, Set, Tuple

from ..errors import OutputError

__all__ = ["write_study_files"]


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

    The set is built in a hidden folder ``.<D>.rrr-pin-<hex>`` beside ``out_dir`` (D) and
    swapped in with one ``renameat2(2)``, with the locks of
    :func:`~rrr_pin.results.write_run` held (D's parent and D). The study's files of the
    earlier set (the names in ``tables``, ``figure`` and ``files``) are replaced or, when
    not written this time, removed; every other entry of D stays. On failure or
    interruption D is untouched and only what this call created is removed.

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
        The paths written, at their final place in D.

    Raises:
        OutputError: Empty path, D is the current folder (or contains it), D exists and
            is not a folder, another writer held D for ``lock_timeout_s``, or the folder
            or a file cannot be written.
    """
    from ..results import LOCK_TIMEOUT_S, _make_parents, folder_lock
    from ..signals import interrupts_deferred

    shown = str(out_dir)
    if shown == "":
        raise OutputError("the output folder path is empty")
    out = Path(os.path.realpath(out_dir))
    cwd = Path(os.path.realpath(os.getcwd()))
    if out == cwd or out in cwd.parents:
        raise OutputError(
            f"{shown} is the current folder or contains it; a study's files replace "
            "their earlier set as a whole, so name an output folder (e.g. --out study)"
        )
    if os.path.lexists(out) and not out.is_dir():
        raise OutputError(f"{shown} exists and is not a directory")
    owned = set(tables) | set(files) | ({figure[0]} if figure is not None else set())
    timeout = LOCK_TIMEOUT_S if lock_timeout_s is None else lock_timeout_s
    try:
        with interrupts_deferred():
            created = _make_parents(out.parent)
        if not out.parent.is_dir():
            raise OutputError(f"cannot create {shown}: {out.parent} is not a directory")
    except OSError as e:
        raise OutputError(f"cannot create {shown}: {e.strerror or e}") from e
    try:
        with folder_lock(out.parent, str(out.parent), timeout):
            if out.is_dir():
                with folder_lock(out, shown, timeout):
                    return _write_locked(out, shown, tables, figure, dpi, owned)
            return _write_locked(out, shown, tables, figure, dpi, owned)
    except BaseException:
        for d in reversed(created):
            try:
                os.rmdir(d)
            except OSError:
                break
        raise


def _remove_stale(parent: Path, prefix: str, keep: Path, owned: Set[str]) -> List[str]:
    """Build folders of D left by a killed writer (called with D's locks held, so no live
    writer owns one): result and study files deleted, anything else rescued into ``keep``.

    Returns:
        The names rescued.
    """
    from ..results import _dispose

    rescued: List[str] = []
    for e in os.scandir(parent):
        if (
            e.name.startswith(prefix)
            and e.is_dir(follow_symlinks=False)
            and parent / e.name != keep
        ):
            rescued += _dispose(parent / e.name, keep, owned)
    return rescued


def _write_locked(
    out: Path,
    shown: str,
    tables: Mapping[str, str],
    figure: Optional[Tuple[str, Callable[[], object]]],
    dpi: int,
    owned: Set[str],
) -> List[Path]:
    """:func:`write_study_files` with the locks held."""
    from ..figures import save_png
    from ..results import _dispose, _make_temp_dir, _swap_in, _temp_prefix
    from ..signals import interrupts_deferred

    parent = out.parent
    if os.path.lexists(out) and not out.is_dir():
        raise OutputError(f"{shown} exists and is not a directory")
    prefix = _temp_prefix(out.name)
    tmp: Optional[Path] = None
    written: List[str] = []
    foreign: List[str] = []  # entries moved into tmp that are not this call's
    old: Optional[Path] = None
    swapped = False
    try:
        try:
            with interrupts_deferred():  # no interruption between mkdir and knowing it
                tmp = _make_temp_dir(parent, prefix)
            if out.is_dir():
                os.chmod(tmp, stat.S_IMODE(os.stat(out).st_mode))
            with interrupts_deferred():
                foreign += _remove_stale(parent, prefix, tmp, owned)
            for name, text in tables.items():
                (tmp / name).write_text(text, encoding="utf-8")
                written.append(name)
            if figure is not None:
                name, draw = figure
                save_png(draw(), tmp / name, dpi=dpi)
                written.append(name)
            if out.is_dir():
                # carry over what is not this study's (each entry recorded before it
                # moves: a cleanup never takes it for this call's)
                for e in os.scandir(out):
                    if e.name not in owned and not os.path.lexists(tmp / e.name):
                        foreign.append(e.name)
                        os.rename(out / e.name, tmp / e.name)
            with interrupts_deferred():
                old = _swap_in(tmp, out)
                swapped = True
        except OSError as e:
            raise OutputError(f"cannot write into {shown}: {e.strerror or e}") from e
    finally:
        with interrupts_deferred():
            if tmp is not None and not swapped:
                mine = list(owned)
                with contextlib.suppress(OSError):  # everything this call made in tmp
                    mine = [n for n in os.listdir(tmp) if n not in foreign]
                _dispose(tmp, out, mine)
            elif old is not None:
                _dispose(old, out, owned)
    return [out / n for n in written]
