"""One configuration tree for a closed-loop run and the rules that tie its parts.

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

The dotted paths into the tree and its TOML form (``--set``, ``--config``,
``--dump-config``) are the file layer, :mod:`drake_lvdt.config_io`.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

from drake_lvdt.actuator.aero import name_of
from drake_lvdt.actuator.first_stage import FIRST_STAGES, FirstStage
from drake_lvdt.actuator.first_stage.exact import ExactFirstStage
from drake_lvdt.actuator.params import ActuatorParams
from drake_lvdt.adc.adc_controller import DEFAULT_WINDOWS, AdcSchedule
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
from drake_lvdt.frontends.frame_front_end import FrameFrontEndParams
from drake_lvdt.redundancy.redundancy_config import RedundancyConfig, check_redundancy
from drake_lvdt.sensor import TRANSIENT_FILTERS, TransientFilter
from drake_lvdt.sensor.faults import FaultParams
from drake_lvdt.sensor.lightning import BiasParams, InjectionParams
from drake_lvdt.sensor.lvdt import LvdtParams
from drake_lvdt.sensor.noise import NoiseParams
from drake_lvdt.sensor.range_converter import RangeConverterParams, digital_offset_code
from drake_lvdt.sensor.transient_filter import TransientFilterParams
from drake_lvdt.validation import (ParameterError, check_instance, check_int_at_least,
                                   check_positive, check_range)

#: The loop's events share a 1 us time base (see ``loop``).
TIME_BASE_S = 1e-6

#: The two converters: the loop's default is Table 4.5's conditions, gain and offset errors
#: zero (calibrated out), the ADC's internal noise and INL on; one INL table per device.
LOOP_ADCS = (AdcParams(gain_error_lsb=0.0, offset_error_lsb=0.0, inl_seed=2017),
             AdcParams(gain_error_lsb=0.0, offset_error_lsb=0.0, inl_seed=2018))


# --- cross-field rules ------------------------------------------------------------------------

def check_acquisition(acq: AcquisitionConfig) -> None:
    """The rules between the acquisition chain's parts (raises ``ParameterError``).

    Parameters
    ----------
    acq : AcquisitionConfig
        The acquisition chain whose parts are checked together.
    """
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
    """The rules between the loop's parts (raises ``ParameterError``).

    Parameters
    ----------
    cfg : LoopConfig
        The loop configuration whose parts are checked together.
    """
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

    Parameters
    ----------
    lvdt : LvdtParams
        The LVDT: its excitation (the carrier) and its half stroke (eq. 4.9's S_max).
    transient_filter : TransientFilter
        The lightning transient filter, a variant of ``TRANSIENT_FILTERS``.
    converter : RangeConverterParams | None
        Channel A's range converter; None: the one designed for the filter's output.
    converter_b : RangeConverterParams | None
        Channel B's range converter; None: channel A's.
    adc : tuple of AdcParams
        The two converters (A, B), which share one clock, mux, resolution and input range.
    frame_windows : tuple of (int, float)
        The ADC schedule, ((channel, duration_s), ...): each channel one of the converters', each
        duration > 0 s, their sum the frame period; channel 0's window holds at least
        ``MIN_WINDOW_SAMPLES`` (3) samples.
    front_end : FrontEnd
        The analog front end's formulation, a variant of ``FRONT_ENDS`` that models every option
        set here.
    demod : Demodulator
        The demodulator, a variant of ``DEMODULATORS``.
    post_filter : PostFilter
        The filter after the demodulator, a variant of ``POST_FILTERS`` (``NoPostFilter``: none).
    full_scale_ratio : float
        Eq. 4.9's r_max, > 0.
    noise : NoiseParams
        The noise injected into the chain; its ``rms_v`` at most ``lvdt.excitation_rms_v``.
    monitors : MonitorParams | None
        The channel monitors' thresholds and policy; None: no monitors.
    fault : FaultParams | None
        A wiring fault; None: none.
    bias_network : BiasParams | None
        The open-wire bias network at each pin; None: none.
    injection : InjectionParams | None
        A lightning pin injection (needs a filter with clamps, and no ``fault``); None: none.
    dummy_channel_v : float
        The level of the schedule's dummy channels, V, -1000..1000.
    firmware_carrier_hz : float | None
        The carrier the demodulator was built for, > 0; None: ``lvdt.excitation_hz``.
    firmware_offset_code : float | None
        Eq. 4.8's offset the demodulator was built with, codes, 0 .. the ADC's largest code; None:
        this converter's own.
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
        """A field's value with None resolved to what it stands for (for paths into it).

        Parameters
        ----------
        name : str
            A field's name.
        """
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
    see ``loop``).

    Parameters
    ----------
    duration_s : float
        Simulated time from rest, 1e-6 .. 3600 s (``MAX_DURATION_S``), with at most
        ``MAX_LOG_SAMPLES`` logged samples per signal.
    seed : int
        The seed of every random stream (series noise, ADC internal noise), >= 0.
    log_period_s : float
        The period of the logged signals, 1e-6 .. 1 s.
    accuracy : float
        The error-controlled integrator's target (absolute, on the states in their units),
        1e-12..0.1.
    """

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
    the acquisition chain with Oversampling/Averaging, no injected noise (Table 4.5).

    Parameters
    ----------
    acquisition : AcquisitionConfig | None
        The sensor's acquisition chain; None: the ideal sensor (the true rod position).
    actuator : ActuatorParams
        The servo-actuator, with its kinematics and flight condition; ``current_limit_ma`` > 0.
    first_stage : FirstStage
        The EHSV first stage's formulation, a variant of ``FIRST_STAGES``.
    controller : Controller
        The position controller, a variant of ``CONTROLLERS``; its period a whole number of
        microseconds, equal to the ADC frame's.
    command : Command
        The surface command profile, a variant of ``COMMANDS``: it starts before
        ``simulation.duration_s``, and a frequency is below the controller's Nyquist frequency.
    simulation : SimulationConfig
        Duration, seed, log period and integrator accuracy.
    redundancy : RedundancyConfig
        The acquisition channels on the rod and their consolidation (the default: one channel, the
        simplex loop).
    """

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
        """A field's value, the ideal sensor's None ``acquisition`` read as the default chain (for
        paths into it).

        Parameters
        ----------
        name : str
            A field's name.
        """
        if name == "acquisition" and self.acquisition is None:
            return AcquisitionConfig()
        return getattr(self, name)


def ideal_sensor(cfg: LoopConfig | None = None) -> LoopConfig:
    """``cfg`` (default LoopConfig()) with the ideal sensor.

    Parameters
    ----------
    cfg : LoopConfig | None
        The configuration; None: ``LoopConfig()``.
    """
    return dataclasses.replace(LoopConfig() if cfg is None else cfg, acquisition=None)


def changed_fields(params) -> dict:
    """{field: value} of a variant's parameters that differ from its own defaults.

    Parameters
    ----------
    params : dataclass
        A variant's parameters (its class builds its defaults without arguments).
    """
    default = type(params)()
    return {f.name: getattr(params, f.name) for f in dataclasses.fields(params)
            if getattr(params, f.name) != getattr(default, f.name)}


def each_demodulator(acq: AcquisitionConfig, names=None) -> list:
    """The demodulators of a study that compares them (``names``, default every registered
    one), each started from the configuration: the configured demodulator as it is, every
    other with the fields the configuration changed from its demodulator's defaults, where
    it has them (``--set acquisition.demod.decimation=4`` decimates every digital one).

    Parameters
    ----------
    acq : AcquisitionConfig
        The configuration whose demodulator, and the fields it changed, start the others.
    names : sequence of str or None
        Registered names of the demodulators, in order; None: every registered one.
    """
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
