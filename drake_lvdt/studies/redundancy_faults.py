"""The fault catalogue on the redundant architectures (part of ``drake-lvdt faults``).

Architectures (:data:`ARCHITECTURES`, the demodulator of each channel): simplex (the
catalogue's own monitored runs, ``studies.fault_catalogue``), duplex with the same demodulator,
duplex with dissimilar demodulators, the duplex with the model-based arbiter of a
disagreement (:data:`ARBITERS`, ``redundancy.arbiter``), triplex. Every channel is the catalogue's protected
interface (complete filter, matched converter, bias network, monitors) with its own parts
drawn from the tolerance table (one installation per architecture and seed, separate sensors
and excitations, each channel rigged at room temperature, ``installation``), its own noise
and ADC streams; the thresholds are the derived ones (``redundancy.thresholds``). Runs:

* every single fault of the catalogue on channel 1 (wiring faults at the three times,
  lightning injections), and a core that stops following the rod (``CoreFaultParams``,
  which no channel monitor sees; on the simplex too);
* double faults: a short on channel 1 before the step, then an open on channel 2 in the
  settled state;
* common-mode cases, at the middle fault time: loss of the shared excitation
  (``SharedExcitation`` with an open excitation), lightning on every harness at once, the ground shift that makes the
  zero-crossing demodulators misread while no channel monitor sees it
  (``GroundShiftParams``: the common software defect, the same demodulator given the same
  pathological input), and the dual-winding LVDT's shared core stopping;
* healthy runs (``fault = "none"``): ``healthy`` runs of ``healthy_s`` each per redundant
  architecture, each its own installation, temperature, noise level (up to 0.238 Vrms),
  flight condition (the phase follows it) and command; a run with any channel excluded or
  the actuator passivated is a false isolation.

Every run's row (:func:`row`) has the keys of :data:`ROW_KEYS`; ``transient_deg`` is the
largest deviation of the surface from the same installation's fault-free run after the fault
(after a passivation: the drift from where the surface was then).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np

from drake_lvdt.actuator.aero import CONDITIONS
from drake_lvdt.config import LoopConfig
from drake_lvdt.config_io import update
from drake_lvdt.control.command import DoubletCommand, SineCommand, StepCommand
from drake_lvdt.demod import DEMODULATORS
from drake_lvdt.redundancy.arbiter import ArbiterParams
from drake_lvdt.redundancy.channels import rig_channels
from drake_lvdt.redundancy.cross_channel_monitor import (CAUSE_NAMES, MODE_NAMES, PASSIVATED_MODE,
                                                         STATE_FIELDS, channel_field)
from drake_lvdt.redundancy.redundancy_config import (EXCITATIONS, SENSOR_ARRANGEMENTS,
                                                     DualWindingLvdt, LaneConfig,
                                                     SeparateExcitation, SeparateSensors,
                                                     SharedExcitation)
from drake_lvdt.sensor.faults import CoreFaultParams, FaultParams, GroundShiftParams
from drake_lvdt.sensor.lightning import InjectionParams
from drake_lvdt.studies.fault_catalogue import _fmt as _f
from drake_lvdt.tolerance.model import ROOM_C, TEMPERATURE_RANGE_C, apply, draw_sample, \
    nominal_config

OA, SYNC, TRACK = "oversampling_averaging", "synchronous", "tracking_loop"
#: The architectures: the demodulator of each channel.
ARCHITECTURES = {"simplex": (OA,), "duplex": (OA, OA), "duplex_dissimilar": (OA, SYNC),
                 "duplex_arbiter": (OA, OA), "triplex": (OA, SYNC, TRACK)}
#: The architectures with the model-based arbiter of a duplex disagreement.
ARBITERS = {"duplex_arbiter": ArbiterParams()}
ROW_KEYS = ("architecture", "demodulators", "fault", "channel", "detected", "isolation_ms",
            "transient_deg", "control_continues", "false_isolation")
#: What the duplex must show for every single fault on one channel.
TRANSIENT_LIMIT_DEG = 0.25
ISOLATION_LIMIT_MS = 20.0
#: The healthy runs' noise levels (Tables 4.10-4.11's first levels, up to 0.238 Vrms) and
#: commands (the 30 deg step, a full doublet at the actuator's rate limit, a 0.5 Hz sine).
HEALTHY_NOISE_VRMS = (0.0, 0.06, 0.12, 0.238)
HEALTHY_COMMANDS = (StepCommand(30.0, 0.202), DoubletCommand(30.0, 0.202, 1.0),
                    SineCommand(20.0, 0.202, 0.5))


# ---------------------------------------------------------------------------- installation

def installation(base: LoopConfig, demods, seed: int, temperature_c: float = ROOM_C,
                 sensor=SeparateSensors(), excitation=SeparateExcitation(),
                 arbiter: ArbiterParams | None = None) -> LoopConfig:
    """``base`` (one channel: its acquisition the channel design) with a channel per name of
    ``demods``, each with its own parts from the tolerance table (``SeedSequence(seed)``,
    one child per channel; the rows the sensor arrangement and the excitation make common,
    channel 1's), at ``temperature_c``, each rigged with its parts at room temperature."""
    from drake_lvdt.studies.redundancy_thresholds import tolerance_rows

    rows = tolerance_rows(base)
    nominal = nominal_config(base, rows)
    common = set(SENSOR_ARRANGEMENTS.of(sensor).common_rows) | set(
        EXCITATIONS.of(excitation).common_rows)
    draws = [draw_sample(rows, ss) for ss in np.random.SeedSequence(seed).spawn(len(demods))]
    u1, w1 = draws[0]
    for u, w in draws[1:]:
        for j, r in enumerate(rows):
            if r.path in common:
                u[j], w[j] = u1[j], w1[j]

    def at(temp):
        chains = [apply(nominal, rows, u, w, temp).acquisition for u, w in draws]
        first = dataclasses.replace(chains[0], demod=DEMODULATORS.default(demods[0]))
        lanes = [LaneConfig(demod=DEMODULATORS.default(d), parts=_parts(rows, c))
                 for d, c in zip(demods[1:], chains[1:])]
        red = dataclasses.replace(base.redundancy, channels=len(demods), sensor=sensor,
                                  excitation=excitation, arbiter=arbiter,
                                  **{f"lane_{k}": lane for k, lane in enumerate(lanes, 2)})
        return dataclasses.replace(base, acquisition=first, redundancy=red)

    room = at(ROOM_C)
    cfg = room if temperature_c == ROOM_C else at(temperature_c)
    return dataclasses.replace(cfg, redundancy=dataclasses.replace(
        cfg.redundancy, rigging=rig_channels(room)))


def _parts(rows, acq) -> tuple:
    """((path, value), ...) of the rows' parameters in ``acq`` (paths into the acquisition)."""
    from drake_lvdt.config_io import get_path

    prefix = "acquisition."
    return tuple((p[len(prefix):], float(get_path(acq, p[len(prefix):])))
                 for r in rows for p in r.paths)


def architecture_config(name: str, base: LoopConfig, seed: int, **kw) -> LoopConfig:
    """The installation of architecture ``name`` (:data:`ARCHITECTURES`)."""
    return installation(base, ARCHITECTURES[name], seed, arbiter=ARBITERS.get(name), **kw)


# ------------------------------------------------------------------------------------ cases

@dataclass(frozen=True)
class RedundancyCase:
    architecture: str
    fault: str                 # a fault kind, waveform, "core", "double", common-mode, "none"
    channel: str               # "1", "1+2", "all", "-"
    time_s: float              # the (first) fault's time; -1 for none
    config: LoopConfig
    second_time_s: float = -1.0
    reference: bool = False
    run_index: int = -1        # a healthy run's index in its campaign


def _with_channel_fault(cfg: LoopConfig, channel: int, **fields) -> LoopConfig:
    """``cfg`` with ``fields`` (fault, injection) on channel ``channel``."""
    if channel == 1:
        return dataclasses.replace(cfg, acquisition=dataclasses.replace(cfg.acquisition,
                                                                        **fields))
    lane = getattr(cfg.redundancy, f"lane_{channel}")
    return dataclasses.replace(cfg, redundancy=dataclasses.replace(
        cfg.redundancy, **{f"lane_{channel}": dataclasses.replace(lane, **fields)}))


def single_fault_cases(name: str, cfg: LoopConfig, times, kinds, wires, waveforms,
                       level: int = 3) -> list:
    """Every single fault of the catalogue on channel 1, and a core fault."""
    cases = []
    for kind in kinds:
        for wire in wires:
            for t in times:
                cases.append(RedundancyCase(name, f"{kind}_{wire}", "1", t, _with_channel_fault(
                    cfg, 1, fault=FaultParams(kind, wire, t))))
    for wf in waveforms:
        for t in times:
            cases.append(RedundancyCase(name, f"{wf}_L{level}", "1", t, _with_channel_fault(
                cfg, 1, injection=InjectionParams(wf, level, "a", t))))
    for t in times:
        cases.append(RedundancyCase(name, "core", "1", t, dataclasses.replace(
            cfg, redundancy=dataclasses.replace(cfg.redundancy,
                                                core_fault=CoreFaultParams(1, t)))))
    return cases


def double_fault_case(name: str, cfg: LoopConfig, t1: float, t2: float) -> RedundancyCase:
    """A short on channel 1's A wire at ``t1``, then an open on channel 2's B wire at
    ``t2``."""
    two = _with_channel_fault(cfg, 1, fault=FaultParams("short_to_ground", "a", t1))
    two = _with_channel_fault(two, 2, fault=FaultParams("open", "b", t2))
    return RedundancyCase(name, "short_to_ground_a+open_b", "1+2", t1, two, second_time_s=t2)


def common_mode_cases(name: str, base: LoopConfig, seed: int, t: float,
                      waveform: str = "wf3_1mhz", level: int = 3) -> list:
    """Loss of the shared excitation, lightning on every harness, the ground shift, and (two
    channels or more) the dual-winding LVDT's core stopping."""
    shared = architecture_config(name, base, seed, excitation=SharedExcitation())
    lost = dataclasses.replace(shared, redundancy=dataclasses.replace(
        shared.redundancy, excitation=SharedExcitation(FaultParams("open", "excitation", t))))
    cfg = architecture_config(name, base, seed)
    strike = cfg
    for k in range(1, cfg.redundancy.channels + 1):
        strike = _with_channel_fault(strike, k, injection=InjectionParams(waveform, level, "a",
                                                                         t))
    shift = dataclasses.replace(cfg, redundancy=dataclasses.replace(
        cfg.redundancy, ground_shift=GroundShiftParams(None, t)))
    cases = [RedundancyCase(name, "shared_excitation_lost", "all", t, lost),
             RedundancyCase(name, f"{waveform}_L{level}_all_harnesses", "all", t, strike),
             RedundancyCase(name, "ground_shift", "all", t, shift)]
    if cfg.redundancy.channels > 1:
        dual = architecture_config(name, base, seed, sensor=DualWindingLvdt())
        cases.append(RedundancyCase(name, "shared_core", "all", t, dataclasses.replace(
            dual, redundancy=dataclasses.replace(dual.redundancy,
                                                 core_fault=CoreFaultParams(1, t)))))
    return cases


def healthy_cases(name: str, base: LoopConfig, count: int, duration_s: float,
                  seed: int, start: int = 0) -> list:
    """``count`` healthy runs, runs ``start`` .. ``start + count - 1`` of the campaign (so
    that it can be run in parts). Run i: its own installation (from ``SeedSequence(seed,
    spawn_key=(i,))``, as its temperature, drawn over the range, and its noise seed), and a
    full factorial of the flight conditions (``CONDITIONS``, fastest), the commands
    (``HEALTHY_COMMANDS``) and the noise levels (``HEALTHY_NOISE_VRMS``, slowest) over
    consecutive runs (72 runs cover it once)."""
    conditions = list(CONDITIONS)
    lo, hi = TEMPERATURE_RANGE_C
    nc, nm = len(conditions), len(HEALTHY_COMMANDS)
    cases = []
    for i in range(start, start + count):
        parts, temp, noise = np.random.SeedSequence(seed, spawn_key=(i,)).spawn(3)
        temperature = float(np.random.default_rng(temp).uniform(lo, hi))
        run = update(base, {"acquisition.noise.rms_v": HEALTHY_NOISE_VRMS[
                                (i // (nc * nm)) % len(HEALTHY_NOISE_VRMS)],
                            "actuator.condition": conditions[i % nc],
                            "command": HEALTHY_COMMANDS[(i // nc) % nm],
                            "simulation.duration_s": duration_s,
                            "simulation.seed": int(noise.generate_state(1)[0] & 0x7FFFFFFF)})
        cfg = installation(run, ARCHITECTURES[name], int(parts.generate_state(1)[0]),
                           temperature_c=temperature, arbiter=ARBITERS.get(name))
        cases.append(RedundancyCase(name, "none", "-", -1.0, cfg, run_index=i))
    return cases


def catalogue(base: LoopConfig, architectures, times, kinds, wires, waveforms, seed: int,
              healthy: int, healthy_s: float) -> list:
    """Every run of the redundant architectures (module docstring): the single and double
    faults, the common-mode cases, the healthy runs, and a fault-free reference of each
    installation they use."""
    cases = []
    for name in architectures:
        cfg = architecture_config(name, base, seed)
        if name != "simplex":                 # the simplex's are the catalogue's own
            cases += single_fault_cases(name, cfg, times, kinds, wires, waveforms)
            if cfg.redundancy.channels >= 2:
                cases.append(double_fault_case(name, cfg, times[0], times[-1]))
        else:                                 # but for the core, which it cannot see
            cases += single_fault_cases(name, cfg, times, (), (), ())
        cases += common_mode_cases(name, base, seed, times[len(times) // 2])
        if name != "simplex":
            cases += healthy_cases(name, base, healthy, healthy_s, seed)
    refs = {}
    for case in cases:
        key = _reference_key(case)
        if case.fault != "none" and key not in refs:
            refs[key] = RedundancyCase(case.architecture, "reference", "-", -1.0,
                                       fault_free(case.config), reference=True)
    return list(refs.values()) + cases


def fault_free(cfg: LoopConfig) -> LoopConfig:
    """``cfg`` without any fault or injection (its installation unchanged)."""
    red = cfg.redundancy
    excitation = type(red.excitation)()
    lanes = {f"lane_{k}": dataclasses.replace(lane, fault=None, injection=None)
             for k, lane in enumerate(red.lanes, start=2)}
    return dataclasses.replace(
        cfg, acquisition=dataclasses.replace(cfg.acquisition, fault=None, injection=None),
        redundancy=dataclasses.replace(red, core_fault=None, ground_shift=None,
                                       excitation=excitation, **lanes))


# ------------------------------------------------------------------------------------- runs

def run_case(case: RedundancyCase) -> dict:
    """One closed-loop run: the surface and the final redundancy state."""
    from drake_lvdt.loop import simulate

    start = time.perf_counter()
    r = simulate(case.config)
    out = dict(case=case, t=r.t, surface_deg=r.surface_deg, rod_in=r.rod_in,
               measured_rod_in=r.measured_rod_in, wall_s=time.perf_counter() - start)
    if r.redundancy_status is not None:
        out.update(channel_rod_in=r.channel_rod_in, final=r.redundancy_status[:, -1],
                   mode_t=r.redundancy_status[STATE_FIELDS.index("mode")])
        if r.arbiter_gate_ratios is not None:
            out.update(arbiter_gate_ratio=float(np.max(r.arbiter_gate_ratios)))
    else:                                   # simplex: the channel's own status
        out.update(simplex_status=r.fault_status)
    return out


def _reference_key(case: RedundancyCase) -> tuple:
    red = case.config.redundancy
    return (case.architecture, type(red.sensor).__name__, type(red.excitation).__name__)


def row(run: dict, reference: dict | None) -> dict:
    """The faults.json row of one run (``ROW_KEYS`` first, then details)."""
    case = run["case"]
    cfg = case.config
    demods = [DEMODULATORS.name_of(cfg.acquisition.demod)] + [
        DEMODULATORS.name_of(lane.demod or cfg.acquisition.demod)
        for lane in cfg.redundancy.lanes]
    t, y = run["t"], run["surface_deg"]
    tf = case.time_s
    out = dict(architecture=case.architecture, demodulators=demods, fault=case.fault,
               channel=case.channel, time_s=tf, second_time_s=case.second_time_s,
               sensor=SENSOR_ARRANGEMENTS.name_of(cfg.redundancy.sensor),
               excitation=EXCITATIONS.name_of(cfg.redundancy.excitation),
               condition=next((k for k, v in CONDITIONS.items()
                               if v == cfg.actuator.condition), None),
               noise_vrms=cfg.acquisition.noise.rms_v, wall_s=run["wall_s"])
    final = run.get("final")
    if final is None:
        return out           # simplex rows come from the catalogue (studies.fault_catalogue)
    excluded = channel_field(final, "excluded_s")
    isolated = channel_field(final, "isolated_s")
    causes = channel_field(final, "isolation_cause")
    passivated = final[STATE_FIELDS.index("mode")] == PASSIVATED_MODE
    t_pass = float(final[STATE_FIELDS.index("passivation_s")])
    faulted = _faulted_channels(case)
    before = [c for c in range(excluded.size) if 0 <= excluded[c] < tf - 1e-9] if tf >= 0 \
        else [c for c in range(excluded.size) if excluded[c] >= 0]
    others = [c for c in range(excluded.size) if c not in faulted and excluded[c] >= 0]
    seen = [excluded[c] for c in (faulted or range(excluded.size))
            if excluded[c] >= 0 and (tf < 0 or excluded[c] >= tf - 1e-9)]
    detected = bool(seen) or (passivated and tf >= 0)
    first = min(seen) if seen else (t_pass if passivated else None)
    out.update(
        detected=detected if tf >= 0 else None,
        isolation_ms=None if first is None or tf < 0 else float(1e3 * (first - tf)),
        transient_deg=_transient(t, y, tf, reference, t_pass if passivated else None),
        control_continues=not passivated,
        false_isolation=bool(before or (faulted and others) or (tf < 0 and passivated))
        if case.channel != "all" else None,
        mode=MODE_NAMES[int(final[STATE_FIELDS.index("mode")])],
        cause=CAUSE_NAMES[int(final[STATE_FIELDS.index("cause")])],
        passivated_s=t_pass if passivated else None,
        excluded_s=[float(v) if v >= 0 else None for v in excluded],
        isolated_s=[float(v) if v >= 0 else None for v in isolated],
        isolation_causes=[CAUSE_NAMES[int(c)] for c in causes],
        final_deg=float(y[-1]))
    if case.fault == "none":
        out.update(run_index=case.run_index, duration_s=float(t[-1]),
                   command=type(cfg.command).__name__)
        if "arbiter_gate_ratio" in run:     # the verdict's margin on healthy channels
            out.update(arbiter_gate_ratio=run["arbiter_gate_ratio"])
    return out


def _faulted_channels(case: RedundancyCase) -> list:
    if case.channel in ("-", "all"):
        return []
    return [int(c) - 1 for c in case.channel.split("+")]


def _transient(t, y, tf, reference, t_pass) -> float | None:
    """Largest deviation from the fault-free run after ``tf`` (until the passivation, then
    the drift from the surface there)."""
    if tf < 0 or reference is None or reference["t"].size != t.size:
        return None
    i0 = int(np.searchsorted(t, tf))
    ref = reference["surface_deg"]
    if t_pass is None:
        return float(np.max(np.abs(y[i0:] - ref[i0:])))
    ip = int(np.searchsorted(t, t_pass))
    dev = float(np.max(np.abs(y[i0:ip + 1] - ref[i0:ip + 1]))) if ip >= i0 else 0.0
    drift = float(np.max(np.abs(y[ip:] - y[min(ip, y.size - 1)])))
    return max(dev, drift)


def rows_of(runs: list) -> list:
    """The rows of the runs, each against its installation's fault-free reference."""
    refs = {_reference_key(r["case"]): r for r in runs if r["case"].reference}
    return [row(r, refs.get(_reference_key(r["case"]))) for r in runs
            if not r["case"].reference]


def accuracy(runs: list, window_s: float = 0.5) -> dict:
    """{architecture: (consolidated sd, channel 1 sd, ratio)} of the measured minus the true
    rod over the last ``window_s`` of the references (settled at 30 deg)."""
    out = {}
    for r in runs:
        case = r["case"]
        if not case.reference or "channel_rod_in" not in r or case.architecture in out:
            continue
        tail = r["t"] > r["t"][-1] - window_s
        cons = float(np.std(r["measured_rod_in"][tail] - r["rod_in"][tail]))
        one = float(np.std(r["channel_rod_in"][0][tail] - r["rod_in"][tail]))
        out[case.architecture] = dict(consolidated_sd_in=cons, channel_sd_in=one,
                                      ratio=cons / one if one > 0 else math.nan)
    return out


# ---------------------------------------------------------------------------------- summary

def summary(rows: list, simplex_rows: list, acc: dict) -> dict:
    """The per-architecture table's numbers and the study's checks."""
    out = {"architectures": {}}
    for name in ARCHITECTURES:
        rs = [r for r in rows if r["architecture"] == name]
        if name == "simplex":
            rs = simplex_rows + [r for r in rs if r["channel"] == "all" or r["fault"] == "core"]
        single = [r for r in rs if r["channel"] == "1" and r.get("fault") != "core"]
        core = [r for r in rs if r.get("fault") == "core"]
        double = [r for r in rs if r["channel"] == "1+2"]
        common = {r["fault"]: r for r in rs if r["channel"] == "all"}
        healthy = [r for r in rs if r["fault"] == "none"]
        out["architectures"][name] = dict(
            demodulators=list(ARCHITECTURES[name]),
            accuracy=acc.get(name),
            single_faults=len(single),
            single_continue=_share(single, "control_continues"),
            single_max_transient_deg=_max(single, "transient_deg"),
            single_max_isolation_ms=_max(single, "isolation_ms"),
            single_all_detected=all(r.get("detected") for r in single) if single else None,
            core_continue=_share(core, "control_continues"),
            core_max_transient_deg=_max(core, "transient_deg"),
            double_continue=_share(double, "control_continues"),
            double_max_transient_deg=_max(double, "transient_deg"),
            common_mode={k: dict(detected=v.get("detected"),
                                 control_continues=v.get("control_continues"),
                                 transient_deg=v.get("transient_deg"), mode=v.get("mode"))
                         for k, v in common.items()},
            healthy_runs=len(healthy),
            healthy_simulated_s=float(sum(r.get("duration_s", 0.0) for r in healthy)),
            false_isolations=sum(bool(r.get("false_isolation")) for r in healthy),
            rule_of_three_bound=3.0 / len(healthy) if healthy else None,
            arbiter_max_gate_ratio=_max(healthy, "arbiter_gate_ratio"))
    duplex = out["architectures"]["duplex"]
    out["duplex_single_faults_ok"] = bool(
        duplex["single_faults"] and duplex["single_continue"] == 1.0
        and (duplex["single_max_transient_deg"] or 0.0) <= TRANSIENT_LIMIT_DEG
        and (duplex["single_max_isolation_ms"] or 0.0) <= ISOLATION_LIMIT_MS)
    healthy = [r for r in rows if r["fault"] == "none"]
    out["healthy_runs"] = len(healthy)
    out["false_isolations"] = sum(bool(r.get("false_isolation")) for r in healthy)
    out["rule_of_three_bound"] = 3.0 / len(healthy) if healthy else None
    return out


def _share(rows, key):
    vals = [bool(r.get(key)) for r in rows if r.get(key) is not None]
    return sum(vals) / len(vals) if vals else None


def _max(rows, key):
    vals = [r[key] for r in rows if r.get(key) is not None]
    return max(vals) if vals else None


def simplex_rows(catalogue_rows: list) -> list:
    """The catalogue's monitored single-fault runs (``studies.fault_catalogue``) as rows of this
    table (architecture simplex)."""
    out = []
    for r in catalogue_rows:
        if not r["monitors"] or r["time_s"] < 0 or r["name"].startswith("appendix"):
            continue
        passivated = r.get("passivated_s") is not None
        fault = r["event"] if r["event"] not in ("short_to_ground", "open", "intermittent") \
            else f"{r['event']}_{r['channel']}"
        if r["event"].startswith("wf"):
            fault = f"{r['event']}_L3"
        out.append(dict(architecture="simplex", demodulators=[OA], fault=fault, channel="1",
                        time_s=r["time_s"], detected=r["detected"],
                        isolation_ms=r["latency_ms"], transient_deg=r.get("uncommanded_deg"),
                        control_continues=not passivated, false_isolation=r["false_trip"],
                        mode=r["mode"]))
    return out


def format_architectures(s: dict) -> str:
    """The per-architecture table (markdown)."""
    lines = ["| architecture | demodulators | consolidated / one channel noise | single "
             "faults: control continues | max transient [deg] | max isolation [ms] | "
             "core stops: continues | double fault: continues | shared excitation lost | "
             "lightning on all harnesses | ground shift | shared core | healthy runs: false "
             "isolations (3/n) |", "|" + "---|" * 13]
    for name, a in s["architectures"].items():
        acc = a["accuracy"]
        noise = (f"{acc['consolidated_sd_in']:.4f} / {acc['channel_sd_in']:.4f} in "
                 f"({acc['ratio']:.2f})" if acc else "-")
        cm = a["common_mode"]

        def c(key):
            v = cm.get(key)
            if v is None:
                return "-"
            state = ("continues" if v["control_continues"] else "passivated") \
                if v["control_continues"] is not None else "-"
            seen = "detected" if v["detected"] else "undetected"
            return f"{seen}, {state}, {_f(v['transient_deg'])} deg"
        lines.append(
            f"| {name} | {' + '.join(a['demodulators'])} | {noise} | "
            f"{_f(a['single_continue'], '.0%')} of {a['single_faults']} | "
            f"{_f(a['single_max_transient_deg'])} | {_f(a['single_max_isolation_ms'], '.1f')} | "
            f"{_f(a['core_continue'], '.0%')} ({_f(a['core_max_transient_deg'])} deg) | "
            f"{_f(a['double_continue'], '.0%')} | {c('shared_excitation_lost')} | "
            f"{c(next((k for k in cm if k.endswith('_all_harnesses')), ''))} | "
            f"{c('ground_shift')} | {c('shared_core')} | "
            f"{a['false_isolations']} of {a['healthy_runs']} "
            f"({_f(a['rule_of_three_bound'], '.3f')})"
            + (f"; arbiter's largest residual {a['arbiter_max_gate_ratio']:.2f} of its gate"
               if a.get("arbiter_max_gate_ratio") is not None else "") + " |")
    return "\n".join(lines)


def format_single_faults(rows: list, architecture: str = "duplex") -> str:
    """The single-fault table of one architecture (markdown)."""
    lines = [f"{architecture}: every single fault on channel 1", "",
             "| fault | time [s] | detected | isolation [ms] | transient [deg] | control "
             "continues | false isolation | mode |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["architecture"] != architecture or r["channel"] != "1":
            continue
        lines.append(f"| {r['fault']} | {r['time_s']:g} | {_f(r.get('detected'))} | "
                     f"{_f(r.get('isolation_ms'), '.1f')} | {_f(r.get('transient_deg'), '.3f')} "
                     f"| {_f(r.get('control_continues'))} | {_f(r.get('false_isolation'))} | "
                     f"{r.get('mode', '-')} |")
    return "\n".join(lines)


def format_summary(s: dict) -> str:
    """The checks of the redundant architectures (markdown list)."""
    d = s["architectures"].get("duplex", {})
    lines = ["Checks (redundant architectures):"]
    if d.get("single_faults"):
        lines.append(
            f"- duplex, every single fault of the catalogue on channel 1: control continues "
            f"in {_f(d['single_continue'], '.0%')}, largest transient "
            f"{_f(d['single_max_transient_deg'], '.3f')} deg (limit {TRANSIENT_LIMIT_DEG}), "
            f"largest isolation time {_f(d['single_max_isolation_ms'], '.1f')} ms (limit "
            f"{ISOLATION_LIMIT_MS:g}): {'PASS' if s['duplex_single_faults_ok'] else 'FAIL'}")
    n = s["healthy_runs"]
    if n:
        lines.append(f"- healthy runs: {s['false_isolations']} false isolations in {n} runs; "
                     f"95 % upper bound on the per-run rate {_f(s['rule_of_three_bound'], '.4f')}"
                     f" (rule of three, 3/n)" if s["false_isolations"] == 0 else
                     f"- healthy runs: {s['false_isolations']} false isolations in {n} runs")
    return "\n".join(lines)
