"""The ageing law against the datasheets' own figures, the end-of-life table, and the
end-of-life stack-up beside the new parts."""

import math

import pytest

from drake_lvdt.tolerance.ageing import (Ageing, aged_rows, ageing_of, fit_power_law,
                                         load_ageing)
from drake_lvdt.tolerance.model import Tolerance, load_tolerances
from drake_lvdt.validation import ParameterError

# Vishay TNPW e3 (doc. 28758): max. resistance change at P70 after 1000, 8000, 225 000 h
TNPW = ((1000.0, 0.0005), (8000.0, 0.0010), (225_000.0, 0.0030))
# Vishay D/CRCW e3 (doc. 20035), stability class 1: after 1000 and 8000 h
CRCW = ((1000.0, 0.01), (8000.0, 0.02))


def _row(path):
    return next(a for a in load_ageing() if path in a.paths)


@pytest.mark.parametrize("path, points", [("acquisition.converter.rf_ohm", TNPW),
                                          ("acquisition.transient_filter.resistance_ohm", CRCW)])
def test_law_gives_the_datasheet_figure_at_its_hours(path, points):
    a = _row(path)
    for hours, figure in points:
        assert a.bound(hours) == pytest.approx(figure, rel=0.015)      # two-sided, 1.5 %


def test_datasheet_points_lie_on_a_cube_root():
    d0, n = fit_power_law(*zip(*TNPW))
    assert d0 == pytest.approx(0.0005, rel=0.02) and n == pytest.approx(1.0 / 3.0, abs=0.005)
    d0, n = fit_power_law(*zip(*CRCW))
    assert d0 == pytest.approx(0.01, rel=1e-6) and n == pytest.approx(1.0 / 3.0, abs=1e-6)


def test_op_amp_drift_is_a_random_walk_from_its_monthly_figure():
    a = _row("acquisition.converter.opamp.offset_voltage_v")
    month = 730.5
    assert a.bound(month) == pytest.approx(0.4e-6, rel=1e-9)
    assert a.bound(4 * month) == pytest.approx(0.8e-6, rel=1e-9)       # sqrt: 4x time, 2x


def test_log_law_loses_a_constant_fraction_per_decade():
    # X7R: -2.5 %/decade-hour after 1 h (Johanson): 7.5 % after 1000 h
    x7r = Ageing("acquisition.transient_filter.capacitance_f", drift=0.075, test_hours=1000.0, law="log", t0_hours=1.0,
                 direction="decrease")
    assert x7r.bound(10.0) == pytest.approx(0.025)
    assert x7r.bound(100_000.0) == pytest.approx(0.125)
    assert x7r.bound(0.5) == 0.0
    row = Tolerance("acquisition.transient_filter.capacitance_f", 1e-8, 0.1)
    aged = aged_rows((row,), 10.0, (x7r,))[0]
    assert aged.nominal == pytest.approx(1e-8 * 0.975) and aged.tolerance == 0.1


def test_end_of_life_widens_each_aged_row_by_its_bound():
    rows = load_tolerances()
    aged = aged_rows(rows, 50_000.0)
    by_path = {r.path: (r, a) for r, a in zip(rows, aged)}
    new, old = by_path["acquisition.converter.rf_ohm"]
    # 0.1 % initial + 0.05 % (50 000 / 1000)^(1/3) = 0.1 % + 0.184 %
    assert old.tolerance == pytest.approx(0.001 + 0.0005 * 50 ** (1 / 3), rel=1e-9)
    new, old = by_path["acquisition.lvdt.primary_inductance_h"]      # no ageing figure
    assert old == new
    new, old = by_path["acquisition.transient_filter.capacitance_f"]  # C0G: none
    assert old.tolerance == new.tolerance
    assert aged_rows(rows, 0.0) == rows
    assert ageing_of(by_path["acquisition.adc.0.gain_error_lsb"][0], load_ageing()) is None


def test_bad_ageing_is_refused():
    with pytest.raises(ParameterError, match="age-hours"):
        aged_rows(load_tolerances(), -1.0)
    with pytest.raises(ParameterError, match="kind"):
        aged_rows(load_tolerances(), 10.0, (Ageing("acquisition.converter.rf_ohm", 1e-6,
                                                   kind="absolute"),))
    with pytest.raises(ParameterError, match="not a path"):
        aged_rows(load_tolerances(), 10.0, (Ageing("acquisition.nothing", 0.01),))


def test_end_of_life_stack_up_rescales_the_same_sensitivities():
    # A linear model of the error: e = sum_j c_j u_j (per unit u of the aged rows). The new
    # part's sensitivity is c_j times new / aged tolerance (a second formulation: by hand).
    from types import SimpleNamespace

    new = (Tolerance("a", 1.0, 0.001), Tolerance("b", 1.0, 0.002))
    aged = (Tolerance("a", 1.0, 0.003), Tolerance("b", 1.0, 0.002))
    study = SimpleNamespace(age_hours=1e4, method="rss", new_part_rows=new, rows=aged,
                            algorithms=("oversampling_averaging",), temperatures_c=(25.0,),
                            loop="closed")
    sens = {("oversampling_averaging", 25.0, "error_pct:oversampling_averaging"):
            {"e0": 0.1, "su": [0.3, 0.4], "sw": [0.0, 0.0]}}
    import drake_lvdt.studies.montecarlo as mc
    original = mc.sensitivities
    mc.sensitivities = lambda rows, st: sens
    try:
        out = mc.end_of_life_summary(study, [])
    finally:
        mc.sensitivities = original
    sigma_u = 1.0 / math.sqrt(3.0)
    e = out["per_algorithm"]["oversampling_averaging"]
    assert e["end_of_life_bound_pct"] == pytest.approx(0.1 + 3 * sigma_u * math.hypot(0.3, 0.4))
    assert e["new_part_bound_pct"] == pytest.approx(0.1 + 3 * sigma_u * math.hypot(0.1, 0.4))


def test_montecarlo_refuses_bad_ageing_before_any_work(tmp_path):
    from drake_lvdt.cli import main

    assert main(["montecarlo", "--out", str(tmp_path), "--age-hours", "-5"]) == 2
    assert main(["montecarlo", "--out", str(tmp_path), "--age-hours", "10",
                 "--ageing", str(tmp_path / "none.csv")]) == 2
    assert not (tmp_path / "summary.json").exists()
