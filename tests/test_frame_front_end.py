"""The frame-exact front end against the continuous reference, and against the phasor solution.

Both front ends feed the same ``AdcFrameConverter`` and ``Demodulator``; what differs is how
the held voltages of a frame (``frame_voltages``: ADC A then ADC B, 2000 samples each) are
produced. The continuous reference integrates LVDT + filter as Drake continuous states (RK2,
fixed 1 us step, the chain's standard setting) and samples them every microsecond; the frame
front end propagates the same linear circuit exactly once per 2 ms frame with x frozen on
10 blocks of 200 us. Both read the same noise stream (seeded by (seed, 20, frame)) and the ADC
noise of both comes from the same (seed, converter, frame) generators, so with equal seeds the
outputs should agree up to (noise held for 1 us in most tests, for speed; the package
default of 0.1 us in one)

* the reference's integration error: RK2 is second order, its error at h = 1 us is ~0.4 mV
  without noise and up to ~0.85 mV with 0.238 Vrms of 1-us-held noise (it drops 4x when h
  halves: 0.37, 0.092, 0.023 mV at 1, 0.5, 0.25 us; RK3 at 1 us leaves ~0.002 mV), and
* the frame front end's frozen-x error when the rod moves: ~dV/dx x (x change over a block).

Tolerances (LSB = 10 V / 4095 = 2.442 mV):

* RK2 reference: held voltages within 1.2 mV (< 0.5 LSB, so codes differ by at most one
  code step even where the INL table narrows a code to 0.5 LSB), measured max 0.37 mV
  (constant x), 0.75 mV (0.238 V noise, seed 3; 0.84 mV over 20 frames of seed 0), 0.51 mV
  (moving rod); codes identical for >= 85 % of the channel-0 window (measured 91-92 %: with
  an offset d between the two, a sample changes code with probability ~d / LSB), never by more
  than one code; positions within 5e-4 in (measured <= 2.1e-4 in).
  The first frame holds the start-up transient, where RK2's error is largest: 2.5 mV (~1 LSB),
  measured 1.6 mV.
* RK3 reference (error-controlled, max step 1 us) at constant x with noise: 0.025 mV (0.01 LSB),
  measured 0.009 mV; codes identical for >= 99.5 % of the window (measured 99.95 %); positions
  within 5e-5 in (measured 1.6e-5 in).
* moving rod, the frozen-x error alone (against the same front end with 100 blocks, which
  matches the RK3 reference to 0.002 mV): within dV/dx v T_block (0.30 V/in x 5 in/s x
  200 us = 0.30 mV), measured 0.22 mV (0.22 mV against RK3 too); with 40 blocks per frame
  within 0.02 mV (measured 0.005 mV).
* default noise update (0.1 us): the reference then steps 0.1 us; 0.025 mV, measured 0.004 mV.
* steady state against the phasor solution: the requested 0.2 %; the match is in fact exact
  (same linear circuit, exact discretisation): measured 3e-14 relative, so 1e-9 is asserted too.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np
import pytest
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from drake_lvdt.acquisition import make_acquisition_chain
from drake_lvdt.adc.adc_controller import AdcSchedule
from drake_lvdt.adc.converter import AdcParams, crosstalk_matrix
from drake_lvdt.adc.sampler import AdcPairSampler
from drake_lvdt.config import AcquisitionConfig
from drake_lvdt.frontends import FRONT_ENDS
from drake_lvdt.frontends.frame_front_end import FrameCircuit, FrameFrontEnd, FrameFrontEndParams
from drake_lvdt.numerics import lti
from drake_lvdt.sensor.lvdt import LvdtParams
from drake_lvdt.sensor.noise import NoiseParams
from drake_lvdt.sensor.phasor import solve_steady_state
from drake_lvdt.sensor.range_converter import RangeConverterParams, transfer_coefficients
from drake_lvdt.sensor.transient_filter import TransientFilterParams

FRAME_S = 2e-3
N = 2000                    # samples per frame
FRAMES = 10                 # 20 ms; frame 0 is the start-up, frames 1..9 are compared
LSB_V = AdcParams().lsb_v   # 2.442 mV
WINDOW = np.r_[0:1200, N:N + 1200]  # channel-0 window of ADC A and ADC B in frame_voltages
RAMP_START_IN, RAMP_RATE_IN_S = 1.0, 5.0

# The series noise is updated every 1 us here (one reference event per sample; the package
# default, 1e-7 s, makes the reference stop 10x per sample: see the last comparison test).
NOISE_UPDATE_S = 1e-6

TOL_RK2_V = 1.2e-3          # < 0.5 LSB
TOL_RK2_FIRST_FRAME_V = 2.5e-3
TOL_RK3_V = 2.5e-5
TOL_POSITION_IN = 5e-4
TOL_POSITION_RK3_IN = 5e-5


class Run(NamedTuple):
    voltages: np.ndarray    # (frames, 2 N) held voltages of frame k - 1 read at t_k
    codes: np.ndarray       # (frames, 2 N) frame_codes at t_k
    positions: np.ndarray   # (frames,) measured_rod_position at t_k


def _rod_sources(builder, rod_in, rate_in_s, t_end):
    if rate_in_s == 0.0:
        return (builder.AddSystem(ConstantVectorSource([rod_in])),
                builder.AddSystem(ConstantVectorSource([0.0])))
    ramp = PiecewisePolynomial.FirstOrderHold([0.0, t_end],
                                              [[rod_in, rod_in + rate_in_s * t_end]])
    return (builder.AddSystem(TrajectorySource(ramp)),
            builder.AddSystem(TrajectorySource(ramp.derivative(1))))


@functools.lru_cache(maxsize=None)
def simulate(front_end: str, noise_vrms: float = 0.0, rod_in: float = 2.0,
             rate_in_s: float = 0.0, seed: int = 0, integrator: str = "runge_kutta2",
             frames: int = FRAMES, noise_update_s: float = NOISE_UPDATE_S,
             injection: str = "series_voltage", channels: str = "independent",
             converter_b: RangeConverterParams | None = None) -> Run:
    """The acquisition chain driven through its rod_position / rod_velocity inputs; after each
    AdvanceTo(t_k) (the frame event at t_k still pending) record the frame the demodulator is
    about to read, from the front end's own ``frame_voltages`` port."""
    cfg = AcquisitionConfig(front_end=FRONT_ENDS.default(front_end),
                            noise=NoiseParams(noise_vrms, noise_update_s, injection, channels),
                            converter_b=converter_b)
    builder = DiagramBuilder()
    chain = builder.AddSystem(make_acquisition_chain(cfg, seed))
    x_src, v_src = _rod_sources(builder, rod_in, rate_in_s, (frames + 1) * FRAME_S)
    builder.Connect(x_src.get_output_port(), chain.GetInputPort("rod_position"))
    builder.Connect(v_src.get_output_port(), chain.GetInputPort("rod_velocity"))
    diagram = builder.Build()
    sim = Simulator(diagram)
    if front_end == "continuous":
        ResetIntegratorFromFlags(sim, integrator, 1e-6)
    root = sim.get_mutable_context()
    front = chain.GetSubsystemByName(
        "frame_front_end" if front_end == "frame" else "adc_sample_and_hold")
    sim.Initialize()
    volts, codes, pos = [], [], []
    for k in range(1, frames + 1):
        sim.AdvanceTo(k * FRAME_S)
        ctx = chain.GetMyContextFromRoot(root)
        volts.append(front.GetOutputPort("frame_voltages").Eval(
            front.GetMyContextFromRoot(root)).copy())
        codes.append(chain.GetOutputPort("frame_codes").Eval(ctx).copy())
        pos.append(chain.GetOutputPort("measured_rod_position").Eval(ctx)[0])
    return Run(np.array(volts), np.array(codes), np.array(pos))


def _compare(fast: Run, ref: Run):
    dv = np.abs(fast.voltages - ref.voltages)
    same = fast.codes[1:, WINDOW] == ref.codes[1:, WINDOW]
    dcode = np.abs(fast.codes - ref.codes)
    # positions: the first two readings are the initial value and the start-up frame
    dx = np.abs(fast.positions[2:] - ref.positions[2:])
    return dict(first=dv[0].max(), rest=dv[1:].max(), same=same.mean(), dcode=dcode.max(),
                dx=dx.max())


def _assert_rk2_agreement(fast: Run, ref: Run):
    c = _compare(fast, ref)
    assert c["first"] < TOL_RK2_FIRST_FRAME_V, c
    assert c["rest"] < TOL_RK2_V, c
    assert c["dcode"] <= 1, c
    assert c["same"] >= 0.85, c
    assert c["dx"] < TOL_POSITION_IN, c
    return c


# --------------------------------------------------------------- against the RK2 reference

def test_constant_position_no_noise():
    assert TOL_RK2_V < 0.5 * LSB_V and TOL_RK3_V < 0.011 * LSB_V
    fast, ref = simulate("frame"), simulate("continuous")
    _assert_rk2_agreement(fast, ref)
    # Steady state with 6 whole carrier periods per frame: every frame after the first
    # repeats (to the start-up decay), in both front ends.
    np.testing.assert_allclose(fast.voltages[-1], fast.voltages[-2], atol=1e-5)
    assert fast.positions[-1] == pytest.approx(2.0, abs=0.02)


def test_channel_b_with_its_own_converter():
    """Channel B's converter with other parts (R2 + 1 %, a 1 mV op-amp offset): the frame
    front end against the continuous reference within the same tolerances, and channel B's
    codes moved by the change while channel A's did not (beyond a code)."""
    from dataclasses import replace

    a = RangeConverterParams()
    b = replace(a, r2_ohm=a.r2_ohm * 1.01, opamp=replace(a.opamp, offset_voltage_v=1e-3))
    fast, ref = simulate("frame", converter_b=b), simulate("continuous", converter_b=b)
    _assert_rk2_agreement(fast, ref)
    matched = simulate("frame")
    n = fast.codes.shape[1] // 2
    assert np.abs(fast.codes[1:, :n] - matched.codes[1:, :n]).max() <= 1
    assert np.abs(fast.codes[1:, n:] - matched.codes[1:, n:]).max() >= 3


def test_noise_0238_vrms_same_stream():
    fast = simulate("frame", noise_vrms=0.238, seed=3)
    ref = simulate("continuous", noise_vrms=0.238, seed=3)
    _assert_rk2_agreement(fast, ref)
    # The agreement is not because the noise is small: another realisation of the same noise
    # moves the held voltages > 20x more than the front ends differ.
    other = simulate("frame", noise_vrms=0.238, seed=4)
    rms = lambda d: np.sqrt(np.mean(d[1:, WINDOW] ** 2))  # noqa: E731
    assert rms(fast.voltages - other.voltages) > 20 * rms(fast.voltages - ref.voltages)


def test_moving_rod_ramp_5_in_per_s():
    kw = dict(rod_in=RAMP_START_IN, rate_in_s=RAMP_RATE_IN_S)
    fast, ref = simulate("frame", **kw), simulate("continuous", **kw)
    _assert_rk2_agreement(fast, ref)
    # Both follow the ramp: 5 in/s x 2 ms = 0.01 in per frame.
    for run in (fast, ref):
        assert np.mean(np.diff(run.positions[2:])) == pytest.approx(0.01, rel=0.1)


# ------------------------------------------------- against a much more accurate reference

def test_difference_is_the_references_integration_error():
    """With RK3 (error-controlled, 1 us max step) the reference moves onto the frame front
    end: the RK2 residual above is RK2's, not the frame propagation's."""
    fast = simulate("frame", noise_vrms=0.238, seed=3, frames=6)
    ref = simulate("continuous", noise_vrms=0.238, seed=3, integrator="runge_kutta3", frames=6)
    c = _compare(fast, ref)
    assert c["rest"] < TOL_RK3_V, c
    assert c["same"] >= 0.995, c
    assert c["dcode"] <= 1, c
    assert c["dx"] < TOL_POSITION_RK3_IN, c


def test_default_noise_update_period_1e7_s():
    """With the package's default noise (updated every 0.1 us, the dissertation's MST) the
    reference stops at every update, so RK2 effectively steps 0.1 us and nearly vanishes:
    measured 0.004 mV (0.015 mV in the start-up frame), codes 99.9 % identical. The frame
    front end integrates the sub-sample noise exactly (Phi_p^m Gamma_p per sub-interval)."""
    kw = dict(noise_vrms=0.238, seed=3, frames=3, noise_update_s=1e-7)
    fast, ref = simulate("frame", **kw), simulate("continuous", **kw)
    c = _compare(fast, ref)
    assert c["first"] < 2 * TOL_RK3_V and c["rest"] < TOL_RK3_V, c
    assert c["same"] >= 0.995 and c["dcode"] <= 1, c
    assert c["dx"] < TOL_POSITION_RK3_IN, c


def _standalone_frame_front_end(blocks: int, frames: int, rod_in: float, rate_in_s: float,
                                noise_vrms: float = 0.0, seed: int = 0) -> np.ndarray:
    """FrameFrontEnd alone (core position in normalised units), as the chain builds it."""
    cfg = AcquisitionConfig()
    stroke = cfg.lvdt.stroke_in
    builder = DiagramBuilder()
    ffe = builder.AddSystem(FrameFrontEnd(FrameCircuit(
        cfg.lvdt, cfg.transient_filter, cfg.range_converter,
        NoiseParams(noise_vrms, NOISE_UPDATE_S), cfg.schedule, cfg.adc,
        cfg.dummy_channel_v, FrameFrontEndParams(blocks)), seed=seed))
    x_src, v_src = _rod_sources(builder, rod_in / stroke, rate_in_s / stroke,
                                (frames + 1) * FRAME_S)
    builder.Connect(x_src.get_output_port(), ffe.GetInputPort("core_position"))
    builder.Connect(v_src.get_output_port(), ffe.GetInputPort("core_velocity"))
    diagram = builder.Build()
    sim = Simulator(diagram)
    root = sim.get_mutable_context()
    out = []
    for k in range(1, frames + 1):
        sim.AdvanceTo(k * FRAME_S)
        out.append(ffe.GetOutputPort("frame_voltages").Eval(
            ffe.GetMyContextFromRoot(root)).copy())
    return np.array(out)


def test_moving_rod_frozen_x_error_bound_and_convergence():
    """The frame front end's own approximation: x frozen on each 200 us block. Against the
    same front end with 100 blocks (20 us; it matches the RK3 reference to 0.002 mV):
    within slope x (x change over a block); 40 blocks within 0.02 mV."""
    frames = 6
    kw = dict(frames=frames, rod_in=RAMP_START_IN, rate_in_s=RAMP_RATE_IN_S)
    default = _standalone_frame_front_end(10, **kw)
    np.testing.assert_allclose(    # the standalone build is the chain's front end
        default, simulate("frame", rod_in=RAMP_START_IN, rate_in_s=RAMP_RATE_IN_S).voltages[
            :frames], rtol=0, atol=1e-9)
    fine = _standalone_frame_front_end(40, **kw)
    finest = _standalone_frame_front_end(100, **kw)
    # Bound: slope of the held amplitude (phasor, per inch) x the x change over a block.
    x_end = RAMP_START_IN + RAMP_RATE_IN_S * frames * FRAME_S
    flt = TransientFilterParams()
    slope = max(
        np.max(np.abs(solve_steady_state((x + 1e-3) / 5.0, "converter", flt=flt).converter_output_v
                      - solve_steady_state(x / 5.0, "converter", flt=flt).converter_output_v))
        / 1e-3 for x in (RAMP_START_IN, x_end))
    assert 0.25 < slope < 0.35                                     # ~0.30 V/in
    bound = slope * RAMP_RATE_IN_S * FRAME_S / 10                  # 10 blocks of 200 us
    err = np.abs(default - finest)[1:].max()
    assert err < bound, (err, bound)
    assert np.abs(fine - finest)[1:].max() < 2e-5
    # Without motion the blocks are exact: the block count changes nothing.
    still = dict(frames=3, rod_in=RAMP_START_IN, rate_in_s=0.0)
    np.testing.assert_allclose(_standalone_frame_front_end(10, **still),
                               _standalone_frame_front_end(40, **still), rtol=0, atol=1e-9)


# -------------------------------------------------------------------------- determinism

def test_same_seed_same_outputs_other_seed_different():
    a = simulate("frame", noise_vrms=0.238, seed=5)
    simulate.cache_clear()  # really rebuild and rerun, not a cached result
    b = simulate("frame", noise_vrms=0.238, seed=5)
    c = simulate("frame", noise_vrms=0.238, seed=6)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    assert np.sqrt(np.mean((a.voltages - c.voltages)[1:, WINDOW] ** 2)) > 0.01   # > 10 mV
    assert np.mean(a.codes[1:, WINDOW] != c.codes[1:, WINDOW]) > 0.5
    assert np.all(a.positions[2:] != c.positions[2:])
    # The reference is seeded the same way (short run: it costs ~0.1 s per frame).
    r1 = simulate("continuous", noise_vrms=0.238, seed=5, frames=3)
    simulate.cache_clear()
    r2 = simulate("continuous", noise_vrms=0.238, seed=5, frames=3)
    for x, y in zip(r1, r2):
        np.testing.assert_array_equal(x, y)


# ----------------------------------------------------- steady state against the phasors

@pytest.mark.parametrize("x", [-1.0, -0.748, 0.0, 0.4, 0.748, 1.0])
def test_steady_state_matches_phasor_solution(x):
    """Held channel-0 window of a settled frame, fitted with c + a sin wt + b cos wt, against
    ``solve_steady_state(x, "converter")``: amplitude m |Vc| within 0.2 %, phase within
    0.01 deg, DC within 1 mV; and, as measured (3e-14), exact to 1e-9."""
    frames = 15   # 30 ms: the slowest start-up mode (primary, ~0.4 ms) has long decayed
    v = _standalone_frame_front_end(10, frames, 5.0 * x, 0.0)
    held = v[-1].reshape(2, N)[:, :1200]
    w0 = crosstalk_matrix(AdcParams())[0, 0]    # 1: the selected channel's own weight
    t = (frames - 1) * FRAME_S + np.arange(1200) * 1e-6
    w = LvdtParams().omega_rad_s
    basis = np.column_stack([np.ones_like(t), np.sin(w * t), np.cos(w * t)])
    fit = np.linalg.lstsq(basis, held.T / w0, rcond=None)[0]      # (3, 2)
    phasor_fit = fit[1] + 1j * fit[2]            # |P| sin(wt + angle P)
    ss = solve_steady_state(x, "converter", flt=TransientFilterParams())
    m, _, _, _ = transfer_coefficients()
    np.testing.assert_allclose(ss.converter_output_v, m * ss.filter_output_v)
    np.testing.assert_allclose(np.abs(phasor_fit), np.abs(ss.converter_output_v), rtol=2e-3)
    np.testing.assert_allclose(np.degrees(np.angle(phasor_fit / ss.converter_output_v)), 0.0,
                               atol=0.01)
    np.testing.assert_allclose(fit[0], ss.converter_output_dc_v, atol=1e-3)
    np.testing.assert_allclose(phasor_fit, ss.converter_output_v, rtol=1e-9)
    np.testing.assert_allclose(fit[0], ss.converter_output_dc_v, rtol=1e-9)


# --------------------------------------------------------- reference sampler frame timing

def test_sampler_reads_the_completed_frame_despite_float_event_times():
    """Drake times the 1 us events as j * 1e-6 and the frame events as k * 2e-3; for k = 7
    the sample event of frame 7's first sample comes *before* the frame event (by one ulp).
    The sampler must still deliver frame 6 intact at t = 14 ms (it double-buffers)."""
    assert 14000 * 1e-6 < 7 * 2e-3 and 12000 * 1e-6 == 6 * 2e-3
    schedule = AdcSchedule()
    adc = (AdcParams(), AdcParams())
    builder = DiagramBuilder()
    sampler = builder.AddSystem(AdcPairSampler(schedule, adc))
    t_end = 0.02
    ramp = PiecewisePolynomial.FirstOrderHold([0.0, t_end], [[0.0, 1e3 * t_end],
                                                             [0.0, -1e3 * t_end]])
    src = builder.AddSystem(TrajectorySource(ramp))    # v = (1000 t, -1000 t) volts
    builder.Connect(src.get_output_port(), sampler.get_input_port())
    diagram = builder.Build()
    sim = Simulator(diagram)
    root = sim.get_mutable_context()
    w0 = crosstalk_matrix(adc[0])[schedule.channel_of_sample(), 0]
    for k in range(1, 10):
        sim.AdvanceTo(k * FRAME_S)
        out = sampler.GetOutputPort("frame_voltages").Eval(
            sampler.GetMyContextFromRoot(root)).reshape(2, N)
        t_samples = (k - 1) * FRAME_S + np.arange(N) * 1e-6
        np.testing.assert_allclose(out[0], w0 * 1e3 * t_samples, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(out[1], -w0 * 1e3 * t_samples, rtol=1e-9, atol=1e-12)


# ------------------------------------------------ the node-current noise of Fig. 4.14

def test_node_current_common_noise_same_stream():
    # Against the RK3 reference (the noise reaching the filter is larger than with the series
    # source, and so is RK2's integration error: 1.5 mV).
    kw = dict(noise_vrms=0.238, seed=3, injection="node_current", channels="common", frames=6)
    fast = simulate("frame", **kw)
    ref = simulate("continuous", integrator="runge_kutta3", **kw)
    c = _compare(fast, ref)
    assert c["rest"] < TOL_RK3_V and c["same"] >= 0.995 and c["dx"] < TOL_POSITION_RK3_IN, c
    other = simulate("frame", **dict(kw, seed=4))
    rms = lambda d: np.sqrt(np.mean(d[1:, WINDOW] ** 2))  # noqa: E731
    assert rms(fast.voltages - other.voltages) > 20 * rms(fast.voltages - ref.voltages)


@pytest.mark.parametrize("channels", ["common", "independent"])
@pytest.mark.parametrize("hold_s", [1e-7, 1e-6])
def test_node_noise_gain_is_the_spectral_integral(channels, hold_s):
    # A second formulation: the pin's variance as the integral of |H(f)|^2 times the spectrum
    # of a unit-variance sequence held for tau, tau sinc^2(f tau), over all frequencies
    # (two-sided), H the pin's response to the node current(s) of the continuous circuit.
    from drake_lvdt.frontends.frame_front_end import (circuit_matrices, node_noise_gain,
                                                      state_layout)
    from drake_lvdt.sensor.lvdt import LvdtParams
    from drake_lvdt.sensor.transient_filter import TransientFilterParams

    lvdt, flt = LvdtParams(), TransientFilterParams()
    load = transfer_coefficients(RangeConverterParams())[2:]
    noise = NoiseParams(1.0, hold_s, "node_current", channels)
    a, b = circuit_matrices(0.0, 0.0, lvdt, flt, load, noise_injection="node_current")
    nc, _ = state_layout(flt)
    a, b = a[:nc, :nc], b[:nc]
    g1 = 1.0 / flt.resistance_ohm
    c = np.zeros(nc)
    c[3], c[1] = 1.0, -1.0 / g1                          # u = v_first - i_coil / G_1 + n / G_1
    d = np.array([1.0 / g1, 0.0])
    f = np.concatenate([[0.0], np.logspace(0, np.log10(2e3 / hold_s), 40000)])
    inputs = [np.array([1.0, 1.0])] if channels == "common" else [np.eye(2)[0], np.eye(2)[1]]
    power = np.zeros(f.size)
    for w in inputs:
        h = np.array([c @ np.linalg.solve(2j * np.pi * fk * np.eye(nc) - a, b @ w) + d @ w
                      for fk in f])
        power += np.abs(h) ** 2
    var = 2 * np.trapezoid(power * hold_s * np.sinc(f * hold_s) ** 2, f)
    assert node_noise_gain(lvdt, flt, load, noise) == pytest.approx(np.sqrt(var), rel=0.02)


def test_common_noise_is_one_sequence_for_both_channels():
    from drake_lvdt.sensor.noise import noise_frame
    both = noise_frame(NoiseParams(0.5, channels="common"), 7, 3, 1000)
    np.testing.assert_array_equal(both[0], both[1])
    assert both[0].std() == pytest.approx(0.5, rel=0.1)


# ------------------------------------------- the stacked propagation against a plain one

def _augmented_matrices(x, xdot, lvdt, flt, load, shorted=()):
    """The simplified circuit written out by hand (eqs. 3.21-3.24 and the filter's node),
    z = [i_p, i_a, i_b, vc_a, vc_b, sin, cos, 1]: L di/dt = [V sin, vc_a + n_a, vc_b + n_b]
    - (R + R_f on the secondaries + xdot dL/dx) i, C dvc/dt = -i_sec - (g vc + i0); a
    shorted secondary sees 0 V (no R_f, no noise), its capacitor discharges through R_f."""
    from drake_lvdt.sensor.lvdt import inductance_matrix, inductance_slope

    g, i0 = load
    linv = np.linalg.inv(inductance_matrix(x, lvdt))
    r = np.diag(lvdt.resistances_ohm + np.array([0.0, flt.resistance_ohm,
                                                 flt.resistance_ohm]))
    r = r + xdot * inductance_slope(lvdt)
    drive = np.zeros((3, 8))
    drive[0, 5] = np.sqrt(2.0) * lvdt.excitation_rms_v
    drive[1, 3] = drive[2, 4] = 1.0
    noise_in = np.eye(3)[:, 1:].copy()
    for k in shorted:
        drive[1 + k] = 0.0
        r[1 + k, 1 + k] -= flt.resistance_ohm
        noise_in[1 + k] = 0.0
    a = np.zeros((8, 8))
    a[:3] = linv @ drive
    a[:3, :3] -= linv @ r
    b = np.zeros((8, 2))
    b[:3] = linv @ noise_in
    c = flt.capacitance_f
    a[3, 1] = a[4, 2] = -1.0 / c
    a[3, 3] = a[4, 4] = -g / c
    a[3, 7] = a[4, 7] = -i0 / c
    for k in shorted:
        a[3 + k, 1 + k] = 0.0
        a[3 + k, 3 + k] = -(1.0 / flt.resistance_ohm + g) / c
    w = lvdt.omega_rad_s
    a[5, 6], a[6, 5] = w, -w
    return a, b


@pytest.mark.parametrize("shorted", [(), (0,), (1,)])
def test_circuit_matrices_match_the_hand_written_simplified_circuit(shorted):
    from drake_lvdt.frontends.frame_front_end import circuit_matrices
    from drake_lvdt.sensor.range_converter import RangeConverterParams, transfer_coefficients
    from drake_lvdt.sensor.transient_filter import TransientFilterParams

    lvdt, flt = LvdtParams(), TransientFilterParams()
    load = transfer_coefficients(RangeConverterParams())[2:]
    wiring = ("ok",) + tuple("short" if k in shorted else "ok" for k in range(2))
    xs = np.array([-0.9, 0.0, 0.37])
    a, b = circuit_matrices(xs, 2.5, lvdt, flt, load, wiring)
    for k, x in enumerate(xs):
        ref_a, ref_b = _augmented_matrices(x, 2.5, lvdt, flt, load, shorted)
        np.testing.assert_allclose(a[k], ref_a, rtol=1e-12, atol=1e-12 * np.abs(ref_a).max())
        np.testing.assert_allclose(b[k], ref_b, rtol=1e-12, atol=1e-12 * np.abs(ref_b).max())
        one = circuit_matrices(x, 2.5, lvdt, flt, load, wiring)
        np.testing.assert_array_equal(one[0], a[k])


def _plain_frames(fe, frames, x0, xdot):
    """The frame front end's definition, computed the plain way: per block
    scipy.linalg.expm of the Van Loan matrix over one noise update, then every noise
    sub-interval stepped one by one (20 000 matrix-vector products per frame)."""
    from scipy.linalg import expm

    from drake_lvdt.frontends.frame_front_end import circuit_matrices
    from drake_lvdt.sensor.noise import noise_frame

    seed, fe = fe.seed, fe.circuit
    nc, sub = fe._nc, fe._noise_sub
    n, blocks, h = fe._n, fe._blocks, fe._h
    m = n // blocks
    z = np.concatenate([np.zeros(nc), [0.0, 1.0, 1.0]])
    out = []
    for k in range(frames):
        t0, x_frame = k * fe.schedule.frame_period_s, x0 + xdot * k * fe.schedule.frame_period_s
        raw = fe._noise_scale * noise_frame(fe.noise, seed, k, n * sub)
        vc = np.empty((2, n))
        for blk in range(blocks):
            wiring = fe.wiring_at(t0 + blk * m * h)
            z[[c for c in range(3) if wiring[c] == "open"]] = 0.0
            x = min(max(x_frame + xdot * (blk + 0.5) * m * h, -1.0), 1.0)
            a, b = circuit_matrices(x, xdot, fe.lvdt, fe.flt, fe._load, wiring, fe.bias,
                                    fe.noise.injection)
            big = np.zeros((nc + 5, nc + 5))
            big[:nc + 3, :nc + 3], big[:nc + 3, nc + 3:] = a, b
            e = expm(big * h / sub)
            phi, gamma = e[:nc + 3, :nc + 3], e[:nc + 3, nc + 3:]
            for j in range(blk * m, (blk + 1) * m):
                vc[:, j] = z[list(fe._out_rows)]
                for q in range(sub):
                    z = phi @ z + gamma @ raw[:, j * sub + q]
        out.append(vc)
    return np.array(out)


@pytest.mark.parametrize("case, x0, xdot", [
    ("series_noise", 0.3, 0.9), ("series_noise", 0.985, 0.6), ("series_noise", -0.2, -3.0),
    ("node_common_complete_bias", 0.3, 0.9), ("intermittent", 0.3, 0.9)])
def test_tabulated_propagation_matches_the_plain_one(case, x0, xdot):
    """Moving core (0.9 / s is 4.5 in/s; with the dM/dt terms), noise, any circuit: the
    front end (transitions interpolated from ``BlockTable``, the blocks' samples by doubling
    in one compiled call, the noise's response by a scan over the stack) against the plain sample-by-sample recursion of exact exponentials, within
    the 1e-8 V that ``frontends.block_table`` derives for the interpolation (measured
    1.2e-9 V; 4e-9 V with the intermittent open). Also near the end of the stroke (the
    one-sided stencil) and at 3 / s, beyond the xdot columns."""
    from drake_lvdt.sensor.complete_filter import CompleteFilterParams, \
        matched_range_converter
    from drake_lvdt.sensor.faults import FaultParams
    from drake_lvdt.sensor.lightning import BiasParams

    kw = {"series_noise": dict(noise=NoiseParams(0.238)),
          "node_common_complete_bias": dict(
              flt=CompleteFilterParams(), converter=matched_range_converter(),
              bias=BiasParams(), noise=NoiseParams(0.1, injection="node_current",
                                                   channels="common")),
          "intermittent": dict(bias=BiasParams(), noise=NoiseParams(0.1), fault=FaultParams(
              "intermittent", "a", 0.0023, 1e-3, 0.5))}[case]
    fe = FrameFrontEnd(FrameCircuit(**kw), seed=4)
    frames = 3
    plain = _plain_frames(fe, frames, x0, xdot)
    z = np.zeros(fe.circuit._nc)
    for k in range(frames):
        vc, z = fe.propagate(k * 2e-3, z, x0 + xdot * k * 2e-3, xdot, k)
        np.testing.assert_allclose(vc, plain[k], rtol=0, atol=1e-8)


@pytest.mark.parametrize("m", [1, 2, 3, 37, 128, 200])
def test_doubling_gives_the_matrix_powers(m):
    """``lti.free_response`` (the compiled doubling the frame kernel runs per block) against
    numpy's matrix powers times the state, column by column, for any number of samples."""
    rng = np.random.default_rng(7)
    phi = 0.25 * rng.normal(size=(8, 8)) + 0.5 * np.eye(8)
    z0 = rng.normal(size=8)
    got = lti.free_response(lti.squarings(phi, m + 1), z0, m)
    want = np.stack([np.linalg.matrix_power(phi, j) @ z0 for j in range(m)], axis=1)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())


@pytest.mark.parametrize("m, blocks", [(1, 1), (2, 3), (37, 1), (200, 10)])
def test_scan_gives_the_convolution_with_the_matrix_powers(m, blocks):
    """``lti.scan_forced`` (the compiled scan of the noise's response) against its
    definition, s[j] = sum over l < j of Phi^(j-1-l) f[l], with numpy's matrix powers, for a
    stack of blocks each with its own Phi, and for one matrix."""
    rng = np.random.default_rng(11)
    phis = 0.25 * rng.normal(size=(blocks, 5, 5)) + 0.5 * np.eye(5)
    forced = rng.normal(size=(blocks, 5, m))
    squares = [np.stack(q) for q in zip(*(lti.squarings(p, m + 1) for p in phis))]
    got = lti.scan_forced(squares, forced)
    want = np.zeros((blocks, 5, m + 1))
    for b in range(blocks):
        for j in range(1, m + 1):
            want[b, :, j] = sum(np.linalg.matrix_power(phis[b], j - 1 - l) @ forced[b, :, l]
                                for l in range(j))
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
    one = lti.scan_forced(lti.squarings(phis[0], m + 1), forced[0])
    np.testing.assert_array_equal(one, got[0])


def test_scan_rounds_each_product_as_sequential_fused_multiply_adds():
    """The arithmetic ``lti.scan_blocks`` defines, bit for bit: at each level, each entry of
    Phi^k s is a0 x0 rounded, then a fused multiply-add (one rounding) per further l in
    order, then the sum with s; here computed exactly with fractions and rounded once per
    operation, on the top-left block of larger squarings (as the front end passes them)."""
    from fractions import Fraction

    def fma(a, b, c):
        return float(Fraction(a) * Fraction(b) + Fraction(c))

    rng = np.random.default_rng(5)
    blocks, n, m, levels = 2, 3, 9, 4
    squares = rng.normal(size=(blocks, levels, n + 2, n + 2))
    forced = rng.normal(size=(blocks, n, m))
    want = np.zeros((blocks, n, m + 1))
    want[:, :, 1:] = forced
    for b in range(blocks):
        shift, k = 1, 0
        while shift <= m:
            q, s = squares[b, k], want[b].copy()
            for i in range(n):
                for j in range(m + 1 - shift):
                    acc = q[i, 0] * s[0, j]
                    for l in range(1, n):
                        acc = fma(q[i, l], s[l, j], acc)
                    want[b, i, shift + j] = s[i, shift + j] + acc
            shift, k = 2 * shift, k + 1
    np.testing.assert_array_equal(lti.scan_blocks(squares, forced), want)


@pytest.mark.parametrize("blocks, m, sub", [(10, 200, 10), (3, 7, 1), (1, 5, 4)])
def test_noise_forcing_is_the_noise_map_times_the_reordered_frame(blocks, m, sub):
    """``frontends.frame_front_end._forcing`` (compiled, reading the frame's noise in place) against
    numpy's formulation: G_b times the frame's noise reordered to rows 2 q + c (sub-interval
    q, channel c) and columns j (the block's samples)."""
    from drake_lvdt.frontends.frame_front_end import _forcing

    rng = np.random.default_rng(9)
    noise_map = rng.normal(size=(blocks, 5, 2 * sub))
    raw = rng.normal(size=(2, blocks * m * sub))
    want = noise_map @ raw.reshape(2, blocks, m, sub).transpose(1, 3, 0, 2).reshape(
        blocks, 2 * sub, m)
    np.testing.assert_allclose(_forcing(noise_map, raw, m, sub), want, rtol=0,
                               atol=1e-13 * np.abs(want).max())


def test_held_voltages_clip_at_each_channels_rails():
    """``frontends.frame_front_end._held`` (compiled) against numpy's formulation of the range converter
    and mux, bit for bit, on voltages that drive both channels beyond both rails."""
    from drake_lvdt.adc.sampler import mux_weights
    from drake_lvdt.frontends.frame_front_end import _held
    from drake_lvdt.sensor.range_converter import channel_rails, converter_lines

    base = RangeConverterParams()
    converter = (base, RangeConverterParams(r2_ohm=1.01 * base.r2_ohm))
    (m, b), _ = converter_lines(converter)
    low, high = channel_rails(converter)
    w0, dummy = mux_weights(AdcSchedule(), (AdcParams(), AdcParams()), 0.3)
    sensed = np.linspace(-40.0, 40.0, 2 * w0.shape[1]).reshape(2, -1)
    want = w0 * np.clip(m[:, None] * sensed + b[:, None], low[:, None], high[:, None]) + dummy
    got = _held(sensed, m, b, low, high, w0, dummy)
    assert np.array_equal(got, want)
    assert (got == w0 * low[:, None] + dummy).any() and (got == w0 * high[:, None] + dummy).any()


def test_block_table_reproduces_its_nodes_and_cubics():
    """``BlockTable`` on a known function: exact at the nodes, exact for a cubic in x times
    a quadratic in xdot (the interpolants' degrees), and its nodes computed once."""
    from drake_lvdt.frontends.block_table import X_STEP, BlockTable

    calls = []

    def poly(x, v):
        return np.stack([1 + x - 2 * x ** 3 + v * x ** 2 - 0.5 * v ** 2, np.cos(x + v)], axis=1)

    def counted(x, v):
        calls.append(len(x))
        return poly(x, v)

    table = BlockTable(counted)
    xs = np.array([-1.0, -0.9937, 0.0, 0.41, 0.999, 1.0])
    for v in (0.0, 0.37, -2.5):
        got = table.lookup(xs, v)
        np.testing.assert_allclose(got[:, 0], poly(xs, np.full(xs.size, v))[:, 0],
                                   rtol=0, atol=1e-12)
    nodes = np.array([-1.0, -1.0 + 7 * X_STEP, 0.5])
    np.testing.assert_allclose(table.lookup(nodes, 1.0)[:, 1], np.cos(nodes + 1.0),
                               rtol=0, atol=1e-12)
    computed = table.nodes
    table.lookup(xs, 0.2)
    assert table.nodes == computed and sum(calls) == 3 * computed


def test_a_shared_block_table_gives_the_bits_of_a_fresh_one():
    """``block_table`` shares one table per circuit in a process. A run whose table was
    filled by another run's nodes (another trajectory, with noise) computes the same bits as
    the same run on an empty table, and the two front ends share the table object."""
    from drake_lvdt.frontends.frame_front_end import block_table
    from drake_lvdt.sensor.faults import OK_WIRING

    def run(x0, xdot, frames=6):
        fe = FrameFrontEnd(FrameCircuit(noise=NoiseParams(0.238)), seed=4)
        z, out = np.zeros(fe.circuit._nc), []
        for k in range(frames):
            vc, z = fe.propagate(k * 2e-3, z, x0 + xdot * k * 2e-3, xdot, k)
            out.append(vc)
        return fe, np.array(out), z

    block_table.cache_clear()
    _, fresh, z_fresh = run(0.31, 0.8)
    block_table.cache_clear()
    other, _, _ = run(-0.5, -3.0, frames=20)          # other nodes first
    fe, shared, z_shared = run(0.31, 0.8)
    assert fe.circuit._table(OK_WIRING) is other.circuit._table(OK_WIRING)
    assert np.array_equal(shared, fresh) and np.array_equal(z_shared, z_fresh)


def test_each_channel_has_its_own_range_converter():
    """Channel B's converter with other parts (R2 + 1 %, a 1 mV op-amp offset): channel B's
    held voltages are those of a chain whose converters are both B's, and channel A's those
    of a chain whose converters are both A's, but for the coupling of the loads through the
    coils: B's converter draws about 5 V x (1/749 - 1/753) / kohm = 3.5e-8 A less from its
    node, a few microvolts across a 150 ohm coil (1e-5 V allowed, 1/240 of an LSB; the
    third frame, past the start-up transient). Against the matched chain, channel B moves by
    (m_B v' + b_B) - (m_A v + b_A) of ``transfer_coefficients``, v and v' its filter outputs
    (B's own load moves v' by some 1e-5 V)."""
    from dataclasses import replace

    a = RangeConverterParams()
    b = replace(a, r2_ohm=a.r2_ohm * 1.01,
                opamp=replace(a.opamp, offset_voltage_v=1e-3))
    def run(pair):
        circuit, z = FrameCircuit(converter=pair), np.zeros(5)
        for k in range(3):
            held, vc, z, _ = circuit.frame(0.002 * k, z, None, 0.3, 0.0)
        return held, vc

    held_ab, vc_ab = run((a, b))
    held_aa, vc_aa = run((a, a))
    held_bb, _ = run((b, b))
    np.testing.assert_allclose(held_ab[0], held_aa[0], rtol=0, atol=1e-5)
    np.testing.assert_allclose(held_ab[1], held_bb[1], rtol=0, atol=1e-5)
    (ma, ba, _, _), (mb, bb, _, _) = transfer_coefficients(a), transfer_coefficients(b)
    w0 = FrameCircuit()._w0[1]          # the mux's channel-0 weight (crosstalk, eq. 3.31)
    np.testing.assert_allclose(held_ab[1] - held_aa[1],
                               w0 * (mb * vc_ab[1] + bb - (ma * vc_aa[1] + ba)),
                               rtol=0, atol=1e-12)
    assert abs(bb - ba) > 1e-3           # the test sees the change it checks


def test_range_converter_system_per_channel():
    """``make_range_converter`` with a pair: output k = m_k v_k + b_k and input current
    g_k v_k + i0_k of channel k's own ``transfer_coefficients``."""
    from dataclasses import replace

    from drake_lvdt.sensor.range_converter import make_range_converter

    a = RangeConverterParams()
    b = replace(a, rf_ohm=a.rf_ohm * 1.02, r1_ohm=a.r1_ohm * 0.99)
    system = make_range_converter((a, b))
    context = system.CreateDefaultContext()
    v = np.array([1.5, -2.0])
    system.GetInputPort("input_voltages").FixValue(context, v)
    out = system.GetOutputPort("output_voltages").Eval(context)
    cur = system.GetOutputPort("input_currents").Eval(context)
    for k, p in enumerate((a, b)):
        m, off, g, i0 = transfer_coefficients(p)
        assert out[k] == pytest.approx(m * v[k] + off, rel=1e-14)
        assert cur[k] == pytest.approx(g * v[k] + i0, rel=1e-12)


def test_circuit_from_config_takes_every_part_of_the_configuration():
    """``FrameCircuit.from_config`` against the configuration's own fields, each changed from
    its default (a field left behind would keep the default)."""
    from drake_lvdt.config import AcquisitionConfig
    from drake_lvdt.demod.analog import HalfWaveRc
    from drake_lvdt.sensor.complete_filter import CompleteFilterParams
    from drake_lvdt.sensor.faults import FaultParams
    from drake_lvdt.sensor.lightning import BiasParams, InjectionParams

    acq = AcquisitionConfig(
        lvdt=LvdtParams(excitation_rms_v=6.0), transient_filter=CompleteFilterParams(),
        noise=NoiseParams(0.1), front_end=FrameFrontEndParams(5), dummy_channel_v=0.3,
        bias_network=BiasParams(), fault=FaultParams("open", "b", 0.01),
        demod=HalfWaveRc())
    circuit = FrameCircuit.from_config(acq)
    assert (circuit.lvdt, circuit.flt, circuit.noise) == (acq.lvdt, acq.transient_filter,
                                                          acq.noise)
    assert circuit.converter == acq.range_converters and circuit.schedule == acq.schedule
    assert (circuit.fault, circuit.bias) == (acq.fault, acq.bias_network)
    assert circuit._blocks == 5 and circuit.analog[1] == acq.demod
    assert circuit.state_size == 7 and circuit.injection is None
    assert np.any(circuit._dummy != FrameCircuit()._dummy)
    struck = FrameCircuit.from_config(AcquisitionConfig(
        transient_filter=CompleteFilterParams(), injection=InjectionParams(time_s=0.01)))
    assert struck.injection == InjectionParams(time_s=0.01) and struck.analog is None
