"""Writing results atomically: single files and whole result folders.

Every writer here writes to a temporary file or folder beside the target and moves it
into place only once complete, so a failure never leaves a half-written result.

* Single files (:func:`atomic_write`): a temporary file and ``rename(2)``; the target
  is checked by :func:`output_target` (symlinks written through, special files and a
  command's own input refused).
* A few single files as one set (:func:`write_file_set`, e.g. ``rrr-pin torques``' table
  and its record): each written aside, then all renamed with SIGINT/SIGTERM/SIGHUP held
  back, under a flock(2)-held lock file ``.<name>.rrr-pin-lock`` per target (removed
  when released).
* Sets of files in a folder (:func:`folder_update`, the one folder writer): built
  complete in a hidden folder beside the destination D and swapped in with one
  ``renameat2(2)`` (``RENAME_EXCHANGE``), under :func:`folder_lock` on D's parent and
  D; the set's earlier files go as a whole (also one not written this time), every
  other entry of D stays; SIGINT/SIGTERM/SIGHUP are held back across the swap and its
  bookkeeping; an optional check runs under the locks just before the swap. A run
  (:func:`write_run`), a study's outputs (:func:`rrr_pin.studies.write_study_files`)
  and track's files (:func:`rrr_pin.tracking.write_tracking`) are such updates.

The files' columns and formats, and the readers of run folders and motion CSVs, are in
:mod:`rrr_pin.run_folder` (re-exported here under their old names).
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import functools
import hashlib
import os
import re
import secrets
import shutil
import stat
import time
from pathlib import Path
from typing import (
    Any,
    Callable,
    Dict,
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

from .errors import OutputError
from .run_folder import (
    MOTION_COLUMNS,
    PLATFORM_COLUMNS,
    SLIDER_COLUMNS,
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

try:
    import fcntl

    _HAVE_FLOCK = True
except ImportError:  # pragma: no cover - not POSIX: writers are not serialised
    _HAVE_FLOCK = False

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


def output_target(
    path: Union[str, Path], inputs: Sequence[Union[str, Path]] = (), what: str = "output"
) -> Path:
    """The file an output named ``path`` really writes, after refusing unsafe targets.

    A symbolic link is written through (its target is replaced, the link stays); an
    existing target must be a regular file; a target that is one of ``inputs`` (the same
    file, also through links) is refused, so an input is never overwritten by its output.

    Args:
        path: The output path the user gave.
        inputs: Files read by the same command.
        what: What the output is, for messages.

    Returns:
        The absolute path to write (the symlink's target, else ``path``).

    Raises:
        OutputError: Empty path, a directory, a special file (character or block device,
            FIFO, socket), a symlink loop, or one of the inputs.
    """
    if str(path) == "":
        raise OutputError(f"the {what} path is empty")
    p = Path(path)
    target = Path(os.path.realpath(p))
    try:
        st = os.stat(target)
    except FileNotFoundError:
        return target
    except OSError as e:
        raise OutputError(f"cannot write {p}: {e.strerror or e}") from e
    if stat.S_ISDIR(st.st_mode):
        raise OutputError(f"cannot write {p}: it is a directory")
    if not stat.S_ISREG(st.st_mode):
        raise OutputError(
            f"cannot write {p}: it is a {_file_kind(st.st_mode)}; an {what} "
            "must be a regular file or a new path"
        )
    for inp in inputs:
        try:
            same = os.path.samefile(target, inp)
        except OSError:
            continue
        if same:
            raise OutputError(
                f"cannot write {p}: it is the input file {inp}; choose another {what} path"
            )
    return target


def _file_kind(mode: int) -> str:
    for test, name in (
        (stat.S_ISCHR, "character device"),
        (stat.S_ISBLK, "block device"),
        (stat.S_ISFIFO, "FIFO (named pipe)"),
        (stat.S_ISSOCK, "socket"),
    ):
        if test(mode):
            return name
    return "special file"  # pragma: no cover - every kind is named above


def atomic_write(
    path: Union[str, Path], write: Callable[[Any], None], binary: bool = False
) -> None:
    """Write a file through a temporary file beside it and an atomic rename.

    The target is checked by :func:`output_target` first: a symlink is written through,
    a special file or a directory is refused. An existing file keeps its permission bits.

    Args:
        path: Target file.
        write: Called with the open temporary file; writes the content.
        binary: Open the file in binary mode (else UTF-8 text, no newline translation).

    Raises:
        OutputError: The target is not a regular file, or the directory or the file
            cannot be written.
    """
    shown = Path(path)
    p = output_target(path)
    made: List[Path] = []
    try:
        _write_temp(p, shown, write, binary, made)
        with interrupts_deferred():  # renamed and forgotten in one step
            os.replace(made[0], p)
            made.clear()
    except OSError as e:
        raise OutputError(f"cannot write {shown}: {e.strerror or e}") from e
    finally:
        _unlink_all(made)


def _write_temp(
    p: Path,
    shown: Path,
    write: Callable[[Any], None],
    binary: bool,
    made: List[Path],
    *,
    fsync: bool = False,
) -> None:
    """Write a complete temporary file ``.<name>.<pid>.<hex>.tmp`` beside ``p``.

    The file is appended to ``made`` as soon as it exists (before any interrupt can
    land), so the caller removes it whatever happens; it has ``p``'s permission bits
    when ``p`` exists.

    Raises:
        OutputError: The temporary file cannot be created.
        OSError: Writing it fails.
    """
    parent = p.parent
    try:
        mode: Optional[int] = stat.S_IMODE(os.stat(p).st_mode)
    except OSError:
        mode = None
    _remove_dead_temp_files(parent, p.name)
    tmp = parent / f".{p.name}.{os.getpid()}.{secrets.token_hex(6)}.tmp"
    with interrupts_deferred():  # created and recorded in one step
        try:
            # O_EXCL: never another's file; 0o666 under the umask: the usual file mode
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, 0o666)
        except OSError as e:
            raise OutputError(f"cannot write to {shown.parent}: {e.strerror or e}") from e
        made.append(tmp)
    with os.fdopen(fd, "wb" if binary else "w", **({} if binary else _TEXT)) as fh:
        if mode is not None:
            os.fchmod(fd, mode)
        write(fh)
        if fsync:
            fh.flush()
            os.fsync(fd)


def _write_text(fh: Any, text: str) -> None:
    fh.write(text)


#: How :func:`atomic_write` opens a text file: UTF-8, no newline translation.
_TEXT: Mapping[str, Any] = {"encoding": "utf-8", "newline": ""}


def _unlink_all(paths: List[Path]) -> None:
    """Remove the files of ``paths`` (this process's own temporary files) and empty the
    list, each one forgotten as it goes."""
    with interrupts_deferred():
        while paths:
            with contextlib.suppress(OSError):
                os.unlink(paths[-1])
            paths.pop()


def _remove_dead_temp_files(parent: Path, name: str) -> None:
    """Remove temporary files of :func:`atomic_write` for ``name`` left by a killed
    writer (the process id in their name no longer runs)."""
    try:
        entries = [e.name for e in os.scandir(parent) if e.name.startswith(f".{name}.")]
    except OSError:
        return
    for entry in entries:
        m = _ATOMIC_TMP_RE.fullmatch(entry)
        if m is None or m.group(1) != name:
            continue
        pid = int(entry[len(name) + 2 :].split(".", 1)[0])
        try:
            os.kill(pid, 0)
            continue  # alive (or not ours to signal): maybe writing now
        except ProcessLookupError:
            pass
        except OSError:
            continue
        with contextlib.suppress(OSError):
            os.unlink(parent / entry)


def atomic_write_text(path: Union[str, Path], text: str) -> None:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_write`).

    Raises:
        OutputError: The directory cannot be written.
    """
    atomic_write(path, lambda fh: fh.write(text))


# ------------------------------------------------------------------ result folders
#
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
#: Temporary files of :func:`atomic_write` (``.<name>.<pid>.<hex>.tmp``).
_ATOMIC_TMP_RE = re.compile(r"\.(.+)\.\d+\.[0-9a-f]{12}\.tmp")
#: How long a writer waits for another one writing the same result folder or file [s].
LOCK_TIMEOUT_S = 300.0
#: Name part that marks rrr-pin's hidden build folders: ``.<D name>.rrr-pin-<hex>``.
_TMP_TAG = ".rrr-pin-"

_RENAME_NOREPLACE = 1
_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def is_result_file(name: str) -> bool:
    """Whether a folder entry is part of an rrr-pin result (replaced with the result)."""
    m = _ATOMIC_TMP_RE.fullmatch(name)
    if m is not None:
        name = m.group(1)
    return name in RESULT_FILES or _FIGURE_RE.fullmatch(name) is not None


def _temp_prefix(name: str) -> str:
    """Prefix of D's hidden build folders (within the 255-byte name limit)."""
    if len(name.encode()) > 200:
        name = name[:150] + "~" + hashlib.sha256(name.encode()).hexdigest()[:12]
    return f".{name}{_TMP_TAG}"


_renameat2_fn: Any = None


def _libc_renameat2() -> Any:
    """libc's renameat2 (glibc >= 2.28), or None."""
    global _renameat2_fn
    if _renameat2_fn is None:
        fn: Any = False
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            fn = libc.renameat2
            fn.argtypes = [
                ctypes.c_int,
                ctypes.c_char_p,
                ctypes.c_int,
                ctypes.c_char_p,
                ctypes.c_uint,
            ]
            fn.restype = ctypes.c_int
        except (OSError, AttributeError):
            fn = False
        _renameat2_fn = fn
    return _renameat2_fn or None


def _renameat2(src: Path, dst: Path, flags: int) -> bool:
    """rename(2) with ``flags``; False when libc, kernel or filesystem cannot do it.

    Raises:
        OSError: Any other failure of the call.
    """
    fn = _libc_renameat2()
    if fn is None:
        return False
    if fn(_AT_FDCWD, os.fsencode(src), _AT_FDCWD, os.fsencode(dst), flags) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.EOPNOTSUPP, errno.ENOTSUP):
        return False
    raise OSError(err, os.strerror(err), str(src), None, str(dst))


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


@contextlib.contextmanager
def folder_lock(
    folder: Union[str, Path],
    what: Optional[str] = None,
    timeout_s: float = LOCK_TIMEOUT_S,
    *,
    create: bool = False,
) -> Iterator[None]:
    """Hold flock(2) on a folder: writers of one result folder take turns.

    The lock lives with the open folder (released when the process ends, also on
    SIGKILL), so nothing is left behind. After waiting, the path is checked to still
    name the locked folder (another writer may have swapped it), else it is retried.

    Args:
        folder: The folder (it must exist unless ``create``).
        what: How to name it in messages (default ``folder``).
        timeout_s: Longest wait [s].
        create: Create the folder and its missing parents first; those created are
            removed again (if still empty) when the block fails.

    Raises:
        OutputError: Empty path (with ``create``), the folder cannot be created or
            opened, or another writer held it for ``timeout_s``.
    """
    created: List[Path] = []
    if create:
        if str(folder) == "":
            raise OutputError("the output folder path is empty")
        try:
            with interrupts_deferred():  # what was created is known before any interrupt
                created = _make_parents(Path(folder))
        except OSError as e:
            raise OutputError(f"cannot create {folder}: {e.strerror or e}") from e
        if not os.path.isdir(folder):
            raise OutputError(f"{folder} exists and is not a directory")
    try:
        with _flock(folder, str(folder) if what is None else what, timeout_s):
            yield
    except BaseException:
        _remove_created(created)
        raise


@contextlib.contextmanager
def _flock(
    path: Union[str, Path], shown: str, timeout_s: float, *, lock_file: bool = False
) -> Iterator[None]:
    """:func:`folder_lock` on an existing folder or, with ``lock_file``, on the lock file
    ``path`` (created when missing, removed again on release while still held, so a
    writer waiting on the removed file retries on the path's new one)."""
    if not _HAVE_FLOCK:  # pragma: no cover
        yield
        return
    deadline = time.monotonic() + timeout_s
    if lock_file:  # O_NOFOLLOW: a symbolic link planted at the name is refused
        flags = os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC
    else:
        flags = os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC
    fd = -1
    mine = False  # the lock is held on the file the path names
    try:
        while True:
            with interrupts_deferred():  # opened (a lock file created) and recorded at once
                try:
                    fd = os.open(path, flags, 0o666)
                except OSError as e:
                    verb = "write" if lock_file else "open"
                    raise OutputError(f"cannot {verb} {shown}: {e.strerror or e}") from e
            while True:
                with interrupts_deferred():  # taken and recorded at once
                    try:
                        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                        held = True
                    except BlockingIOError:
                        held = False
                    mine = held and _names(path, fd, follow=not lock_file)
                if held:
                    break
                if time.monotonic() > deadline:
                    raise OutputError(
                        f"another rrr-pin process has been writing {shown} for "
                        f"{timeout_s:g} s; try again when it has finished"
                    )
                time.sleep(0.02)
            if mine:
                break
            # another writer swapped the folder or removed the lock file: the path's new one
            with interrupts_deferred():
                os.close(fd)
                fd = -1
            if not lock_file and not os.path.isdir(path):
                raise OutputError(f"{shown} disappeared while waiting for another writer")
        yield
    finally:
        with interrupts_deferred():
            if fd >= 0:
                if lock_file and mine:
                    with contextlib.suppress(OSError):
                        os.unlink(path)
                os.close(fd)


def _names(path: Union[str, Path], fd: int, *, follow: bool) -> bool:
    """Whether ``path`` still names the file open as ``fd``."""
    try:
        now = os.stat(path, follow_symlinks=follow)
    except FileNotFoundError:
        return False
    st = os.fstat(fd)
    return (now.st_dev, now.st_ino) == (st.st_dev, st.st_ino)


def _make_parents(folder: Path) -> List[Path]:
    """Create ``folder`` and its missing ancestors; the created ones, outermost first."""
    missing = []
    p = folder
    while not p.exists():
        missing.append(p)
        p = p.parent
    for d in reversed(missing):
        os.mkdir(d, 0o777)
    return list(reversed(missing))


def _remove_created(created: Sequence[Path]) -> None:
    """Remove the folders :func:`_make_parents` created, innermost first, if still empty."""
    for d in reversed(created):
        try:
            os.rmdir(d)
        except OSError:
            break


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


# ------------------------------------------------------------------ sets of files


def write_file_set(
    files: Sequence[Tuple[Union[str, Path], str]],
    *,
    inputs: Sequence[Union[str, Path]] = (),
    lock_timeout_s: float = LOCK_TIMEOUT_S,
) -> List[Path]:
    """Write a few text files (in any folders) as one set, so they always come from the
    same call: e.g. ``rrr-pin torques``' table and its record.

    * Each target is checked by :func:`output_target` (a symlink is written through; a
      directory, a special file or one of ``inputs`` is refused) before anything is
      written, and again once locked.
    * Each file has a lock file ``.<name>.rrr-pin-lock`` beside its target, held with
      flock(2) (as :func:`folder_lock` holds a folder) from before the first temporary
      file to after the last rename, and removed on release; the locks are taken in
      one order (sorted by path), so writers of overlapping sets take turns and never
      wait on each other in a circle. A writer killed by SIGKILL leaves its lock file,
      which the next writer takes over and removes.
    * Every file is first written complete and fsynced to a temporary file beside its
      target (as :func:`atomic_write` does); then the targets are replaced with
      ``rename(2)``, in the order given, with SIGINT, SIGTERM and SIGHUP held back
      (:func:`~rrr_pin.signals.interrupts_deferred`): a signal takes effect only after
      the last rename. A rename that fails puts the files already renamed back as they
      were (the earlier ones, kept as hard links; a file that did not exist is removed).
    * On an error or interruption before the renames nothing is replaced and only what
      this call created (its temporary files) is removed.

    Only SIGKILL or a power loss between two renames can leave a mixed set; a set whose
    last file records the others' digests shows it.

    Args:
        files: (path, text) pairs, written as UTF-8 with no newline translation, renamed
            in this order.
        inputs: Files read by the same command (never overwritten).
        lock_timeout_s: Longest wait for another writer of any of the files [s].

    Returns:
        The files written (symbolic links resolved), in the order given.

    Raises:
        OutputError: A target is refused (also two paths naming one file), another
            writer held one for ``lock_timeout_s``, or a file cannot be written.
    """
    shown = [Path(path) for path, _ in files]
    targets = [output_target(path, inputs=inputs) for path, _ in files]
    for i, t in enumerate(targets):
        if t in targets[:i]:
            j = targets.index(t)
            raise OutputError(f"cannot write {shown[i]}: it is the same file as {shown[j]}")
    made: List[Path] = []  # this call's temporary files not yet renamed
    kept: Dict[Path, Path] = {}  # target -> hard link to the file it replaces (the undo)
    renamed: List[Path] = []
    with contextlib.ExitStack() as locks:
        for i in sorted(range(len(targets)), key=lambda i: str(targets[i])):
            t = targets[i]
            lock = t.parent / (_temp_prefix(t.name) + "lock")
            locks.enter_context(_flock(lock, str(shown[i]), lock_timeout_s, lock_file=True))
        try:
            for i, (path, _) in enumerate(files):
                if output_target(path, inputs=inputs) != targets[i]:
                    raise OutputError(f"{shown[i]} changed while waiting for another writer")
            existed = {t for t in targets if os.path.lexists(t)}
            temps = []
            for i, (_, text) in enumerate(files):
                write = functools.partial(_write_text, text=text)
                _write_temp(targets[i], shown[i], write, False, made, fsync=True)
                temps.append(made[-1])
            with interrupts_deferred():
                for t in targets:
                    if t in existed:
                        undo = t.parent / f".{t.name}.{os.getpid()}.{secrets.token_hex(6)}.tmp"
                        with contextlib.suppress(OSError):  # no hard links: no undo
                            os.link(t, undo, follow_symlinks=False)
                            kept[t] = undo
                try:
                    for tmp, t in zip(temps, targets, strict=True):
                        os.replace(tmp, t)
                        made.remove(tmp)
                        renamed.append(t)
                except BaseException:
                    for t in reversed(renamed):
                        with contextlib.suppress(OSError):
                            if t in kept:
                                os.replace(kept.pop(t), t)
                            elif t not in existed:  # else it is gone: the new file stays
                                os.unlink(t)
                    raise
        except OSError as e:
            raise OutputError(f"cannot write {shown[len(renamed)]}: {e.strerror or e}") from e
        finally:
            with interrupts_deferred():
                _unlink_all(made)
                _unlink_all(list(kept.values()))
    for d in dict.fromkeys(t.parent for t in targets):  # the renames themselves on disk
        with contextlib.suppress(OSError):
            fd = os.open(d, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
    return targets
