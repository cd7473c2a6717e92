"""Channel monitors and the hold / passivate logic (pure numpy) and their Drake wiring.

Expectations: synthetic frames whose amplitudes, crossings and clipping are known by
construction, the Cramer-Rao bound for the least-squares amplitude, hand-counted state
sequences of the hold/passivate logic, and the unmonitored loop (monitors must not change a
healthy run by a single bit).
"""

from __future__ import annotations

import numpy as np
import pytest

from drake_lvdt.config import LoopConfig
from drake_lvdt.config_io import update
from drake_lvdt.demod import DEMODULATORS
from drake_lvdt.demod.frame import FrameSpec, demodulate
from drake_lvdt.demod.monitors import (
    CLIP, FRAME, HOLD, LOS, NORMAL, PASSIVATED, RATIO, SUM, MonitorParams, carrier_fit,
    count_zero_crossings, frame_monitors, initial_status, nominal_amplitudes_codes,
    nominal_sum_codes, passivation_step)
from drake_lvdt.loop import simulate
from drake_lvdt.sensor.complete_filter import CompleteFilterParams, matched_range_converter
from drake_lvdt.adc.converter import AdcParams
from drake_lvdt.sensor.lvdt import LvdtParams
from drake_lvdt.sensor.transient_filter import TransientFilterParams
from drake_lvdt.sensor.range_converter import RangeConverterParams

N = 1200
T = np.arange(N) / 1e6
W = 2 * np.pi * 3000
OFFSET = 2024.0
SPEC = FrameSpec(offset_code=OFFSET)
P = MonitorParams()


def frame(amp_a, amp_b, offset=OFFSET, noise=0.0, seed=0, phase=0.3):
    rng = np.random.default_rng(seed)
    a = offset + amp_a * np.sin(W * T + phase) + noise * rng.standard_normal(N)
    b = offset + amp_b * np.sin(W * T + phase) + noise * rng.standard_normal(N)
    return np.clip(np.round(a), 0, 4095), np.clip(np.round(b), 0, 4095)


def bits_of(a, b, nominal=2400.0, algorithm="oversampling_averaging"):
    x, va, vb, ok = demodulate(a, b, SPEC, DEMODULATORS.default(algorithm))
    return frame_monitors(a, b, SPEC, va, vb, ok, nominal, P)


def test_carrier_fit_unbiased_and_at_the_cramer_rao_bound():
    amps = []
    for seed in range(200):
        a, _ = frame(800.0, 800.0, noise=60.0, seed=seed)
        c, amp = carrier_fit(a)
        amps.append(amp)
    amps = np.array(amps)
    assert np.mean(amps) == pytest.approx(800.0, abs=3 * 2.0)
    crb = np.sqrt(2 * (60.0**2 + 1 / 12) / N)   # sqrt(2 s^2 / N), quantisation included
    assert np.std(amps) == pytest.approx(crb, rel=0.2)


def test_zero_crossings():
    a, _ = frame(1000.0, 1000.0, phase=0.3)
    # 3.6 periods from phase 0.3 rad: crossings at k pi - 0.3, k = 1..7 within 0..7.2 pi
    assert count_zero_crossings(a, OFFSET, 100.0) == 7
    dead = OFFSET + np.random.default_rng(1).normal(0, 10, N)
    assert count_zero_crossings(dead, OFFSET, 100.0) == 0       # hysteresis +-5 sigma
    assert count_zero_crossings(np.full(N, 3000.0), OFFSET, 100.0) == 0


def test_healthy_frames_pass_each_algorithm():
    for algo in ("peak_detector", "oversampling_averaging", "synchronous"):
        for xa, xb in ((1200, 1200), (1650, 750), (750, 1650)):  # null and +-3.74 in
            r = bits_of(*frame(xa, xb, noise=40.0), algorithm=algo)
            assert r.bits == 0, (algo, xa, r)


def test_fault_signatures():
    # dead channel A (short to ground): ratio -1, loss of signal, sum down 50 %, no crossings
    a, b = frame(0.0, 1200.0, noise=5.0)
    assert bits_of(a, b).bits == SUM | RATIO | LOS | FRAME
    # open wire pulled out of band: channel A clipped at full scale
    a = np.full(N, 4095.0)
    assert bits_of(a, b).bits & (CLIP | LOS | FRAME) == CLIP | LOS | FRAME
    # both channels gone (excitation): sum and loss of signal
    a, b = frame(0.0, 0.0, noise=5.0)
    assert bits_of(a, b).bits & (SUM | LOS) == SUM | LOS
    # a sum 30 % high alone (e.g. a gain fault), ratio and crossings fine
    assert bits_of(*frame(1560, 1560)).bits == SUM
    # a sum 15 % low is within the +-20 % band
    assert bits_of(*frame(1020, 1020)).bits == 0


def test_hold_then_recover_on_a_transient():
    s = initial_status()
    s, use = passivation_step(s, LOS, 1.000, P)
    assert s[0] == HOLD and not use and s[3] == 1.000 and s[4] == 1
    for k in range(P.recover_frames - 1):
        s, use = passivation_step(s, 0, 1.002 + 2e-3 * k, P)
        assert s[0] == HOLD and not use
    s, use = passivation_step(s, 0, 1.010, P)
    assert s[0] == NORMAL and use and s[2] == LOS  # latched bits kept


def test_persistent_fault_passivates_after_hold_frames():
    s = initial_status()
    t = 0.5
    for k in range(P.hold_frames):
        s, _ = passivation_step(s, RATIO, t + 2e-3 * k, P)
        assert s[0] == HOLD
    s, use = passivation_step(s, RATIO, t + 2e-3 * P.hold_frames, P)
    assert s[0] == PASSIVATED and not use
    assert s[7] == pytest.approx(t + 2e-3 * P.hold_frames)  # hold_frames x 2 ms after
    s, use = passivation_step(s, 0, 1.0, P)                  # latched
    assert s[0] == PASSIVATED and not use


def test_recurring_fault_passivates_on_episode_limit():
    s = initial_status()
    t = 0.0
    for episode in range(P.max_episodes):
        s, _ = passivation_step(s, LOS, t, P)
        for _ in range(P.recover_frames):
            t += 2e-3
            s, _ = passivation_step(s, 0, t, P)
        assert s[0] == NORMAL
    s, _ = passivation_step(s, LOS, t + 2e-3, P)
    assert s[0] == PASSIVATED and s[4] == P.max_episodes + 1


def test_parameter_validation():
    for kw, name in ((dict(sum_band=-0.1), "sum_band"), (dict(hold_frames=-1), "hold_frames"),
                     (dict(recover_frames=0), "recover_frames"),
                     (dict(passivation="explode"), "passivation"),
                     (dict(nominal_sum_codes=0.0), "nominal_sum_codes")):
        with pytest.raises(ValueError, match=name):
            MonitorParams(**kw)


def test_nominal_sum_from_the_phasor_solution():
    """Simplified filter: Table 2.10's 2.879 + 0.958 Vrms at full extension scale with the
    converter gain; at mid stroke each channel carries half the (constant) sum."""
    adc = AdcParams()
    s = nominal_sum_codes(LvdtParams(), TransientFilterParams(), RangeConverterParams(), adc)
    a1, b1 = nominal_amplitudes_codes(0.748, LvdtParams(), TransientFilterParams(),
                                      RangeConverterParams(), adc)
    assert (a1 + b1) == pytest.approx(s, rel=0.01)      # the sum is constant over the travel
    assert (a1 - b1) / (a1 + b1) == pytest.approx(0.748 * 0.5, rel=0.02)  # eq. 4.2
    sc = nominal_sum_codes(LvdtParams(), CompleteFilterParams(), matched_range_converter(), adc)
    assert 2000 < s < 3000 and 2000 < sc < 3500


def test_monitors_do_not_change_a_healthy_run_and_do_not_trip_at_1_12_vrms():
    """0.4 s at Table 4.11's worst noise, worst-case ADC errors: no trip, and the monitored
    loop's trajectory is bit-identical to the unmonitored one (the gate passes 1 x current)."""
    base = {"simulation.duration_s": 0.4, "acquisition.noise.rms_v": 1.12,
            "acquisition.adc.gain_error_lsb": 2.0, "acquisition.adc.offset_error_lsb": 0.8,
            "acquisition.demod": "peak_detector"}
    on = simulate(update(LoopConfig(), {**base, "acquisition.monitors": MonitorParams()}))
    off = simulate(update(LoopConfig(), base))
    assert on.fault_status[3] == -1.0 and on.fault_status[4] == 0   # never detected
    assert np.array_equal(on.surface_deg, off.surface_deg)
    assert np.array_equal(on.measured_rod_in, off.measured_rod_in)
    assert off.fault_status is None
