"""Writing a few single files as one set (:func:`write_file_set`).

The files of a set (in any folders, e.g. ``rrr-pin torques``' table and its record
``OUT.csv.inputs.json``) always come from the same call: each is written complete
beside its target (as :func:`rrr_pin.atomic_files.atomic_write` writes one file), then
all are renamed into place with SIGINT/SIGTERM/SIGHUP held back, under the lock of each
target (:mod:`rrr_pin.output_locks`: a lock file ``.<name>.rrr-pin-lock``, removed when
released). A set of files in one folder that replaces an earlier set as a whole is a
folder update instead (:func:`rrr_pin.results.folder_update`).
"""

from __future__ import annotations

import contextlib
import functools
import os
from pathlib import Path
from typing import Dict, List, Sequence, Tuple, Union

from .atomic_files import _temp_name, _unlink_all, _write_temp, _write_text, output_target
from .errors import OutputError
from .output_locks import LOCK_TIMEOUT_S, _file_lock
from .signals import interrupts_deferred

__all__ = [
    "write_file_set",
]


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
      flock(2) (as :func:`~rrr_pin.output_locks.folder_lock` holds a folder) from
      before the first temporary file to after the last rename, and removed on release;
      the locks are taken in one order (sorted by path), so writers of overlapping sets
      take turns and never wait on each other in a circle. A writer killed by SIGKILL
      leaves its lock file, which the next writer takes over and removes.
    * Every file is first written complete and fsynced to a temporary file beside its
      target (as :func:`~rrr_pin.atomic_files.atomic_write` does); then the targets are
      replaced with ``rename(2)``, in the order given, with SIGINT, SIGTERM and SIGHUP
      held back (:func:`~rrr_pin.signals.interrupts_deferred`): a signal takes effect
      only after the last rename. A rename that fails puts the files already renamed back as they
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
            locks.enter_context(_file_lock(targets[i], str(shown[i]), lock_timeout_s))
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
                        undo = _temp_name(t)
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
