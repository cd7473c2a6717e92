"""The ADC test bench of Fig. 3.28 and the controller test of Fig. 3.33, as Drake diagrams:
the eq. 3.37 signal sampled by ``AdcPairSampler`` (1 MSPS, channel 0 permanently selected)
and converted by ``AdcFrameConverter``; the ``AdcController`` simulated at the dissertation's
0.1 us step."""

from __future__ import annotations

import time

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Adder, ConstantVectorSource, LogVectorOutput, Sine

from drake_lvdt.adc.adc_controller import AdcController, AdcSchedule
from drake_lvdt.adc.converter import TEST_AMPLITUDE_V, TEST_FREQUENCY_HZ, TEST_OFFSET_V, AdcParams
from drake_lvdt.adc.sampler import AdcFrameConverter, AdcPairSampler
from drake_lvdt.validation import ParameterError, check_positive


def _adc_test_diagram(adc: AdcParams, seed: int):
    """Fig. 3.28: the eq. 3.37 signal into both sample-and-holds, channel 0 always selected,
    converted per frame and logged once per frame."""
    schedule = AdcSchedule(windows=((0, 2e-3),))  # channel 0 permanently selected
    builder = DiagramBuilder()
    w = 2 * np.pi * TEST_FREQUENCY_HZ
    sine = builder.AddNamedSystem("test_sine", Sine(TEST_AMPLITUDE_V, w, 0.0, 2))
    offset = builder.AddNamedSystem("test_offset", ConstantVectorSource([TEST_OFFSET_V] * 2))
    adder = builder.AddNamedSystem("eq_3_37", Adder(2, 2))
    builder.Connect(sine.get_output_port(0), adder.get_input_port(0))
    builder.Connect(offset.get_output_port(), adder.get_input_port(1))
    sampler = builder.AddNamedSystem("adc_sampler", AdcPairSampler(schedule, (adc, adc)))
    conv = builder.AddNamedSystem("adc_converter", AdcFrameConverter(schedule, (adc, adc), seed))
    builder.Connect(adder.get_output_port(), sampler.GetInputPort("channel0_voltages"))
    builder.Connect(sampler.GetOutputPort("frame_voltages"), conv.GetInputPort("frame_voltages"))
    period = schedule.frame_period_s
    log_codes = LogVectorOutput(conv.GetOutputPort("frame_codes"), builder, period)
    log_volts = LogVectorOutput(sampler.GetOutputPort("frame_voltages"), builder, period)
    return builder.Build(), schedule, log_codes, log_volts


def run_adc_test(duration_s: float = 0.1, adc: AdcParams = AdcParams(), seed: int = 0):
    """Simulate the Table 3.8 diagram; returns (codes (2, n), held volts (2, n), wall s).

    A publish at t = 2k ms sees the complete frame k - 1 (the sample of t = 2k ms is a
    discrete update at the start of the next step); the t = 0 publish is skipped.

    Parameters
    ----------
    duration_s : float
        Length of the simulation, s: a whole number (1 or more) of 2 ms frames.
    adc : AdcParams
        The converter (both ADCs).
    seed : int
        The run's seed.
    """
    check_positive("duration_s", duration_s, "s")
    diagram, schedule, log_codes, log_volts = _adc_test_diagram(adc, seed)
    frames = duration_s / schedule.frame_period_s
    if abs(frames - round(frames)) > 1e-9 or round(frames) < 1:
        raise ParameterError("duration_s", duration_s, f"is invalid: must be a whole number "
                             f"(>= 1) of {schedule.frame_period_s * 1e3:g} ms frames", "s")
    simulator = Simulator(diagram)
    t0 = time.perf_counter()
    simulator.AdvanceTo(duration_s)
    wall = time.perf_counter() - t0
    ctx = simulator.get_context()
    t = log_codes.FindLog(ctx).sample_times()
    keep = t > 0.5 * schedule.frame_period_s
    n = schedule.samples_per_frame

    def unpack(log):
        d = log.FindLog(ctx).data()[:, keep]  # (2n, frames)
        return np.vstack([d[:n].T.ravel(), d[n:].T.ravel()])

    codes, volts = unpack(log_codes), unpack(log_volts)
    if codes.shape[1] != int(round(duration_s / schedule.sample_period_s)):
        raise RuntimeError(f"expected {duration_s / schedule.sample_period_s:.0f} samples, "
                           f"got {codes.shape[1]}")
    return codes, volts, wall


def simulate_adc_controller(mst_s: float = 1e-7, frames: int = 2):
    """AdcController (default schedule: channel 0 for 1.2 ms, 7 dummy windows) simulated in
    Drake with the dissertation's MST; returns (t, selected_channel, data_ready).

    Parameters
    ----------
    mst_s : float
        Simulation step, the schedule's sample period, s.
    frames : int
        Number of frames simulated.
    """
    schedule = AdcSchedule(sample_period_s=mst_s)
    builder = DiagramBuilder()
    ctrl = builder.AddNamedSystem("adc_controller", AdcController(schedule))
    log_c = LogVectorOutput(ctrl.GetOutputPort("selected_channel"), builder, mst_s)
    log_r = LogVectorOutput(ctrl.GetOutputPort("data_ready"), builder, mst_s)
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(frames * schedule.frame_period_s)
    ctx = simulator.get_context()
    return (log_c.FindLog(ctx).sample_times(), log_c.FindLog(ctx).data()[0],
            log_r.FindLog(ctx).data()[0])


