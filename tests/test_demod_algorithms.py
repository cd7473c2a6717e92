"""Demodulation algorithms on synthetic frames, each checked against an independent number.

Frames: offset + A sin(2 pi 3 kHz t + phi) (+ white Gaussian noise) at 1 MSPS, 1200 samples
(3.6 carrier periods), built by ``drake_lvdt.studies.synthetic_frames.synthetic_frames``.
"""

import dataclasses
import math

import numpy as np
import pytest
from scipy import integrate, stats

from drake_lvdt.demod import DEMODULATORS
from drake_lvdt.demod.frame import FrameSpec, decimate, demodulate, ratio_to_position_in, rectify
from drake_lvdt.demod.oversampling_averaging import OversamplingAveraging
from drake_lvdt.demod.oversampling_averaging import amplitude as oversampling_averaging_amplitude
from drake_lvdt.demod.peak_detector import PeakDetector
from drake_lvdt.demod.peak_detector import amplitude as peak_detector_amplitude
from drake_lvdt.demod.synchronous import Synchronous, synchronous_amplitude
from drake_lvdt.demod.zero_crossings import half_wave_segments, zero_crossings
from drake_lvdt.studies.synthetic_frames import (amplitudes_for_position, noise_sweep,
                                                 synthetic_frames)

FS, FC, N = 1e6, 3000.0, 1200
OFFSET = 2012.4           # deliberately non-integer, as derived from the circuit model
SPEC = FrameSpec(carrier_hz=FC, sample_rate_hz=FS, offset_code=OFFSET)
ALGORITHMS = ("peak_detector", "oversampling_averaging", "synchronous")
CLASSES = {"peak_detector": PeakDetector, "oversampling_averaging": OversamplingAveraging,
           "synchronous": Synchronous}


def spec(offset):
    """The frame of these tests with the demodulator told ``offset``."""
    return dataclasses.replace(SPEC, offset_code=offset)
PHASES = np.linspace(0.0, 2.0 * np.pi, 13)[:-1]


def frame(amp, phase=0.0, **kw):
    return synthetic_frames(amp, phase_rad=phase, offset_code=kw.pop("offset", OFFSET), **kw)[0]


def position_from_amplitudes(va, vb):
    """Eqs. 4.1 and 4.9 written out independently of the module."""
    return (va - vb) / (va + vb) / 0.5 * 5.0


# ----------------------------------------------------------------------- building blocks

def test_rectify_is_eq_4_8():
    np.testing.assert_allclose(rectify([2000, 2012, 2030], 2012.5), [12.5, 0.5, 17.5])


def test_ratio_and_position_eqs_4_1_4_9():
    # Full extension of the dissertation's eq. 4.2: Va = 2.625, Vb = 0.875 -> r = 0.5 -> 5 in.
    assert ratio_to_position_in(2.625, 0.875) == pytest.approx(5.0)
    assert ratio_to_position_in(1.0, 1.0) == 0.0
    assert math.isnan(ratio_to_position_in(0.0, 0.0))
    va, vb = amplitudes_for_position(-3.74)
    assert position_from_amplitudes(va, vb) == pytest.approx(-3.74)


@pytest.mark.parametrize("decimation", [1, 2, 4, 8])
@pytest.mark.parametrize("amp", [606.0, 1820.0])
def test_zero_crossings_are_the_true_zeros(decimation, amp):
    p = OversamplingAveraging(decimation=decimation)
    for phi in PHASES:
        x = decimate(frame(amp, phi), decimation)
        c = zero_crossings(rectify(x, OFFSET), p.zero_cross_threshold_codes, p.count(SPEC),
                           p.merge_gap_samples(SPEC))
        # sin(2 pi fc k D / fs + phi) = 0  <=>  k = (m pi - phi) fs / (2 pi fc D)
        zeros = (np.arange(-1, 10) * np.pi - phi) * FS / (2 * np.pi * FC * decimation)
        inner = zeros[(zeros > 10.0 / decimation + 1) & (zeros < x.size - 10.0 / decimation - 2)]
        err = np.abs(c[:, None] - zeros[None, :]).min(axis=1)
        assert err.max() < 0.01                        # sub-sample, noise-free
        assert c.size >= inner.size                    # none of the interior zeros is missed


@pytest.mark.parametrize("decimation,table_4_6", [(1, 166), (2, 83), (4, 41), (8, 20)])
def test_decimation_gives_table_4_6_points_per_half_cycle(decimation, table_4_6):
    p = OversamplingAveraging(decimation=decimation)
    assert math.floor(SPEC.samples_per_half_cycle(p.decimation)) == table_4_6
    assert SPEC.effective_sample_rate_hz(p.decimation) == pytest.approx(FS / decimation)
    x = decimate(frame(1000.0, 0.4), decimation)
    assert x.size == math.ceil(N / decimation)
    segs = half_wave_segments(rectify(x, OFFSET), p.zero_cross_threshold_codes, p.count(SPEC),
                              p.merge_gap_samples(SPEC))
    lengths = {s.size for s in segs}
    assert lengths <= {table_4_6, table_4_6 + 1}      # 166.7 / D samples per half-wave
    # 1200 samples = 7.2 half-waves: 5 or 6 complete ones once the ends are discarded.
    assert len(segs) in (5, 6)


def test_segments_discard_incomplete_half_waves():
    x = rectify(frame(1000.0, 0.0), OFFSET)  # starts exactly at a zero: run touches sample 0
    segs = half_wave_segments(x, 150.0, 4, 83.0)
    total = sum(s.size for s in segs)
    assert total < N - 100                   # the partial last half-wave (0.2) is dropped
    for s in segs:                           # every kept half-wave peaks at A (to 1 code)
        assert s.max() == pytest.approx(1000.0, abs=0.05)


# -------------------------------------------------------------------- noise-free accuracy

@pytest.mark.parametrize("decimation", [1, 2, 4, 8])
def test_peak_detector_noiseless_within_sampling_bound(decimation):
    # The largest sample of a half-wave is at most pi fc D / fs rad from the peak:
    # A cos(pi fc D / fs) <= peak <= A. Hand values: 1 - cos(pi * 0.003) = 4.44e-5 (D = 1),
    # 1 - cos(pi * 0.024) = 2.84e-3 (D = 8).
    delta = math.pi * FC * decimation / FS
    assert 1 - math.cos(math.pi * 0.003) == pytest.approx(4.4413e-5, rel=1e-4)
    p = PeakDetector(decimation=decimation)
    for amp in (606.0, 1213.0, 1820.0):
        for phi in PHASES:
            est = peak_detector_amplitude(decimate(frame(amp, phi), decimation), SPEC, p)
            assert amp * math.cos(delta) - 1e-9 <= est <= amp + 1e-9
    # Position: each channel is scaled by a factor in [cos(delta), 1].
    va, vb = 1820.0, 606.0
    lo = position_from_amplitudes(va * math.cos(delta), vb)
    hi = position_from_amplitudes(va, vb * math.cos(delta))
    for phi in PHASES:
        x = demodulate(frame(va, phi), frame(vb, phi), SPEC, p)
        assert x.valid and lo - 1e-12 <= x.position_in <= hi + 1e-12


@pytest.mark.parametrize("decimation", [1, 2, 4, 8])
@pytest.mark.parametrize("fractional", [True, False])
def test_oversampling_averaging_noiseless_is_2A_over_pi(decimation, fractional):
    # Mean of |A sin| over whole half-cycles = 2A/pi. Sampling it at Delta = 2 pi fc D / fs rad
    # errs by Delta^2 B2(frac) per kink of |sin| (Euler-Maclaurin, B2 = x^2 - x + 1/6 in
    # [-1/12, 1/6]), i.e. at most Delta^2/6 relative; eq. 4.12's integer N adds up to 1/N.
    delta = 2 * math.pi * FC * decimation / FS
    p = OversamplingAveraging(decimation=decimation,
                    fractional_window=fractional)
    n_min = 5 * FS / (2 * FC * decimation)        # at least 5 half-waves in the window
    tol = delta ** 2 / 6 + (0.0 if fractional else 1.0 / n_min)
    for amp in (606.0, 1820.0):
        for phi in PHASES:
            est = oversampling_averaging_amplitude(decimate(frame(amp, phi), decimation),
                                                   SPEC, p)
            assert est / (2 * amp / math.pi) - 1 == pytest.approx(0.0, abs=tol)
    va, vb = 1820.0, 606.0
    lo = position_from_amplitudes(va * (1 - tol), vb * (1 + tol))
    hi = position_from_amplitudes(va * (1 + tol), vb * (1 - tol))
    for phi in PHASES:
        x = demodulate(frame(va, phi), frame(vb, phi), SPEC, p)
        assert x.valid and lo <= x.position_in <= hi


@pytest.mark.parametrize("decimation", [1, 8])
def test_synchronous_noiseless_is_exact_even_with_offset_error(decimation):
    p = Synchronous(decimation=decimation)
    for phi in PHASES:
        # True mid code 2017.9, demodulator told 2012.4: the joint offset fit ignores it.
        a, b = frame(1500.0, phi, offset=2017.9), frame(700.0, phi, offset=2017.9)
        x = demodulate(a, b, SPEC, p)
        assert x.amplitude_a_codes == pytest.approx(1500.0, rel=1e-10)
        assert x.amplitude_b_codes == pytest.approx(700.0, rel=1e-10)
        assert x.position_in == pytest.approx(position_from_amplitudes(1500.0, 700.0),
                                              abs=1e-10)
        assert synchronous_amplitude(decimate(a, decimation), SPEC, p) == pytest.approx(1500)


def test_synchronous_without_offset_fit_needs_the_right_offset():
    p = Synchronous(estimate_offset=False)
    a = frame(1000.0, 0.3)
    assert synchronous_amplitude(a, SPEC, p) == pytest.approx(1000.0, rel=1e-10)
    # A 5-code offset error leaks into (a, b) over 3.6 (non-integer) periods.
    assert abs(synchronous_amplitude(a, spec(OFFSET + 5.0), p) - 1000.0) > 0.01


# ---------------------------------------------------------------------------- with noise

def test_synchronous_unbiased_and_at_the_cramer_rao_bound():
    rng = np.random.default_rng(20170)
    amp_a, amp_b, sigma, n_frames = 1000.0, 600.0, 50.0, 300
    phases = rng.uniform(0, 2 * np.pi, n_frames)
    fa = synthetic_frames(amp_a, n_frames=n_frames, phase_rad=phases, offset_code=OFFSET,
                          noise_rms_codes=sigma, rng=rng)
    fb = synthetic_frames(amp_b, n_frames=n_frames, phase_rad=phases, offset_code=OFFSET,
                          noise_rms_codes=sigma, rng=rng)
    crb = math.sqrt(2 * sigma ** 2 / N)           # 2.04 codes
    for mode in ("common", "per_channel"):
        p = Synchronous(phase=mode)
        res = [demodulate(a, b, SPEC, p) for a, b in zip(fa, fb)]
        va = np.array([r.amplitude_a_codes for r in res])
        vb = np.array([r.amplitude_b_codes for r in res])
        for v, amp in ((va, amp_a), (vb, amp_b)):
            assert abs(v.mean() - amp) < 1e-3 * amp
            assert abs(v.mean() - amp) < 4 * crb / math.sqrt(n_frames)
            assert crb / 1.5 < v.std(ddof=1) < 1.5 * crb
        # Position spread: propagate the CRB through eqs. 4.1, 4.9 (independent channels):
        # dx/dVa = 10 * 2 Vb / S^2, dx/dVb = -10 * 2 Va / S^2.
        s = amp_a + amp_b
        sd_x = 10 * 2 * math.hypot(amp_a, amp_b) / s ** 2 * crb
        x = np.array([r.position_in for r in res])
        assert sd_x / 1.5 < x.std(ddof=1) < 1.5 * sd_x
        assert abs(x.mean() - position_from_amplitudes(amp_a, amp_b)) < 4 * sd_x / math.sqrt(
            n_frames)


def _mean_amplitudes(sigma, amp=1000.0, n_frames=200, seed=7):
    rng = np.random.default_rng(seed)
    fr = synthetic_frames(amp, n_frames=n_frames, phase_rad=rng.uniform(0, 2 * np.pi, n_frames),
                          offset_code=OFFSET, noise_rms_codes=sigma, rng=rng)
    out = {}
    for alg, fn in (("peak_detector", peak_detector_amplitude),
                    ("oversampling_averaging", oversampling_averaging_amplitude),
                    ("synchronous", synchronous_amplitude)):
        p = CLASSES[alg]()
        v = np.array([fn(f, SPEC, p) for f in fr])
        out[alg] = (v.mean(), v.std(ddof=1) / math.sqrt(n_frames))
    return out


def _folded_normal_mean(amp, sigma):
    """E|A sin(theta) + n| averaged over theta (independent of the module)."""
    def integrand(th):
        s = amp * math.sin(th)
        return (sigma * math.sqrt(2 / math.pi) * math.exp(-s * s / (2 * sigma * sigma))
                + s * (1 - 2 * stats.norm.cdf(-s / sigma)))
    return integrate.quad(integrand, 0.0, math.pi)[0] / math.pi


def test_peak_and_averaging_biased_upward_growing_with_noise():
    amp = 1000.0
    sigmas = (0.0, 20.0, 50.0, 100.0)
    runs = [_mean_amplitudes(s, amp) for s in sigmas]
    pd_bias = [r["peak_detector"][0] - amp for r in runs]
    oa_bias = [r["oversampling_averaging"][0] - 2 * amp / math.pi for r in runs]
    sync_bias = [r["synchronous"][0] - amp for r in runs]
    assert np.all(np.diff(pd_bias) > 0) and pd_bias[-1] > 1.5 * 100   # max of noisy samples
    assert np.all(np.diff(oa_bias) > 0)
    # The O/A bias is the folded-normal excess E|A sin + n| - 2A/pi: 0.80 codes at 50 codes,
    # 3.19 at 100 codes rms (quad). The crossing search removes a little of it (the window
    # edges favour low-noise samples), so allow 25 %.
    for s, r in zip(sigmas[2:], runs[2:]):
        excess = _folded_normal_mean(amp, s) - 2 * amp / math.pi
        mean, se = r["oversampling_averaging"]
        assert mean - 2 * amp / math.pi > 3 * se
        assert (mean - 2 * amp / math.pi) == pytest.approx(excess, rel=0.25)
    assert _folded_normal_mean(amp, 100.0) - 2 * amp / math.pi == pytest.approx(3.19, abs=0.01)
    # The synchronous estimate stays unbiased (within 4 standard errors).
    for b, r in zip(sync_bias, runs):
        assert abs(b) <= 4 * r["synchronous"][1] + 1e-9


def test_noise_sweep_position_errors():
    res = noise_sweep((0.0, 20.0, 50.0, 100.0), position_in=4.0, n_frames=80, seed=3)
    assert res.bias_in.shape == (len(res.algorithms), 4) and np.all(res.valid_fraction == 1.0)
    i_pd, i_oa, i_sy = (res.algorithms.index(a) for a in ALGORITHMS)
    # Additive upward amplitude bias shrinks |r|: the PD/OA positions read low, more so with
    # noise; the synchronous one is unbiased within its sampling error.
    assert np.all(np.diff(res.bias_in[i_pd]) < 0)
    assert res.bias_in[i_oa, -1] < res.bias_in[i_oa, 1] < 0.001
    assert np.all(np.abs(res.bias_in[i_sy]) < 4 * res.std_in[i_sy] / math.sqrt(80) + 2e-4)
    assert np.all(np.diff(res.std_in[i_sy]) > 0)
    assert np.all(res.std_in[i_sy, 1:] < res.std_in[i_oa, 1:])
    again = noise_sweep((0.0, 20.0, 50.0, 100.0), position_in=4.0, n_frames=80, seed=3)
    np.testing.assert_array_equal(res.bias_in, again.bias_in)       # seeded
    assert "white Gaussian" in res.format_table()


# ------------------------------------------------------------------------ invalid frames

@pytest.mark.parametrize("alg", ["peak_detector", "oversampling_averaging"])
def test_dead_channel_is_invalid_when_asked(alg):
    rng = np.random.default_rng(1)
    dead = OFFSET + rng.normal(0.0, 5.0, N)        # secondary B shorted (Appendix A)
    p = CLASSES[alg](missing_crossings="invalid")
    x = demodulate(frame(1500.0, 0.2), dead, SPEC, p)
    assert not x.valid and math.isnan(x.position_in)


@pytest.mark.parametrize("dead_channel", ["a", "b"])
def test_dead_channel_oversampling_averaging_gives_the_appendix_a_hard_over(dead_channel):
    """Appendix A: the rectified mean of a shorted channel is "slightly above zero", so
    r ~ -1 (channel A dead) and the position is far beyond the stroke. Independent number:
    E|n| = sigma sqrt(2 / pi) = 3.99 codes for sigma = 5 (offset exact), the live channel's
    mean 2 A / pi; x = 10 (Va - Vb) / (Va + Vb) (eqs. 4.1, 4.9, r_max = 0.5, S_max = 5 in)."""
    rng = np.random.default_rng(1)
    sigma, amp = 5.0, 1500.0
    dead = OFFSET + rng.normal(0.0, sigma, N)
    live = frame(amp, 0.2)
    a, b = (dead, live) if dead_channel == "a" else (live, dead)
    x = demodulate(a, b, SPEC, OversamplingAveraging())
    dead_mean = sigma * math.sqrt(2 / math.pi)
    live_mean = 2 * amp / math.pi
    sign = -1.0 if dead_channel == "a" else 1.0
    expected = sign * 10.0 * (live_mean - dead_mean) / (live_mean + dead_mean)   # +-9.917
    assert x.valid
    dead_amp = x.amplitude_a_codes if dead_channel == "a" else x.amplitude_b_codes
    assert dead_amp == pytest.approx(np.mean(np.abs(dead - OFFSET)))   # eq. 4.12 over all N
    assert dead_amp == pytest.approx(dead_mean, rel=0.1)
    # sd of the dead mean: sigma sqrt(1 - 2/pi) / sqrt(N) = 0.087 codes -> 0.0018 in
    assert x.position_in == pytest.approx(expected, abs=0.005)
    assert 9.8 < abs(x.position_in) < 10.0          # |r| ~ 1: not clamped to the 5 in stroke


def test_dead_channel_quantised_codes_and_noiseless():
    # What the chain delivers for a shorted secondary: the converter's mid code, offset by the
    # ADC's offset error, with very little noise: a constant ~1 code after rectification.
    rng = np.random.default_rng(2)
    dead = np.round(OFFSET - 0.8 + rng.normal(0.0, 0.3, N))
    p = OversamplingAveraging()
    x = demodulate(dead, frame(1500.0, 0.7, quantize=True), SPEC, p)
    assert x.valid and 0.0 < x.amplitude_a_codes < 2.0
    assert -10.0 < x.position_in < -9.95
    exact = demodulate(np.full(N, OFFSET), frame(1500.0, 0.7), SPEC, p)
    assert exact.amplitude_a_codes == 0.0 and exact.position_in == pytest.approx(-10.0)
    both = demodulate(np.full(N, OFFSET), np.full(N, OFFSET), SPEC, p)  # Va + Vb = 0
    assert not both.valid and math.isnan(both.position_in)


def test_dead_channel_peak_detector_takes_the_whole_window_maximum():
    rng = np.random.default_rng(1)
    dead = OFFSET + rng.normal(0.0, 5.0, N)
    x = demodulate(frame(1500.0, 0.2), dead, SPEC, PeakDetector())
    assert x.valid
    assert x.amplitude_b_codes == pytest.approx(np.max(np.abs(dead - OFFSET)))
    assert 2.5 * 5.0 < x.amplitude_b_codes < 4.5 * 5.0   # largest of 1200 |N(0, 5)| draws
    assert 9.7 < x.position_in < 10.0


def test_sub_threshold_live_channel_is_measured_over_the_window():
    # A live channel weaker than Z_xt = 150 codes has no crossings either: the whole-window
    # rules still give its amplitude (max ~ A; mean ~ 2A/pi within the 0.2 extra half-wave
    # of the 7.2 in the window: -2.3 % .. +1.3 %).
    amp = 100.0
    for phi in PHASES:
        f = frame(amp, phi)
        pd = peak_detector_amplitude(f, SPEC, PeakDetector())
        oa = oversampling_averaging_amplitude(f, SPEC, OversamplingAveraging())
        assert amp * math.cos(math.pi * FC / FS) - 1e-9 <= pd <= amp + 1e-9
        assert oa / (2 * amp / math.pi) == pytest.approx(1.0, abs=0.03)


def test_drake_demodulator_reports_the_dead_channel_position():
    """The Drake wrapper no longer holds the last position: the hard-over reaches the loop."""
    from pydrake.systems.analysis import Simulator

    from drake_lvdt.adc.adc_controller import AdcSchedule
    from drake_lvdt.demod.system import Demodulator

    schedule = AdcSchedule()
    demod = Demodulator(OversamplingAveraging(), SPEC, schedule, initial_position_in=1.23)
    window = schedule.window_slice(0)
    codes = np.full((2, window.stop - window.start), OFFSET)
    codes[0, :N] = frame(1500.0, 0.2)                 # channel A live, B shorted
    ctx = demod.CreateDefaultContext()
    demod.get_input_port().FixValue(ctx, codes.reshape(-1))
    sim = Simulator(demod, ctx)
    sim.AdvanceTo(2.5e-3)                             # one frame event at t = 2 ms
    assert demod.GetOutputPort("frame_valid").Eval(ctx)[0] == 1.0
    assert demod.GetOutputPort("rod_position").Eval(ctx)[0] == pytest.approx(10.0)


def test_dead_channel_drives_synchronous_ratio_to_one():
    rng = np.random.default_rng(1)
    dead = OFFSET + rng.normal(0.0, 5.0, N)
    x = demodulate(frame(1500.0, 0.2), dead, SPEC, Synchronous())
    # Signed projection: Vb ~ 0 +- 0.2 codes, r ~ 1, x ~ 10 in: beyond the 5 in stroke.
    assert x.valid and abs(x.amplitude_b_codes) < 1.0
    assert x.position_in == pytest.approx(10.0, abs=0.02)


# ----------------------------------------------------------------------------- bad input

def test_defaults_follow_the_dissertation():
    p = OversamplingAveraging()
    assert p.fractional_window is False               # eq. 4.12: divide by the count N
    assert p.missing_crossings == "whole_window"      # Appendix A behaviour


def test_integer_window_divides_by_the_sample_count():
    # eq. 4.12 literally: the samples strictly between the first and last crossings, / N.
    f = frame(1000.0, 0.4)
    p = OversamplingAveraging()
    rect = rectify(f, OFFSET)
    c = zero_crossings(rect, p.zero_cross_threshold_codes, p.count(SPEC), p.merge_gap_samples(SPEC))
    inside = rect[math.ceil(c[0]):math.floor(c[-1]) + 1]
    assert oversampling_averaging_amplitude(f, SPEC, p) == pytest.approx(inside.mean(),
                                                                            rel=1e-12)
    frac = oversampling_averaging_amplitude(f, SPEC, OversamplingAveraging(fractional_window=True))
    assert frac == pytest.approx(inside.sum() / (c[-1] - c[0]), rel=1e-12)


def test_bad_parameters_raise():
    with pytest.raises(ValueError, match="peak_detector.*oversampling_averaging.*synchronous"):
        DEMODULATORS["lock_in"]
    for bad in (0, 1.5, True, -2):
        with pytest.raises(ValueError, match="decimation"):
            OversamplingAveraging(decimation=bad)
    with pytest.raises(ValueError, match="zero_cross_threshold_codes"):
        OversamplingAveraging(zero_cross_threshold_codes=-1.0)
    with pytest.raises(ValueError, match="zero_cross_count"):
        OversamplingAveraging(zero_cross_count=0)
    with pytest.raises(ValueError, match="phase"):
        Synchronous(phase="both")
    with pytest.raises(ValueError, match="missing_crossings.*whole_window.*invalid"):
        OversamplingAveraging(missing_crossings="hold")
    with pytest.raises(ValueError, match="fractional_window"):
        OversamplingAveraging(fractional_window="yes")
    with pytest.raises(ValueError, match="Nyquist"):
        SPEC.check_decimation(200)                 # 5 kSPS cannot carry 3 kHz
    with pytest.raises(ValueError, match="decimation"):
        decimate(np.zeros(10), 0)


def test_bad_frames_raise():
    p = OversamplingAveraging()
    a = frame(1000.0)
    with pytest.raises(ValueError, match="length of codes_a"):
        demodulate(a, a[:-1], SPEC, p)
    with pytest.raises(ValueError, match="1-D"):
        demodulate(a.reshape(2, -1), a.reshape(2, -1), SPEC, p)
    with pytest.raises(ValueError, match="non-finite"):
        demodulate(np.full(N, np.nan), a, SPEC, p)
    with pytest.raises(ValueError, match="offset_code"):
        demodulate(a, a, spec(float("nan")), p)
    with pytest.raises(ValueError, match="demodulator = 'str' is not a registered variant"):
        demodulate(a, a, SPEC, "synchronous")


def test_default_count_scales_with_decimation():
    assert [OversamplingAveraging(decimation=d).count(SPEC) for d in (1, 2, 4, 8)] == [4, 2, 1, 1]
    assert OversamplingAveraging(decimation=8, zero_cross_count=3).count(SPEC) == 3


# -------------------------------------------------- the peak rule and the crossing merge

def test_first_decrease_peak_by_hand():
    from drake_lvdt.demod.peak_detector import first_decrease_peaks
    # Two half-waves searched from index 1 and 7: the first falls after 5 (index 3 -> 4),
    # the second never falls before its stop (index 11): its last sample.
    rect = np.array([0, 3, 4, 5, 2, 6, 0, 1, 2, 3, 4, 9, 0], dtype=float)
    np.testing.assert_array_equal(first_decrease_peaks(rect, np.array([1, 7]),
                                                       np.array([6, 11])), [5.0, 4.0])


@pytest.mark.parametrize("decimation", [1, 8])
def test_peak_rules_agree_without_noise(decimation):
    # A noise-free half-wave of |A sin| rises to one peak and falls: both rules take it.
    for amp in (606.0, 1820.0):
        for phi in PHASES[:4]:
            codes = decimate(frame(amp, phi), decimation)
            a = peak_detector_amplitude(codes, SPEC, PeakDetector(decimation=decimation))
            b = peak_detector_amplitude(codes, SPEC, PeakDetector(
                decimation=decimation, peak_rule="first_decrease"))
            assert b == pytest.approx(a, abs=1e-9)


def test_first_decrease_reads_low_once_noise_beats_the_rise_per_sample():
    # The 606-code channel rises by at most A w Ts = 606 * 2 pi 3000 / 1e6 = 11.4 codes per
    # sample; with 40 codes rms of white noise a sample beyond the threshold falls below its
    # predecessor almost at once, so the first-decrease peak sits far below A (the running
    # maximum sits above it).
    rng = np.random.default_rng(5)
    amp = 606.0
    low, high = [], []
    for _ in range(40):
        codes = frame(amp, rng.uniform(0, 2 * np.pi)) + 40.0 * rng.standard_normal(1200)
        low.append(peak_detector_amplitude(codes, SPEC, PeakDetector(peak_rule="first_decrease")))
        high.append(peak_detector_amplitude(codes, SPEC, PeakDetector()))
    assert np.mean(low) < 0.6 * amp < amp < np.mean(high)


def test_unmerged_crossings_split_half_waves_under_noise():
    # Noise near a crossing splits its below-threshold run: without the merge each piece is a
    # crossing, so there are more "half-waves" than the 7 of a 1200-sample window at 3 kHz.
    rng = np.random.default_rng(2)
    codes = frame(1820.0, 0.3) + 100.0 * rng.standard_normal(1200)
    merged = zero_crossings(rectify(codes, OFFSET), 150.0, 1, SPEC.samples_per_half_cycle(1) / 2)
    split = zero_crossings(rectify(codes, OFFSET), 150.0, 1, 0.0)
    assert merged.size in (7, 8)
    assert split.size > merged.size
    assert PeakDetector(merge_crossings=False).merge_gap_samples(SPEC) == 0.0


def _vectorised_crossing_runs(x, t, count, gap):
    """Second formulation of ``zero_crossings.crossing_runs`` (its first, numpy version):
    runs from np.diff of the below-threshold mask, merged by np.maximum.reduceat."""
    below = x < t
    edges = np.diff(np.concatenate(([0], below.view(np.int8), [0])))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    keep = (ends - starts) >= count
    starts, ends = starts[keep], ends[keep]
    if starts.size == 0:
        return np.empty(0), np.empty(0, dtype=int)
    first = np.flatnonzero(np.concatenate(([True], (starts[1:] - ends[:-1]) >= gap)))
    g_start, g_end = starts[first], np.maximum.reduceat(ends, first)
    complete = (g_start > 0) & (g_end < x.size)
    g_start, g_end = g_start[complete], g_end[complete]
    if g_start.size == 0:
        return np.empty(0), np.empty(0, dtype=int)

    def frac(num, den):
        return np.clip(num / np.where(den > 0, den, 1.0), 0.0, 1.0)

    hi, lo = x[g_start - 1], x[g_start]
    t_in = (g_start - 1) + frac(hi - t, hi - lo)
    lo, hi = x[g_end - 1], x[g_end]
    t_out = (g_end - 1) + frac(t - lo, hi - lo)
    centre = 0.5 * (t_in + t_out)
    short = (g_end - g_start) <= 2
    s0 = g_start[short]
    m = s0 + (((g_end[short] - s0) == 2) & (x[np.minimum(s0 + 1, x.size - 1)] < x[s0]))
    n = np.where(x[m - 1] < x[m + 1], m - 1, m + 1)
    centre[short] = m + (n - m) * frac(x[m], x[m] + x[n])
    return centre, g_end


def test_crossing_runs_equal_a_vectorised_formulation_bit_for_bit():
    from drake_lvdt.demod.zero_crossings import crossing_runs

    rng = np.random.default_rng(8)
    for trial in range(600):
        n = int(rng.integers(1, 1500))
        j = np.arange(n)
        x = np.abs(rng.uniform(50, 700) * np.sin(2 * np.pi * j / rng.uniform(3, 400)
                                                   + rng.uniform(0, 6))
                   + rng.choice([0.0, 1.0, 5.0, 20.0]) * rng.standard_normal(n))
        if trial % 5 == 0:
            x = np.round(x)
        if trial % 11 == 0:
            x[rng.integers(0, n, 3)] = np.nan
        args = (float(rng.choice([0.0, 2.0, 5.0, 30.0])), int(rng.integers(1, 6)),
                float(rng.choice([0.0, 3.0, 41.6])))
        centre, ends = crossing_runs(x, *args)
        ref_centre, ref_ends = _vectorised_crossing_runs(x, *args)
        assert np.array_equal(centre, ref_centre, equal_nan=True)
        np.testing.assert_array_equal(ends, ref_ends)


@pytest.mark.parametrize("decimation", [1, 2, 8])
def test_crossings_are_numpys_rectification_and_the_vectorised_runs_bit_for_bit(decimation):
    # ``crossings`` rectifies and scans in one compiled pass; the second formulation is
    # numpy's |codes - offset| and the vectorised runs above, with the parameters' own
    # threshold, count and merge gap, on noisy frames of every amplitude (strided windows
    # included: a decimated window is a view).
    from drake_lvdt.demod.zero_crossings import crossings

    rng = np.random.default_rng(31 + decimation)
    for trial in range(60):
        p = (OversamplingAveraging, PeakDetector)[trial % 2](
            decimation=decimation, merge_crossings=bool(trial % 3))
        codes = np.round(frame(rng.uniform(0.0, 1900.0), rng.uniform(0, 2 * np.pi))
                         + rng.choice([0.0, 10.0, 120.0]) * rng.standard_normal(1200))
        window = decimate(codes, decimation)
        rect, centres, ends = crossings(window, SPEC, p, with_ends=True)
        ref_rect = np.abs(window - OFFSET)
        ref_centres, ref_ends = _vectorised_crossing_runs(
            ref_rect, p.zero_cross_threshold_codes, p.count(SPEC), p.merge_gap_samples(SPEC))
        np.testing.assert_array_equal(rect, ref_rect)
        np.testing.assert_array_equal(centres, ref_centres)
        np.testing.assert_array_equal(ends, ref_ends)


@pytest.mark.parametrize("alg", ["oversampling_averaging", "tracking_loop"])
def test_windows_are_refused_before_any_estimator_runs(alg):
    """``demodulate`` and ``track_frame`` check both windows (``frame._windows``) before the
    registry's entry sees them: unequal lengths, too few samples after decimation and
    non-finite codes are refused with the parameter, its value and the rule."""
    import re

    from drake_lvdt.demod.frame import track_frame, tracks
    from drake_lvdt.demod.tracking_loop import TrackingLoop
    from drake_lvdt.validation import ParameterError

    p = OversamplingAveraging() if alg == "oversampling_averaging" else TrackingLoop()
    state = p.initial_state(0.0) if tracks(p) else None
    a = frame(900.0)
    with_nan = a.copy()
    with_nan[7] = np.nan
    cases = [(a, a[:-1], p, "codes_b = '1199 samples' is invalid: must have the length of "
                            "codes_a (1200)"),
             (a[:16], a[:16], dataclasses.replace(p, decimation=8),
              "decimation = 8 is invalid: it leaves 2 samples (at least 3 needed)"),
             (with_nan, a, p, "codes_a = 'non-finite samples' is invalid: must be finite")]
    for codes_a, codes_b, q, message in cases:
        for call in (lambda: demodulate(codes_a, codes_b, SPEC, q),
                     lambda: track_frame(state, codes_a, codes_b, SPEC, q, 2e-3)):
            with pytest.raises(ParameterError, match=re.escape(message)):
                call()


def test_synchronous_per_channel_magnitude_is_unsigned():
    """``phase="per_channel"`` takes each channel's magnitude, so a channel in antiphase reads
    positive; ``"common"`` projects it on the sum's phase and reads it negative."""
    fa = synthetic_frames(900.0, offset_code=OFFSET)[0]
    fb = synthetic_frames(300.0, offset_code=OFFSET, phase_rad=np.pi)[0]
    per = demodulate(fa, fb, SPEC, Synchronous(phase="per_channel"))
    common = demodulate(fa, fb, SPEC, Synchronous())
    assert per.amplitude_b_codes == pytest.approx(300.0, rel=1e-6)
    assert common.amplitude_b_codes == pytest.approx(-300.0, rel=1e-6)
