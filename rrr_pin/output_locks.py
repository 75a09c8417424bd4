"""Locks that make writers of one output take turns.

* A folder (:func:`folder_lock`): flock(2) on the open folder itself;
  :func:`rrr_pin.results.folder_update` holds it on a result folder D and D's parent, a
  sweep and ``rrr-pin validate`` on their folders.
* A file (``_file_lock``, for :func:`rrr_pin.file_sets.write_file_set`): flock(2) on a
  lock file ``.<name>.rrr-pin-lock`` beside it, created when missing and removed when
  released (a writer waiting on a removed lock file retries on the path's new one; one
  killed by SIGKILL leaves the file, which the next writer takes over and removes).

A lock lives with its open file (released when the process ends, also on SIGKILL). A
writer waits for another one at most :data:`LOCK_TIMEOUT_S` (or the timeout it is
given), then gives up with an :class:`~rrr_pin.errors.OutputError` (exit status 7).
"""

from __future__ import annotations

import contextlib
import os
import time
from pathlib import Path
from typing import Iterator, List, Optional, Sequence, Union

from .atomic_files import _temp_prefix
from .errors import OutputError
from .signals import interrupts_deferred

try:
    import fcntl

    _HAVE_FLOCK = True
except ImportError:  # pragma: no cover - not POSIX: writers are not serialised
    _HAVE_FLOCK = False

__all__ = [
    "LOCK_TIMEOUT_S",
    "folder_lock",
]

#: How long a writer waits for another one writing the same result folder or file [s].
LOCK_TIMEOUT_S = 300.0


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


def _file_lock(
    target: Path, shown: str, timeout_s: float
) -> contextlib.AbstractContextManager[None]:
    """The lock of the file ``target``: flock(2) on its lock file ``.<name>.rrr-pin-lock``
    beside it (see :func:`_flock`).

    Args:
        target: The file (symbolic links resolved).
        shown: How to name it in messages.
        timeout_s: Longest wait [s].
    """
    lock = target.parent / (_temp_prefix(target.name) + "lock")
    return _flock(lock, shown, timeout_s, lock_file=True)
