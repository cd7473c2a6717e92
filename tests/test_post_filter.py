"""The post-demodulation filter (demod/post_filter.py): its design against closed forms, the
refusals, and the sampled-data model with it against the hybrid loop."""

import math

import numpy as np
import pytest
from scipy.signal import freqz

from drake_lvdt.config_io import configure
from drake_lvdt.demod.post_filter import (BesselPostFilter, ButterworthPostFilter, NoPostFilter,
                                          coefficients, low_frequency_delay_s)
from drake_lvdt.validation import ParameterError

T = 0.002


@pytest.mark.parametrize("kind", [ButterworthPostFilter, BesselPostFilter])
@pytest.mark.parametrize("cutoff", [50.0, 125.0])
def test_unit_dc_gain_and_minus_3_db_at_the_cutoff(kind, cutoff):
    b, a = coefficients(kind(cutoff_hz=cutoff), T)
    _, h = freqz(b, a, worN=[1e-6, cutoff], fs=1 / T)
    assert abs(h[0]) == pytest.approx(1.0, abs=1e-9)
    assert abs(h[1]) == pytest.approx(1 / math.sqrt(2), abs=1e-6)


def test_butterworth_delay_is_the_warped_prototypes():
    # Bilinear design with the cutoff prewarped, w_a = 2 fs tan(pi f_c / fs); the prototype's
    # group delay at DC is sqrt(2) / w_a (second order), and the bilinear map keeps it at DC.
    for fc in (50.0, 125.0):
        wa = 2 / T * math.tan(math.pi * fc * T)
        assert low_frequency_delay_s(ButterworthPostFilter(fc), T) == pytest.approx(
            math.sqrt(2) / wa, rel=0.01)
    assert low_frequency_delay_s(NoPostFilter(), T) == 0.0


def test_bessel_delay_is_flatter_than_butterworths():
    def droop(p):
        b, a = coefficients(p, T)
        from scipy.signal import group_delay
        _, d = group_delay((b, a), w=[2 * np.pi * 1 * T, 2 * np.pi * 40 * T])
        return abs(d[1] - d[0]) / d[0]
    assert droop(BesselPostFilter(125.0)) < 0.5 * droop(ButterworthPostFilter(125.0))


@pytest.mark.parametrize("paths, name", [
    ({"acquisition__post_filter": "butterworth", "acquisition__post_filter__cutoff_hz": 250.0},
     "acquisition.post_filter.cutoff_hz"),
    ({"acquisition__post_filter": "bessel", "acquisition__post_filter__cutoff_hz": 0.0},
     "acquisition.post_filter.cutoff_hz"),
    ({"acquisition__post_filter": "bessel", "acquisition__post_filter__order": 5},
     "acquisition.post_filter.order"),
])
def test_bad_filters_are_refused_before_simulating(paths, name):
    with pytest.raises(ParameterError) as err:
        configure(**paths)
    assert err.value.name == name


def test_sampled_data_model_with_the_filter_matches_the_hybrid_loop():
    # 0.5 deg sines through the full loop with a 50 Hz Butterworth after the demodulator,
    # against the closed loop of the sampled-data model with the same filter.
    from drake_lvdt.analysis.linearize import linearize_actuator
    from drake_lvdt.analysis.sampled_data import acquisition_sensor, build_sampled_loop
    from drake_lvdt.studies.hybrid_frequency_response import measure_point, sine_config

    base = configure(acquisition__post_filter="butterworth",
                     acquisition__post_filter__cutoff_hz=50.0)
    loop = build_sampled_loop(linearize_actuator(base.actuator, 0.0), base.controller,
                              acquisition_sensor(base.acquisition))
    for f in (1.0, 5.0):
        fit = measure_point(sine_config(base, f, 0.5))
        t = loop.T([f])[0]
        assert fit.gain_db == pytest.approx(20 * math.log10(abs(t)), abs=1.0)
        assert fit.phase_deg == pytest.approx(math.degrees(np.angle(t)), abs=10.0)
    # the filter's delay is in the loop: at 5 Hz the open loop lags the unfiltered one's by
    # about 360 f tau (tau = its low-frequency delay, sqrt(2) / w_a)
    plain = build_sampled_loop(linearize_actuator(base.actuator, 0.0), base.controller,
                               acquisition_sensor(configure().acquisition))
    lag = math.degrees(np.angle(plain.L([5.0])[0] / loop.L([5.0])[0]))
    tau = low_frequency_delay_s(base.acquisition.post_filter, T)
    assert lag == pytest.approx(360 * 5.0 * tau, rel=0.05)


def test_seed_statistics_and_what_they_support():
    """A filter's noise figures: the root of the seeds' mean variance with its t interval;
    a change is stated only where the intervals are disjoint."""
    from scipy.stats import t

    from drake_lvdt.studies.post_filter_study import _summary, findings

    def runs(sd, spread):
        return [{"settling_time_s": 0.5, "overshoot_pct": 1.0, "sensor_error_mean_in": 0.0,
                 "sensor_error_var_in2": (sd * (1 + spread * k)) ** 2,
                 "surface_var_deg2": 1e-4} for k in (-1, 0, 1, 0)]

    none, cut, same = _summary(runs(1.0, 0.05)), _summary(runs(0.5, 0.05)), \
        _summary(runs(0.98, 0.05))
    var = [(1.0 * (1 + 0.05 * k)) ** 2 for k in (-1, 0, 1, 0)]
    half = t.ppf(0.975, 3) * np.std(var, ddof=1) / 2.0
    assert none["sensor_error_std_in"] == pytest.approx(np.sqrt(np.mean(var)))
    assert none["sensor_error_std_in_ci95"] == pytest.approx(
        [np.sqrt(np.mean(var) - half), np.sqrt(np.mean(var) + half)])
    rows = [dict(none, filter="none"), dict(cut, filter="a"), dict(same, filter="b")]
    text = " ".join(findings(rows))
    assert "a changes the sensor's noise by -50 %" in text and "b changes" not in text
