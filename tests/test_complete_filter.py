"""The complete transient filter (Fig. 2.21): 3 kHz behaviour, V-I laws, Drake models.

Expectations come from outside the code under test: the dissertation's Tables 2.9/2.10
(complete-filter column), the datasheet points the laws were built from, an independent
time-domain simulation (Drake's integrator on the SymbolicVectorSystem models) against the
nodal phasor solution, and the frame front end's matrix-exponential propagation against the
same phasor solution.
"""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, MatrixGain, Sine

from drake_lvdt.frontends.frame_front_end import FrameCircuit, FrameFrontEnd, circuit_matrices
from drake_lvdt.sensor.complete_filter import (
    CompleteFilterParams, TvsParams, VaristorParams, make_complete_filter,
    matched_range_converter, nearest_e96, solve_complete_steady_state, table_2_9_2_10)
from drake_lvdt.sensor.lvdt import LvdtParams, make_lvdt
from drake_lvdt.sensor.noise import NoiseParams
from drake_lvdt.sensor.phasor import METER_RESISTANCE_OHM
from drake_lvdt.sensor.range_converter import transfer_coefficients


def test_table_2_9_2_10_complete_column():
    """-4.549 dB, -11.37 deg, 4.146 / 1.380 Vrms (dissertation), fully extended, 10 Mohm."""
    d = table_2_9_2_10()["model"]
    assert d["mag_db"] == pytest.approx(-4.549, abs=0.01)
    assert d["phase_deg"] == pytest.approx(-11.37, abs=0.1)
    assert d["va_rms_v"] == pytest.approx(4.146, abs=0.005)
    assert d["vb_rms_v"] == pytest.approx(1.380, abs=0.002)


def test_varistor_law_through_datasheet_points():
    v = VaristorParams()
    assert v.current(22.0) == pytest.approx(1e-3, rel=1e-12)   # V at 1 mA (14 V class)
    assert v.current(43.0) == pytest.approx(2.5, rel=1e-12)    # clamping point
    assert v.current(-43.0) == pytest.approx(-2.5, rel=1e-12)  # symmetric
    assert abs(v.current(5.9)) < 1e-9                           # signal peak: off
    assert v.alpha == pytest.approx(np.log(2500) / np.log(43 / 22))


def test_tvs_law_through_datasheet_points():
    t = TvsParams()  # SMAJ6.5CA
    assert t.current(7.6) == pytest.approx(10e-3, rel=1e-6)     # V_BR at I_T
    assert t.current(11.2) == pytest.approx(35.71, rel=1e-3)    # V_C at I_PP
    assert t.current(-11.2) == pytest.approx(-35.71, rel=1e-3)
    assert 0 < t.current(6.5) <= 500e-6                          # within the I_R maximum
    assert abs(t.current(5.9)) < 1e-9                            # signal peak: off
    with pytest.raises(ValueError, match="standoff_v"):
        TvsParams(standoff_v=8.0)


def test_parameter_validation():
    with pytest.raises(ValueError, match="series_resistance_ohm"):
        CompleteFilterParams(series_resistance_ohm=-1.0)
    with pytest.raises(ValueError, match="capacitance_f"):
        VaristorParams(capacitance_f=0.0)
    with pytest.raises(ValueError, match="clamp_v"):
        VaristorParams(clamp_v=10.0)
    with pytest.raises(ValueError, match="load"):
        solve_complete_steady_state(0.0, load="scope")


def _fit(t, y, w):
    a = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)])
    s, c, dc = np.linalg.lstsq(a, y, rcond=None)[0]
    return complex(s, c), dc  # phasor (sin reference) and DC


def test_drake_lvdt_plus_complete_filter_matches_phasor():
    """Time domain (Drake RK3 on make_lvdt + make_complete_filter, 10 Mohm loads) against the
    nodal phasor solution, fully extended: Table 2.10's complete column from two methods."""
    p, lv = CompleteFilterParams(), LvdtParams()
    builder = DiagramBuilder()
    lvdt = builder.AddSystem(make_lvdt(lv))
    flt = builder.AddSystem(make_complete_filter(p))
    exc = builder.AddSystem(Sine(np.sqrt(2) * lv.excitation_rms_v, lv.omega_rad_s, 0.0, 1))
    x = builder.AddSystem(ConstantVectorSource([1.0]))
    xd = builder.AddSystem(ConstantVectorSource([0.0]))
    meter = builder.AddSystem(MatrixGain(np.eye(2) / METER_RESISTANCE_OHM))
    builder.Connect(exc.get_output_port(0), lvdt.GetInputPort("excitation_voltage"))
    builder.Connect(x.get_output_port(), lvdt.GetInputPort("core_position"))
    builder.Connect(xd.get_output_port(), lvdt.GetInputPort("core_velocity"))
    builder.Connect(lvdt.GetOutputPort("secondary_currents"),
                    flt.GetInputPort("secondary_currents"))
    builder.Connect(flt.GetOutputPort("input_voltages"), lvdt.GetInputPort("secondary_voltages"))
    builder.Connect(flt.GetOutputPort("output_voltages"), meter.get_input_port())
    builder.Connect(meter.get_output_port(), flt.GetInputPort("load_currents"))
    diagram = builder.Build()
    sim = Simulator(diagram)
    ResetIntegratorFromFlags(sim, "runge_kutta3", 2e-6)
    sim.get_mutable_integrator().set_target_accuracy(1e-8)
    ctx = sim.get_mutable_context()
    port = flt.GetOutputPort("output_voltages")
    sim.AdvanceTo(0.012)  # transient: tau = 2 L / R ~ 0.3 ms
    t = np.arange(0.012, 0.012 + 2 / 3000, 2e-6)
    y = []
    for tk in t:
        sim.AdvanceTo(tk)
        y.append(port.Eval(flt.GetMyContextFromRoot(ctx)).copy())
    y = np.array(y)
    ss = solve_complete_steady_state(1.0, "meter", lv, p)
    for k in range(2):
        ph, _ = _fit(t, y[:, k], lv.omega_rad_s)
        assert abs(ph) / np.sqrt(2) == pytest.approx(abs(ss.filter_output_v[k]) / np.sqrt(2),
                                                     rel=2e-3)
        assert np.degrees(np.angle(ph)) == pytest.approx(ss.phase_deg(ss.filter_output_v[k]),
                                                         abs=0.2)


def test_frame_front_end_complete_filter_matches_phasor():
    """Matrix-exponential propagation of LVDT + complete filter + converter load (x = 0.6)
    against the phasor + DC solution, after the start-up transient: exact (same linear
    circuit, exact discretisation)."""
    conv = matched_range_converter()
    p, lv = CompleteFilterParams(), LvdtParams()
    fe = FrameFrontEnd(FrameCircuit(lv, p, conv, NoiseParams(0.0)))
    z = np.zeros(7)
    h = fe.circuit.schedule.sample_period_s
    for k in range(12):  # 24 ms
        vc, z = fe.propagate(k * 2e-3, z, 0.6, 0.0, k)
    t = 11 * 2e-3 + np.arange(vc.shape[1]) * h
    ss = solve_complete_steady_state(0.6, "converter", lv, p, conv)
    w = lv.omega_rad_s
    for k in range(2):
        expected = (ss.filter_output_v[k] * np.exp(1j * w * t)).imag + ss.filter_output_dc_v[k]
        assert np.max(np.abs(vc[k] - expected)) < 1e-6 * abs(ss.filter_output_v[k])


def test_linear_matrices_complete_filter_structure():
    """With the complete filter the state has 7 + 3 entries and the output nodes are 5, 6;
    zero noise input on open/short channels."""
    conv = matched_range_converter()
    load = transfer_coefficients(conv)[2:]
    a, b = circuit_matrices(0.2, 0.0, LvdtParams(), CompleteFilterParams(), load)
    assert a.shape == (10, 10) and b.shape == (10, 2)
    a, b = circuit_matrices(0.2, 0.0, LvdtParams(), CompleteFilterParams(), load,
                            ("ok", "short", "open"))
    assert np.all(b == 0.0)      # shorted: noise bypassed; open: no current path
    assert np.all(a[2] == 0.0)   # open coil: its current stays at zero


def test_matched_range_converter():
    """SLOA097 re-design for +-6 V: the complete filter's 3 kHz output over the rod's travel
    (+-3.74 in = x +-0.748) maps inside the ADC's 0..10 V, E96 values."""
    conv = matched_range_converter()
    m, b, _, _ = transfer_coefficients(conv)
    assert m == pytest.approx(9.8 / 12.0, rel=0.01)
    assert b == pytest.approx(5.0, abs=0.06)
    for r in (conv.r2_ohm, conv.rg_ohm):
        assert nearest_e96(r) == r
    for x in (-0.748, 0.0, 0.748):
        ss = solve_complete_steady_state(x, "converter", converter=conv)
        peak = np.abs(ss.converter_output_v).max()
        assert 0.0 < ss.converter_output_dc_v[0] - peak and ss.converter_output_dc_v[0] + peak < 10
    with pytest.raises(ValueError, match="input_peak_v"):
        matched_range_converter(-1.0)
