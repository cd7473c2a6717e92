"""Chapter 2-3 tables from Drake time-domain runs, checked against the independent phasor
solution (``sensor.phasor.solve_steady_state``) and, with stated tolerances, against the
dissertation. Short simulated spans (20 ms; the start-up transient, tau ~0.4 ms, is gone
long before the 10 ms fit window starts; ``test_short_span_is_converged`` checks it).
"""

import numpy as np
import pytest

from drake_lvdt.adc.adc_bench import run_adc_test, simulate_adc_controller
from drake_lvdt.adc.adc_controller import AdcSchedule
from drake_lvdt.adc.converter import AdcParams
from drake_lvdt.adc.dynamic_test import DATASHEET_TABLE_3_8, DISSERTATION_TABLE_3_8
from drake_lvdt.sensor.transient_filter import TransientFilterParams
from drake_lvdt.studies import chapter2, chapter3
from drake_lvdt.studies.benches import run_bench
from drake_lvdt.studies.common import simulate_bench
from drake_lvdt.studies.tables import check_only

SPAN_S = 0.02


def _close(model, ref, rel=0.005, phase_deg=0.2):
    for k, v in ref.items():
        if k.endswith("_deg"):
            assert model[k] == pytest.approx(v, abs=phase_deg), k
        else:
            assert model[k] == pytest.approx(v, rel=rel), k


def test_table_2_4_fully_extended():
    r = chapter2.table_2_4(duration_s=SPAN_S)
    assert set(r["model"]) == {"va_rms_v", "va_phase_deg", "vb_rms_v", "vb_phase_deg",
                               "ip_rms_ma"}
    _close(r["model"], r["phasor"])                   # Drake vs phasor: agree to ~1e-6
    # vs the dissertation (SPICE): within 0.05 % in amplitude, 0.01 deg in phase.
    _close(r["model"], r["dissertation"], rel=5e-4, phase_deg=0.01)


def test_table_2_6_null():
    r = chapter2.table_2_6(duration_s=SPAN_S)
    _close(r["model"], r["phasor"])
    # Null: 1.7492 vs the dissertation's 1.752 Vrms (-0.16 %; its SPICE run used k = 0.357,
    # the rounded mean of 0.178 and 0.535); current 0.02 %, phases 0.01 deg.
    _close(r["model"], r["dissertation"], rel=2e-3, phase_deg=0.01)
    assert r["model"]["va_rms_v"] == pytest.approx(r["model"]["vb_rms_v"], rel=1e-9)


def test_tables_2_9_and_2_10_filter():
    r9 = chapter2.table_2_9(duration_s=SPAN_S)
    _close(r9["model"], r9["phasor"], rel=0.005, phase_deg=0.2)
    # dB values: 0.5 % of the level; vs the dissertation: within 0.002 dB and 0.01 deg.
    for k, v in r9["dissertation"].items():
        assert r9["model"][k] == pytest.approx(v, abs=0.002 if k.endswith("_db") else 0.01), k
    r10 = chapter2.table_2_10(duration_s=SPAN_S)
    _close(r10["model"], r10["phasor"])
    _close(r10["model"], r10["dissertation"], rel=5e-4)  # 2.879 / 0.958 Vrms


def test_short_span_is_converged():
    short = chapter2.table_2_10(duration_s=SPAN_S)["model"]
    long_ = chapter2.table_2_10(duration_s=0.03)["model"]
    for k in short:
        assert short[k] == pytest.approx(long_[k], rel=1e-5)


def test_table_3_4_range_converter():
    r = chapter3.table_3_4()
    m = r["model"]
    # Table 3.2 resistors: 0.058 / 9.825 V; the dissertation's 0.000 needs R2 = 396.67 kohm.
    assert m["vout_at_vin_min_v"] == pytest.approx(0.0581, abs=1e-3)
    assert m["vout_at_vin_max_v"] == pytest.approx(9.825, abs=2e-3)
    assert abs(m["vout_at_vin_min_v"] - r["dissertation"]["vout_at_vin_min_v"]) < 0.06
    assert "396.67" in r["notes"]


def test_table_3_5_conditioning_ramp():
    r = chapter3.table_3_5(hold_s=0.005, ramp_s=0.02, skip_s=0.005)
    m, ss = r["model"], r["phasor"]
    assert m["min_output_v"] == pytest.approx(ss["min_output_v"], abs=0.03)
    assert m["max_output_v"] == pytest.approx(ss["max_output_v"], abs=0.03)
    assert m["adc_range_utilization_pct"] == pytest.approx(
        (m["max_output_v"] - m["min_output_v"]) * 10)
    # vs the dissertation: the maximum within 0.05 V (9.36 vs 9.40); the minimum differs by
    # ~0.5 V (0.53 vs 0.0199: its value is a start-up artefact, see the notes), so the
    # utilisation is 88 % instead of 93.8 %.
    d = r["dissertation"]
    assert abs(m["max_output_v"] - d["max_output_v"]) < 0.05
    assert 0.4 < m["min_output_v"] - d["min_output_v"] < 0.6


def test_table_3_8_drake_sampled_adc():
    codes, volts, _ = run_adc_test(0.1)
    assert codes.shape == (2, 100_000)
    # Frame bookkeeping: the held samples are eq. 3.37 at t = k us, in order (no lost or
    # shifted frame); dummy channels are grounded, so crosstalk adds nothing.
    t = np.arange(100_000) * 1e-6
    np.testing.assert_allclose(volts[0], 5 + 4.9 * np.sin(2 * np.pi * 3000 * t), atol=1e-9)
    r = chapter3.table_3_8()
    m = r["model"]
    assert r["datasheet"] == pytest.approx(DATASHEET_TABLE_3_8)
    for k in ("snr_db", "thd_db", "sinad_db", "sfdr_db"):
        assert m[k] == pytest.approx(DATASHEET_TABLE_3_8[k], abs=1.5), k
        # vs the dissertation's model column: within 1 dB as well (72.2/-81.05/71.6/82).
        assert m[k] == pytest.approx(DISSERTATION_TABLE_3_8[k], abs=1.0), k
    assert m["enob_bits"] == pytest.approx(DATASHEET_TABLE_3_8["enob_bits"], abs=0.25)
    assert m["enob_bits"] == pytest.approx(DISSERTATION_TABLE_3_8["enob_bits"], abs=0.25)


def test_figures_and_table_registry(tmp_path):
    out = chapter3.table_3_4(figures_dir=str(tmp_path))
    assert set(out["model"]) == {"vout_at_vin_min_v", "vout_at_vin_max_v"}
    assert (tmp_path / "fig_3_14_gain_offset_output.png").stat().st_size > 10_000
    t, channel, ready = simulate_adc_controller(mst_s=1e-6)
    assert np.flatnonzero(ready > 0.5).tolist() == [2000, 4000]   # data ready at 2 and 4 ms
    assert np.count_nonzero(channel[:2000] == 0) == 1200          # channel 0 for 1.2 ms
    with pytest.raises(ValueError, match=r"--only = '9.9' is unknown"):
        check_only(["9.9"])


def test_bad_inputs_name_the_parameter():
    with pytest.raises(ValueError, match="core_position"):
        run_bench(position=1.5)
    with pytest.raises(ValueError, match="core_position"):
        simulate_bench("meter", 1.5)
    with pytest.raises(ValueError, match="resistance_ohm"):
        TransientFilterParams(resistance_ohm=-5)
    with pytest.raises(ValueError, match="schedule windows sum to 1.9 ms"):
        AdcSchedule(windows=((0, 1.2e-3), (1, 0.7e-3)))
    with pytest.raises(ValueError, match="bits"):
        AdcParams(bits=1)
    with pytest.raises(ValueError, match="duration_s"):
        run_adc_test(0.0031)
