"""Behavioural model of an ADS8638-like 12-bit SAR ADC (Section 3.3, Tables 3.6-3.8).

Vectorised over any array of samples and memoryless per sample (given the random draws), so a
Drake system can store a frame of analog samples and convert it in one call. The per-sample
chain is compiled (numba, ``docs/performance.md``): each step is a scalar function written
once and used both as a numpy ufunc (``harmonic_distortion``, ``gain_offset_error``) and
inside the compiled loop of ``convert``, with the same floating-point operations in the same
order as numpy's, so the codes are the same bits either way (``tests/test_adc_converter.py``).
The conversion chain follows Figs. 3.17-3.23 in the dissertation's order:

    input stage (1 Mohm) -> crosstalk (eqs. 3.29-3.31) -> channel select      [caller, per frame]
    -> harmonic distortion (eq. 3.32) -> gain & offset error -> internal noise -> quantizer

The first line acts on the 8-channel vector and belongs to the caller (``apply_crosstalk``
helps); ``convert`` does the rest on the selected channel's samples.

Conventions (eq. 2.29): ``LSB = FSR / (2^n - 1)``; code k's ideal mid-step voltage is
``input_min_v + k LSB``; the ideal transition from code k-1 to k is at ``(k - 1/2) LSB``;
codes are clipped to ``[0, 2^n - 1]``.

Harmonic distortion: which scaling makes Table 3.7's gains meaningful
--------------------------------------------------------------------
Read as ``y = x + g2 x^2 + g3 x^3 + g4 x^4`` with x the *absolute* input in volts (0-10 V),
the printed gains (7.8773e-8, -2.5298e-6, -8.5044e-10) give, for the eq. 3.37 test signal
5 + 4.9 sin(wt), a 2nd harmonic at -80.6 dBc (almost all from the cubic term acting on the
5 V offset, 3 c g3, through sin^2 of eq. 3.32), a 3rd at -96.3 dBc and a 4th far below:
THD = -80.5 dB, SFDR = 80.6 dBc. That is close to the dissertation's -81.05 dB, so absolute
volts is the reading that makes the printed numbers meaningful (with x in codes, in
normalised full scale or as the AC part alone they are tens of dB off). But the datasheet
asks for THD -81 dB *and* SFDR 83 dBc, which needs the distortion split between the 2nd and
3rd harmonics. ``harmonic_gains_for_levels`` solves, in closed form, for the (g2, g3) that put
the 2nd and 3rd harmonics at chosen levels for a chosen test signal (g4 kept as printed);
the defaults below use 2nd = -83 dBc, 3rd = -85.3 dBc (THD -81.0 dB, SFDR 83 dBc), keeping
the printed signs (the cubic is compressive, g3 < 0).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numba
import numpy as np

from drake_lvdt.validation import (ParameterError, check_choice, check_int_at_least, check_nonnegative,
                                   check_positive, check_range)

QUANTIZERS = ("round", "ideal_lut", "nonideal_lut")

# Table 3.7 as printed (volts form, see module docstring).
DISSERTATION_HARMONIC_GAINS = (7.8773e-8, -2.5298e-6, -8.5044e-10)

# The eq. 3.37 test signal: y(t) = 5 + 4.9 sin(2 pi 3000 t).
TEST_OFFSET_V = 5.0
TEST_AMPLITUDE_V = 4.9
TEST_FREQUENCY_HZ = 3000.0

# Harmonic levels chosen to meet the datasheet (Table 3.6): SFDR 83 dBc set by the 2nd,
# 3rd chosen so that THD = 10 log10(10^-8.3 + 10^-8.53) = -81.0 dB.
DEFAULT_H2_DBC = -83.0
DEFAULT_H3_DBC = -85.3


# ----------------------------------------------------------------------------------------
# Harmonic distortion (Section 3.3.3)

def _harmonic_coefficients(offset_v, amplitude_v):
    """Linear map from (g2, g3, g4) to the signed Fourier coefficients of the distortion.

    With x = c + a sin(wt) and the power-reduction identities of eq. 3.32,
    y = x + g2 x^2 + g3 x^3 + g4 x^4 = DC + A1 sin(wt) + B2 cos(2wt) + B3 sin(3wt) + B4 cos(4wt):
      A1 = a [1 + 2c g2 + (3c^2 + 3a^2/4) g3 + (4c^3 + 3c a^2) g4]
      B2 = -(a^2/2) [g2 + 3c g3 + (6c^2 + a^2) g4]
      B3 = -(a^3/4) [g3 + 4c g4]
      B4 = (a^4/8) g4
    Returns (rows, base): [A1, B2, B3, B4] = base + rows @ [g2, g3, g4].
    """
    c, a = float(offset_v), float(amplitude_v)
    rows = np.array([
        [2 * c * a, (3 * c**2 + 0.75 * a**2) * a, (4 * c**3 + 3 * c * a**2) * a],
        [-a**2 / 2, -1.5 * c * a**2, -(6 * c**2 + a**2) * a**2 / 2],
        [0.0, -a**3 / 4, -c * a**3],
        [0.0, 0.0, a**4 / 8],
    ])
    base = np.array([a, 0.0, 0.0, 0.0])
    return rows, base


def harmonic_levels_dbc(gains, offset_v=TEST_OFFSET_V, amplitude_v=TEST_AMPLITUDE_V):
    """Closed-form 2nd, 3rd, 4th harmonic levels (dBc) and THD (dB) of the polynomial.

    ``gains`` = (g2 [1/V], g3 [1/V^2], g4 [1/V^3]) in the absolute-volts form. Returns a dict
    with ``h2_dbc``, ``h3_dbc``, ``h4_dbc``, ``thd_db``, ``sfdr_dbc`` (positive) and the
    fundamental amplitude ``a1_v``.

    Parameters
    ----------
    gains : tuple of float
        (g2 [1/V], g3 [1/V^2], g4 [1/V^3]) in the absolute-volts form.
    offset_v : float
        DC offset c of the test signal c + a sin(wt), V.
    amplitude_v : float
        Amplitude a of the test signal, V.
    """
    rows, base = _harmonic_coefficients(offset_v, amplitude_v)
    a1, b2, b3, b4 = base + rows @ np.asarray(gains, dtype=float)
    h = np.abs([b2, b3, b4]) / abs(a1)
    with np.errstate(divide="ignore"):
        h_db = 20 * np.log10(h)
    return dict(a1_v=abs(a1), h2_dbc=h_db[0], h3_dbc=h_db[1], h4_dbc=h_db[2],
                thd_db=10 * np.log10(np.sum(h**2)), sfdr_dbc=-np.max(h_db))


def harmonic_gains_for_levels(h2_dbc, h3_dbc, offset_v=TEST_OFFSET_V,
                              amplitude_v=TEST_AMPLITUDE_V,
                              gain_4th_per_v3=DISSERTATION_HARMONIC_GAINS[2],
                              h2_sign=1.0, h3_sign=1.0):
    """(g2 [1/V], g3 [1/V^2]) giving 2nd/3rd harmonics at ``h2_dbc``/``h3_dbc`` (eq. 3.32).

    Calibration of Fig. 3.20's gains for the test signal ``offset_v + amplitude_v sin(wt)``,
    in the absolute-volts form y = x + g2 x^2 + g3 x^3 + g4 x^4 (module docstring). Imposing
    B2 = s2 10^(h2/20) A1 and B3 = s3 10^(h3/20) A1 on the coefficients of
    ``_harmonic_coefficients`` is linear in (g2, g3) once g4 is fixed, because A1 itself is
    linear in the gains: an exact 2x2 solve, no iteration. The signs s2, s3 default to those
    of the printed Table 3.7 gains (B2 > 0, B3 > 0, i.e. compressive g3 < 0).

    Parameters
    ----------
    h2_dbc : float
        Wanted 2nd-harmonic level, dBc, -300..-1.
    h3_dbc : float
        Wanted 3rd-harmonic level, dBc, -300..-1.
    offset_v : float
        DC offset of the test signal, V.
    amplitude_v : float
        Amplitude of the test signal, V (positive).
    gain_4th_per_v3 : float
        The fixed quartic gain g4, 1/V^3.
    h2_sign : float
        Sign s2 of the 2nd harmonic's coefficient B2 relative to A1.
    h3_sign : float
        Sign s3 of the 3rd harmonic's coefficient B3 relative to A1.
    """
    for name, v in (("h2_dbc", h2_dbc), ("h3_dbc", h3_dbc)):
        check_range(name, v, -300.0, -1.0, "dBc")
    check_positive("amplitude_v", amplitude_v, "V")
    rows, base = _harmonic_coefficients(offset_v, amplitude_v)
    g4 = float(gain_4th_per_v3)
    r2 = math.copysign(10 ** (h2_dbc / 20), h2_sign)
    r3 = math.copysign(10 ** (h3_dbc / 20), h3_sign)
    # (B_h - r_h A1) = 0 for h = 2, 3, written as M [g2, g3] = rhs.
    lhs = np.array([rows[1, :2] - r2 * rows[0, :2], rows[2, :2] - r3 * rows[0, :2]])
    rhs = np.array([r2 * (base[0] + rows[0, 2] * g4) - rows[1, 2] * g4,
                    r3 * (base[0] + rows[0, 2] * g4) - rows[2, 2] * g4])
    g2, g3 = np.linalg.solve(lhs, rhs)
    return float(g2), float(g3)


_DEFAULT_G2, _DEFAULT_G3 = harmonic_gains_for_levels(DEFAULT_H2_DBC, DEFAULT_H3_DBC)


# ----------------------------------------------------------------------------------------
# Parameters

@dataclass(frozen=True)
class AdcParams:
    """ADS8638-like converter (Tables 3.6-3.7).

    Defaults: Table 3.7's gain error (2 LSB) and offset error (-0.8 LSB), the non-ideal LUT
    quantizer with Table 3.6's INL/DNL bounds generated as in eqs. 3.33-3.36 (W_n = 1), the
    harmonic gains calibrated to the datasheet (module docstring), and
    ``internal_noise_lsb_rms`` calibrated (``dynamic_test.calibrate_internal_noise_lsb_rms``)
    so that the eq. 3.37 test of Table 3.8 gives the datasheet SNR of 71.8 dB: 0.05 LSB rms.

    Why so little, and not Table 3.7's 0.33 LSB: the error budget at SNR = 71.8 dB for a
    4.9 V peak sine (1419 LSB rms) is 0.365 LSB rms. Quantisation takes 1/sqrt(12) =
    0.289 LSB of it, and the INL pattern of eq. 3.34 scaled to fill the Table 3.6 bounds
    adds about 0.25 LSB rms of deterministic, noise-like error (its sines of 16 and more
    cycles over the range scatter the error over hundreds of harmonics): together they
    already give SNR ~71.4 dB in an IEEE 1241 test at a frequency relatively prime to the
    sample rate, and ~71.9 dB at exactly 3 kHz (only 1000 distinct phases, part of the
    deterministic error folds onto the harmonic bins). Gaussian noise of 0.33 LSB rms on
    top would give ~69 dB; the dissertation reports 72.2 dB *with* "0.33 LSB", so its figure
    cannot be an rms in LSB (likely a Simulink band-limited-white-noise "power" setting).
    To model a quieter INL and more internal noise, lower the INL bounds or weight the
    high-frequency terms down with ``inl_weights`` and recalibrate.

    Parameters
    ----------
    bits : int
        Resolution n, bits, 2..24.
    input_min_v : float
        Lowest input of the range, V.
    input_max_v : float
        Highest input of the range, V.
    sample_rate_hz : float
        Conversion rate, Hz, 1e3..1e6.
    channels : int
        Number of multiplexed input channels.
    input_resistance_ohm : float
        Resistance of the input stage, ohm (Fig. 3.17).
    crosstalk_db : float
        Crosstalk between every pair of channels, dB, -400..0 (Table 3.6).
    gain_2nd_per_v : float
        Quadratic harmonic gain g2 of eq. 3.32 (absolute-volts form), 1/V.
    gain_3rd_per_v2 : float
        Cubic harmonic gain g3, 1/V^2.
    gain_4th_per_v3 : float
        Quartic harmonic gain g4, 1/V^3.
    gain_error_lsb : float
        Gain error: the shift of the full-scale point, LSB.
    offset_error_lsb : float
        Offset error: the shift of every code, LSB.
    internal_noise_lsb_rms : float
        Gaussian internal noise, LSB rms, white per sample.
    quantizer : str
        "round", "ideal_lut" or "nonideal_lut" (:data:`QUANTIZERS`, Fig. 3.23).
    inl_seed : int
        Seed of the INL pattern's noise.
    inl_min_lsb : float
        Lowest INL, LSB, -10..0 (Table 3.6).
    inl_max_lsb : float
        Highest INL, LSB, 0..10.
    dnl_min_lsb : float
        Lowest DNL, LSB, -0.99..0.
    dnl_max_lsb : float
        Highest DNL, LSB, 0..0.99.
    inl_noise_fraction : float
        RMS of the Gaussian noise added to the normalised INL pattern (peak 1).
    inl_weights : tuple of float or None
        Weights W_0..W_{n-1} of eqs. 3.33-3.34, one per bit; None: all 1.
    """

    bits: int = 12
    input_min_v: float = 0.0
    input_max_v: float = 10.0
    sample_rate_hz: float = 1e6
    channels: int = 8
    input_resistance_ohm: float = 1e6      # input stage, Section 3.3.1 / Fig. 3.17
    crosstalk_db: float = -110.0           # Table 3.6; CT_g = 10^(dB/20) = 3.1623e-6
    gain_2nd_per_v: float = _DEFAULT_G2    # harmonic gains, absolute-volts form
    gain_3rd_per_v2: float = _DEFAULT_G3
    gain_4th_per_v3: float = DISSERTATION_HARMONIC_GAINS[2]
    gain_error_lsb: float = 2.0            # Table 3.7: error at the full-scale point
    offset_error_lsb: float = -0.8         # Table 3.7
    internal_noise_lsb_rms: float = 0.05   # calibrated, see class docstring
    quantizer: str = "nonideal_lut"        # one of QUANTIZERS (Fig. 3.23)
    inl_seed: int = 2017
    inl_min_lsb: float = -0.9              # Table 3.6
    inl_max_lsb: float = 0.9
    dnl_min_lsb: float = -0.5
    dnl_max_lsb: float = 0.9
    inl_noise_fraction: float = 0.05       # "a small amount of noise", of the normalised INL
    inl_weights: tuple | None = None       # W_0..W_{n-1} of eqs. 3.33-3.34; None: all 1

    def __post_init__(self):
        check_int_at_least("bits", self.bits, 2)
        check_range("bits", self.bits, 2, 24)
        if not (math.isfinite(self.input_min_v) and math.isfinite(self.input_max_v)
                and self.input_min_v < self.input_max_v):
            raise ParameterError("input_min_v", self.input_min_v,
                                 f"is invalid: must be finite and below input_max_v = "
                                 f"{self.input_max_v} V", "V")
        # ADS8638: up to 1 MSPS (Table 3.6); the model's schedule needs whole microseconds
        # per frame only, so slower clocks down to 1 kSPS are allowed.
        check_range("sample_rate_hz", self.sample_rate_hz, 1e3, 1e6, "Hz")
        check_int_at_least("channels", self.channels, 1)
        check_positive("input_resistance_ohm", self.input_resistance_ohm, "ohm")
        check_range("crosstalk_db", self.crosstalk_db, -400.0, 0.0, "dB")
        for name in ("gain_2nd_per_v", "gain_3rd_per_v2", "gain_4th_per_v3",
                     "gain_error_lsb", "offset_error_lsb"):
            if not math.isfinite(getattr(self, name)):
                raise ParameterError(name, getattr(self, name), "is invalid: must be finite")
        check_nonnegative("internal_noise_lsb_rms", self.internal_noise_lsb_rms, "LSB")
        check_choice("quantizer", self.quantizer, QUANTIZERS)
        check_int_at_least("inl_seed", self.inl_seed, 0)
        check_range("inl_min_lsb", self.inl_min_lsb, -10.0, 0.0, "LSB")
        check_range("inl_max_lsb", self.inl_max_lsb, 0.0, 10.0, "LSB")
        # |DNL| < 1 keeps every code (no missing codes, Section 3.3.5 item 1).
        check_range("dnl_min_lsb", self.dnl_min_lsb, -0.99, 0.0, "LSB")
        check_range("dnl_max_lsb", self.dnl_max_lsb, 0.0, 0.99, "LSB")
        check_nonnegative("inl_noise_fraction", self.inl_noise_fraction)
        if self.inl_weights is not None:
            w = self.inl_weights
            if not isinstance(w, tuple) or len(w) != self.bits:
                raise ParameterError("inl_weights", w, f"is invalid: must be None or a tuple of "
                                     f"bits = {self.bits} weights W_0..W_{self.bits - 1}")

    @property
    def full_scale_v(self) -> float:
        return self.input_max_v - self.input_min_v

    @property
    def max_code(self) -> int:
        return 2**self.bits - 1

    @property
    def lsb_v(self) -> float:
        return self.full_scale_v / self.max_code  # eq. 2.29

    @property
    def crosstalk_gain(self) -> float:
        # -110 dB -> 3.1623e-6. Table 3.7 prints 3.1623e-5, which is 10^(-90/20): a factor-10
        # slip in the dissertation; crosstalk_db = -90 reproduces the printed gain.
        return 10 ** (self.crosstalk_db / 20)

    @property
    def harmonic_gains(self):
        return (self.gain_2nd_per_v, self.gain_3rd_per_v2, self.gain_4th_per_v3)


# ----------------------------------------------------------------------------------------
# Input stage and crosstalk (Sections 3.3.1-3.3.2)

def input_current_a(volts, params: AdcParams = AdcParams()):
    """Current the 1 Mohm input stage (Fig. 3.17) draws from the source at ``volts``.

    Parameters
    ----------
    volts : float or array_like
        Source voltage(s), V.
    params : AdcParams
        The converter (its input resistance).
    """
    return np.asarray(volts, dtype=float) / params.input_resistance_ohm


def crosstalk_matrix(params: AdcParams = AdcParams()) -> np.ndarray:
    """CT_M of eq. 3.29: ones on the diagonal, CT_g between every pair of channels.

    Parameters
    ----------
    params : AdcParams
        The converter (its channels and crosstalk).
    """
    n = params.channels
    ct = np.full((n, n), params.crosstalk_gain)
    np.fill_diagonal(ct, 1.0)
    return ct


def apply_crosstalk(channel_volts, params: AdcParams = AdcParams()):
    """Eqs. 3.30-3.31 on ``channel_volts`` of shape (..., channels).

    Parameters
    ----------
    channel_volts : array_like
        Input voltages, V, shape (..., channels).
    params : AdcParams
        The converter.
    """
    v = np.asarray(channel_volts, dtype=float)
    if v.shape[-1] != params.channels:
        raise ParameterError("channel_volts", f"{v.shape[-1]} channels",
                             f"is invalid: the last axis must hold channels = {params.channels}")
    return v @ crosstalk_matrix(params).T


# ----------------------------------------------------------------------------------------
# Analog impairments (Sections 3.3.3-3.3.4)

@numba.vectorize(["float64(float64, float64, float64, float64)"], cache=True)
def _distorted(x, g2, g3, g4):
    return x + x * x * (g2 + x * (g3 + x * g4))  # eq. 3.32, Horner


@numba.vectorize(["float64(float64, float64, float64, float64)"], cache=True)
def _gain_offset(v, vmin, slope, offset_v):
    return vmin + (v - vmin) * slope + offset_v


def harmonic_distortion(volts, params: AdcParams = AdcParams()):
    """y = x + g2 x^2 + g3 x^3 + g4 x^4 on the absolute input in volts (Fig. 3.20, eq. 3.32).

    Parameters
    ----------
    volts : float or array_like
        Absolute input voltage(s), V.
    params : AdcParams
        The converter (its harmonic gains).
    """
    return _distorted(np.asarray(volts, dtype=float), *params.harmonic_gains)


def gain_offset_error(volts, params: AdcParams = AdcParams()):
    """Gain and offset errors in LSB (Fig. 3.21, Fig. 2.32).

    The gain error moves the full-scale point by ``gain_error_lsb`` (slope 1 + e_g/(2^n - 1)
    about ``input_min_v``); the offset error then shifts every code by ``offset_error_lsb``.

    Parameters
    ----------
    volts : float or array_like
        Input voltage(s), V.
    params : AdcParams
        The converter (its gain and offset errors).
    """
    return _gain_offset(np.asarray(volts, dtype=float), *_gain_offset_args(params))


def _gain_offset_args(params: AdcParams):
    """(input_min_v, slope, offset [V]) of ``gain_offset_error``."""
    return (params.input_min_v, 1.0 + params.gain_error_lsb / params.max_code,
            params.offset_error_lsb * params.lsb_v)


def internal_noise_v(shape, params: AdcParams = AdcParams(), rng=None, standard_normal=None):
    """Gaussian internal noise in volts, ``internal_noise_lsb_rms`` LSB rms, white per sample.

    Draws come from ``standard_normal`` (an array of N(0, 1) draws of ``shape``, e.g. from a
    Drake ``RandomSource``) if given, else from the numpy Generator ``rng``.

    Parameters
    ----------
    shape : tuple of int
        Shape of the noise array.
    params : AdcParams
        The converter (its internal noise).
    rng : numpy.random.Generator or None
        Generator of the draws when ``standard_normal`` is None.
    standard_normal : array_like or None
        N(0, 1) draws of ``shape``; None: drawn from ``rng``.
    """
    z = _standard_draws(shape, params, rng, standard_normal)
    sigma_v = params.internal_noise_lsb_rms * params.lsb_v
    return np.zeros(shape) if z is None else sigma_v * z


def _standard_draws(shape, params: AdcParams, rng, standard_normal):
    """The N(0, 1) draws of ``internal_noise_v``, checked (None without internal noise)."""
    if params.internal_noise_lsb_rms * params.lsb_v == 0.0:
        return None
    if standard_normal is not None:
        z = np.asarray(standard_normal, dtype=float)
        if z.shape != tuple(shape):
            raise ParameterError("standard_normal", f"shape {z.shape}",
                                 f"is invalid: expected shape {tuple(shape)}")
    else:
        if not isinstance(rng, np.random.Generator):
            raise ParameterError("rng", rng, f"is invalid: must be a numpy.random.Generator "
                                 f"when internal_noise_lsb_rms = "
                                 f"{params.internal_noise_lsb_rms} > 0")
        z = rng.standard_normal(shape)
    return z


# ----------------------------------------------------------------------------------------
# INL / DNL and transition levels (Section 3.3.5, eqs. 3.33-3.36)

def generate_inl_dnl(params: AdcParams = AdcParams()):
    """Seeded INL and DNL tables in LSB (eqs. 3.33-3.36), within the Table 3.6 bounds.

    INL is defined at the 2^n - 1 code transitions k = 1..2^n - 1 (eq. 3.33's range):
      1. eqs. 3.33-3.34: sum_{m=0}^{n-1} W_m sin(2^(m+1) pi k / (2^n - 1)), sines of doubling
         frequency (1, 2, 4, ... cycles over the range), the periodic bit-weight pattern of a
         SAR converter with equal bit weights;
      2. normalised to a peak of 1; Gaussian noise of ``inl_noise_fraction`` rms added
         (seeded by ``inl_seed``);
      3. the end-point line removed, so INL is the end-point INL of Fig. 2.33b (gain and
         offset errors stay exactly the separate parameters);
      4. scaled by the largest factor that keeps INL in [inl_min, inl_max] *and*
         DNL = diff(INL) (eq. 3.36) in [dnl_min, dnl_max]; both are linear in the factor, so
         the bounds hold exactly and |DNL| < 1 (no missing codes) is guaranteed.
    Returns (inl_lsb of length 2^n - 1, dnl_lsb of length 2^n - 2 for codes 1..2^n - 2).

    Parameters
    ----------
    params : AdcParams
        The converter (its bits, INL/DNL bounds, seed, noise fraction and weights).
    """
    return _inl_dnl_cached(params.bits, params.inl_seed, params.inl_min_lsb,
                           params.inl_max_lsb, params.dnl_min_lsb, params.dnl_max_lsb,
                           params.inl_noise_fraction, params.inl_weights)


@functools.lru_cache(maxsize=64)
def _inl_dnl_cached(bits, seed, inl_min, inl_max, dnl_min, dnl_max, noise_fraction, weights):
    m_codes = 2**bits - 1
    k = np.arange(1, m_codes + 1)
    w = np.ones(bits) if weights is None else np.asarray(weights, dtype=float)
    inl = np.zeros(m_codes)
    for n in range(bits):  # eq. 3.33 (n = 0) and eq. 3.34 (n = 1..N-1)
        inl += w[n] * np.sin(2.0 ** (n + 1) * np.pi * k / m_codes)
    peak = np.max(np.abs(inl))
    inl = inl / peak if peak > 0 else inl
    inl = inl + noise_fraction * np.random.default_rng(seed).standard_normal(m_codes)
    inl = inl - (inl[0] + (inl[-1] - inl[0]) * (k - 1) / (m_codes - 1))  # end-point fit
    dnl = np.diff(inl)  # eq. 3.36
    limits = [np.inf]
    for lo, hi, v in ((inl_min, inl_max, inl), (dnl_min, dnl_max, dnl)):
        if v.max() > 0:
            limits.append(hi / v.max())
        if v.min() < 0:
            limits.append(lo / v.min())
    scale = min(limits)
    if not np.isfinite(scale):
        scale = 0.0
    inl, dnl = inl * scale, np.diff(inl * scale)
    inl.setflags(write=False)
    dnl.setflags(write=False)
    return inl, dnl


def transition_levels(params: AdcParams = AdcParams()) -> np.ndarray:
    """The 2^n - 1 code transition voltages T_1..T_{2^n-1} of the selected quantizer.

    Ideal: T_k = input_min_v + (k - 1/2) LSB. Non-ideal LUT: T_k shifted by INL_k LSB
    (``generate_inl_dnl``), so code k's width is (1 + DNL_k) LSB. Cached per parameter set
    (the table is generated once per converter) and returned read-only.

    Parameters
    ----------
    params : AdcParams
        The converter (its quantizer, range and INL).
    """
    return _levels_cached(params if params.quantizer == "nonideal_lut"
                          else _ideal_key(params))


def _ideal_key(params: AdcParams):
    # Ideal levels depend only on bits and range: share one cache entry.
    return (params.bits, params.input_min_v, params.input_max_v)


@functools.lru_cache(maxsize=64)
def _levels_cached(key):
    if isinstance(key, AdcParams):
        p = key
        inl, _ = generate_inl_dnl(p)
        bits, vmin, vmax = p.bits, p.input_min_v, p.input_max_v
    else:
        (bits, vmin, vmax), inl = key, 0.0
    m_codes = 2**bits - 1
    lsb = (vmax - vmin) / m_codes
    levels = vmin + (np.arange(1, m_codes + 1) - 0.5 + inl) * lsb
    levels.setflags(write=False)
    return levels


# ----------------------------------------------------------------------------------------
# Quantizer and conversion (Fig. 3.23)

def quantize(volts, params: AdcParams = AdcParams(), levels=None):
    """Codes in [0, 2^n - 1] (int64) for already-impaired voltages.

    "round": ideal rounding to the nearest code. "ideal_lut" / "nonideal_lut": lookup in the
    transition levels (the LUT with interpolation disabled): code = number of T_k <= v,
    through :class:`LevelIndex` for the cached table of ``params``.

    Parameters
    ----------
    volts : float or array_like
        Impaired voltage(s), V.
    params : AdcParams
        The converter (its quantizer).
    levels : array_like or None
        Transition levels T_1..T_{2^n-1}, V; None: the cached table of ``params``.
    """
    v = np.asarray(volts, dtype=float)
    if params.quantizer == "round":
        u = np.rint((v - params.input_min_v) / params.lsb_v)
        return np.clip(u, 0, params.max_code).astype(np.int64)
    if levels is None:
        return level_index(params).count(v)
    t = np.asarray(levels, dtype=float)
    if t.shape != (params.max_code,):
        raise ParameterError("transition_levels", f"shape {t.shape}",
                             f"is invalid: must have shape ({params.max_code},)")
    return np.searchsorted(t, v, side="right").astype(np.int64)


class LevelIndex:
    """``count(v)``: the number of levels <= v, as ``np.searchsorted(levels, v, "right")``
    but in a few vector operations instead of a binary search per sample: a uniform grid
    of cells half the narrowest code wide holds, per cell, the count of levels up to the
    start of the cell before it, and two comparisons with the next levels finish the
    count (the grid's cell of v is off by at most one in floating point, and 3 cells, 1.5
    codes, hold at most 2 levels). Exact: ``tests/test_adc_converter.py`` checks it against
    ``searchsorted``.

    Parameters
    ----------
    levels : np.ndarray
        Strictly increasing transition levels, V.
    """

    def __init__(self, levels: np.ndarray):
        levels = np.asarray(levels, dtype=float)
        self.width = 0.5 * float(np.diff(levels).min())
        if not self.width > 0.0:
            raise ParameterError("transition_levels", "not increasing",
                                 "is invalid: the levels must increase strictly")
        self.start = levels[0] - 2.0 * self.width
        cells = int(np.ceil((levels[-1] - self.start) / self.width)) + 4
        edges = self.start + (np.arange(cells) - 1.0) * self.width   # start of the cell before
        before = np.searchsorted(levels, edges, side="right")
        before[0] = 0
        # the narrowest type that holds the counts: a frame's samples hit cells all over
        # the table, which stays in cache beside the front end's arrays when it is small
        self.before = before.astype(np.min_scalar_type(levels.size))
        self.per_width = 1.0 / self.width
        self.padded = np.concatenate([levels, np.full(2, np.inf)])

    def count(self, v: np.ndarray) -> np.ndarray:
        """The number of levels <= ``v``, element by element (int64, the shape of ``v``).

        Parameters
        ----------
        v : np.ndarray
            Voltages, V.
        """
        v = np.asarray(v, dtype=float)
        return _counts(v.ravel(), *self.tables()).reshape(v.shape)

    def tables(self) -> tuple:
        """(start, 1 / width, counts per cell, padded levels): what :func:`_count` reads."""
        return self.start, self.per_width, self.before, self.padded


@numba.njit(cache=True)
def _count(v, start, per_width, before, padded):
    """One sample of :meth:`LevelIndex.count`."""
    if not np.isfinite(v):
        return np.searchsorted(padded[:-2], v, side="right")
    cell = min(max((v - start) * per_width, 0.0), before.size - 1.0)
    base = np.int64(before[int(cell)])
    return base + (v >= padded[base]) + (v >= padded[base + 1])


@numba.njit(cache=True)
def _counts(v, start, per_width, before, padded):
    out = np.empty(v.size, np.int64)
    for i in range(v.size):
        out[i] = _count(v[i], start, per_width, before, padded)
    return out


@numba.njit(inline="always")
def lut_code(v, noisy, z, constants, before, padded):
    """The code of one sample ``v`` [V] with the draw ``z`` of its internal noise (used only
    if ``noisy``), for a transition-level table (:func:`lut_plan`): eq. 3.32, gain and
    offset, noise, the level count (:func:`_count`).

    Parameters
    ----------
    v : float
        The sample, V.
    noisy : bool
        Whether the converter has internal noise (``z`` is read only then).
    z : float
        The standard normal draw of the sample's internal noise.
    constants : np.ndarray
        :func:`lut_plan`'s constants (eq. 3.32's gains, gain and offset, noise rms, the
        level grid's start and 1 / width).
    before : np.ndarray
        :func:`lut_plan`'s counts of levels per cell of the grid.
    padded : np.ndarray
        :func:`lut_plan`'s transition levels, V, padded at both ends.
    """
    c = constants
    y = _gain_offset(_distorted(v, c[0], c[1], c[2]), c[3], c[4], c[5])
    if noisy:
        y = y + c[6] * z
    return _count(y, c[7], c[8], before, padded)


@numba.njit(cache=True)
def _convert_lut(v, z, constants, before, padded):
    """``convert`` with a transition-level table, per sample in one loop (``z``: the
    standard normal draws, or empty without internal noise; the rest: :func:`lut_plan`)."""
    out = np.empty(v.size, np.int64)
    noisy = z.size > 0
    for i in range(v.size):
        out[i] = lut_code(v[i], noisy, z[i] if noisy else 0.0, constants, before, padded)
    return out


_NO_DRAWS = np.empty(0)


def level_index(params: AdcParams) -> LevelIndex:
    """The :class:`LevelIndex` of ``transition_levels(params)`` (cached with the table).

    Parameters
    ----------
    params : AdcParams
        The converter.
    """
    return _index_cached(params if params.quantizer == "nonideal_lut" else _ideal_key(params))


@functools.lru_cache(maxsize=64)
def _index_cached(key):
    return LevelIndex(_levels_cached(key))


@functools.lru_cache(maxsize=64)
def lut_plan(params: AdcParams) -> tuple:
    """What :func:`lut_code` reads for ``params`` (a transition-level quantizer), gathered
    once per parameter set (a frame's conversion would otherwise recompute them): the
    constants [g2, g3, g4 (eq. 3.32), input_min_v, gain slope, offset [V], internal noise
    [V rms], the level grid's start and 1 / width], the counts per cell and the padded levels
    (:meth:`LevelIndex.tables`).

    Parameters
    ----------
    params : AdcParams
        The converter (a transition-level quantizer).
    """
    start, per_width, before, padded = level_index(params).tables()
    constants = np.array([*params.harmonic_gains, *_gain_offset_args(params),
                          params.internal_noise_lsb_rms * params.lsb_v, start, per_width])
    return constants, before, padded


def convert(volts, params: AdcParams = AdcParams(), rng=None, transition_levels=None,
            standard_normal=None):
    """Analog samples (V, any shape) of the selected channel -> output codes (int64).

    Order of Section 3.3: harmonic distortion (eq. 3.32) -> gain & offset error -> internal
    noise -> quantizer. ``rng`` (numpy Generator) supplies the noise unless
    ``standard_normal`` draws are given; with zero internal noise neither is needed.
    ``transition_levels`` defaults to the cached table of ``params``. Per sample memoryless.

    Parameters
    ----------
    volts : float or array_like
        Analog samples of the selected channel, V, any shape.
    params : AdcParams
        The converter.
    rng : numpy.random.Generator or None
        Generator of the internal noise when ``standard_normal`` is None.
    transition_levels : array_like or None
        Transition levels, V; None: the cached table of ``params``.
    standard_normal : array_like or None
        N(0, 1) draws of the shape of ``volts``; None: drawn from ``rng``.
    """
    v = np.asarray(volts, dtype=float)
    if transition_levels is not None or params.quantizer == "round":
        v = gain_offset_error(harmonic_distortion(v, params), params)
        v = v + internal_noise_v(v.shape, params, rng, standard_normal)
        return quantize(v, params, transition_levels)
    z = _standard_draws(v.shape, params, rng, standard_normal)
    codes = _convert_lut(v.ravel(), _NO_DRAWS if z is None else z.ravel(), *lut_plan(params))
    return codes.reshape(v.shape)


def code_to_volts(codes, params: AdcParams = AdcParams()):
    """Ideal mid-step voltage of each code: input_min_v + code LSB (eq. 2.29).

    Parameters
    ----------
    codes : int or array_like
        Output codes.
    params : AdcParams
        The converter (its range and LSB).
    """
    return params.input_min_v + np.asarray(codes, dtype=float) * params.lsb_v
