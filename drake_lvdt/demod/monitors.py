"""Channel monitors and the hold / passivate logic of the demodulator (pure numpy).

Appendix A shows a short to ground driving the surface hard over and asks for "an algorithm to
detect abnormal signal conditions" (and Section 5.1 for "detection, mitigation and
passivation"). Once per 2 ms frame, on the channel-0 window of both ADCs (the frame the
demodulator just processed), :func:`frame_monitors` evaluates five checks and returns a bit
mask (0 = healthy):

==========  ===  ============================================================================
SUM           1  |Va| + |Vb| outside ``nominal (1 +- sum_band)``: the LVDT's sum is constant
                 over the stroke (eq. 2.26; 1.6 % with the complete filter's loading)
RATIO         2  |r| = |Va - Vb| / (Va + Vb) of the *demodulator's own* amplitudes above
                 ``r_max + ratio_margin`` (the position the loop would use is impossible;
                 r_max the full-scale ratio of eq. 4.9)
LOS           4  loss of signal: a channel's carrier amplitude below
                 ``los_fraction x nominal / 2``
CLIP          8  a sample of the window at code 0 or full scale (ADC clipping, e.g. an open
                 wire pulled out of band by the bias network)
FRAME        16  frame validity: fewer than ``min_zero_crossings`` zero crossings in a
                 channel (hysteresis ``crossing_hysteresis_codes``), or the algorithm itself
                 rejected the frame
==========  ===  ============================================================================

SUM and LOS use an algorithm-independent carrier amplitude: the least-squares fit of
``c + a cos wt + b sin wt`` at the known carrier over the window (unbiased under zero-mean
noise, unlike rectify-and-average), so the thresholds do not depend on the demodulator.

:func:`passivation_step` is the frame-by-frame state machine:

* NORMAL: a frame with any bit set -> HOLD (a new episode): the loop keeps the last valid
  position; the faulty frame's position is never used.
* HOLD: each further faulty frame counts; ``recover_frames`` consecutive healthy frames return
  to NORMAL (a transient such as a lightning injection); more than ``hold_frames`` faulty
  frames in the episode, or more than ``max_episodes`` episodes (an intermittent contact),
  -> PASSIVATED.
* PASSIVATED (latched): the servo current is forced to zero. The EHSV's feedback wire then
  centres the spool (a flow-control valve, x_s = K_t i / K_fw = 0), the critically centred
  valve blocks both ports, and the actuator holds the surface hydraulically, drifting only
  through the valve leakage under the hinge load. This is the fail-passive state of a
  single-actuator model; an installation with an active/standby pair would also switch this
  actuator to its damping mode while the other holds the surface.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drake_lvdt.demod.frame import FrameSpec
from drake_lvdt.numerics.carrier import fit_operator
from drake_lvdt.validation import check_choice, check_int_at_least, check_nonnegative, \
    check_positive, check_range

SUM, RATIO, LOS, CLIP, FRAME = 1, 2, 4, 8, 16
BIT_NAMES = {SUM: "sum", RATIO: "ratio", LOS: "loss_of_signal", CLIP: "adc_clipping",
             FRAME: "frame_validity"}
NORMAL, HOLD, PASSIVATED = 0, 1, 2
MODE_NAMES = {NORMAL: "normal", HOLD: "hold", PASSIVATED: "passivated"}
PASSIVATIONS = ("zero_current",)


@dataclass(frozen=True)
class MonitorParams:
    """Thresholds and the hold/passivate policy. ``nominal_sum_codes``: the healthy
    (peak) amplitude sum Va + Vb in codes; ``None`` = derived from the modelled chain at
    build time (:func:`nominal_amplitudes_codes` at mid stroke). The carrier, the sample rate,
    the full-scale ratio and the ADC's full-scale code come with the frame
    (``frame.FrameSpec``).

    Parameters
    ----------
    sum_band : float
        SUM check: largest relative departure of the carrier amplitude sum from the nominal.
    ratio_margin : float
        RATIO check: margin on the full-scale ratio r_max.
    los_fraction : float
        LOS check: a channel's smallest amplitude as a fraction of half the nominal sum.
    min_zero_crossings : int
        FRAME check: fewest zero crossings per channel.
    crossing_hysteresis_codes : float
        Hysteresis of the zero-crossing count's Schmitt trigger, codes.
    max_clipped_samples : int
        CLIP check: most samples at code 0 or full scale in the frame.
    hold_frames : int
        Most faulty frames in one episode before passivation.
    recover_frames : int
        Consecutive healthy frames that end an episode (HOLD -> NORMAL).
    max_episodes : int
        Most episodes before passivation.
    passivation : str
        The passivated state: "zero_current" (the servo current forced to zero).
    nominal_sum_codes : float | None
        The healthy Va + Vb (peak), codes; None: derived from the modelled chain at build time.
    """

    sum_band: float = 0.2
    ratio_margin: float = 0.1
    los_fraction: float = 0.25
    min_zero_crossings: int = 5
    crossing_hysteresis_codes: float = 100.0
    max_clipped_samples: int = 0
    hold_frames: int = 5
    recover_frames: int = 3
    max_episodes: int = 2
    passivation: str = "zero_current"
    nominal_sum_codes: float | None = None

    def __post_init__(self):
        check_range("sum_band", self.sum_band, 0.0, 1.0)
        check_nonnegative("ratio_margin", self.ratio_margin)
        check_range("los_fraction", self.los_fraction, 0.0, 1.0)
        check_int_at_least("min_zero_crossings", self.min_zero_crossings, 0)
        check_nonnegative("crossing_hysteresis_codes", self.crossing_hysteresis_codes, "codes")
        check_int_at_least("max_clipped_samples", self.max_clipped_samples, 0)
        check_int_at_least("hold_frames", self.hold_frames, 0)
        check_int_at_least("recover_frames", self.recover_frames, 1)
        check_int_at_least("max_episodes", self.max_episodes, 1)
        check_choice("passivation", self.passivation, PASSIVATIONS)
        if self.nominal_sum_codes is not None:
            check_positive("nominal_sum_codes", self.nominal_sum_codes, "codes")


@dataclass(frozen=True)
class MonitorResult:
    """The checks of one frame: the bit mask and the quantities it was decided on.

    Parameters
    ----------
    bits : int
        Bit mask of the checks that failed (0: healthy; ``BIT_NAMES``).
    amplitude_a : float
        Channel A's least-squares carrier amplitude, codes (peak).
    amplitude_b : float
        Channel B's least-squares carrier amplitude, codes (peak).
    amplitude_sum : float
        Their sum, codes.
    ratio : float
        (Va - Vb) / (Va + Vb) of the demodulator's amplitudes; NaN if unusable.
    crossings_a : int
        Zero crossings counted in channel A.
    crossings_b : int
        Zero crossings counted in channel B.
    clipped : int
        Samples of both channels at code 0 or full scale.
    """
    bits: int
    amplitude_a: float      # least-squares carrier amplitude [codes, peak]
    amplitude_b: float
    amplitude_sum: float
    ratio: float            # from the demodulator's amplitudes (NaN if unusable)
    crossings_a: int
    crossings_b: int
    clipped: int

    def names(self) -> list[str]:
        """The names of the checks that failed."""
        return bit_names(self.bits)


def bit_names(bits: int) -> list[str]:
    """The names of the checks set in a bit mask.

    Parameters
    ----------
    bits : int
        Bit mask of the checks (``BIT_NAMES``).
    """
    return [name for bit, name in BIT_NAMES.items() if int(bits) & bit]


def carrier_fit(codes: np.ndarray, spec: FrameSpec = FrameSpec()):
    """(offset, amplitude) of the least-squares fit c + a cos + b sin at the carrier.

    Parameters
    ----------
    codes : np.ndarray
        One channel's window at the ADC's rate, codes.
    spec : FrameSpec
        The frame (its carrier and sample rate).
    """
    codes = np.asarray(codes, dtype=float)
    c, a, b = fit_operator(codes.size, spec.carrier_hz / spec.sample_rate_hz) @ codes
    return float(c), float(np.hypot(a, b))


def count_zero_crossings(codes: np.ndarray, offset_code: float, hysteresis: float) -> int:
    """Sign changes of (codes - offset) with a +-hysteresis/2 Schmitt trigger.

    Parameters
    ----------
    codes : np.ndarray
        One channel's window, codes.
    offset_code : float
        The digital offset, codes.
    hysteresis : float
        Width of the Schmitt trigger's band about the offset, codes.
    """
    d = np.asarray(codes, dtype=float) - offset_code
    h = 0.5 * hysteresis
    state = np.where(d > h, 1, np.where(d < -h, -1, 0))
    s = state[state != 0]
    return int(np.count_nonzero(s[1:] != s[:-1])) if s.size > 1 else 0


def frame_monitors(codes_a, codes_b, spec: FrameSpec, va: float, vb: float, valid: bool,
                   nominal_sum_codes: float, params: MonitorParams = MonitorParams()
                   ) -> MonitorResult:
    """The five checks on one frame (channel-0 windows of both ADCs, in codes).

    ``va, vb, valid``: the demodulator's amplitudes and validity for this frame.

    Parameters
    ----------
    codes_a : array_like
        Channel A's window, codes.
    codes_b : array_like
        Channel B's window, codes.
    spec : FrameSpec
        The frame.
    va : float
        The demodulator's amplitude of channel A, codes.
    vb : float
        The demodulator's amplitude of channel B, codes.
    valid : bool
        Whether the demodulator accepted the frame.
    nominal_sum_codes : float
        The healthy Va + Vb, codes.
    params : MonitorParams
        The monitors' thresholds.
    """
    check_positive("nominal_sum_codes", nominal_sum_codes, "codes")
    a = np.asarray(codes_a, dtype=float)
    b = np.asarray(codes_b, dtype=float)
    _, amp_a = carrier_fit(a, spec)
    _, amp_b = carrier_fit(b, spec)
    total = amp_a + amp_b
    bits = 0
    if abs(total / nominal_sum_codes - 1.0) > params.sum_band:
        bits |= SUM
    den = va + vb
    ratio = (va - vb) / den if (np.isfinite(va) and np.isfinite(vb) and den > 0) else np.nan
    if not np.isfinite(ratio) or abs(ratio) > spec.r_max + params.ratio_margin:
        bits |= RATIO
    if min(amp_a, amp_b) < params.los_fraction * 0.5 * nominal_sum_codes:
        bits |= LOS
    clipped = int(np.count_nonzero((a <= 0) | (a >= spec.full_scale_code))
                  + np.count_nonzero((b <= 0) | (b >= spec.full_scale_code)))
    if clipped > params.max_clipped_samples:
        bits |= CLIP
    za = count_zero_crossings(a, spec.offset_code, params.crossing_hysteresis_codes)
    zb = count_zero_crossings(b, spec.offset_code, params.crossing_hysteresis_codes)
    if min(za, zb) < params.min_zero_crossings or not valid:
        bits |= FRAME
    return MonitorResult(bits, amp_a, amp_b, total, float(ratio), za, zb, clipped)


# ------------------------------------------------------------------------ hold / passivate

#: Layout of the logic's state vector (also the demodulator's ``fault_status`` port).
STATUS_FIELDS = ("mode", "bits", "latched_bits", "first_detection_s", "episodes",
                 "bad_frames", "good_run", "passivation_s")
STATUS_SIZE = len(STATUS_FIELDS)


def initial_status() -> np.ndarray:
    """The logic's state before the first frame (``STATUS_FIELDS``): NORMAL, nothing detected."""
    s = np.zeros(STATUS_SIZE)
    s[STATUS_FIELDS.index("first_detection_s")] = -1.0
    s[STATUS_FIELDS.index("passivation_s")] = -1.0
    return s


def passivation_step(status: np.ndarray, bits: int, t: float,
                     params: MonitorParams = MonitorParams()) -> tuple[np.ndarray, bool]:
    """Advance the logic by one frame with this frame's ``bits`` at time ``t``.

    Returns (new status, use_frame): ``use_frame`` is True when the frame's position may be
    used (NORMAL and healthy).

    Parameters
    ----------
    status : np.ndarray
        The logic's state (``STATUS_FIELDS``).
    bits : int
        This frame's bit mask.
    t : float
        Time of the frame, s.
    params : MonitorParams
        The hold/passivate policy.
    """
    mode, _, latched, first, episodes, bad, good, t_pass = (float(v) for v in status)
    mode, episodes, bad, good = int(mode), int(episodes), int(bad), int(good)
    latched = int(latched) | int(bits)
    if bits and first < 0:
        first = t
    if mode != PASSIVATED:
        if bits:
            good = 0
            if mode == NORMAL:
                mode, episodes, bad = HOLD, episodes + 1, 1
            else:
                bad += 1
            if bad > params.hold_frames or episodes > params.max_episodes:
                mode, t_pass = PASSIVATED, t
        elif mode == HOLD:
            good += 1
            if good >= params.recover_frames:
                mode, bad, good = NORMAL, 0, 0
    use = mode == NORMAL and not bits
    return np.array([mode, bits, latched, first, episodes, bad, good, t_pass], float), use


# ---------------------------------------------------------------------- nominal amplitudes

def nominal_amplitudes_codes(x: float, lvdt, flt, converter, adc) -> tuple[float, float]:
    """Healthy carrier amplitudes (peak, codes) of both channels at core position x, from the
    independent phasor solution of LVDT + filter + range converter.

    Parameters
    ----------
    x : float
        Normalised core position, -1..+1.
    lvdt : LvdtParams
        The LVDT.
    flt : TransientFilter
        The transient filter.
    converter : RangeConverterParams
        The range converter.
    adc : AdcParams
        The ADC (its LSB).
    """
    ss = flt.steady_state(x, "converter", lvdt, converter)
    amp = np.abs(ss.converter_output_v) / adc.lsb_v
    return float(amp[0]), float(amp[1])


def nominal_sum_codes(lvdt, flt, converter, adc) -> float:
    """Va + Vb at mid stroke (the sum varies by < 2 % over the rod's travel).

    Parameters
    ----------
    lvdt : LvdtParams
        The LVDT.
    flt : TransientFilter
        The transient filter.
    converter : RangeConverterParams
        The range converter.
    adc : AdcParams
        The ADC (its LSB).
    """
    return float(sum(nominal_amplitudes_codes(0.0, lvdt, flt, converter, adc)))
