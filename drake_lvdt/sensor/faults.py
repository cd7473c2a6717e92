"""Faults at the LVDT interface (Appendix A and Section 5.1): what they are and when.

Wiring faults (``FaultParams``): the frame front end (``frontends.frame_front_end``) applies them to the
circuit per 200 us block: a short grounds the wire, an open forces the coil's current to zero
and removes it from the coupled coils, an intermittent contact opens and closes on a schedule.

Two faults the channel monitors cannot see, for the redundant architectures
(``drake_lvdt.redundancy``), each a Drake block of the acquisition chain
(``acquisition.make_acquisition_chain``) that is absent without the fault:

* ``CoreFaultParams``: the core stops following the rod (``CoreLink``, between the rod and
  the LVDT);
* ``GroundShiftParams``: a DC shift between the LVDT returns and the computer's ground, in
  series with the secondaries (``GroundShiftStage``, at the ADC inputs, scaled by the
  circuit's DC gain ``ground_shift_gains``): the zero-crossing demodulators' half-waves
  become unequal and they misread, a carrier fit does not.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_lvdt.validation import check_choice, check_int_at_least, check_nonnegative, \
    check_open_range, check_positive, check_range

FAULT_KINDS = ("short_to_ground", "open", "intermittent")
FAULT_CHANNELS = ("a", "b", "excitation")


@dataclass(frozen=True)
class FaultParams:
    """A wiring fault from ``time_s`` on (Appendix A and Section 5.1).

    ``kind``:

    * ``"short_to_ground"``: a channel's signal wire at the interface (LVDT + terminal = filter
      input) tied to ground: the secondary is shorted and the filter input sees 0 V (Appendix
      A). On ``channel="excitation"`` the primary drive is shorted: the primary sees 0 V.
    * ``"open"``: the wire is broken: the coil's current is forced to zero (an ideal open:
      the coil's current is set to 0 at the fault). A channel's filter input is then driven
      only by the bias network (``BiasParams``), if the interface has one, and the range
      converter's input network; ``"excitation"``: the primary is open.
    * ``"intermittent"``: an open that comes and goes: open during the first ``duty`` of
      every ``period_s`` from ``time_s``, connected otherwise.

    Faults take effect at the first 200 us block starting at or after the event (the frame
    front end's block resolution); an intermittent contact is sampled at each block start.

    Parameters
    ----------
    kind : str
        "short_to_ground", "open" or "intermittent" (see above).
    channel : str
        The faulted wire: "a", "b" (a channel's signal wire) or "excitation" (the primary drive).
    time_s : float
        Time of the fault, s.
    period_s : float
        Period of an intermittent contact, s.
    duty : float
        Fraction of each period an intermittent contact is open, 0..1 (exclusive).
    """

    kind: str = "short_to_ground"
    channel: str = "a"
    time_s: float = 0.75
    period_s: float = 0.01
    duty: float = 0.5

    def __post_init__(self):
        check_choice("kind", self.kind, FAULT_KINDS)
        check_choice("channel", self.channel, FAULT_CHANNELS)
        check_nonnegative("time_s", self.time_s, "s")
        check_positive("period_s", self.period_s, "s")
        check_open_range("duty", self.duty, 0.0, 1.0)

    def state_at(self, t: float) -> str:
        """``"ok"``, ``"short"`` or ``"open"`` for the faulted wire at time t.

        Parameters
        ----------
        t : float
            Time, s.
        """
        if t < self.time_s - 1e-12:
            return "ok"
        if self.kind == "short_to_ground":
            return "short"
        if self.kind == "open":
            return "open"
        phase = ((t - self.time_s + 1e-12) % self.period_s) / self.period_s
        return "open" if phase < self.duty else "ok"


#: (primary, channel A, channel B) without a fault.
OK_WIRING = ("ok", "ok", "ok")


def wiring_at(fault: FaultParams | None, t: float) -> tuple:
    """(primary, channel A, channel B) wiring states at time t: ``"ok"``, ``"short"`` or
    ``"open"``.

    Parameters
    ----------
    fault : FaultParams | None
        The wiring fault, or None.
    t : float
        Time, s.
    """
    wiring = list(OK_WIRING)
    if fault is not None:
        wiring[("excitation", "a", "b").index(fault.channel)] = fault.state_at(t)
    return tuple(wiring)


# ----------------------------------------------------------------- faults beyond the wiring

@dataclass(frozen=True)
class CoreFaultParams:
    """The core stops following the rod from ``time_s`` on (a broken or disconnected core
    rod: the core stays where it was), on redundancy channel ``channel`` (1 .. N; with a
    dual-winding LVDT the core is one, so every channel). The channel's own monitors cannot
    see it: the carrier, its sum and the ratio stay those of a healthy LVDT at rest.

    Parameters
    ----------
    channel : int
        Redundancy channel whose core stops following the rod, 1..N.
    time_s : float
        Time of the fault, s.
    """

    channel: int = 1
    time_s: float = 0.75

    def __post_init__(self):
        check_int_at_least("channel", self.channel, 1)
        check_nonnegative("time_s", self.time_s, "s")


@dataclass(frozen=True)
class GroundShiftParams:
    """A DC offset ``shift_v`` [V] between the LVDT returns and the computers' analog ground
    from ``time_s`` on (a degraded ground or return shared by the harnesses), in series with
    every secondary of every channel: the noise's injection point (``sensor.noise``).
    ``shift_v`` None: the largest shift that clips no ADC sample over the rod's travel
    (:func:`blind_shift_v`), so that no channel monitor sees it.

    Parameters
    ----------
    shift_v : float | None
        DC offset in series with every secondary, V, -10..10; None: the largest no channel monitor
        sees (:func:`blind_shift_v`).
    time_s : float
        Time the shift appears, s.
    """

    shift_v: float | None = None
    time_s: float = 0.75

    def __post_init__(self):
        if self.shift_v is not None:
            check_range("shift_v", self.shift_v, -10.0, 10.0, "V")
        check_nonnegative("time_s", self.time_s, "s")


class CoreLink(LeafSystem):
    """Inputs ``rod_position`` [in], ``rod_velocity`` [in/s]; outputs ``core_rod_position``
    [in] and ``core_rod_velocity`` [in/s]: the rod's, or from ``fault.time_s`` on the rod
    position held at the last frame instant before it and zero velocity. The front end reads
    the core at frame instants only, so the hold is sampled there.

    Parameters
    ----------
    fault : CoreFaultParams
        The core fault.
    frame_period_s : float
        Frame period, s: the instants at which the rod position is held.
    """

    def __init__(self, fault: CoreFaultParams, frame_period_s: float):
        super().__init__()
        self.fault = fault
        self._x = self.DeclareVectorInputPort("rod_position", 1)
        self._v = self.DeclareVectorInputPort("rod_velocity", 1)
        self._held = self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(frame_period_s, 0.0, self._sample)
        self.DeclareVectorOutputPort("core_rod_position", 1, self._position)
        self.DeclareVectorOutputPort("core_rod_velocity", 1, self._velocity)

    def _detached(self, context) -> bool:
        return context.get_time() >= self.fault.time_s - 1e-12

    def _sample(self, context, discrete_state):
        if not self._detached(context):
            discrete_state.get_mutable_vector(self._held).SetAtIndex(
                0, self._x.Eval(context)[0])

    def _position(self, context, output):
        output.SetAtIndex(0, context.get_discrete_state(self._held).get_value()[0]
                          if self._detached(context) else self._x.Eval(context)[0])

    def _velocity(self, context, output):
        output.SetAtIndex(0, 0.0 if self._detached(context) else self._v.Eval(context)[0])


def ground_shift_gains(acq) -> np.ndarray:
    """[A, B]: the shift at each ADC input [V] per volt of DC in series with the secondaries,
    from the circuit's DC solution (LVDT coils, filter ladder, range converter load: the
    capacitors open, the coils' resistance in series) times each range converter's gain.

    Parameters
    ----------
    acq : AcquisitionConfig
        The chain (its LVDT, filter and range converters).
    """
    from drake_lvdt.frontends.frame_front_end import circuit_matrices, state_layout
    from drake_lvdt.sensor.range_converter import converter_lines

    (m, _), load = converter_lines(acq.range_converters)
    a, b = circuit_matrices(0.0, 0.0, acq.lvdt, acq.transient_filter, load)
    nc, rows = state_layout(acq.transient_filter)
    dc = -np.linalg.solve(a[:nc, :nc], b[:nc])          # states per volt of each source
    return np.array([m[0] * dc[rows[0], 0], m[1] * dc[rows[1], 1]])


def blind_shift_v(acq, rod_travel_in: float, margin: float = 0.95) -> float:
    """The largest DC shift [V] no channel monitor sees: every sample stays inside the ADC's
    codes (no clipping) with the rod anywhere within ``rod_travel_in`` of mid stroke, i.e. the
    headroom between the larger channel's carrier peak there (the phasor solution,
    ``monitors.nominal_amplitudes_codes``) about the digital offset and the nearer end of
    the codes, over the shift's gain, times ``margin`` (for the noise and the tolerances).
    Its sign is the one that moves the codes towards the nearer end.

    Parameters
    ----------
    acq : AcquisitionConfig
        The chain.
    rod_travel_in : float
        Rod travel from mid stroke over which no sample may clip, in.
    margin : float
        Factor on the headroom, 0..1 (room for the noise and the tolerances).
    """
    from drake_lvdt.demod.monitors import nominal_amplitudes_codes

    check_positive("rod_travel_in", rod_travel_in, "in")
    check_range("margin", margin, 0.0, 1.0)
    spec = acq.frame_spec()
    adc = acq.adc[0]
    x = min(rod_travel_in / acq.lvdt.stroke_in, 1.0)
    peak = max(max(nominal_amplitudes_codes(s, acq.lvdt, acq.transient_filter,
                                            acq.range_converter, adc)) for s in (-x, x))
    up, down = adc.max_code - spec.offset_code - peak, spec.offset_code - peak
    gains = ground_shift_gains(acq)
    gain = float(gains[np.argmax(np.abs(gains))]) / adc.lsb_v          # codes per volt
    toward = 1.0 if up < down else -1.0                 # the nearer end of the codes
    return float(margin * min(up, down) / abs(gain) * toward * np.sign(gain))


class GroundShiftStage(LeafSystem):
    """Input ``frame_voltages`` [V, 2 x N] (what the sample-and-holds hold); output
    ``shifted_frame_voltages``: the same plus ``gains * shift_v`` on the samples taken at or
    after ``time_s``. Evaluated, as ``adc.sampler.AdcFrameConverter``, at the end of the
    frame it converts (frame index round(t / T) - 1).

    Parameters
    ----------
    shift : GroundShiftParams
        The ground shift (its ``time_s``).
    shift_v : float
        The shift resolved to volts, V.
    gains : array_like
        Shift at each ADC input per volt of the ground shift, V/V, [A, B]
        (:func:`ground_shift_gains`).
    schedule : AdcSchedule
        The ADC schedule: samples per frame, frame and sample periods.
    """

    def __init__(self, shift: GroundShiftParams, shift_v: float, gains, schedule):
        super().__init__()
        self.shift = shift
        n = schedule.samples_per_frame
        self._n, self._frame, self._h = n, schedule.frame_period_s, schedule.sample_period_s
        self._delta = np.asarray(gains, dtype=float)[:, None] * float(shift_v)
        self._in = self.DeclareVectorInputPort("frame_voltages", 2 * n)
        self.DeclareVectorOutputPort("shifted_frame_voltages", 2 * n, self._calc,
                                     {self.time_ticket(), self._in.ticket()})

    def _calc(self, context, output):
        v = np.array(self._in.Eval(context)).reshape(2, self._n)
        k = int(round(context.get_time() / self._frame)) - 1
        t = k * self._frame + np.arange(self._n) * self._h
        on = t >= self.shift.time_s - 1e-12
        v[:, on] += self._delta
        output.SetFromVector(v.reshape(-1))
