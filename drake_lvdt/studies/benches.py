"""Time-domain test benches of the analog chain (LVDT, filter, range converter).

These reproduce the dissertation's electrical tables the way it measured them: run the
circuit in Drake's Simulator, let the start-up transient decay, then read amplitudes and
phases from the last whole carrier periods (a least-squares fit at the carrier frequency).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import (ConstantVectorSource, Gain, LogVectorOutput, Sine,
                                        TrajectorySource)
from pydrake.trajectories import PiecewisePolynomial

from drake_lvdt.sensor.lvdt import LvdtParams, check_core_position, make_lvdt
from drake_lvdt.sensor.phasor import METER_RESISTANCE_OHM
from drake_lvdt.sensor.range_converter import RangeConverterParams, make_range_converter
from drake_lvdt.sensor.transient_filter import TransientFilterParams, make_transient_filter
from drake_lvdt.validation import check_choice, check_positive

LOADS = ("meter", "filter", "converter")


@dataclass
class BenchRecord:
    """Logged signals, one row per microsecond."""

    t: np.ndarray
    excitation_v: np.ndarray
    primary_current_a: np.ndarray
    lvdt_terminal_v: np.ndarray            # (2, n)
    filter_output_v: np.ndarray | None = None   # (2, n)
    converter_output_v: np.ndarray | None = None  # (2, n)
    core_position: np.ndarray = field(default_factory=lambda: np.zeros(0))


def build_bench(load: str = "meter", position=1.0, lvdt: LvdtParams = LvdtParams(),
                flt: TransientFilterParams = TransientFilterParams(),
                converter: RangeConverterParams = RangeConverterParams(),
                meter_ohm: float = METER_RESISTANCE_OHM, log_period_s: float = 1e-6):
    """Diagram of LVDT + load driven by the 7 Vrms, 3 kHz excitation.

    ``position`` is a constant normalised core position or a PiecewisePolynomial x(t)
    (its derivative drives ``core_velocity``, so the dM/dt terms are exercised).
    """
    check_choice("load", load, LOADS)
    check_positive("meter_ohm", meter_ohm, "ohm")
    builder = DiagramBuilder()
    lvdt_sys = builder.AddSystem(make_lvdt(lvdt))
    amplitude = np.sqrt(2) * lvdt.excitation_rms_v
    exc = builder.AddNamedSystem("excitation", Sine(amplitude, lvdt.omega_rad_s, 0.0, 1))
    builder.Connect(exc.get_output_port(0), lvdt_sys.GetInputPort("excitation_voltage"))
    if isinstance(position, PiecewisePolynomial):
        x_src = builder.AddNamedSystem("core_position", TrajectorySource(position))
        builder.Connect(x_src.get_output_port(), lvdt_sys.GetInputPort("core_position"))
        v_src = builder.AddNamedSystem("core_velocity",
                                       TrajectorySource(position.derivative(1)))
        builder.Connect(v_src.get_output_port(), lvdt_sys.GetInputPort("core_velocity"))
        x_log = LogVectorOutput(x_src.get_output_port(), builder, log_period_s)
    else:
        check_core_position(position)
        x_src = builder.AddNamedSystem("core_position", ConstantVectorSource([position]))
        v_src = builder.AddNamedSystem("core_velocity", ConstantVectorSource([0.0]))
        builder.Connect(x_src.get_output_port(), lvdt_sys.GetInputPort("core_position"))
        builder.Connect(v_src.get_output_port(), lvdt_sys.GetInputPort("core_velocity"))
        x_log = None

    logs = {"excitation": LogVectorOutput(exc.get_output_port(0), builder, log_period_s),
            "ip": LogVectorOutput(lvdt_sys.GetOutputPort("primary_current"), builder,
                                  log_period_s)}
    if load == "meter":
        meter = builder.AddNamedSystem("meters", Gain(meter_ohm, 2))
        builder.Connect(lvdt_sys.GetOutputPort("secondary_currents"), meter.get_input_port())
        builder.Connect(meter.get_output_port(), lvdt_sys.GetInputPort("secondary_voltages"))
        logs["terminal"] = LogVectorOutput(meter.get_output_port(), builder, log_period_s)
    else:
        f = builder.AddSystem(make_transient_filter(flt))
        builder.Connect(lvdt_sys.GetOutputPort("secondary_currents"),
                        f.GetInputPort("secondary_currents"))
        builder.Connect(f.GetOutputPort("input_voltages"),
                        lvdt_sys.GetInputPort("secondary_voltages"))
        logs["terminal"] = LogVectorOutput(f.GetOutputPort("input_voltages"), builder,
                                           log_period_s)
        logs["filter"] = LogVectorOutput(f.GetOutputPort("output_voltages"), builder,
                                         log_period_s)
        if load == "filter":
            meter = builder.AddNamedSystem("meters", Gain(1.0 / meter_ohm, 2))
            builder.Connect(f.GetOutputPort("output_voltages"), meter.get_input_port())
            builder.Connect(meter.get_output_port(), f.GetInputPort("load_currents"))
        else:
            rc = builder.AddSystem(make_range_converter(converter))
            builder.Connect(f.GetOutputPort("output_voltages"), rc.GetInputPort("input_voltages"))
            builder.Connect(rc.GetOutputPort("input_currents"), f.GetInputPort("load_currents"))
            logs["converter"] = LogVectorOutput(rc.GetOutputPort("output_voltages"), builder,
                                                log_period_s)
    if x_log is not None:
        logs["x"] = x_log
    diagram = builder.Build()
    diagram.set_name(f"lvdt_bench_{load}")
    return diagram, logs


def run_bench(duration_s: float = 0.03, **kwargs) -> BenchRecord:
    """Simulate a bench from rest. The meter load (10 Mohm, L/R = 4 ns) is stiff, so it
    runs with Drake's Radau3 implicit integrator; the filtered benches are benign."""
    check_positive("duration_s", duration_s, "s")
    diagram, logs = build_bench(**kwargs)
    simulator = Simulator(diagram)
    stiff = kwargs.get("load", "meter") == "meter"
    ResetIntegratorFromFlags(simulator, "radau3" if stiff else "runge_kutta3", 1e-6)
    simulator.get_mutable_integrator().set_target_accuracy(1e-8)
    context = simulator.get_mutable_context()
    simulator.AdvanceTo(duration_s)

    def data(name):
        return logs[name].FindLog(context).data() if name in logs else None

    t = logs["excitation"].FindLog(context).sample_times()
    return BenchRecord(t=t, excitation_v=data("excitation")[0], primary_current_a=data("ip")[0],
                       lvdt_terminal_v=data("terminal"), filter_output_v=data("filter"),
                       converter_output_v=data("converter"),
                       core_position=data("x")[0] if "x" in logs else np.zeros(0))
