"""The structured laws' Drake blocks: the sampled law with its command rate limit, its
integrator's gate, its back-calculation, the pressure transducers' monitor and the switch to
the fallback law, and the analog pressure feedback in the servo amplifier.

Per control period T (offset 0), the digital block (``SupervisedController``, Python, one
update per sample) reads what was sampled at t_k - d (d the computation delay: a C++
``ZeroOrderHold`` at offset T - d holds the measured rod and the transducers' analog
outputs; with d = 0 it reads them at t_k), and:

1. samples the transducers (``pressure_transducer.sample_readings``: failure, noise, ADC) and
   runs their monitor; a failing sample is not used (the last valid reading is held), and
   once the monitor has failed ``monitor_persistence_samples`` samples in a row the fallback
   law takes over for good (latched);
2. moves the rate-limited command r_lim towards the rod command by at most rate * T;
3. steps both laws (``servo_law`` parts, the matrices the analysis uses) on e = r_lim - y,
   with conditional integration as the anti-windup (Astrom & Hagglund, "Advanced PID
   Control", 2006, Sec. 3.5): the integrator's error input is zero outside
   |e| <= ``integrator_band_in`` and while the current is held at the limit by an error of
   the same sign; at the switch the fallback's integrator takes over the normal law's
   (the trim current it had found);
4. holds the active law's current, saturated at the amplifier's limit, and the analog
   pressure feedback's gain s(y) (0 once the transducers have failed).

The analog pressure feedback (``add_analog_feedback``) is a continuous C++
``SymbolicVectorSystem``: -K F(s) on the readings' difference, times the held gain, added to
the digital current and saturated at the amplifier's limit (the two share its authority).
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

import numpy as np
import pydrake.math as dm
from pydrake.symbolic import Variable, if_then_else
from pydrake.systems.framework import BasicVector, LeafSystem
from pydrake.systems.primitives import SymbolicVectorSystem, ZeroOrderHold

from drake_lvdt.control.controller import Controller
from drake_lvdt.control.servo_law import (PositionPath, PressureFeedbackPath,
                                          digital_pressure_part, error_lowpass,
                                          integrator_part, pd_part)
from drake_lvdt.sensor.pressure_transducer import (PressureTransducerParams,
                                                   add_pressure_transducers, readings_valid,
                                                   sample_readings)


class StructuredLaw:
    """One law's parts (``servo_law``) and its step. State: [LP, PD, integrator,
    (pressure)] flat, in that order.

    Parameters
    ----------
    position : PositionPath
        The position path.
    current_limit_ma : float
        The output limit, mA.
    pressure : PressureFeedbackPath | None
        The digital pressure feedback, or None.
    """

    def __init__(self, position: PositionPath, current_limit_ma: float,
                 pressure: PressureFeedbackPath | None = None):
        period = position.pid.period_s
        self.parts = [error_lowpass(position, period), pd_part(position, current_limit_ma),
                      integrator_part(position)]
        if pressure is not None:
            self.parts.append(digital_pressure_part(pressure, period))
        self.sizes = [part[0].shape[0] for part in self.parts]
        self.band = position.integrator_band_in
        self.integrator_index = self.sizes[0] + self.sizes[1]     # its state I
        self.large = (position.large_error_gain_ma_per_in, position.large_error_in)

    @property
    def state_size(self) -> int:
        return sum(self.sizes)

    def step(self, x: np.ndarray, e: float, p: float, integrate: bool):
        """(next state, current [mA]) for error e [in] and reading p [psi]; the integrator's
        error input is zero unless ``integrate`` and |e| is within the band.

        Parameters
        ----------
        x : np.ndarray
            The law's state ([LP, PD, integrator, (pressure)]).
        e : float
            The error r_lim - y, in.
        p : float
            The load-pressure reading, psi.
        integrate : bool
            Whether the integrator may integrate this sample (conditional integration).
        """
        xs = np.split(np.asarray(x, dtype=float), np.cumsum(self.sizes)[:-1])
        out = []
        # e -> e_f
        (a, b, c, d), xl = self.parts[0], xs[0]
        e_f = float((c @ xl)[0] + d[0, 0] * e) if a.size else float(d[0, 0] * e)
        out.append(a @ xl + b[:, 0] * e if a.size else xl)
        (a, b, c, d), xp = self.parts[1], xs[1]
        u = float((c @ xp)[0] + d[0, 0] * e_f)
        gain, edge = self.large
        if gain:
            u += gain * (e - min(max(e, -edge), edge))
        out.append(a @ xp + b[:, 0] * e_f)
        gated = e_f if integrate and (self.band is None or abs(e) <= self.band) else 0.0
        (a, b, c, d), xi = self.parts[2], xs[2]
        v = np.array([gated, 0.0])
        u += float((c @ xi + d @ v)[0])
        out.append(a @ xi + b @ v)
        if len(self.parts) > 3:
            (a, b, c, d), xq = self.parts[3], xs[3]
            u += float((c @ xq)[0] + d[0, 0] * p)
            out.append(a @ xq + b[:, 0] * p)
        return np.concatenate(out), u


@dataclass(frozen=True)
class BlockDesign:
    """What ``SupervisedController`` runs (built by the controllers).

    Parameters
    ----------
    position : PositionPath
        The normal law's position path.
    fallback : PositionPath | None
        The fallback law's position path; None: no fallback law.
    digital_pressure : PressureFeedbackPath | None
        The digital pressure feedback; None: none.
    schedule : PressureFeedbackPath | None
        The pressure feedback whose s(y) the analog gain output holds; None: none.
    transducer : PressureTransducerParams | None
        The chamber-pressure transducers; None: none.
    computation_delay_s : float
        Delay from the sampling of the inputs to the change of the current, s.
    """

    position: PositionPath
    fallback: PositionPath | None = None          # None: no fallback law
    digital_pressure: PressureFeedbackPath | None = None
    schedule: PressureFeedbackPath | None = None  # whose s(y) the analog gain output holds
    transducer: PressureTransducerParams | None = None
    computation_delay_s: float = 0.0


@dataclass(frozen=True)
class SupervisedLaw(Controller):
    """A structured law run by ``SupervisedController``: its ``design()``, and the
    ``analog_feedback()`` path it adds in the servo amplifier (None: none)."""

    @abc.abstractmethod
    def design(self) -> BlockDesign:
        """The digital block's parts."""

    def analog_feedback(self) -> PressureFeedbackPath | None:
        """The pressure feedback path added in the servo amplifier, or None."""
        return None

    def add(self, builder, prefix: str, current_limit_ma: float) -> dict:
        """``add_in_loop`` with the default actuator and seed 0 (the controller alone)."""
        from drake_lvdt.actuator.params import ActuatorParams
        return self.add_in_loop(builder, prefix, current_limit_ma, ActuatorParams(), 0)

    def add_in_loop(self, builder, prefix: str, current_limit_ma: float, actuator,
                    seed: int) -> dict:
        return add_supervised(builder, self.design(), current_limit_ma, prefix, seed, actuator,
                              analog=self.analog_feedback())


class SupervisedController(LeafSystem):
    """Inputs ``rod_position_command`` [in], ``measured_rod_position`` [in] and, with
    transducers, ``pressure_deviations`` [psi, 2] (their analog outputs, sampled at
    t_k - d); outputs ``servo_current`` [mA] (digital, saturated), ``analog_gain`` (s(y), 0
    after a detected failure), ``pressure_valid`` [1/0] and ``load_pressure_reading`` [psi].
    State: [normal law, fallback law, r_lim, u_normal, u_fallback, u_applied, valid,
    failing samples, analog gain, P1 read, P2 read].

    Parameters
    ----------
    design : BlockDesign
        The parts the block runs.
    current_limit_ma : float
        The output limit, mA.
    seed : int
        The run's seed (the transducers' noise).
    rest_psi : float
        Rest chamber pressure, psi.
    supply_psi : float
        Supply pressure, psi (the monitor's sum check).
    return_psi : float
        Return pressure, psi (the monitor's sum check).
    """

    def __init__(self, design: BlockDesign, current_limit_ma: float, seed: int,
                 rest_psi: float, supply_psi: float, return_psi: float):
        super().__init__()
        self._d, self._lim, self._seed = design, float(current_limit_ma), int(seed)
        self._rest, self._supply, self._return = rest_psi, supply_psi, return_psi
        self._period = design.position.pid.period_s
        self._normal = StructuredLaw(design.position, current_limit_ma,
                                     design.digital_pressure)
        self._fallback = (None if design.fallback is None
                          else StructuredLaw(design.fallback, current_limit_ma))
        n1 = self._normal.state_size
        n2 = 0 if self._fallback is None else self._fallback.state_size
        self._n = (n1, n2)
        s0 = 1.0 if design.schedule is None else design.schedule.schedule(0.0)
        init = np.concatenate([np.zeros(n1 + n2), [0.0, 0.0, 0.0, 0.0, 1.0, 0.0, s0,
                                                   rest_psi, rest_psi]])
        self._r = self.DeclareVectorInputPort("rod_position_command", 1)
        self._y = self.DeclareVectorInputPort("measured_rod_position", 1)
        self._p = (self.DeclareVectorInputPort("pressure_deviations", 2)
                   if design.transducer is not None else None)
        self.DeclareDiscreteState(init)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        tail = n1 + n2
        for name, index in (("servo_current", tail + 3), ("analog_gain", tail + 6),
                            ("pressure_valid", tail + 4)):
            self.DeclareVectorOutputPort(name, 1, self._reader(index),
                                         prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort("load_pressure_reading", 1, self._reading,
                                     prerequisites_of_calc={self.xd_ticket()})

    def _reader(self, index):
        def calc(context, output: BasicVector):
            output.SetAtIndex(0, context.get_discrete_state(0).get_value()[index])
        return calc

    def _reading(self, context, output: BasicVector):
        x = context.get_discrete_state(0).get_value()
        output.SetAtIndex(0, x[-2] - x[-1])

    def _update(self, context, state):
        d, (n1, n2) = self._d, self._n
        x = context.get_discrete_state(0).get_value().copy()
        t = context.get_time()
        k = int(round(t / self._period))
        r, y = float(self._r.Eval(context)[0]), float(self._y.Eval(context)[0])
        r_lim, u_n, u_f, u_app, valid, count, gain, p1, p2 = x[n1 + n2:]
        if self._p is not None:
            r1, r2 = sample_readings(self._p.Eval(context), t - d.computation_delay_s, k,
                                     d.transducer, self._seed, self._rest)
            ok = readings_valid(r1, r2, d.transducer, self._supply, self._return)
            count = 0.0 if ok else count + 1.0
            if ok:                   # a failing sample is never used: the last valid is held
                p1, p2 = r1, r2
            if count >= d.transducer.monitor_persistence_samples and self._fallback is not None:
                valid = 0.0
        rate = d.position.command_rate_limit_in_per_s
        if rate is None:
            r_lim = r
        else:
            r_lim += float(np.clip(r - r_lim, -rate * self._period, rate * self._period))
        e = r_lim - y
        s = 1.0
        if d.schedule is not None:
            s = d.schedule.schedule(y)
        elif d.digital_pressure is not None:
            s = d.digital_pressure.schedule(y)
        # Conditional integration: not while the current is held at the limit by an error
        # of the same sign (nor, in ``step``, outside the band).
        integrate = not (abs(u_app) >= self._lim and e * u_app > 0.0)
        switching = self._fallback is not None and valid == 0.0 and x[n1 + n2 + 4] == 1.0
        if switching:            # the fallback takes over the integrator's trim current
            x[n1 + self._fallback.integrator_index] = x[self._normal.integrator_index]
        x_n, u_n = self._normal.step(x[:n1], e, s * (p1 - p2) * valid, integrate)
        u = u_n
        if self._fallback is not None:
            x_f, u_f = self._fallback.step(x[n1:n1 + n2], e, 0.0, integrate)
            if valid == 0.0:
                u = u_f
            x[n1:n1 + n2] = x_f
        x[:n1] = x_n
        u_app = min(max(u, -self._lim), self._lim)
        x[n1 + n2:] = [r_lim, u_n, u_f, u_app, valid, count, s * valid, p1, p2]
        state.get_mutable_vector(0).SetFromVector(x)


def add_supervised(builder, design: BlockDesign, current_limit_ma: float, prefix: str,
                   seed: int, actuator, analog: PressureFeedbackPath | None = None) -> dict:
    """The digital block, the computation delay's sample-and-holds, the transducers and (with
    ``analog``) the analog pressure feedback, added to ``builder``. ``actuator``: the
    actuator's parameters (rest, supply and return pressures). Returns the ports
    ``rod_position_command``, ``measured_rod_position``, ``chamber_pressures`` (if it reads
    them) and ``servo_current`` (what reaches the amplifier's input, saturated), plus
    ``pressure_valid``.

    Parameters
    ----------
    builder : DiagramBuilder
        The builder the blocks are added to.
    design : BlockDesign
        The parts the digital block runs.
    current_limit_ma : float
        The output limit, mA.
    prefix : str
        Prefix of the blocks' names.
    seed : int
        The run's seed.
    actuator : ActuatorParams
        The actuator's parameters (rest, supply and return pressures).
    analog : PressureFeedbackPath | None
        The analog pressure feedback in the servo amplifier; None: none.
    """
    period = design.position.pid.period_s
    rest = 0.5 * (actuator.supply_pressure_psi + actuator.return_pressure_psi)
    block = builder.AddNamedSystem(prefix + "law", SupervisedController(
        design, current_limit_ma, seed, rest, actuator.supply_pressure_psi,
        actuator.return_pressure_psi))
    ports = {"rod_position_command": block.GetInputPort("rod_position_command"),
             "pressure_valid": block.GetOutputPort("pressure_valid"),
             "load_pressure_reading": block.GetOutputPort("load_pressure_reading")}
    delay = design.computation_delay_s
    offset = (period - delay) % period

    def sampled(port_in, size, name):
        if delay == 0.0:
            return port_in
        hold = builder.AddNamedSystem(prefix + name, ZeroOrderHold(period, size, offset))
        builder.Connect(hold.get_output_port(), port_in)
        return hold.get_input_port()

    ports["measured_rod_position"] = sampled(block.GetInputPort("measured_rod_position"), 1,
                                             "sample_rod")
    current = block.GetOutputPort("servo_current")
    if design.transducer is not None:
        demux_in, analog_out = _transducer_input(builder, design, prefix, rest)
        ports["chamber_pressures"] = demux_in
        builder.Connect(analog_out, sampled(block.GetInputPort("pressure_deviations"), 2,
                                            "sample_pressures"))
        if analog is not None:
            current = add_analog_feedback(builder, analog, design.transducer, rest,
                                          analog_out, block.GetOutputPort("analog_gain"),
                                          current, current_limit_ma, prefix)
    ports["servo_current"] = current
    return ports


def _transducer_input(builder, design: BlockDesign, prefix: str, rest: float):
    """The transducers' analog block; returns (its chamber-pressure input, its output)."""
    from pydrake.systems.primitives import PassThrough

    through = builder.AddNamedSystem(prefix + "chamber_pressures", PassThrough(2))
    out = add_pressure_transducers(builder, design.transducer, through.get_output_port(),
                                   rest, prefix + "pressure_transducers")
    return through.get_input_port(), out


def add_analog_feedback(builder, path: PressureFeedbackPath, transducer, rest: float,
                        deviations_port, gain_port, digital_current_port,
                        current_limit_ma: float, prefix: str):
    """u = sat(u_digital + g (-K F(s)) (r1 - r2)): F's states continuous, g the held gain
    (s(y), 0 after a detected failure), r_i the channels' readings (a failed channel's from
    its failure time on). Returns the output port [mA].

    Parameters
    ----------
    builder : DiagramBuilder
        The builder the block is added to.
    path : PressureFeedbackPath
        The analog pressure feedback.
    transducer : PressureTransducerParams
        The transducers (their gain and failure).
    rest : float
        Rest chamber pressure, psi.
    deviations_port : OutputPort
        The transducers' analog outputs' deviations from the rest reading, psi, 2.
    gain_port : OutputPort
        The held analog gain g (s(y), 0 after a detected failure).
    digital_current_port : OutputPort
        The digital law's current, mA.
    current_limit_ma : float
        The output limit, mA.
    prefix : str
        Prefix of the block's name.
    """
    from drake_lvdt.control.servo_law import _ss

    a, b, c, d = _ss(*path.filter_tf())
    n = a.shape[0]
    x = [Variable(f"dpf_{k}") for k in range(n)]
    dev = [Variable("reading_1_dev"), Variable("reading_2_dev")]
    g, u_d, t = Variable("dpf_gain"), Variable("digital_current"), Variable("t")
    failed_dev = transducer.failure_reading_psi - transducer.gain * rest
    ch = [dev[0], dev[1]]
    if transducer.failure_time_s is not None:
        k = transducer.failure_channel - 1
        ch[k] = if_then_else(t >= transducer.failure_time_s, failed_dev, dev[k])
    q = ch[0] - ch[1]
    xv = np.array(x, dtype=object)
    rates = list(a @ xv + b[:, 0] * q)
    u_a = -path.gain_ma_per_psi * g * ((c @ xv)[0] + d[0, 0] * q)
    lim = current_limit_ma
    total = dm.min(dm.max(u_d + u_a, -lim), lim)
    system = builder.AddNamedSystem(prefix + "analog_pressure_feedback", SymbolicVectorSystem(
        time=t, state=x, input=dev + [g, u_d], dynamics=rates, output=[total]))
    from pydrake.systems.primitives import Multiplexer
    mux = builder.AddNamedSystem(prefix + "analog_inputs", Multiplexer([2, 1, 1]))
    builder.Connect(deviations_port, mux.get_input_port(0))
    builder.Connect(gain_port, mux.get_input_port(1))
    builder.Connect(digital_current_port, mux.get_input_port(2))
    builder.Connect(mux.get_output_port(0), system.get_input_port(0))
    return system.get_output_port(0)
