"""Failure cases and the model-based monitor, spliced into the loop of ``loop.build_loop``.

``build_loop(cfg, splice=FdiSetup(...).splice())`` builds the normal loop and hands two of its
signals to the splice before connecting them: the servo current on its way from the
controller to the actuator, and the measured rod position on its way from the sensor to the
controller. The splice puts between them:

    controller -> [ServoDriver: driver errors, a current failure, passivation switch] -> actuator
    sensor (chain | ideal | SensorSurrogate) -> [SignalFailure: a sensor failure] -> controller
                                                     |                                  |
    commanded current, coil current, measured rod -> ActuatorMonitor -> servo_enable ---+
                         flight condition (air data) ->   fdi_status, residuals (exported)

and, for the rod jam, builds the actuator itself (``failures.add_jammed_actuator``). Without a
splice (the default) the loop is exactly what it was. The diagram then also exports
``fdi_status`` (``monitor.FDI_STATUS_FIELDS``) and ``fdi_residuals``, and the splice logs,
every control period, what ``read`` returns.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput, Multiplexer

from drake_lvdt.actuator.failures import (FAILURES, DriverParams, Failure, ServoDriver,
                                          SignalFailure, location_of)
from drake_lvdt.actuator.servo_actuator import add_servo_actuator
from drake_lvdt.analysis.sampled_data import SensorModel, acquisition_sensor
from drake_lvdt.demod.post_filter import NoPostFilter
from drake_lvdt.monitoring.monitor import (FDI_STATUS_FIELDS, RESIDUAL_FIELDS, ActuatorMonitor,
                                           FdiParams)
from drake_lvdt.monitoring.surrogate import SensorSurrogate, SurrogateParams
from drake_lvdt.validation import ParameterError, check_instance

#: Columns of the splice's log (one row per control period).
LOG_FIELDS = (("commanded_current_ma", "coil_current_ma", "measured_rod_in")
              + RESIDUAL_FIELDS + FDI_STATUS_FIELDS)


@dataclass(frozen=True)
class FdiSetup:
    """What the splice adds: a failure case of ``FAILURES`` (or None), the monitor (or None),
    the servo driver's errors, and the sensor surrogate (None: the loop's own sensor).

    Parameters
    ----------
    failure : Failure | None
        The failure case (an instance of a ``FAILURES`` variant); None: none.
    monitor : FdiParams | None
        The monitor; None: none (the servo driver always enabled).
    driver : DriverParams
        The servo driver's static errors.
    surrogate : SurrogateParams | None
        The sensor surrogate in place of the ideal sensor (with ``acquisition = none`` only); None:
        the loop's own sensor.
    """

    failure: Failure | None = None
    monitor: FdiParams | None = field(default_factory=FdiParams)
    driver: DriverParams = DriverParams()
    surrogate: SurrogateParams | None = None

    def __post_init__(self):
        if self.failure is not None:
            FAILURES.of(self.failure)
        check_instance("monitor", self.monitor, FdiParams, allow_none=True)
        check_instance("driver", self.driver, DriverParams)
        check_instance("surrogate", self.surrogate, SurrogateParams, allow_none=True)

    def check(self, cfg) -> None:
        """Refuse a loop the splice cannot model (before anything is built).

        Parameters
        ----------
        cfg : LoopConfig
            The loop.
        """
        acq = cfg.acquisition
        if self.surrogate is not None and acq is not None:
            raise ParameterError("surrogate", "SurrogateParams", "is invalid with an "
                                 "acquisition chain: the surrogate replaces the ideal sensor "
                                 "(acquisition = none)")
        if acq is not None and not isinstance(acq.post_filter, NoPostFilter):
            raise ParameterError("acquisition.post_filter", type(acq.post_filter).__name__,
                                 "is not in the monitor's sensor model: use 'none'")

    def sensor_model(self, cfg) -> SensorModel:
        """What the monitor's model expects the controller to read.

        Parameters
        ----------
        cfg : LoopConfig
            The loop (its acquisition chain, if any).
        """
        if cfg.acquisition is not None:
            return acquisition_sensor(cfg.acquisition)
        if self.surrogate is not None:
            return SensorModel("acquisition", window_s=self.surrogate.window_s)
        return SensorModel()

    def splice(self) -> "LoopSplice":
        """The splice that ``build_loop`` calls, for this setup."""
        return LoopSplice(self)


class LoopSplice:
    """The object ``build_loop`` calls (``add_actuator``, then ``connect``); afterwards
    ``read(context)`` gives the log and ``monitor`` the monitor block.

    Parameters
    ----------
    setup : FdiSetup
        What the splice adds.
    """

    def __init__(self, setup: FdiSetup):
        self.setup = setup
        self.monitor = None
        self._log = None

    def add_actuator(self, builder, p, first_stage, hold_period_s, prefix):
        """The actuator's blocks: the failed actuator's for an actuator failure, else
        ``servo_actuator.add_servo_actuator``'s; the same ports.

        Parameters
        ----------
        builder : DiagramBuilder
            The builder the blocks are added to.
        p : ActuatorParams
            The actuator's parameters.
        first_stage : FirstStage or str
            The first-stage formulation (a ``FIRST_STAGES`` variant or its name).
        hold_period_s : float
            How long the servo current is held between changes (the controller's period), s.
        prefix : str
            Prefix of the blocks' names.
        """
        f = self.setup.failure
        if f is not None and location_of(f) == "actuator":
            return f.add_actuator(builder, p, first_stage, hold_period_s, prefix)
        return add_servo_actuator(builder, p, first_stage, hold_period_s, prefix)

    def connect(self, builder, cfg, current, measured, actuator):
        """(current to the actuator, measured rod position to the controller).

        Parameters
        ----------
        builder : DiagramBuilder
            The loop's builder.
        cfg : LoopConfig
            The loop (its control period, actuator and acquisition).
        current : OutputPort
            The controller's servo current output, mA.
        measured : OutputPort
            The sensor's measured rod position output, in.
        actuator : dict
            The actuator's ports by name (``add_actuator``'s).
        """
        setup, period = self.setup, cfg.control_period_s
        setup.check(cfg)
        failure = setup.failure
        if setup.surrogate is not None:
            sur = builder.AddNamedSystem("sensor_surrogate",
                                         SensorSurrogate(setup.surrogate, period))
            builder.Connect(actuator["rod_position"], sur.GetInputPort("rod_position"))
            builder.Connect(actuator["rod_velocity"], sur.GetInputPort("rod_velocity"))
            measured = sur.get_output_port()
        if failure is not None and location_of(failure) == "measured":
            block = builder.AddNamedSystem("sensor_failure", SignalFailure(failure, period))
            builder.Connect(measured, block.get_input_port())
            measured = block.get_output_port()
        driver = builder.AddNamedSystem("servo_driver", ServoDriver(
            failure if failure is not None and location_of(failure) == "current" else None,
            period, cfg.actuator.current_limit_ma, setup.driver))
        builder.Connect(current, driver.GetInputPort("servo_current_command"))
        coil = driver.get_output_port()
        if setup.monitor is None:
            enable = builder.AddNamedSystem("servo_enable", ConstantVectorSource([1.0]))
            builder.Connect(enable.get_output_port(), driver.GetInputPort("servo_enable"))
            return coil, measured
        monitor = builder.AddNamedSystem("actuator_monitor", ActuatorMonitor(
            setup.monitor, period, setup.sensor_model(cfg)))
        condition = cfg.actuator.condition
        for name, value in (("dynamic_pressure", condition.q_pa),
                            ("airspeed", condition.airspeed_m_s)):
            src = builder.AddNamedSystem(f"air_data_{name}", ConstantVectorSource([value]))
            builder.Connect(src.get_output_port(), monitor.GetInputPort(name))
        builder.Connect(current, monitor.GetInputPort("commanded_current"))
        builder.Connect(coil, monitor.GetInputPort("coil_current"))
        builder.Connect(measured, monitor.GetInputPort("measured_rod_position"))
        builder.Connect(monitor.GetOutputPort("servo_enable"),
                        driver.GetInputPort("servo_enable"))
        builder.ExportOutput(monitor.GetOutputPort("fdi_status"), "fdi_status")
        builder.ExportOutput(monitor.GetOutputPort("residuals"), "fdi_residuals")
        mux = builder.AddNamedSystem("fdi_log", Multiplexer(
            [1, 1, 1, len(RESIDUAL_FIELDS), len(FDI_STATUS_FIELDS)]))
        for k, port in enumerate((current, coil, measured, monitor.GetOutputPort("residuals"),
                                  monitor.GetOutputPort("fdi_status"))):
            builder.Connect(port, mux.get_input_port(k))
        self._log = LogVectorOutput(mux.get_output_port(0), builder, period)
        self.monitor = monitor
        return coil, measured

    def read(self, context) -> dict:
        """{field: array} of ``LOG_FIELDS`` and ``t_s``, one per control update t_k: the
        currents held over [t_(k-1), t_k] and the position the monitor read at t_k, with the
        monitor's residuals and status computed at t_k. (The logger records at t_(k+1) the
        values before that instant's updates.)

        Parameters
        ----------
        context : Context
            The root context after the simulation.
        """
        if self._log is None:
            return {}
        log = self._log.FindLog(context)
        t, data = log.sample_times(), log.data()
        out = {"t_s": t[:-1]}
        n_in = 3
        for j, name in enumerate(LOG_FIELDS):
            out[name] = data[j, :-1] if j < n_in else data[j, 1:]
        return out
