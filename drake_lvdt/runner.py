"""The one parallel runner: independent runs over worker processes, with a progress bar.

Every command that runs many independent simulations (``run``, ``reproduce``, ``faults``,
``analyze``) goes through :func:`run_all`. Each item carries everything its run needs,
including its seed (fixed by the study, never by the worker), so results do not depend on
the number of workers or their order; they come back in the order of the items.
"""

from __future__ import annotations

import os
import signal
from concurrent.futures import ProcessPoolExecutor, as_completed

import numpy as np

from drake_lvdt.validation import check_int_at_least


def worker_count(jobs: int, items: int) -> int:
    """``jobs`` limited to the number of items and of CPUs (at least 1).

    Parameters
    ----------
    jobs : int
        The worker processes asked for, >= 1.
    items : int
        The number of items to run.
    """
    check_int_at_least("jobs", jobs, 1)
    return max(1, min(jobs, items, os.cpu_count() or 1))


def run_all(fn, items, jobs: int = 1, progress: bool = True, desc: str = "runs",
            cost=None) -> list:
    """``[fn(item) for item in items]`` over ``jobs`` processes.

    Parameters
    ----------
    fn : callable
        A module-level function (it is pickled to the workers).
    items : sequence
        One argument per run.
    jobs : int
        Worker processes (1: in this process).
    progress : bool
        Show a tqdm bar of finished runs.
    desc : str
        The bar's label.
    cost : callable, optional
        Estimated cost of an item: the most expensive runs start first (shorter wall time
        over several workers); the results keep the order of ``items``.
    """
    items = list(items)
    jobs = worker_count(jobs, len(items)) if items else 1
    bar = None
    if progress and items:
        from tqdm import tqdm
        bar = tqdm(total=len(items), desc=desc, unit="run")
    try:
        if jobs == 1:
            out = []
            for item in items:
                out.append(fn(item))
                if bar is not None:
                    bar.update(1)
            return out
        order = range(len(items)) if cost is None else sorted(
            range(len(items)), key=lambda i: -cost(items[i]))
        out = [None] * len(items)
        pool = ProcessPoolExecutor(jobs, initializer=ignore_interrupt)
        try:
            futures = {pool.submit(fn, items[i]): i for i in order}
            for future in as_completed(futures):
                out[futures[future]] = future.result()
                if bar is not None:
                    bar.update(1)
        except BaseException:
            # Ctrl-C or a failed run: the runs not started are dropped and the workers
            # stopped now, not after every queued run has finished
            processes = list((getattr(pool, "_processes", None) or {}).values())
            pool.shutdown(wait=False, cancel_futures=True)
            for process in processes:
                process.terminate()
            raise
        pool.shutdown()
        return out
    finally:
        if bar is not None:
            bar.close()


def ignore_interrupt() -> None:
    """A worker's initialiser: Ctrl-C reaches every process of the terminal's group, and the
    parent, not each worker, decides what happens (one line, no worker's traceback)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def spawn_seeds(seed: int, count: int) -> list[int]:
    """``count`` independent 32-bit seeds from ``numpy.random.SeedSequence(seed)``.

    Parameters
    ----------
    seed : int
        The root seed, >= 0.
    count : int
        How many seeds.
    """
    check_int_at_least("seed", seed, 0)
    return [int(s.generate_state(1)[0]) for s in np.random.SeedSequence(seed).spawn(count)]


def spawn_seed_sets(seed: int, stream: int, groups: int, count: int) -> list[list[int]]:
    """``count`` independent 32-bit seeds for each of ``groups`` runs: seed j of group g from
    ``numpy.random.SeedSequence(seed, spawn_key=(stream, g, j))`` (``stream`` keeps one
    study's uses of ``seed`` apart; a group's seeds do not depend on ``count``).

    Parameters
    ----------
    seed : int
        The root seed, >= 0.
    stream : int
        The study's own key (its uses of ``seed`` apart from another study's).
    groups : int
        How many runs (groups of seeds).
    count : int
        Seeds per run, >= 1.
    """
    check_int_at_least("seed", seed, 0)
    check_int_at_least("seeds", count, 1)
    return [[int(np.random.SeedSequence(seed, spawn_key=(stream, g, j)).generate_state(1)[0])
             for j in range(count)] for g in range(groups)]
