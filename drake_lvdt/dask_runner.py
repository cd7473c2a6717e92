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
* tasks go to the cluster as results come back (a bounded number in flight), so a study of a
  million samples holds neither its task list nor a million futures;
* Ctrl-C, SIGTERM (a job scheduler's stop, ``kill``) and a lost scheduler end the run the
  same way: the finished rows are written, and :class:`~drake_lvdt.validation.Interrupted`
  says in one line how many are kept where (the LocalCluster's workers ignore Ctrl-C: the
  client decides).

``fn`` must be a module-level function returning a flat dict of scalars (one table row).
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import itertools
import logging
import os
import re
import signal
import threading
import time
from contextlib import contextmanager
from pathlib import Path

from drake_lvdt.validation import Interrupted, ParameterError, check_int_at_least

TABLE = "samples.parquet"
PARTS = "parts"


def _read(paths) -> list[dict]:
    import pyarrow.parquet as pq

    rows = []
    for p in paths:
        rows += pq.read_table(p).to_pylist()
    return rows


def finished_rows(out_dir) -> list[dict]:
    """The rows already in ``out_dir`` (the table and any parts), one per sample.

    Parameters
    ----------
    out_dir : str or Path
        The run's folder.
    """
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
WORKER_CONFIG = {"distributed.worker.memory.target": False,
                 "distributed.worker.memory.spill": False,
                 "distributed.worker.memory.pause": False,
                 "distributed.worker.memory.terminate": 0.95,
                 "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
                 "distributed.worker.preload": [__name__]}
#: Dask's statistical profiler samples every worker thread (about 10 % of a sample's cost
#: here): off, unless Dask's own setting asks for it
#: (``DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=True``).
if "DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED" not in os.environ:
    WORKER_CONFIG["distributed.worker.profile.enabled"] = False


def check_scheduler(address: str | None) -> str | None:
    """``address`` if it reads as a Dask scheduler's (``[SCHEME://]HOST:PORT``), else a
    ParameterError; None is the LocalCluster.

    Parameters
    ----------
    address : str | None
        A scheduler's address, ``[SCHEME://]HOST:PORT`` with a port 1..65535; None: the
        LocalCluster.
    """
    if address is None:
        return None
    match = SCHEDULER_ADDRESS.fullmatch(str(address).strip())
    if not match or not 0 < int(match.group("port")) < 65536:
        raise ParameterError("--scheduler", address, "is invalid: give a Dask scheduler's "
                             "address, SCHEME://HOST:PORT, e.g. tcp://10.0.0.5:8786", None)
    return str(address).strip()


#: A scheduler address: an optional scheme (tcp, tls, ws, wss, ucx), a host, a port.
SCHEDULER_ADDRESS = re.compile(r"(?:(?:tcp|tls|ws|wss|ucx)://)?(?P<host>[\w.\-\[\]:]+?)"
                               r":(?P<port>\d+)")
#: How long to wait for an existing scheduler before refusing its address [s].
CONNECT_TIMEOUT_S = 10.0


def dask_setup(worker) -> None:
    """Dask's preload hook (``WORKER_CONFIG``'s ``distributed.worker.preload`` names this
    module): the LocalCluster's workers ignore Ctrl-C, which reaches every process of the
    terminal's group; the client decides what happens (it writes the finished rows and
    closes the cluster). A task the client cancels on its way out is expected: the worker's
    own warning about it is not printed.

    Parameters
    ----------
    worker : distributed.Worker
        The worker that loads the module (unused).
    """
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    logging.getLogger("distributed.worker.state_machine").setLevel(logging.ERROR)


def client_for(scheduler: str | None, workers: int | None):
    """A ``distributed.Client``: on ``scheduler`` (an address, refused with a
    ``ParameterError`` when it cannot be reached within ``CONNECT_TIMEOUT_S``) or on a new
    LocalCluster of ``workers`` single-threaded processes (``WORKER_MEMORY_LIMIT`` each)
    that ignore Ctrl-C.

    Parameters
    ----------
    scheduler : str | None
        An existing scheduler's address; None: a new LocalCluster.
    workers : int | None
        The LocalCluster's processes, >= 1; None: the machine's CPUs.
    """
    import dask
    from distributed import Client, LocalCluster

    if scheduler:
        check_scheduler(scheduler)
        try:
            return Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S:g}s")
        except (OSError, TimeoutError) as err:
            raise ParameterError("--scheduler", scheduler, f"cannot be reached within "
                                 f"{CONNECT_TIMEOUT_S:g} s ({type(err).__name__}: "
                                 f"{str(err).splitlines()[0] if str(err) else 'no answer'})",
                                 None) from None
    n = (os.cpu_count() or 1) if workers is None else workers
    check_int_at_least("workers", n, 1)
    with dask.config.set(WORKER_CONFIG):
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               dashboard_address=":0", memory_limit=WORKER_MEMORY_LIMIT)
    return Client(cluster)


@contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None):
    """``client_for`` as a context: the client closed (and its LocalCluster with it) on the
    way out, Dask's shutdown chatter below ERROR.

    Parameters
    ----------
    scheduler : str | None
        An existing scheduler's address; None: a new LocalCluster.
    workers : int | None
        The LocalCluster's processes, >= 1; None: the machine's CPUs.
    """
    client = client_for(scheduler, workers)
    try:
        yield client
    finally:
        close_client(client, own_cluster=not scheduler)


def close_client(client, own_cluster: bool) -> None:
    """Close ``client`` (and the LocalCluster it started) quietly.

    Parameters
    ----------
    client : distributed.Client
        The client.
    own_cluster : bool
        Also close the LocalCluster the client started.
    """
    with _quiet_dask():
        cluster = getattr(client, "cluster", None)
        client.close()
        if cluster is not None and own_cluster:
            cluster.close()


@contextmanager
def _quiet_dask():
    """Dask's logs below CRITICAL muted (every ``distributed`` logger: Dask gives several
    their own level): its shutdown chatter, and a lost scheduler's reconnection tracebacks
    (the run reports the loss itself, in one line)."""
    names = ["tornado", "asyncio"] + [n for n in list(logging.root.manager.loggerDict)
                                      if n == "distributed" or n.startswith("distributed.")]
    loggers = [logging.getLogger(n) for n in names]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        for lg, level in zip(loggers, levels):
            lg.setLevel(level)


def run_samples(fn, tasks, out_dir, scheduler: str | None = None, workers: int | None = None,
                progress: bool = True, retries: int = 2, flush_rows: int = 20,
                flush_s: float = 30.0, desc: str = "samples", total: int | None = None,
                client=None) -> tuple[list[dict], int]:
    """(all rows of ``out_dir`` sorted by sample, number computed in this call).

    ``tasks`` may be any iterable (a generator: a study of a million samples never holds
    its task list); ``total`` is its length where it has none. ``client``: an open
    ``distributed.Client`` to use (else one is made from ``scheduler`` / ``workers``).
    Interrupted (Ctrl-C, SIGTERM, a lost scheduler), it writes the finished rows and raises
    :class:`~drake_lvdt.validation.Interrupted` saying how many are kept where.

    Parameters
    ----------
    fn : callable
        A module-level function, task -> a flat dict of scalars (one row).
    tasks : iterable of dict
        The tasks, each with its own ``"sample"`` (unique) and seed.
    out_dir : str or Path
        The folder of ``samples.parquet`` and its parts (created if missing).
    scheduler : str | None
        An existing scheduler's address; None: a new LocalCluster.
    workers : int | None
        The LocalCluster's processes, >= 1; None: the machine's CPUs.
    progress : bool
        Show a tqdm bar of samples.
    retries : int
        How many times a task that raises is retried.
    flush_rows : int
        Rows per part written.
    flush_s : float
        The longest time between two parts written, s.
    desc : str
        The bar's label (and the tasks' key prefix).
    total : int | None
        The number of tasks; None: ``len(tasks)``.
    client : distributed.Client or None
        An open client to use; None: one made from ``scheduler`` and ``workers``, closed at the
        end.
    """
    out = Path(out_dir)
    (out / PARTS).mkdir(parents=True, exist_ok=True)
    done = {r["sample"] for r in finished_rows(out)}
    if total is None:
        total = len(tasks)
        already = sum(1 for t in tasks if t["sample"] in done)
    else:
        total, already = int(total), min(len(done), int(total))
    todo = _unique(t for t in tasks if t["sample"] not in done)
    first = next(todo, None)
    computed = 0
    if first is not None:
        computed = _compute(fn, itertools.chain([first], todo), out, scheduler, workers,
                            progress, retries, flush_rows, flush_s, desc, already, total,
                            client)
    return _consolidate(out), computed


def _unique(tasks):
    seen = set()
    for t in tasks:
        if t["sample"] in seen:
            raise ParameterError("tasks", t["sample"], "is invalid: two tasks share a sample",
                                 None)
        seen.add(t["sample"])
        yield t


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


#: Tasks in flight per worker thread: enough to keep every worker busy while results are
#: read, few enough that the client and the scheduler hold a bounded number.
IN_FLIGHT_PER_THREAD = 4


def _compute(fn, todo, out, scheduler, workers, progress, retries, flush_rows, flush_s, desc,
             already, total, client) -> int:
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

    reason = None
    with _terminate_as_exit(), _quiet_dask():
        own = client is None
        try:
            if own:
                client = client_for(scheduler, workers)
            threads = max(1, sum(client.nthreads().values()))
            pending = as_completed()

            def submit(task) -> None:
                pending.add(client.submit(fn, task, pure=False, retries=retries,
                                          key=f"{desc}-{task['sample']}-{time.time_ns()}"))

            for task in itertools.islice(todo, IN_FLIGHT_PER_THREAD * threads):
                submit(task)
            # No list of the futures is kept: a result, once read, is released, so a worker
            # that restarts (its memory limit) does not make Dask compute its finished
            # samples again; a new task goes in as each result comes out.
            for future in pending:
                buffer.append(future.result())
                future.release()
                computed += 1
                if bar is not None:
                    bar.update(1)
                if len(buffer) >= flush_rows or time.monotonic() - last > flush_s:
                    flush()
                for task in itertools.islice(todo, 1):
                    submit(task)
        except KeyboardInterrupt:
            reason = "interrupted by Ctrl-C"
        except SystemExit as err:
            reason = f"stopped by signal {int(err.code) - 128}" if isinstance(
                err.code, int) and err.code > 128 else "stopped"
        except (OSError, TimeoutError, asyncio.CancelledError,
                concurrent.futures.CancelledError) as err:
            if not scheduler:
                raise
            # the connection went (a refused reconnection, or Dask cancelling the futures
            # of a lost scheduler)
            reason = f"the Dask scheduler {scheduler} was lost ({type(err).__name__})"
        finally:
            flush()
            if bar is not None:
                bar.close()
            if own and client is not None:
                close_client(client, own_cluster=not scheduler)
    if reason is not None:
        kept = len(_consolidate(out))
        raise Interrupted(f"{reason}: {kept} of {total} samples kept in "
                          f"{out / TABLE}; the same command resumes")
    return computed
