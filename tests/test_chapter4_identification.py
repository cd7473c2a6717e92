"""The identification study's pieces: its residual against a hand-computed one, the settled
rod position of the proxies, the noise's rms at a point of the circuit against the spectral
integral, and the Reading's new choices reaching the configuration."""

import math

import numpy as np
import pytest

from drake_lvdt.sensor.noise_points import noise_level_gain
from drake_lvdt.studies.chapter4 import Reading, planned_runs
from drake_lvdt.studies.chapter4_identification import (PROXY_POSITIONS_IN, assess,
                                                        command_rod_in, residual_report,
                                                        settled_rod_in, targets)
from drake_lvdt.validation import ParameterError


def test_residual_is_the_hand_computed_one():
    ours = {("4.5", "peak_detector"): 0.0, ("4.5", "oversampling_averaging"): 0.020,
            ("4.10", "0.120"): 0.924 + 0.5}
    rep = residual_report(ours)
    # 4.5 PD: (0 - 0.456) / (0.2 + 0.2 * 0.456); OA: 0; 4.10 at 0.120: 0.5 / (0.2 + 0.1848)
    pd = -0.456 / (0.2 + 0.2 * 0.456)
    t410 = 0.5 / (0.2 + 0.2 * 0.924)
    assert rep["tables"]["4.5"]["rms_scaled"] == pytest.approx(math.sqrt(pd ** 2 / 2))
    assert rep["tables"]["4.5"]["rms_pp"] == pytest.approx(0.456 / math.sqrt(2))
    assert rep["tables"]["4.10"]["rms_scaled"] == pytest.approx(abs(t410))
    assert rep["fit"] == pytest.approx(math.sqrt((pd ** 2 + t410 ** 2) / 3))
    assert rep["check"] == math.inf                          # no check table given


def test_settled_rod_where_the_mean_reading_meets_the_command():
    x = np.array(PROXY_POSITIONS_IN)
    cmd = command_rod_in()
    # eq. 4.6 inverted by hand: L0 + x = sqrt(R^2 + C^2 - 2 R C cos(beta0 + 30 deg))
    r, l0, c = 6.81, 19.88, 20.85
    beta0 = math.acos((r * r + c * c - l0 * l0) / (2 * r * c))
    hand = math.sqrt(r * r + c * c - 2 * r * c * math.cos(beta0 + math.radians(30))) - l0
    assert cmd == pytest.approx(hand, abs=1e-9) and cmd == pytest.approx(3.402, abs=1e-3)
    assert settled_rod_in(list(x + 0.1), cmd) == pytest.approx(cmd - 0.1)    # reads high
    assert settled_rod_in(list(x * 0.5), cmd) == PROXY_POSITIONS_IN[-1]      # never reaches
    assert settled_rod_in(list(x + 5.0), cmd) == PROXY_POSITIONS_IN[0]


@pytest.mark.parametrize("injection", ["series_voltage", "node_current"])
def test_filter_output_rms_is_the_spectral_integral(injection):
    # A second formulation: the filter output's variance per unit source as the integral of
    # |H(f)|^2 times the held unit sequence's spectrum tau sinc^2(f tau); for the node
    # current, over the pin's (rms_v is defined at the pin).
    from drake_lvdt.frontends.frame_front_end import circuit_matrices, state_layout
    from drake_lvdt.sensor.lvdt import LvdtParams
    from drake_lvdt.sensor.range_converter import RangeConverterParams, transfer_coefficients
    from drake_lvdt.sensor.transient_filter import TransientFilterParams

    hold = 1e-6
    lvdt, flt = LvdtParams(), TransientFilterParams()
    load = transfer_coefficients(RangeConverterParams())[2:]
    a, b = circuit_matrices(0.0, 0.0, lvdt, flt, load, noise_injection=injection)
    nc, rows = state_layout(flt)
    a, b = a[:nc, :nc], b[:nc]
    f = np.concatenate([[0.0], np.logspace(0, np.log10(2e3 / hold), 5000)])
    spectrum = hold * np.sinc(f * hold) ** 2

    def variance(c, d):         # both channels' independent sources reach channel A
        power = 0.0
        for w in np.eye(2):
            h = np.array([c @ np.linalg.solve(2j * np.pi * fk * np.eye(nc) - a, b @ w)
                          + d * w[0] for fk in f])
            power = power + np.abs(h) ** 2
        return 2 * np.trapezoid(power * spectrum, f)

    out = np.zeros(nc)
    out[rows[0]] = 1.0
    gain = math.sqrt(variance(out, 0.0))
    if injection == "node_current":
        g1 = 1.0 / flt.resistance_ohm
        pin = np.zeros(nc)
        pin[3], pin[1] = 1.0, -1.0 / g1
        gain /= math.sqrt(variance(pin, 1.0 / g1))
    assert noise_level_gain(injection, "independent", hold, "filter_output") == \
        pytest.approx(gain, rel=0.02)


def test_reading_choices_reach_the_configuration():
    r = Reading(noise="fig_4_14", noise_channels="independent", noise_rms_at="filter_output",
                full_scale_ratio="lvdt", gain_error_sign=-1, offset_error_sign=1,
                zero_cross_threshold_codes=250.0, peak_rule="first_decrease")
    runs = {(x.table, x.column, x.algorithm): x for x in planned_runs(
        ["4.10"], seeds=(0,), reading=r, algorithms=("peak_detector",))}
    cfg = runs[("4.10", "0.595", "peak_detector")].config
    acq = cfg.acquisition
    assert acq.noise.channels == "independent" and acq.noise.injection == "node_current"
    assert acq.noise.rms_v == pytest.approx(0.595 / noise_level_gain(
        "node_current", "independent", 1e-7, "filter_output"))
    assert acq.full_scale_ratio == pytest.approx(0.50070, abs=1e-5)
    assert acq.adc[0].gain_error_lsb == -2.0 and acq.adc[1].offset_error_lsb == 0.8
    assert acq.demod.zero_cross_threshold_codes == 250.0
    with pytest.raises(ParameterError, match="noise_rms_at"):
        Reading(noise_rms_at="adc")
    with pytest.raises(ParameterError, match="gain_error_sign"):
        Reading(gain_error_sign=2)


def test_conclusions_and_targets_from_numbers():
    def cell(e, s=0.8):
        return {"steady_state_error_pct": e, "settling_time_s": s}

    t = {"4.5": {"peak_detector": cell(0.456, 0.802), "oversampling_averaging": cell(0.02, 0.806)},
         "4.7": {str(d): cell(e) for d, e in zip((1, 2, 4, 8), (0.745, 0.365, 0.274, 0.156))},
         "4.8": {str(d): cell(e) for d, e in zip((1, 2, 4, 8), (0.123, 0.096, 0.184, -0.739))},
         "4.9": {"peak_detector": cell(1.349), "oversampling_averaging": cell(-0.748)},
         "4.10": {v: cell(e) for v, e in zip(("0.120", "0.238", "0.595", "1.120"),
                                             (0.924, 3.514, -5.018, -27.238))},
         "4.11": {v: cell(e) for v, e in zip(("0.120", "0.238", "0.595", "1.120"),
                                             (0.188, 0.357, 0.736, 1.547))}}
    # the dissertation's own numbers satisfy its seven conclusions and every target
    assert all(c["holds"] for c in assess(t))
    assert targets(t) == {"pd_sign_levels": 4, "pd_factor_two_levels": 4,
                          "oa_within_half_pp_levels": 4, "met": True}
    t["4.11"]["0.238"] = cell(0.10)                          # not growing any more
    assert [c["id"] for c in assess(t) if not c["holds"]] == ["C7"]


def test_identify_refuses_bad_options_before_any_work(tmp_path):
    from drake_lvdt.cli import main

    assert main(["identify", "--out", str(tmp_path), "--seeds", "0"]) == 2
    assert main(["identify", "--out", str(tmp_path), "--jobs", "0"]) == 2
    assert not (tmp_path / "identification.json").exists()
