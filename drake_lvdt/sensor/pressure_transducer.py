"""The chamber-pressure transducers a pressure-feedback controller reads: one per chamber.

Each channel is, in order,

    P_i -> transducer (first order, ``bandwidth_hz``) -> anti-alias filter (analog
    Butterworth, ``anti_alias_order`` at ``anti_alias_hz``; none for an analog DPF) -> scale
    ``gain`` -> [analog output] -> sampled at the controller's sampling instant -> + noise ->
    ADC (``adc_bits`` over the output span) -> reading [psi]

The transducer maps 0..``range_psi`` onto 0.5..4.5 V of a 0..5 V ADC span (a ratiometric
bridge output), so the ADC reads -12.5 % to 112.5 % of the range; an open bridge reads the
0 V rail (``failure_reading_psi`` = -12.5 % of the range by default), outside the valid band.

Monitor (per sample, latched after ``monitor_persistence_samples`` failing samples in a row):
each reading within -2.5 % .. 102.5 % of the range (an electrical failure: open, short), and
the sum check |P1 + P2 - (Ps + Pr)| <= 0.5 (Ps - Pr): with a matched, critically centred valve
and an equal-area piston P1 + P2 stays near Ps + Pr (Merritt, "Hydraulic Control Systems",
1967, Sec. 5.2), so a channel stuck at zero or at the supply trips it. A failure inside both
bands (a channel stuck near mid-pressure) is not detected.

The analog part (``analog_model``) is what the sampled-data analysis puts before the sampler,
and what the Drake system integrates (``add_pressure_transducers``); the sampling, noise, ADC
and monitor (``sample_readings``, ``readings_valid``) run in the controller's update at its
sampling instant (``control.supervised``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.symbolic import if_then_else
from pydrake.systems.primitives import AffineSystem
from scipy.signal import butter, tf2ss

from drake_lvdt.numerics import lti
from drake_lvdt.numerics.streams import frame_normals
from drake_lvdt.validation import (ParameterError, check_int_at_least, check_nonnegative,
                                   check_positive, check_range)

#: The random stream of the transducers' noise (``numerics.streams``; 10 + k and 20 are the
#: ADCs' and the series noise's).
NOISE_STREAM = 30
#: Output span of the ADC as fractions of the range: 0..5 V for 0.5..4.5 V = 0..range.
SPAN = (-0.125, 1.125)
#: The monitor's valid band of each reading, as fractions of the range.
VALID_BAND = (-0.025, 1.025)


@dataclass(frozen=True)
class PressureTransducerParams:
    """Two chamber-pressure transducers, their anti-alias filters and their ADC channel.

    Parameters
    ----------
    range_psi : float
        Full range of each transducer, psi (gauge).
    bandwidth_hz : float
        Transducer's first-order bandwidth, Hz.
    anti_alias_hz : float | None
        Corner of the analog Butterworth anti-alias filter, Hz; None: no filter.
    anti_alias_order : int
        Order of the anti-alias filter, 1..4.
    noise_rms_psi : float
        White noise added to each sample, psi rms.
    adc_bits : int
        Resolution of the ADC over the output span, bits.
    gain : float
        Scale of the reading (a calibration error), 0.1..10.
    failure_time_s : float | None
        Time one channel fails, s; None: healthy.
    failure_channel : int
        The channel that fails: 1 (chamber 1) or 2 (chamber 2).
    failure_reading_psi : float
        What the failed channel reads, psi (within the ADC span).
    monitor_persistence_samples : int
        Failing samples in a row before the monitor latches.
    """

    # 0-5000 psi gauge for a 3000 psi system, room for pressure peaks (assumed).
    range_psi: float = 5000.0
    # First-order response of a thin-film / strain-gauge transducer (assumed: such sensors
    # are specified with responses in the kHz; no datasheet checked).
    bandwidth_hz: float = 2000.0
    # Analog Butterworth before the ADC; None: no filter (the transducer's own response).
    anti_alias_hz: float | None = 300.0
    anti_alias_order: int = 1
    noise_rms_psi: float = 5.0              # white, per sample (assumed)
    adc_bits: int = 12                      # as the position chain's converters
    gain: float = 1.0                       # scale of the reading (calibration error)
    # A failure of one channel from ``failure_time_s`` on (None: healthy): it then reads
    # ``failure_reading_psi`` (default an open bridge at the low rail).
    failure_time_s: float | None = None
    failure_channel: int = 1
    failure_reading_psi: float = -625.0
    monitor_persistence_samples: int = 3

    def __post_init__(self):
        check_positive("range_psi", self.range_psi, "psi")
        check_positive("bandwidth_hz", self.bandwidth_hz, "Hz")
        if self.anti_alias_hz is not None:
            check_positive("anti_alias_hz", self.anti_alias_hz, "Hz")
        check_int_at_least("anti_alias_order", self.anti_alias_order, 1)
        if self.anti_alias_order > 4:
            raise ParameterError("anti_alias_order", self.anti_alias_order,
                                 "is outside the valid range 1 to 4")
        check_nonnegative("noise_rms_psi", self.noise_rms_psi, "psi")
        check_int_at_least("adc_bits", self.adc_bits, 2)
        check_range("gain", self.gain, 0.1, 10.0)
        if self.failure_time_s is not None:
            check_nonnegative("failure_time_s", self.failure_time_s, "s")
        if self.failure_channel not in (1, 2):
            raise ParameterError("failure_channel", self.failure_channel,
                                 "is invalid: 1 (chamber 1) or 2 (chamber 2)")
        check_range("failure_reading_psi", self.failure_reading_psi,
                    SPAN[0] * self.range_psi, SPAN[1] * self.range_psi, "psi")
        check_int_at_least("monitor_persistence_samples", self.monitor_persistence_samples, 1)

    @property
    def lsb_psi(self) -> float:
        """One ADC code [psi]: the span over 2^bits - 1 codes (eq. 2.29's convention)."""
        return (SPAN[1] - SPAN[0]) * self.range_psi / (2 ** self.adc_bits - 1)


def analog_model(p: PressureTransducerParams):
    """One channel's analog part, pressure [psi] in, the scaled filter output [psi] out, as a
    continuous (A, B, C, D): the transducer's pole at ``bandwidth_hz`` in series with the
    anti-alias Butterworth (scipy.signal.butter, analog), times ``gain``.

    Parameters
    ----------
    p : PressureTransducerParams
        The transducers.
    """
    w = 2.0 * math.pi * p.bandwidth_hz
    sys = tuple(np.atleast_2d(m) for m in tf2ss([w], [1.0, w]))
    if p.anti_alias_hz is not None:
        b, a = butter(p.anti_alias_order, 2.0 * math.pi * p.anti_alias_hz, analog=True)
        sys = lti.series(sys, tuple(np.atleast_2d(m) for m in tf2ss(b, a)))
    a, b, c, d = sys
    return a, b, c * p.gain, d * p.gain


def quantize(reading_psi, p: PressureTransducerParams):
    """The ADC's reading of a filtered, noisy value: clipped to the span, rounded to a code.

    Parameters
    ----------
    reading_psi : float or array_like
        Filtered, noisy value, psi.
    p : PressureTransducerParams
        The transducers (their range and ADC).
    """
    lo, hi = SPAN[0] * p.range_psi, SPAN[1] * p.range_psi
    codes = np.round((np.clip(reading_psi, lo, hi) - lo) / p.lsb_psi)
    return lo + codes * p.lsb_psi


def readings_valid(p1_psi: float, p2_psi: float, p: PressureTransducerParams,
                   supply_psi: float, return_psi: float) -> bool:
    """The monitor's test of one sample (module docstring): both in band, and the sum
    check.

    Parameters
    ----------
    p1_psi : float
        Chamber 1's reading, psi.
    p2_psi : float
        Chamber 2's reading, psi.
    p : PressureTransducerParams
        The transducers (their range).
    supply_psi : float
        Supply pressure, psi.
    return_psi : float
        Return pressure, psi.
    """
    lo, hi = VALID_BAND[0] * p.range_psi, VALID_BAND[1] * p.range_psi
    in_band = lo <= p1_psi <= hi and lo <= p2_psi <= hi
    return in_band and abs(p1_psi + p2_psi - (supply_psi + return_psi)) <= 0.5 * (
        supply_psi - return_psi)


def channel_value(p: PressureTransducerParams, channel: int, healthy, t):
    """A channel's analog output at time ``t``: ``healthy``, or the failure reading once the
    channel has failed. Generic arithmetic (floats; symbolic ``t`` and ``healthy``).

    Parameters
    ----------
    p : PressureTransducerParams
        The transducers (their failure).
    channel : int
        The channel, 1 or 2.
    healthy : float or symbolic
        The channel's healthy output, psi.
    t : float or symbolic
        Time, s.
    """
    if p.failure_time_s is None or channel != p.failure_channel:
        return healthy
    if isinstance(t, float):
        return p.failure_reading_psi if t >= p.failure_time_s else healthy
    return if_then_else(t >= p.failure_time_s, p.failure_reading_psi, healthy)


def sample_readings(deviation_psi, t: float, k: int, p: PressureTransducerParams, seed: int,
                    rest_psi: float) -> np.ndarray:
    """Both channels' readings [psi] at a sampling instant: the analog outputs (deviation
    from the rest reading ``gain * rest_psi``, ``add_pressure_transducers``), a failed
    channel's reading, the noise of sample ``k`` (``frame_normals(seed, NOISE_STREAM, k)``:
    the same numbers whatever was simulated before) and the ADC's code.

    Parameters
    ----------
    deviation_psi : array_like
        Both analog outputs' deviations from the rest reading ``gain * rest_psi``, psi.
    t : float
        Sampling instant, s.
    k : int
        Index of the sample (the noise's frame index).
    p : PressureTransducerParams
        The transducers.
    seed : int
        The run's seed.
    rest_psi : float
        Rest chamber pressure, psi.
    """
    healthy = p.gain * rest_psi + np.asarray(deviation_psi, dtype=float)
    raw = np.array([channel_value(p, ch, healthy[ch - 1], float(t)) for ch in (1, 2)])
    noise = frame_normals(int(seed), NOISE_STREAM, int(k), (2,), p.noise_rms_psi)
    return quantize(raw + noise, p)


def add_pressure_transducers(builder, p: PressureTransducerParams, chamber_pressures_port,
                             rest_psi: float, name: str = "pressure_transducers"):
    """Both channels' analog parts as one continuous C++ ``AffineSystem``: input the chamber
    pressures [psi, 2], output ``reading - gain * rest_psi`` per channel [psi, 2] (state
    relative to the rest pressure, so the default context is at rest and a zero-initialised
    sample-and-hold reads the rest). Returns its output port.

    Parameters
    ----------
    builder : DiagramBuilder
        The builder the block is added to.
    p : PressureTransducerParams
        The transducers.
    chamber_pressures_port : OutputPort
        The output port of the chamber pressures, psi, 2.
    rest_psi : float
        Rest chamber pressure, psi (the state's origin).
    name : str
        Name of the block.
    """
    a, b, c, d = analog_model(p)
    eye = np.eye(2)
    a2, b2, c2, d2 = (np.kron(eye, m) for m in (a, b, c, d))
    rest = np.full(2, rest_psi)
    analog = builder.AddNamedSystem(name, AffineSystem(a2, b2, -b2 @ rest, c2, d2, -d2 @ rest))
    builder.Connect(chamber_pressures_port, analog.get_input_port())
    return analog.get_output_port()
