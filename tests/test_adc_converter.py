"""ADC model (Section 3.3): each test checks a number against an independent expectation."""

from dataclasses import replace

import numpy as np
import pytest

from drake_lvdt.adc import (DATASHEET_TABLE_3_8, DISSERTATION_HARMONIC_GAINS, AdcParams,
                            adc_dynamic_test, apply_crosstalk, calibrate_internal_noise_lsb_rms,
                            code_to_volts, convert, crosstalk_matrix, generate_inl_dnl,
                            harmonic_distortion, harmonic_gains_for_levels, spectral_metrics,
                            transition_levels)

# A converter with every impairment off: only the quantizer is left.
IDEAL = AdcParams(gain_2nd_per_v=0.0, gain_3rd_per_v2=0.0, gain_4th_per_v3=0.0,
                  gain_error_lsb=0.0, offset_error_lsb=0.0, internal_noise_lsb_rms=0.0,
                  quantizer="round")


def _tone_dbc(y, cycles, harmonic):
    """Level of a harmonic relative to the fundamental in a coherent record (rect FFT)."""
    spectrum = np.abs(np.fft.rfft(y - y.mean()))
    n = y.size
    k = (harmonic * cycles) % n
    k = min(k, n - k)
    return 20 * np.log10(spectrum[k] / spectrum[cycles])


def test_lsb_is_fsr_over_2n_minus_1():
    # eq. 2.29: 10 V / 4095.
    assert AdcParams().lsb_v == pytest.approx(2.442002442e-3, rel=1e-9)
    assert AdcParams(bits=3).lsb_v == pytest.approx(1.429, rel=1e-3)  # Section 2.3 example


@pytest.mark.parametrize("quantizer", ["round", "ideal_lut"])
def test_ideal_quantizer_error(quantizer):
    p = replace(IDEAL, quantizer=quantizer)
    v = np.random.default_rng(1).uniform(0.0, p.full_scale_v, 200_000)
    err = code_to_volts(convert(v, p), p) - v
    assert np.max(np.abs(err)) <= 0.5 * p.lsb_v * (1 + 1e-9)
    assert np.sqrt(np.mean(err**2)) == pytest.approx(p.lsb_v / np.sqrt(12), rel=0.02)


def test_round_and_ideal_lut_agree_and_clip():
    v = np.concatenate([np.linspace(-1.0, 11.0, 50_001), [-50.0, 50.0]])
    c_round = convert(v, IDEAL)
    c_lut = convert(v, replace(IDEAL, quantizer="ideal_lut"))
    assert np.mean(c_round == c_lut) > 0.9999  # only exact ties may differ
    assert c_round.min() == 0 and c_round.max() == 4095


def test_crosstalk_matrix_entries():
    ct = crosstalk_matrix(AdcParams())
    assert ct.shape == (8, 8)
    assert np.allclose(np.diag(ct), 1.0)
    off = ct[~np.eye(8, dtype=bool)]
    # -110 dB (Table 3.6) is a gain of 10^-5.5 = 3.1623e-6. Table 3.7 prints 3.1623e-5,
    # which is 10^(-90/20): a slip by a factor 10; crosstalk_db=-90 reproduces it.
    assert np.allclose(off, 3.16228e-6, rtol=1e-5)
    assert AdcParams(crosstalk_db=-90.0).crosstalk_gain == pytest.approx(3.1623e-5, rel=1e-4)
    # eq. 3.31: 10 V on channel 1 leaks 10 CT_g into every other channel.
    v = np.zeros(8)
    v[1] = 10.0
    out = apply_crosstalk(v)
    assert out[0] == pytest.approx(3.16228e-5, rel=1e-5)
    assert out[1] == pytest.approx(10.0)
    # Frames of samples: shape (n_samples, channels) works the same.
    frame = np.tile(v, (5, 1))
    assert np.allclose(apply_crosstalk(frame)[:, 0], out[0])


@pytest.mark.parametrize("seed", [0, 1, 7, 2017, 123456])
def test_inl_dnl_within_datasheet_bounds(seed):
    p = AdcParams(inl_seed=seed)
    inl, dnl = generate_inl_dnl(p)
    assert inl.shape == (4095,) and dnl.shape == (4094,)
    eps = 1e-12
    assert inl.min() >= -0.9 - eps and inl.max() <= 0.9 + eps  # Table 3.6
    assert dnl.min() >= -0.5 - eps and dnl.max() <= 0.9 + eps
    assert np.max(np.abs(dnl)) < 1.0
    # Scaled to the bounds: the tightest one is reached.
    assert min(0.9 - inl.max(), inl.min() + 0.9, 0.5 + dnl.min(), 0.9 - dnl.max()) < 1e-9
    # Independently, from the transition levels: code widths (1 + DNL) LSB ...
    t = transition_levels(p)
    widths_lsb = np.diff(t) / p.lsb_v
    assert np.allclose(widths_lsb - 1.0, dnl, atol=1e-9)
    # ... and a fine ramp through the quantizer hits every code (no missing codes).
    ramp = np.linspace(0.0, p.full_scale_v, 400_000)
    p_q = replace(p, gain_2nd_per_v=0.0, gain_3rd_per_v2=0.0, gain_4th_per_v3=0.0,
                  gain_error_lsb=0.0, offset_error_lsb=0.0, internal_noise_lsb_rms=0.0)
    assert np.unique(convert(ramp, p_q)).size == 4096


def test_inl_table_is_seeded():
    a, _ = generate_inl_dnl(AdcParams(inl_seed=5))
    b, _ = generate_inl_dnl(AdcParams(inl_seed=5, internal_noise_lsb_rms=0.2))
    c, _ = generate_inl_dnl(AdcParams(inl_seed=6))
    assert np.array_equal(a, b)
    assert np.max(np.abs(a - c)) > 0.01


@pytest.mark.parametrize("h2, h3", [(-83.0, -85.3), (-75.0, -90.0), (-95.0, -78.0)])
def test_harmonic_calibration_hits_levels_by_fft(h2, h3):
    g2, g3 = harmonic_gains_for_levels(h2, h3)
    p = replace(AdcParams(), gain_2nd_per_v=g2, gain_3rd_per_v2=g3)
    n, cycles = 10_000, 30  # 3 kHz at 1 MSPS, coherent
    t = np.arange(n) / 1e6
    y = harmonic_distortion(5.0 + 4.9 * np.sin(2 * np.pi * 3000 * t), p)
    assert _tone_dbc(y, cycles, 2) == pytest.approx(h2, abs=0.2)
    assert _tone_dbc(y, cycles, 3) == pytest.approx(h3, abs=0.2)


def test_printed_gains_in_volts_give_thd_near_minus_80_5():
    p = replace(AdcParams(), gain_2nd_per_v=DISSERTATION_HARMONIC_GAINS[0],
                gain_3rd_per_v2=DISSERTATION_HARMONIC_GAINS[1])
    n, cycles = 10_000, 30
    y = harmonic_distortion(5.0 + 4.9 * np.sin(2 * np.pi * 3000 * np.arange(n) / 1e6), p)
    levels = [_tone_dbc(y, cycles, h) for h in (2, 3, 4)]
    thd = 10 * np.log10(np.sum(10 ** (np.array(levels) / 10)))
    assert thd == pytest.approx(-80.5, abs=0.1)
    assert -max(levels) == pytest.approx(80.6, abs=0.1)


def test_gain_and_offset_errors_in_lsb():
    p = replace(IDEAL, gain_error_lsb=2.0, offset_error_lsb=-0.8)
    # Mid-step of code 1000: 1000 (1 + 2/4095) - 0.8 = 999.69 LSB -> code 1000.
    assert convert(code_to_volts(1000, p), p) == 1000
    # Near full scale the gain error dominates: 4000 (1 + 2/4095) - 0.8 = 4001.15 -> 4001.
    assert convert(code_to_volts(4000, p), p) == 4001
    # Near zero only the offset acts: 10 - 0.8 + 0.005 -> 9.
    assert convert(code_to_volts(10, p), p) == 9


def test_convert_is_deterministic_vectorised_and_accepts_draws():
    p = AdcParams(internal_noise_lsb_rms=0.5)
    v = np.random.default_rng(3).uniform(0, 10, (4, 250))
    a = convert(v, p, np.random.default_rng(11))
    b = convert(v, p, np.random.default_rng(11))
    z = np.random.default_rng(11).standard_normal(v.shape)
    c = convert(v, p, standard_normal=z)
    assert a.shape == v.shape and a.dtype == np.int64
    assert np.array_equal(a, b) and np.array_equal(a, c)
    # Memoryless: converting samples one at a time with the same draws gives the same codes.
    d = np.array([convert(v.ravel()[i:i + 1], p, standard_normal=z.ravel()[i:i + 1])[0]
                  for i in range(0, v.size, 97)])
    assert np.array_equal(d, a.ravel()[::97])
    with pytest.raises(ValueError, match="rng"):
        convert(v, p)


def test_ideal_converter_snr_matches_quantisation_theory():
    # 6.02 n + 1.76 dB at full scale, less 20 log10(5 / 4.9) for the 4.9 V amplitude. 2990 Hz
    # (299 cycles in 100000 samples, relatively prime) spreads the quantisation error.
    m = adc_dynamic_test(IDEAL, frequency_hz=2990.0)
    expected = 6.02 * 12 + 1.76 + 20 * np.log10(4.9 / 5.0)
    assert m["sinad_db"] == pytest.approx(expected, abs=0.2)
    assert m["thd_db"] < -100.0


def test_spectral_metrics_on_synthetic_records():
    rng = np.random.default_rng(4)
    fs, a, sigma = 1e6, 1000.0, 0.5
    snr_true = 10 * np.log10(a**2 / 2 / sigma**2)            # 62.0 dB
    thd_true = 10 * np.log10(10 ** (-70 / 10) + 10 ** (-76 / 10))
    for n, f in [(100_000, 2990.0), (65_536, 3123.456)]:     # coherent, then windowed
        t = np.arange(n) / fs
        w = 2 * np.pi * f * t
        x = (a * np.sin(w) + a * 10 ** (-70 / 20) * np.cos(2 * w)
             + a * 10 ** (-76 / 20) * np.sin(3 * w) + sigma * rng.standard_normal(n) + 2048)
        m = spectral_metrics(x, fs, f)
        assert m["window"] == ("rect" if n == 100_000 else "blackman_harris")
        assert m["snr_db"] == pytest.approx(snr_true, abs=0.2)
        assert m["thd_db"] == pytest.approx(thd_true, abs=0.2)
        assert m["sfdr_db"] == pytest.approx(70.0, abs=0.2)
    # A 3rd harmonic above Nyquist folds: 210 kHz -> 630 kHz appears at 370 kHz.
    n, f = 100_000, 210_010.0
    t = np.arange(n) / fs
    x = a * np.sin(2 * np.pi * f * t) + a * 1e-4 * np.sin(2 * np.pi * (fs - 3 * f) * t)
    m = spectral_metrics(x + sigma * rng.standard_normal(n), fs, f)
    assert m["harmonics_dbc"][3] == pytest.approx(-80.0, abs=0.3)


def test_dynamic_test_meets_datasheet_table_3_8():
    # Datasheet column of Table 3.8: SNR 71.8 dB, THD -81 dB, SINAD 71.3 dB, SFDR 83 dBc,
    # ENOB 11.55 bits; defaults = Table 3.7 gain/offset errors, non-ideal LUT quantizer.
    assert DATASHEET_TABLE_3_8 == dict(snr_db=71.8, thd_db=-81.0, sinad_db=71.3,
                                       sfdr_db=83.0, enob_bits=11.55)
    for seed in (2017, 0, 3):
        m = adc_dynamic_test(AdcParams(inl_seed=seed), np.random.default_rng(seed))
        for key in ("snr_db", "thd_db", "sinad_db", "sfdr_db"):
            assert m[key] == pytest.approx(DATASHEET_TABLE_3_8[key], abs=1.5), (seed, key)
        assert m["enob_bits"] == pytest.approx(11.55, abs=0.25)


def test_default_noise_is_the_calibrated_one():
    assert calibrate_internal_noise_lsb_rms(AdcParams()) == pytest.approx(
        AdcParams().internal_noise_lsb_rms, abs=0.02)


def test_bad_inputs_name_the_parameter():
    with pytest.raises(ValueError, match="bits"):
        AdcParams(bits=1)
    with pytest.raises(ValueError, match=r"quantizer.*'round'"):
        AdcParams(quantizer="sigma_delta")
    with pytest.raises(ValueError, match="internal_noise_lsb_rms"):
        AdcParams(internal_noise_lsb_rms=-0.1)
    with pytest.raises(ValueError, match="dnl_min_lsb"):
        AdcParams(dnl_min_lsb=-1.0)
    with pytest.raises(ValueError, match="h2_dbc"):
        harmonic_gains_for_levels(10.0, -85.0)


@pytest.mark.parametrize("quantizer", ["nonideal_lut", "ideal_lut"])
def test_level_index_counts_as_a_binary_search(quantizer):
    """The grid lookup of the transition levels (``LevelIndex``) against numpy's binary
    search, on random voltages over and beyond the range and on every level, one ulp below
    and one ulp above it (where a cell lookup could be off by one)."""
    from drake_lvdt.adc.converter import level_index, quantize, transition_levels

    p = replace(AdcParams(), quantizer=quantizer)
    t = transition_levels(p)
    v = np.concatenate([np.random.default_rng(0).uniform(-1.0, 11.0, 100_000), t,
                        np.nextafter(t, -np.inf), np.nextafter(t, np.inf),
                        [p.input_min_v, p.input_max_v, -1e9, 1e9, np.nan]])
    expected = np.searchsorted(t, v, side="right")
    np.testing.assert_array_equal(level_index(p).count(v), expected)
    np.testing.assert_array_equal(quantize(v, p), expected)
    np.testing.assert_array_equal(quantize(v, p, levels=t), expected)


def test_frame_converter_is_the_per_sample_conversion_of_each_channel():
    """``AdcFrameConverter.frame_codes`` (the two converters as one array when their
    parameters agree) against ``convert`` of each channel with its own generator
    (seed, 10 + k, frame), for equal and for different converters."""
    from drake_lvdt.adc.adc_controller import AdcSchedule
    from drake_lvdt.adc.converter import convert
    from drake_lvdt.adc.sampler import AdcFrameConverter
    from drake_lvdt.numerics.streams import frame_rng

    schedule = AdcSchedule()
    n = schedule.samples_per_frame
    v = np.random.default_rng(3).uniform(-0.5, 10.5, 2 * n)
    for adc in ((AdcParams(), AdcParams()),
                (AdcParams(), replace(AdcParams(), gain_error_lsb=-3.0))):
        got = AdcFrameConverter(schedule, adc, seed=7).frame_codes(v, 12)
        for k in range(2):
            expected = convert(v[k * n:(k + 1) * n], adc[k], frame_rng(7, 10 + k, 12))
            np.testing.assert_array_equal(got[k * n:(k + 1) * n], expected)


@pytest.mark.parametrize("quantizer", ["nonideal_lut", "ideal_lut"])
def test_compiled_conversion_is_the_numpy_chain_bit_for_bit(quantizer):
    # Second formulation: the conversion chain of Section 3.3 as plain numpy array
    # expressions (eq. 3.32, gain and offset, noise, then searchsorted in the transition
    # levels), against the compiled per-sample loop of ``convert``, on random voltages
    # across and beyond the range, ADC-level noise, and the non-finite inputs.
    p = AdcParams(quantizer=quantizer, internal_noise_lsb_rms=0.7, gain_error_lsb=-1.3,
                  offset_error_lsb=0.6)
    rng = np.random.default_rng(41)
    v = np.concatenate([rng.uniform(-0.5, 10.5, 100_000), [np.nan, np.inf, -np.inf]])
    z = rng.standard_normal(v.size)
    g2, g3, g4 = p.harmonic_gains
    with np.errstate(invalid="ignore"):         # inf - inf at the non-finite inputs
        distorted = v + v * v * (g2 + v * (g3 + v * g4))
        y = p.input_min_v + (distorted - p.input_min_v) * (1.0 + p.gain_error_lsb
                                                           / p.max_code) \
            + p.offset_error_lsb * p.lsb_v
        y = y + p.internal_noise_lsb_rms * p.lsb_v * z
        codes = convert(v, p, standard_normal=z)
        assert np.array_equal(harmonic_distortion(v, p), distorted, equal_nan=True)
    assert codes.dtype == np.int64
    np.testing.assert_array_equal(codes, np.searchsorted(transition_levels(p), y, side="right"))


@pytest.mark.parametrize("windows", [None, ((1, 0.4e-3), (0, 1.2e-3), (2, 0.4e-3))])
def test_window_codes_are_the_frame_codes_of_the_window(windows):
    """``AdcFrameConverter.window_codes`` converts only up to the end of channel 0's window:
    its codes equal ``frame_codes`` over the window, bit for bit, with internal noise, two
    different converters and a window that does not start the frame (its noise draws follow
    the first channel's)."""
    from drake_lvdt.adc.adc_controller import AdcSchedule
    from drake_lvdt.adc.sampler import AdcFrameConverter

    schedule = AdcSchedule() if windows is None else AdcSchedule(windows=windows)
    adc = (AdcParams(internal_noise_lsb_rms=0.7),
           AdcParams(internal_noise_lsb_rms=0.7, gain_error_lsb=2.0))
    conv = AdcFrameConverter(schedule, adc, seed=3)
    ctx = conv.CreateDefaultContext()
    n = schedule.samples_per_frame
    volts = np.random.default_rng(5).uniform(0.0, 10.0, 2 * n)
    conv.get_input_port().FixValue(ctx, volts)
    window = schedule.window_slice(0)
    for t in (2e-3, 8e-3):
        ctx.SetTime(t)
        full = conv.GetOutputPort("frame_codes").Eval(ctx).reshape(2, n)
        got = conv.GetOutputPort("window_codes").Eval(ctx).reshape(2, -1)
        assert got.shape == (2, window.stop - window.start)
        assert np.array_equal(got, full[:, window])
