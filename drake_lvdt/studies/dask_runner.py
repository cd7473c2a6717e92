"""Many independent samples on Dask, streamed into one Parquet table, resumable.

``run_samples(fn, tasks, out_dir)`` evaluates ``fn(task)`` for every task whose ``"sample"``
is not yet in ``out_dir/samples.parquet``:

* on an embedded ``distributed.LocalCluster`` (one single-threaded worker process per
  ``workers``, default: the machine's CPUs), or on an existing cluster given by its
  scheduler address (``tcp://HOST:8786``), with no other change;
* each task carries its own seed (fixed by the study), so the rows do not depend on the
  number of workers or on the order they finish in;
* finished rows are written every ``flush_rows`` rows (or ``flush_s`` seconds) to
  ``out_dir/parts/``; at the end the parts and any earlier table are merged into
  ``samples.parquet`` (sorted by sample, written to a temporary file and renamed). A run that
  stops half-way keeps its parts: the next run into the same folder reads them and computes
  only what is missing;
* a task that raises is retried (``retries``), and Dask reschedules the tasks of a worker
  that dies; a task that keeps failing stops the run after the rows already finished are
  written;
* a tqdm bar counts samples;
* SIGTERM (a job scheduler's stop, ``kill``) ends the run like Ctrl-C: the finished rows in
  the buffer are written first.

``fn`` must be a module-level function returning a flat dict of scalars (one table row).
"""

from __future__ import annotations

import os
import signal
import threading
import time
from contextlib import contextmanager
from pathlib import Path

from drake_lvdt.validation import ParameterError, check_int_at_least

TABLE = "samples.parquet"
PARTS = "parts"


def _read(paths) -> list[dict]:
    import pyarrow.parquet as pq

    rows = []
    for p in paths:
        rows += pq.read_table(p).to_pylist()
    return rows


def finished_rows(out_dir) -> list[dict]:
    """The rows already in ``out_dir`` (the table and any parts), one per sample."""
    out = Path(out_dir)
    paths = sorted((out / PARTS).glob("*.parquet"))
    if (out / TABLE).is_file():
        paths.insert(0, out / TABLE)
    by_sample = {r["sample"]: r for r in _read(paths)}
    return [by_sample[k] for k in sorted(by_sample)]


def _write(rows, path: Path) -> None:
    """The rows as one Parquet file, every column any row has (``pyarrow``'s
    ``from_pylist`` takes the columns of the first row only: a row with more would lose
    them); a row without a column gets null there."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    columns = list(dict.fromkeys(k for r in rows for k in r))
    table = pa.Table.from_pydict({c: [r.get(c) for r in rows] for c in columns})
    tmp = path.with_name(path.name + ".tmp")
    pq.write_table(table, tmp)
    os.replace(tmp, path)


def _consolidate(out: Path) -> list[dict]:
    rows = finished_rows(out)
    if rows:
        _write(rows, out / TABLE)
    for p in (out / PARTS).glob("*.parquet"):
        p.unlink()
    return rows


#: Memory of one LocalCluster worker. Every Python ``LeafSystem`` built in a process stays
#: allocated after its diagram is gone (about 0.6 MB per acquisition chain on drake 1.51; the
#: known keep-alive cycle through C++ that Python's collector cannot see), so a worker grows
#: with the samples it has run. At this limit its nanny restarts it and Dask reschedules the
#: task it held: nothing is lost. No pausing or spilling: a task holds no data.
WORKER_MEMORY_LIMIT = "3GiB"
#:
#: Dask starts its workers with ``MALLOC_TRIM_THRESHOLD_=65536``. Setting it switches off
#: glibc's adaptive mmap threshold, so every array above 128 KiB (a frame's noise is 320 KB)
#: is a fresh ``mmap`` whose pages fault in zeroed: a frame of the noisy front end took
#: 1.6-2x as long (``docs/performance.md``). The workers start without it; the nanny's
#: restart at the limit returns their memory instead.
WORKER_MEMORY = {"distributed.worker.memory.target": False,
                 "distributed.worker.memory.spill": False,
                 "distributed.worker.memory.pause": False,
                 "distributed.worker.memory.terminate": 0.95,
                 "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}


def client_for(scheduler: str | None, workers: int | None):
    """A ``distributed.Client``: on ``scheduler`` (an address) or on a new LocalCluster of
    ``workers`` single-threaded processes (``WORKER_MEMORY_LIMIT`` each)."""
    import dask
    from distributed import Client, LocalCluster

    if scheduler:
        return Client(scheduler)
    n = (os.cpu_count() or 1) if workers is None else workers
    check_int_at_least("workers", n, 1)
    with dask.config.set(WORKER_MEMORY):
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               dashboard_address=None, memory_limit=WORKER_MEMORY_LIMIT)
    return Client(cluster)


def run_samples(fn, tasks, out_dir, scheduler: str | None = None, workers: int | None = None,
                progress: bool = True, retries: int = 2, flush_rows: int = 20,
                flush_s: float = 30.0, desc: str = "samples") -> tuple[list[dict], int]:
    """(all rows of ``out_dir`` sorted by sample, number computed in this call)."""
    out = Path(out_dir)
    (out / PARTS).mkdir(parents=True, exist_ok=True)
    done = {r["sample"] for r in finished_rows(out)}
    todo = [t for t in tasks if t["sample"] not in done]
    if len({t["sample"] for t in tasks}) != len(tasks):
        raise ParameterError("tasks", len(tasks), "is invalid: two tasks share a sample")
    computed = 0
    if todo:
        computed = _compute(fn, todo, out, scheduler, workers, progress, retries, flush_rows,
                            flush_s, desc, len(tasks) - len(todo), len(tasks))
    return _consolidate(out), computed


@contextmanager
def _terminate_as_exit():
    """SIGTERM raises SystemExit in the main thread, so ``finally`` blocks run (the default
    action kills the process at once)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def stop(signum, frame):
        raise SystemExit(128 + signum)

    previous = signal.signal(signal.SIGTERM, stop)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _compute(fn, todo, out, scheduler, workers, progress, retries, flush_rows, flush_s, desc,
             already, total) -> int:
    from distributed import as_completed

    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=total, initial=already, desc=desc, unit="sample")
    buffer, last, computed = [], time.monotonic(), 0

    def flush():
        nonlocal buffer, last
        if buffer:
            first = min(r["sample"] for r in buffer)
            _write(buffer, out / PARTS / f"{first:09d}-{time.time_ns()}.parquet")
            buffer, last = [], time.monotonic()

    with _terminate_as_exit():
        client = client_for(scheduler, workers)
        try:
            # No list of the futures is kept: a result, once read, is released, so a worker
            # that restarts (its memory limit) does not make Dask compute its finished
            # samples again.
            for future in as_completed(client.map(
                    fn, todo, pure=False, retries=retries,
                    key=[f"{desc}-{t['sample']}-{time.time_ns()}" for t in todo])):
                buffer.append(future.result())
                future.release()
                computed += 1
                if bar is not None:
                    bar.update(1)
                if len(buffer) >= flush_rows or time.monotonic() - last > flush_s:
                    flush()
        finally:
            flush()
            if bar is not None:
                bar.close()
            cluster = getattr(client, "cluster", None)
            client.close()
            if cluster is not None and not scheduler:
                cluster.close()
    return computed
