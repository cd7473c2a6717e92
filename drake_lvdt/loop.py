"""The closed position loop (Section 3.5, Fig. 3.36) as one mixed-rate Drake diagram.

    surface command (500 Hz) -> rod command [in] -> controller (2 ms) -> servo current [mA]
        -> servo-actuator (continuous) -> rod position -> surface kinematics [deg]
    rod position -> sensor -> measured rod position [in] -> controller

The sensor is the acquisition chain of ``drake_lvdt.acquisition`` (``LoopConfig.acquisition``)
or, with ``acquisition=None``, the true rod position (the dissertation's original path).
Rates: ADC 1 MSPS (inside the chain), demodulator and controller every 2 ms (one ADC frame),
command at 500 Hz, LVDT circuit and actuator continuous. All periodic events are integer
multiples of 1 us with zero offset; at a frame boundary every event reads the pre-update state
(data ready -> demodulate frame k-1, the controller uses the previous position).

``build_loop(cfg)`` returns a :class:`Loop`: the Diagram, whose default context is the
physical rest state (actuator at rest at mid stroke under its load, controller and filters
zero), so ``Simulator(loop.diagram)`` runs what :func:`simulate` runs; its exported ports;
and the handles of its parts. Output ports: ``surface_angle`` [deg], ``rod_position`` [in],
``measured_rod_position`` [in], ``servo_current`` [mA] (what reaches the actuator) and
``fault_status`` (``demod.monitors.STATUS_FIELDS``; the initial status without monitors).
With ``command=ExternalCommand()`` the loop has the input port ``surface_command`` [deg]
instead of its own command source.

Redundant sensing (``LoopConfig.redundancy``, ``drake_lvdt.redundancy``; the default is the
simplex loop above, built as it always was): N chains on the rod and their consolidator
(``redundancy.channels.add_redundant_sensing``, in ``_add_sensing``), one load-pressure
reading per channel consolidated the same way (``_add_pressure``). ``measured_rod_position``
is then the consolidated position, ``fault_status`` channel 1's own, and the loop adds the
ports ``channel_rod_positions`` [in, N], ``channel_fault_status`` and ``redundancy_status``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput, Multiplexer
from scipy.interpolate import CubicHermiteSpline

from drake_lvdt.acquisition import make_acquisition_chain
from drake_lvdt.actuator.kinematics import rod_in_from_surface_deg, surface_deg_from_rod_in
from drake_lvdt.actuator.servo_actuator import add_servo_actuator
from drake_lvdt.config import LoopConfig
from drake_lvdt.control import add_controller
from drake_lvdt.control.command import (CommandSamples, ExternalCommand, TrimStepCommand,
                                       add_surface_command)
from drake_lvdt.control.discrete_law import add_load_pressure
from drake_lvdt.demod.monitors import initial_status
from drake_lvdt.demod.system import ServoCurrentGate
from drake_lvdt.metrics import StepMetrics, step_metrics

# Name prefixes of the loop's blocks: the controller's and the actuator's blocks go into the
# loop diagram itself, not as nested Diagrams (each nesting level costs every integrator
# stage: three of them were ~15 % of the ideal loop); the drawings group them by these
# prefixes.
PID, ACTUATOR = "pid/", "servo_actuator/"
#: The loop's exported output ports and their units.
OUTPUT_PORTS = {"surface_angle": "deg", "rod_position": "in", "measured_rod_position": "in",
                "servo_current": "mA", "fault_status": "-"}


@dataclass
class LoopResult:
    """A run's logged signals on the ``log_period_s`` grid, and its cost.

    Parameters
    ----------
    config : LoopConfig
        The run's configuration.
    t : np.ndarray
        The log grid's times, s.
    surface_deg : np.ndarray
        The surface angle on the grid.
    command_deg : np.ndarray
        The surface command on the grid.
    servo_current_ma : np.ndarray
        The servo current that reaches the actuator.
    rod_in : np.ndarray
        The rod position from mid stroke.
    measured_rod_in : np.ndarray
        The rod position the controller reads.
    steps : int
        Integrator steps taken.
    events : int
        Discrete updates, publishes and unrestricted updates of the run.
    wall_s : float
        Wall time of the simulation (advancing the simulator only).
    fault_status : np.ndarray | None
        The demodulator's final status (``demod.monitors.STATUS_FIELDS``); None without monitors.
    status_t : np.ndarray | None
        Times of the logged status, s; None without monitors.
    status : np.ndarray | None
        The logged status (``STATUS_SIZE``, samples); None without monitors.
    channel_rod_in : np.ndarray | None
        Each channel's measured rod position (channels, samples), in; None for the simplex loop.
    channel_status : np.ndarray | None
        Each channel's status (channels x ``STATUS_SIZE``, samples); None for the simplex loop.
    redundancy_status : np.ndarray | None
        The cross-channel monitor's state (its size, samples); None for the simplex loop.
    arbiter_gate_ratios : np.ndarray | None
        The arbiter's |residual| / gate of each channel (channels, samples); None without an
        arbiter.
    """

    config: LoopConfig
    t: np.ndarray
    surface_deg: np.ndarray
    command_deg: np.ndarray
    servo_current_ma: np.ndarray
    rod_in: np.ndarray
    measured_rod_in: np.ndarray
    steps: int
    events: int
    wall_s: float
    fault_status: np.ndarray | None = None    # final demodulator status (monitors.STATUS_FIELDS)
    status_t: np.ndarray | None = None        # logged status over time (monitors on)
    status: np.ndarray | None = None          # (STATUS_SIZE, samples)
    # redundant sensing (``redundancy``), on the log grid; None for the simplex loop
    channel_rod_in: np.ndarray | None = None        # (channels, samples) each channel's [in]
    channel_status: np.ndarray | None = None        # (channels x STATUS_SIZE, samples)
    redundancy_status: np.ndarray | None = None     # (redundancy.cross_channel_monitor state, samples)
    arbiter_gate_ratios: np.ndarray | None = None   # (channels, samples): |residual| / gate

    def step_metrics(self, final_value: str = "tail_mean") -> StepMetrics:
        """Metrics of the step (a ``step`` command, or the small step of ``trim_step``
        relative to where the surface held the trim: its mean over the 0.1 s before the
        step); ``final_value`` as in ``metrics.step_metrics``.

        Parameters
        ----------
        final_value : str
            How the final value is read: ``"tail_mean"`` or ``"last_sample"``
            (``metrics.FINAL_VALUES``).
        """
        c = self.config.command
        if isinstance(c, TrimStepCommand):
            before = (self.t >= c.step_time_s - 0.1) & (self.t < c.step_time_s)
            held = float(np.mean(self.surface_deg[before]))
            m = step_metrics(self.t, self.surface_deg - held, c.amplitude_deg, c.step_time_s,
                             final_value=final_value)
        else:
            m = step_metrics(self.t, self.surface_deg, c.amplitude_deg, c.start_s,
                             final_value=final_value)
        tail = self.t >= self.t[-1] - m.final_window_s
        error = self.measured_rod_in[tail] - self.rod_in[tail]
        return replace(m, sensor_error_mean_in=float(np.mean(error)),
                       sensor_error_std_in=float(np.std(error)))

    def traces(self) -> dict:
        """The logged signals by name, with units in the names (for CSV/NPZ export)."""
        out = {"t_s": self.t, "command_deg": self.command_deg, "surface_deg": self.surface_deg,
               "rod_in": self.rod_in, "measured_rod_in": self.measured_rod_in,
               "servo_current_ma": self.servo_current_ma}
        if self.channel_rod_in is not None:     # measured_rod_in is the consolidated one
            out.update({f"channel_{k}_rod_in": row
                        for k, row in enumerate(self.channel_rod_in, start=1)})
        return out


class LoopLog:
    """The loop's logged signals on a ``log_period_s`` grid, without making the integrator stop
    on that grid:

    * The rod goes on the grid by cubic Hermite interpolation of a log taken at the end of
      every integrator step, straight from the actuator's ``mechanical_outputs`` (rod position
      and velocity first; the velocity is the rod's exact derivative: the interpolant of
      Drake's dense output, without its extra derivative evaluation per step). The surface
      angle follows from eq. 4.6.
    * The signals held between control instants (current, demodulated position, monitor
      status) change only at multiples of ``held_period_s``, where the simulator stops anyway:
      one logger there, which records the values from before the updates at its instants, so
      grid time tau gets the first log at or after tau (what a periodic logger at tau would
      have recorded).
    * The surface command is a known function of time (``command.held_surface_deg``), or with
      an external command the input as the controller read it, logged with the held signals.

    A 1 ms periodic logger would stop the integrator every 1 ms (measured: 2704 vs 2079 steps
    for the 2 s ideal-sensor step). With ``per_step=False`` (a fixed-step integrator that stops
    at every sample anyway) the rod is logged on the grid instead.
    ``read(context)`` -> {name: (t, rows)} on the grid.

    Parameters
    ----------
    builder : DiagramBuilder
        The loop's builder the loggers are added to.
    command : CommandSamples | None
        The surface command's samples; None: an external command, logged with the held signals.
    held : dict
        {name: OutputPort} of the signals held between control instants, logged every
        ``held_period_s``.
    mechanical_outputs : OutputPort
        The actuator's mechanical outputs, rod position [in] and velocity [in/s] first.
    held_period_s : float
        The control period, where the held signals change.
    log_period_s : float
        The period of the log grid.
    kinematics : KinematicsParams
        The actuator-to-surface kinematics (the surface angle, eq. 4.6).
    measured_is_rod : bool
        The measured position is the true rod position (the ideal sensor).
    per_step : bool
        Log the rod at the end of every integrator step and interpolate; False: on the log grid (a
        fixed-step integrator).
    """

    def __init__(self, builder, command: CommandSamples | None, held: dict, mechanical_outputs,
                 held_period_s: float, log_period_s: float, kinematics, measured_is_rod: bool,
                 per_step: bool = True):
        self._layout = [(name, port.size()) for name, port in held.items()]
        source = next(iter(held.values()))
        if len(held) > 1:
            mux = builder.AddNamedSystem("log_held", Multiplexer([n for _, n in self._layout]))
            for k, port in enumerate(held.values()):
                builder.Connect(port, mux.get_input_port(k))
            source = mux.get_output_port(0)
        self._held = LogVectorOutput(source, builder, held_period_s)
        self._rod = LogVectorOutput(mechanical_outputs, builder,
                                    0.0 if per_step else log_period_s)
        self._period = log_period_s
        self._command = command
        self._kinematics = kinematics
        self._measured_is_rod = measured_is_rod

    def __contains__(self, name) -> bool:
        return name == "command" or any(name == n for n, _ in self._layout)

    def read(self, context) -> dict:
        """The logged signals on the log grid up to the context's time: {name: (t, rows)}.

        Parameters
        ----------
        context : Context
            The loop diagram's context at the end of the run.
        """
        t_end = context.get_time()
        grid = np.arange(int(np.floor(t_end / self._period + 1e-9)) + 1) * self._period
        log = self._rod.FindLog(context)
        t, data = log.sample_times(), log.data()
        last = np.append(np.diff(t) > 0.0, True)      # an event and a step end can coincide
        rod = CubicHermiteSpline(t[last], data[0, last], data[1, last])(np.minimum(grid, t[-1]))
        log = self._held.FindLog(context)
        t, data = log.sample_times(), log.data()
        pick = np.minimum(np.searchsorted(t, grid - 1e-9), len(t) - 1)
        out, row = {}, 0
        for name, n in self._layout:
            out[name] = (grid, data[row:row + n, pick])
            row += n
        out["rod"] = (grid, rod[None, :])
        if self._command is not None:
            out["command"] = (grid, self._command.held_surface_deg(grid)[None, :])
        out["surface"] = (grid, surface_deg_from_rod_in(rod, self._kinematics)[None, :])
        if self._measured_is_rod:
            out["measured"] = out["rod"]
        return out


class SurfaceToRodCommand(LeafSystem):
    """Input ``surface_command`` [deg] (the external command); outputs
    ``rod_position_command`` [in] (eq. 4.5 solved for the rod) and ``surface_command`` [deg]
    (the same input, for the log).

    Parameters
    ----------
    kinematics : KinematicsParams
        The actuator-to-surface kinematics (eq. 4.5).
    """

    def __init__(self, kinematics):
        super().__init__()
        self._k = kinematics
        self._in = self.DeclareVectorInputPort("surface_command", 1)
        self.DeclareVectorOutputPort("rod_position_command", 1, self._rod)
        self.DeclareVectorOutputPort("surface_command", 1, self._pass)

    def _rod(self, context, output: BasicVector):
        output.SetAtIndex(0, float(rod_in_from_surface_deg(float(self._in.Eval(context)[0]),
                                                           self._k)))

    def _pass(self, context, output: BasicVector):
        output.SetAtIndex(0, self._in.Eval(context)[0])


@dataclass
class Loop:
    """What :func:`build_loop` returns: the diagram and the handles of its parts.

    Parameters
    ----------
    config : LoopConfig
        The configuration the loop was built from.
    diagram : Diagram
        The loop's Drake diagram.
    log : LoopLog
        The loop's logs.
    actuator_state : System
        The system holding the actuator's mechanical state.
    chain : Diagram or None
        The acquisition chain, channel 1's; None: the ideal sensor.
    channels : RedundantSensing or None
        The redundant channels' ports and handles; None: the simplex loop.
    """

    config: LoopConfig
    diagram: object
    log: LoopLog
    actuator_state: object          # the system holding the actuator's mechanical state
    chain: object | None            # the acquisition chain, channel 1's (None: ideal sensor)
    channels: object | None = None  # redundancy.channels.RedundantSensing (None: simplex)


def build_loop(cfg: LoopConfig = LoopConfig(), splice=None) -> Loop:
    """The whole loop as one Diagram (module docstring).

    ``splice``: failure cases and monitors put between the controller and the actuator and
    between the sensor and the controller (``monitoring.splice.LoopSplice``: it may build the
    actuator, ``add_actuator``, and replaces the servo current and the measured position
    before they are connected, ``connect``); None, the default, leaves the loop as it is.

    Parameters
    ----------
    cfg : LoopConfig
        The loop configuration.
    splice : LoopSplice or None
        Failure cases and monitors spliced into the loop; None: none.
    """
    builder = DiagramBuilder()
    period = cfg.control_period_s
    acq = cfg.acquisition
    controller = add_controller(builder, cfg, PID)
    actuator = (add_servo_actuator if splice is None else splice.add_actuator)(
        builder, cfg.actuator, cfg.first_stage, period, ACTUATOR)
    command = None
    held = {}
    if isinstance(cfg.command, ExternalCommand):
        to_rod = builder.AddNamedSystem("surface_command", SurfaceToRodCommand(
            cfg.actuator.kinematics))
        builder.ExportInput(to_rod.GetInputPort("surface_command"), "surface_command")
        builder.Connect(to_rod.GetOutputPort("rod_position_command"),
                        controller["rod_position_command"])
    else:
        command = CommandSamples(cfg.command, period, cfg.actuator.kinematics,
                                 cfg.simulation.duration_s)
        builder.Connect(add_surface_command(builder, command), controller["rod_position_command"])
    current = controller["servo_current"]
    sensing = _add_sensing(builder, cfg, actuator)
    if sensing.gate is not None:
        # passivation: the servo current times the sensing's servo_enable
        gate = builder.AddNamedSystem("passivation_gate", ServoCurrentGate())
        builder.Connect(current, gate.GetInputPort("servo_current"))
        builder.Connect(sensing.gate, gate.GetInputPort("servo_enable"))
        current = gate.GetOutputPort("gated_current")
    if "load_pressure" in controller:           # pressure feedback: P1 - P2 at t_k
        pressure, enable = _add_pressure(builder, cfg, actuator)
        builder.Connect(pressure, controller["load_pressure"])
        if enable is not None:
            gate = builder.AddNamedSystem("pressure_passivation_gate", ServoCurrentGate())
            builder.Connect(current, gate.GetInputPort("servo_current"))
            builder.Connect(enable, gate.GetInputPort("servo_enable"))
            current = gate.GetOutputPort("gated_current")
    measured = sensing.measured
    if sensing.channels is not None and cfg.redundancy.arbiter is not None:
        from drake_lvdt.redundancy.channels import add_arbiter
        arbiter = add_arbiter(builder, cfg, sensing.channels, current)
        held["arbiter"] = arbiter.GetOutputPort("gate_ratios")
    if splice is not None:
        current, measured = splice.connect(builder, cfg, current, measured, actuator)
    builder.Connect(current, actuator["servo_current"])
    builder.Connect(measured, controller["measured_rod_position"])
    if "chamber_pressures" in controller:       # the controller's own pressure transducers
        builder.Connect(actuator["chamber_pressures"], controller["chamber_pressures"])
    held["current"] = current                      # what reaches the actuator
    held.update(sensing.held)
    if "measured" in held:
        held["measured"] = measured                # what the controller reads
    if command is None:
        held["command"] = to_rod.GetOutputPort("surface_command")
    per_step = acq is None or acq.front_end.integrator(period) is None
    log = LoopLog(builder, command, held, actuator["mechanical_outputs"], period,
                  cfg.simulation.log_period_s, cfg.actuator.kinematics,
                  measured_is_rod=acq is None, per_step=per_step)
    for name, port in (("surface_angle", actuator["surface_angle"]),
                       ("rod_position", actuator["rod_position"]),
                       ("measured_rod_position", measured), ("servo_current", current),
                       ("fault_status", sensing.status), *sensing.exports.items()):
        builder.ExportOutput(port, name)
    diagram = builder.Build()
    diagram.set_name("position_loop")
    return Loop(cfg, diagram, log, actuator["state_system"], sensing.chain, sensing.channels)


@dataclass
class _Sensing:
    """What the loop's sensor gives the rest of the loop (``_add_sensing``)."""

    measured: object                # the rod position the controller reads [in]
    status: object                  # fault_status
    gate: object | None             # servo_enable, or None (nothing passivates)
    held: dict                      # logged signals by name
    exports: dict                   # exported output ports beyond OUTPUT_PORTS
    chain: object | None            # channel 1's chain (None: ideal sensor)
    channels: object | None         # redundancy.channels.RedundantSensing, or None


def _add_sensing(builder, cfg: LoopConfig, actuator) -> _Sensing:
    """The ideal sensor, the simplex acquisition chain, or the redundant channels."""
    acq = cfg.acquisition
    if acq is None:          # the dissertation's original path: the true rod position
        status = builder.AddNamedSystem("fault_status_ideal_sensor", ConstantVectorSource(
            initial_status())).get_output_port()
        return _Sensing(actuator["rod_position"], status, None, {}, {}, None, None)
    if not cfg.redundancy.is_simplex_loop():
        # --- redundant sensing (drake_lvdt.redundancy) ---
        from drake_lvdt.redundancy.channels import add_redundant_sensing
        red = add_redundant_sensing(builder, cfg, actuator["rod_position"],
                                    actuator["rod_velocity"])
        held = {"measured": red.measured, "channels": red.channel_positions,
                "channel_status": red.channel_status, "redundancy": red.redundancy_status}
        if acq.monitors is not None:
            held["status"] = red.fault_status
        exports = {"channel_rod_positions": red.channel_positions,
                   "channel_fault_status": red.channel_status,
                   "redundancy_status": red.redundancy_status}
        return _Sensing(red.measured, red.fault_status, red.servo_enable, held, exports,
                        red.chains[0], red)
    chain = builder.AddSystem(make_acquisition_chain(acq, cfg.simulation.seed))
    builder.Connect(actuator["rod_position"], chain.GetInputPort("rod_position"))
    builder.Connect(actuator["rod_velocity"], chain.GetInputPort("rod_velocity"))
    measured = chain.GetOutputPort("measured_rod_position")
    status = chain.GetOutputPort("fault_status")
    held = {"measured": measured}
    gate = None
    if acq.monitors is not None:
        gate = chain.GetOutputPort("servo_enable")
        held["status"] = status
    return _Sensing(measured, status, gate, held, {}, chain, None)


def _add_pressure(builder, cfg: LoopConfig, actuator):
    """(load pressure port [psi], servo enable port or None): one pressure reading, or with
    redundant channels one per channel, consolidated (``redundancy.channels``)."""
    n = cfg.redundancy.channels
    if n == 1:
        return add_load_pressure(builder, actuator["chamber_pressures"]), None
    # --- redundant pressure sensing (drake_lvdt.redundancy) ---
    from drake_lvdt.redundancy.channels import add_redundant_pressure
    ports = [add_load_pressure(builder, actuator["chamber_pressures"], f"load_pressure_{k}")
             for k in range(1, n + 1)]
    return add_redundant_pressure(builder, cfg, ports)


def simulator_config(cfg: LoopConfig) -> SimulatorConfig:
    """The integrator for the loop: error-controlled RK3 with steps up to the control period
    (events stop it there anyway) at ``simulation.accuracy`` (converged, see
    ``tests/test_loop.py``), unless the front end needs its own (the continuous one: fixed
    1 us RK2).

    Parameters
    ----------
    cfg : LoopConfig
        The loop configuration.
    """
    acq = cfg.acquisition
    if acq is not None:
        own = acq.front_end.integrator(cfg.control_period_s)
        if own is not None:
            return own
    ripple = cfg.actuator.supply_ripple      # a step resolves the pump ripple's period
    step = cfg.control_period_s if ripple is None else min(
        cfg.control_period_s, 0.125 / ripple.frequency_hz)
    return SimulatorConfig(integration_scheme="runge_kutta3", max_step_size=step,
                           accuracy=cfg.simulation.accuracy, use_error_control=True)


def make_simulator(loop: Loop) -> Simulator:
    """A Simulator of the loop from its default context (the rest state), initialised.

    Parameters
    ----------
    loop : Loop
        The built loop.
    """
    simulator = Simulator(loop.diagram)
    ApplySimulatorConfig(simulator_config(loop.config), simulator)
    simulator.Initialize()
    return simulator


def simulate(cfg: LoopConfig = LoopConfig(), progress: bool = False) -> LoopResult:
    """Run one closed-loop simulation from rest (rod centred).

    Parameters
    ----------
    cfg : LoopConfig
        The loop configuration (not an external command).
    progress : bool
        Show a tqdm bar of simulated time.
    """
    if isinstance(cfg.command, ExternalCommand):
        from drake_lvdt.validation import ParameterError
        raise ParameterError("command", "external", "needs an input: build the loop "
                             "(build_loop) and connect its surface_command port")
    loop = build_loop(cfg)
    simulator = make_simulator(loop)
    start = time.perf_counter()
    advance_with_progress(simulator, cfg.simulation.duration_s, progress, desc=_label(cfg),
                          period_s=cfg.control_period_s)
    wall = time.perf_counter() - start
    ctx = simulator.get_context()
    series = loop.log.read(ctx)
    t, surface = series["surface"]
    integ = simulator.get_integrator()
    status = {}
    if "status" in loop.log:
        final = loop.diagram.GetOutputPort("fault_status").Eval(ctx)
        status = dict(fault_status=np.array(final), status_t=series["status"][0],
                      status=series["status"][1])
    if "channels" in loop.log:
        status.update(channel_rod_in=series["channels"][1],
                      channel_status=series["channel_status"][1],
                      redundancy_status=series["redundancy"][1])
    if "arbiter" in loop.log:
        status.update(arbiter_gate_ratios=series["arbiter"][1])
    return LoopResult(cfg, t, surface[0], series["command"][1][0], series["current"][1][0],
                      series["rod"][1][0], series["measured"][1][0],
                      integ.get_num_steps_taken(), simulator.get_num_discrete_updates()
                      + simulator.get_num_publishes() + simulator.get_num_unrestricted_updates(),
                      wall, **status)


#: The longest stretch of simulated time between two progress updates [s]: the chain's loop
#: runs it in about 10 ms of wall time, so a long run shows progress at once.
PROGRESS_CHUNK_S = 0.05


def advance_with_progress(simulator, t_final: float, progress: bool, desc: str = "simulating",
                          chunks: int = 50, period_s: float | None = None):
    """AdvanceTo in chunks so a progress bar can follow simulated time: ``chunks`` of the
    run, or ``PROGRESS_CHUNK_S`` where that is shorter, each ending on a multiple of
    ``period_s`` (the control period, where the loop's events stop the integrator anyway,
    so the chunks change no step and no bit).

    Parameters
    ----------
    simulator : Simulator
        The initialised simulator.
    t_final : float
        The time to advance to, s.
    progress : bool
        Show a tqdm bar of simulated time; False: one ``AdvanceTo``.
    desc : str
        The bar's label.
    chunks : int
        The parts the run is cut into (more where a part would exceed ``PROGRESS_CHUNK_S``).
    period_s : float | None
        The control period, s, each part ending on a multiple of it; None: anywhere.
    """
    if not progress:
        simulator.AdvanceTo(t_final)
        return
    from tqdm import tqdm

    step = min(t_final / chunks, PROGRESS_CHUNK_S)
    if period_s:
        step = max(period_s, period_s * math.floor(step / period_s + 1e-9))
    n = math.floor(t_final / step + 1e-9)
    ends = list(np.linspace(step, n * step, n)) if n else []
    if not ends or ends[-1] < t_final - 1e-12:
        ends.append(t_final)
    with tqdm(total=t_final, desc=desc, unit="sim s", bar_format=(
            "{desc}: {percentage:3.0f}%|{bar}| {n:.2f}/{total:.2f} sim s [{elapsed}<{remaining}]"
    )) as bar:
        for t in ends:
            simulator.AdvanceTo(float(min(t, t_final)))
            bar.update(float(min(t, t_final)) - bar.n)


def _label(cfg: LoopConfig) -> str:
    return cfg.describe()
