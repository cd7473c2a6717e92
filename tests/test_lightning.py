"""DO-160G Section 22 pin injection: waveforms, generator, the nonlinear filter under WF3/WF4.

Independent expectations: the waveform definitions (T1/T2, the 5th-peak ratio, SAE ARP5412's
constants), DO-160's level table, a scipy solution of the *linear* filter network (the MOV and
TVS off at level 1, 10 MHz), the quasi-static nonlinear DC solution (scipy.optimize) on WF4's
slow tail, and the exact linear propagation of the frame front end for the injection window
with the generator never connected.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import fsolve

from drake_lvdt.frontends.frame_front_end import FrameCircuit, FrameFrontEnd
from drake_lvdt.sensor.complete_filter import CompleteFilterParams, matched_range_converter
from drake_lvdt.sensor.lightning import (
    PIN_LEVELS, WAVEFORMS, BiasParams, InjectionParams, InjectionWindow,
    simulate_filter_injection, wf4_constants)
from drake_lvdt.sensor.lvdt import LvdtParams
from drake_lvdt.sensor.noise import NoiseParams
from drake_lvdt.sensor.range_converter import transfer_coefficients
from drake_lvdt.studies.fault_catalogue import RATINGS

CONV = matched_range_converter()
LOAD = transfer_coefficients(CONV)[2:]
FLT = CompleteFilterParams()


def test_wf4_shape():
    a, b, k = wf4_constants()
    inj = InjectionParams("wf4", 3, time_s=0.0)
    t = np.linspace(0, 200e-6, 2_000_001)
    v = inj.voltage(t)
    assert t[np.argmax(v)] == pytest.approx(6.4e-6, abs=2e-9)       # T1
    assert v.max() == pytest.approx(300.0, rel=1e-9)
    tail = t[(t > 6.4e-6) & (v <= 150.0)][0]
    assert tail == pytest.approx(69e-6, abs=2e-9)                    # T2 (50 %)
    assert a == pytest.approx(11354, rel=0.002)                      # ARP5412 constants
    assert b == pytest.approx(647265, rel=0.015)


@pytest.mark.parametrize("wf, f", [("wf3_1mhz", 1e6), ("wf3_10mhz", 10e6)])
def test_wf3_shape(wf, f):
    inj = InjectionParams(wf, 3, time_s=0.0)
    t = np.linspace(0, 5 / f, 500_001)
    v = inj.voltage(t)
    assert np.max(np.abs(v)) == pytest.approx(600.0, rel=1e-6)
    s = np.sign(v[1:])
    zc = t[1:][np.flatnonzero(s[1:] != s[:-1])]
    assert np.diff(zc) == pytest.approx(np.full(zc.size - 1, 0.5 / f), rel=1e-4)
    # extrema: the 5th (two periods after the 1st) is 50 % of the 1st (DO-160: 25-75 %)
    ext = [np.max(np.abs(v[(t >= k * 0.5 / f) & (t < (k + 1) * 0.5 / f)])) for k in range(5)]
    assert ext[4] / ext[0] == pytest.approx(0.5, rel=1e-4)


def test_levels_and_generator_impedance():
    assert PIN_LEVELS["wf3"][3] == (600.0, 24.0) and PIN_LEVELS["wf4"][3] == (300.0, 60.0)
    assert InjectionParams("wf3_1mhz", 3).source_resistance_ohm == pytest.approx(25.0)
    assert InjectionParams("wf4", 3).source_resistance_ohm == pytest.approx(5.0)
    for level in range(1, 6):  # the generator impedance does not depend on the level
        assert InjectionParams("wf4", level).source_resistance_ohm == pytest.approx(5.0)
        assert InjectionParams("wf3_10mhz", level).source_resistance_ohm == pytest.approx(25.0)


@pytest.mark.parametrize("kw, name", [(dict(waveform="wf5"), "waveform"),
                                      (dict(level=6), "level"), (dict(level=0), "level"),
                                      (dict(channel="c"), "channel"),
                                      (dict(time_s=-1.0), "time_s")])
def test_injection_validation(kw, name):
    with pytest.raises(ValueError, match=name):
        InjectionParams(**kw)
    with pytest.raises(ValueError, match="resistance_ohm"):
        BiasParams(resistance_ohm=0.0)


def test_linear_regime_matches_scipy():
    """WF3 10 MHz at level 1 (100 V): the varistor node stays below 10 V and the TVS below
    1 V, so the filter is linear; scipy's LSODA on the hand-written linear network agrees."""
    inj = InjectionParams("wf3_10mhz", 1, time_s=0.0)
    rec = simulate_filter_injection(inj, FLT, CONV, duration_s=5e-6, points=1001)
    assert np.max(np.abs(rec.varistor_v)) < 10.0
    g, i0 = LOAD
    gg, gs, gl = 1 / inj.source_resistance_ohm, 1 / FLT.series_resistance_ohm, \
        1 / FLT.lowpass_resistance_ohm

    def f(t, y):
        v1, v2 = y
        u = (gg * inj.voltage(t) + gs * v1) / (gg + gs)
        return [(gs * (u - v1) - gl * (v1 - v2)) / FLT.node1_capacitance_f,
                (gl * (v1 - v2) - g * v2 - i0) / FLT.output_capacitance_f]

    v0 = rec.output_v[0]
    sol = solve_ivp(f, (0, 5e-6), [rec.varistor_v[0], v0], method="LSODA", t_eval=rec.t,
                    rtol=1e-9, atol=1e-9, max_step=2e-9)
    scale = np.max(np.abs(sol.y[0]))
    assert np.max(np.abs(sol.y[0] - rec.varistor_v)) < 1e-3 * scale
    assert np.max(np.abs(sol.y[1] - rec.output_v)) < 1e-3 * np.max(np.abs(sol.y[1] - v0))


def test_wf4_tail_is_quasi_static():
    """On WF4's slow tail (30 us) the capacitor currents are negligible: the node voltages
    solve the nonlinear resistive network (generator, R_s, varistor, R_lp, TVS, converter)."""
    inj = InjectionParams("wf4", 3, time_s=0.0)
    rec = simulate_filter_injection(inj, FLT, CONV, duration_s=40e-6, points=801)
    j = int(np.argmin(np.abs(rec.t - 30e-6)))
    vg = float(inj.voltage(rec.t[j]))
    g, i0 = LOAD

    def kcl(v):
        u, v1, v2 = v
        i_s = (u - v1) / FLT.series_resistance_ohm
        i_l = (v1 - v2) / FLT.lowpass_resistance_ohm
        return [(vg - u) / inj.source_resistance_ohm - i_s,
                i_s - FLT.varistor.current(v1) - i_l,
                i_l - FLT.tvs.current(v2) - g * v2 - i0]

    u, v1, v2 = fsolve(kcl, [vg / 2, 40.0, 8.0], xtol=1e-12)
    assert rec.varistor_v[j] == pytest.approx(v1, rel=2e-3)
    assert rec.output_v[j] == pytest.approx(v2, rel=2e-3)
    assert rec.pin_v[j] == pytest.approx(u, rel=2e-3)


def test_integration_converged():
    inj = InjectionParams("wf3_1mhz", 3, time_s=0.0)
    coarse = simulate_filter_injection(inj, FLT, CONV, accuracy=1e-6).peaks()
    fine = simulate_filter_injection(inj, FLT, CONV, accuracy=1e-8).peaks()
    assert coarse["output_v"] == pytest.approx(fine["output_v"], abs=2e-3)   # < 1 LSB
    assert coarse["varistor_v"] == pytest.approx(fine["varistor_v"], abs=5e-3)


@pytest.mark.parametrize("wf", WAVEFORMS)
def test_level3_within_ratings(wf):
    """The dissertation's aim (output < 10 V) and the component/ADC limits, level 3."""
    pk = simulate_filter_injection(InjectionParams(wf, 3, time_s=0.0), FLT, CONV).peaks()
    assert pk["output_v"] < RATINGS["filter_output_v"]
    assert max(abs(pk["converter_max_v"]), abs(pk["converter_min_v"])) <= RATINGS["adc_input_v"]
    assert pk["tvs_a"] < RATINGS["tvs_peak_a"]
    assert pk["varistor_a"] < RATINGS["varistor_peak_a"]
    assert pk["pin_v"] > 100.0  # the generator really drives the pin


def test_injection_window_equals_linear_propagation_when_generator_off():
    """The nonlinear window integrator (radau3, full LVDT + filters + bias) from the linear
    front end's state reproduces the exact linear propagation when nothing conducts."""
    lv, bias = LvdtParams(), BiasParams()
    fe = FrameFrontEnd(FrameCircuit(lv, FLT, CONV, NoiseParams(0.0), bias=bias))
    z = np.zeros(7)
    for k in range(6):
        vc, z = fe.propagate(k * 2e-3, z, 0.5, 0.0, k)
    t0 = 6 * 2e-3
    vc_lin, _ = fe.propagate(t0, z, 0.5, 0.0, 6)
    never = InjectionParams("wf4", 3, "a", time_s=100.0)
    window = InjectionWindow(never, lv, FLT, LOAD, bias, 1e-6)
    n = 300
    vout, _, clamp = window.run(t0, z, np.full(n, 0.5), 0.0, np.zeros((2, n)), n)
    assert np.max(np.abs(vout - vc_lin[:, :n])) < 2e-4   # < 0.1 LSB
    assert clamp < 1e-8                                   # varistor and TVS off
