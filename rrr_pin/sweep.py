"""Design studies: parameter sweeps over a grid of configurations, run on Dask.

The sweep's engine: cases run on Dask, sweep.csv checkpointed, the heat map drawn.

The specification and its cases are :mod:`rrr_pin.sweep_spec`, sweep.csv's rows and
resume :mod:`rrr_pin.sweep_table`, the heat map :mod:`rrr_pin.sweep_heatmap`; their names
are re-exported here. A sweep specification is a TOML file with two tables::

    [base]                      # a normal configuration ...
    config = "paper.toml"       # ... from a file (relative to the spec file), and/or
    [base.trajectory]           # ... inline tables, which override the file's keys
    dt = 0.01

    [grid]                      # dotted keys -> lists of values
    "robot.ms" = [1.5, 3.0]
    "redundancy.method" = ["qp", "slsqp"]

The cases are the Cartesian product of the grid, in a deterministic order (the grid
keys in file order, the last key varying fastest). Every case is validated with
:func:`~rrr_pin.params.config_from_dict` before anything runs. Each case is a pure
function :func:`run_case` from a configuration dictionary to a result row; the rows go
to ``DIR/sweep.csv`` (see :func:`metric_columns`: the columns per actuator follow the
robot's actuator count, :data:`METRIC_COLUMNS` for the 3-RRR), which is rewritten atomically as
cases finish so that a killed sweep resumes where it stopped: a case whose row in an
existing ``sweep.csv`` has status ``ok`` and the case's ``inputs_sha256`` (the SHA-256 of
its configuration and of the bytes of every file it names, :func:`inputs_key`) is not run
again and its row is kept verbatim; a row computed from other inputs (a motion file edited
under the same name) is recomputed.

One sweep at a time writes a folder: the sweep holds :func:`~rrr_pin.results.folder_lock`
on DIR from reading the earlier sweep.csv to writing the heat map, so a second sweep into
DIR waits for it (at most :data:`~rrr_pin.results.LOCK_TIMEOUT_S`, then exit status 7)
and then resumes from its table, as a run waits for another run's folder.

Case identity: ``case`` is the first 12 hex digits of the SHA-256 of the canonical JSON
of ``Config.to_dict()`` (keys sorted, no whitespace, every integer written as a float so
that ``ms = 3`` and ``ms = 3.0`` are the same case). Two grid points giving the same
configuration are a specification error.

Dask (``pip install 'rrr-pin[sweep]'``) is imported only inside the functions that need
it.
"""

from __future__ import annotations

import contextlib
import itertools
import os
import pickle
import threading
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
    NamedTuple,
    Optional,
    Sequence,
    Tuple,
    Union,
)

from .errors import (
    ConfigError,
    MissingExtraError,
    OutputError,
    RRRError,
    SweepEngineError,
    format_value,
)
from .sweep_heatmap import HEATMAP_NAME, heatmap_keys, heatmap_table, torque_ratio, write_heatmap
from .sweep_spec import (
    MAX_CASES,
    Case,
    SweepSpec,
    case_hash,
    expand_cases,
    file_digest,
    input_files,
    inputs_key,
    load_spec,
    spec_from_dict,
)
from .sweep_table import (
    CSV_NAME,
    INPUTS_COLUMN,
    METRIC_COLUMNS,
    STATUS_OK,
    _cell,
    _finished,
    _write_csv,
    case_row,
    header,
    metric_columns,
    read_sweep_csv,
)

__all__ = [
    "CHUNKS_PER_WORKER",
    "CSV_NAME",
    "Case",
    "CaseResult",
    "HEATMAP_NAME",
    "INPUTS_COLUMN",
    "MAX_CASES",
    "MAX_CHUNK",
    "METRIC_COLUMNS",
    "MIN_CHUNK",
    "MODEL_CACHE_SIZE",
    "RUNS_DIR",
    "STATUS_OK",
    "SweepDependencyError",
    "SweepEngineError",
    "SweepOutcome",
    "SweepReport",
    "SweepSpec",
    "WORKER_ENV",
    "cached_dynamics",
    "case_hash",
    "case_row",
    "dask_client",
    "default_chunk_size",
    "default_chunks",
    "expand_cases",
    "header",
    "heatmap_keys",
    "heatmap_table",
    "inputs_key",
    "load_spec",
    "metric_columns",
    "read_sweep_csv",
    "run_case",
    "run_cases",
    "run_sweep",
    "spec_from_dict",
    "sweep",
    "torque_ratio",
    "write_heatmap",
]

#: Folder of the saved run folders inside the output folder.
RUNS_DIR = "runs"
_INSTALL_HINT = "pip install 'rrr-pin[sweep]'"


#: The optional Dask dependency of ``rrr-pin sweep`` is not installed: the package's one
#: missing-extra error.
SweepDependencyError = MissingExtraError


class CaseResult(NamedTuple):
    """What :func:`run_case` returns.

    Attributes:
        row: ``status`` and the metric columns of the case's robot (:func:`metric_columns`;
            floats; absent or None when the case failed).
        run: The full :class:`~rrr_pin.run.RunResult` when asked for and the case ran, else None.
    """

    row: Dict[str, Any]
    run: Any


class SweepOutcome(NamedTuple):
    """Summary of a finished sweep.

    Attributes:
        csv_path: The written sweep.csv.
        rows: Every case's row as CSV text cells, in case order.
        ran: Cases run now.
        skipped: Cases taken from an earlier sweep.csv (status ok, same inputs).
        failed: Cases whose status is not ok.
        wall_time_s: Wall time of the engine part [s] (submission to last result).
        changed: Cases run again although an earlier sweep.csv had them with status ok,
            because their inputs differ (``inputs_sha256``: a file they name was edited,
            or the row predates the column and the case names a file); part of ``ran``.
    """

    csv_path: Path
    rows: List[Dict[str, str]]
    ran: int
    skipped: int
    failed: int
    wall_time_s: float
    changed: int = 0


# --------------------------------------------------------------------------- one case


def _one_line(e: BaseException) -> str:
    text = str(e).strip()
    if not isinstance(e, RRRError):
        text = f"{type(e).__name__}: {text}" if text else type(e).__name__
    line = " ".join(text.split())
    return line if line and line != STATUS_OK else type(e).__name__


#: Robot models kept per worker thread by :func:`cached_dynamics` (robot -> its full
#: model); a sweep over few robots builds each once per worker. Per thread: a model's
#: work buffers must not be shared by concurrent runs.
_LOCAL = threading.local()
#: Most models kept (the oldest is dropped beyond it).
MODEL_CACHE_SIZE = 16


def cached_dynamics(robot: Any) -> Any:
    """The full model of ``robot`` (:meth:`Mechanism.full_model
    <rrr_pin.mechanism.Mechanism.full_model>`: the 3-RRR's closed-loop
    :class:`~rrr_pin.dynamics.RRRDynamics`), built once per thread (the per-step method
    needs none; ``slsqp`` evaluates one per call). None for a robot without one.

    Reusing it is exact: the model keeps no state between calls (its work buffers are
    overwritten by every call), so a run gives the same numbers bit for bit.

    Args:
        robot: A :class:`~rrr_pin.mechanism.Mechanism`, or the parameters of a
            configuration's robot (e.g. :class:`~rrr_pin.params.RobotParams`; frozen,
            hashable).
    """
    from .mechanism import Mechanism
    from .params import Config

    mechanism = robot if isinstance(robot, Mechanism) else Config(robot=robot).mechanism
    key = (mechanism.kind, mechanism.params)
    try:
        hash(key)
    except TypeError:  # parameters that cannot be a key: a model per call
        return mechanism.full_model()
    cache: Optional[Dict[Any, Any]] = getattr(_LOCAL, "models", None)
    if cache is None:
        cache = _LOCAL.models = {}
    if key not in cache:
        while len(cache) >= MODEL_CACHE_SIZE:
            cache.pop(next(iter(cache)))
        cache[key] = mechanism.full_model()
    return cache[key]


def run_case(
    config: Mapping[str, Any], keep_run: bool = False, reuse_models: bool = True
) -> CaseResult:
    """Run one case: a pure function from a configuration dictionary to a result row.

    It never raises for a failing case: the row's ``status`` is then the error's one-line
    message and its metrics are None.

    Args:
        config: ``Config.to_dict()``-shaped configuration.
        keep_run: Also return the full run result (columns and summary).
        reuse_models: Take the robot model from this thread's cache
            (:func:`cached_dynamics`) instead of building it for this case.

    Returns:
        The row (``status``, ``peak_tau1..N`` [N m], ``rms_tau1..N`` [N m],
        ``peak_taubar1..N`` [N m] for the robot's N actuators (3 for the 3-RRR),
        ``limit_active_fraction`` [-], ``wall_time_s`` [s],
        ``inputs_sha256``: :func:`inputs_key` of the configuration and of the files as
        the run read them) and, if asked for, the run.
    """
    from .params import config_from_dict
    from .redundancy.planners import get_planner
    from .run import run

    row: Dict[str, Any] = {"status": STATUS_OK, **{c: None for c in METRIC_COLUMNS}}
    try:
        cfg = config_from_dict(config)
        robot = cfg.mechanism
        row = {"status": STATUS_OK, **{c: None for c in metric_columns(robot.sizes.actuated)}}
        # the robot's full model (None for a robot without one: its run builds what it
        # needs, or refuses the method)
        if reuse_models and get_planner(cfg.redundancy.method).needs_dynamics:
            result = run(cfg, dynamics=cached_dynamics(robot))
        else:
            result = run(cfg)
    except Exception as e:  # a failing case never stops the sweep
        row["status"] = _one_line(e)
        row[INPUTS_COLUMN] = inputs_key(config, _digests(config))
        return CaseResult(row, None)
    sm = result.report
    row[INPUTS_COLUMN] = inputs_key(config, _digests(config, sm.motion))
    for i in range(len(sm.peak_tau)):
        row[f"peak_tau{i + 1}"] = float(sm.peak_tau[i])
        row[f"rms_tau{i + 1}"] = float(sm.rms_tau[i])
        row[f"peak_taubar{i + 1}"] = float(sm.peak_taubar[i])
    row["limit_active_fraction"] = float(sm.limit_active_fraction)
    row["wall_time_s"] = float(sm.wall_time_s)
    return CaseResult(row, result if keep_run else None)


#: The run's ``motion`` kind -> the file key whose file it read (summary.json's
#: ``motion.sha256`` is the digest of the bytes it read).
_READ_BY_KIND = {"file": "trajectory.motion", "dxf": "trajectory.file"}


def _digests(
    config: Mapping[str, Any],
    motion: Optional[Mapping[str, Any]] = None,
    cache: Optional[Dict[str, str]] = None,
) -> Dict[str, str]:
    """SHA-256 of every file the configuration names: the digest the run reported for
    the file it read (so a row's key is that of the bytes its numbers came from), the
    file's bytes now for the others.

    Args:
        config: ``Config.to_dict()``-shaped configuration.
        motion: The run's ``motion`` description, if it ran.
        cache: Path -> digest already computed (filled in).
    """
    read: Dict[str, str] = {}
    if isinstance(motion, Mapping) and isinstance(motion.get("sha256"), str):
        key = _READ_BY_KIND.get(str(motion.get("kind")))
        if key is not None:
            read[key] = motion["sha256"]
    out: Dict[str, str] = {}
    for key, path in input_files(config).items():
        if key in read:
            out[key] = read[key]
        elif cache is not None:
            if path not in cache:
                cache[path] = file_digest(path)
            out[key] = cache[path]
        else:
            out[key] = file_digest(path)
    return out


def run_cases(configs: Sequence[Mapping[str, Any]], keep_run: bool = False) -> List[CaseResult]:
    """:func:`run_case` on a chunk of cases, in order (one Dask task per chunk, so that
    the engine's per-task overhead is paid once per chunk, and the models are reused)."""
    return [run_case(c, keep_run) for c in configs]


def _run_chunk(payload: bytes, keep_run: bool = False) -> List[CaseResult]:
    """The engine's task: :func:`run_cases` on a chunk sent as one pickled blob.

    A list of configuration dictionaries passed as it is would be walked item by item
    (about 60 per case) by Dask's task parser in the client and in the scheduler, on the
    cores that run the cases (under cProfile: 50 ms for 200 cases in the client's parser
    alone); bytes are opaque to Dask. The blob comes from this process's own
    :func:`run_sweep` (pure data), so unpickling it is safe.
    """
    return run_cases(pickle.loads(payload), keep_run)


#: Divisor of the default (guided) chunking: each chunk takes the cases left over
#: CHUNKS_PER_WORKER x worker threads, so the chunks shrink towards the end of the sweep
#: and the workers finish together even when one of them runs slower (a core shared with
#: another program).
CHUNKS_PER_WORKER = 2
#: Largest default chunk [cases] (checkpoint and progress granularity).
MAX_CHUNK = 32
#: Smallest default chunk but the last [cases]: at the measured ~3 ms round trip of a
#: Dask task, 4 cases of ~7-15 ms each keep the engine's share below about 10 %.
MIN_CHUNK = 4


def default_chunks(n_cases: int, n_workers: int) -> List[int]:
    """Sizes of the default chunks, in submission order (guided self-scheduling).

    Each chunk is the cases left divided by :data:`CHUNKS_PER_WORKER` x ``n_workers``,
    rounded up and clipped to [:data:`MIN_CHUNK`, :data:`MAX_CHUNK`] (the last chunk takes
    what is left). Large chunks first keep the number of tasks low; small ones last let
    the workers finish at the same time.

    Args:
        n_cases: Cases to run.
        n_workers: Worker threads of the cluster (at least 1 is assumed).

    Returns:
        Chunk sizes summing to ``n_cases`` (empty for no cases).
    """
    slots = CHUNKS_PER_WORKER * max(1, n_workers)
    sizes: List[int] = []
    left = n_cases
    while left > 0:
        size = min(left, max(MIN_CHUNK, min(MAX_CHUNK, -(-left // slots))))
        sizes.append(size)
        left -= size
    return sizes


def default_chunk_size(n_cases: int, n_workers: int) -> int:
    """The largest (first) chunk of :func:`default_chunks`, at least one."""
    return max([1, *default_chunks(n_cases, n_workers)])


def _n_workers(client: Any) -> int:
    """Worker threads of the client's cluster (a scheduler's workers may have several)."""
    try:
        workers = client.scheduler_info()["workers"].values()
        return max(1, sum(int(w.get("nthreads", 1)) for w in workers))
    except Exception:  # an unusual client: the chunking is still correct, only coarser
        return 1


# --------------------------------------------------------------------------- engine


def _require_distributed():
    try:
        import distributed
    except ImportError as e:
        raise SweepDependencyError(
            f"rrr-pin sweep needs dask[distributed] ({e}); {_INSTALL_HINT}"
        ) from None
    return distributed


#: Environment of the local cluster's worker processes, set before they start: one
#: thread per BLAS/OpenMP pool (the cluster already runs one single-threaded worker
#: process per core; pools of more threads would oversubscribe the cores).
WORKER_ENV: Mapping[str, str] = {
    "MKL_NUM_THREADS": "1",
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
}
#: Dask settings of the local cluster (scheduler and workers, taken when they are
#: created). Its processes share the cores with the cases, so the housekeeping that only
#: feeds the dashboard (off) is turned off or slowed down: the statistical profiler (a
#: thread taking the GIL every 10 ms to sample the running case), the event-loop tick
#: (every 20 ms), the system monitor (500 ms) and the memory monitor (100 ms; at 1 s a
#: runaway worker is still stopped). Measured on an idle 2-worker cluster: 10 % of a core
#: with Dask's defaults, 1.7 % with these.
_CLUSTER_CONFIG: Dict[str, Any] = {
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.admin.tick.interval": "1s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.worker.profile.enabled": False,
}


@contextlib.contextmanager
def dask_client(scheduler: Optional[str] = None, workers: Optional[int] = None) -> Iterator[Any]:
    """A Dask client, closed (with its local cluster) on exit, also on error or Ctrl-C.

    Args:
        scheduler: Address of a running scheduler (e.g. ``tcp://host:8786``); its workers
            must have rrr_pin installed. None starts a local cluster.
        workers: Worker processes of the local cluster (default ``os.cpu_count()``), one
            thread each, with :data:`WORKER_ENV` and less of Dask's housekeeping (no
            profiler, slower monitors). The workers of a running scheduler keep their
            own settings.

    Raises:
        SweepDependencyError: dask[distributed] is not installed.
        SweepEngineError: The scheduler cannot be reached or the cluster cannot start.
    """
    distributed = _require_distributed()
    import logging

    cluster = None
    client = None
    try:
        if scheduler is not None:
            try:
                client = distributed.Client(scheduler, timeout="10s")
            except (OSError, TimeoutError, ValueError) as e:
                raise SweepEngineError(
                    f"cannot connect to the Dask scheduler at {scheduler}: {e}"
                ) from e
        else:
            n = workers if workers is not None else (os.cpu_count() or 1)
            if n < 1:
                raise ConfigError(f"must be >= 1, got {n}", key="--workers")
            import dask

            try:
                with dask.config.set(_CLUSTER_CONFIG):
                    # dashboard_address=None turns the dashboard off, but the scheduler
                    # still serves its HTTP routes on the default port 8787 (taken by a
                    # second sweep: a port warning); port 0 on localhost takes a free one.
                    cluster = distributed.LocalCluster(
                        n_workers=n,
                        threads_per_worker=1,
                        processes=True,
                        dashboard_address=None,
                        silence_logs=logging.CRITICAL,
                        scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                        env=dict(WORKER_ENV),
                    )
                client = distributed.Client(cluster)
            except (OSError, TimeoutError, RuntimeError) as e:
                raise SweepEngineError(f"cannot start a local Dask cluster: {e}") from e
        yield client
    finally:
        if client is not None:
            with contextlib.suppress(Exception):
                client.close()
        if cluster is not None:
            with contextlib.suppress(Exception):
                cluster.close()


def _remove_heatmap(out: Path) -> None:
    """Remove an earlier sweep's heat map from ``out``, if there is one.

    Raises:
        OutputError: It cannot be removed.
    """
    try:
        os.unlink(out / HEATMAP_NAME)
    except FileNotFoundError:
        pass
    except OSError as e:
        raise OutputError(
            f"cannot remove the earlier {out / HEATMAP_NAME}: {e.strerror or e}"
        ) from e


def run_sweep(
    spec: SweepSpec,
    out_dir: Union[str, Path],
    client: Any,
    *,
    cases: Optional[Sequence[Case]] = None,
    save_runs: bool = False,
    progress: Optional[Callable[[Iterable, int], Iterable]] = None,
    checkpoint_s: float = 0.5,
    chunk_size: Optional[int] = None,
    lock_timeout_s: Optional[float] = None,
) -> SweepOutcome:
    """Run the cases not finished yet on a Dask client and write ``out_dir/sweep.csv``.

    sweep.csv is rewritten atomically as cases finish (at most every ``checkpoint_s``)
    and once at the end, also when interrupted; rows are in case order. Rows of an earlier
    sweep.csv with status ok and this case's ``inputs_sha256`` (the configuration and the
    bytes of every file it names, :func:`inputs_key`) are kept verbatim and their cases
    skipped (with ``save_runs``, only if ``runs/<case>/summary.json`` exists too); a row
    with another key (an input file edited since) is recomputed; rows of cases not in this
    sweep are dropped. The whole call holds :func:`~rrr_pin.results.folder_lock` on
    ``out_dir``: a second sweep into it waits, then resumes from this one's table.

    Args:
        spec: The sweep specification.
        out_dir: Output folder (created if missing).
        client: A ``distributed.Client`` (see :func:`dask_client`).
        cases: The validated cases (default ``spec.cases()``).
        save_runs: Also write each case's run folder ``out_dir/runs/<case>/``
            (trajectory.csv, summary.json) with :func:`~rrr_pin.results.write_run`.
        progress: Optional wrapper ``progress(iterable, total)`` over finishing tasks
            (chunks of cases).
        checkpoint_s: Minimum time between two intermediate rewrites of sweep.csv [s].
        chunk_size: Cases per Dask task (default :func:`default_chunks` for the
            client's worker threads: shrinking chunks); 1 submits every case on its own.
        lock_timeout_s: Longest wait for another sweep writing ``out_dir`` [s] (default
            :data:`~rrr_pin.results.LOCK_TIMEOUT_S`).

    Returns:
        The outcome (rows as written, counts).

    Raises:
        ConfigError: A case is invalid (before anything runs).
        InputFileError: An existing sweep.csv cannot be read.
        OutputError: The output folder cannot be written, or another sweep held it for
            ``lock_timeout_s``.
    """
    from .results import LOCK_TIMEOUT_S, folder_lock

    out = Path(out_dir)
    timeout = LOCK_TIMEOUT_S if lock_timeout_s is None else lock_timeout_s
    with folder_lock(out, str(out_dir), timeout, create=True):
        return _run_sweep_locked(
            spec, out, client, cases, save_runs, progress, checkpoint_s, chunk_size
        )


def _expected_keys(cases: Iterable[Case]) -> Dict[str, str]:
    """Case id -> :func:`inputs_key` of its configuration and of its files' bytes now
    (each file read once)."""
    cache: Dict[str, str] = {}
    return {c.case_id: inputs_key(c.config, _digests(c.config, cache=cache)) for c in cases}


def _run_sweep_locked(
    spec: SweepSpec,
    out: Path,
    client: Any,
    cases: Optional[Sequence[Case]],
    save_runs: bool,
    progress: Optional[Callable[[Iterable, int], Iterable]],
    checkpoint_s: float,
    chunk_size: Optional[int],
) -> SweepOutcome:
    """:func:`run_sweep` with the folder's lock held."""
    as_completed = _require_distributed().as_completed

    from .params import config_from_dict
    from .results import write_run

    all_cases = list(spec.cases() if cases is None else cases)
    csv_path = out / CSV_NAME
    head = header(spec)
    earlier = read_sweep_csv(csv_path, spec.actuated)

    candidates = [
        c
        for c in all_cases
        if c.case_id in earlier
        and _finished(earlier[c.case_id], spec.actuated)
        and (not save_runs or (out / RUNS_DIR / c.case_id / "summary.json").exists())
    ]
    expected = _expected_keys(candidates)
    done: Dict[str, Dict[str, str]] = {}
    todo: List[Case] = []
    changed = 0
    for case in all_cases:
        old = earlier.get(case.case_id)
        key = expected.get(case.case_id)
        if old is not None and key is not None:
            old_key = old.get(INPUTS_COLUMN) or ""
            # a row from before the column: its case id is the configuration's hash, so
            # without files it has the same inputs
            legacy = INPUTS_COLUMN not in old and not input_files(case.config)
            if old_key == key or legacy:
                # verbatim, with the grid cells of this spec (same configuration, same values)
                grid_cells = {k: _cell(v) for k, v in zip(spec.keys, case.values, strict=True)}
                done[case.case_id] = {**old, **grid_cells, INPUTS_COLUMN: key}
                continue
            changed += 1
        todo.append(case)
    skipped = len(done)

    def write() -> None:
        _write_csv(csv_path, head, (done[c.case_id] for c in all_cases if c.case_id in done))

    if chunk_size is None:
        sizes = default_chunks(len(todo), _n_workers(client))
    elif isinstance(chunk_size, int) and not isinstance(chunk_size, bool) and chunk_size >= 1:
        sizes = [chunk_size] * (len(todo) // chunk_size)
        if len(todo) % chunk_size:
            sizes.append(len(todo) % chunk_size)
    else:
        raise ConfigError(
            f"must be an integer >= 1, got {format_value(chunk_size)}", key="chunk_size"
        )
    ends = list(itertools.accumulate(sizes))
    chunks = [todo[end - size : end] for size, end in zip(sizes, ends, strict=True)]
    payloads = [
        pickle.dumps([c.config for c in chunk], pickle.HIGHEST_PROTOCOL) for chunk in chunks
    ]
    failed = 0
    t0 = time.perf_counter()
    futures: List[Any] = []
    try:
        # one message to the scheduler; it starts the chunks in this order (the large
        # ones first, see default_chunks)
        futures = client.map(_run_chunk, payloads, keep_run=save_runs, pure=False)
        by_key = {fut.key: chunk for fut, chunk in zip(futures, chunks, strict=True)}
        finished: Iterable[Any] = as_completed(futures)
        if progress is not None:
            finished = progress(finished, len(futures))
        last = time.perf_counter()
        for fut in finished:
            chunk = by_key[fut.key]
            try:
                results = fut.result()
            except Exception as e:  # e.g. a worker died running this chunk
                results = [CaseResult({"status": f"engine: {_one_line(e)}"}, None)] * len(chunk)
            fut.release()
            for case, res in zip(chunk, results, strict=True):
                if res.row["status"] != STATUS_OK:
                    failed += 1
                elif save_runs and res.run is not None:
                    # the case's robot's own table, as rrr-pin run writes it
                    order = config_from_dict(case.config).mechanism.result_columns()
                    write_run(
                        out / RUNS_DIR / case.case_id, res.run.columns, res.run.summary, order
                    )
                done[case.case_id] = case_row(spec, case, res.row)
            now = time.perf_counter()
            if now - last >= checkpoint_s:
                write()
                last = now
    finally:
        wall = time.perf_counter() - t0
        for fut in futures:
            if not fut.done():
                fut.cancel()
        write()
    rows = [done[c.case_id] for c in all_cases]
    return SweepOutcome(csv_path, rows, len(todo), skipped, failed, wall, changed)


# --------------------------------------------------------------------------- top level


class SweepReport(NamedTuple):
    """What :func:`sweep` did.

    Attributes:
        outcome: The engine's outcome (sweep.csv, rows, counts).
        heatmap: The written heat map, or None (fewer than two multi-valued axes).
        heatmap_keys: Its two axes, or None.
    """

    outcome: SweepOutcome
    heatmap: Optional[Path]
    heatmap_keys: Optional[Tuple[str, str]]


def sweep(
    spec_path: Union[str, Path],
    out_dir: Union[str, Path],
    *,
    scheduler: Optional[str] = None,
    workers: Optional[int] = None,
    save_runs: bool = False,
    heatmap: Optional[Sequence[str]] = None,
    progress: Optional[Callable[[Iterable, int], Iterable]] = None,
    lock_timeout_s: Optional[float] = None,
) -> SweepReport:
    """``rrr-pin sweep``: load and validate the spec, run it on Dask, write CSV and heat map.

    Everything is validated (spec, every case, the heat map keys) before the engine
    starts; the cluster is closed at the end, also on error or Ctrl-C. The output folder's
    lock (:func:`~rrr_pin.results.folder_lock`) is taken before the engine starts and held
    to the heat map: a second sweep into the same folder waits (without a cluster), then
    resumes from this one's sweep.csv. An earlier sweep's ``heatmap.png`` is removed before
    the table's first checkpoint (it would be read as this grid's); this sweep's own, if
    its grid has two multi-valued axes, is written after the finished table.

    Args:
        spec_path: Sweep specification TOML.
        out_dir: Output folder.
        scheduler: Address of a running Dask scheduler, or None for a local cluster.
        workers: Local cluster size (default ``os.cpu_count()``).
        save_runs: Also write ``out_dir/runs/<case>/``.
        heatmap: Two grid keys for the heat map, or None for the default choice.
        progress: Optional progress wrapper over finishing cases.
        lock_timeout_s: Longest wait for another sweep writing ``out_dir`` [s] (default
            :data:`~rrr_pin.results.LOCK_TIMEOUT_S`).

    Raises:
        ConfigError: Bad specification, case or heat map keys (exit status 2).
        SweepDependencyError: dask[distributed] is missing.
        SweepEngineError: The engine cannot start.
        InputFileError: An existing sweep.csv cannot be read.
        OutputError: The output cannot be written, or another sweep held the folder for
            ``lock_timeout_s`` (exit status 7).
    """
    from .results import LOCK_TIMEOUT_S, folder_lock

    spec = load_spec(spec_path)
    cases = spec.cases()
    keys = heatmap_keys(spec, heatmap)
    if workers is not None and workers < 1:
        raise ConfigError(f"must be >= 1, got {workers}", key="--workers")
    _require_distributed()
    out = Path(out_dir)
    timeout = LOCK_TIMEOUT_S if lock_timeout_s is None else lock_timeout_s
    # sweep.csv is a checkpoint read back by a resumed sweep, so it is rewritten in place
    # (atomic_write_text) as cases finish rather than swapped in once at the end; the
    # folder's lock, held from reading the earlier table to the heat map, serialises the
    # sweep with every other locked writer of DIR (each case's run folder is a write_run)
    with folder_lock(out, str(out_dir), timeout, create=True):
        read_sweep_csv(out / CSV_NAME, spec.actuated)  # fail on a bad earlier file first
        # the earlier heat map goes before the table's first checkpoint: it describes the
        # earlier table, and no reader may see it beside this sweep's rows; this sweep's
        # own (if its grid has one) follows the finished table
        _remove_heatmap(out)
        with dask_client(scheduler, workers) as client:
            outcome = _run_sweep_locked(spec, out, client, cases, save_runs, progress, 0.5, None)
        path = None
        if keys is not None:
            path = write_heatmap(spec, cases, outcome.rows, out / HEATMAP_NAME, keys)
    return SweepReport(outcome, path, keys)
