"""Parallel runs: per-run seeds are fixed by the study, so results do not depend on jobs."""

from drake_lvdt.demod import DEMODULATORS
from drake_lvdt.runner import run_all, spawn_seeds
from drake_lvdt.studies.chapter4 import planned_runs, run_chapter4, table_ids


def test_results_independent_of_jobs():
    algos = ["oversampling_averaging", "tracking_loop", "full_wave"]   # one of each kind
    one, _ = run_chapter4(only=["4.9"], jobs=1, progress=False, duration_s=0.4, seeds=(0, 1),
                          algorithms=algos)
    two, _ = run_chapter4(only=["4.9"], jobs=2, progress=False, duration_s=0.4, seeds=(0, 1),
                          algorithms=algos)
    assert one == two


def test_plan_covers_every_chapter4_table():
    tables = {r.table for r in planned_runs()}
    assert tables == set(table_ids())
    # 4.5 and 4.9: one run per demodulator; per demodulator 4 decimations and 4 noise levels;
    # and Appendix A.
    n = len(DEMODULATORS)
    assert len(planned_runs(seeds=(0,))) == 2 * n + 8 * n + 1
    assert len(planned_runs()) == 5 * (2 * n + 8 * n + 1)      # five seeds by default
    assert {"4.5", "4.7", "4.8", "4.8s", "4.9", "4.10", "4.11", "4.11s", "A.1"} <= tables


def _square(x):
    return x * x


def test_runner_keeps_the_order_and_seeds_are_independent():
    assert run_all(_square, range(7), jobs=2, progress=False, cost=lambda x: x) == [
        x * x for x in range(7)]
    seeds = spawn_seeds(0, 5)
    assert len(set(seeds)) == 5 and seeds == spawn_seeds(0, 5) and seeds != spawn_seeds(1, 5)
