"""Redundant position sensing as configuration (``LoopConfig.redundancy``).

    RedundancyConfig
      channels        1 (simplex: the loop as without redundancy), 2 (duplex), 3 (triplex)
      sensor*         separate_sensors (one LVDT per channel) | dual_winding (one LVDT, one
                      core, a winding set per channel)
      excitation*     separate (each channel its own oscillator) | shared (one source: its
                      fault, ``SharedExcitation.fault``, reaches every channel)
      lane_2, lane_3  LaneConfig: what channels 2 and 3 have of their own (channel 1 is
                      ``LoopConfig.acquisition``): demodulator, wiring fault, lightning
                      injection, parts (a tolerance draw)
      monitor         CrossChannelParams: the cross-channel threshold (None: the derived
                      table, ``redundancy.thresholds``), confirmation, fade, hold
      flight_phase    "auto" (ground below GROUND_AIRSPEED_M_S, else flight) | ground | flight
      rigging         ((offset_in, gain) per channel) or (): each channel's rigging
                      calibration, x -> (x - offset) / gain (``rigging_of``)
      core_fault      CoreFaultParams or None: a channel's core stops following the rod
      ground_shift    GroundShiftParams or None: a DC shift in series with every secondary
      arbiter         ArbiterParams or None: the model-based arbiter of a disagreement
                      between two channels (``redundancy.arbiter``); None: no verdict

(* a variant, see ``registry``.)

Every channel is the chain of ``acquisition.make_acquisition_chain``: its own LVDT, filter,
range converters, ADC pair (channel k's INL tables are ``inl_seed + 2 (k - 1)``), demodulator,
monitors (channel 1's parameters), noise and ADC streams (:func:`channel_seed`), tolerance
parts and faults. The common-mode paths are modelled by what the channels share: a shared
excitation's parts (its tolerance rows) and its fault, a dual-winding LVDT's core (its
rigging rows, ``coupling_*``, and a core fault), the ground (``ground_shift``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from drake_lvdt.demod import DEMODULATORS, Demodulator
from drake_lvdt.redundancy.arbiter import ArbiterParams
from drake_lvdt.registry import Registry, Variant
from drake_lvdt.sensor.faults import CoreFaultParams, FaultParams, GroundShiftParams
from drake_lvdt.sensor.lightning import InjectionParams
from drake_lvdt.validation import (ParameterError, check_choice, check_instance,
                                   check_int_at_least, check_positive, check_range)

CHANNEL_COUNTS = (1, 2, 3)
ARCHITECTURE_NAMES = {1: "simplex", 2: "duplex", 3: "triplex"}
PHASES = ("auto", "ground", "flight")
#: Weight on wheels is not modelled: the phase follows the airspeed of the flight condition,
#: ground below 40 m/s (78 kt: the taxi condition is ground, approach at 70 m/s is flight),
#: under the rotation speed of transport aircraft (about 120-160 kt).
GROUND_AIRSPEED_M_S = 40.0
#: The seed stream of the channels' seeds (``channel_seed``): above the model's own streams
#: (20: series noise, 10 + k: converter k).
CHANNEL_STREAM = 30

SENSOR_ARRANGEMENTS = Registry("sensor arrangement",
                               modules=("drake_lvdt.redundancy.redundancy_config",))
EXCITATIONS = Registry("excitation", modules=("drake_lvdt.redundancy.redundancy_config",))
#: Tolerance rows common to the channels (``tolerance/tolerances.csv`` paths).
EXCITATION_ROWS = ("acquisition.lvdt.excitation_rms_v", "acquisition.lvdt.excitation_hz")
CORE_ROWS = ("acquisition.lvdt.coupling_min", "acquisition.lvdt.coupling_max")


@dataclass(frozen=True)
class SensorArrangement(Variant, registry=SENSOR_ARRANGEMENTS,
                        requires=("common_rows", "shared_core")):
    """How the channels' LVDTs are built: ``common_rows``, the tolerance rows the channels
    share; ``shared_core``, whether a core fault reaches every channel."""


@dataclass(frozen=True)
class Excitation(Variant, registry=EXCITATIONS, requires=("common_rows",)):
    """How the channels are excited: ``common_rows``, the tolerance rows they share."""


@dataclass(frozen=True)
class SeparateSensors(SensorArrangement, name="separate_sensors", label="separate LVDTs",
                      doc="one LVDT per channel"):
    """One LVDT per channel, each on its own core and rigged on its own."""

    common_rows, shared_core = (), False


@dataclass(frozen=True)
class DualWindingLvdt(SensorArrangement, name="dual_winding",
                      label="dual-winding LVDT (one core)",
                      doc="one core, a winding set per channel"):
    """One LVDT body and core with a primary and a secondary pair per channel: the rigging
    (the coupling's gradient) and the core are common to the channels."""

    common_rows, shared_core = CORE_ROWS, True


@dataclass(frozen=True)
class SeparateExcitation(Excitation, name="separate", label="separate excitation",
                         doc="each channel its own oscillator"):
    """Each channel's own oscillator and driver: an excitation fault is the channel's own
    (its ``fault`` with channel ``"excitation"``)."""

    common_rows = ()


@dataclass(frozen=True)
class SharedExcitation(Excitation, name="shared", label="shared excitation",
                       doc="one oscillator for every channel"):
    """One oscillator and driver for every channel: its parts are common, and ``fault`` (a
    ``FaultParams`` on the ``"excitation"`` wire, upstream of the split) reaches every
    channel.

    Parameters
    ----------
    fault : FaultParams | None
        The shared source's fault (on the ``"excitation"`` wire); None: none.
    """

    fault: FaultParams | None = None

    common_rows = EXCITATION_ROWS

    def __post_init__(self):
        check_instance("fault", self.fault, FaultParams, allow_none=True)
        if self.fault is not None and self.fault.channel != "excitation":
            raise ParameterError("fault.channel", self.fault.channel,
                                 "is invalid: the shared excitation's fault is on the "
                                 "'excitation' wire (a channel's own wires are its own fault)")


@dataclass(frozen=True)
class LaneConfig:
    """What channel 2 or 3 has of its own; the rest is channel 1's design
    (``LoopConfig.acquisition`` without its fault and injection, with the channel's own ADC
    INL tables). ``demod`` None: channel 1's demodulator; ``fault``, ``injection``: the
    channel's wiring fault and lightning injection; ``parts``: ((path, value), ...) of the
    channel's own parts, paths into the acquisition tree (``lvdt.secondary_a_inductance_h``):
    a tolerance draw.

    Parameters
    ----------
    demod : Demodulator | None
        The channel's demodulator; None: channel 1's.
    fault : FaultParams | None
        The channel's wiring fault; None: none.
    injection : InjectionParams | None
        The channel's lightning injection; None: none.
    parts : tuple
        ((path, value), ...) of the channel's own parts, paths into the acquisition tree.
    """

    demod: Demodulator | None = None
    fault: FaultParams | None = None
    injection: InjectionParams | None = None
    parts: tuple = ()

    def __post_init__(self):
        if self.demod is not None:
            DEMODULATORS.of(self.demod)
        check_instance("fault", self.fault, FaultParams, allow_none=True)
        check_instance("injection", self.injection, InjectionParams, allow_none=True)
        if not (isinstance(self.parts, tuple) and all(
                isinstance(p, tuple) and len(p) == 2 and isinstance(p[0], str)
                for p in self.parts)):
            raise ParameterError("parts", self.parts,
                                 "is invalid: must be ((path, value), ...)")


@dataclass(frozen=True)
class CrossChannelParams:
    """The cross-channel monitor and the reconfiguration (``redundancy.cross_channel_monitor``).

    ``threshold_in``: the largest healthy disagreement between two channels [in]; None: the
    derived table for the channels' demodulators (``redundancy.thresholds``, written by
    ``drake-lvdt thresholds``). ``confirm_frames``: consecutive frames beyond it that confirm
    a disagreement (the derivation's false-alarm budget assumes this count). ``fade_s``: a
    reconfiguration's step in the consolidated position, if within the threshold, fades out
    linearly over this time. ``max_hold_frames``: frames the consolidated position may be
    held with no usable channel before the actuator is passivated (the channel monitors'
    ``hold_frames``). ``equalization_s``: the time constant of the channels' equalization
    (``monitor``; 0: none): long beside the confirmation (a fault's change is not absorbed
    in it: 4 frames of 2 ms are 0.8 % of 1 s) and short beside a held trim.
    ``pressure_threshold_psi``: the threshold of the duplicated load-pressure sensing.

    Parameters
    ----------
    threshold_in : float | None
        The largest healthy disagreement between two channels, > 0; None: the derived table's
        (``redundancy.thresholds``).
    confirm_frames : int
        Consecutive frames beyond the threshold that confirm a disagreement, >= 1.
    fade_s : float
        Fade-out time of a reconfiguration's step within the threshold, 0..10 s.
    max_hold_frames : int
        Frames the consolidated position may be held with no usable channel before passivation, >=
        0.
    equalization_s : float
        Time constant of the channels' equalization, 0..1e4 s (0: none).
    pressure_threshold_psi : float | None
        The threshold of the duplicated load-pressure sensing, > 0; None: 1 % of the supply
        pressure (``channels.add_redundant_pressure``).
    """

    threshold_in: float | None = None
    confirm_frames: int = 4
    fade_s: float = 0.1
    max_hold_frames: int = 5
    equalization_s: float = 1.0
    pressure_threshold_psi: float | None = None

    def __post_init__(self):
        if self.threshold_in is not None:
            check_positive("threshold_in", self.threshold_in, "in")
        check_int_at_least("confirm_frames", self.confirm_frames, 1)
        check_range("fade_s", self.fade_s, 0.0, 10.0, "s")
        check_int_at_least("max_hold_frames", self.max_hold_frames, 0)
        check_range("equalization_s", self.equalization_s, 0.0, 1e4, "s")
        if self.pressure_threshold_psi is not None:
            check_positive("pressure_threshold_psi", self.pressure_threshold_psi, "psi")


@dataclass(frozen=True)
class RedundancyConfig:
    """N acquisition channels on one rod (see the module docstring). The default is the
    simplex loop: one channel, nothing added to the diagram.

    Parameters
    ----------
    channels : int
        Number of channels: 1, 2 or 3.
    sensor : SensorArrangement
        How the channels' LVDTs are built (a ``SENSOR_ARRANGEMENTS`` variant).
    excitation : Excitation
        How the channels are excited (an ``EXCITATIONS`` variant).
    lane_2 : LaneConfig
        What channel 2 has of its own.
    lane_3 : LaneConfig
        What channel 3 has of its own.
    monitor : CrossChannelParams
        The cross-channel monitor and the reconfiguration.
    flight_phase : str
        ``"auto"`` (by the airspeed, ``GROUND_AIRSPEED_M_S``), ``"ground"`` or ``"flight"``.
    rigging : tuple
        () or one (offset_in, gain) per channel, offset -1..1 in, gain 0.5..2 (``rigging_of``).
    core_fault : CoreFaultParams | None
        A core fault on a channel 1 .. ``channels``; None: none.
    ground_shift : GroundShiftParams | None
        A DC ground shift in series with every secondary; None: none.
    arbiter : ArbiterParams | None
        The model-based arbiter (two or more channels); None: no verdict.
    """

    channels: int = 1
    sensor: SensorArrangement = SeparateSensors()
    excitation: Excitation = SeparateExcitation()
    lane_2: LaneConfig = LaneConfig()
    lane_3: LaneConfig = LaneConfig()
    monitor: CrossChannelParams = CrossChannelParams()
    flight_phase: str = "auto"
    rigging: tuple = ()
    core_fault: CoreFaultParams | None = None
    ground_shift: GroundShiftParams | None = None
    arbiter: ArbiterParams | None = None

    def __post_init__(self):
        check_choice("channels", self.channels, CHANNEL_COUNTS)
        SENSOR_ARRANGEMENTS.of(self.sensor)
        EXCITATIONS.of(self.excitation)
        for name in ("lane_2", "lane_3"):
            check_instance(name, getattr(self, name), LaneConfig)
        check_instance("monitor", self.monitor, CrossChannelParams)
        check_choice("flight_phase", self.flight_phase, PHASES)
        check_instance("core_fault", self.core_fault, CoreFaultParams, allow_none=True)
        check_instance("ground_shift", self.ground_shift, GroundShiftParams, allow_none=True)
        check_instance("arbiter", self.arbiter, ArbiterParams, allow_none=True)
        if self.arbiter is not None and self.channels < 2:
            raise ParameterError("arbiter", "ArbiterParams", "is invalid with one channel: "
                                 "it arbitrates between two (set channels to 2 or 3)")
        if self.rigging:
            if not (isinstance(self.rigging, tuple) and len(self.rigging) == self.channels
                    and all(isinstance(r, tuple) and len(r) == 2 for r in self.rigging)):
                raise ParameterError("rigging", self.rigging, f"is invalid: must be () or "
                                     f"{self.channels} pairs (offset_in, gain)")
            for k, (offset, gain) in enumerate(self.rigging):
                check_range(f"rigging.{k}.offset_in", offset, -1.0, 1.0, "in")
                check_range(f"rigging.{k}.gain", gain, 0.5, 2.0)
        if self.core_fault is not None and self.core_fault.channel > self.channels:
            raise ParameterError("core_fault.channel", self.core_fault.channel,
                                 f"is invalid: must be a channel 1 .. {self.channels}")

    @property
    def architecture(self) -> str:
        return ARCHITECTURE_NAMES[self.channels]

    @property
    def lanes(self) -> tuple:
        """The LaneConfigs of channels 2 .. N."""
        return (self.lane_2, self.lane_3)[:self.channels - 1]

    def is_simplex_loop(self) -> bool:
        """One channel and nothing added: the loop is built exactly as without redundancy."""
        return (self.channels == 1 and self.core_fault is None and self.ground_shift is None
                and not self.rigging and getattr(self.excitation, "fault", None) is None)


#: The variant fields of this tree, for ``config_io.VARIANT_FIELDS``.
VARIANT_FIELDS = {
    (RedundancyConfig, "sensor"): SENSOR_ARRANGEMENTS,
    (RedundancyConfig, "excitation"): EXCITATIONS,
    (LaneConfig, "demod"): DEMODULATORS,
}


# ------------------------------------------------------------------------------ channels

def rigging_of(measured_in, true_in) -> tuple:
    """(offset_in, gain) of a two-point rigging: a channel that reads ``measured_in`` [in]
    at the rod positions ``true_in`` (two of them, e.g. the ends of the command travel,
    measured at room temperature at installation) is corrected by
    x -> (x - offset) / gain, which reads them right.

    Parameters
    ----------
    measured_in : sequence of float
        The channel's two readings, in.
    true_in : sequence of float
        The two rod positions they were read at, in.
    """
    (m_lo, m_hi), (t_lo, t_hi) = measured_in, true_in
    gain = (m_hi - m_lo) / (t_hi - t_lo)
    return float(m_lo - gain * t_lo), float(gain)


def rigged(x, rigging: tuple):
    """``x`` [in] corrected by a rigging (offset_in, gain).

    Parameters
    ----------
    x : float or array_like
        The channel's reading, in.
    rigging : tuple
        (offset_in, gain) of the channel.
    """
    offset, gain = rigging
    return (np.asarray(x, dtype=float) - offset) / gain


def channel_seed(seed: int, channel: int) -> int:
    """The seed of channel ``channel``'s random streams: the run's seed for channel 1 (the
    simplex loop's numbers), else from ``SeedSequence([seed, CHANNEL_STREAM, channel])``.

    Parameters
    ----------
    seed : int
        The run's seed.
    channel : int
        The channel, >= 1.
    """
    check_int_at_least("channel", channel, 1)
    if channel == 1:
        return int(seed)
    words = np.random.SeedSequence([int(seed), CHANNEL_STREAM, int(channel)]).generate_state(1)
    return int(words[0] & 0x7FFFFFFF)


def own_adcs(adc: tuple, channel: int) -> tuple:
    """The ADC pair of channel ``channel``: channel 1's with its own INL tables.

    Parameters
    ----------
    adc : tuple
        Channel 1's ADC pair (``AdcParams``).
    channel : int
        The channel (1: channel 1's tables).
    """
    return tuple(dataclasses.replace(a, inl_seed=a.inl_seed + 2 * (channel - 1)) for a in adc)


def _lane_acquisition(acq, lane: LaneConfig, channel: int, prefix: str):
    from drake_lvdt.config_io import update

    try:
        out = dataclasses.replace(acq, fault=None, injection=None,
                                  adc=own_adcs(acq.adc, channel))
        if lane.parts:
            out = update(out, list(lane.parts))
        changes = {k: getattr(lane, k) for k in ("demod", "fault", "injection")
                   if getattr(lane, k) is not None}
        return dataclasses.replace(out, **changes) if changes else out
    except ParameterError as err:
        raise err.within(prefix) from None


def channel_acquisitions(cfg) -> tuple:
    """The AcquisitionConfig of each channel of ``cfg`` (a LoopConfig): channel 1's is
    ``cfg.acquisition``; a shared excitation's fault is put on every channel.

    Parameters
    ----------
    cfg : LoopConfig
        The loop.
    """
    red = cfg.redundancy
    acq = cfg.acquisition
    out = [acq] + [_lane_acquisition(acq, lane, k, f"redundancy.lane_{k}")
                   for k, lane in enumerate(red.lanes, start=2)]
    shared = getattr(red.excitation, "fault", None)
    if shared is not None:
        for k, chain in enumerate(out, start=1):
            if chain.fault is not None or chain.injection is not None:
                where = "acquisition" if k == 1 else f"redundancy.lane_{k}"
                raise ParameterError(f"{where}.fault", type(chain.fault or
                                                            chain.injection).__name__,
                                     "is invalid together with the shared excitation's "
                                     "fault (redundancy.excitation.fault): a chain has one "
                                     "wiring fault or injection")
        out = [dataclasses.replace(chain, fault=shared) for chain in out]
    return tuple(out)


def flight_phase(cfg) -> str:
    """``"ground"`` or ``"flight"`` (``redundancy.flight_phase``; auto: by the airspeed).

    Parameters
    ----------
    cfg : LoopConfig
        The loop (its ``redundancy.flight_phase`` and flight condition).
    """
    phase = cfg.redundancy.flight_phase
    if phase != "auto":
        return phase
    return "ground" if cfg.actuator.condition.airspeed_m_s < GROUND_AIRSPEED_M_S else "flight"


def check_redundancy(cfg) -> None:
    """The rules between the redundancy tree and the rest of the loop (``config.check_loop``):
    a redundant loop needs the acquisition chain; every channel's chain must be valid; the
    cross-channel threshold must be given or derived for the channels' demodulators.

    Parameters
    ----------
    cfg : LoopConfig
        The loop.
    """
    red = cfg.redundancy
    if red.is_simplex_loop():
        return
    if cfg.acquisition is None:
        raise ParameterError("redundancy.channels", red.channels,
                             "is invalid with the ideal sensor (acquisition = none): the "
                             "channels are acquisition chains")
    chains = channel_acquisitions(cfg)
    if red.channels > 1 and red.monitor.threshold_in is None:
        from drake_lvdt.redundancy.thresholds import threshold_in
        threshold_in(chains)
