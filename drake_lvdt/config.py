"""One configuration tree for a closed-loop run, its cross-field rules, and paths into it.

    LoopConfig
      acquisition   AcquisitionConfig, or None for the ideal sensor (the true rod position)
        lvdt, transient_filter*, converter (None: designed for the filter), converter_b
        (None: channel B's parts are channel A's), adc (two converters), frame_windows (the
        ADC schedule), front_end*, demod*, post_filter*, full_scale_ratio,
        noise, monitors, fault, bias_network, injection (None: off), dummy_channel_v
      actuator      ActuatorParams (with its kinematics)
      first_stage*  formulation of the EHSV first stage
      controller*   the position controller
      command*      the surface command profile
      simulation    SimulationConfig: duration, seed, log period, integrator accuracy

(* a variant: an instance of a kind's registered class, see ``registry``.)

Every dataclass validates its own fields when it is built. Quantities several blocks share
have one source and the others derive from it: the carrier frequency is the LVDT's excitation
frequency, the ADC clock is the converters' sample rate (both must agree), the frame period is
the sum of the schedule's windows (and must equal the controller's period), the stroke of eq.
4.9 is the LVDT's, the full-scale ratio is ``full_scale_ratio``, the ADC range is the
converters'. The rules that tie fields of different dataclasses together are here, in
:func:`check_acquisition` and :func:`check_loop`; all errors are ``ParameterError`` naming the
parameter by its path.

Paths. ``get_path(cfg, "acquisition.lvdt.excitation_hz")`` reads a parameter,
``replace_path(cfg, path, value)`` returns a new configuration with it changed (a variant's
name selects that variant with its defaults: ``replace_path(cfg, "acquisition.demod",
"peak_detector")``; ``"none"`` switches an optional part off; a path through the two ADCs
without an index sets both), ``update(cfg, {path: value, ...})`` applies several at once
(checked once, so parameters that must agree can change together) and
``configure(acquisition__noise__rms_v=0.238)`` does the same from keyword arguments.
``dump_toml(cfg)`` and ``load_toml(text)`` write and read the whole tree (TOML); the command
line's ``--set PATH=VALUE``, ``--config FILE`` and ``--dump-config`` use them.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import tomllib
import types
import typing
from dataclasses import dataclass

from drake_lvdt.actuator.aero import CONDITIONS, name_of
from drake_lvdt.actuator.first_stage import FIRST_STAGES, FirstStage
from drake_lvdt.actuator.first_stage.exact import ExactFirstStage
from drake_lvdt.actuator.params import ActuatorParams
from drake_lvdt.adc.controller import DEFAULT_WINDOWS, AdcSchedule
from drake_lvdt.adc.converter import AdcParams
from drake_lvdt.control import COMMANDS, CONTROLLERS, Controller
from drake_lvdt.control.command import Command, StepCommand
from drake_lvdt.control.pid import PidParams
from drake_lvdt.demod import DEMODULATORS, Demodulator
from drake_lvdt.demod.frame import MIN_WINDOW_SAMPLES, FrameSpec, check_decimation
from drake_lvdt.demod.monitors import MonitorParams
from drake_lvdt.demod.oversampling_averaging import OversamplingAveraging
from drake_lvdt.demod.post_filter import POST_FILTERS, NoPostFilter, PostFilter, check_rate
from drake_lvdt.frontends import FRONT_ENDS, FrontEnd
from drake_lvdt.frontends.frame import FrameFrontEndParams
from drake_lvdt.redundancy.config import VARIANT_FIELDS as REDUNDANCY_VARIANT_FIELDS
from drake_lvdt.redundancy.config import RedundancyConfig, check_redundancy
from drake_lvdt.registry import Registry
from drake_lvdt.sensor import TRANSIENT_FILTERS, TransientFilter
from drake_lvdt.sensor.faults import FaultParams
from drake_lvdt.sensor.lightning import BiasParams, InjectionParams
from drake_lvdt.sensor.lvdt import LvdtParams
from drake_lvdt.sensor.noise import NoiseParams
from drake_lvdt.sensor.range_converter import RangeConverterParams, digital_offset_code
from drake_lvdt.sensor.transient_filter import TransientFilterParams
from drake_lvdt.validation import (ParameterError, check_instance, check_int_at_least,
                                   check_positive, check_range, is_number)

#: The loop's events share a 1 us time base (see ``loop``).
TIME_BASE_S = 1e-6

#: The two converters: the loop's default is Table 4.5's conditions, gain and offset errors
#: zero (calibrated out), the ADC's internal noise and INL on; one INL table per device.
LOOP_ADCS = (AdcParams(gain_error_lsb=0.0, offset_error_lsb=0.0, inl_seed=2017),
             AdcParams(gain_error_lsb=0.0, offset_error_lsb=0.0, inl_seed=2018))


# --- cross-field rules ------------------------------------------------------------------------

def check_acquisition(acq: AcquisitionConfig) -> None:
    """The rules between the acquisition chain's parts (raises ``ParameterError``)."""
    a, b = acq.adc
    for name in ("sample_rate_hz", "channels", "bits", "input_min_v", "input_max_v"):
        if getattr(a, name) != getattr(b, name):
            raise ParameterError(f"adc.1.{name}", getattr(b, name),
                                 f"is invalid: both converters share one clock, mux and range "
                                 f"(adc.0.{name} = {getattr(a, name)!r})")
    windows = acq.frame_windows
    if not (isinstance(windows, tuple) and windows and all(
            isinstance(w, tuple) and len(w) == 2 for w in windows)):
        raise ParameterError("frame_windows", windows,
                             "is invalid: must be ((channel, duration_s), ...)")
    for k, (channel, duration) in enumerate(windows):
        if not (isinstance(channel, int) and not isinstance(channel, bool)
                and 0 <= channel < a.channels):
            raise ParameterError(f"frame_windows.{k}.channel", channel,
                                 f"is outside the converters' channels [0, {a.channels - 1}]")
        check_positive(f"frame_windows.{k}.duration_s", duration, "s")
    try:
        schedule = acq.schedule
    except ParameterError as err:
        raise ParameterError("frame_windows", windows, f"do not fit the ADC clock: {err}")
    window = schedule.window_slice(0)
    if window.stop - window.start < MIN_WINDOW_SAMPLES:
        raise ParameterError("frame_windows", windows, f"is invalid: channel 0 (the LVDT) needs "
                             f"a window of >= {MIN_WINDOW_SAMPLES} samples")
    spec_rate = a.sample_rate_hz
    if acq.lvdt.excitation_hz >= spec_rate / 2:
        raise ParameterError("lvdt.excitation_hz", acq.lvdt.excitation_hz,
                             f"is invalid: the carrier must be below the ADC's Nyquist "
                             f"frequency {spec_rate / 2:g} Hz", "Hz")
    # the rule every frame applies (demod.frame), checked before anything is built
    check_decimation(getattr(acq.demod, "decimation", 1), acq.lvdt.excitation_hz, spec_rate,
                     window.stop - window.start, "demod.decimation")
    if acq.noise.rms_v > acq.lvdt.excitation_rms_v:
        raise ParameterError("noise.rms_v", acq.noise.rms_v, f"is invalid: at most the "
                             f"excitation, lvdt.excitation_rms_v = {acq.lvdt.excitation_rms_v:g} "
                             "Vrms (a larger series noise buries the signal it rides on; the "
                             "converters clip from about 5 Vrms)", "Vrms")
    ratio = schedule.sample_period_s / acq.noise.update_period_s
    held = 1.0 / ratio          # a hold of whole sample periods: a bandwidth below the clock
    if not (ratio >= 1 - 1e-9 and abs(ratio - round(ratio)) <= 1e-6) and not (
            abs(held - round(held)) <= 1e-6 and schedule.samples_per_frame % round(held) == 0):
        raise ParameterError("noise.update_period_s", acq.noise.update_period_s,
                             f"is invalid: must divide the ADC sample period "
                             f"{schedule.sample_period_s:g} s a whole number of times, or be "
                             f"a whole number of them that divides the frame's "
                             f"{schedule.samples_per_frame} samples", "s")
    front_end = acq.front_end
    used = {"fault": acq.fault is not None, "bias_network": acq.bias_network is not None,
            "injection": acq.injection is not None, "monitors": acq.monitors is not None,
            "transient_filter": type(acq.transient_filter) is not TransientFilterParams,
            "analog_demodulator": acq.demod.is_analog}
    for option, on in used.items():
        if on and option not in front_end.options:
            analog = option == "analog_demodulator"
            raise ParameterError("demod" if analog else option,
                                 acq.demod.name if analog
                                 else type(getattr(acq, option)).__name__,
                                 f"(an {option}) " * analog +
                                 f"is not modelled by front_end = {front_end.name!r}: use one of "
                                 + ", ".join(repr(e.name) for e in FRONT_ENDS
                                             if option in e.options))
    front_end.check(acq)                    # the variants' own rules
    acq.demod.check(acq)
    if used["analog_demodulator"] and acq.monitors is not None:
        raise ParameterError("monitors", type(acq.monitors).__name__,
                             f"is invalid with the analog demodulator "
                             f"{acq.demod.name!r}: the monitors check the "
                             "carrier frames, the ADCs see DC levels")
    check_rate(acq.post_filter, acq.frame_period_s)
    if acq.injection is not None and acq.noise.injection != "series_voltage" and \
            acq.noise.rms_v > 0.0:
        raise ParameterError("noise.injection", acq.noise.injection,
                             "is not modelled with a pin injection (injection): the lightning "
                             "window integrates the series-voltage noise only")
    if acq.injection is not None:
        if not acq.transient_filter.clamps:
            raise ParameterError("injection", type(acq.injection).__name__,
                                 "needs a transient filter with clamps (varistor and TVS): "
                                 "transient_filter = 'complete'")
        if acq.fault is not None:
            raise ParameterError("injection", type(acq.injection).__name__,
                                 "is invalid with a wiring fault: give either fault or injection")


def check_loop(cfg: LoopConfig) -> None:
    """The rules between the loop's parts (raises ``ParameterError``)."""
    period = cfg.controller.period_s
    if abs(period / TIME_BASE_S - round(period / TIME_BASE_S)) > 1e-6:
        raise ParameterError("controller.period_s", period,
                             "is invalid: must be a whole number of microseconds (the loop's "
                             "events share a 1 us time base)", "s")
    if cfg.acquisition is not None:
        frame = cfg.acquisition.frame_period_s
        if abs(frame - period) > 1e-12:
            raise ParameterError("controller.period_s", period,
                                 f"is invalid: the controller runs once per ADC frame, whose "
                                 f"windows (acquisition.frame_windows) last {frame:g} s", "s")
    if cfg.first_stage.held_current and not cfg.controller.held_output:
        raise ParameterError("first_stage", cfg.first_stage.name,
                             f"is invalid with controller {cfg.controller.name!r}"
                             ", whose current changes between samples: use 'continuous'")
    if cfg.actuator.current_limit_ma <= 0:
        raise ParameterError("actuator.current_limit_ma", cfg.actuator.current_limit_ma,
                             "is invalid: must be > 0", "mA")
    command = cfg.command
    duration = cfg.simulation.duration_s
    start = getattr(command, "start_s", 0.0)
    if duration <= start:
        raise ParameterError("simulation.duration_s", duration,
                             f"is invalid: must be longer than the command's start "
                             f"command.start_s = {start} s", "s")
    frequency = getattr(command, "frequency_hz", None)
    if frequency is not None and frequency >= 0.5 / period:
        raise ParameterError("command.frequency_hz", frequency,
                             f"is invalid: must be below the Nyquist frequency "
                             f"{0.5 / period:g} Hz of the command sampled every "
                             f"{period * 1e3:g} ms", "Hz")


@dataclass(frozen=True)
class AcquisitionConfig:
    """The signal-acquisition path of Fig. 3.35 (see the module docstring for the tree).

    ``converter`` None is the range converter designed for the filter's output (Table 3.2 for
    the simplified filter, the re-designed one for the complete filter): channel A's, and
    channel B's too unless ``converter_b`` gives B's own parts (each channel has its own
    op-amp and resistors, Section 3.2.2; the tolerance study draws them apart, and a path into
    ``converter_b`` starts from channel A's converter); ``frame_windows`` is
    the ADC schedule, ((channel, duration_s), ...), whose sum is the frame period;
    ``full_scale_ratio`` is eq. 4.9's r_max (the dissertation's 0.5: the modelled LVDT's own
    ratio is 0.50070); ``dummy_channel_v`` the level of the schedule's dummy channels;
    ``firmware_carrier_hz`` and ``firmware_offset_code``: the constants the demodulator was
    built with, None for this configuration's own (the excitation frequency and eq. 4.8's
    offset of this converter); the tolerance study fixes them at the nominal design's while
    the parts vary.
    """

    lvdt: LvdtParams = LvdtParams()
    transient_filter: TransientFilter = TransientFilterParams()
    converter: RangeConverterParams | None = None
    converter_b: RangeConverterParams | None = None
    adc: tuple = LOOP_ADCS
    frame_windows: tuple = DEFAULT_WINDOWS
    front_end: FrontEnd = FrameFrontEndParams()
    demod: Demodulator = OversamplingAveraging()
    post_filter: PostFilter = NoPostFilter()
    full_scale_ratio: float = FrameSpec.r_max
    noise: NoiseParams = NoiseParams()
    monitors: MonitorParams | None = None
    fault: FaultParams | None = None
    bias_network: BiasParams | None = None
    injection: InjectionParams | None = None
    dummy_channel_v: float = 0.0
    firmware_carrier_hz: float | None = None
    firmware_offset_code: float | None = None

    def __post_init__(self):
        for name, kinds in (("lvdt", LvdtParams), ("noise", NoiseParams)):
            check_instance(name, getattr(self, name), kinds)
        for name, kinds in (("converter", RangeConverterParams),
                            ("converter_b", RangeConverterParams), ("monitors", MonitorParams),
                            ("fault", FaultParams), ("bias_network", BiasParams),
                            ("injection", InjectionParams)):
            check_instance(name, getattr(self, name), kinds, allow_none=True)
        TRANSIENT_FILTERS.of(self.transient_filter)
        FRONT_ENDS.of(self.front_end)
        DEMODULATORS.of(self.demod)
        POST_FILTERS.of(self.post_filter)
        if not (isinstance(self.adc, tuple) and len(self.adc) == 2
                and all(isinstance(a, AdcParams) for a in self.adc)):
            raise ParameterError("adc", self.adc, "is invalid: must be a tuple of the two "
                                 "converters' AdcParams (A, B)")
        check_positive("full_scale_ratio", self.full_scale_ratio)
        check_range("dummy_channel_v", self.dummy_channel_v, -1e3, 1e3, "V")
        if self.firmware_carrier_hz is not None:
            check_positive("firmware_carrier_hz", self.firmware_carrier_hz, "Hz")
        if self.firmware_offset_code is not None:
            check_range("firmware_offset_code", self.firmware_offset_code, 0.0,
                        float(self.adc[0].max_code), "codes")
        check_acquisition(self)

    @property
    def range_converter(self) -> RangeConverterParams:
        """Channel A's converter, the design (``converter``, or the filter's own design)."""
        if self.converter is not None:
            return self.converter
        return self.transient_filter.default_converter()

    @property
    def range_converters(self) -> tuple:
        """(channel A's, channel B's) range converters."""
        a = self.range_converter
        return a, (a if self.converter_b is None else self.converter_b)

    @property
    def frame_period_s(self) -> float:
        return math.fsum(d for _, d in self.frame_windows)

    @property
    def schedule(self) -> AdcSchedule:
        """The ADC controller's schedule: the windows at the converters' clock."""
        return _schedule(self.frame_windows, 1.0 / self.adc[0].sample_rate_hz,
                         self.adc[0].channels)

    def frame_spec(self) -> FrameSpec:
        """What the demodulator and the monitors know of the frame."""
        from drake_lvdt.demod.whitened import ChainNoise

        carrier = self.firmware_carrier_hz
        offset = self.firmware_offset_code
        return FrameSpec(carrier_hz=self.lvdt.excitation_hz if carrier is None else carrier,
                         sample_rate_hz=self.adc[0].sample_rate_hz,
                         offset_code=digital_offset_code(self.range_converter, self.adc[0])
                         if offset is None else offset,
                         r_max=self.full_scale_ratio, stroke_in=self.lvdt.stroke_in,
                         full_scale_code=self.adc[0].max_code,
                         noise_model=ChainNoise.of(self))

    def resolved(self, name: str):
        """A field's value with None resolved to what it stands for (for paths into it)."""
        if name == "converter":
            return self.range_converter
        if name == "converter_b":
            return self.range_converters[1]
        return getattr(self, name)


@functools.lru_cache(maxsize=32)
def _schedule(windows, sample_period_s, channels):
    frame = math.fsum(d for _, d in windows)
    return AdcSchedule(windows=windows, frame_period_s=frame, sample_period_s=sample_period_s,
                       channels=channels)


#: The longest run [s] (an hour of flight) and the most logged samples per signal: the logs
#: are held in memory (about 72 kB per simulated second at the 1 ms log period), so a run
#: stays below about 0.3 GB; a longer campaign is many runs (the studies' runners).
MAX_DURATION_S = 3600.0
MAX_LOG_SAMPLES = 3.6e6


@dataclass(frozen=True)
class SimulationConfig:
    """``duration_s`` simulated seconds from rest; ``seed`` of every random stream (series
    noise, ADC internal noise); ``log_period_s`` of the logged signals; ``accuracy``: the
    error-controlled integrator's target (absolute, on the states in their units; converged,
    see ``loop``)."""

    duration_s: float = 2.0
    seed: int = 0
    log_period_s: float = 1e-3
    # RK3 target accuracy. Convergence study, 2 s ideal-sensor step against 1e-8 (max surface
    # difference / integrator steps): 1e-2 1.1e-3 deg / 1902, 1e-3 1.4e-4 / 1859,
    # 5e-4 6.8e-5 / 1943, 1e-4 7.4e-6 / 2109 (docs/performance.md).
    accuracy: float = 5e-4

    def __post_init__(self):
        check_range("duration_s", self.duration_s, 1e-6, MAX_DURATION_S, "s")
        check_int_at_least("seed", self.seed, 0)
        check_range("log_period_s", self.log_period_s, 1e-6, 1.0, "s")
        check_range("accuracy", self.accuracy, 1e-12, 1e-1)
        samples = self.duration_s / self.log_period_s
        if samples > MAX_LOG_SAMPLES:
            raise ParameterError("duration_s", self.duration_s, f"is invalid with log_period_s "
                                 f"= {self.log_period_s:g} s: {samples:.3g} logged samples per "
                                 f"signal, more than {MAX_LOG_SAMPLES:.3g} (about 0.3 GB held "
                                 "in memory); shorten the run or raise log_period_s", "s")


@dataclass(frozen=True)
class LoopConfig:
    """Everything one closed-loop run needs. Defaults: the dissertation's 30 deg step through
    the acquisition chain with Oversampling/Averaging, no injected noise (Table 4.5)."""

    acquisition: AcquisitionConfig | None = AcquisitionConfig()
    actuator: ActuatorParams = ActuatorParams()
    first_stage: FirstStage = ExactFirstStage()
    controller: Controller = PidParams()
    command: Command = StepCommand()
    simulation: SimulationConfig = SimulationConfig()
    redundancy: RedundancyConfig = RedundancyConfig()      # default: simplex

    def __post_init__(self):
        check_instance("acquisition", self.acquisition, AcquisitionConfig, allow_none=True)
        check_instance("actuator", self.actuator, ActuatorParams)
        check_instance("simulation", self.simulation, SimulationConfig)
        check_instance("redundancy", self.redundancy, RedundancyConfig)
        FIRST_STAGES.of(self.first_stage)
        CONTROLLERS.of(self.controller)
        COMMANDS.of(self.command)
        check_loop(self)
        check_redundancy(self)

    @property
    def sensor(self) -> str:
        """``"ideal"`` or ``"acquisition"``."""
        return "ideal" if self.acquisition is None else "acquisition"

    @property
    def control_period_s(self) -> float:
        return self.controller.period_s

    def describe(self) -> str:
        """One line naming the sensor, demodulator, noise, controller and seed (plot titles)."""
        ctl = self.controller.label
        condition = self.actuator.condition
        seed = f"{name_of(condition) or f'{condition.q_pa:.0f} Pa'}, seed {self.simulation.seed}"
        if self.acquisition is None:
            return f"ideal sensor, {ctl}, {seed}"
        acq = self.acquisition
        dec = acq.demod.decimation
        return (f"{acq.demod.label}{f' 1/{dec}' if dec != 1 else ''}, noise "
                f"{acq.noise.rms_v:.3g} Vrms, {ctl}, {seed}")

    def resolved(self, name: str):
        if name == "acquisition" and self.acquisition is None:
            return AcquisitionConfig()
        return getattr(self, name)


# --- paths ------------------------------------------------------------------------------------

#: Fields that hold a variant, by (class, field name).
VARIANT_FIELDS = {
    (AcquisitionConfig, "transient_filter"): TRANSIENT_FILTERS,
    (AcquisitionConfig, "front_end"): FRONT_ENDS,
    (AcquisitionConfig, "demod"): DEMODULATORS,
    (AcquisitionConfig, "post_filter"): POST_FILTERS,
    (LoopConfig, "first_stage"): FIRST_STAGES,
    (LoopConfig, "controller"): CONTROLLERS,
    (LoopConfig, "command"): COMMANDS,
    **REDUNDANCY_VARIANT_FIELDS,
}
#: Fields that also take a preset's name: (class, field name) -> {name: value}.
PRESET_FIELDS = {
    (ActuatorParams, "condition"): CONDITIONS,
}
#: Words that switch an optional part off (``acquisition=none`` is the ideal sensor).
NONE_WORDS = ("none", "off")
#: Optional parts that a path into them starts from other parts, not from defaults.
COPIED_FROM = {(AcquisitionConfig, "converter_b"): lambda acq: acq.range_converter}


@functools.lru_cache(maxsize=None)
def _hints(cls) -> dict:
    return typing.get_type_hints(cls)


def _union_args(cls, name) -> tuple:
    hint = _hints(cls).get(name)
    return typing.get_args(hint) if isinstance(hint, types.UnionType) else (hint,)


def _optional(cls, name) -> bool:
    return type(None) in _union_args(cls, name)


def _field_class(cls, name, data):
    """The dataclass a field holds: a variant's (by the ``name`` in ``data``), or the one in
    its annotation, or the type of its default."""
    registry = VARIANT_FIELDS.get((cls, name))
    if registry is not None:
        return registry[data["name"]] if isinstance(data, dict) and "name" in data \
            else None
    for arg in _union_args(cls, name):
        if dataclasses.is_dataclass(arg):
            return arg
    default = _default(cls, name)
    if dataclasses.is_dataclass(default):
        return type(default)
    return None


def _default(cls, name):
    f = cls.__dataclass_fields__[name]
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return None


def to_dict(obj) -> dict:
    """The tree as plain data: a variant's table starts with ``name``; None is ``"none"``."""
    out = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        registry = VARIANT_FIELDS.get((type(obj), f.name))
        if value is None:
            out[f.name] = "none"
        elif registry is not None:
            out[f.name] = {"name": registry.name_of(value), **to_dict(value)}
        elif dataclasses.is_dataclass(value):
            out[f.name] = to_dict(value)
        elif isinstance(value, tuple) and value and dataclasses.is_dataclass(value[0]):
            out[f.name] = [to_dict(v) for v in value]
        elif isinstance(value, tuple):
            out[f.name] = _as_lists(value)
        else:
            out[f.name] = value
    return out


def _as_lists(value):
    return [_as_lists(v) if isinstance(v, tuple) else v for v in value]


def get_path(cfg, path: str):
    """The value at ``path`` (dotted; an index selects one of the two ADCs; a part that is
    None for a derived design, such as ``acquisition.converter``, reads as that design)."""
    obj = cfg
    parts = path.split(".")
    for i, part in enumerate(parts):
        here = ".".join(parts[:i + 1])
        if isinstance(obj, tuple) and part.isdigit() and int(part) < len(obj):
            obj = obj[int(part)]
        elif dataclasses.is_dataclass(obj) and part in obj.__dataclass_fields__:
            # a part left None for a derived design (the converter) is read as that design
            obj = obj.resolved(part) if hasattr(obj, "resolved") else getattr(obj, part)
        else:
            raise ParameterError(here, None, "is not a parameter" + _choices(obj))
    return obj


def _choices(obj) -> str:
    if dataclasses.is_dataclass(obj):
        return ": choose one of " + ", ".join(f.name for f in dataclasses.fields(obj))
    return ""


def update(cfg, assignments):
    """A copy of ``cfg`` with each (path, value) of ``assignments`` (a mapping or pairs)
    applied in order, then built and checked once (so parameters that must agree can be
    changed together). Values may be Python values or command-line text. Raises
    ``ParameterError`` naming the path."""
    items = list(assignments.items() if hasattr(assignments, "items") else assignments)
    data = to_dict(cfg)
    for path, value in items:
        parts = path.split(".") if isinstance(path, str) else []
        if not parts or any(not p for p in parts):
            raise ParameterError("path", path, "is invalid: give a dotted path, e.g. "
                                 "acquisition.lvdt.excitation_hz")
        _set(data, type(cfg), parts, value, "")
    return build(type(cfg), data)


def configure(base=None, **paths):
    """``base`` (default ``LoopConfig()``) with parameters given as keyword arguments, ``__``
    standing for the dots of a path: ``configure(acquisition__noise__rms_v=0.238)``."""
    return update(LoopConfig() if base is None else base,
                  {k.replace("__", "."): v for k, v in paths.items()})


def replace_path(cfg, path: str, value):
    """``update`` with one assignment."""
    return update(cfg, [(path, value)])


def _set(data: dict, cls, parts, value, prefix) -> None:
    name, rest = parts[0], parts[1:]
    here = f"{prefix}.{name}" if prefix else name
    if name not in cls.__dataclass_fields__:
        if name == "name" and not rest and prefix and data.get("name") is not None:
            raise ParameterError(here, value, f"is not a parameter: a variant is chosen by "
                                 f"its group's path, e.g. --set {prefix}={value} (the "
                                 f"'name' key is how --dump-config writes the choice)", None)
        raise ParameterError(here, value, "is not a parameter: choose one of "
                             + ", ".join(cls.__dataclass_fields__), None)
    registry = VARIANT_FIELDS.get((cls, name))
    if not rest:
        if isinstance(value, str) and value.lower() in NONE_WORDS and _optional(cls, name):
            data[name] = "none"
        elif registry is not None:
            variant = _variant(registry, value, here)
            data[name] = {"name": registry.name_of(variant), **to_dict(variant)}
        elif isinstance(value, str) and (cls, name) in PRESET_FIELDS:
            data[name] = to_dict(_preset(PRESET_FIELDS[(cls, name)], value, here))
        elif dataclasses.is_dataclass(value):
            data[name] = to_dict(value)
        else:
            if isinstance(value, str) and isinstance(data.get(name), list):
                value = parse_literal(value)         # an array from the command line
            if isinstance(data.get(name), (dict, list)) and not isinstance(value, (list, tuple)):
                raise ParameterError(here, value, "is a group of parameters: set one of them")
            data[name] = value
        return
    child = data.get(name)
    if child == "none" and (cls, name) in COPIED_FROM:      # starts as its twin's parts
        child = data[name] = to_dict(COPIED_FROM[(cls, name)](build(cls, data)))
    elif child == "none":                    # an optional part switched on by a path into it
        kind = _field_class(cls, name, None)
        if kind is None:
            raise ParameterError(here, None, "is not a group of parameters")
        child = data[name] = to_dict(kind())
    if isinstance(child, list) and child and isinstance(child[0], dict):
        kind = type(_default(cls, name)[0])
        if rest[0].isdigit():
            k = int(rest[0])
            if k >= len(child) or not rest[1:]:
                raise ParameterError(f"{here}.{rest[0]}", value,
                                     f"is invalid: give an index below {len(child)} and a "
                                     "parameter")
            _set(child[k], kind, rest[1:], value, f"{here}.{k}")
        else:                                 # no index: every element
            for k, element in enumerate(child):
                _set(element, kind, rest, value, f"{here}.{k}")
        return
    if not isinstance(child, dict):
        raise ParameterError(here, child, "is not a group of parameters")
    kind = _field_class(cls, name, child)
    _set(child, kind, rest, value, here)


def _preset(presets: dict, value: str, here):
    try:
        return presets[value]
    except KeyError:
        raise ParameterError(here, value, "is unknown: choose one of "
                             + ", ".join(map(repr, presets))) from None


def _variant(registry: Registry, value, here):
    if isinstance(value, str):
        try:
            return registry.default(value)
        except ParameterError as err:
            raise ParameterError(here, value, err.rule) from None
    try:
        registry.of(value)
    except ParameterError as err:
        raise ParameterError(here, type(value).__name__, err.rule) from None
    return value


def build(cls, data: dict, prefix: str = ""):
    """The dataclass ``cls`` from plain data (the layout of :func:`to_dict`; fields left out
    take their defaults), each part validated as it is built."""
    if not isinstance(data, dict):
        raise ParameterError(prefix or cls.__name__, data, "is invalid: must be a table")
    unknown = [k for k in data if k not in cls.__dataclass_fields__ and k != "name"]
    if unknown:
        here = f"{prefix}.{unknown[0]}" if prefix else unknown[0]
        raise ParameterError(here, data[unknown[0]], "is not a parameter: choose one of "
                             + ", ".join(cls.__dataclass_fields__))
    kwargs = {}
    for name in cls.__dataclass_fields__:
        if name not in data:
            continue
        kwargs[name] = _value(cls, name, data[name], f"{prefix}.{name}" if prefix else name)
    try:
        return cls(**kwargs)
    except ParameterError as err:
        raise err.within(prefix) from None
    except TypeError as err:
        raise ParameterError(prefix or cls.__name__, data, f"is invalid: {err}") from None


def _value(cls, name, raw, here):
    if isinstance(raw, str) and raw.lower() in NONE_WORDS and _optional(cls, name):
        return None
    registry = VARIANT_FIELDS.get((cls, name))
    if registry is not None:
        if not (isinstance(raw, dict) and "name" in raw):
            raise ParameterError(here, raw, "is invalid: a variant needs its name, one of "
                                 + ", ".join(map(repr, registry.names())))
        entry = _variant(registry, raw["name"], here)
        return build(type(entry), {k: v for k, v in raw.items() if k != "name"}, here)
    default = _default(cls, name)
    if isinstance(raw, dict):
        kind = _field_class(cls, name, raw)
        if kind is None:
            raise ParameterError(here, raw, "is not a group of parameters")
        return build(kind, raw, here)
    if isinstance(raw, list) and raw and isinstance(raw[0], dict):
        kind = type(default[0]) if isinstance(default, tuple) and default else None
        if kind is None:
            raise ParameterError(here, raw, "is not a list of parameter groups")
        return tuple(build(kind, element, f"{here}.{k}") for k, element in enumerate(raw))
    return _coerce_scalar(cls, name, raw, default, here)


def _coerce_scalar(cls, name, raw, default, here):
    args = _union_args(cls, name)
    if isinstance(raw, str) and str not in args:
        raw = parse_literal(raw)
    if float in args and is_number(raw):
        return float(raw)
    if int in args and float not in args and isinstance(raw, float):
        if raw.is_integer():
            raise ParameterError(here, raw, "is invalid: must be an integer (write it "
                                 "without a decimal point)")
        raise ParameterError(here, raw, "is invalid: must be an integer")
    if isinstance(default, tuple) or tuple in args or any(
            typing.get_origin(a) is tuple for a in args):
        if isinstance(raw, list):
            return _as_tuple(raw)
    return raw


def _as_tuple(value):
    if isinstance(value, (list, tuple)):
        return tuple(_as_tuple(v) for v in value)
    return value


def parse_literal(text: str):
    """A command-line value: a TOML literal (number, boolean, quoted string, array), else the
    text itself."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def from_dict(data: dict, base=None):
    """A LoopConfig from plain data in the layout of :func:`to_dict` (any part of it: what is
    left out keeps ``base``'s value, default ``LoopConfig()``)."""
    base = LoopConfig() if base is None else base
    return update(base, _flatten(data, ""))


def _flatten(data, prefix):
    items = []
    keys = sorted(data, key=lambda k: k != "name")     # a variant's name first
    for key in keys:
        value = data[key]
        path = f"{prefix}.{key}" if prefix else key
        if key == "name" and prefix:
            items.append((prefix, value))
        elif isinstance(value, dict):
            items += _flatten(value, path)
        elif isinstance(value, list) and value and isinstance(value[0], dict):
            for k, element in enumerate(value):
                items += _flatten(element, f"{path}.{k}")
        else:
            items.append((path, value))
    return items


def load_toml(text: str, base=None, source: str | None = None):
    """A LoopConfig from TOML text (what :func:`dump_toml` writes, or any part of it);
    ``source``, the file it came from, is named in every error (with the line of the key
    where it can be found)."""
    option = "--config" if source else "config"
    if text.startswith("\ufeff"):
        text = text[1:]                   # a byte-order mark, as Windows editors write
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        hint = ""
        try:
            json.loads(text)
            hint = " (the file is JSON: --config takes TOML, as --dump-config writes it)"
        except ValueError:
            pass
        raise ParameterError(option, source or "TOML", f"is not valid TOML: {err}{hint}",
                             None) from None
    try:
        return from_dict(data, base)
    except ParameterError as err:
        if not source:
            raise
        line = _toml_line(text, err.name)
        where = f"{source}:{line}" if line else source
        raise ParameterError(f"--config {where}: {err.name}", err.value, err.rule,
                             err.unit or None) from None


def _toml_line(text: str, path: str) -> int | None:
    """The line of ``path``'s key in TOML ``text`` (a table header and a key), if there is
    exactly one."""
    table, found = "", []
    for k, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if line.startswith("["):
            table = line.strip("[] ")
            continue
        key = line.partition("=")[0].strip()
        if key and "=" in line and ".".join(filter(None, (table, key))) == path:
            found.append(k)
    return found[0] if len(found) == 1 else None


def dump_toml(cfg) -> str:
    """The whole tree as TOML (read back by :func:`load_toml` to an equal configuration)."""
    lines = []
    _emit(to_dict(cfg), [], lines)
    return "\n".join(lines).strip() + "\n"


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise ParameterError("config value", v, "has no TOML form")


def _emit(table: dict, path: list, lines: list) -> None:
    def is_table_list(v):
        return isinstance(v, list) and v and isinstance(v[0], dict)

    scalars = {k: v for k, v in table.items() if not isinstance(v, dict) and not is_table_list(v)}
    if path:
        lines.append(f"\n[{'.'.join(path)}]")
    for k, v in scalars.items():
        lines.append(f"{k} = {_toml_value(v)}")
    for k, v in table.items():
        if isinstance(v, dict):
            _emit(v, path + [k], lines)
    for k, v in table.items():
        if is_table_list(v):
            for element in v:
                lines.append(f"\n[[{'.'.join(path + [k])}]]")
                for kk, vv in element.items():
                    if not isinstance(vv, dict):
                        lines.append(f"{kk} = {_toml_value(vv)}")
                for kk, vv in element.items():
                    if isinstance(vv, dict):
                        _emit(vv, path + [k, kk], lines)


def ideal_sensor(cfg: LoopConfig | None = None) -> LoopConfig:
    """``cfg`` (default LoopConfig()) with the ideal sensor."""
    return dataclasses.replace(LoopConfig() if cfg is None else cfg, acquisition=None)


def changed_fields(params) -> dict:
    """{field: value} of a variant's parameters that differ from its own defaults."""
    default = type(params)()
    return {f.name: getattr(params, f.name) for f in dataclasses.fields(params)
            if getattr(params, f.name) != getattr(default, f.name)}


def each_demodulator(acq: AcquisitionConfig, names=None) -> list:
    """The demodulators of a study that compares them (``names``, default every registered
    one), each started from the configuration: the configured demodulator as it is, every
    other with the fields the configuration changed from its demodulator's defaults, where
    it has them (``--set acquisition.demod.decimation=4`` decimates every digital one)."""
    demod = acq.demod
    changed = changed_fields(demod)
    out = []
    for name in DEMODULATORS.names() if names is None else names:
        params = DEMODULATORS.default(name)
        if type(params) is type(demod):
            out.append(demod)
            continue
        own = {k: v for k, v in changed.items() if k in params.__dataclass_fields__}
        try:
            out.append(dataclasses.replace(params, **own))
        except ParameterError as err:
            raise err.within(f"acquisition.demod ({name})") from None
    return out
