"""Stored references compared as numbers, never as bytes.

A reference file (a summary.json, a CSV) written on one machine is read back on another,
whose numpy picks other SIMD kernels (AVX2 against AVX-512, another OpenBLAS core type):
those round differently in the last bit, and the planners carry a few ulps through their
iterations. So a reference is compared value by value: the structure, every key (in
order), every string and every integer exactly; every float to a relative tolerance with
an absolute floor for values that are round-off around zero.

The tolerances (:data:`RTOL`, :data:`ATOL`) sit between what another CPU changes and
what a real change of a result changes:

- another CPU: measured on this machine by rerunning every reference case with numpy's
  AVX-512 kernels, or all its dispatched kernels, switched off
  (``NPY_DISABLE_CPU_FEATURES``) and OpenBLAS on one thread instead of two
  (tests/test_reference.py runs the same): the closed-form and active-set cases move by
  at most 1.3e-16 relative, the global (SCP + interior-point) cases by 3.2e-14 on their
  values and 8.1e-13 on an iteration's decrease (relative to its objective, see
  ``relative_to``);
- a real change: the smallest change this project made on purpose to a stored
  reference moved values by 2.2e-10 relative (a solver's warm start); a model or
  planner change moves them by 1e-8 and more.

1e-11 relative is 12x above the first and 22x below the second. The absolute floor,
1e-12 in the value's own SI unit, is for values whose exact value is zero (a bound's
violation, measured 9e-16 here and 1.4e-15 with AVX2): their round-off is ~1e-16 of the
quantities (m, N m of order 0.1-20) they are computed from, and 1e-12 is far below any
quantity the package reports. SLSQP, which stops at an objective tolerance, needs its
own (tests/test_summary.py).
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path
from types import MappingProxyType
from typing import Any, Callable, List, Mapping, Union

__all__ = [
    "ATOL",
    "RTOL",
    "ReferenceMismatch",
    "assert_csv_matches",
    "assert_json_matches",
    "compare",
]

#: Relative tolerance of a float against its reference (see the module docstring).
RTOL = 1e-11
#: Absolute floor [the value's SI unit] for values that are round-off around zero.
ATOL = 1e-12


class ReferenceMismatch(AssertionError):
    """A value, key or structure that differs from the reference; names where."""


def _close(a: float, b: float, rtol: float, atol: float, scale: float) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    if math.isinf(a) or math.isinf(b):
        return a == b
    return abs(a - b) <= atol + rtol * max(abs(a), abs(b), scale)


def compare(
    new: Any,
    old: Any,
    *,
    rtol: float = RTOL,
    atol: float = ATOL,
    relative_to: Mapping[str, str] = MappingProxyType({}),
    where: str = "$",
    scale: float = 0.0,
) -> List[str]:
    """Every difference of ``new`` from ``old`` (parsed JSON values), as ``where: what``.

    Dicts must have the same keys in the same order, lists the same length, strings,
    booleans, ``None`` and integers the same value and type; floats agree to
    ``atol + rtol * max(|new|, |old|, scale)``.

    Args:
        new: The value computed now.
        old: The stored reference.
        rtol: Relative tolerance of floats.
        atol: Absolute tolerance of floats [the value's unit].
        relative_to: Key -> the sibling key whose reference value also scales its
            tolerance: a value computed as the difference of two values of that size
            (an SCP step's predicted decrease, a difference of objectives) carries their
            round-off, not its own size's.
        where: The path of ``new`` in the document, for the messages.
        scale: A magnitude the tolerance of a float is relative to besides its own.

    Returns:
        One line per difference; empty when they match.
    """
    if isinstance(old, bool) or old is None or isinstance(old, str):
        return [] if type(new) is type(old) and new == old else [f"{where}: {new!r} != {old!r}"]
    if isinstance(old, int):
        return [] if type(new) is int and new == old else [f"{where}: {new!r} != {old!r} (integer)"]
    if isinstance(old, float):
        if type(new) is not float:
            return [f"{where}: {new!r} is not a float like {old!r}"]
        if _close(new, old, rtol, atol, scale):
            return []
        rel = abs(new - old) / max(abs(new), abs(old), scale)
        return [f"{where}: {new!r} != {old!r} (relative {rel:.2e} > {rtol:g})"]
    if isinstance(old, dict):
        if not isinstance(new, dict):
            return [f"{where}: {type(new).__name__} where the reference has an object"]
        if list(new) != list(old):
            return [f"{where}: keys {list(new)} != {list(old)}"]
        out: List[str] = []
        for k in old:
            ref = old.get(relative_to.get(k, ""))
            out += compare(
                new[k],
                old[k],
                rtol=rtol,
                atol=atol,
                relative_to=relative_to,
                where=f"{where}.{k}",
                scale=abs(ref) if isinstance(ref, float) else 0.0,
            )
        return out
    if isinstance(old, list):
        if not isinstance(new, list) or len(new) != len(old):
            n = len(new) if isinstance(new, list) else type(new).__name__
            return [f"{where}: {n} items where the reference has {len(old)}"]
        out = []
        for i, (a, b) in enumerate(zip(new, old, strict=True)):
            out += compare(
                a, b, rtol=rtol, atol=atol, relative_to=relative_to, where=f"{where}[{i}]"
            )
        return out
    raise TypeError(f"{where}: no rule for a reference value of type {type(old).__name__}")


def _raise(diffs: List[str], name: str) -> None:
    if diffs:
        shown = "\n  ".join(diffs[:20])
        more = f"\n  (+{len(diffs) - 20} more)" if len(diffs) > 20 else ""
        raise ReferenceMismatch(
            f"{name}: {len(diffs)} difference(s) from the reference:\n  {shown}{more}"
        )


def assert_json_matches(
    new: Union[str, Any],
    reference: Path,
    *,
    rtol: float = RTOL,
    atol: float = ATOL,
    relative_to: Mapping[str, str] = MappingProxyType({}),
    ignore: Callable[[str], bool] = lambda key: False,
) -> None:
    """Assert that a JSON document (text or parsed) matches the stored file as numbers.

    Args:
        new: The document computed now, as text or as parsed values.
        reference: The stored reference file.
        rtol: Relative tolerance of floats.
        atol: Absolute tolerance of floats.
        relative_to: Key -> sibling key that also scales its tolerance (see :func:`compare`).
        ignore: Whether a key's value (at any depth) is left out of the comparison
            (timings); the key must still be present in both.
    """
    a = json.loads(new) if isinstance(new, str) else new
    b = json.loads(reference.read_text(encoding="utf-8"))
    diffs = compare(
        _blank(a, ignore), _blank(b, ignore), rtol=rtol, atol=atol, relative_to=relative_to
    )
    _raise(diffs, reference.name)


def _blank(value: Any, ignore: Callable[[str], bool]) -> Any:
    if isinstance(value, dict):
        return {k: (None if ignore(k) else _blank(v, ignore)) for k, v in value.items()}
    if isinstance(value, list):
        return [_blank(v, ignore) for v in value]
    return value


def _cell(text: str) -> Any:
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


def assert_csv_matches(
    new: str, reference: Path, *, rtol: float = RTOL, atol: float = ATOL
) -> None:
    """Assert that a CSV text matches the stored CSV: the same header, the same number of
    rows, text cells equal, numeric cells to the tolerance (integers exactly)."""
    a = list(csv.reader(io.StringIO(new)))
    b = list(csv.reader(io.StringIO(reference.read_text(encoding="utf-8"))))
    if not b or a[:1] != b[:1]:
        _raise([f"header {a[:1]} != {b[:1]}"], reference.name)
    _raise(
        compare(
            [[_cell(c) for c in r] for r in a],
            [[_cell(c) for c in r] for r in b],
            rtol=rtol,
            atol=atol,
        ),
        reference.name,
    )
