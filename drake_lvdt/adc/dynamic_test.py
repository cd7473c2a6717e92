"""Dynamic (FFT) test of the ADC, IEEE Std 1241 style (Section 2.3.1, Section 3.3, Table 3.8).

``spectral_metrics`` turns a record of codes into SNR, THD, SINAD, SFDR and ENOB (eq. 2.31);
``adc_dynamic_test`` builds the eq. 3.37 signal 5 + 4.9 sin(2 pi 3000 t) with ideal sampling,
converts it and measures it, as Fig. 3.28 does.

Method. If the record holds an integer number of signal cycles (coherent sampling: 3 kHz at
1 MSPS over any multiple of 1000 samples) the spectrum is taken with a rectangular window and
every tone sits in one bin. Otherwise a 4-term Blackman-Harris window (sidelobes -92 dB) is
used and each tone is the power summed over +-``lobe_bins`` bins around it. Harmonics
2..``n_harmonics + 1`` are folded into the first Nyquist zone (a harmonic at bin h k1 lands
at |h k1 - N round(h k1 / N)|); harmonics that fold onto DC or onto the fundamental are
skipped. DC (and its window lobe) is excluded everywhere. The noise is the power in all the
remaining bins, scaled up to the whole band 0..fs/2 to account for the excluded bins.

Number of harmonics: IEEE 1241 leaves it open; converter datasheets (TI's among them) commonly
sum the first nine harmonics, so we default to ``n_harmonics = 9`` (2nd..10th). The INL
pattern of eq. 3.34 produces weak odd harmonics of high order, so counting fewer of them
moves a little power from THD to SNR (with 2nd..6th, MATLAB's default, THD is 0.25 dB lower).

Exactly 3 kHz at 1 MSPS is coherent but not what IEEE 1241 asks for (cycles relatively prime
to N): the sampled phases repeat every 1000 samples, so the deterministic errors (quantisation,
INL) land on multiples of 1 kHz, partly on the harmonic bins, and with the small internal
noise little dithers them. For the default converter this makes THD ~0.4 dB worse and SNR
~0.3 dB better than at 2990 Hz (299 cycles in 100000 samples, relatively prime); both are
within the datasheet tolerances. The default stays at eq. 3.37's 3 kHz, which is also what the
Drake loop feeds the converter; pass ``frequency_hz=2990.0`` for the IEEE-conforming figure.
"""

from __future__ import annotations

import math

import numpy as np

from drake_lvdt.adc.converter import (TEST_AMPLITUDE_V, TEST_FREQUENCY_HZ, TEST_OFFSET_V,
                                      AdcParams, convert)
from drake_lvdt.validation import ParameterError, check_int_at_least, check_positive

# Table 3.8: ADS8638 datasheet and the dissertation's model (SFDR as a positive dBc).
DATASHEET_TABLE_3_8 = dict(snr_db=71.8, thd_db=-81.0, sinad_db=71.3, sfdr_db=83.0,
                           enob_bits=11.55)
DISSERTATION_TABLE_3_8 = dict(snr_db=72.2, thd_db=-81.05, sinad_db=71.6, sfdr_db=82.0,
                              enob_bits=11.61)


def eq_3_37_signal(t_s, offset_v=TEST_OFFSET_V, amplitude_v=TEST_AMPLITUDE_V,
                   frequency_hz=TEST_FREQUENCY_HZ):
    """y(t) = 5 + 4.9 sin(2 pi 3000 t) (eq. 3.37).

    Parameters
    ----------
    t_s : float or array_like
        Time(s), s.
    offset_v : float
        DC offset, V.
    amplitude_v : float
        Amplitude, V.
    frequency_hz : float
        Frequency, Hz.
    """
    return offset_v + amplitude_v * np.sin(2 * np.pi * frequency_hz * np.asarray(t_s))


def enob_bits(sinad_db):
    """ENOB = (SINAD - 1.76) / 6.02 (eq. 2.31).

    Parameters
    ----------
    sinad_db : float or array_like
        SINAD, dB.
    """
    return (np.asarray(sinad_db) - 1.76) / 6.02


def _blackman_harris(n):
    a = (0.35875, 0.48829, 0.14128, 0.01168)
    x = 2 * np.pi * np.arange(n) / n  # periodic form, for spectral analysis
    return a[0] - a[1] * np.cos(x) + a[2] * np.cos(2 * x) - a[3] * np.cos(3 * x)


def _fold(bin_index, n):
    """Alias a bin index of an N-point DFT into 0..N/2."""
    b = bin_index % n
    return min(b, n - b)


def spectral_metrics(codes, sample_rate_hz, signal_frequency_hz=None, n_harmonics=9,
                     window="auto", lobe_bins=6):
    """SNR, THD, SINAD (dB), SFDR (positive dBc) and ENOB (bits) of a single-tone record.

    ``signal_frequency_hz`` None: the largest non-DC peak. ``window``: "auto" (rectangular if
    the record is coherent, else Blackman-Harris), "rect" or "blackman_harris". Returns a
    dict with snr_db, thd_db, sinad_db, sfdr_db, enob_bits and the details used
    (fundamental_bin, harmonic_bins, coherent, window).

    Parameters
    ----------
    codes : array_like
        The record of codes (at least 64).
    sample_rate_hz : float
        Sample rate of the record, Hz.
    signal_frequency_hz : float or None
        Frequency of the tone, Hz; None: the largest non-DC peak.
    n_harmonics : int
        Number of harmonics counted (2nd .. n_harmonics + 1).
    window : str
        "auto" (rectangular if the record is coherent, else Blackman-Harris), "rect" or
        "blackman_harris".
    lobe_bins : int
        Half-width of a tone's lobe under the Blackman-Harris window, bins.
    """
    x = np.asarray(codes, dtype=float).ravel()
    n = x.size
    check_int_at_least("len(codes)", n, 64)
    check_positive("sample_rate_hz", sample_rate_hz, "Hz")
    check_int_at_least("n_harmonics", n_harmonics, 1)
    x = x - x.mean()

    cycles = None if signal_frequency_hz is None else signal_frequency_hz * n / sample_rate_hz
    coherent = cycles is not None and abs(cycles - round(cycles)) < 1e-6 and 0 < round(cycles)
    if window == "auto":
        window = "rect" if coherent else "blackman_harris"
    if window not in ("rect", "blackman_harris"):
        raise ParameterError("window", window, "is unknown: choose one of 'auto', 'rect', "
                             "'blackman_harris'")
    half = 0 if window == "rect" else int(lobe_bins)
    w = np.ones(n) if window == "rect" else _blackman_harris(n)

    spectrum = np.abs(np.fft.rfft(x * w)) ** 2
    spectrum[1:(n + 1) // 2] *= 2.0  # one-sided power (DC and Nyquist bins once)
    n_bins = spectrum.size

    # Fundamental bin.
    if cycles is not None and window == "rect":
        k1 = int(round(cycles))
    elif cycles is not None:
        k0 = int(round(cycles))
        lo, hi = max(k0 - half, 1), min(k0 + half + 1, n_bins)
        k1 = lo + int(np.argmax(spectrum[lo:hi]))
    else:
        k1 = half + 1 + int(np.argmax(spectrum[half + 1:]))
    if not 0 < k1 < n_bins:
        raise ParameterError("signal bin", k1, f"is outside 1..{n_bins - 1}")

    used = np.zeros(n_bins, dtype=bool)

    def lobe(center):
        return slice(max(center - half, 0), min(center + half + 1, n_bins))

    used[lobe(0)] = True  # DC
    fundamental_power = spectrum[lobe(k1)].sum()
    used[lobe(k1)] = True

    # Harmonics, folded; skip those landing on DC/fundamental or on an earlier harmonic.
    harmonic_bins, harmonic_powers, harmonic_orders = [], [], []
    exact = cycles if cycles is not None else float(k1)
    for h in range(2, n_harmonics + 2):
        kh = _fold(int(round(h * exact)), n)
        if window != "rect":  # refine to the local peak within the lobe
            s = lobe(kh)
            kh = s.start + int(np.argmax(spectrum[s]))
        if abs(kh) <= half or abs(kh - k1) <= 2 * half or kh in harmonic_bins:
            continue
        s = lobe(kh)
        harmonic_powers.append(spectrum[s][~used[s]].sum())
        used[s] = True
        harmonic_bins.append(kh)
        harmonic_orders.append(h)
    harmonic_power = float(np.sum(harmonic_powers))

    noise_mask = ~used
    # Scale the noise from the bins it was measured in to the whole band (bins 1..N/2; for the
    # window its lobes around DC and the tones hold noise too).
    noise_power = spectrum[noise_mask].sum() * (n_bins - 1) / max(noise_mask[1:].sum(), 1)

    # Largest spur: a harmonic, or any other bin/lobe outside DC and the fundamental.
    others = spectrum.copy()
    others[used] = 0.0
    j = int(np.argmax(others))
    spur = max([others[lobe(j)].sum()] + harmonic_powers)

    snr = 10 * np.log10(fundamental_power / noise_power)
    thd = 10 * np.log10(harmonic_power / fundamental_power)
    sinad = 10 * np.log10(fundamental_power / (noise_power + harmonic_power))
    sfdr = 10 * np.log10(fundamental_power / spur)
    return dict(snr_db=float(snr), thd_db=float(thd), sinad_db=float(sinad),
                sfdr_db=float(sfdr), enob_bits=float(enob_bits(sinad)),
                harmonics_dbc={h: float(10 * np.log10(max(ph, 1e-300) / fundamental_power))
                               for h, ph in zip(harmonic_orders, harmonic_powers)},
                fundamental_bin=k1, harmonic_bins=harmonic_bins, coherent=bool(coherent),
                window=window)


def adc_dynamic_test(params: AdcParams = AdcParams(), rng=None, n_samples=100_000,
                     offset_v=TEST_OFFSET_V, amplitude_v=TEST_AMPLITUDE_V,
                     frequency_hz=TEST_FREQUENCY_HZ, n_harmonics=9, return_codes=False):
    """Table 3.8's test (Fig. 3.28): eq. 3.37 ideally sampled at ``params.sample_rate_hz``.

    ``n_samples`` = 100000 at 1 MSPS holds exactly 300 cycles of 3 kHz (coherent). ``rng``
    defaults to ``np.random.default_rng(0)``. Returns the ``spectral_metrics`` dict (and
    the codes as ``codes`` if ``return_codes``).

    Parameters
    ----------
    params : AdcParams
        The converter.
    rng : numpy.random.Generator or None
        Generator of the internal noise; None: ``np.random.default_rng(0)``.
    n_samples : int
        Length of the record, samples (at least 64).
    offset_v : float
        DC offset of the test signal, V.
    amplitude_v : float
        Amplitude of the test signal, V.
    frequency_hz : float
        Frequency of the test signal, Hz.
    n_harmonics : int
        Number of harmonics counted (``spectral_metrics``).
    return_codes : bool
        Also return the codes (as ``codes``).
    """
    check_int_at_least("n_samples", n_samples, 64)
    if rng is None:
        rng = np.random.default_rng(0)
    t = np.arange(n_samples) / params.sample_rate_hz
    codes = convert(eq_3_37_signal(t, offset_v, amplitude_v, frequency_hz), params, rng)
    out = spectral_metrics(codes, params.sample_rate_hz, frequency_hz, n_harmonics)
    if return_codes:
        out["codes"] = codes
    return out


def calibrate_internal_noise_lsb_rms(params: AdcParams = AdcParams(), target_snr_db=71.8,
                                     n_samples=100_000, n_records=4, seed=0,
                                     frequency_hz=TEST_FREQUENCY_HZ):
    """Internal noise (LSB rms) that brings the eq. 3.37 test to ``target_snr_db``.

    The noise floor without internal noise, P0 (quantisation plus the noise-like part of the
    INL pattern), is measured with the converter itself; Gaussian noise adds in power, so
    sigma^2 = S / 10^(SNR/10) - P0 (in LSB^2 of the codes). A few seeds are averaged because
    with 3 kHz at 1 MSPS the deterministic floor depends on the sampled phases; a tiny
    dither (0.02 LSB) keeps it representative. Returns 0 if the floor already exceeds the
    target.

    Parameters
    ----------
    params : AdcParams
        The converter.
    target_snr_db : float
        SNR wanted, dB.
    n_samples : int
        Length of each record, samples.
    n_records : int
        Number of records (seeds) averaged.
    seed : int
        Seed of the first record (the others follow it).
    frequency_hz : float
        Frequency of the test signal, Hz.
    """
    from dataclasses import replace

    dither = 0.02
    p0 = replace(params, internal_noise_lsb_rms=dither)
    s_power = 0.5 * _fundamental_amplitude_lsb(params, TEST_OFFSET_V, TEST_AMPLITUDE_V) ** 2
    floors = [s_power / 10 ** (adc_dynamic_test(p0, np.random.default_rng(seed + r), n_samples,
                                                frequency_hz=frequency_hz)["snr_db"] / 10)
              for r in range(n_records)]
    n0 = float(np.mean(floors)) - dither**2
    need = s_power / 10 ** (target_snr_db / 10) - n0
    return math.sqrt(need) if need > 0 else 0.0


def _fundamental_amplitude_lsb(params: AdcParams, offset_v, amplitude_v):
    from drake_lvdt.adc.converter import harmonic_levels_dbc
    a1 = harmonic_levels_dbc(params.harmonic_gains, offset_v, amplitude_v)["a1_v"]
    return a1 * (1 + params.gain_error_lsb / params.max_code) / params.lsb_v
