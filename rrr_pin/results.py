"""Writing results atomically: single files and whole result folders.

Every writer here writes to a temporary file beside the target and moves it into place
only once complete, so a failure never leaves a half-written result.

* Single files (:func:`atomic_write`): a temporary file and ``rename(2)``; the target
  is checked by :func:`output_target` (symlinks written through, special files and a
  command's own input refused).
* Result folders (:func:`write_run`): built complete in a hidden folder beside the
  destination D and swapped in with one ``renameat2(2)`` (``RENAME_EXCHANGE``), under
  :func:`folder_lock`; the old result's files go as a whole, a user's other files in D
  stay; SIGINT/SIGTERM/SIGHUP are held back across the swap and its bookkeeping.

The files' columns and formats, and the readers of run folders and motion CSVs, are in
:mod:`rrr_pin.run_folder` (re-exported here under their old names).
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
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
    "LOCK_TIMEOUT_S",
    "MOTION_COLUMNS",
    "Motion",
    "PLATFORM_COLUMNS",
    "RESULT_FILES",
    "SLIDER_COLUMNS",
    "atomic_write",
    "atomic_write_text",
    "check_motion_result",
    "csv_text",
    "folder_lock",
    "format_float",
    "is_result_file",
    "output_target",
    "read_csv_table",
    "read_motion_csv",
    "torque_columns",
    "trajectory_csv_text",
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
    parent = p.parent
    try:
        mode: Optional[int] = stat.S_IMODE(os.stat(p).st_mode)
    except OSError:
        mode = None
    _remove_dead_temp_files(parent, p.name)
    tmp = parent / f".{p.name}.{os.getpid()}.{secrets.token_hex(6)}.tmp"
    try:
        # O_EXCL: never another's file; 0o666 under the umask: the usual file mode
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, 0o666)
    except OSError as e:
        raise OutputError(f"cannot write to {shown.parent}: {e.strerror or e}") from e
    try:
        if mode is not None:
            os.fchmod(fd, mode)
        if binary:
            with os.fdopen(fd, "wb") as fh:
                write(fh)
        else:
            with os.fdopen(fd, "w", encoding="utf-8", newline="") as fh:
                write(fh)
        os.replace(tmp, p)
    except BaseException as e:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(e, OSError):
            raise OutputError(f"cannot write {shown}: {e.strerror or e}") from e
        raise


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
#: How long a writer waits for another one writing the same result folder [s].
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


def _dispose(folder: Path, home: Path, replaced: Iterable[str] = ()) -> List[str]:
    """Empty and remove a build folder: result files (and the names in ``replaced``) are
    deleted, anything else (a user's file) goes back to ``home``; what cannot go back
    stays, and so does the folder (a later run retries), so no foreign file is lost.

    Returns:
        The names moved to ``home``.
    """
    replaced = set(replaced)
    moved: List[str] = []
    try:
        entries = list(os.scandir(folder))
    except FileNotFoundError:
        return moved
    for e in entries:
        src = folder / e.name
        try:
            if is_result_file(e.name) or e.name in replaced:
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


def _remove_stale(parent: Path, prefix: str, keep: Path, rescue_into: Path) -> List[str]:
    """Build folders of D left by a killed run (only called with D's lock held, so no
    live writer owns one): result files deleted, anything else rescued.

    Returns:
        The names rescued into ``rescue_into``.
    """
    rescued: List[str] = []
    for e in os.scandir(parent):
        if (
            e.name.startswith(prefix)
            and e.is_dir(follow_symlinks=False)
            and parent / e.name != keep
        ):
            rescued += _dispose(parent / e.name, rescue_into)
    return rescued


@contextlib.contextmanager
def folder_lock(
    folder: Union[str, Path], what: Optional[str] = None, timeout_s: float = LOCK_TIMEOUT_S
) -> Iterator[None]:
    """Hold flock(2) on a folder: writers of one result folder take turns.

    The lock lives with the open folder (released when the process ends, also on
    SIGKILL), so nothing is left behind. After waiting, the path is checked to still
    name the locked folder (another writer may have swapped it), else it is retried.

    Args:
        folder: An existing folder.
        what: How to name it in messages (default ``folder``).
        timeout_s: Longest wait [s].

    Raises:
        OutputError: The folder cannot be opened, or another writer held it for
            ``timeout_s``.
    """
    shown = str(folder) if what is None else what
    if not _HAVE_FLOCK:  # pragma: no cover
        yield
        return
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
        except OSError as e:
            raise OutputError(f"cannot open {shown}: {e.strerror or e}") from e
        try:
            while True:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    break
                except BlockingIOError:
                    if time.monotonic() > deadline:
                        raise OutputError(
                            f"another rrr-pin process has been writing {shown} for "
                            f"{timeout_s:g} s; try again when it has finished"
                        ) from None
                    time.sleep(0.02)
            try:
                now = os.stat(folder)
                st = os.fstat(fd)
                same = (now.st_dev, now.st_ino) == (st.st_dev, st.st_ino)
            except FileNotFoundError:
                same = False
            if same:
                break
        except BaseException:
            os.close(fd)
            raise
        os.close(fd)
        if not os.path.isdir(folder):
            raise OutputError(f"{shown} disappeared while waiting for another writer")
    try:
        yield
    finally:
        os.close(fd)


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

    The result is built in a hidden folder ``.<D>.rrr-pin-<hex>`` beside ``out_dir`` (D)
    and swapped in as a whole (:func:`_swap_in`): a reader of D sees the complete old
    result or the complete new one. The previous result's files (:data:`RESULT_FILES`,
    the figures) go with it, so no stale figure or validation.json of an older run stays
    beside the new one; any other entry of D (a user's file or folder) is kept. Writers
    of one D take turns (:func:`folder_lock`). On failure or interruption only what this
    call created is removed; a build folder left by a killed run (SIGKILL) is removed by
    the next write into D. A symbolic link D is followed.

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
    shown = str(out_dir)
    if shown == "":
        raise OutputError("the output folder path is empty")
    out = Path(os.path.realpath(out_dir))
    cwd = Path(os.path.realpath(os.getcwd()))
    if out == cwd or out in cwd.parents:
        raise OutputError(
            f"{shown} is the current folder or contains it; a result replaces "
            "its folder as a whole, so name a result folder (e.g. --out results)"
        )
    if os.path.lexists(out) and not out.is_dir():
        raise OutputError(f"{shown} exists and is not a directory")
    try:
        with interrupts_deferred():
            created = _make_parents(out.parent)
        if not out.parent.is_dir():
            raise NotADirectoryError(errno.ENOTDIR, f"{out.parent} is not a directory")
    except OSError as e:
        raise OutputError(f"cannot create {shown}: {e.strerror or e}") from e
    try:
        with folder_lock(out.parent, str(out.parent), lock_timeout_s):
            if out.is_dir():
                with folder_lock(out, shown, lock_timeout_s):
                    return _write_locked(out, shown, columns, summary, order, figures)
            return _write_locked(out, shown, columns, summary, order, figures)
    except BaseException:
        for d in reversed(created):
            try:
                os.rmdir(d)
            except OSError:
                break
        raise


def _write_locked(
    out: Path,
    shown: str,
    columns: Mapping[str, np.ndarray],
    summary: Mapping[str, Any],
    order: Sequence[str],
    figures: Optional[Callable[[Path], List[Path]]],
) -> List[Path]:
    """:func:`write_run` with the locks held."""
    parent = out.parent
    if os.path.lexists(out) and not out.is_dir():
        raise OutputError(f"{shown} exists and is not a directory")
    prefix = _temp_prefix(out.name)
    tmp: Optional[Path] = None
    new: List[str] = []
    foreign: List[str] = []  # entries moved into tmp that are not this run's
    old: Optional[Path] = None
    swapped = False
    try:
        try:
            with interrupts_deferred():  # no interruption between mkdir and knowing it
                tmp = _make_temp_dir(parent, prefix)
            if out.is_dir():
                os.chmod(tmp, stat.S_IMODE(os.stat(out).st_mode))
            with interrupts_deferred():  # what is rescued is known before any interrupt
                foreign += _remove_stale(parent, prefix, keep=tmp, rescue_into=tmp)
            (tmp / "trajectory.csv").write_text(
                trajectory_csv_text(columns, order), encoding="utf-8"
            )
            (tmp / "summary.json").write_text(summary_json_text(summary), encoding="utf-8")
            if figures is not None:
                figures(tmp)
            new = sorted(
                e.name
                for e in os.scandir(tmp)
                if not e.name.startswith(".") and e.name not in foreign
            )
            if out.is_dir():
                # carry the entries that are not part of the old result over (each one
                # recorded before it moves: a cleanup never takes it for this run's)
                for e in os.scandir(out):
                    if not (
                        is_result_file(e.name) or e.name in new or os.path.lexists(tmp / e.name)
                    ):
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
                with contextlib.suppress(OSError):  # everything this run made in tmp
                    new = [n for n in os.listdir(tmp) if n not in foreign]
                _dispose(tmp, out, new)
            elif old is not None:
                _dispose(old, out, new)
    return [out / n for n in new]
