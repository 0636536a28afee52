"""Resumable studies on Dask: work cut into chunks, one checksummed Parquet file per chunk.

What ``homatt verify`` and ``homatt robustness`` share.  A study is a settings dict (everything
its results depend on, saved as ``OUT/settings.json``), a number of chunks and a module-level
function ``compute(settings, chunk) -> dict of columns`` (picklable, so Dask workers import it).

* Each finished chunk is ``OUT/chunks/chunk-NNNNNN.parquet``, written through a temporary name and
  a rename, with its SHA-256 in ``chunk-NNNNNN.sha256`` written first: a killed run leaves either
  both or a chunk the next run recomputes.
* A folder holding a study with the same settings is resumed: intact chunks are kept, a chunk
  that is missing, truncated, corrupt or without its checksum is reported and recomputed
  (bit-identical, since ``compute`` depends only on settings and chunk).  Other settings are
  refused unless ``overwrite``.  A folder in use by another run is refused (:class:`RunLock`).
* Work runs on an existing scheduler (``scheduler``, reached within ``scheduler_timeout`` s) or
  an embedded ``LocalCluster`` of single-threaded worker processes, one per core.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import time
from pathlib import Path

from .._checks import positive_integer, positive_number
from ..errors import SchedulerUnreachableError
from ..files import RunLock, atomic_write_text, read_json, sha256_of
from ..progress import progress_bar

__all__ = ["require", "chunk_path", "chunk_problem", "connect", "run_chunks", "default_folder", "read_chunks",
           "cluster_arguments"]


def require(module: str, command: str):
    """Import an optional module or say which extra brings it."""
    try:
        return __import__(module)
    except ImportError as exc:
        raise ImportError(
            f"homatt {command} needs {module}: pip install 'homatt[dask]' (dask[distributed], pandas, pyarrow)"
        ) from exc


def cluster_arguments(command: str, workers, scheduler, scheduler_timeout):
    """Check a study's cluster arguments and that its optional modules are installed, before
    anything is written; returns ``(workers, scheduler_timeout)``."""
    if workers is not None:
        workers = positive_integer(workers, "workers")
    scheduler_timeout = positive_number(scheduler_timeout, "scheduler_timeout")
    if scheduler is not None and (not isinstance(scheduler, str) or not scheduler.strip()):
        raise ValueError(f"scheduler must be an address such as tcp://host:8786, got {scheduler!r}")
    for module in ("pandas", "pyarrow", "distributed"):
        require(module, command)
    return workers, scheduler_timeout


def default_folder(prefix: str, settings: dict) -> str:
    """``PREFIX-HASH``: a short hash of all the settings, so studies with other settings never
    meet in one folder."""
    key = json.dumps(settings, sort_keys=True).encode()
    return f"{prefix}-{hashlib.sha256(key).hexdigest()[:8]}"


def chunk_path(out: Path, chunk: int) -> Path:
    """Path of chunk ``chunk``'s Parquet file in a study folder."""
    return Path(out) / "chunks" / f"chunk-{chunk:06d}.parquet"


def _write_chunk(compute, out: Path, settings: dict, chunk: int) -> str:
    import pandas as pd

    path = chunk_path(out, chunk)
    cols = compute(settings, chunk)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    pd.DataFrame(cols).to_parquet(tmp, index=False)
    atomic_write_text(path.with_suffix(".sha256"), sha256_of(tmp) + "\n")
    os.replace(tmp, path)
    return str(path)


def chunk_problem(out: Path, chunk: int, expected_rows: int):
    """Why chunk ``chunk`` on disk cannot be used (None: it is complete and intact)."""
    import pyarrow.parquet as pq

    path = chunk_path(out, chunk)
    if not path.exists():
        return "missing"
    digest = path.with_suffix(".sha256")
    if not digest.exists():
        return "its checksum file is missing"
    try:
        if sha256_of(path) != digest.read_text().strip():
            return "its checksum does not match (corrupt or truncated)"
        rows = pq.ParquetFile(path).metadata.num_rows
    except Exception as exc:  # pyarrow raises several kinds for a damaged file
        return f"it cannot be read ({type(exc).__name__}: {exc})"
    if rows != expected_rows:
        return f"it holds {rows} rows, expected {expected_rows}"
    return None


def connect(scheduler: str, timeout: float, command: str):
    """A Dask client of the scheduler at ``address``, or a one-line error within ``timeout`` s."""
    distributed = require("distributed", command)

    try:
        return distributed.Client(scheduler, timeout=timeout)
    except (OSError, TimeoutError) as exc:
        raise SchedulerUnreachableError(
            f"no Dask scheduler answered at {scheduler} within {timeout:g} s ({type(exc).__name__}); "
            "check the address, or leave --scheduler out to start a local cluster"
        ) from None


def read_chunks(out: Path, n_chunks: int):
    """All chunks of a finished study as one pandas DataFrame."""
    import pandas as pd

    return pd.concat([pd.read_parquet(chunk_path(out, c)) for c in range(n_chunks)], ignore_index=True)


def run_chunks(command: str, out: Path, settings: dict, n_chunks: int, rows_of, compute, *, what: str,
               workers: int | None = None, scheduler: str | None = None, scheduler_timeout: float = 10.0,
               progress: bool = True, overwrite: bool = False) -> dict:
    """Run (or resume) a study in folder ``out`` (already validated by ``files.output_dir``).

    ``rows_of(chunk)`` is the number of rows chunk ``chunk`` must hold; ``compute`` a
    module-level function ``(settings, chunk) -> columns``.  Returns ``{"wall_time_s"`` (the
    compute time of all runs that built the chunks, kept in ``timing.json``), ``"this_run_s",
    "chunks_reused", "chunks_recomputed"}``; the caller summarises ``read_chunks(out, n_chunks)``
    while still holding nothing (the lock is released on return)."""
    require("pandas", command)
    require("pyarrow", command)
    distributed = require("distributed", command)

    with RunLock(out):
        settings_path = out / "settings.json"
        if settings_path.exists():
            previous = read_json(settings_path, f"{what} settings")
            if previous != dict(settings):
                if not overwrite:
                    changed = sorted(k for k in set(previous) | set(settings) if previous.get(k) != settings.get(k))
                    raise ValueError(
                        f"{out} holds a {what} with other arguments (differing: {', '.join(changed)}); "
                        "give another --out, or --overwrite to replace it"
                    )
                for old in (out / "chunks").glob("chunk-*"):
                    old.unlink()
                (out / "timing.json").unlink(missing_ok=True)
        atomic_write_text(settings_path, json.dumps(settings, indent=2))
        (out / "chunks").mkdir(exist_ok=True)
        for stale in (out / "chunks").glob(".*.tmp-*"):  # a killed run's half-written chunk
            stale.unlink()
        todo, recomputed = [], []
        for c in range(n_chunks):
            problem = chunk_problem(out, c, rows_of(c))
            if problem is not None:
                if problem != "missing":
                    recomputed.append({"chunk": c, "problem": problem})
                    if progress:
                        print(f"homatt {command}: chunk {c} of {out} is unusable ({problem}); recomputing it",
                              file=sys.stderr)
                todo.append(c)
        resumed = n_chunks - len(todo)
        if progress and resumed:
            print(f"homatt {command}: resuming {out}: {resumed} of {n_chunks} chunks already done", file=sys.stderr)
        bar = progress_bar(n_chunks, f"homatt {command}", "chunks", enabled=progress, initial=resumed)
        t0 = time.perf_counter()
        try:
            if todo:
                if scheduler:
                    client, cluster = connect(scheduler, scheduler_timeout, command), None
                else:
                    n = workers or os.cpu_count() or 1
                    # the scheduler's HTTP server on a free port (dashboard_address=None still takes
                    # 8787, and says "port in use" when another cluster holds it); workers log only
                    # CRITICAL: a task's own error reaches us through fut.result(), and the heartbeat
                    # messages of workers outliving the scheduler at shutdown are noise
                    cluster = distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                                       dashboard_address=":0", silence_logs=50)
                    if progress:
                        print(f"homatt {command}: {n} local workers; each loads homatt's compiled kernels from "
                              "the cache, or compiles them once after an install or a source change (about a "
                              "minute before the first chunk)", file=sys.stderr)
                    client = distributed.Client(cluster)
                try:
                    tag = hashlib.sha256(json.dumps(settings, sort_keys=True).encode()).hexdigest()[:8]
                    futures = [client.submit(_write_chunk, compute, out, dict(settings), c,
                                             key=f"homatt-{command}-{tag}-{c}", pure=False) for c in todo]
                    for fut in distributed.as_completed(futures):
                        fut.result()
                        bar.update(1)
                finally:
                    client.close()
                    if cluster is not None:
                        cluster.close()
        finally:
            bar.close()
        # compute time accumulates over the runs that built the folder's chunks, so a resumed
        # (or fully reused) study still reports what its chunks cost
        this_run = time.perf_counter() - t0
        timing_path = out / "timing.json"
        earlier = 0.0
        if timing_path.exists():
            try:
                earlier = float(read_json(timing_path, f"{what} timing").get("compute_s", 0.0))
            except (ValueError, TypeError, AttributeError):
                earlier = 0.0
        total = earlier + this_run if todo else max(earlier, this_run)
        atomic_write_text(timing_path, json.dumps({"compute_s": total}))
        return {"wall_time_s": total, "this_run_s": this_run, "chunks_reused": resumed,
                "chunks_recomputed": recomputed}
