"""Noise injected between the LVDT and the filter (Section 4.4.2-4.4.3, Fig. 4.14).

Two readings of the text, both available (``NoiseParams``):

* ``injection="series_voltage"`` (the default, this repository's first reading): a voltage
  source in series with each secondary, so the filter sees the LVDT voltage plus the noise
  and the loop current responds to it. Its size is the RMS of the source voltage, the noise
  one would read at the LVDT output connector with the loop open.
* ``injection="node_current"`` (the text's): "a controlled current source in series with a
  resistor connected on each channel, as shown on figure 4.14" (Section 4.4.2) injecting
  current into the node between the LVDT and the filter. The resistor in series with an ideal
  current source changes nothing at the node, so the model has none; a real source's own
  parallel impedance (>= 1 MOhm for a Howland current pump, Texas Instruments AN-1515 /
  SNOA474, "A Comprehensive Study of the Howland Current Pump") would shunt the ~1 kOhm
  channel by < 0.1 %. Its size is the RMS of the noise at that node, where Fig. 4.13 shows
  the "noise on signal from channels A and B": the source current is scaled so that the
  node's noise has ``rms_v`` (``frontends.frame_front_end.node_noise_gain``, from the circuit at
  mid-stroke).

``channels``: ``"independent"`` sources, or ``"common"``: "the same white noise signal is
injected into both channels through independent current sources on each channel" (Section
4.4.3). The levels are the dissertation's 60 mVrms, 0.120, 0.238, 0.595 and 1.120 Vrms.

Bandwidth matters (the filter and the ADC see only part of the noise). Here it is a
zero-order-held Gaussian sequence updated every ``update_period_s``: white up to about
0.44 / update_period at -3 dB. The default, 1e-7 s, is the dissertation's simulation step
(MST = 1e-7 s, Section 3.4 and Table 2.3), the rate its noise block would have been sampled
at: white to ~4.4 MHz. The LVDT secondary and the filter capacitor form a low-pass that
resonates near 8 kHz, so only a small part of that power reaches the ADC; with a 1 us update
the same Vrms puts 10x more power in band. The period either divides the ADC sample period
or is a whole number of sample periods that divides the frame (a noise block with its own,
slower sample time: white to ~0.44 / update_period, below the sample rate). Every noise result
states the update period.
Frame k of the sequence comes from a generator seeded by (seed, 20, k): the continuous
reference front end and the frame-exact fast front end see exactly the same noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_lvdt.numerics.streams import frame_normals
from drake_lvdt.validation import check_choice, check_nonnegative, check_positive

NOISE_STREAM = 20


INJECTIONS = ("series_voltage", "node_current")
CHANNELS = ("independent", "common")


@dataclass(frozen=True)
class NoiseParams:
    """``rms_v``: the noise's rms [Vrms], of the source voltage (``series_voltage``) or at the
    channel node (``node_current``); ``update_period_s``: the zero-order hold of the Gaussian
    sequence [s], i.e. its bandwidth; ``injection`` and ``channels``: see the module
    docstring. The seed is the run's.

    Parameters
    ----------
    rms_v : float
        RMS of the noise, Vrms: of the source voltage (``series_voltage``) or at the channel node
        (``node_current``).
    update_period_s : float
        Zero-order hold of the Gaussian sequence (its bandwidth), s.
    injection : str
        How the noise enters: "series_voltage" or "node_current".
    channels : str
        "independent" sources per channel, or one "common" sequence.
    """

    rms_v: float = 0.0
    update_period_s: float = 1e-7
    injection: str = "series_voltage"
    channels: str = "independent"

    def __post_init__(self):
        check_nonnegative("rms_v", self.rms_v, "Vrms")
        check_positive("update_period_s", self.update_period_s, "s")
        check_choice("injection", self.injection, INJECTIONS)
        check_choice("channels", self.channels, CHANNELS)


def noise_frame(p: NoiseParams, seed: int, frame_index: int, samples: int) -> np.ndarray:
    """Unit-scaled noise (2, samples) of frame ``frame_index`` times ``rms_v`` (one value per
    update period): source volts for ``series_voltage``; for ``node_current`` the front end
    turns it into the source current (divides by the node's gain). ``common``: one sequence
    for both channels.

    Parameters
    ----------
    p : NoiseParams
        The noise.
    seed : int
        The run's seed.
    frame_index : int
        Index of the frame.
    samples : int
        Number of values in the frame (one per update period).
    """
    if p.rms_v == 0.0:
        return np.zeros((2, samples))
    if p.channels == "common":
        return np.repeat(frame_normals(seed, NOISE_STREAM, frame_index, (1, samples), p.rms_v),
                         2, axis=0)
    return frame_normals(seed, NOISE_STREAM, frame_index, (2, samples), p.rms_v)


class NoiseSource(LeafSystem):
    """Output ``noise`` [2], held between updates (reference front end): ``noise_frame`` times
    ``scale`` (1: the series voltages [V]; 1 / node gain: the node currents [A]).

    Parameters
    ----------
    p : NoiseParams
        The noise.
    seed : int
        The run's seed.
    frame_period_s : float
        Length of one frame, s (a whole number of update periods).
    scale : float
        Factor on the noise: 1 for the series voltages (V), 1 / node gain for the node currents
        (A).
    """

    def __init__(self, p: NoiseParams, seed: int, frame_period_s: float,
                 scale: float = 1.0):
        super().__init__()
        self.p, self.seed, self._scale = p, seed, scale
        self._n = int(round(frame_period_s / p.update_period_s))
        self._cache = (-1, None)
        state = self.DeclareDiscreteState(2)
        self.DeclarePeriodicDiscreteUpdateEvent(p.update_period_s, 0.0, self._update)
        self.DeclareStateOutputPort("noise", state)

    def _update(self, context, discrete_state):
        j = int(round(context.get_time() / self.p.update_period_s))
        k, i = divmod(j, self._n)
        if self._cache[0] != k:  # memo of a pure function of (seed, k): safe across contexts
            self._cache = (k, self._scale * noise_frame(self.p, self.seed, k, self._n))
        discrete_state.get_mutable_vector().SetFromVector(self._cache[1][:, i])
