"""The redundant sensing of the loop: N acquisition chains on one rod and their consolidation.

:func:`add_redundant_sensing` adds to the loop's builder, for ``LoopConfig.redundancy``:

    rod position, velocity --> chain 1 .. N (``acquisition.make_acquisition_chain``: each its
        own LVDT, filter, converters, ADCs, demodulator, monitors, noise and faults)
      --> rigging (each channel's calibration, if ``redundancy.rigging`` is given)
      --> channel positions [in] and channel status --> Consolidator (``consolidation``:
          cross-channel monitor, mid-value select / mean, reconfiguration)
      --> consolidated rod position [in] (what the controller reads) and servo enable

with the flight phase (a constant source of the configuration's phase) and the arbiter's
verdict as the consolidator's inputs: a constant "no verdict", or with ``redundancy.arbiter``
the model-based arbiter's (``arbiter``), which :func:`add_arbiter` connects once the servo
current it runs on exists. :func:`add_redundant_pressure` is the same consolidation for the load pressure the
pressure-feedback controller reads: it takes one port per pressure channel from whatever
provides them (a transducer model, or the actuator's chamber pressures directly).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from pydrake.systems.primitives import AffineSystem, ConstantVectorSource, Multiplexer

from drake_lvdt.acquisition import make_acquisition_chain
from drake_lvdt.analysis.sampled_data import acquisition_sensor
from drake_lvdt.demod import DEMODULATORS
from drake_lvdt.demod.monitors import STATUS_SIZE
from drake_lvdt.redundancy.arbiter import ModelArbiter
from drake_lvdt.redundancy.consolidation import Consolidator, healthy_statuses, no_verdict
from drake_lvdt.redundancy.cross_channel_monitor import FLIGHT, GROUND, MonitorStep
from drake_lvdt.redundancy.redundancy_config import (SENSOR_ARRANGEMENTS, channel_acquisitions,
                                                     channel_seed, flight_phase)
from drake_lvdt.sensor.faults import blind_shift_v

#: Name prefix of the redundant sensing's blocks (the drawings group them by it).
SENSING = "redundant_sensing/"


@dataclass
class RedundantSensing:
    """The ports and handles :func:`add_redundant_sensing` returns.

    Parameters
    ----------
    measured : OutputPort
        The consolidated rod position, in (what the controller reads).
    servo_enable : OutputPort
        The consolidator's servo enable, 0/1.
    channel_positions : OutputPort
        The channels' rod positions, in, N.
    channel_status : OutputPort
        The channels' own status, N x ``STATUS_SIZE``.
    redundancy_status : OutputPort
        The consolidator's state (``monitor.STATE_FIELDS``, then ``monitor.CHANNEL_FIELDS`` per
        channel).
    fault_status : OutputPort
        Channel 1's own status.
    chains : list
        The chain Diagrams, channel 1 first.
    consolidator : Consolidator
        The consolidator block.
    """

    measured: object              # consolidated rod position [in]
    servo_enable: object          # 0/1
    channel_positions: object     # [in, N]
    channel_status: object        # [N x STATUS_SIZE]
    redundancy_status: object
    fault_status: object          # channel 1's own status
    chains: list                  # the chain Diagrams, channel 1 first
    consolidator: Consolidator


def monitor_step(cfg, acqs, threshold=None, period_s=None) -> MonitorStep:
    """The ``MonitorStep`` of ``cfg.redundancy.monitor`` for channels with the acquisition
    configurations ``acqs`` (``threshold``: given, else the monitor's, else the derived
    table's).

    Parameters
    ----------
    cfg : LoopConfig
        The loop (its ``redundancy.monitor`` and control period).
    acqs : tuple of AcquisitionConfig or None
        The channels' acquisition configurations (for the derived threshold; None with
        ``threshold`` given).
    threshold : float or None
        The threshold, in the value's unit; None: ``redundancy.monitor.threshold_in``, else the
        derived table's.
    period_s : float or None
        The frame period, s; None: ``cfg.control_period_s``.
    """
    from drake_lvdt.redundancy.thresholds import threshold_in

    p = cfg.redundancy.monitor
    period = cfg.control_period_s if period_s is None else period_s
    if threshold is None:
        threshold = p.threshold_in if p.threshold_in is not None else threshold_in(acqs)
    gain = period / p.equalization_s if p.equalization_s > 0.0 else 0.0
    return MonitorStep(threshold, p.confirm_frames, int(round(p.fade_s / period)),
                       p.max_hold_frames, gain)


def _chain_faults(cfg, channel: int):
    """(core fault, ground shift) of channel ``channel``'s chain."""
    red = cfg.redundancy
    core = red.core_fault
    if core is not None and not (core.channel == channel or SENSOR_ARRANGEMENTS.of(
            red.sensor).shared_core):
        core = None
    shift = red.ground_shift
    if shift is not None and shift.shift_v is None:
        shift = dataclasses.replace(shift, shift_v=blind_shift_v(
            cfg.acquisition, cfg.actuator.kinematics.stroke_in))
    return core, shift


def add_redundant_sensing(builder, cfg, rod_position, rod_velocity) -> RedundantSensing:
    """The N chains and their consolidator (module docstring) in ``builder``, driven by the
    ``rod_position`` [in] and ``rod_velocity`` [in/s] ports. With ``redundancy.arbiter`` the
    consolidator's ``arbiter_verdict`` is left for :func:`add_arbiter`.

    Parameters
    ----------
    builder : DiagramBuilder
        The loop's builder.
    cfg : LoopConfig
        The loop (its acquisition and redundancy trees and seed).
    rod_position : OutputPort
        The actuator's rod position, in.
    rod_velocity : OutputPort
        The actuator's rod velocity, in/s.
    """
    acqs = channel_acquisitions(cfg)
    n = len(acqs)
    values = builder.AddNamedSystem(SENSING + "channel_positions", Multiplexer([1] * n))
    statuses = builder.AddNamedSystem(SENSING + "channel_status",
                                      Multiplexer([STATUS_SIZE] * n))
    chains = []
    for k, acq in enumerate(acqs, start=1):
        core, shift = _chain_faults(cfg, k)
        chain = builder.AddNamedSystem(f"acquisition_chain_{k}", make_acquisition_chain(
            acq, channel_seed(cfg.simulation.seed, k), core_fault=core, ground_shift=shift))
        builder.Connect(rod_position, chain.GetInputPort("rod_position"))
        builder.Connect(rod_velocity, chain.GetInputPort("rod_velocity"))
        position = chain.GetOutputPort("measured_rod_position")
        if cfg.redundancy.rigging:      # x -> (x - offset) / gain, a static C++ block
            offset, gain = cfg.redundancy.rigging[k - 1]
            rig = builder.AddNamedSystem(f"{SENSING}rigging_{k}", AffineSystem(
                np.zeros((0, 0)), np.zeros((0, 1)), np.zeros(0), np.zeros((1, 0)),
                [[1.0 / gain]], [-offset / gain]))
            builder.Connect(position, rig.get_input_port())
            position = rig.get_output_port()
        builder.Connect(position, values.get_input_port(k - 1))
        builder.Connect(chain.GetOutputPort("fault_status"), statuses.get_input_port(k - 1))
        chains.append(chain)
    consolidator = builder.AddNamedSystem(SENSING + "consolidator", Consolidator(
        n, monitor_step(cfg, acqs), cfg.control_period_s))
    builder.Connect(values.get_output_port(0), consolidator.GetInputPort("channel_values"))
    builder.Connect(statuses.get_output_port(0), consolidator.GetInputPort("channel_status"))
    _constant_inputs(builder, consolidator, cfg, n, SENSING,
                     verdict=cfg.redundancy.arbiter is None)
    return RedundantSensing(
        consolidator.GetOutputPort("consolidated_value"),
        consolidator.GetOutputPort("servo_enable"), values.get_output_port(0),
        statuses.get_output_port(0), consolidator.GetOutputPort("redundancy_status"),
        chains[0].GetOutputPort("fault_status"), chains, consolidator)


def rig_channels(cfg, acqs=None, frames: int = 4) -> tuple:
    """The rigging of each channel of ``cfg`` (``config.rigging_of``): its chain at rest,
    without injected noise, at the ends of the +-30 deg command travel, read by its
    demodulator (``open_loop.estimates_at_rest``, the mean of ``frames`` frames).
    ``acqs``: the channels' configurations at room temperature (default: ``cfg``'s).

    Parameters
    ----------
    cfg : LoopConfig
        The loop.
    acqs : tuple of AcquisitionConfig or None
        The channels' configurations at room temperature; None: ``cfg``'s
        (``config.channel_acquisitions``).
    frames : int
        Frames averaged per rigging point.
    """
    from drake_lvdt.actuator.kinematics import rod_in_from_surface_deg
    from drake_lvdt.redundancy.redundancy_config import rigging_of
    from drake_lvdt.open_loop import estimates_at_rest

    acqs = channel_acquisitions(cfg) if acqs is None else acqs
    full = float(rod_in_from_surface_deg(30.0, cfg.actuator.kinematics))
    out = []
    for acq in acqs:
        quiet = dataclasses.replace(acq, noise=dataclasses.replace(acq.noise, rms_v=0.0),
                                    fault=None, injection=None)
        name = DEMODULATORS.name_of(acq.demod)
        x = estimates_at_rest(quiet, (-full, full), frames, [0, 0], {name: acq.demod})[name]
        out.append(rigging_of(x.mean(axis=1), (-full, full)))
    return tuple(out)


def add_arbiter(builder, cfg, sensing: RedundantSensing, servo_current) -> ModelArbiter:
    """The model-based arbiter of ``redundancy.arbiter`` (``arbiter``) on the consolidator
    of ``sensing``, running on ``servo_current`` [mA] (the current that reaches the
    actuator).

    Parameters
    ----------
    builder : DiagramBuilder
        The loop's builder.
    cfg : LoopConfig
        The loop (its ``redundancy.arbiter``, actuator and acquisition).
    sensing : RedundantSensing
        The redundant sensing the arbiter serves (``add_redundant_sensing``'s).
    servo_current : OutputPort
        The current that reaches the actuator, mA.
    """
    acqs = channel_acquisitions(cfg)
    block = builder.AddNamedSystem(SENSING + "arbiter", ModelArbiter(
        cfg.redundancy.arbiter, len(acqs), sensing.consolidator.step.threshold,
        cfg.control_period_s, cfg.actuator.condition, acquisition_sensor(cfg.acquisition)))
    builder.Connect(servo_current, block.GetInputPort("servo_current"))
    builder.Connect(sensing.channel_positions, block.GetInputPort("channel_rod_positions"))
    builder.Connect(sensing.measured, block.GetInputPort("consolidated_rod_position"))
    builder.Connect(block.GetOutputPort("arbiter_verdict"),
                    sensing.consolidator.GetInputPort("arbiter_verdict"))
    return block


def _constant_inputs(builder, consolidator, cfg, n, prefix, verdict=True):
    """The flight phase and, if ``verdict``, the constant "no verdict"."""
    phase = GROUND if flight_phase(cfg) == "ground" else FLIGHT
    source = builder.AddNamedSystem(prefix + "flight_phase", ConstantVectorSource([phase]))
    builder.Connect(source.get_output_port(), consolidator.GetInputPort("flight_phase"))
    if verdict:
        none = builder.AddNamedSystem(prefix + "arbiter_verdict",
                                      ConstantVectorSource(no_verdict(n)))
        builder.Connect(none.get_output_port(), consolidator.GetInputPort("arbiter_verdict"))


#: Name prefix of the redundant pressure sensing's blocks.
PRESSURE = "redundant_pressure/"


def add_redundant_pressure(builder, cfg, pressure_ports: list):
    """The consolidation of the load pressure [psi] read by ``pressure_ports`` (one per
    pressure channel, e.g. one transducer each): (consolidated port, servo enable port). The
    channels have no own monitors here (constant healthy status): the cross-channel
    comparison at ``redundancy.monitor.pressure_threshold_psi`` (None: half a percent of the
    supply pressure per channel, 0.5 % FS being a usual aerospace transducer accuracy class
    (assumed, no datasheet checked), so two channels may differ by twice that).

    Parameters
    ----------
    builder : DiagramBuilder
        The loop's builder.
    cfg : LoopConfig
        The loop (its ``redundancy.monitor.pressure_threshold_psi``, supply pressure and control
        period).
    pressure_ports : list
        The output ports of the pressure channels, psi, one each.
    """
    n = len(pressure_ports)
    mux = builder.AddNamedSystem(PRESSURE + "channel_pressures", Multiplexer([1] * n))
    for k, port in enumerate(pressure_ports):
        builder.Connect(port, mux.get_input_port(k))
    p = cfg.redundancy.monitor
    threshold = p.pressure_threshold_psi
    if threshold is None:
        threshold = 2 * 0.005 * cfg.actuator.supply_pressure_psi
    consolidator = builder.AddNamedSystem(PRESSURE + "consolidator", Consolidator(
        n, monitor_step(cfg, None, threshold=threshold), cfg.control_period_s))
    builder.Connect(mux.get_output_port(0), consolidator.GetInputPort("channel_values"))
    status = builder.AddNamedSystem(PRESSURE + "channel_status",
                                    ConstantVectorSource(healthy_statuses(n)))
    builder.Connect(status.get_output_port(), consolidator.GetInputPort("channel_status"))
    _constant_inputs(builder, consolidator, cfg, n, PRESSURE)
    return (consolidator.GetOutputPort("consolidated_value"),
            consolidator.GetOutputPort("servo_enable"))

