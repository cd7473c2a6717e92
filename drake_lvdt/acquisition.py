"""The signal-acquisition path as one Drake subsystem (Fig. 3.35).

    rod position --(1/S_max)--> front end: LVDT <-> [series noise] <-> filter <-> range
        converter --> ADC pair (scheduled mux, sample-and-hold) --> frame conversion (ADC
        errors, quantizer) --> demodulator --> rod position [in]

The front end is a variant of ``FRONT_ENDS`` (``frame``: the circuit propagated exactly once
per frame; ``continuous``: the reference, integrated by Drake with a 1 MSPS sample-and-hold);
everything from the frame buffer on is the same code.

Two optional blocks, absent unless asked for (the redundant loop's faults the channel
monitors cannot see, ``sensor.faults``): ``core_fault`` puts a ``CoreLink`` between the rod
and the LVDT, ``ground_shift`` a ``GroundShiftStage`` between the front end and the ADCs.
"""

from __future__ import annotations

from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Gain

from drake_lvdt.adc.sampler import AdcFrameConverter
from drake_lvdt.demod.monitors import nominal_sum_codes
from drake_lvdt.demod.post_filter import NoPostFilter, coefficients
from drake_lvdt.demod.system import Demodulator
from drake_lvdt.sensor.faults import CoreLink, GroundShiftStage, ground_shift_gains
from drake_lvdt.validation import check_int_at_least

#: The chain's output ports, with their units.
OUTPUT_PORTS = {
    "measured_rod_position": "in", "channel_amplitudes": "codes", "frame_valid": "0/1",
    "frame_codes": "codes", "fault_status": "see demod.monitors.STATUS_FIELDS",
    "servo_enable": "0/1",
}


def make_acquisition_chain(acq=None, seed: int = 0, core_fault=None, ground_shift=None):
    """Diagram of the chain for ``acq`` (a ``config.AcquisitionConfig``; default: the loop's).

    Inputs ``rod_position`` [in], ``rod_velocity`` [in/s]; outputs ``measured_rod_position``
    [in], ``channel_amplitudes`` [codes, 2], ``frame_valid``, ``frame_codes``,
    ``fault_status`` and ``servo_enable`` (monitors, see ``demod.monitors``), and the front
    end's own (``filter_output_frame`` of the frame front end, ``filter_output_voltages`` of
    the continuous one). ``seed`` drives every random stream (series noise, ADC noise).
    ``core_fault``: a ``sensor.faults.CoreFaultParams`` (its channel is the caller's
    business); ``ground_shift``: a ``GroundShiftParams`` with its ``shift_v`` given.

    Parameters
    ----------
    acq : AcquisitionConfig or None
        The acquisition chain; None: ``AcquisitionConfig()``.
    seed : int
        The seed of every random stream (series noise, ADC noise), >= 0.
    core_fault : CoreFaultParams or None
        A fault of the link between the rod and the LVDT's core (a ``CoreLink``); None: none.
    ground_shift : GroundShiftParams or None
        A ground shift between the front end and the ADCs, its ``shift_v`` given; None: none.
    """
    from drake_lvdt.config import AcquisitionConfig

    acq = AcquisitionConfig() if acq is None else acq
    check_int_at_least("seed", seed, 0)
    builder = DiagramBuilder()
    stroke = acq.lvdt.stroke_in
    to_core = builder.AddNamedSystem("core_position_per_in", Gain(1.0 / stroke, 1))
    to_core_rate = builder.AddNamedSystem("core_velocity_per_in", Gain(1.0 / stroke, 1))
    if core_fault is None:
        builder.ExportInput(to_core.get_input_port(), "rod_position")
        builder.ExportInput(to_core_rate.get_input_port(), "rod_velocity")
    else:
        link = builder.AddNamedSystem("core_link", CoreLink(core_fault, acq.frame_period_s))
        builder.ExportInput(link.GetInputPort("rod_position"), "rod_position")
        builder.ExportInput(link.GetInputPort("rod_velocity"), "rod_velocity")
        builder.Connect(link.GetOutputPort("core_rod_position"), to_core.get_input_port())
        builder.Connect(link.GetOutputPort("core_rod_velocity"), to_core_rate.get_input_port())

    schedule = acq.schedule
    frame_voltages, extra = acq.front_end.build(
        builder, acq, schedule, seed, to_core.get_output_port(), to_core_rate.get_output_port())
    conv = builder.AddNamedSystem("adc_conversion", AdcFrameConverter(schedule, acq.adc, seed))
    nominal = None
    if acq.monitors is not None:  # the monitors' nominal sum: phasor solution of this chain
        nominal = acq.monitors.nominal_sum_codes or nominal_sum_codes(
            acq.lvdt, acq.transient_filter, acq.range_converter, acq.adc[0])
    post = None if isinstance(acq.post_filter, NoPostFilter) else coefficients(
        acq.post_filter, acq.frame_period_s)
    demod = builder.AddNamedSystem("demodulator", Demodulator(
        acq.demod, acq.frame_spec(), schedule, monitors=acq.monitors, nominal_sum_codes=nominal,
        post_filter=post))
    if ground_shift is not None:
        shift = builder.AddNamedSystem("ground_shift", GroundShiftStage(
            ground_shift, ground_shift.shift_v, ground_shift_gains(acq), schedule))
        builder.Connect(frame_voltages, shift.GetInputPort("frame_voltages"))
        frame_voltages = shift.GetOutputPort("shifted_frame_voltages")
    builder.Connect(frame_voltages, conv.GetInputPort("frame_voltages"))
    builder.Connect(conv.GetOutputPort("window_codes"), demod.GetInputPort("window_codes"))
    builder.ExportOutput(demod.GetOutputPort("rod_position"), "measured_rod_position")
    builder.ExportOutput(demod.GetOutputPort("channel_amplitudes"), "channel_amplitudes")
    builder.ExportOutput(demod.GetOutputPort("frame_valid"), "frame_valid")
    builder.ExportOutput(conv.GetOutputPort("frame_codes"), "frame_codes")
    builder.ExportOutput(demod.GetOutputPort("fault_status"), "fault_status")
    builder.ExportOutput(demod.GetOutputPort("servo_enable"), "servo_enable")
    for name, port in extra.items():
        builder.ExportOutput(port, name)
    diagram = builder.Build()
    diagram.set_name("acquisition_chain")
    return diagram
