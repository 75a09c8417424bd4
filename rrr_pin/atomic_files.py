"""Writing one file atomically, and the names of rrr-pin's hidden entries beside a target.

A file is written complete to a temporary file ``.<name>.<pid>.<hex>.tmp`` beside it and
moved into place with one ``rename(2)`` (:func:`atomic_write`), so a reader sees the
whole old file or the whole new one and a failure never leaves a half-written file. The
target is checked first by :func:`output_target`: a symbolic link is written through,
a directory, a special file and a command's own input are refused. A temporary file left
by a killed writer (its process id no longer runs) is removed by the next writer of the
same name.

The lower building blocks of the other writers are here too, private to the family of
writer modules (:mod:`rrr_pin.output_locks`, :mod:`rrr_pin.file_sets`,
:mod:`rrr_pin.results`; tests/test_package.py checks no other module uses them): the
temporary file of a set's member (``_write_temp``), the prefix ``.<name>.rrr-pin-`` of
the hidden build folders and lock files (``_temp_prefix``), and ``renameat2(2)``
(``_renameat2``: ``RENAME_EXCHANGE`` and ``RENAME_NOREPLACE``, when libc, kernel and
filesystem have them).
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import hashlib
import os
import re
import secrets
import stat
from pathlib import Path
from typing import Any, Callable, List, Mapping, Optional, Sequence, Union

from .errors import OutputError
from .signals import interrupts_deferred

__all__ = [
    "atomic_write",
    "atomic_write_text",
    "output_target",
]

#: Temporary files of :func:`atomic_write` (``.<name>.<pid>.<hex>.tmp``).
_ATOMIC_TMP_RE = re.compile(r"\.(.+)\.\d+\.[0-9a-f]{12}\.tmp")
#: Name part that marks rrr-pin's hidden build folders (``.<D name>.rrr-pin-<hex>``) and
#: lock files (``.<name>.rrr-pin-lock``).
_TMP_TAG = ".rrr-pin-"

_RENAME_NOREPLACE = 1
_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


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
    tmp = _temp_name(p)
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


def _temp_name(p: Path) -> Path:
    """A new name ``.<name>.<pid>.<hex>.tmp`` beside ``p`` for a temporary file of this
    process (:data:`_ATOMIC_TMP_RE` matches it; a later writer removes it once the
    process is gone)."""
    return p.parent / f".{p.name}.{os.getpid()}.{secrets.token_hex(6)}.tmp"


def _temp_prefix(name: str) -> str:
    """Prefix ``.<name>.rrr-pin-`` of the hidden build folders of a folder ``name`` and
    of the lock file of a file ``name`` (within the 255-byte name limit)."""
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
