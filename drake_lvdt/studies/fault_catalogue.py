"""Wiring faults and lightning: the fault catalogue with and without monitors (drake-lvdt faults).

Every run is the normal closed loop (``loop.build_loop`` + ``loop.make_simulator``: the same
Drake diagram and Simulator, the 30 deg step at 0.202 s, 2 s, seeded) with the *protected
interface* hardware: the complete filter of Fig. 2.21 (``complete_filter``) with its matched
range converter, and the open-wire bias network (``lightning.BiasParams``) at both pins. Cases:

* wiring faults: {short to ground, open, intermittent (10 ms period, 50 % open)} x {channel A,
  channel B, excitation} x fault times {0.1003 s (at rest, before the step), 0.3507 s (mid
  slew), 1.2015 s (settled at 30 deg)}: off the frame grid on purpose (the latency depends on
  where in the 2 ms frame and its 1.2 ms acquisition window the fault lands);
* DO-160G pin injection at level 3 on channel A: WF3 1 MHz, WF3 10 MHz, WF4, same times;
* the Appendix-A run itself (simplified filter, no bias: O/A, channel A shorted at 0.75 s);

each with monitors off and on (``MonitorParams()``: hold 5 frames, then zero servo current),
plus two fault-free references. Metrics per run: detected, detection latency (first flagged
frame minus fault time), passivation time, peak excursion from the surface angle at the fault,
peak deviation from the fault-free run, final surface angle, false trips (detections before
the fault).

Pass criteria: with monitors, no case moves the surface more than 2 deg
uncommanded (passivated runs: from where it was at the fault; runs that ride through a
transient and recover: from the fault-free trajectory), every short and open is detected
within 3 frames (6 ms); without monitors the Appendix-A run goes hard over (> 33 deg).
Separately, 10 simulated seconds at 1.12 Vrms of injected noise (Table 4.11's worst level,
worst-case ADC errors) with each demodulator and each filter, over ``FALSE_TRIP_SEEDS``
independent seeds (seed j of configuration g from ``SeedSequence(seed, spawn_key=
(FALSE_TRIP_STREAM, g, j))``), must give zero monitor trips; the report gives the count, the
exposure (runs, simulated seconds, frames) and the 95 % Clopper-Pearson upper bound on the
per-frame false-trip rate (each frame a trial), and per hour of operation. The level-3
WF3/WF4 bench (Fig. 2.22) must keep the filter output within the ratings of ``RATINGS``.

The same catalogue on the redundant architectures (duplex, duplex with dissimilar
demodulators, triplex), double faults, the common-mode cases and healthy runs are
``studies.redundancy_faults``; their rows go into ``faults.json`` under ``redundancy`` (the
simplex rows are the monitored runs above), the per-architecture and single-fault tables into
``redundancy_table.md``.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from drake_lvdt.config import LoopConfig
from drake_lvdt.config_io import configure
from drake_lvdt.demod import DEMODULATORS, carrier_estimators
from drake_lvdt.demod.monitors import MODE_NAMES, STATUS_FIELDS, MonitorParams, bit_names
from drake_lvdt.loop import build_loop, make_simulator
from drake_lvdt.numerics.sampling import mean_interval, proportion_interval
from drake_lvdt.plots import save as save_figure
from drake_lvdt.plots import subplots
from drake_lvdt.runner import run_all, spawn_seed_sets
from drake_lvdt.sensor.complete_filter import CompleteFilterParams, matched_range_converter
from drake_lvdt.sensor.faults import FAULT_CHANNELS, FAULT_KINDS, FaultParams
from drake_lvdt.sensor.lightning import WAVEFORMS, BiasParams, InjectionParams, \
    simulate_filter_injection
from drake_lvdt.studies.options import given, number_list, option_flag, writable_dir
from drake_lvdt.studies.reference import WORST_ADC_ERRORS_LSB
from drake_lvdt.studies.study import Study
from drake_lvdt.validation import ParameterError, check_int_at_least, check_nonnegative, \
    check_positive

DEFAULT_TIMES = (0.1003, 0.3507, 1.2015)
LATENCY_LIMIT_S = 6e-3
EXCURSION_LIMIT_DEG = 2.0
HARDOVER_DEG = 33.0
FALSE_TRIP_SEEDS = 8                # independent noise seeds per false-trip configuration
QUICK_FALSE_TRIP_SEEDS = 2
FALSE_TRIP_STREAM = 0               # the false-trip runs' spawn keys (module docstring)
#: What the filter output and the ADC input must stay within under injection.
RATINGS = {
    # The dissertation's design aim for the complete filter ("so the maximum output lies
    # below 10V", Section 2.2).
    "filter_output_v": 10.0,
    # The range converter's op-amp output is the ADC input: it cannot leave the op-amp rails
    # (Table 3.3: +-12 V); the dissertation quotes the ADS8638's absolute maximum input as
    # about 33 V (TI 2017), i.e. the span of its +-15 V high-voltage supplies plus 0.3 V: the
    # stricter bound, |V| <= 15.3 V, is used.
    "adc_input_v": 15.3,
    # SMAJ6.5CA: I_PP = 35.71 A (10/1000 us).
    "tvs_peak_a": 35.71,
    # VDRS series: the smallest maximum non-repetitive current (8/20 us) is 100 A.
    "varistor_peak_a": 100.0,
}


@dataclass(frozen=True)
class Case:
    name: str
    event: str                 # fault kind, waveform, or "none"
    channel: str
    time_s: float
    monitors: bool
    config: LoopConfig


def run_config(algorithm: str, duration_s: float, seed: int, **acquisition) -> LoopConfig:
    """The loop with ``algorithm`` and the acquisition fields ``acquisition`` set."""
    return configure(acquisition__demod=algorithm, simulation__duration_s=duration_s,
                     simulation__seed=seed,
                     **{f"acquisition__{k}": v for k, v in acquisition.items()})


def protected_config(monitors: bool, duration_s: float = 2.0, noise_vrms: float = 0.12,
                     algorithm: str = "oversampling_averaging", seed: int = 0,
                     **extra) -> LoopConfig:
    """The catalogue's hardware: complete filter + matched converter + bias network."""
    return run_config(algorithm, duration_s, seed, noise__rms_v=noise_vrms,
                      transient_filter=CompleteFilterParams(), bias_network=BiasParams(),
                      monitors=MonitorParams() if monitors else None, **extra)


def catalogue(times=DEFAULT_TIMES, duration_s: float = 2.0, noise_vrms: float = 0.12,
              algorithm: str = "oversampling_averaging", seed: int = 0,
              kinds=FAULT_KINDS, channels=FAULT_CHANNELS, waveforms=WAVEFORMS,
              level: int = 3) -> list[Case]:
    """All runs of the catalogue (see the module docstring)."""
    for t in times:
        check_nonnegative("fault time", t, "s")
        if t >= duration_s:
            raise ParameterError("fault time", t, f"is invalid: must be before the end of the "
                                 f"run (duration = {duration_s} s)", "s")
    check_positive("duration_s", duration_s, "s")
    cases = []
    base = dict(duration_s=duration_s, noise_vrms=noise_vrms, algorithm=algorithm, seed=seed)
    for mon in (False, True):
        tag = "mon" if mon else "raw"
        cases.append(Case(f"reference_{tag}", "none", "-", -1.0, mon,
                          protected_config(mon, **base)))
        for kind in kinds:
            for ch in channels:
                for t in times:
                    cases.append(Case(f"{kind}_{ch}_{t:g}_{tag}", kind, ch, t, mon,
                                      protected_config(mon, fault=FaultParams(kind, ch, t),
                                                       **base)))
        for wf in waveforms:
            for t in times:
                cases.append(Case(f"{wf}_L{level}_a_{t:g}_{tag}", wf, "a", t, mon,
                                  protected_config(mon, injection=InjectionParams(
                                      wf, level, "a", t), **base)))
        # The dissertation's own circuit and run (Appendix A), if the run is long enough
        if duration_s < 0.95:
            continue
        cases.append(Case(f"appendix_a_{tag}", "short_to_ground", "a", 0.75, mon, run_config(
            "oversampling_averaging", duration_s, seed,
            fault=FaultParams("short_to_ground", "a", 0.75),
            monitors=MonitorParams() if mon else None)))
    return cases


def run_case(case: Case) -> dict:
    """One closed-loop run through the normal diagram and Simulator; returns metrics and the
    time series (1 ms) plus, for injections, the filter-output frames around the injection."""
    cfg = case.config
    acq = cfg.acquisition
    start = time.perf_counter()
    loop = build_loop(cfg)
    simulator = make_simulator(loop)
    frames = []
    frame = acq.frame_period_s
    chain = loop.chain
    if acq.injection is not None:
        k0 = int(np.floor(acq.injection.time_s / frame))
        port = chain.GetOutputPort("filter_output_frame")
        for k in range(k0, k0 + 3):  # the front end computes frame k at its start, k T
            simulator.AdvanceTo(k * frame + 1e-7)
            v = port.Eval(chain.GetMyContextFromRoot(simulator.get_context()))
            frames.append((k * frame, np.asarray(v).reshape(2, -1)[0].copy()))
    simulator.AdvanceTo(cfg.simulation.duration_s)
    ctx = simulator.get_context()
    logged = loop.log.read(ctx)

    def series(name):
        return logged[name]

    t, surface = series("surface")
    out = dict(name=case.name, event=case.event, channel=case.channel, time_s=case.time_s,
               monitors=case.monitors, t=t, surface_deg=surface[0],
               measured_rod_in=series("measured")[1][0],
               servo_current_ma=series("current")[1][0], wall_s=time.perf_counter() - start,
               filter="complete" if isinstance(acq.transient_filter, CompleteFilterParams)
               else "simplified",
               injection_frames=frames)
    if "status" in loop.log:
        _, status = series("status")
        out["status"] = status
        out["final_status"] = np.array(loop.diagram.GetOutputPort("fault_status").Eval(ctx))
    return out


def metrics(run: dict, reference: dict | None) -> dict:
    """Table row of one run."""
    t, y = run["t"], run["surface_deg"]
    tf = run["time_s"]
    row = dict(name=run["name"], event=run["event"], channel=run["channel"], time_s=tf,
               monitors=run["monitors"], filter=run["filter"],
               final_deg=float(y[-1]), wall_s=run["wall_s"])
    status = run.get("final_status")
    if status is not None:
        s = dict(zip(STATUS_FIELDS, status))
        first = s["first_detection_s"]
        row.update(detected=bool(first >= 0 and (tf < 0 or first >= tf)),
                   latency_ms=float((first - tf) * 1e3) if first >= 0 and tf >= 0 and
                   first >= tf else None,
                   false_trip=bool(first >= 0 and (tf < 0 or first < tf)),
                   monitor_bits=bit_names(int(s["latched_bits"])),
                   mode=MODE_NAMES[int(s["mode"])],
                   passivated_s=float(s["passivation_s"]) if s["passivation_s"] >= 0 else None,
                   episodes=int(s["episodes"]))
    else:
        row.update(detected=None, latency_ms=None, false_trip=None, monitor_bits=[],
                   mode="no monitors", passivated_s=None, episodes=None)
    if 0 <= tf < t[-1]:
        i0 = int(np.searchsorted(t, tf))
        at_fault = float(y[min(i0, y.size - 1)])
        row["at_fault_deg"] = at_fault
        row["excursion_deg"] = float(np.max(np.abs(y[i0:] - at_fault)))
        if reference is not None and reference["t"].size == t.size:
            row["deviation_deg"] = float(np.max(np.abs(y[i0:] - reference["surface_deg"][i0:])))
        else:
            row["deviation_deg"] = None
        row["hardover"] = bool(np.max(np.abs(y[i0:])) > HARDOVER_DEG)
        uncommanded = (row["excursion_deg"] if row.get("passivated_s") is not None
                       else row["deviation_deg"])
        row["uncommanded_deg"] = uncommanded
    return row


def check(rows: list[dict]) -> dict:
    """The pass criteria (module docstring) over the table."""
    mon = [r for r in rows if r["monitors"] and r["time_s"] >= 0]
    raw = [r for r in rows if not r["monitors"] and r["time_s"] >= 0]
    worst = max(mon, key=lambda r: r["uncommanded_deg"] or 0.0) if mon else None
    so = [r for r in mon if r["event"] in ("short_to_ground", "open")]
    late = [r["name"] for r in so if not r["detected"] or r["latency_ms"] is None
            or r["latency_ms"] > LATENCY_LIMIT_S * 1e3 + 1e-9]
    a1 = [r for r in raw if r["name"].startswith("appendix_a")]
    return dict(
        max_uncommanded_deg_with_monitors=worst["uncommanded_deg"] if worst else None,
        worst_case=worst["name"] if worst else None,
        excursion_ok=bool(worst is None or worst["uncommanded_deg"] <= EXCURSION_LIMIT_DEG),
        shorts_opens_detected_within_6ms=not late, late_or_missed=late,
        max_latency_ms_shorts_opens=max((r["latency_ms"] for r in so
                                         if r["latency_ms"] is not None), default=None),
        appendix_a_hardover_without_monitors=bool(a1 and a1[0]["hardover"]),
        appendix_a_final_deg=a1[0]["final_deg"] if a1 else None,
        false_trips_in_catalogue=sum(bool(r["false_trip"]) for r in rows if r["monitors"]))


# ---------------------------------------------------------------------------- false trips

def false_trip_runs(duration_s: float = 10.0, noise_vrms: float = 1.12, seed: int = 0,
                    algorithms=None, filters=("complete", "simplified"),
                    seeds: int = FALSE_TRIP_SEEDS) -> list[Case]:
    """Monitored runs at Table 4.11's worst noise, worst-case ADC errors (Tables 4.7-4.11),
    for each demodulator (default: all registered that read the carrier: the monitors watch
    the carrier frames) and filter, each over ``seeds`` independent seeds spawned from
    ``seed`` (module docstring); a configuration's runs share its name."""
    check_int_at_least("seeds", seeds, 2)
    if algorithms is None:
        algorithms = carrier_estimators()
    configs = [(flt, algo) for flt in filters for algo in algorithms]
    cases = []
    for (flt, algo), run_seeds in zip(configs, spawn_seed_sets(seed, FALSE_TRIP_STREAM,
                                                               len(configs), seeds)):
        kw = dict(noise__rms_v=noise_vrms, monitors=MonitorParams(),
                  **{f"adc__{k}": v for k, v in WORST_ADC_ERRORS_LSB.items()})
        if flt == "complete":
            kw.update(transient_filter=CompleteFilterParams(), bias_network=BiasParams())
        cases += [Case(f"false_trip_{flt}_{algo}", "none", "-", -1.0, True,
                       run_config(algo, duration_s, s, **kw)) for s in run_seeds]
    return cases


def false_trip_rows(cases: list[Case], runs: list[dict]) -> list[dict]:
    """One row per configuration from its seeds' runs: the trips (monitor episodes) summed,
    the runs that tripped, the exposure in frames, the 95 % Clopper-Pearson interval of the
    per-frame rate, and the final surface angle as the mean over the seeds [t interval]."""
    groups = {}
    for case, run in zip(cases, runs):
        groups.setdefault(case.name, []).append((case, run))
    rows = []
    for name, members in groups.items():
        per = []
        for case, r in members:
            s = dict(zip(STATUS_FIELDS, r["final_status"]))
            period = case.config.acquisition.frame_period_s
            per.append(dict(seed=case.config.simulation.seed, trips=int(s["episodes"]),
                            first_detection_s=float(s["first_detection_s"]),
                            bits=bit_names(int(s["latched_bits"])),
                            frames=int(np.floor(float(r["t"][-1]) / period + 1e-9)),
                            final_deg=float(r["surface_deg"][-1]), wall_s=r["wall_s"],
                            duration_s=float(r["t"][-1])))
        trips, frames = sum(p["trips"] for p in per), sum(p["frames"] for p in per)
        detections = [p["first_detection_s"] for p in per if p["first_detection_s"] >= 0]
        final = mean_interval([p["final_deg"] for p in per])
        rate = proportion_interval(trips, frames)
        rows.append(dict(
            name=name, filter=members[0][1]["filter"], duration_s=per[0]["duration_s"],
            trips=trips, first_detection_s=min(detections, default=-1.0),
            bits=sorted({b for p in per for b in p["bits"]}), final_deg=final["mean"],
            final_deg_ci95=final["ci"], wall_s=sum(p["wall_s"] for p in per),
            seeds=len(per), seed_values=[p["seed"] for p in per],
            runs_tripped=sum(p["trips"] > 0 for p in per), frames=frames,
            frame_period_s=period, run_s=sum(p["duration_s"] for p in per),
            trip_rate_per_frame_ci95=rate["ci"],
            per_seed=[{k: p[k] for k in ("seed", "trips", "first_detection_s", "final_deg")}
                      for p in per]))
    return rows


def false_trip_totals(rows: list[dict]) -> dict:
    """The false-trip runs pooled: trips, exposure and the 95 % Clopper-Pearson upper bound
    on the per-frame rate (each frame one trial), and per hour of operation (the bound times
    the frames in an hour); None without runs."""
    if not rows:
        return dict(false_trip_count=None, false_trip_runs=0, false_trip_run_s=0.0,
                    false_trip_frames=0, false_trip_rate_per_frame_ci95=None,
                    false_trip_rate_upper95_per_frame=None,
                    false_trip_rate_upper95_per_hour=None)
    trips, frames = sum(r["trips"] for r in rows), sum(r["frames"] for r in rows)
    ci = proportion_interval(trips, frames)["ci"]
    return dict(false_trip_count=trips, false_trip_runs=sum(r["seeds"] for r in rows),
                false_trip_seeds=rows[0]["seeds"], false_trip_run_s=sum(r["run_s"] for r in rows),
                false_trip_frames=frames, false_trip_rate_per_frame_ci95=ci,
                false_trip_rate_upper95_per_frame=ci[1],
                false_trip_rate_upper95_per_hour=ci[1] * 3600.0 / rows[0]["frame_period_s"])


# ------------------------------------------------------------------------ lightning bench

def lightning_bench(level: int = 3) -> list[dict]:
    """Fig. 2.22 with each waveform at ``level``: peaks and the ratings check."""
    out = []
    conv = matched_range_converter()
    for wf in WAVEFORMS:
        inj = InjectionParams(wf, level, "a", 0.0)
        rec = simulate_filter_injection(inj, CompleteFilterParams(), conv)
        pk = rec.peaks()
        adc = max(abs(pk["converter_max_v"]), abs(pk["converter_min_v"]))
        ok = dict(filter_output=pk["output_v"] <= RATINGS["filter_output_v"],
                  adc_input=adc <= RATINGS["adc_input_v"],
                  tvs=pk["tvs_a"] <= RATINGS["tvs_peak_a"],
                  varistor=pk["varistor_a"] <= RATINGS["varistor_peak_a"])
        out.append(dict(waveform=wf, level=level, voc_v=inj.open_circuit_v,
                        isc_a=inj.short_circuit_a, source_ohm=inj.source_resistance_ohm,
                        peaks=pk, adc_input_peak_v=adc, within_ratings=ok,
                        all_ok=all(ok.values()), record=rec))
    return out


# --------------------------------------------------------------------------------- driver

def run_faults(out_dir: Path, jobs: int = 2, times=DEFAULT_TIMES, duration_s: float = 2.0,
               noise_vrms: float = 0.12, false_trip_s: float = 10.0,
               algorithm: str = "oversampling_averaging", seed: int = 0,
               progress: bool = True, quick: bool = False, architectures=None,
               healthy: int = 4, healthy_s: float = 10.0, healthy_only: bool = False,
               healthy_start: int = 0, false_trip_seeds: int | None = None) -> dict:
    """Everything ``drake-lvdt faults`` does; writes the table, JSON and figures in out_dir.

    ``quick``: the first fault time only, 1 s runs, WF3 1 MHz and WF4 only, 1 s false-trip
    runs, one 1 s healthy run, and (unless ``architectures`` names them) the duplex alone
    (a smoke run). ``architectures``: the redundant architectures' catalogue
    (``redundancy_faults.ARCHITECTURES``; default all, () none), with ``healthy`` healthy runs of ``healthy_s`` per redundant architecture;
    ``healthy_only``: the healthy runs alone (the false-isolation campaign), from run
    ``healthy_start`` of it (a campaign in parts). ``false_trip_seeds``: seeds per
    false-trip configuration (default ``FALSE_TRIP_SEEDS``, ``QUICK_FALSE_TRIP_SEEDS`` with
    ``quick``)."""
    from drake_lvdt.studies import redundancy_faults as rf

    check_int_at_least("jobs", jobs, 1)
    check_nonnegative("false_trip_s", false_trip_s, "s")
    check_int_at_least("healthy", healthy, 0)
    check_int_at_least("healthy_start", healthy_start, 0)
    check_positive("healthy_s", healthy_s, "s")
    if false_trip_seeds is None:
        false_trip_seeds = QUICK_FALSE_TRIP_SEEDS if quick else FALSE_TRIP_SEEDS
    check_int_at_least("false_trip_seeds", false_trip_seeds, 2)
    if architectures is None:                 # a smoke run: the duplex alone
        architectures = ("duplex",) if quick else tuple(rf.ARCHITECTURES)
    architectures = tuple(architectures)
    for name in architectures:
        if name not in rf.ARCHITECTURES:
            raise ParameterError("--architecture", name, "is unknown: choose one of "
                                 + ", ".join(map(repr, rf.ARCHITECTURES)))
    out_dir = Path(out_dir)
    fig_dir = out_dir / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    kw = {}
    if quick:
        times, duration_s = times[:1], min(duration_s, max(1.0, times[0] + 0.5))
        false_trip_s = min(false_trip_s, 1.0)
        kw = dict(waveforms=("wf3_1mhz", "wf4"))
        healthy, healthy_s = min(healthy, 1), min(healthy_s, 1.0)
    if healthy_only:
        return _run_healthy(out_dir, jobs, architectures, healthy, healthy_s, noise_vrms, seed,
                            progress, healthy_start)
    cases = catalogue(times, duration_s, noise_vrms, algorithm, seed, **kw)
    trips = (false_trip_runs(false_trip_s, seed=seed, seeds=false_trip_seeds)
             if false_trip_s > 0 else [])
    red_cases = rf.catalogue(protected_config(True, duration_s, noise_vrms, algorithm, seed),
                             architectures, times, FAULT_KINDS, FAULT_CHANNELS,
                             kw.get("waveforms", WAVEFORMS), seed, healthy,
                             healthy_s) if architectures else []
    bench = lightning_bench()
    runs = run_all(_run_any, cases + trips + red_cases, jobs, progress, "fault catalogue")
    red_runs = runs[len(cases) + len(trips):]
    runs = runs[:len(cases) + len(trips)]
    cat_runs, trip_runs = runs[:len(cases)], runs[len(cases):]
    refs = {r["monitors"]: r for r in cat_runs if r["event"] == "none"}
    rows = [metrics(r, refs.get(r["monitors"]) if r["filter"] == "complete" else None)
            for r in cat_runs]
    trip_rows = false_trip_rows(trips, trip_runs)
    summary = check(rows)
    summary["false_trip_runs_ok"] = all(r["trips"] == 0 for r in trip_rows)
    summary.update(false_trip_totals(trip_rows))
    summary["lightning_within_ratings"] = all(b["all_ok"] for b in bench)
    table = format_table(rows)
    (out_dir / "faults_table.md").write_text(
        table + "\n\n" + format_false_trips(trip_rows, noise=1.12) + "\n\n"
        + format_bench(bench) + "\n\n" + format_summary(summary) + "\n")
    json_rows = [{k: v for k, v in r.items()} for r in rows]
    red_rows = rf.simplex_rows(rows) + rf.rows_of(red_runs) if architectures else []
    red_summary = rf.summary(red_rows, [r for r in red_rows if r["architecture"] == "simplex"
                                        and r["channel"] == "1"], rf.accuracy(red_runs)) \
        if architectures else None
    red_table = _write_redundancy_table(out_dir, red_rows, red_summary, architectures)
    (out_dir / "faults.json").write_text(json.dumps(dict(
        catalogue=json_rows, false_trips=trip_rows, summary=summary,
        lightning=[{k: v for k, v in b.items() if k != "record"} for b in bench],
        redundancy=red_rows, redundancy_summary=red_summary),
        indent=2, default=_jsonable))
    figures = write_figures(cat_runs, rows, bench, fig_dir)
    return dict(rows=rows, false_trips=trip_rows, bench=bench, summary=summary, table=table,
                figures=figures, redundancy=red_rows, redundancy_summary=red_summary,
                redundancy_table=red_table)


def _run_any(case):
    """One run of either catalogue (the runner takes one function)."""
    from drake_lvdt.studies import redundancy_faults as rf

    return rf.run_case(case) if isinstance(case, rf.RedundancyCase) else run_case(case)


def _write_redundancy_table(out_dir: Path, rows: list, summary: dict | None,
                            architectures) -> str:
    """``redundancy_table.md``: the per-architecture table and each redundant
    architecture's single-fault table (empty without architectures)."""
    from drake_lvdt.studies import redundancy_faults as rf

    if summary is None:
        return ""
    parts = [rf.format_architectures(summary)]
    parts += [rf.format_single_faults(rows, a) for a in architectures if a != "simplex"]
    parts.append(rf.format_summary(summary))
    text = "\n\n".join(parts)
    (out_dir / "redundancy_table.md").write_text(text + "\n")
    return text


def _run_healthy(out_dir: Path, jobs: int, architectures, healthy: int, healthy_s: float,
                 noise_vrms: float, seed: int, progress: bool, start: int = 0) -> dict:
    """The healthy runs alone: ``faults.json`` holds their rows (``redundancy``) and the
    false-isolation count."""
    from drake_lvdt.studies import redundancy_faults as rf

    base = protected_config(True, healthy_s, noise_vrms, seed=seed)
    cases = [c for name in architectures if name != "simplex"
             for c in rf.healthy_cases(name, base, healthy, healthy_s, seed, start)]
    runs = run_all(rf.run_case, cases, jobs, progress, "healthy runs")
    rows = rf.rows_of(runs)
    summary = rf.summary(rows, [], {})
    text = _write_redundancy_table(out_dir, rows, summary, ())
    (out_dir / "faults.json").write_text(json.dumps(dict(
        redundancy=rows, redundancy_summary=summary), indent=2, default=_jsonable))
    return dict(redundancy=rows, redundancy_summary=summary, redundancy_table=text)


def _jsonable(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.bool_):
        return bool(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o).__name__)


def _fmt(v, spec=".2f"):
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    return format(v, spec)


def format_table(rows: list[dict]) -> str:
    head = ("| case | monitors | detected | latency [ms] | bits | passivated at [s] | "
            "at fault [deg] | peak excursion [deg] | deviation from fault-free [deg] | "
            "final [deg] | false trip |")
    lines = [head, "|" + "---|" * 11]
    for r in rows:
        if r["time_s"] < 0:
            continue
        lines.append(
            f"| {r['event']} {r['channel']} @ {r['time_s']:g} s"
            f"{' (Appendix A circuit)' if r['name'].startswith('appendix') else ''} | "
            f"{'on' if r['monitors'] else 'off'} | {_fmt(r['detected'])} | "
            f"{_fmt(r['latency_ms'], '.1f')} | {', '.join(r['monitor_bits']) or '-'} | "
            f"{_fmt(r['passivated_s'], '.3f')} | {_fmt(r.get('at_fault_deg'))} | "
            f"{_fmt(r.get('excursion_deg'))} | {_fmt(r.get('deviation_deg'))} | "
            f"{_fmt(r['final_deg'])} | {_fmt(r['false_trip'])} |")
    return "\n".join(lines)


def format_false_trips(rows: list[dict], noise: float) -> str:
    lines = [f"False trips at {noise} Vrms injected noise (0.1 us updates), worst-case ADC "
             "errors (2 LSB gain, 0.8 LSB offset), monitors on; each configuration over its "
             "own independent seeds, each frame a trial of the per-frame rate (95 % "
             "Clopper-Pearson interval); the final surface angle is the mean over the seeds "
             "[95 % t interval]:", "",
             "| filter | demodulator | seeds | simulated per run [s] | frames | trips | "
             "per-frame rate, 95 % interval | final surface [deg] |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        algo = r["name"].split("_", 3)[-1]
        lo, hi = r["trip_rate_per_frame_ci95"]
        ci = r["final_deg_ci95"]
        final = f"{r['final_deg']:.3f}" + ("" if ci is None else f" [{ci[0]:.3f}, {ci[1]:.3f}]")
        lines.append(f"| {r['filter']} | {algo} | {r['seeds']} | {r['duration_s']:.1f} | "
                     f"{r['frames']:,} | {r['trips']} | [{lo:.2g}, {hi:.2g}] | {final} |")
    return "\n".join(lines)


def _false_trip_line(s: dict) -> str:
    """The summary's false-trip check: the count, the exposure and the bound."""
    if not s.get("false_trip_frames"):
        return "- false trips at 1.12 Vrms: not run (--false-trip-s 0)"
    verdict = "PASS" if s["false_trip_runs_ok"] else "FAIL"
    return (f"- false trips at 1.12 Vrms: {verdict}: {s['false_trip_count']} in "
            f"{s['false_trip_frames']:,} frames ({s['false_trip_runs']} runs, "
            f"{s['false_trip_seeds']} independent seeds per configuration, "
            f"{s['false_trip_run_s']:g} run-seconds); 95 % Clopper-Pearson upper bound on "
            f"the per-frame rate {s['false_trip_rate_upper95_per_frame']:.2g}, i.e. "
            f"{s['false_trip_rate_upper95_per_hour']:.3g} per hour of operation")


def format_bench(bench: list[dict]) -> str:
    lines = ["DO-160G pin injection on the complete filter (Fig. 2.22 test circuit, matched "
             "range converter as the load):", "",
             "| waveform | Voc / Isc | pin peak [V] | varistor node [V] | filter output "
             "[V] | ADC input [V] | varistor [A] | TVS [A] | within ratings |",
             "|---|---|---|---|---|---|---|---|---|"]
    for b in bench:
        p = b["peaks"]
        lines.append(
            f"| {b['waveform']} L{b['level']} | {b['voc_v']:g} V / {b['isc_a']:g} A | "
            f"{p['pin_v']:.1f} | {p['varistor_v']:.2f} | {p['output_min_v']:+.3f} .. "
            f"{p['output_max_v']:+.3f} | {p['converter_min_v']:+.2f} .. "
            f"{p['converter_max_v']:+.2f} | {p['varistor_a']:.3f} | {p['tvs_a']:.3f} | "
            f"{'yes' if b['all_ok'] else 'NO'} |")
    lines.append("")
    lines.append("Ratings: filter output <= {filter_output_v} V (the dissertation's aim), ADC "
                 "input <= {adc_input_v} V, TVS <= {tvs_peak_a} A (SMAJ6.5CA I_PP), varistor "
                 "<= {varistor_peak_a} A (VDRS smallest I_NRP).".format(**RATINGS))
    return "\n".join(lines)


def format_summary(s: dict) -> str:
    return "\n".join([
        "Checks:",
        f"- with monitors, largest uncommanded surface motion: "
        f"{_fmt(s['max_uncommanded_deg_with_monitors'], '.3f')} deg ({s['worst_case']}); "
        f"limit {EXCURSION_LIMIT_DEG} deg: {'PASS' if s['excursion_ok'] else 'FAIL'}",
        f"- every short and open detected within 6 ms: "
        f"{'PASS' if s['shorts_opens_detected_within_6ms'] else 'FAIL ' + str(s['late_or_missed'])}"
        f" (worst {_fmt(s['max_latency_ms_shorts_opens'], '.1f')} ms)",
        f"- without monitors the Appendix-A run goes hard over: "
        f"{'PASS' if s['appendix_a_hardover_without_monitors'] else 'FAIL'} "
        f"(final {_fmt(s['appendix_a_final_deg'], '.2f')} deg)",
        _false_trip_line(s),
        f"- false trips in the catalogue (detections before the fault): "
        f"{s['false_trips_in_catalogue']}",
        f"- level-3 WF3/WF4 within ratings: "
        f"{'PASS' if s['lightning_within_ratings'] else 'FAIL'}"])


# -------------------------------------------------------------------------------- figures

def write_figures(runs, rows, bench, fig_dir: Path) -> list[str]:
    saved = []

    def save(fig, name):
        save_figure(fig, fig_dir / name, dpi=110)
        saved.append(name)

    # Figs. 2.23 / 2.24 counterparts
    for b in bench:
        rec = b["record"]
        fig, ax = subplots(2, 1, figsize=(8, 6), sharex=True)
        scale = 1e6
        ax[0].plot(rec.t * scale, rec.generator_v, label="generator V_oc", color="0.5")
        ax[0].plot(rec.t * scale, rec.pin_v, label="pin (filter input)", color="tab:orange")
        ax[0].plot(rec.t * scale, rec.varistor_v, label="varistor node", color="tab:red")
        ax[0].set_ylabel("V")
        ax[0].legend(fontsize=8)
        ax[0].set_title(f"DO-160G {b['waveform']} level {b['level']} "
                        f"({b['voc_v']:g} V / {b['isc_a']:g} A) into the complete filter")
        ax[1].plot(rec.t * scale, rec.output_v, label="filter output", color="tab:blue")
        ax[1].plot(rec.t * scale, rec.converter_v, label="ADC input (range converter out)",
                   color="tab:green", lw=0.8)
        ax[1].axhline(RATINGS["filter_output_v"], color="k", ls="--", lw=0.8,
                      label="10 V design aim")
        ax[1].axhline(-RATINGS["filter_output_v"], color="k", ls="--", lw=0.8)
        p = b["peaks"]
        ax[1].set_title(f"filter output peak {p['output_v']:.2f} V, varistor node "
                        f"{p['varistor_v']:.1f} V, pin {p['pin_v']:.0f} V", fontsize=9)
        ax[1].set_xlabel("time from injection [us]")
        ax[1].set_ylabel("V")
        ax[1].legend(fontsize=8)
        save(fig, f"fig_2_{23 if b['waveform'].startswith('wf3') else 24}_{b['waveform']}.png")

    # Excursion and latency, with and without monitors
    fault_rows = [r for r in rows if r["time_s"] >= 0 and r["filter"] == "complete"]
    labels = sorted({(r["event"], r["channel"], r["time_s"]) for r in fault_rows})
    idx = {k: i for i, k in enumerate(labels)}
    fig, ax = subplots(2, 1, figsize=(12, 8), sharex=True)
    for mon, color, off in ((False, "tab:red", -0.2), (True, "tab:blue", 0.2)):
        rs = [r for r in fault_rows if r["monitors"] == mon]
        xs = [idx[(r["event"], r["channel"], r["time_s"])] + off for r in rs]
        ax[0].bar(xs, [r["uncommanded_deg"] or 0.0 for r in rs], width=0.4, color=color,
                  label="monitors on" if mon else "monitors off")
        if mon:
            ax[1].bar(xs, [r["latency_ms"] if r["latency_ms"] is not None else 0.0
                           for r in rs], width=0.4, color=color)
    ax[0].axhline(EXCURSION_LIMIT_DEG, color="k", ls="--", lw=0.8,
                  label=f"{EXCURSION_LIMIT_DEG:g} deg limit")
    # hard-over runs reach the 33 deg stop, the monitored ones stay below 1 deg: a scale
    # linear up to 1 deg and logarithmic above shows both
    ax[0].set_yscale("symlog", linthresh=1.0)
    ax[0].set_ylabel("uncommanded surface motion [deg]\n(linear to 1 deg, log above)")
    ax[0].set_title("Wiring faults and lightning, complete filter: uncommanded motion and "
                    "detection latency, by fault, channel and fault time")
    ax[0].legend(fontsize=8)
    ax[1].axhline(LATENCY_LIMIT_S * 1e3, color="k", ls="--", lw=0.8,
                  label=f"{LATENCY_LIMIT_S * 1e3:g} ms (3 frames)")
    ax[1].set_ylabel("detection latency [ms]\n(monitors on)")
    ax[1].legend(fontsize=8)
    ax[1].set_xticks(range(len(labels)))
    ax[1].set_xticklabels([f"{e} on {c}, at {t:g} s" for e, c, t in labels],
                          rotation=90, fontsize=7)
    save(fig, "faults_excursion_latency.png")

    # Time histories: Appendix A with and without monitors, and one case per fault kind
    picks = [r for r in runs if r["name"].startswith("appendix_a")]
    if picks:
        fig, ax = subplots(2, 1, figsize=(9, 7), sharex=True)
        for r in picks:
            lab = "monitors on" if r["monitors"] else "monitors off (Fig. A.1)"
            ax[0].plot(r["t"], r["surface_deg"], label=lab)
            ax[1].plot(r["t"], r["measured_rod_in"], label=lab)
        for a in ax:
            a.axvline(0.75, color="r", lw=0.8, label="short to ground (0.75 s)")
            a.legend(fontsize=8)
        ax[0].set_ylabel("surface [deg]")
        ax[1].set_ylabel("demodulated rod position [in]")
        ax[1].set_xlabel("t [s]")
        ax[0].set_title("Appendix A: channel A shorted to ground at 0.75 s (O/A)")
        save(fig, "fig_A1_hardover_and_monitored.png")

    # Closed-loop injections: demodulated position, surface and the filter output frames
    inj_runs = [r for r in runs if r["event"] in WAVEFORMS]
    if inj_runs:
        mid = sorted({r["time_s"] for r in inj_runs})
        t_pick = mid[len(mid) // 2]
        sel = [r for r in inj_runs if r["time_s"] == t_pick]
        wfs = sorted({r["event"] for r in sel})
        fig, ax = subplots(3, len(wfs), figsize=(4.5 * len(wfs), 9), squeeze=False)
        for j, wf in enumerate(wfs):
            for r in (q for q in sel if q["event"] == wf):
                lab = "monitors on" if r["monitors"] else "monitors off"
                w = (r["t"] >= t_pick - 0.01) & (r["t"] <= t_pick + 0.04)
                ax[0, j].plot(r["t"][w], r["measured_rod_in"][w], label=lab,
                              drawstyle="steps-post")
                ax[1, j].plot(r["t"][w], r["surface_deg"][w], label=lab)
                if not r["monitors"]:
                    for t0, v in r["injection_frames"]:
                        tt = t0 + np.arange(v.size) * 1e-6
                        ax[2, j].plot(tt * 1e3, v, color="tab:blue", lw=0.6)
            ax[0, j].set_title(f"{wf} L3 on channel A at {t_pick:g} s", fontsize=9)
            ax[0, j].set_ylabel("demodulated rod [in]")
            ax[1, j].set_ylabel("surface [deg]")
            ax[1, j].set_xlabel("t [s]")
            ax[2, j].axvline(t_pick * 1e3, color="r", lw=0.6)
            ax[2, j].set_ylabel("filter output A [V]")
            ax[2, j].set_xlabel("t [ms]")
            ax[0, j].legend(fontsize=7)
        save(fig, "lightning_closed_loop.png")
    return saved


# --- the command --------------------------------------------------------------------------

def _false_trip_seeds(args, false_trip_s: float) -> int:
    """``faults --seeds``: independent seeds per false-trip configuration (2 or more;
    refused without false-trip runs)."""
    from drake_lvdt.validation import check_int_at_least

    if args.seeds is None:
        return QUICK_FALSE_TRIP_SEEDS if args.quick else FALSE_TRIP_SEEDS
    check_int_at_least("--seeds", args.seeds, 2)
    if false_trip_s == 0:
        raise ParameterError("--seeds", args.seeds, "has no effect with --false-trip-s 0 (no "
                             "false-trip runs)", None)
    return args.seeds


def _faults_healthy(args, out, architectures) -> int:
    """``faults --healthy-only``: the false-isolation campaign."""

    names = architectures or ("duplex",)
    print(f"healthy runs: {args.healthy_runs} of {args.healthy_s:g} s per architecture "
          f"({', '.join(names)}), {args.jobs} parallel jobs")
    res = run_faults(out, jobs=args.jobs, seed=args.seed, architectures=names,
                     healthy=args.healthy_runs, healthy_s=args.healthy_s, healthy_only=True,
                     noise_vrms=args.noise_vrms, healthy_start=args.healthy_start)
    print(res["redundancy_table"])
    print(f"data: {out / 'faults.json'}, table: {out / 'redundancy_table.md'}")
    return 0 if res["redundancy_summary"]["false_isolations"] == 0 else 1


class Faults(Study, name="faults",
             help="wiring faults and DO-160 lightning, with and without monitors"):
    """Wiring faults and DO-160 lightning: the catalogue with and without monitors."""

    def add_arguments(self, p) -> None:
        p.add_argument("--out", default="results/faults", help="output folder")
        p.add_argument("--jobs", type=int, default=2, help="parallel processes")
        p.add_argument("--times", default=None,
                       help="comma-separated fault times [s] (default 0.1003,0.3507,1.2015)")
        p.add_argument("--duration", type=float, default=None,
                       help="simulated seconds per run, after the last fault time (default 2)")
        p.add_argument("--noise-vrms", type=float, default=0.12,
                       help="series noise in the catalogue runs [Vrms]")
        p.add_argument("--false-trip-s", type=float, default=None,
                       help="simulated seconds of each 1.12 Vrms false-trip run (0: skip; "
                            "default 10)")
        p.add_argument("--algorithm", choices=DEMODULATORS.names(),
                       default="oversampling_averaging", help="demodulator of the catalogue")
        p.add_argument("--seed", type=int, default=0, help="seed of every random stream")
        p.add_argument("--seeds", type=int, default=None,
                       help="independent seeds per false-trip configuration, spawned from --seed "
                            "(at least 2; default 8, 2 with --quick)")
        p.add_argument("--quick", action="store_true",
                       help="smoke run: the first fault time, 1 s runs, two waveforms, 1 s "
                            "false-trip runs over 2 seeds, the duplex with one 1 s healthy run")
        p.add_argument("--architecture", action="append", default=None,
                       choices=("simplex", "duplex", "duplex_dissimilar", "duplex_arbiter",
                                "triplex"),
                       help="redundant architecture of the catalogue (repeatable; default all; "
                            "with --quick or --healthy-only: duplex)")
        p.add_argument("--healthy-runs", type=int, default=4,
                       help="healthy runs per redundant architecture (installations, "
                            "temperatures, noise up to 0.238 Vrms, flight conditions, commands)")
        p.add_argument("--healthy-s", type=float, default=10.0,
                       help="simulated seconds of each healthy run")
        p.add_argument("--healthy-only", action="store_true",
                       help="the healthy runs alone: the false-isolation campaign")
        p.add_argument("--healthy-start", type=int, default=0,
                       help="with --healthy-only: the index of the first healthy run (a campaign "
                            "in parts: each run is defined by --seed and its index)")

    def run(self, args) -> int:
        from drake_lvdt.validation import (check_int_at_least, check_nonnegative, check_open_range,
                                           check_positive, check_range)

        if args.healthy_only:
            for name in ("times", "duration", "false_trip_s", "algorithm", "quick", "seeds"):
                if given(args, name):
                    raise ParameterError(option_flag(name), getattr(args, name),
                                         "has no effect with --healthy-only (the healthy runs "
                                         "alone: --healthy-runs, --healthy-s, --healthy-start, "
                                         "--architecture, --noise-vrms, --seed)", None)
        if args.quick:
            for name in ("times", "duration", "false_trip_s", "healthy_runs", "healthy_s"):
                if given(args, name):
                    raise ParameterError(option_flag(name), getattr(args, name),
                                         "has no effect with --quick (it sets the first fault "
                                         "time, 1 s runs, 1 s false-trip runs and one 1 s "
                                         "healthy run): give one", None)
        times = (number_list("--times", args.times, "s", "0.1003,1.2015")
                 if args.times is not None else DEFAULT_TIMES)
        duration = 2.0 if args.duration is None else args.duration
        false_trip_s = 10.0 if args.false_trip_s is None else args.false_trip_s
        check_range("--duration", duration, 0.01, 3600.0, "s")
        for t in times:
            check_open_range("--times", t, 0.0, duration, "s")
        check_nonnegative("--noise-vrms", args.noise_vrms, "Vrms")
        check_range("--false-trip-s", false_trip_s, 0.0, 3600.0, "s")
        check_int_at_least("--seed", args.seed, 0)
        trip_seeds = _false_trip_seeds(args, false_trip_s)
        check_int_at_least("--jobs", args.jobs, 1)
        check_int_at_least("--healthy-runs", args.healthy_runs, 0)
        check_positive("--healthy-s", args.healthy_s, "s")
        check_int_at_least("--healthy-start", args.healthy_start, 0)
        if args.healthy_start and not args.healthy_only:
            raise ParameterError("--healthy-start", args.healthy_start,
                                 "has no effect without --healthy-only")
        if args.healthy_only and not args.healthy_runs:
            raise ParameterError("--healthy-runs", args.healthy_runs,
                                 "is invalid with --healthy-only: give at least one run")
        out = writable_dir("--out", args.out)
        architectures = tuple(args.architecture) if args.architecture else None
        if args.healthy_only:
            return _faults_healthy(args, out, architectures)
        if args.quick:
            times, duration = times[:1], min(duration, max(1.0, times[0] + 0.5))
            false_trip_s = min(false_trip_s, 1.0)
        print(f"fault catalogue{' (--quick)' if args.quick else ''}: times "
              f"{', '.join(f'{t:g}' for t in times)} s, {duration:g} s runs, {args.noise_vrms:g} "
              f"Vrms, {false_trip_s:g} s false-trip runs x {trip_seeds} seeds ({args.jobs} "
              "parallel jobs)")
        res = run_faults(out, jobs=args.jobs, times=times, duration_s=duration,
                         noise_vrms=args.noise_vrms, false_trip_s=false_trip_s,
                         algorithm=args.algorithm, seed=args.seed, quick=args.quick,
                         architectures=architectures, healthy=args.healthy_runs,
                         healthy_s=args.healthy_s, false_trip_seeds=trip_seeds)
        print(res["table"])
        print()
        print(format_false_trips(res["false_trips"], 1.12))
        print()
        print(format_bench(res["bench"]))
        print()
        print(format_summary(res["summary"]))
        if res["redundancy_table"]:
            print()
            print(res["redundancy_table"])
        print(f"table: {out / 'faults_table.md'}, data: {out / 'faults.json'}, figures: "
              f"{', '.join(res['figures'])} in {out / 'figures'}"
              + (f", redundant architectures: {out / 'redundancy_table.md'}"
                 if res["redundancy_table"] else ""))
        s = res["summary"]
        ok = (s["excursion_ok"] and s["shorts_opens_detected_within_6ms"]
              and s["appendix_a_hardover_without_monitors"] and s["false_trip_runs_ok"]
              and s["lightning_within_ratings"])
        red = res["redundancy_summary"]
        if red is not None:
            ok = ok and red["false_isolations"] == 0 and (
                red["architectures"]["duplex"]["single_faults"] == 0
                or red["duplex_single_faults_ok"])
        return 0 if ok else 1
