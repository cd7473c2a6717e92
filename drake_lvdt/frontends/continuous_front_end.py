"""The reference front end: LVDT and filter as continuous Drake states, the series noise and
the ADCs' sample-and-hold as discrete updates every microsecond.

    core position -> LVDT <-> [series noise] <-> filter <-> range converter -> sample-and-hold

A million integrator steps per simulated second: the slow, plain formulation the frame front
end (``frontends.frame_front_end``) is tested against. It models the dissertation's circuit with any
filter of ``TRANSIENT_FILTERS`` but none of the fault, bias-network or injection options.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.systems.analysis import SimulatorConfig
from pydrake.systems.primitives import Adder, Sine

from drake_lvdt.adc.adc_controller import AdcSchedule
from drake_lvdt.adc.sampler import AdcPairSampler
from drake_lvdt.frontends.frame_front_end import node_noise_gain
from drake_lvdt.frontends.front_end import FrontEnd
from drake_lvdt.sensor.lvdt import make_lvdt
from drake_lvdt.sensor.noise import NoiseSource
from drake_lvdt.sensor.range_converter import converter_lines, make_range_converter
from drake_lvdt.validation import check_positive


@dataclass(frozen=True)
class ContinuousFrontEndParams(FrontEnd, name="continuous", label="continuous (reference)",
                               color="tab:gray",
                               doc="LVDT and filter integrated by Drake, 1 MSPS sample-and-hold"):
    """``step_s``: the fixed Runge-Kutta 2 step. Every 1 us sample stops the integrator anyway;
    1 us is converged for the 3 kHz circuit (``tests/test_frame_front_end.py``).

    Parameters
    ----------
    step_s : float
        The integrator's fixed Runge-Kutta 2 step, s, > 0.
    """

    step_s: float = 1e-6

    def __post_init__(self):
        check_positive("step_s", self.step_s, "s")

    options = ("transient_filter",)

    def build(self, builder, acq, schedule: AdcSchedule, seed: int, core_position,
              core_velocity):
        return build(builder, acq, schedule, seed, core_position, core_velocity)

    def integrator(self, control_period_s: float) -> SimulatorConfig:
        """Fixed-step RK2: the 1 us samples stop the integrator at every step anyway."""
        return SimulatorConfig(integration_scheme="runge_kutta2", max_step_size=self.step_s,
                               use_error_control=False)


def build(builder, acq, schedule: AdcSchedule, seed: int, core_position, core_velocity):
    """The blocks of :meth:`ContinuousFrontEndParams.build`.

    Parameters
    ----------
    builder : DiagramBuilder
        The builder the blocks are added to.
    acq : AcquisitionConfig
        The acquisition chain (LVDT, transient filter, noise, range converters, ADCs, dummy
        channel).
    schedule : AdcSchedule
        The ADC schedule (samples per frame, frame and sample periods).
    seed : int
        The run's seed (the series or node noise), >= 0.
    core_position : OutputPort
        The normalised core position (-1..1 over the stroke).
    core_velocity : OutputPort
        The normalised core velocity, 1/s.
    """
    lvdt = builder.AddSystem(make_lvdt(acq.lvdt))
    exc = builder.AddNamedSystem("excitation", Sine(
        np.sqrt(2) * acq.lvdt.excitation_rms_v, acq.lvdt.omega_rad_s, 0.0, 1))
    flt = builder.AddSystem(acq.transient_filter.make_system())
    rc = builder.AddSystem(make_range_converter(acq.range_converters))
    builder.Connect(exc.get_output_port(0), lvdt.GetInputPort("excitation_voltage"))
    builder.Connect(core_position, lvdt.GetInputPort("core_position"))
    builder.Connect(core_velocity, lvdt.GetInputPort("core_velocity"))
    to_filter = lvdt.GetOutputPort("secondary_currents")
    to_lvdt = flt.GetOutputPort("input_voltages")
    if acq.noise.rms_v > 0 and acq.noise.injection == "series_voltage":
        src = builder.AddNamedSystem("series_noise", NoiseSource(
            acq.noise, seed, schedule.frame_period_s))
        add = builder.AddNamedSystem("noise_in_series", Adder(2, 2))
        builder.Connect(to_lvdt, add.get_input_port(0))
        builder.Connect(src.get_output_port(0), add.get_input_port(1))
        to_lvdt = add.get_output_port()
    elif acq.noise.rms_v > 0:        # node_current: into the pin node, i.e. into the filter
        load = converter_lines(acq.range_converters)[1]
        scale = 1.0 / node_noise_gain(acq.lvdt, acq.transient_filter, load, acq.noise)
        src = builder.AddNamedSystem("node_noise", NoiseSource(
            acq.noise, seed, schedule.frame_period_s, scale))
        add = builder.AddNamedSystem("noise_into_node", Adder(2, 2))
        builder.Connect(to_filter, add.get_input_port(0))
        builder.Connect(src.get_output_port(0), add.get_input_port(1))
        to_filter = add.get_output_port()
    builder.Connect(to_lvdt, lvdt.GetInputPort("secondary_voltages"))
    builder.Connect(to_filter, flt.GetInputPort("secondary_currents"))
    builder.Connect(flt.GetOutputPort("output_voltages"), rc.GetInputPort("input_voltages"))
    builder.Connect(rc.GetOutputPort("input_currents"), flt.GetInputPort("load_currents"))
    sampler = builder.AddNamedSystem("adc_sample_and_hold", AdcPairSampler(
        schedule, acq.adc, acq.dummy_channel_v))
    builder.Connect(rc.GetOutputPort("output_voltages"), sampler.GetInputPort("channel0_voltages"))
    return sampler.GetOutputPort("frame_voltages"), {
        "filter_output_voltages": flt.GetOutputPort("output_voltages")}
