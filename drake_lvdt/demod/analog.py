"""Analog demodulators before the ADC (the dissertation's Section 5.1): a rectifier
or a +-1 synchronous switch per secondary, a low-pass filter and an output amplifier, whose
DC outputs the range converter and the two ADCs digitise as they do the carrier.

Three subclasses of :class:`AnalogDemodulator`, each with an ``analog_stage`` that the frame
front end applies to the filter-output voltages on the ADC's 1 us grid (``frontends.frame_front_end``),
and a digital readout (``amplitudes``: the mean code of each channel's window minus the code
of 0 V, i.e. the DC level, whose ratio gives eqs. 4.1 and 4.9 as the carrier amplitudes do):

* ``half_wave_rc``: max(v, 0), one RC pole per channel (the simplest board); its mean is
  A / pi, the ripple at f_c of A / 2 before the filter;
* ``full_wave``: a precision full-wave rectifier per secondary, |v|, two real poles, and the
  ratio (A - B) / (A + B) digitally (AD598-like: the AD598 forms the same ratio in analog,
  out of its two rectified channels, "approximately two real poles"; mean 2A / pi, ripple at
  2 f_c of 2/3 the mean);
* ``synchronous_analog``: v times sign(sin(w t + phi_c)), the excitation switched by a
  comparator behind a lead/lag network of phase phi_c (AD698-like), two real poles. phi_c
  None is the network designed for this chain: the filter output's phase at null from the
  phasor solution. A phase error d phi scales both channels by cos(d phi).

Design rules: bandwidth (the cascade's -3 dB) a tenth of the carrier, 300 Hz for 3 kHz (AD698:
carrier about 10x the bandwidth; CN-0301: 2.5 kHz carrier, 250 Hz); the poles equal, at
f_p = BW / sqrt(2^(1/n) - 1) (466 Hz for two); the capacitor rule C = 1e-4 F Hz / BW of the
AD598/AD698 gives 0.33 uF at 300 Hz. The output gain puts the full-stroke DC level near 4 V,
inside the range converter's +-4.5 V input (Table 3.2's converter is kept: the outputs are
positive, so they use its upper half, about 11 bits).

The op-amp rectifier of Table 3.3 (A = 1e4, 10 V/us) is ideal here: its dead zone, the
diode's 0.6 V over A, is 60 uV (2e-5 of the 2.6 V mean), and the slew recovery at each zero
crossing, 2 x 0.6 V / 10 V/us = 0.12 us, 7e-4 of a half cycle, alike for both channels (the
ratio moves by less than 1e-5).

The stage is exact for a rectified input held over each 1 us sample (zero-order hold of the
poles, ``y[k+1] = p y[k] + (1 - p) u[k]``, ``p = exp(-2 pi f_p h)``); the carrier has 333
samples per cycle. Its state is carried from frame to frame by the front end.
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass

import numpy as np
from scipy.signal import lfilter

from drake_lvdt.demod.frame import RATIO_FLOPS, Demodulator, FrameSpec
from drake_lvdt.validation import check_int_at_least, check_positive, check_range

#: Bandwidth / carrier of the design rule (AD698: carrier about 10x the bandwidth).
BANDWIDTH_PER_CARRIER = 0.1


@dataclass(frozen=True)
class AnalogDemodulator(Demodulator):
    """A demodulator before the ADC. ``bandwidth_hz``: the output filter's -3 dB (None: a
    tenth of the carrier); ``poles``: equal real poles; ``output_gain``: the output amplifier [V/V];
    ``channel_b_gain_ratio``: channel B's stage gain over channel A's (1: matched; each
    channel has its own amplifier, whose gain resistors the tolerance study draws).

    Parameters
    ----------
    bandwidth_hz : float | None
        The output filter's -3 dB frequency, Hz; None: a tenth of the carrier.
    poles : int
        Number of equal real poles of the output filter.
    output_gain : float
        Gain of the output amplifier, V/V, 1e-3..1e3.
    channel_b_gain_ratio : float
        Channel B's stage gain over channel A's, 0.5..2 (1: matched).
    """

    bandwidth_hz: float | None = None
    poles: int = 2
    output_gain: float = 1.5
    channel_b_gain_ratio: float = 1.0

    def __post_init__(self):
        super().__post_init__()
        if self.bandwidth_hz is not None:
            check_positive("bandwidth_hz", self.bandwidth_hz, "Hz")
        check_int_at_least("poles", self.poles, 1)
        check_range("output_gain", self.output_gain, 1e-3, 1e3)
        check_range("channel_b_gain_ratio", self.channel_b_gain_ratio, 0.5, 2.0)

    def pole_hz(self, carrier_hz: float) -> float:
        """Frequency of each of the ``poles`` equal real poles that puts the cascade's -3 dB at
        ``bandwidth_hz``, Hz.

        Parameters
        ----------
        carrier_hz : float
            Carrier frequency, Hz (sets the default bandwidth).
        """
        bw = BANDWIDTH_PER_CARRIER * carrier_hz if self.bandwidth_hz is None else \
            self.bandwidth_hz
        return bw / math.sqrt(2.0 ** (1.0 / self.poles) - 1.0)

    is_analog = True

    @abc.abstractmethod
    def rectify(self, v: np.ndarray, t: np.ndarray, omega: float, phase_rad: float):
        """The rectifier's (or the switch's) output for voltages ``v`` (2, n) at times
        ``t``.

        Parameters
        ----------
        v : np.ndarray
            Filter-output voltages, V, (2, n).
        t : np.ndarray
            Their times, s, (n,).
        omega : float
            Carrier angular frequency, rad/s.
        phase_rad : float
            Phase of the synchronous switch against the excitation, rad (unused by the rectifiers).
        """

    def amplitudes(self, codes_a, codes_b, spec: FrameSpec):
        """The readout: each window's mean code minus the code of 0 V (the DC level in
        codes)."""
        return (float(np.mean(codes_a)) - spec.offset_code,
                float(np.mean(codes_b)) - spec.offset_code)

    def operations_per_frame(self, spec: FrameSpec, n: int) -> dict:
        """Float operations of the digital readout per frame of ``n`` samples per channel:
        each window's mean (n additions, a division) minus the code of 0 V; then eqs. 4.1
        and 4.9."""
        return {"flops": 2 * (n + 2) + RATIO_FLOPS, "transcendental": 0}

    def position_weights(self, carrier_hz: float, window_s: float):
        """The small-signal sensor model of this design (``analysis.sampled_data``): the
        window mean of the filter's output, i.e. of the rod delayed by the filter's
        low-frequency group delay n / (2 pi f_p) (0.68 ms for two poles at 466 Hz, 0.53 ms
        for one at 300 Hz). The delayed instants before the frame's start are taken at its
        start (the model's input is held over the frame), so the model is short of that part
        of the delay."""
        delay = self.poles / (2.0 * math.pi * self.pole_hz(carrier_hz))
        taus = (np.arange(60) + 0.5) * window_s / 60 - delay
        return np.maximum(taus, 0.0), np.full(60, 1.0 / 60)

    def analog_stage(self, v: np.ndarray, t0: float, h: float, carrier_hz: float,
                     state: np.ndarray, phase_rad: float = 0.0):
        """The stage over a frame (:func:`stage`).

        Parameters
        ----------
        v : np.ndarray
            Filter-output voltages over the frame, V, (2, n).
        t0 : float
            Time of the first sample, s.
        h : float
            Sample period, s.
        carrier_hz : float
            Carrier frequency, Hz.
        state : np.ndarray
            The output filters' states, V, (2 poles,).
        phase_rad : float
            Phase of the synchronous switch, rad.
        """
        return stage(self, v, t0, h, carrier_hz, state, phase_rad)

    def analog_state_size(self) -> int:
        """Filter states: ``poles`` per channel."""
        return 2 * self.poles

    def analog_phase(self, acq) -> float:
        """The switch's phase in the chain ``acq`` (0 for the rectifiers).

        Parameters
        ----------
        acq : AcquisitionConfig
            The acquisition chain.
        """
        return 0.0


@dataclass(frozen=True)
class HalfWaveRc(AnalogDemodulator, name="half_wave_rc", label="Analog half-wave + RC",
                 color="tab:brown",
                 doc="analog half-wave rectifier and RC pole per channel, DC digitised"):
    """Half-wave rectifier and one RC pole; gain 3 puts the A / pi mean near 4 V."""

    table_suffix = "hw"

    def rectify(self, v, t, omega, phase_rad):
        return np.maximum(v, 0.0)

    poles: int = 1
    output_gain: float = 3.0


@dataclass(frozen=True)
class FullWave(AnalogDemodulator, name="full_wave", label="Analog full-wave (AD598-like)",
               color="tab:olive", doc="analog precision full-wave rectifier and two poles "
                                      "per channel, DC digitised"):
    """Precision full-wave rectifier per secondary, two poles (AD598-like)."""

    table_suffix = "fw"

    def rectify(self, v, t, omega, phase_rad):
        return np.abs(v)


@dataclass(frozen=True)
class SynchronousAnalog(AnalogDemodulator, name="synchronous_analog",
                        label="Analog synchronous (AD698-like)", color="tab:cyan",
                        doc="analog +-1 synchronous switch against the excitation, two poles"):
    """+-1 synchronous demodulation against the excitation, two poles (AD698-like);
    ``phase_compensation_deg``: the lead/lag network's phase (None: matched to the chain).

    Parameters
    ----------
    phase_compensation_deg : float | None
        Phase of the lead/lag network, deg, -180..180; None: matched to the chain.
    """

    phase_compensation_deg: float | None = None

    table_suffix = "sa"

    def __post_init__(self):
        super().__post_init__()
        if self.phase_compensation_deg is not None:
            check_range("phase_compensation_deg", self.phase_compensation_deg, -180.0, 180.0,
                        "deg")

    def rectify(self, v, t, omega, phase_rad):
        return v * np.sign(np.sin(omega * t + phase_rad))

    def analog_phase(self, acq) -> float:
        """The switch's phase in the chain ``acq``: the matched network's if
        ``phase_compensation_deg`` is None."""
        if self.phase_compensation_deg is None:
            return matched_phase_rad(acq)
        return math.radians(self.phase_compensation_deg)


def stage(params, v: np.ndarray, t0: float, h: float, carrier_hz: float, state: np.ndarray,
          phase_rad: float = 0.0):
    """(outputs (2, n) [V], new state) of the stage over a frame of filter-output voltages
    ``v`` (2, n) sampled every ``h`` from ``t0``: the output at each sample instant is the
    filter's state there, times the gain (the input acts over the sample that follows).

    Parameters
    ----------
    params : AnalogDemodulator
        The analog demodulator.
    v : np.ndarray
        Filter-output voltages over the frame, V, (2, n).
    t0 : float
        Time of the first sample, s.
    h : float
        Sample period, s.
    carrier_hz : float
        Carrier frequency, Hz.
    state : np.ndarray
        The output filters' states, V, (2 poles,).
    phase_rad : float
        Phase of the synchronous switch against the excitation, rad.
    """
    n = v.shape[1]
    t = t0 + h * np.arange(n)
    u = params.rectify(v, t, 2.0 * math.pi * carrier_hz, phase_rad)
    p = math.exp(-2.0 * math.pi * params.pole_hz(carrier_hz) * h)
    z = np.asarray(state, dtype=float).reshape(2, params.poles)
    new = np.empty_like(z)
    y = u
    for j in range(params.poles):
        # y[k] = p y[k-1] + (1 - p) u[k-1]: b = [0, 1 - p], a = [1, -p]; the state is y at
        # the next sample minus nothing of u (lfilter's zi for this b is p y[k-1] + ...)
        out = np.empty_like(y)
        for c in range(2):
            out[c], zf = lfilter([0.0, 1.0 - p], [1.0, -p], y[c], zi=[z[c, j]])
            new[c, j] = zf[0]
        y = out
    gains = params.output_gain * np.array([[1.0], [params.channel_b_gain_ratio]])
    return gains * y, new.reshape(-1)


def matched_phase_rad(acq) -> float:
    """The filter output's phase at null relative to the excitation (phasor solution): the
    lead/lag network of a matched AD698-like design.

    Parameters
    ----------
    acq : AcquisitionConfig
        The acquisition chain (its LVDT, filter and range converter).
    """
    ss = acq.transient_filter.steady_state(0.0, "converter", acq.lvdt, acq.range_converter)
    return float(np.angle(ss.filter_output_v[0]))
