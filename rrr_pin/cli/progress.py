"""Progress bars of the long commands: tqdm on a terminal, nothing otherwise."""

from __future__ import annotations

import sys

__all__ = ["progress_bar"]


def progress_bar(iterable, total: int, desc: str, unit: str = "step", delay: float = 0.0):
    """A tqdm progress bar on a terminal (shown once ``delay`` seconds have passed), the
    bare iterable otherwise."""
    if not sys.stderr.isatty():
        return iterable
    from tqdm import tqdm

    return tqdm(iterable, total=total, desc=desc, unit=unit, leave=False, delay=delay)
