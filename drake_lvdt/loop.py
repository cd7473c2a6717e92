"""The closed position loop (Section 3.5, Fig. 3.36) as one mixed-rate Drake diagram.

    surface command (500 Hz) -> rod command [in] -> PID (2 ms) -> servo current [mA]
        -> servo-actuator (continuous) -> rod position -> surface kinematics [deg]
    rod position -> sensor -> measured rod position [in] -> PID

Sensor ``"ideal"`` feeds the true rod position to the PID (the dissertation's original path);
``"acquisition"`` closes the loop through the LVDT ... demodulator chain of
``drake_lvdt.acquisition``. Rates: ADC 1 MSPS (inside the chain), demodulator and PID every
2 ms, command at 500 Hz, LVDT circuit and actuator continuous. All periodic events are
integer multiples of 1 us with zero offset; at a frame boundary every event reads the
pre-update state (data ready -> demodulate frame k-1, PID uses the previous position).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicHermiteSpline
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, Multiplexer

from drake_lvdt.acquisition import FRONT_ENDS, AcquisitionConfig, make_acquisition_chain
from drake_lvdt.actuator.servo_actuator import (
    FIRST_STAGES, STATE_BLOCK, ActuatorParams, add_servo_actuator, set_initial_state)
from drake_lvdt.actuator.kinematics import surface_deg_from_rod_in
from drake_lvdt.adc.converter import AdcParams
from drake_lvdt.control.command import CommandProfile, CommandSamples, add_surface_command
from drake_lvdt.control.pid import PidParams, add_discrete_pid
from drake_lvdt.demod.demodulator import ServoCurrentGate
from drake_lvdt.demod.algorithms import ALGORITHMS, DemodParams
from drake_lvdt.metrics import StepMetrics, step_metrics
from drake_lvdt.sensor.noise import NoiseParams
from drake_lvdt.sensor.frame_front_end import FaultParams
from drake_lvdt.sensor.lightning import BiasParams, InjectionParams
from drake_lvdt.demod.monitors import MonitorParams
from drake_lvdt.adc.controller import AdcSchedule
from drake_lvdt.validation import (check_choice, check_int_at_least, check_nonnegative,
                                   check_positive, check_range)

SENSORS = ("ideal", "acquisition")
# RK3 target accuracy (absolute, on the state in its units: see servo_actuator's
# HYDRAULIC_STATE_UNITS). Convergence study, 2 s ideal-sensor step against 1e-8 (max surface
# difference / integrator steps): 1e-2 1.0e-3 deg / 1915, 1e-3 1.2e-4 / 1857,
# 5e-4 5.7e-5 / 1833, 1e-4 7.5e-6 / 2125 (docs/performance.md).
ACCURACY = 5e-4
TRANSIENT_FILTERS = ("simplified", "complete")
QUANTIZERS = ("round", "ideal_lut", "nonideal_lut")


@dataclass(frozen=True)
class LoopConfig:
    """Everything one closed-loop run needs. Defaults: the dissertation's 30 deg step."""

    sensor: str = "acquisition"
    algorithm: str = "oversampling_averaging"
    decimation: int = 1
    noise_vrms: float = 0.0
    noise_update_period_s: float = 1e-7  # see drake_lvdt.sensor.noise
    adc_gain_error_lsb: float = 0.0     # Table 4.5 conditions: errors zero, internal noise on
    adc_offset_error_lsb: float = 0.0
    quantizer: str = "nonideal_lut"
    adc_sample_rate_hz: float = 1e6
    seed: int = 0
    duration_s: float = 2.0
    command: CommandProfile = CommandProfile()
    front_end: str = "frame"
    first_stage: str = "exact"
    fault: FaultParams | None = None
    actuator: ActuatorParams = ActuatorParams()
    pid: PidParams = PidParams()
    log_period_s: float = 1e-3
    # Lightning and wiring-fault extensions (all off by default; frame front end only):
    # "complete" = the Fig. 2.21 filter with the matched range converter (complete_filter);
    # bias_network = the open-wire pull-up at both pins; injection = a DO-160 pin injection;
    # monitors = channel monitors + hold/passivate in the demodulator (demod.monitors).
    transient_filter: str = "simplified"
    bias_network: BiasParams | None = None
    injection: InjectionParams | None = None
    monitors: MonitorParams | None = None

    def __post_init__(self):
        check_choice("sensor", self.sensor, SENSORS)
        check_choice("algorithm", self.algorithm, ALGORITHMS)
        check_int_at_least("decimation", self.decimation, 1)
        check_nonnegative("noise_vrms", self.noise_vrms, "Vrms")
        check_choice("quantizer", self.quantizer, QUANTIZERS)
        check_range("adc_sample_rate_hz", self.adc_sample_rate_hz, 1e5, 1e6, "Hz")
        check_int_at_least("seed", self.seed, 0)
        check_positive("duration_s", self.duration_s, "s")
        check_choice("front_end", self.front_end, FRONT_ENDS)
        check_choice("first_stage", self.first_stage, FIRST_STAGES)
        if (self.first_stage == "exact" and self.monitors is not None
                and self.pid.period_s != AdcSchedule().frame_period_s):
            # the passivation gate switches the current at frame instants, not PID instants
            raise ValueError(
                f"first_stage='exact' with monitors needs pid.period_s = "
                f"{AdcSchedule().frame_period_s} s (the frame period), got {self.pid.period_s} s: "
                "use first_stage='continuous'")
        if abs(self.pid.period_s * 1e6 - round(self.pid.period_s * 1e6)) > 1e-6:
            raise ValueError(f"pid.period_s = {self.pid.period_s} s must be a whole number of "
                             "microseconds (the loop's events share a 1 us time base)")
        check_positive("log_period_s", self.log_period_s, "s")
        check_positive("noise_update_period_s", self.noise_update_period_s, "s")
        if self.command.kind == "step" and self.duration_s <= self.command.start_s:
            raise ValueError(f"duration_s = {self.duration_s} s must be longer than the step "
                             f"time command.start_s = {self.command.start_s} s")
        if self.fault is not None and self.front_end != "frame":
            raise ValueError("faults are modelled in the frame front end: use front_end='frame'")
        check_choice("transient_filter", self.transient_filter, TRANSIENT_FILTERS)
        extended = {"transient_filter='complete'": self.transient_filter == "complete",
                    "bias_network": self.bias_network is not None,
                    "injection": self.injection is not None,
                    "monitors": self.monitors is not None}
        for name, used in extended.items():
            if used and (self.sensor != "acquisition" or self.front_end != "frame"):
                raise ValueError(f"{name} needs sensor='acquisition' and front_end='frame'")
        if self.injection is not None and self.transient_filter != "complete":
            raise ValueError("injection needs transient_filter='complete' (varistor and TVS)")
        if self.injection is not None and self.fault is not None:
            raise ValueError("give either fault or injection, not both")
        for name, value, kind in (("fault", self.fault, FaultParams),
                                  ("bias_network", self.bias_network, BiasParams),
                                  ("injection", self.injection, InjectionParams),
                                  ("monitors", self.monitors, MonitorParams)):
            if value is not None and not isinstance(value, kind):
                raise ValueError(f"{name} must be a {kind.__name__} or None, "
                                 f"got {type(value).__name__}")

    def acquisition(self) -> AcquisitionConfig:
        adc = tuple(AdcParams(gain_error_lsb=self.adc_gain_error_lsb,
                              offset_error_lsb=self.adc_offset_error_lsb,
                              quantizer=self.quantizer, inl_seed=s,
                              sample_rate_hz=self.adc_sample_rate_hz) for s in (2017, 2018))
        return AcquisitionConfig(
            adc=adc, schedule=AdcSchedule(sample_period_s=1.0 / self.adc_sample_rate_hz),
            demod=DemodParams(algorithm=self.algorithm, decimation=self.decimation,
                              sample_rate_hz=self.adc_sample_rate_hz),
            noise=NoiseParams(self.noise_vrms, self.noise_update_period_s),
            front_end=self.front_end, seed=self.seed, fault=self.fault,
            bias_network=self.bias_network, injection=self.injection, monitors=self.monitors,
            **self._filter_and_converter())

    def _filter_and_converter(self) -> dict:
        """The complete filter comes with the range converter re-designed for its larger
        3 kHz output (complete_filter.matched_range_converter); else the defaults."""
        if self.transient_filter != "complete":
            return {}
        from drake_lvdt.sensor.complete_filter import CompleteFilterParams, \
            matched_range_converter
        return dict(transient_filter=CompleteFilterParams(), converter=matched_range_converter())


@dataclass
class LoopResult:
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

    def step_metrics(self) -> StepMetrics:
        c = self.config.command
        return step_metrics(self.t, self.surface_deg, c.amplitude_deg, c.start_s)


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
    * The surface command is a known function of time: ``command.held_surface_deg``.

    A 1 ms periodic logger would stop the integrator every 1 ms (measured: 2704 vs 2079 steps
    for the 2 s ideal-sensor step). With ``per_step=False`` (for the continuous front end,
    whose 1 us samples stop the integrator anyway) the rod is logged on the grid instead.
    ``read(context)`` -> {name: (t, rows)} on the grid.
    """

    def __init__(self, builder, command: CommandSamples, held: dict, mechanical_outputs,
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
        out["command"] = (grid, self._command.held_surface_deg(grid)[None, :])
        out["surface"] = (grid, surface_deg_from_rod_in(rod, self._kinematics)[None, :])
        if self._measured_is_rod:
            out["measured"] = out["rod"]
        return out


def control_instants_period_s(cfg: "LoopConfig") -> float:
    """Period whose multiples include every instant a held loop signal can change: the PID's
    and, through the acquisition chain, the frame's (both whole microseconds)."""
    periods = [cfg.pid.period_s] + ([AdcSchedule().frame_period_s]
                                    if cfg.sensor == "acquisition" else [])
    return math.gcd(*(int(round(p * 1e6)) for p in periods)) * 1e-6


# Name prefixes of the loop's blocks: the PID's and the actuator's blocks go into the loop
# diagram itself, not as nested Diagrams (each nesting level costs every integrator stage:
# three of them were ~15 % of the ideal loop); the drawings group them by these prefixes.
PID, ACTUATOR = "pid/", "servo_actuator/"


def build_loop(cfg: LoopConfig = LoopConfig()):
    """The whole loop as one Diagram; returns (diagram, LoopLog)."""
    builder = DiagramBuilder()
    command = CommandSamples(cfg.command, cfg.pid.period_s, cfg.actuator.kinematics,
                             cfg.duration_s)
    pid = add_discrete_pid(builder, cfg.pid, PID)
    actuator = add_servo_actuator(builder, cfg.actuator, cfg.first_stage, cfg.pid.period_s,
                                  ACTUATOR)
    builder.Connect(add_surface_command(builder, command), pid["rod_position_command"])
    if cfg.monitors is None:
        builder.Connect(pid["servo_current"], actuator["servo_current"])
    if cfg.sensor == "ideal":    # the dissertation's original path: the true rod position
        measured = actuator["rod_position"]
    else:
        sensor = builder.AddSystem(make_acquisition_chain(cfg.acquisition()))
        builder.Connect(actuator["rod_position"], sensor.GetInputPort("rod_position"))
        builder.Connect(actuator["rod_velocity"], sensor.GetInputPort("rod_velocity"))
        measured = sensor.GetOutputPort("measured_rod_position")
    builder.Connect(measured, pid["measured_rod_position"])
    held = {"current": pid["servo_current"]}
    if cfg.sensor != "ideal":
        held["measured"] = measured
    if cfg.monitors is not None:
        # passivation: the servo current times the demodulator's servo_enable
        gate = builder.AddNamedSystem("passivation_gate", ServoCurrentGate())
        builder.Connect(pid["servo_current"], gate.GetInputPort("servo_current"))
        builder.Connect(sensor.GetOutputPort("servo_enable"), gate.GetInputPort("servo_enable"))
        builder.Connect(gate.GetOutputPort("gated_current"), actuator["servo_current"])
        held["current"] = gate.GetOutputPort("gated_current")  # what reaches the actuator
        held["status"] = sensor.GetOutputPort("fault_status")
    logs = LoopLog(builder, command, held, actuator["mechanical_outputs"],
                   control_instants_period_s(cfg), cfg.log_period_s,
                   cfg.actuator.kinematics, measured_is_rod=cfg.sensor == "ideal",
                   per_step=not (cfg.sensor == "acquisition" and cfg.front_end == "continuous"))
    diagram = builder.Build()
    diagram.set_name("position_loop")
    return diagram, logs


def make_simulator(cfg: LoopConfig, diagram):
    """Simulator with the loop's initial state and an integrator suited to the front end."""
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    state = diagram.GetSubsystemByName(ACTUATOR + STATE_BLOCK[cfg.first_stage])
    set_initial_state(state.GetMyMutableContextFromRoot(context), cfg.actuator, 0.0)
    if cfg.sensor == "acquisition" and cfg.front_end == "continuous":
        # Every 1 us sample stops the integrator anyway: a fixed RK2 step of 1 us is
        # converged for the 3 kHz circuit (see tests/test_frame_front_end.py).
        ResetIntegratorFromFlags(simulator, "runge_kutta2", 1e-6)
    else:
        # Error-controlled RK3, steps up to the 2 ms control period (events stop it there
        # anyway); ACCURACY is converged (tests/test_loop.py compares it with 1e-7).
        ResetIntegratorFromFlags(simulator, "runge_kutta3", cfg.pid.period_s)
        simulator.get_mutable_integrator().set_target_accuracy(ACCURACY)
    simulator.Initialize()
    return simulator


def simulate(cfg: LoopConfig = LoopConfig(), progress: bool = False) -> LoopResult:
    """Run one closed-loop simulation from rest (rod centred)."""
    import time

    diagram, logs = build_loop(cfg)
    simulator = make_simulator(cfg, diagram)
    start = time.perf_counter()
    advance_with_progress(simulator, cfg.duration_s, progress, desc=_label(cfg))
    wall = time.perf_counter() - start
    ctx = simulator.get_context()
    series = logs.read(ctx)
    t, surface = series["surface"]
    integ = simulator.get_integrator()
    status = {}
    if "status" in logs:
        sensor = diagram.GetSubsystemByName("acquisition_chain")
        final = sensor.GetOutputPort("fault_status").Eval(sensor.GetMyContextFromRoot(ctx))
        status = dict(fault_status=np.array(final), status_t=series["status"][0],
                      status=series["status"][1])
    return LoopResult(cfg, t, surface[0], series["command"][1][0], series["current"][1][0],
                      series["rod"][1][0], series["measured"][1][0],
                      integ.get_num_steps_taken(), simulator.get_num_discrete_updates()
                      + simulator.get_num_publishes() + simulator.get_num_unrestricted_updates(),
                      wall, **status)


def advance_with_progress(simulator, t_final: float, progress: bool, desc: str = "simulating",
                          chunks: int = 50):
    """AdvanceTo in chunks so a progress bar can follow simulated time."""
    if not progress:
        simulator.AdvanceTo(t_final)
        return
    from tqdm import tqdm

    with tqdm(total=t_final, desc=desc, unit="sim s", bar_format=(
            "{desc}: {percentage:3.0f}%|{bar}| {n:.2f}/{total:.2f} sim s [{elapsed}<{remaining}]"
    )) as bar:
        for t in np.linspace(t_final / chunks, t_final, chunks):
            simulator.AdvanceTo(float(t))
            bar.update(float(t) - bar.n)


def _label(cfg: LoopConfig) -> str:
    if cfg.sensor == "ideal":
        return "ideal sensor"
    return f"{cfg.algorithm} 1/{cfg.decimation} {cfg.noise_vrms:.3f} Vrms"
