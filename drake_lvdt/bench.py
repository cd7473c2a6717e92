"""``drake-lvdt bench``: cost of the model in wall seconds per simulated second.

Everything is measured in one run, as ratios to a floor measured in the same run, because the
machine is shared and absolute timings drift:

* ``floor``: Drake's bare cost of the dissertation's sampling: a 5-state C++ ``LinearSystem``
  driven by a ``Sine`` and sampled by a 2-wide ``ZeroOrderHold`` at 1 MHz, nothing else;
* ``ideal_loop``: the closed loop with the ideal sensor (all C++ in the loop: closed-form
  first stage, PID and command as Drake primitives, symbolic hydraulics);
* ``ideal_loop_plain``: the same with the plain 7-state continuous actuator
  (``first_stage="continuous"``), i.e. the formulation the fast one is checked against;
* ``full_loop``: the closed loop through the acquisition chain, no injected noise;
* ``full_loop_noise``: the same with 0.238 Vrms injected noise and the non-ideal quantizer;
* ``full_loop_continuous``: the reference formulation (LVDT and filter integrated by Drake,
  1 MSPS sample-and-hold), i.e. the cost before the frame-exact front end;
* Monte Carlo throughput: open-loop tolerance samples per second of one process, and
  closed-loop 2 s runs (full chain, 0.238 Vrms) per minute through the parallel runner with 2
  jobs, and the CPU time of one such run in a worker;
* the wall time of ``drake-lvdt reproduce`` for the chapter-4 tables with ``--jobs 2``;
* with ``--scaling``: wall time against simulated duration, ADC rate and parallel jobs.

Each figure is the median of ``repeats`` runs (at least 3). The details also give the CPU time
of the simulating thread per simulated second: equal to the wall time unless the process was
descheduled (on this machine, load makes both grow alike).
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LinearSystem, Sine, ZeroOrderHold

from drake_lvdt.config import LoopConfig
from drake_lvdt.config_io import configure
from drake_lvdt.loop import build_loop, make_simulator
from drake_lvdt.sensor.lvdt import LvdtParams
from drake_lvdt.studies.study import Study
from drake_lvdt.validation import check_int_at_least


def _floor_once(span_s: float):
    builder = DiagramBuilder()
    a = -np.diag([1e3, 2e3, 3e3, 4e3, 5e3]) + np.diag(np.full(4, 5e2), 1)
    plant = builder.AddSystem(LinearSystem(a, np.ones((5, 1)), np.ones((2, 5)) / 5.0,
                                           np.zeros((2, 1))))
    sine = builder.AddSystem(Sine(1.0, 2 * np.pi * LvdtParams.excitation_hz, 0.0, 1))
    zoh = builder.AddSystem(ZeroOrderHold(1e-6, 2))
    builder.Connect(sine.get_output_port(0), plant.get_input_port())
    builder.Connect(plant.get_output_port(), zoh.get_input_port())
    simulator = Simulator(builder.Build())
    simulator.Initialize()
    start, cpu = time.perf_counter(), time.thread_time()
    simulator.AdvanceTo(span_s)
    wall, cpu = time.perf_counter() - start, time.thread_time() - cpu
    return wall / span_s, simulator.get_integrator().get_num_steps_taken(), \
        simulator.get_num_discrete_updates(), cpu / span_s


def _loop_once(cfg: LoopConfig):
    simulator = make_simulator(build_loop(cfg))
    duration = cfg.simulation.duration_s
    start, cpu = time.perf_counter(), time.thread_time()
    simulator.AdvanceTo(duration)
    wall, cpu = time.perf_counter() - start, time.thread_time() - cpu
    events = (simulator.get_num_discrete_updates() + simulator.get_num_publishes()
              + simulator.get_num_unrestricted_updates())
    return (wall / duration, simulator.get_integrator().get_num_steps_taken(), events,
            cpu / duration)



def _median(fn, repeats: int):
    runs = [fn() for _ in range(repeats)]
    return {"s_per_s": statistics.median(r[0] for r in runs), "steps": runs[0][1],
            "events": runs[0][2], "all_s_per_s": [r[0] for r in runs],
            "cpu_s_per_s": statistics.median(r[3] for r in runs)}


CHAPTER4_TABLES = "4.5,4.7,4.8,4.9,4.10,4.11,A.1"


def reproduce_wall_s(jobs: int = 2, only: str = CHAPTER4_TABLES) -> float:
    """Wall time of ``drake-lvdt reproduce --only ONLY --jobs N`` (default: chapter 4).

    Parameters
    ----------
    jobs : int
        The parallel jobs of ``reproduce`` (its ``--jobs``).
    only : str
        The tables to reproduce, comma-separated (its ``--only``).
    """
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "drake_lvdt.cli", "reproduce", "--only", only,
                        "--jobs", str(jobs), "--out", out],
                       check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        return time.perf_counter() - start


def _closed_loop_run(seed: int, **paths) -> float:
    """One Monte Carlo closed-loop run: 2 s, full chain, 0.238 Vrms (module-level: it is
    pickled to the workers); ``paths`` change it."""
    from drake_lvdt.loop import simulate

    return simulate(configure(acquisition__noise__rms_v=0.238, simulation__seed=seed,
                              **paths)).wall_s


def _closed_loop_row(task: dict) -> dict:
    start = time.process_time()
    wall = _closed_loop_run(task["sample"])
    return {"sample": task["sample"], "wall_s": wall, "cpu_s": time.process_time() - start}


def montecarlo_closed_loop(jobs: int = 2, runs: int = 4) -> dict:
    """Closed-loop runs through the Monte Carlo's engine (``dask_runner.run_samples``
    with the study's client, as ``drake-lvdt montecarlo`` runs them) on a LocalCluster of
    ``jobs`` workers that has started and run a short loop on each worker (a study pays the
    start-up, some seconds, once, not per run): ``runs_per_min`` (wall time of the client)
    and the median over the runs of the worker's CPU time per run, ``cpu_s_per_run``
    (``process_time``: steadier than wall time on a shared machine).

    Parameters
    ----------
    jobs : int
        The LocalCluster's workers.
    runs : int
        The closed-loop runs timed.
    """
    from drake_lvdt.dask_runner import client_for, run_samples

    client = client_for(None, jobs)
    try:
        client.run(_closed_loop_run, 0, simulation__duration_s=0.02,   # imports, compiled
                   command__start_s=0.01)                           # code, on each worker
        with tempfile.TemporaryDirectory() as out:
            start = time.perf_counter()
            rows, _ = run_samples(_closed_loop_row, [{"sample": i} for i in range(runs)], out,
                                  client=client, progress=False)
            wall = time.perf_counter() - start
    finally:
        client.close()
        client.cluster.close()
    return {"runs_per_min": 60.0 * runs / wall,
            "cpu_s_per_run": statistics.median(r["cpu_s"] for r in rows)}


def montecarlo_open_loop_samples_per_s(samples: int = 3) -> float:
    """Open-loop tolerance samples (every demodulator, ``studies.montecarlo.evaluate``, i.e.
    the batch entry point ``open_loop.static_codes`` at the study's five positions) per
    second of one process.

    Parameters
    ----------
    samples : int
        The tolerance samples timed.
    """
    from drake_lvdt.studies.montecarlo import evaluate, make_study, mc_tasks
    from drake_lvdt.tolerance.model import nominal_config

    study = make_study(samples=samples)
    nominal = nominal_config(study.base, study.rows)
    tasks = [dict(t, study=study, nominal=nominal) for t in mc_tasks(study)]
    start = time.perf_counter()
    for t in tasks:
        evaluate(t)
    return samples / (time.perf_counter() - start)


def run_bench(repeats: int = 5, with_reproduce: bool = True, scaling: bool = False,
              progress=print) -> dict:
    """Every measurement of the module docstring in one run: the floor, the loops' medians and
    their ratios to the floor, the Monte Carlo throughput and the ``reproduce`` wall time.

    Parameters
    ----------
    repeats : int
        The runs each figure is the median of, >= 3.
    with_reproduce : bool
        Whether the wall time of ``reproduce`` (chapter 4, 2 jobs) is measured.
    scaling : bool
        Whether the cost scaling (:func:`cost_scaling`) is measured too.
    progress : callable
        Called with a line of text before each measurement.
    """
    check_int_at_least("repeats", repeats, 3)
    results = {}
    plan = [
        ("floor", lambda: _floor_once(0.1)),
        ("ideal_loop", lambda: _loop_once(configure(acquisition="none"))),
        ("ideal_loop_plain", lambda: _loop_once(configure(acquisition="none",
                                                            first_stage="continuous"))),
        ("full_loop", lambda: _loop_once(configure(simulation__duration_s=1.0))),
        ("full_loop_noise", lambda: _loop_once(configure(
            simulation__duration_s=1.0, acquisition__noise__rms_v=0.238,
            acquisition__adc__quantizer="nonideal_lut"))),
        ("full_loop_continuous", lambda: _loop_once(configure(
            simulation__duration_s=0.01, acquisition__front_end="continuous",
            command__start_s=0.005))),
    ]
    for name, fn in plan:
        progress(f"bench: {name} ({repeats} repeats)")
        results[name] = _median(fn, repeats)
    floor = results["floor"]["s_per_s"]
    out = {
        "floor_s_per_s": floor,
        "ideal_loop_s_per_s": results["ideal_loop"]["s_per_s"],
        "full_loop_s_per_s": results["full_loop"]["s_per_s"],
        "full_loop_noise_s_per_s": results["full_loop_noise"]["s_per_s"],
        "full_loop_ratio": results["full_loop"]["s_per_s"] / floor,
        "full_loop_noise_ratio": results["full_loop_noise"]["s_per_s"] / floor,
        "ideal_loop_realtime_factor": 1.0 / results["ideal_loop"]["s_per_s"],
        "full_loop_continuous_s_per_s": results["full_loop_continuous"]["s_per_s"],
        "details": {k: {"s_per_s": v["s_per_s"], "ratio_to_floor": v["s_per_s"] / floor,
                        "integrator_steps": v["steps"], "events": v["events"],
                        "repeats_s_per_s": v["all_s_per_s"],
                        "cpu_s_per_s": v["cpu_s_per_s"]} for k, v in results.items()},
    }
    if scaling:
        progress("bench: cost scaling (duration, ADC rate)")
        out["scaling"] = cost_scaling()
    progress("bench: Monte Carlo samples (open loop, one process; closed loop, 2 jobs)")
    out["montecarlo_open_loop_samples_per_s"] = montecarlo_open_loop_samples_per_s()
    closed = montecarlo_closed_loop()
    out["montecarlo_closed_loop_runs_per_min"] = closed["runs_per_min"]
    out["montecarlo_closed_loop_cpu_s_per_run"] = closed["cpu_s_per_run"]
    if with_reproduce:
        progress("bench: drake-lvdt reproduce (chapter 4) --jobs 2")
        out["reproduce_chapter4_jobs2_wall_s"] = reproduce_wall_s(2)
    return out


def cost_scaling() -> dict:
    """Wall time against simulated duration and ADC sample rate (full loop, 0.238 Vrms; the
    ideal loop by duration too), and of table 4.7's four independent runs against --jobs."""
    duration, ideal = {}, {}
    for d in (0.5, 1.0, 2.0, 4.0):
        duration[str(d)] = _loop_once(configure(acquisition__noise__rms_v=0.238,
                                                  simulation__duration_s=d))[0] * d
        ideal[str(d)] = _loop_once(configure(acquisition="none",
                                               simulation__duration_s=d))[0] * d
    rate = {}
    for hz in (125e3, 250e3, 500e3, 1e6):
        rate[str(int(hz))] = _loop_once(configure(
            acquisition__noise__rms_v=0.238, simulation__duration_s=1.0,
            acquisition__adc__sample_rate_hz=hz))[0]
    jobs = {str(n): reproduce_wall_s(n, only="4.7") for n in (1, 2, 4)}
    return {"wall_s_by_duration_s": duration, "ideal_loop_wall_s_by_duration_s": ideal,
            "s_per_s_by_adc_rate_hz": rate, "table_4_7_wall_s_by_jobs": jobs}


def format_table(r: dict) -> str:
    """The results of :func:`run_bench` as a Markdown table and summary lines.

    Parameters
    ----------
    r : dict
        The results of :func:`run_bench`.
    """
    lines = ["| case | wall s / sim s | ratio to floor | CPU s / sim s | integrator steps | "
             "events |", "|---|---|---|---|---|---|"]
    for name, d in r["details"].items():
        lines.append(f"| {name} | {d['s_per_s']:.3f} | {d['ratio_to_floor']:.3g} | "
                     f"{d['cpu_s_per_s']:.3f} | {d['integrator_steps']} | {d['events']} |")
    cpu = 1.0 / r["details"]["ideal_loop"]["cpu_s_per_s"]
    lines.append(f"\nideal loop real-time factor: {r['ideal_loop_realtime_factor']:.1f} "
                 f"simulated seconds per wall second ({cpu:.1f} per CPU second of the "
                 "simulating thread)")
    lines.append(f"Monte Carlo: {r['montecarlo_open_loop_samples_per_s']:.2f} open-loop "
                 f"samples/s (one process, every demodulator), "
                 f"{r['montecarlo_closed_loop_runs_per_min']:.1f} closed-loop 2 s runs/min "
                 f"(2 jobs; {r['montecarlo_closed_loop_cpu_s_per_run']:.2f} CPU s per run)")
    if "reproduce_chapter4_jobs2_wall_s" in r:
        lines.append(f"drake-lvdt reproduce (chapter 4, --jobs 2): "
                     f"{r['reproduce_chapter4_jobs2_wall_s']:.0f} s")
    if "scaling" in r:
        lines.append("scaling: " + json.dumps(r["scaling"]))
    return "\n".join(lines)


# --- the command --------------------------------------------------------------------------

class Bench(Study, name="bench",
            help="wall seconds per simulated second, as ratios to Drake's floor measured in the "
                 "same run"):
    """The model's cost in wall seconds per simulated second, against Drake's floor."""

    def add_arguments(self, p) -> None:
        """The command's options: ``--json``, ``--repeats``, ``--quick`` and ``--scaling``.

        Parameters
        ----------
        p : argparse.ArgumentParser
            The command's parser.
        """
        p.add_argument("--json", action="store_true", help="print JSON")
        p.add_argument("--repeats", type=int, default=5,
                       help="median of this many, an integer >= 3")
        p.add_argument("--quick", action="store_true", help="skip the reproduce timing")
        p.add_argument("--scaling", action="store_true",
                       help="also time duration, ADC-rate and --jobs scaling")

    def run(self, args) -> int:
        from drake_lvdt.validation import check_int_at_least

        check_int_at_least("--repeats", args.repeats, 3)

        result = run_bench(repeats=args.repeats, with_reproduce=not args.quick,
                           scaling=args.scaling, progress=lambda m: print(m, file=sys.stderr))
        print(json.dumps(result, indent=2) if args.json else format_table(result))
        return 0
