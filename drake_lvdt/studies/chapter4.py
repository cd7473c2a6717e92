"""Chapter 4 experiments (Section 4.4, Tables 4.5-4.11, Figs. 4.10-4.39) and Appendix A.

Every run is an independent closed-loop simulation (2 s, 30 deg step at 0.202 s), so they run
in parallel processes (``jobs``). Each run's seed is fixed by the experiment, not by the
worker, so the numbers do not depend on ``jobs``. All runs of one table share the seed
(common random numbers: the algorithms see the same noise).

Test conditions, as the dissertation states them:
* 4.5: no injected noise, ADC gain/offset errors zero, ADC internal noise on, all samples;
* 4.7-4.8: 60 mVrms injected noise, worst-case gain 2 LSB and offset 0.8 LSB, by decimation;
* 4.9: 1 sample in 8, 0.238 Vrms, same ADC errors;
* 4.10-4.11: all samples, by noise level (0.120 ... 1.120 Vrms), same ADC errors (Section
  4.4.3 says nothing else changes);
* A.1: Oversampling/Averaging, channel A shorted to ground at 0.75 s.
Every registered demodulator is a column of Tables 4.5 and 4.9 and has its own by-decimation
and by-noise tables (``demodulator_tables``): the dissertation's two keep its numbers (4.7,
4.10 for the Peak Detector, 4.8, 4.11 for Oversampling/Averaging), the synchronous
demodulator's are 4.8s and 4.11s.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from drake_lvdt.config import LoopConfig
from drake_lvdt.config_io import configure
from drake_lvdt.demod import DEMODULATORS
from drake_lvdt.demod.peak_detector import PEAK_RULES
from drake_lvdt.loop import simulate
from drake_lvdt.metrics import FINAL_VALUES
from drake_lvdt.runner import run_all
from drake_lvdt.sensor.faults import FaultParams
from drake_lvdt.sensor.lvdt import LvdtParams
from drake_lvdt.sensor.noise import CHANNELS
from drake_lvdt.sensor.noise_points import NOISE_POINTS, noise_level_gain
from drake_lvdt.studies.reference import (DECIMATIONS, DISSERTATION, NOISE_LEVELS,
                                          WORST_ADC_ERRORS_LSB)
from drake_lvdt.validation import check_bool, check_choice, check_positive

#: The dissertation's own demodulators: their tables keep its numbers.
DISSERTATION_TABLES = {"peak_detector": ("4.7", "4.10"), "oversampling_averaging": ("4.8", "4.11")}


def demodulator_tables(name: str) -> tuple[str, str]:
    """Ids of the by-decimation and by-noise tables of a demodulator: the dissertation's for
    its two, ``4.8<suffix>`` and ``4.11<suffix>`` for the others (the demodulator's
    ``table_suffix``, default ``:<name>``)."""
    if name in DISSERTATION_TABLES:
        return DISSERTATION_TABLES[name]
    suffix = DEMODULATORS[name].table_suffix or f":{name}"
    return f"4.8{suffix}", f"4.11{suffix}"


def table_ids() -> tuple:
    """Every chapter-4 table id, with one pair of extra tables per added demodulator."""
    ids = ["4.5", "4.7", "4.8", "4.9", "4.10", "4.11", "A.1"]
    for name in DEMODULATORS.names():
        if name not in DISSERTATION_TABLES:
            ids += list(demodulator_tables(name))
    return tuple(ids)


def base_table(table: str) -> str:
    """The dissertation's table a demodulator's extra table extends ("4.8s" -> "4.8"); the
    table itself for the dissertation's."""
    for name in DEMODULATORS.names():
        if name in DISSERTATION_TABLES:
            continue
        by_decimation, by_noise = demodulator_tables(name)
        if table == by_decimation:
            return "4.8"
        if table == by_noise:
            return "4.11"
    return table


@dataclass(frozen=True)
class Reading:
    """How the chapter-4 experiments read the dissertation where the text admits more than
    one model. Each field is one choice; ``READINGS["text"]`` is the reading identified from
    the dissertation's tables.

    Attributes
    ----------
    noise : str
        ``"series"``: an independent voltage source in series with each secondary, rms of the
        source (this repository's first reading); ``"fig_4_14"``: "the same white noise
        signal is injected into both channels through independent current sources"
        (Section 4.4.3), "a controlled current source in series with a resistor connected on
        each channel" (Section 4.4.2, Fig. 4.14), rms at the channel node where Fig. 4.13
        shows the "noise on signal from channels A and B" (``sensor.noise``).
    noise_hold_s : float
        The noise sequence's zero-order hold [s], i.e. its bandwidth: the text is silent;
        1e-7 s (the default) is the model's simulation step (MST, Section 3.4), the rate a
        noise block without its own sample time runs at.
    peak_rule : str
        The Peak Detector's ``peak_rule``: ``"running_max"`` or ``"first_decrease"``, Fig. 4.7's
        "testing for maximum value" flag, "the rectified signal has crossed zero and is
        increasing" (Section 4.2).
    merge_crossings : bool
        Merge noise-split zero crossings (ours; the text has no such step).
    hinge_stiffness : bool
        The aerodynamic hinge spring on (the sizing load) or off: "any steady state error can
        be attributed to the readings received by the controller" (Section 3.5.2) holds only
        without a steady load; off keeps the hinge damping, so the actuator stays stable
        (a surface balanced to C_h,delta = 0, ``actuator.aero.SurfaceAero``).
    final_value : str
        The steady-state value: ``"tail_mean"`` (mean of the last 0.3 s) or ``"last_sample"``:
        "extracted using the command stepinfo in MATLAB" (Section 4.4), whose final value is
        the last sample when none is given.
    noise_channels : str or None
        ``"independent"`` or ``"common"`` noise sequences in the two channels; None: the noise
        reading's own (independent for ``series``, common for ``fig_4_14``: "the same white
        noise signal ... through independent current sources", Section 4.4.3).
    noise_rms_at : str
        Where the quoted Vrms is measured (the text does not say): ``"source"`` (the series
        source's voltage, or for ``fig_4_14`` the channel node, Fig. 4.13), ``"pin"`` (the
        pin node between the LVDT and the filter; the same as ``"source"`` for ``fig_4_14``)
        or ``"filter_output"`` (the filter's output, the range converter's input); computed
        from the circuit at mid-stroke (``noise_level_gain``).
    full_scale_ratio : str
        eq. 4.9's r_max: ``"eq_4_9"`` (0.5, as printed) or ``"lvdt"`` (the modelled LVDT's
        own full-stroke ratio, 0.50070: a calibrated r_max).
    gain_error_sign, offset_error_sign : int
        The sign (+1 or -1) given to the worst-case ADC gain (2 LSB) and offset (0.8 LSB)
        errors of Tables 4.7-4.11 (Section 4.4.2 gives magnitudes; Table 3.7 lists the
        offset as -0.8 LSB).
    zero_cross_threshold_codes : float or None
        Z_xt of the zero-crossing detectors, "empirically determined" (Section 4.2); None:
        the demodulators' default (150 codes).
    """

    noise: str = "series"
    noise_hold_s: float = 1e-7
    peak_rule: str = "running_max"
    merge_crossings: bool = True
    hinge_stiffness: bool = True
    final_value: str = "tail_mean"
    noise_channels: str | None = None
    noise_rms_at: str = "source"
    full_scale_ratio: str = "eq_4_9"
    gain_error_sign: int = 1
    offset_error_sign: int = 1
    zero_cross_threshold_codes: float | None = None

    def __post_init__(self):
        check_choice("noise", self.noise, ("series", "fig_4_14"))
        check_positive("noise_hold_s", self.noise_hold_s, "s")
        check_choice("peak_rule", self.peak_rule, PEAK_RULES)
        check_bool("merge_crossings", self.merge_crossings)
        check_bool("hinge_stiffness", self.hinge_stiffness)
        check_choice("final_value", self.final_value, FINAL_VALUES)
        if self.noise_channels is not None:
            check_choice("noise_channels", self.noise_channels, CHANNELS)
        check_choice("noise_rms_at", self.noise_rms_at, NOISE_POINTS)
        check_choice("full_scale_ratio", self.full_scale_ratio, ("eq_4_9", "lvdt"))
        check_choice("gain_error_sign", self.gain_error_sign, (1, -1))
        check_choice("offset_error_sign", self.offset_error_sign, (1, -1))
        if self.zero_cross_threshold_codes is not None:
            check_positive("zero_cross_threshold_codes", self.zero_cross_threshold_codes,
                           "codes")

    @property
    def injection(self) -> str:
        """``NoiseParams.injection`` of this reading's noise."""
        return "node_current" if self.noise == "fig_4_14" else "series_voltage"

    @property
    def channels(self) -> str:
        """``NoiseParams.channels`` of this reading's noise."""
        if self.noise_channels is not None:
            return self.noise_channels
        return "common" if self.noise == "fig_4_14" else "independent"

    def paths(self, algorithm: str) -> dict:
        """The configuration's paths this reading sets for a run of ``algorithm``: its noise,
        its detector's choices and the load (r_max: ``calibration``; the ADC errors of
        Tables 4.7-4.11: ``adc_errors``)."""
        out = {"acquisition__noise__update_period_s": self.noise_hold_s}
        if self.noise == "fig_4_14":
            out.update(acquisition__noise__injection="node_current",
                       acquisition__noise__channels="common")
        if self.noise_channels is not None:
            out["acquisition__noise__channels"] = self.noise_channels
        fields = DEMODULATORS[algorithm].__dataclass_fields__
        if "merge_crossings" in fields:
            out["acquisition__demod__merge_crossings"] = self.merge_crossings
        if "peak_rule" in fields:
            out["acquisition__demod__peak_rule"] = self.peak_rule
        if self.zero_cross_threshold_codes is not None and \
                "zero_cross_threshold_codes" in fields:
            out["acquisition__demod__zero_cross_threshold_codes"] = \
                float(self.zero_cross_threshold_codes)
        if not self.hinge_stiffness:
            out["actuator__surface__ch_delta_per_rad"] = 0.0
        return out

    def calibration(self) -> dict:
        """The full-scale ratio path of this reading's r_max (eq. 4.9): none for ``eq_4_9``
        (the configuration's 0.5)."""
        if self.full_scale_ratio == "lvdt":
            return {"acquisition__full_scale_ratio": LvdtParams().full_stroke_ratio}
        return {}

    def adc_errors(self) -> dict:
        """The worst-case ADC error paths of Tables 4.7-4.11 with this reading's signs."""
        signs = {"gain_error_lsb": self.gain_error_sign,
                 "offset_error_lsb": self.offset_error_sign}
        return {f"acquisition__adc__{k}": signs[k] * v for k, v in WORST_ADC_ERRORS_LSB.items()}

    def noise_rms_v(self, level_v: float) -> float:
        """``NoiseParams.rms_v`` that puts ``level_v`` [Vrms] at ``noise_rms_at``."""
        if level_v == 0.0 or self.noise_rms_at == "source" or (
                self.noise_rms_at == "pin" and self.noise == "fig_4_14"):
            return float(level_v)
        return float(level_v) / noise_level_gain(self.injection, self.channels,
                                                 self.noise_hold_s, self.noise_rms_at)

    def departures(self) -> list[str]:
        """The fields where this reading differs from ``READINGS["text"]``."""
        text = READINGS["text"]
        return [f for f in self.__dataclass_fields__ if getattr(self, f) != getattr(text, f)]


#: ``model``: this repository's first readings; ``text``: the reading identified from the
#: dissertation's own tables (``drake-lvdt identify``, the reproduction default): Fig. 4.14's
#: common current-injected noise held 0.2 us, the running maximum, no crossing merge, Z_xt
#: 100 codes, the hinge spring on, the tail mean, r_max calibrated to the LVDT and the worst
#: ADC errors both negative (docs/chapter4_readings.md: its residuals and what it cannot fit).
READINGS = {
    "model": Reading(),
    "text": Reading(noise="fig_4_14", noise_hold_s=2e-7, peak_rule="running_max",
                    merge_crossings=False, hinge_stiffness=True, final_value="tail_mean",
                    full_scale_ratio="lvdt", gain_error_sign=-1, offset_error_sign=-1,
                    zero_cross_threshold_codes=100.0),
}
#: Seeds of every chapter-4 figure: one noise realisation moves them by tenths of a percent.
DEFAULT_SEEDS = (0, 1, 2, 3, 4)


@dataclass(frozen=True)
class Run:
    table: str
    column: str
    algorithm: str
    config: LoopConfig
    final_value: str = "tail_mean"


def _config(algorithm: str, duration_s: float, seed: int, reading: Reading, base=None,
            **paths) -> LoopConfig:
    return configure(base, acquisition__demod=algorithm, simulation__duration_s=duration_s,
                     simulation__seed=seed, **reading.paths(algorithm),
                     **reading.calibration(), **paths)


def planned_runs(only=None, duration_s: float = 2.0, seeds=DEFAULT_SEEDS,
                 reading: Reading = READINGS["text"], algorithms=None,
                 base: LoopConfig | None = None) -> list[Run]:
    """All chapter-4 runs (or those of the tables in ``only``), once per seed, for every
    demodulator (or those of ``algorithms``), each ``base`` (default ``LoopConfig()``) with
    the run's paths."""
    return [r for seed in seeds
            for r in _planned_runs(only, duration_s, seed, reading, algorithms, base)]


def _planned_runs(only, duration_s: float, seed: int, reading: Reading,
                  algorithms=None, base=None) -> list[Run]:
    algos = DEMODULATORS.names() if algorithms is None else [DEMODULATORS[a].name
                                                             for a in algorithms]

    def run(table, column, algo, **paths):
        return Run(table, column, algo, _config(algo, duration_s, seed, reading, base, **paths),
                   reading.final_value)

    worst, rms = reading.adc_errors(), reading.noise_rms_v
    runs = [run("4.5", a, a) for a in algos]
    for algo in algos:
        table = demodulator_tables(algo)[0]
        runs += [run(table, str(n), algo, acquisition__demod__decimation=n,
                     acquisition__noise__rms_v=rms(0.060), **worst) for n in DECIMATIONS]
    runs += [run("4.9", a, a, acquisition__demod__decimation=8,
                 acquisition__noise__rms_v=rms(0.238), **worst) for a in algos]
    for algo in algos:
        table = demodulator_tables(algo)[1]
        runs += [run(table, v, algo, acquisition__noise__rms_v=rms(float(v)), **worst)
                 for v in NOISE_LEVELS]
    runs.append(run("A.1", "oversampling_averaging", "oversampling_averaging",
                    acquisition__fault=FaultParams("short_to_ground", "a", 0.75)))
    if only:
        runs = [r for r in runs if r.table in only or base_table(r.table) in only]
    return runs


def _run_one(run: Run) -> dict:
    result = simulate(run.config)
    out = {"table": run.table, "column": run.column, "algorithm": run.algorithm,
           "seed": run.config.simulation.seed, "wall_s": result.wall_s, "t": result.t[::2], "surface_deg": result.surface_deg[::2],
           "measured_rod_in": result.measured_rod_in[::2],
           "servo_current_ma": result.servo_current_ma[::2]}
    if run.table == "A.1":
        final = float(np.mean(result.surface_deg[result.t >= result.t[-1] - 0.1]))
        out["metrics"] = {"fault_time_s": run.config.acquisition.fault.time_s,
                          "surface_deg_final": final, "hardover": bool(abs(final) > 33.0)}
    else:
        # The dissertation's "steady state value": the final value whether settled or not,
        # read both ways (``Reading.final_value``; the readings study uses both).
        by = {}
        for final_value in FINAL_VALUES:
            m = result.step_metrics(final_value)
            by[final_value] = {"steady_state_deg": m.final_deg,
                               "steady_state_error_pct": m.final_error_pct,
                               "settling_time_s": m.settling_time_s}
        out["metrics"], out["by_final_value"] = by[run.final_value], by
    return out


def run_chapter4(only=None, jobs: int = 1, progress: bool = True, duration_s: float = 2.0,
                 seeds=DEFAULT_SEEDS, reading: Reading = READINGS["text"], algorithms=None):
    """Run the experiments under ``reading``, each once per seed; returns ({table: {"model":
    {column: M}, "dissertation": ...}}, the raw results of the first seed for the figures).
    M holds the mean over the seeds and, with more than one, its spread (``aggregate``)."""
    seeds = tuple(seeds)
    runs = planned_runs(only, duration_s, seeds, reading, algorithms)
    raw = run_all(_run_one, runs, jobs, progress, desc="chapter-4 runs")
    by_cell: dict = {}
    for r in raw:
        by_cell.setdefault((r["table"], r["column"]), []).append(r["metrics"])
    tables: dict = {}
    for (table, column), metrics in by_cell.items():
        model = tables.setdefault(table, {"model": {}})["model"]
        model[column] = aggregate(metrics)
    for table, entry in tables.items():
        if table == "A.1":
            entry["model"] = entry["model"]["oversampling_averaging"]
        own = table in DISSERTATION and (table == base_table(table))
        entry["dissertation"] = DISSERTATION[table] if own else {}
    return tables, [r for r in raw if r["seed"] == seeds[0]]


def run_readings(readings: dict, tables, seeds=DEFAULT_SEEDS, jobs: int = 1,
                 progress: bool = True, duration_s: float = 2.0, algorithms=None,
                 base: LoopConfig | None = None, cell=None) -> dict:
    """{label: {table: {column: cell}}}: the runs of ``tables`` (the dissertation's own) under
    each of ``readings`` ({label: Reading}), once per seed, each cell read with its reading's
    final value. Readings that differ only in the final value share their simulations (both
    values are read off each run). ``base``: the loop the runs start from (``planned_runs``);
    ``cell``: the metrics of a cell's seeds -> the cell (default ``aggregate``)."""
    cell = aggregate if cell is None else cell
    sims, items, owners = {}, [], []
    for label, r in readings.items():
        sims.setdefault(replace(r, final_value="tail_mean"), []).append(label)
    for sim_reading in sims:
        for run in planned_runs(tables, duration_s, tuple(seeds), sim_reading, algorithms,
                                base):
            if run.table in tables:         # not the other demodulators' own tables
                items.append(run)
                owners.append(sim_reading)
    raw = run_all(_run_one, items, jobs, progress, desc="closed-loop runs")
    out = {}
    for label, reading in readings.items():
        sim_reading = replace(reading, final_value="tail_mean")
        cells: dict = {}
        for r, owner in zip(raw, owners):
            if owner == sim_reading and "by_final_value" in r:
                cells.setdefault((r["table"], r["column"]), []).append(
                    r["by_final_value"][reading.final_value])
        out[label] = {}
        for (table, column), metrics in cells.items():
            out[label].setdefault(table, {})[column] = cell(metrics)
    return out


def aggregate(metrics: list[dict]) -> dict:
    """One table cell from its runs (one per seed): the mean of every number; with several
    seeds also ``<key>_std`` (sample standard deviation), ``<key>_min``, ``<key>_max`` and
    ``seeds``. A settling time is averaged over the runs that settled; ``settled_runs`` counts
    them (None when none did). Booleans: all of them."""
    if len(metrics) == 1:
        return dict(metrics[0])
    out = {"seeds": len(metrics)}
    for key, first in metrics[0].items():
        values = [m[key] for m in metrics]
        if isinstance(first, bool):
            out[key] = all(values)
            continue
        finite = [v for v in values if v is not None]
        if key == "settling_time_s":
            out["settled_runs"] = len(finite)
        if not finite:
            out[key] = None
            continue
        out[key] = float(np.mean(finite))
        out[f"{key}_std"] = float(np.std(finite, ddof=1)) if len(finite) > 1 else 0.0
        out[f"{key}_min"], out[f"{key}_max"] = float(min(finite)), float(max(finite))
    return out


def _pct(cell: dict) -> str:
    """A cell's steady-state error [%], with its standard deviation over seeds if any."""
    e = cell["steady_state_error_pct"]
    sd = cell.get("steady_state_error_pct_std")
    return f"{e:+.2f}" + ("" if sd is None else f" +- {sd:.2f}")


def _pcts(table: dict) -> str:
    return " / ".join(_pct(table["model"][v]) for v in NOISE_LEVELS)


def assess_conclusions(tables: dict, reading: Reading = READINGS["text"], seeds=(0,),
                       ideal_error_pct: float | None = None) -> str:
    """The dissertation's seven chapter-4 conclusions
    (``chapter4_identification.CONCLUSIONS``), each checked against our numbers, and those
    about the demodulators it did not have and Appendix A (errors in % as mean +- standard
    deviation over the seeds).

    ``ideal_error_pct``: steady-state error of the same step with the ideal sensor under the
    same reading's load (computed if not given)."""
    from drake_lvdt.studies.chapter4_identification import assess

    load = {} if reading.hinge_stiffness else {"actuator__surface__ch_delta_per_rad": 0.0}
    if ideal_error_pct is None:
        ideal_error_pct = simulate(configure(acquisition="none", **load)).step_metrics(
            reading.final_value).final_error_pct
    r_max = LvdtParams().full_stroke_ratio
    departures = reading.departures()
    lines = ["## Do the dissertation's chapter-4 conclusions hold in this model?", "",
             f"Reading (`chapter4.READINGS`): noise {reading.noise} ({reading.channels} "
             f"channels, rms at the {reading.noise_rms_at}), held every "
             f"{reading.noise_hold_s:g} s; Peak Detector peak rule {reading.peak_rule}; "
             f"crossing merge {'on' if reading.merge_crossings else 'off'}; Z_xt "
             f"{reading.zero_cross_threshold_codes or 150:g} codes; hinge stiffness "
             f"{'on' if reading.hinge_stiffness else 'off (damping kept)'}; steady-state value "
             f"{reading.final_value}; r_max {reading.full_scale_ratio} "
             f"({0.5 if reading.full_scale_ratio == 'eq_4_9' else r_max:.5f}); worst-case ADC "
             f"errors with signs {reading.gain_error_sign:+d} (gain) and "
             f"{reading.offset_error_sign:+d} (offset). "
             + ("It is the reading identified from the tables (`drake-lvdt identify`, "
                "docs/chapter4_readings.md)." if not departures else
                "It departs from the identified reading in: " + ", ".join(departures) + ".")
             + f" Errors are means over {len(tuple(seeds))} seed(s), +- their standard "
             f"deviation. Ideal-sensor error of the same step: {ideal_error_pct:+.3f} %.", ""]
    dissertation_tables = {t: tables[t]["model"] for t in ("4.5", "4.7", "4.8", "4.9", "4.10",
                                                            "4.11") if t in tables}
    if len(dissertation_tables) == 6 and all(
            {"peak_detector", "oversampling_averaging"} <= set(tables[t]["model"])
            for t in ("4.5", "4.9")):
        for c in assess(dissertation_tables):
            lines.append(f"* **{c['id']}: {c['statement']}** ({c['source']}): ours "
                         f"{c['ours']} -> {'holds' if c['holds'] else 'does not hold'}.")
    else:
        lines.append("* The seven chapter-4 conclusions need Tables 4.5-4.11 with both of the "
                     "dissertation's demodulators: not all were run.")

    def err(table, col):
        return tables[table]["model"][col]["steady_state_error_pct"]

    sync = demodulator_tables("synchronous")[1] if "synchronous" in DEMODULATORS else None
    if sync in tables:
        e = [err(sync, v) for v in NOISE_LEVELS]
        lines.append(
            "* **The synchronous demodulator (not in the dissertation) stays within 0.2 % at "
            f"every noise level**: ours {_pcts(tables[sync])} % -> "
            f"{'holds' if all(abs(x) <= 0.2 for x in e) else 'does not hold'}: the I/Q "
            "projection at the carrier is unbiased under noise"
            + ("; with the hinge spring on, the noise's current dither lets the load creep "
               "the surface towards neutral." if reading.hinge_stiffness else "."))
    if "A.1" in tables:
        a = tables["A.1"]["model"]
        lines.append(
            "* **A short to ground of one channel drives the surface hard-over** (Appendix A): "
            f"ours ends at {a['surface_deg_final']:.2f} deg (mechanical stop 33.29 deg) -> "
            f"{'holds' if a['hardover'] else 'does not hold'}.")
    lines += ["", f"Noise: Gaussian, zero-order held every {reading.noise_hold_s:g} s; ADC "
              f"gain {2 * reading.gain_error_sign:+d} LSB and offset "
              f"{0.8 * reading.offset_error_sign:+.1f} LSB for Tables 4.7-4.11.", ""]
    return "\n".join(lines)
