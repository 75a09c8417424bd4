"""Writing results: a set of files in a folder replaced as a whole, and the writers'
names in one place.

A result folder D is written by :func:`folder_update`, the one folder writer: the set's
files are built complete in a hidden folder beside D and swapped in with one
``renameat2(2)`` (``RENAME_EXCHANGE``), under :func:`folder_lock` on D's parent and D;
the set's earlier files go as a whole (also one not written this time), every other
entry of D stays; SIGINT/SIGTERM/SIGHUP are held back across the swap and its
bookkeeping; an optional check runs under the locks just before the swap. A run
(:func:`write_run`), a study's outputs (:func:`rrr_pin.studies.write_study_files`) and
track's files (:func:`rrr_pin.tracking.write_tracking`) are such updates.

The other writers live in the modules below this one and are re-exported here, so
``from rrr_pin.results import ...`` reaches every writer:

* :mod:`rrr_pin.atomic_files`: one file (:func:`atomic_write`, :func:`atomic_write_text`:
  a temporary file and ``rename(2)``), its target checked by :func:`output_target`
  (symlinks written through, special files and a command's own input refused).
* :mod:`rrr_pin.output_locks`: :func:`folder_lock` and :data:`LOCK_TIMEOUT_S`.
* :mod:`rrr_pin.file_sets`: a few single files as one set (:func:`write_file_set`,
  e.g. ``rrr-pin torques``' table and its record).

The files' columns and formats, and the readers of run folders and motion CSVs, are in
:mod:`rrr_pin.run_folder` (re-exported here under their old names).
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import secrets
import shutil
import stat
from pathlib import Path
from typing import (
    Any,
    Callable,
    Iterable,
    Iterator,
    List,
    Mapping,
    Optional,
    Sequence,
    Tuple,
    Union,
)

import numpy as np

from . import run_folder
from .atomic_files import (
    _ATOMIC_TMP_RE,
    _RENAME_EXCHANGE,
    _RENAME_NOREPLACE,
    _renameat2,
    _temp_prefix,
    atomic_write,
    atomic_write_text,
    output_target,
)
from .errors import OutputError
from .file_sets import write_file_set
from .output_locks import LOCK_TIMEOUT_S, _flock, _make_parents, _remove_created, folder_lock
from .run_folder import (
    Motion,
    check_motion_result,
    csv_text,
    format_float,
    read_csv_table,
    read_motion_csv,
    summary_json_text,
    torque_columns,
    trajectory_csv_text,
)
from .signals import interrupts_deferred

__all__ = [
    "FolderUpdate",
    "LOCK_TIMEOUT_S",
    "MOTION_COLUMNS",
    "Motion",
    "PLATFORM_COLUMNS",
    "RESULT_FILES",
    "SLIDER_COLUMNS",
    "atomic_write",
    "atomic_write_text",
    "check_motion_result",
    "check_output_folder",
    "csv_text",
    "folder_lock",
    "folder_update",
    "format_float",
    "is_result_file",
    "output_target",
    "read_csv_table",
    "read_motion_csv",
    "torque_columns",
    "trajectory_csv_text",
    "write_file_set",
    "write_run",
]


#: The motion CSV's column lists of :mod:`rrr_pin.run_folder` under their old names here:
#: the default robot's (the 3-RRR's), computed at each access by the module's
#: ``__getattr__``; declared without a value so that type checkers know them.
MOTION_COLUMNS: Tuple[str, ...]
PLATFORM_COLUMNS: Tuple[str, ...]
SLIDER_COLUMNS: Tuple[str, ...]
_COLUMN_LISTS = ("MOTION_COLUMNS", "PLATFORM_COLUMNS", "SLIDER_COLUMNS")


# the default robot's column lists under their old names here: run_folder's, computed
# at each access (PEP 562; dir() lists them too)
__getattr__, __dir__ = run_folder.column_list_access(__name__, _COLUMN_LISTS, globals)


# A result folder D is built complete in a hidden folder beside it (same parent, so the
# same filesystem) and swapped in with one renameat2(2) call: RENAME_EXCHANGE when D
# exists, RENAME_NOREPLACE when it does not. A reader of D sees the whole old result or
# the whole new one. Writers of one D are serialised by flock(2) on D's parent folder (and
# on D itself, so a result nested in another one is serialised with it).

#: Files a run writes, and files later commands derive from a result: they belong to one
#: result and are replaced (or dropped) as a whole with it. Figures: ``fig<N>_<name>.png``.
RESULT_FILES: Tuple[str, ...] = (
    "trajectory.csv",
    "summary.json",
    "validation.json",
    "tracking.json",
    "tracking.csv",
    "tracking.png",
)
_FIGURE_RE = re.compile(r"fig\d+_\w+\.png")


def is_result_file(name: str) -> bool:
    """Whether a folder entry is part of an rrr-pin result (replaced with the result)."""
    m = _ATOMIC_TMP_RE.fullmatch(name)
    if m is not None:
        name = m.group(1)
    return name in RESULT_FILES or _FIGURE_RE.fullmatch(name) is not None


def _swap_in(tmp: Path, out: Path) -> Optional[Path]:
    """Put the complete folder ``tmp`` at ``out`` in one step.

    Returns:
        Where the previous ``out`` now is (``tmp``, or a second hidden folder on the
        fallback), or None when there was none.
    """
    if out.is_dir() and not out.is_symlink():
        if _renameat2(tmp, out, _RENAME_EXCHANGE):
            return tmp
        # Fallback without RENAME_EXCHANGE (old kernel or libc, some network or FUSE
        # filesystems): two renames; between them D is briefly absent, never mixed.
        old = _make_temp_dir(out.parent, _temp_prefix(out.name))
        os.rename(out, old)  # onto the empty folder just made: replaces it
        try:
            os.rename(tmp, out)
        except BaseException:
            os.rename(old, out)
            raise
        return old
    if not _renameat2(tmp, out, _RENAME_NOREPLACE):
        if os.path.lexists(out):
            raise FileExistsError(errno.EEXIST, "File exists", str(out))
        os.rename(tmp, out)
    return None


def _make_temp_dir(parent: Path, prefix: str) -> Path:
    """A new hidden folder ``parent/<prefix><hex>``, mode 0o777 under the umask."""
    for _ in range(100):
        p = parent / f"{prefix}{secrets.token_hex(4)}"
        try:
            os.mkdir(p, 0o777)
            return p
        except FileExistsError:
            continue
    raise FileExistsError(errno.EEXIST, "no free temporary name", str(parent))


def _remove(p: Path) -> None:
    if p.is_dir() and not p.is_symlink():
        shutil.rmtree(p)
    else:
        p.unlink()


def _dispose(folder: Path, home: Path, drop: Callable[[str], bool]) -> List[str]:
    """Empty and remove a build folder: result files (and the names ``drop`` accepts) are
    deleted, anything else (a user's file) goes back to ``home``; what cannot go back
    stays, and so does the folder (a later writer retries), so no foreign file is lost.

    Returns:
        The names moved to ``home``.
    """
    moved: List[str] = []
    try:
        entries = list(os.scandir(folder))
    except FileNotFoundError:
        return moved
    for e in entries:
        src = folder / e.name
        try:
            if is_result_file(e.name) or drop(e.name):
                _remove(src)
            elif home.is_dir() and not os.path.lexists(home / e.name):
                os.rename(src, home / e.name)
                moved.append(e.name)
        except OSError:
            pass
    try:
        os.rmdir(folder)
    except OSError:
        pass
    return moved


def _remove_stale(parent: Path, prefix: str, keep: Path, drop: Callable[[str], bool]) -> List[str]:
    """Build folders of D left by a killed writer (only called with D's lock held, so no
    live writer owns one): result files and ``drop``'s names deleted, anything else
    rescued into ``keep``.

    Returns:
        The names rescued into ``keep``.
    """
    rescued: List[str] = []
    for e in os.scandir(parent):
        if (
            e.name.startswith(prefix)
            and e.is_dir(follow_symlinks=False)
            and parent / e.name != keep
        ):
            rescued += _dispose(parent / e.name, keep, drop)
    return rescued


class FolderUpdate:
    """A folder being written by :func:`folder_update`.

    Attributes:
        path: The hidden build folder: write this update's files into it.
        out: The destination folder D (symbolic links resolved).
        written: This update's files at their final place in D, sorted by name; filled
            once the update is swapped in (empty before, and after a failure).
    """

    def __init__(self, path: Path, out: Path) -> None:
        self.path = path
        self.out = out
        self.written: List[Path] = []


_RUN_CWD_HINT = (
    "a result replaces its folder as a whole, so name a result folder (e.g. --out results)"
)


def check_output_folder(
    out_dir: Union[str, Path], *, create: bool = True, cwd_hint: str = _RUN_CWD_HINT
) -> Path:
    """Refuse an output folder :func:`folder_update` would refuse, before any work: a
    command checks it up front (a study runs for minutes before it writes) and the
    update checks it again when it writes.

    Args:
        out_dir: The folder D.
        create: D may be missing (else it must be a folder).
        cwd_hint: The end of the message refusing the current folder as D.

    Returns:
        D's real path.

    Raises:
        OutputError: Empty path, D is the current folder (or contains it), D is not a
            folder (or, without ``create``, missing).
    """
    shown = str(out_dir)
    if shown == "":
        raise OutputError("the output folder path is empty")
    out = Path(os.path.realpath(out_dir))
    cwd = Path(os.path.realpath(os.getcwd()))
    if out == cwd or out in cwd.parents:
        raise OutputError(f"{shown} is the current folder or contains it; {cwd_hint}")
    if os.path.lexists(out) and not out.is_dir():
        raise OutputError(f"{shown} exists and is not a directory")
    if not create and not out.is_dir():
        raise OutputError(f"cannot write into {shown}: not a folder")
    return out


@contextlib.contextmanager
def folder_update(
    out_dir: Union[str, Path],
    owned: Union[Callable[[str], bool], Iterable[str]],
    *,
    create: bool = True,
    check: Optional[Callable[[], None]] = None,
    cwd_hint: str = _RUN_CWD_HINT,
    lock_timeout_s: float = LOCK_TIMEOUT_S,
) -> Iterator[FolderUpdate]:
    """Replace one set of files in a folder D as a whole: the one folder writer.

    ``with folder_update(D, owned) as up:`` writes files into ``up.path``, a hidden build
    folder ``.<D>.rrr-pin-<hex>`` beside D; when the block ends normally the build folder
    is completed with D's other entries and swapped in with one ``renameat2(2)``
    (``RENAME_EXCHANGE``; two renames where the kernel, libc or filesystem lacks it, D
    then briefly absent, never mixed). A reader of D sees the whole old set or the whole
    new one. In detail:

    * D's parent and D are locked (:func:`folder_lock`) from before the build to after
      the swap; SIGINT, SIGTERM and SIGHUP are held back across the swap and its
      bookkeeping (:func:`~rrr_pin.signals.interrupts_deferred`).
    * The set is the names ``owned`` accepts: an entry of D of such a name is replaced
      by this update's file or, when not written this time (a figure not drawn),
      removed. The block may write only such names (else ValueError, nothing swapped).
    * Every other entry of D stays: files of another result (:func:`is_result_file`,
      e.g. a run's trajectory.csv beside tracking files) are hard-linked into the build
      folder, so D never lacks one; anything else (a user's file or folder) is moved
      across and, on any failure, moved back.
    * ``check`` runs with the locks held just before the swap (e.g. that the run read is
      still in D); what it raises stops the update.
    * On an exception, interruption or failed ``check`` D is untouched and only what this
      update created is removed (also the parents it made). A build folder of a killed
      writer (SIGKILL) is removed by the next update of D, a user's file in it rescued.

    Args:
        out_dir: The folder D (a symbolic link is followed).
        owned: The set's file names: a predicate or a collection.
        create: Create D and its missing parents (else D must be a folder).
        check: Called under the locks just before the swap.
        cwd_hint: The end of the message refusing the current folder as D.
        lock_timeout_s: Longest wait for another writer of D [s].

    Yields:
        The update (:class:`FolderUpdate`); ``written`` is set after the swap.

    Raises:
        OutputError: Empty path, D is the current folder (or contains it), D is not a
            folder (or, without ``create``, missing), another writer held D for
            ``lock_timeout_s``, or writing fails (an OSError of the block included).
        ValueError: The block wrote a name outside ``owned``.
    """
    owns: Callable[[str], bool] = owned if callable(owned) else frozenset(owned).__contains__
    out = check_output_folder(out_dir, create=create, cwd_hint=cwd_hint)
    shown = str(out_dir)
    created: List[Path] = []
    try:
        with interrupts_deferred():
            created = _make_parents(out.parent)
        if not out.parent.is_dir():
            raise NotADirectoryError(errno.ENOTDIR, f"{out.parent} is not a directory")
    except OSError as e:
        raise OutputError(f"cannot create {shown}: {e.strerror or e}") from e
    try:
        with contextlib.ExitStack() as locks:
            locks.enter_context(_flock(out.parent, str(out.parent), lock_timeout_s))
            if out.is_dir():
                locks.enter_context(_flock(out, shown, lock_timeout_s))
            if os.path.lexists(out) and not out.is_dir():
                raise OutputError(f"{shown} exists and is not a directory")
            update = FolderUpdate(out, out)
            yield from _build_and_swap(update, shown, owns, check)
    except BaseException:
        _remove_created(created)
        raise


def _build_and_swap(
    update: FolderUpdate,
    shown: str,
    owns: Callable[[str], bool],
    check: Optional[Callable[[], None]],
) -> Iterator[FolderUpdate]:
    """:func:`folder_update` with the locks held (a generator: yields once)."""
    out = update.out
    parent = out.parent
    prefix = _temp_prefix(out.name)
    tmp: Optional[Path] = None
    made: List[str] = []  # this update's files
    linked: List[str] = []  # another result's files, hard-linked (or copied) into tmp
    foreign: List[str] = []  # entries moved into tmp that are not this update's
    old: Optional[Path] = None
    swapped = False
    try:
        try:
            with interrupts_deferred():  # no interruption between mkdir and knowing it
                tmp = _make_temp_dir(parent, prefix)
            if out.is_dir():
                os.chmod(tmp, stat.S_IMODE(os.stat(out).st_mode))
            with interrupts_deferred():  # what is rescued is known before any interrupt
                foreign += _remove_stale(parent, prefix, tmp, owns)
            update.path = tmp
            yield update
            made = sorted(n for n in os.listdir(tmp) if n not in foreign)
            stray = [n for n in made if not owns(n)]
            if stray:
                raise ValueError(f"{stray[0]} is not one of the files this update of {shown} owns")
            if out.is_dir():
                # carry the other entries over (each one recorded before it moves: a
                # cleanup never takes it for this update's)
                for e in os.scandir(out):
                    n = e.name
                    if owns(n) or n in made or _ATOMIC_TMP_RE.fullmatch(n):
                        continue  # replaced, or a dead writer's temporary file
                    if os.path.lexists(tmp / n):
                        continue  # rescued from a killed writer's build folder
                    if is_result_file(n) and (e.is_symlink() or e.is_file()):
                        try:  # stays in D until the swap: a link, not a move
                            os.link(out / n, tmp / n, follow_symlinks=False)
                        except OSError:
                            shutil.copy2(out / n, tmp / n, follow_symlinks=False)
                        linked.append(n)
                    else:
                        foreign.append(n)
                        os.rename(out / n, tmp / n)
            if check is not None:
                check()
            with interrupts_deferred():
                old = _swap_in(tmp, out)
                swapped = True
        except OSError as e:
            raise OutputError(f"cannot write into {shown}: {e.strerror or e}") from e
    finally:
        with interrupts_deferred():
            if tmp is not None and not swapped:
                mine = set(made + linked)
                with contextlib.suppress(OSError):  # everything this update made in tmp
                    mine = {n for n in os.listdir(tmp) if n not in foreign}
                _dispose(tmp, out, mine.__contains__)
            elif old is not None:
                # the old folder: the old set and the links (D holds them now) are
                # dropped, anything else (a file made in D meanwhile) goes back to D
                gone = set(made + linked)
                _dispose(old, out, lambda n: owns(n) or n in gone)
    update.written = [out / n for n in made]


def write_run(
    out_dir: Union[str, Path],
    columns: Mapping[str, np.ndarray],
    summary: Mapping[str, Any],
    order: Sequence[str],
    figures: Optional[Callable[[Path], List[Path]]] = None,
    *,
    lock_timeout_s: float = LOCK_TIMEOUT_S,
) -> List[Path]:
    """Write trajectory.csv, summary.json and the figures of a run, all or nothing.

    A :func:`folder_update` of ``out_dir`` (D) whose set is every result file
    (:func:`is_result_file`): a reader of D sees the complete old result or the complete
    new one; the previous result's files (:data:`RESULT_FILES`, the figures) go with it,
    so no stale figure or validation.json of an older run stays beside the new one; any
    other entry of D (a user's file or folder) is kept. Writers of one D take turns. On
    failure or interruption only what this call created is removed. A symbolic link D is
    followed.

    Args:
        out_dir: Result folder (created with its parents if missing).
        columns: Column name -> values.
        summary: summary.json content.
        order: CSV column order.
        figures: Optional ``figures(folder) -> written paths`` rendering into ``folder``.
        lock_timeout_s: Longest wait for another writer of D [s].

    Returns:
        The written files, at their final place in D.

    Raises:
        OutputError: Empty path, D is the current folder (or contains it), D exists and
            is not a folder, or the folder cannot be written.
    """
    with folder_update(out_dir, is_result_file, lock_timeout_s=lock_timeout_s) as up:
        text = trajectory_csv_text(columns, order)
        (up.path / "trajectory.csv").write_text(text, encoding="utf-8")
        (up.path / "summary.json").write_text(summary_json_text(summary), encoding="utf-8")
        if figures is not None:
            figures(up.path)
    return up.written
