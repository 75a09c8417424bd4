"""The design study on the sweep engine: designs in chunks on Dask (or here), their rows
checkpointed so that a killed study resumes (:class:`DesignEngine`).

The engine is the sweep's (:mod:`rrr_pin.sweep`): the same client
(:func:`~rrr_pin.sweep.dask_client`: a local cluster of ``--workers`` processes or the
scheduler of ``--scheduler``), the same guided chunking
(:func:`~rrr_pin.sweep.default_chunks`: chunks shrinking from 32 to 4 designs, submitted
in one ``client.map`` as opaque pickled blobs), the same resumption: every finished row
is kept in ``DIR/design_checkpoint.csv``, rewritten atomically
(:func:`~rrr_pin.results.atomic_write_text`) at most every half second and when the
engine stops (also on an error or Ctrl-C); a design whose row, in that checkpoint or in
an earlier complete ``DIR/design.csv``, has status ``ok`` and the design's
``inputs_sha256`` (:func:`~rrr_pin.studies.design_cases.design_key`) is not planned
again and its row is kept. The checkpoint is one of the study's set's names: the swap
that writes the finished set removes it.
"""

from __future__ import annotations

import csv
import pickle
import time
from pathlib import Path
from typing import Any, Callable, Dict, Iterable, List, Mapping, Optional, Sequence

from ..results import atomic_write_text, csv_text
from .design_cases import STATUS_OK, columns, design_key, evaluate_chunk, parse_row
from .design_grid import Design

__all__ = [
    "CHECKPOINT_NAME",
    "CSV_NAME",
    "DesignEngine",
    "read_rows",
]

#: The study's table in its output folder.
CSV_NAME = "design.csv"
#: The rows finished so far, while the study runs (removed with the finished set).
CHECKPOINT_NAME = "design_checkpoint.csv"

Progress = Callable[[Iterable, int, str], Iterable]


def read_rows(path: Path, header: Sequence[str]) -> Dict[str, Dict[str, Any]]:
    """The rows with status ok of an earlier table, by ``inputs_sha256``.

    A file that is missing, cannot be read, has another header (another robot's) or a
    cell that is not a number where one belongs gives no rows: its designs are planned
    again (the result is the same, only slower).
    """
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            reader = csv.DictReader(fh)
            if list(reader.fieldnames or []) != list(header):
                return {}
            rows = [parse_row(r) for r in reader if r.get("status") == STATUS_OK]
    except (OSError, UnicodeDecodeError, ValueError, csv.Error):
        return {}
    return {str(r["inputs_sha256"]): r for r in rows}


def _chunk_task(payload: bytes) -> List[Dict[str, Any]]:
    """The engine's task: a chunk of designs sent as one pickled blob (bytes are opaque
    to Dask's task parser; the blob is this process's own pure data)."""
    base, designs, n, source = pickle.loads(payload)
    return evaluate_chunk(base, designs, n, source)


class DesignEngine:
    """Plans designs, keeping every finished row and checkpointing them.

    Args:
        base: ``Config.to_dict()`` of the configuration every design starts from.
        n_actuated: The robot's actuators (the table's columns).
        out: The output folder (the checkpoint's and the earlier table's).
        client: A Dask client, or None (the designs run in this process).
        progress: ``progress(iterable, total, description)`` wrapper.
        checkpoint_s: Minimum time between two checkpoints [s].
    """

    def __init__(
        self,
        base: Mapping[str, Any],
        n_actuated: int,
        out: Path,
        client: Any = None,
        progress: Optional[Progress] = None,
        checkpoint_s: float = 0.5,
    ) -> None:
        self.base = dict(base)
        self.n = n_actuated
        self.out = Path(out)
        self.client = client
        self.progress = progress
        self.checkpoint_s = checkpoint_s
        self.header = columns(n_actuated)
        self.earlier: Dict[str, Dict[str, Any]] = {}
        for name in (CSV_NAME, CHECKPOINT_NAME):
            self.earlier.update(read_rows(self.out / name, self.header))
        #: Every row of this study so far, by inputs_sha256, in the order they came.
        self.rows: Dict[str, Dict[str, Any]] = {}
        self.ran = 0
        self.kept = 0
        self._last = 0.0

    def checkpoint(self) -> None:
        """Write the rows so far to the checkpoint (atomically)."""
        if not self.rows:
            return
        self.out.mkdir(parents=True, exist_ok=True)
        text = csv_text(self.header, ([r.get(c) for c in self.header] for r in self.rows.values()))
        atomic_write_text(self.out / CHECKPOINT_NAME, text)  # (None: an empty cell)
        self._last = time.perf_counter()

    def _add(self, row: Dict[str, Any]) -> None:
        self.rows[str(row["inputs_sha256"])] = row
        if time.perf_counter() - self._last >= self.checkpoint_s:
            self.checkpoint()

    def plan(self, designs: Sequence[Design], source: str) -> List[Dict[str, Any]]:
        """The rows of ``designs``, in order: kept from this study or an earlier one
        (status ok, same inputs), else planned (on the client when there is one).

        Args:
            designs: The designs.
            source: How they came (``grid``, ``refine``, ``target``), in their rows.
        """
        keys = [design_key(self.base, d) for d in designs]
        todo: List[Design] = []
        for d, k in zip(designs, keys, strict=True):
            if k in self.rows:
                continue
            old = self.earlier.get(k)
            if old is not None:
                self.rows[k] = {**old, "source": source}
                self.kept += 1
            elif d not in todo:
                todo.append(d)
        try:
            self._run(todo, source)
        finally:
            self.checkpoint()
        return [self.rows[k] for k in keys]

    def _failed(self, d: Design, source: str, e: BaseException) -> Dict[str, Any]:
        """The row of a design whose chunk the engine lost (not kept on resume)."""
        from ..sweep_spec import case_hash
        from .design_grid import AXES, design_dict

        row: Dict[str, Any] = dict.fromkeys(self.header)
        row.update(zip(AXES, (None if v is None else float(v) for v in d), strict=True))
        row["design"] = case_hash(design_dict(self.base, d, "global"))
        row["source"] = source
        row["status"] = "engine: " + (" ".join(str(e).split()) or type(e).__name__)
        row["inputs_sha256"] = design_key(self.base, d)
        return row

    def _run(self, todo: List[Design], source: str) -> None:
        if not todo:
            return
        self.ran += len(todo)
        wrap = self.progress or (lambda it, n, desc: it)
        if self.client is None:
            for d in wrap(todo, len(todo), f"{source} designs"):
                self._add(evaluate_chunk(self.base, [d], self.n, source)[0])
            return
        from ..sweep import _n_workers, _require_distributed, default_chunks

        as_completed = _require_distributed().as_completed
        chunks: List[List[Design]] = []
        start = 0
        for size in default_chunks(len(todo), _n_workers(self.client)):
            chunks.append(todo[start : start + size])
            start += size
        payloads = [
            pickle.dumps((self.base, c, self.n, source), pickle.HIGHEST_PROTOCOL) for c in chunks
        ]
        futures = self.client.map(_chunk_task, payloads, pure=False)
        by_key = {fut.key: chunk for fut, chunk in zip(futures, chunks, strict=True)}
        try:
            for fut in wrap(as_completed(futures), len(futures), f"{source} design chunks"):
                try:
                    rows = fut.result()
                except Exception as e:  # e.g. a worker died running this chunk
                    rows = [self._failed(d, source, e) for d in by_key[fut.key]]
                for row in rows:
                    self._add(row)
                fut.release()
        finally:
            for fut in futures:
                if not fut.done():
                    fut.cancel()
