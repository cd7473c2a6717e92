"""The signal-acquisition path as one Drake subsystem (Fig. 3.35).

    rod position --(1/5 in)--> LVDT <-> [series noise] <-> filter <-> range converter
        --> ADC pair (1 MSPS, scheduled mux) --> frame conversion --> demodulator --> inches

``front_end="continuous"`` is the reference: LVDT and filter are continuous Drake states,
the noise sources and the ADC sample-and-hold are discrete updates every microsecond.
``front_end="frame"`` replaces the analog part up to the sample-and-hold with
``FrameFrontEnd`` (exact per-frame propagation of the same linear circuit, see its module);
everything from the frame buffer on is the same code.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Adder, Gain, Sine

from drake_lvdt.adc.controller import AdcSchedule
from drake_lvdt.adc.converter import AdcParams
from drake_lvdt.adc.sampler import AdcFrameConverter, AdcPairSampler
from drake_lvdt.demod.algorithms import DemodParams
from drake_lvdt.demod.demodulator import Demodulator, digital_offset_code
from drake_lvdt.demod.monitors import MonitorParams, nominal_sum_codes
from drake_lvdt.sensor.frame_front_end import FaultParams, FrameFrontEnd
from drake_lvdt.sensor.lightning import BiasParams, InjectionParams
from drake_lvdt.sensor.lvdt import LvdtParams, make_lvdt
from drake_lvdt.sensor.noise import NoiseParams, SeriesNoiseSource
from drake_lvdt.sensor.range_converter import RangeConverterParams, make_range_converter
from drake_lvdt.sensor.transient_filter import TransientFilterParams, make_transient_filter
from drake_lvdt.validation import check_choice, check_int_at_least

FRONT_ENDS = ("frame", "continuous")


@dataclass(frozen=True)
class AcquisitionConfig:
    lvdt: LvdtParams = LvdtParams()
    transient_filter: TransientFilterParams = TransientFilterParams()
    converter: RangeConverterParams = RangeConverterParams()
    adc: tuple = (AdcParams(), AdcParams(inl_seed=2018))  # two converters, two INL tables
    schedule: AdcSchedule = AdcSchedule()
    demod: DemodParams = DemodParams()
    noise: NoiseParams = NoiseParams()
    front_end: str = "frame"
    seed: int = 0
    dummy_channel_v: float = 0.0
    fault: FaultParams | None = None
    bias_network: BiasParams | None = None      # open-wire pull-ups (issue 6)
    injection: InjectionParams | None = None    # DO-160 pin injection
    monitors: MonitorParams | None = None       # channel monitors + hold/passivate

    def __post_init__(self):
        check_choice("front_end", self.front_end, FRONT_ENDS)
        options = {"fault": self.fault, "bias_network": self.bias_network,
                   "injection": self.injection, "monitors": self.monitors}
        used = [k for k, v in options.items() if v is not None]
        if used and self.front_end != "frame":
            raise ValueError(f"{', '.join(used)} need front_end='frame' (the continuous "
                             "reference front end models the fault-free chain)")
        check_int_at_least("seed", self.seed, 0)
        if len(self.adc) != 2:
            raise ValueError(f"adc must hold the two converters' AdcParams, got {len(self.adc)}")


def make_acquisition_chain(cfg: AcquisitionConfig = AcquisitionConfig()):
    """Diagram with inputs ``rod_position`` [in], ``rod_velocity`` [in/s] and outputs
    ``measured_rod_position`` [in], ``channel_amplitudes`` [codes, 2], ``frame_valid``,
    ``frame_codes``, ``fault_status`` and ``servo_enable`` (monitors, see demod.monitors), and
    ``filter_output_frame`` (frame front end) or ``filter_output_voltages`` (continuous)."""
    builder = DiagramBuilder()
    stroke = cfg.lvdt.stroke_in
    to_core = builder.AddNamedSystem("core_position_per_in", Gain(1.0 / stroke, 1))
    to_core_rate = builder.AddNamedSystem("core_velocity_per_in", Gain(1.0 / stroke, 1))
    builder.ExportInput(to_core.get_input_port(), "rod_position")
    builder.ExportInput(to_core_rate.get_input_port(), "rod_velocity")

    if cfg.front_end == "frame":
        noise = NoiseParams(cfg.noise.rms_v, cfg.noise.update_period_s, cfg.seed)
        front = builder.AddNamedSystem("frame_front_end", FrameFrontEnd(
            cfg.lvdt, cfg.transient_filter, cfg.converter, noise, cfg.schedule, cfg.adc,
            cfg.dummy_channel_v, fault=cfg.fault, bias=cfg.bias_network,
            injection=cfg.injection))
        builder.Connect(to_core.get_output_port(), front.GetInputPort("core_position"))
        builder.Connect(to_core_rate.get_output_port(), front.GetInputPort("core_velocity"))
        frame_voltages = front.GetOutputPort("frame_voltages")
        builder.ExportOutput(front.GetOutputPort("filter_output_frame"), "filter_output_frame")
    else:
        lvdt = builder.AddSystem(make_lvdt(cfg.lvdt))
        exc = builder.AddNamedSystem("excitation", Sine(
            np.sqrt(2) * cfg.lvdt.excitation_rms_v, cfg.lvdt.omega_rad_s, 0.0, 1))
        flt = builder.AddSystem(make_transient_filter(cfg.transient_filter))
        rc = builder.AddSystem(make_range_converter(cfg.converter))
        builder.Connect(exc.get_output_port(0), lvdt.GetInputPort("excitation_voltage"))
        builder.Connect(to_core.get_output_port(), lvdt.GetInputPort("core_position"))
        builder.Connect(to_core_rate.get_output_port(), lvdt.GetInputPort("core_velocity"))
        builder.Connect(lvdt.GetOutputPort("secondary_currents"),
                        flt.GetInputPort("secondary_currents"))
        if cfg.noise.rms_v > 0:
            src = builder.AddNamedSystem("series_noise", SeriesNoiseSource(
                NoiseParams(cfg.noise.rms_v, cfg.noise.update_period_s, cfg.seed),
                cfg.schedule.frame_period_s))
            add = builder.AddNamedSystem("noise_in_series", Adder(2, 2))
            builder.Connect(flt.GetOutputPort("input_voltages"), add.get_input_port(0))
            builder.Connect(src.get_output_port(0), add.get_input_port(1))
            builder.Connect(add.get_output_port(), lvdt.GetInputPort("secondary_voltages"))
        else:
            builder.Connect(flt.GetOutputPort("input_voltages"),
                            lvdt.GetInputPort("secondary_voltages"))
        builder.Connect(flt.GetOutputPort("output_voltages"), rc.GetInputPort("input_voltages"))
        builder.Connect(rc.GetOutputPort("input_currents"), flt.GetInputPort("load_currents"))
        sampler = builder.AddNamedSystem("adc_sample_and_hold", AdcPairSampler(
            cfg.schedule, cfg.adc, cfg.dummy_channel_v))
        builder.Connect(rc.GetOutputPort("output_voltages"),
                        sampler.GetInputPort("channel0_voltages"))
        builder.ExportOutput(flt.GetOutputPort("output_voltages"), "filter_output_voltages")
        frame_voltages = sampler.GetOutputPort("frame_voltages")

    conv = builder.AddNamedSystem("adc_conversion", AdcFrameConverter(
        cfg.schedule, cfg.adc, cfg.seed))
    nominal = None
    if cfg.monitors is not None:  # the monitors' nominal sum: phasor solution of this chain
        nominal = cfg.monitors.nominal_sum_codes or nominal_sum_codes(
            cfg.lvdt, cfg.transient_filter, cfg.converter, cfg.adc[0])
    demod = builder.AddNamedSystem("demodulator", Demodulator(
        cfg.demod, cfg.schedule, digital_offset_code(cfg.converter, cfg.adc[0]),
        monitors=cfg.monitors, nominal_sum_codes=nominal))
    builder.Connect(frame_voltages, conv.GetInputPort("frame_voltages"))
    builder.Connect(conv.GetOutputPort("frame_codes"), demod.GetInputPort("frame_codes"))
    builder.ExportOutput(demod.GetOutputPort("rod_position"), "measured_rod_position")
    builder.ExportOutput(demod.GetOutputPort("channel_amplitudes"), "channel_amplitudes")
    builder.ExportOutput(demod.GetOutputPort("frame_valid"), "frame_valid")
    builder.ExportOutput(conv.GetOutputPort("frame_codes"), "frame_codes")
    builder.ExportOutput(demod.GetOutputPort("fault_status"), "fault_status")
    builder.ExportOutput(demod.GetOutputPort("servo_enable"), "servo_enable")
    diagram = builder.Build()
    diagram.set_name("acquisition_chain")
    return diagram
