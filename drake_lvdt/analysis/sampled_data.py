"""Sampled-data model of the position loop at the 2 ms control period.

Drake's ``Linearize`` accepts a continuous-only system or a discrete one with a single
periodic update, so it refuses ``loop.build_loop`` whole (a 2 ms PID, a 500 Hz command, a 1 MSPS or per-frame
acquisition chain beside the continuous actuator). The loop is therefore assembled explicitly,
in discrete time at the PID instants t_k = k T, T = 2 ms, where it is exact for the linearised
plant:

1. Plant. ``linearize.linearize_actuator`` (Drake ``Linearize`` of the continuous actuator at
   a trim) gives (A, B, C, D). The PID's output is a state held between samples, so the
   current is a zero-order hold: Drake's ``DiscreteTimeApproximation(plant, T)`` gives
   A_d = e^{AT}, B_d = int_0^T e^{As} ds B, the exact rod position and surface angle at t_k.
2. Sensor. ``ideal``: the PID at t_k reads the rod at t_k (the continuous state, before any
   update at t_k). ``acquisition``: the demodulator updates once per frame; at t_k it turns the
   samples of frame k-1 into a position that the PID reads at t_{k+1} (same-instant events
   read the pre-update state, ``demod/system.py``). So the PID at t_k uses the window
   [t_{k-2}, t_{k-2} + T_w], T_w = 1.2 ms of channel-0 samples. The demodulators are
   amplitude averages over that window (rectified half-waves, or a least-squares fit at the
   carrier), and the ratio (Va - Vb)/(Va + Vb) is linear in small position changes, so the
   sensor is modelled as the window average of the rod position,
   w_k = (1/T_w) int_0^{T_w} x_rod(t_k + tau) d tau = C_w x_k + D_w u_k
   (``lti.window_average``, exact for a ZOH input held over the window), delayed by
   ``latency_frames + 1`` samples: y_k = w_{k-2}. (The frame front end freezes the core per
   200 us block at the value extrapolated from x, xdot at the frame start: the same to first
   order in T_w.) Quantisation, ADC noise and INL are not in the linear model.
3. Controller. Its ``linear_model()``: the discrete law of
   ``control.discrete_law`` (inputs rod command, measured rod, load pressure; the same
   matrices the Drake blocks use), e.g. for eq. 3.45 ``pid.linear_model``, a 3-state system
   with a Tustin integrator and a Tustin-filtered derivative with direct feedthrough.
   Saturation and back-calculation are inactive in the small-signal regime. The load
   pressure P1 - P2 is read at t_k, as the Drake loop reads the chamber pressures.
4. Command. ``CommandSamples`` samples the command at t_k; the controller at t_k reads the
   sample of t_{k-1}: a unit delay z^-1, and the rod command is the surface command times
   the slope of the inverse kinematics at the trim.

Assembly. Even a diagram of discrete ``LinearSystem``s that all share the period T is
refused: Drake's ``Linearize`` needs a difference-equation system, i.e. a single discrete
state group, and each subsystem brings its own (``tests/test_analysis.py`` checks both
refusals). So the pieces are composed explicitly as state-space models (``lti.series``,
``lti.append``, ``lti.feedback``): the open loop L(z) broken at the plant input (the servo
current), and the closed loop from surface command to surface angle (command latch included).
Frequency responses are evaluated at z = e^{j w T} with numpy (Drake has no Bode or margin
tools), and margins, crossover, bandwidth and the sensitivity peak follow from them
(``loop_metrics``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.systems.analysis import DiscreteTimeApproximation
from pydrake.systems.primitives import LinearSystem

from drake_lvdt.adc.adc_controller import DEFAULT_WINDOWS
from drake_lvdt.analysis.linearize import LinearPlant, surface_deg_per_rod_in
from drake_lvdt.control.controller import Controller
from drake_lvdt.control.discrete_law import W, Y, check_law
from drake_lvdt.control.pid import PidParams
from drake_lvdt.demod import DEMODULATORS, Demodulator
from drake_lvdt.demod.post_filter import POST_FILTERS, NoPostFilter, PostFilter
from drake_lvdt.demod.post_filter import state_space as post_filter_state_space
from drake_lvdt.numerics import lti
from drake_lvdt.sensor.lvdt import LvdtParams
from drake_lvdt.validation import ParameterError, check_choice, check_int_at_least, \
    check_nonnegative, check_positive

SENSOR_MODELS = ("ideal", "acquisition")


@dataclass(frozen=True)
class SensorModel:
    """``ideal``: y_k = x_rod(t_k). ``acquisition``: y_k = a weighted mean of x_rod over
    [t_{k-1-latency}, t_{k-1-latency} + window_s] (module docstring, step 2): uniform, or the
    weights of ``demodulator.position_weights`` (a ``Demodulator``, with its parameters) for
    a carrier of ``carrier_hz``.

    Parameters
    ----------
    kind : str
        ``"ideal"`` (the rod at t_k) or ``"acquisition"`` (a window average, delayed), of
        ``SENSOR_MODELS``.
    latency_frames : int
        The demodulator's latency in frames, >= 0 (the acquisition's reading is ``latency_frames +
        1`` samples late).
    window_s : float
        The acquisition window T_w, s, > 0.
    demodulator : Demodulator | None
        The demodulator whose ``position_weights`` weight the window (with its parameters); None
        for the uniform window average.
    carrier_hz : float
        The LVDT carrier frequency the weights are computed for, Hz, > 0.
    post_filter : PostFilter
        The demodulator's post filter (``demod.post_filter``), applied after the delay.
    """

    kind: str = "ideal"
    latency_frames: int = 1
    window_s: float = DEFAULT_WINDOWS[0][1]         # the default schedule's LVDT window
    demodulator: Demodulator | None = None
    carrier_hz: float = LvdtParams.excitation_hz
    post_filter: PostFilter = NoPostFilter()    # ``demod.post_filter``, after the delay

    def __post_init__(self):
        check_choice("sensor kind", self.kind, SENSOR_MODELS)
        check_int_at_least("latency_frames", self.latency_frames, 0)
        check_positive("window_s", self.window_s, "s")
        check_positive("carrier_hz", self.carrier_hz, "Hz")
        if self.demodulator is not None:
            DEMODULATORS.of(self.demodulator)
        POST_FILTERS.of(self.post_filter)

    @property
    def name(self) -> str:
        """``ideal``, ``acquisition`` or ``acquisition:<demodulator>``."""
        return self.kind if self.demodulator is None else \
            f"{self.kind}:{self.demodulator.name}"

    def measurement(self, a, b, c, d):
        """(C_m, D_m): the sensed rod position over the window for a ZOH input (before the
        delay), from the continuous plant's (A, B) and rod row (C, D).

        Parameters
        ----------
        a : np.ndarray
            The continuous part's state matrix A (n, n), 1/s.
        b : np.ndarray
            Its input matrix B (n, 1), state rates per mA of servo current.
        c : np.ndarray
            The rod row C (1, n), in per state unit.
        d : np.ndarray
            The rod row's feedthrough D (1, 1), in/mA.
        """
        weights = None if self.demodulator is None else \
            self.demodulator.position_weights(self.carrier_hz, self.window_s)
        if weights is None:
            return lti.window_average(a, b, c, d, self.window_s)
        return lti.weighted_samples(a, b, c, d, *weights)

    def instants(self):
        """(taus, weights) of the reading after t_k (its demodulator's weights, or a fine
        midpoint grid of the uniform window): for what acts between samples
        (``dynamic_stiffness``)."""
        weights = None if self.demodulator is None else \
            self.demodulator.position_weights(self.carrier_hz, self.window_s)
        if weights is None:
            n = 240
            return (np.arange(n) + 0.5) * self.window_s / n, np.full(n, 1.0 / n)
        return weights

    @property
    def delay_samples(self) -> int:
        return 0 if self.kind == "ideal" else self.latency_frames + 1


def acquisition_sensor(acq, demodulator=None) -> SensorModel:
    """The small-signal model of the acquisition chain ``acq`` (a ``config.AcquisitionConfig``):
    its channel-0 window, carrier and post filter, and ``demodulator``'s weights: a
    ``Demodulator``, or a name (the chain's own demodulator if it has that name, else that
    demodulator's defaults); default: the chain's own demodulator.

    Parameters
    ----------
    acq : AcquisitionConfig
        The acquisition chain (schedule, ADCs, LVDT carrier, demodulator, post filter).
    demodulator : Demodulator, str or None
        The demodulator whose weights are used: an instance, a name (the chain's own if it has that
        name, else that demodulator's defaults), or None for the chain's own.
    """
    window = acq.schedule.window_slice(0)
    demod = acq.demod if demodulator in (None, acq.demod.name) else \
        DEMODULATORS.resolve(demodulator)
    return SensorModel("acquisition", window_s=(window.stop - window.start)
                       / acq.adc[0].sample_rate_hz, demodulator=demod,
                       carrier_hz=acq.lvdt.excitation_hz, post_filter=acq.post_filter)


# --- the controller's transfer function, for checks ---------------------------------------

def pid_transfer(p: PidParams, z):
    """Eq. 3.45 evaluated directly: Kp + Ki Ts/2 (z+1)/(z-1) + Kd N / (1 + N Ts/2 (z+1)/(z-1))
    (an independent check of the controller's linear model).

    Parameters
    ----------
    p : PidParams
        The PID (eq. 3.45's gains, period and derivative filter N).
    z : complex or array_like
        The points of the z-plane it is evaluated at.
    """
    z = np.asarray(z, complex)
    ts, n = p.period_s, p.derivative_filter_n
    tustin = ts / 2.0 * (z + 1.0) / (z - 1.0)
    return p.kp_ma_per_in + p.ki * tustin + p.kd * n / (1.0 + n * tustin)


# --- assembly with Drake ----------------------------------------------------------------

@dataclass(frozen=True)
class LoopIo:
    """How a controller meets the plant beyond its law's matrices: the sampling instant and
    the pressure it reads (one description with the Drake loop: a controller's registry
    entry gives it, ``io(params, rod_in)``; :func:`loop_io`).

    ``computation_delay_s``: the law samples its inputs at t_k - d and its current changes at
    t_k (0 <= d < T; the position from the acquisition chain is already a frame old, so d
    moves only the directly sampled signals: the pressure and, for the ideal sensor, the
    rod). ``pressure_analog``: the continuous (A, B, C, D) from P1 - P2 [psi] to the
    transducers' analog reading [psi] (None: P1 - P2 exactly); ``pressure_gain`` scales the
    reading (calibration error, a gain schedule); ``analog_law``: a continuous (A, B, C, D)
    from that reading to a current [mA] added to the law's (an analog pressure feedback in
    the servo amplifier), None for none.

    Parameters
    ----------
    computation_delay_s : float
        The delay d between the law's sampling and its current's change, s, 0 <= d < T (T checked
        by :func:`build_sampled_loop`).
    pressure_analog : tuple | None
        The continuous (A, B, C, D) from P1 - P2 [psi] to the transducers' reading [psi]; None for
        P1 - P2 exactly.
    pressure_gain : float
        The factor on the pressure reading, > 0 (dimensionless).
    analog_law : tuple | None
        The continuous (A, B, C, D) from the pressure reading [psi] to a current [mA] added to the
        law's; None for none.
    """

    computation_delay_s: float = 0.0
    pressure_analog: tuple | None = None
    pressure_gain: float = 1.0
    analog_law: tuple | None = None

    def __post_init__(self):
        check_nonnegative("computation_delay_s", self.computation_delay_s, "s")
        check_positive("pressure_gain", self.pressure_gain)


def loop_io(controller, rod_in: float = 0.0) -> LoopIo:
    """The controller's ``LoopIo`` at the rod position ``rod_in`` (its ``io``; the law
    alone, read at t_k, if it gives None).

    Parameters
    ----------
    controller : Controller
        The controller (its ``io``).
    rod_in : float
        The rod position at the trim, in.
    """
    io = controller.io(rod_in)
    return LoopIo() if io is None else io


@dataclass
class SampledDataLoop:
    """Discrete models of the loop at period T (each (A, B, C, D)):

    ``open_loop``: the loop broken at the plant input (the controller's servo current),
    SISO: current injected -> ZOH plant -> sensor (and load pressure) -> controller -> minus
    the current it commands: L(z). Gain uncertainty of the valve and the amplifier sits at
    this point. (For a controller that reads only the rod error it equals the loop broken at
    the error; an analog pressure feedback, ``LoopIo.analog_law``, is part of the plant.)
    ``closed_loop``: surface command [deg] -> surface angle [deg] (command latch included).
    ``closed_loop_rod``: rod command at the controller [in] -> rod position [in] (no latch).
    ``continuous``: (A, B) of the continuous part (plant, transducers, analog law), whose
    states come first in the closed loops' state; ``hinge_input`` the column of an external
    hinge moment [in lbf] on that state (``dynamic_stiffness``).

    Parameters
    ----------
    open_loop : tuple
        L(z), (A, B, C, D): the loop broken at the plant input, servo current in, mA/mA.
    closed_loop : tuple
        (A, B, C, D) from the surface command [deg] to the surface angle [deg], command latch
        included.
    closed_loop_rod : tuple
        (A, B, C, D) from the rod command at the controller [in] to the rod position [in].
    plant_zoh : tuple
        The ZOH plant (A_d, B_d, C, D) of the continuous part, outputs rod [in], surface [deg],
        load pressure [psi].
    period_s : float
        The control period T, s.
    sensor : SensorModel
        The sensor model.
    controller : Controller
        The controller, at the plant's flight condition.
    plant : LinearPlant
        The linear plant at the trim.
    io : LoopIo
        How the controller meets the plant (sampling instant, pressure reading, analog law).
    continuous : tuple | None
        (A, B) of the continuous part (plant, transducers, analog law); None if not given.
    hinge_input : np.ndarray | None
        The column (n,) of an external hinge moment [in lbf] on the continuous state, state rates
        per in lbf; None if not given.
    surface_row : np.ndarray | None
        The surface angle [deg] as a row on ``closed_loop_rod``'s state; None if not given.
    registers : tuple
        (state index, row on the continuous state, taus [s], weights) of each reading held in a
        register.
    """

    open_loop: tuple
    closed_loop: tuple
    closed_loop_rod: tuple
    plant_zoh: tuple            # (A_d, B_d, C (rod, surface, load pressure), D)
    period_s: float
    sensor: SensorModel
    controller: Controller
    plant: LinearPlant
    io: LoopIo = LoopIo()
    continuous: tuple | None = None
    hinge_input: np.ndarray | None = None
    surface_row: np.ndarray | None = None      # surface angle [deg] on closed_loop_rod's state
    # The sample registers: (state index, row on the continuous state, taus, weights) of each
    # reading held in a register (read between samples, ``dynamic_stiffness``).
    registers: tuple = ()

    def L(self, freq_hz):
        """The open loop L(e^{j 2 pi f T}) at ``freq_hz``.

        Parameters
        ----------
        freq_hz : float or array_like
            The frequencies, Hz.
        """
        return lti.frequency_response(*self.open_loop, freq_hz, self.period_s)

    def T(self, freq_hz):
        """The complementary sensitivity, surface command to surface angle, at ``freq_hz``.

        Parameters
        ----------
        freq_hz : float or array_like
            The frequencies, Hz.
        """
        return lti.frequency_response(*self.closed_loop, freq_hz, self.period_s)

    def S(self, freq_hz):
        """The sensitivity 1 / (1 + L) at ``freq_hz``.

        Parameters
        ----------
        freq_hz : float or array_like
            The frequencies, Hz.
        """
        return 1.0 / (1.0 + self.L(freq_hz))

    def closed_loop_poles(self) -> np.ndarray:
        """The poles (eigenvalues in z) of the closed loop from the surface command."""
        return np.linalg.eigvals(self.closed_loop[0])

    def is_stable(self) -> bool:
        """Whether every closed-loop pole lies inside the unit circle."""
        return bool(np.max(np.abs(self.closed_loop_poles())) < 1.0)

    def step_response(self, amplitude_deg: float, n_samples: int):
        """Surface angle [deg] at t_k for a surface-command step applied at t = 0.

        Parameters
        ----------
        amplitude_deg : float
            The surface-command step, deg.
        n_samples : int
            The number of samples t_k returned, from t = 0.
        """
        A, B, C, D = self.closed_loop
        x = np.zeros(A.shape[0])
        y = np.empty(n_samples)
        for k in range(n_samples):
            y[k] = (C @ x + D[:, 0] * amplitude_deg)[0]
            x = A @ x + B[:, 0] * amplitude_deg
        return np.arange(n_samples) * self.period_s, y


def _matrices(lin) -> tuple:
    return tuple(np.array(m) for m in (lin.A(), lin.B(), lin.C(), lin.D()))


def discretize_plant(plant: LinearPlant, period_s: float):
    """Drake's ``DiscreteTimeApproximation`` (ZOH) of the linear plant (outputs rod, surface,
    load pressure).

    Parameters
    ----------
    plant : LinearPlant
        The linear plant.
    period_s : float
        The hold period T, s.
    """
    cont = LinearSystem(plant.A, plant.B, plant.C, plant.D)
    return _matrices(DiscreteTimeApproximation(cont, period_s))


def controller_law(controller):
    """The controller's small-signal law: (A, B, C, D) with inputs [rod
    command, measured rod, load pressure] (``discrete_law.INPUTS`` without the saturation
    excess, which is zero in the small-signal regime).

    Parameters
    ----------
    controller : Controller
        The controller (its ``linear_model``).
    """
    a, b, c, d = check_law(controller.linear_model())
    return a, b[:, :W], c, d[:, :W]


def io_plant(plant: LinearPlant, io: LoopIo):
    """The continuous part the controller's current drives, (A, B, C, D) with outputs [rod
    in, surface deg, pressure reading psi] and states [plant, transducers, analog law]: the
    plant itself when ``io`` reads P1 - P2 exactly and has no analog law.

    Parameters
    ----------
    plant : LinearPlant
        The linear plant.
    io : LoopIo
        The controller's pressure reading and analog law.
    """
    a, b, c, d = plant.A, plant.B, plant.C, plant.D
    if io.pressure_analog is None and io.analog_law is None:
        if io.pressure_gain == 1.0:
            return a, b, c, d
        return a, b, np.vstack([c[:2], io.pressure_gain * c[2:]]), d
    reading = (a, b, c[2:], d[2:])
    if io.pressure_analog is not None:
        reading = lti.series(reading, io.pressure_analog)
    ar, br, cr, dr = reading
    cr, dr = io.pressure_gain * cr, io.pressure_gain * dr
    n, nr = a.shape[0], ar.shape[0]
    rows = np.vstack([np.hstack([c[:2], np.zeros((2, nr - n))]), cr])
    out_d = np.vstack([d[:2], dr])
    if io.analog_law is None:
        return ar, br, rows, out_d
    # u = u_law + K_a(reading): the analog law closed around the plant (no feedthrough of
    # the reading from the current: the plant's D is zero).
    aa, ba, ca, da = io.analog_law
    na = aa.shape[0]
    a_cl = np.block([[ar + br @ da @ cr, br @ ca], [ba @ cr, aa]])
    b_cl = np.vstack([br, np.zeros((na, 1))])
    return a_cl, b_cl, np.hstack([rows, np.zeros((3, na))]), out_d


def hinge_moment_input(plant: LinearPlant, states: int) -> np.ndarray:
    """The column of an external hinge moment H [in lbf] on ``states`` continuous states
    (the plant's first): it reaches the rod as -H / r (eq. 4.6's arm r, like the aerodynamic
    hinge moment), so the rod's acceleration changes by -H / (r M), M the reflected inertia
    (``hydraulics.reflected_inertia``).

    Parameters
    ----------
    plant : LinearPlant
        The linear plant (its trim and actuator parameters).
    states : int
        The number of continuous states (the plant's 7 first, then transducers and analog law).
    """
    from drake_lvdt.actuator.hydraulics import ROD_RATE, reflected_inertia
    from drake_lvdt.actuator.kinematics import moment_arm_in

    rod = plant.trim.rod_in
    mass, _ = reflected_inertia(rod, plant.params)
    column = np.zeros(states)
    column[ROD_RATE] = -1.0 / (moment_arm_in(rod, plant.params.kinematics) * mass)
    return column


def sampled_rows(a, b, c, period_s: float, delay_s: float):
    """(C_s, D_s, extra samples) reading the outputs ``c`` at t_k - ``delay_s``: the rows
    themselves at t_k, or the outputs at t_(k-1) + T - d (``lti.weighted_samples``) one
    sample later.

    Parameters
    ----------
    a : np.ndarray
        The continuous state matrix A (n, n), 1/s.
    b : np.ndarray
        The input matrix B (n, 1), state rates per mA.
    c : np.ndarray
        The output rows C (p, n) that are read, in their outputs' units per state unit.
    period_s : float
        The control period T, s.
    delay_s : float
        The computation delay d, s, 0 <= d < T.
    """
    if delay_s == 0.0:
        return c, np.zeros((c.shape[0], b.shape[1])), 0
    cw, dw = lti.weighted_samples(a, b, c, np.zeros((c.shape[0], b.shape[1])),
                                  [period_s - delay_s], [1.0])
    return cw, dw, 1


def build_sampled_loop(plant: LinearPlant, controller=PidParams(),
                       sensor: SensorModel = SensorModel(), io: LoopIo | None = None
                       ) -> SampledDataLoop:
    """Assemble the discrete loop (module docstring): ZOH plant -> sensor and load pressure ->
    controller -> plant. States [continuous part, frame delay, controller, (command latch)];
    ``io`` (default: the controller's, :func:`loop_io` at the trim) adds the sampling
    instant, the pressure transducers and an analog law. A law that reads the air data runs
    at the plant's flight condition (``Controller.at_condition``).

    Parameters
    ----------
    plant : LinearPlant
        The linear plant at a trim.
    controller : Controller
        The controller (its discrete law, ``io`` and flight condition).
    sensor : SensorModel
        The sensor model.
    io : LoopIo | None
        How the controller meets the plant; None for the controller's own (:func:`loop_io` at the
        trim).
    """
    controller = controller.at_condition(plant.params.condition)
    T = controller.period_s
    io = loop_io(controller, plant.trim.rod_in) if io is None else io
    if not io.computation_delay_s < T:
        raise ParameterError("computation_delay_s", io.computation_delay_s,
                             f"is invalid: must be below the control period {T:g} s", "s")
    law = controller_law(controller)
    ac, bc, cc, dc = io_plant(plant, io)
    if np.any(dc != 0.0):
        raise ParameterError("plant D", dc.tolist(),
                             "is invalid: the plant's outputs must not feed through")
    Ad, Bd, Cd, Dd = _matrices(DiscreteTimeApproximation(LinearSystem(ac, bc, cc, dc), T))
    rod_c, rod_d = cc[:1], dc[:1]
    delay = io.computation_delay_s
    if sensor.kind == "ideal":
        meas_c, meas_d, meas_delay = sampled_rows(ac, bc, rod_c, T, delay)
    else:
        (meas_c, meas_d), meas_delay = sensor.measurement(ac, bc, rod_c, rod_d), 0
    meas_delay += sensor.delay_samples
    p_c, p_d, p_delay = sampled_rows(ac, bc, Cd[2:3], T, delay)
    # Outputs the controller reads: [measured rod, load pressure (reading)].
    sensed = (Ad, Bd, np.vstack([meas_c, p_c]), np.vstack([meas_d, p_d]))
    if meas_delay or p_delay:
        sensed = lti.series(sensed, lti.append(*(lti.delay(m) if m else lti.gain([[1.0]])
                                                 for m in (meas_delay, p_delay))))
    post = post_filter_state_space(sensor.post_filter, T) if sensor.kind != "ideal" else None
    if post is not None:
        sensed = lti.series(sensed, lti.append(post, lti.gain([[1.0]])))
    # Broken at the plant input: L = -(controller's feedback part) * sensed.
    ak, bk, ck, dk = law
    feedback_part = (ak, bk[:, Y:], ck, dk[:, Y:])
    ao, bo, co, do = lti.series(sensed, feedback_part)
    open_loop = (ao, bo, -co, -do)
    # Closed loops from the rod command; rod and surface rows on the state [sensed, law].
    a_cl, b_cl = lti.feedback(sensed, law, n_ref=1)
    pick = np.zeros((2, a_cl.shape[0]))
    pick[:, :Ad.shape[0]] = Cd[:2]
    rod_loop = (a_cl, b_cl, pick[:1], np.zeros((1, 1)))
    surface_loop = (a_cl, b_cl, pick[1:], np.zeros((1, 1)))
    # Command latch z^-1 and surface -> rod command slope at the trim in front.
    deg_to_in = 1.0 / surface_deg_per_rod_in(plant.params, plant.trim.surface_deg)
    latch = lti.delay(1)
    latch = (latch[0], latch[1], latch[2] * deg_to_in, latch[3])
    closed = lti.series(latch, surface_loop)
    n = Ad.shape[0]
    registers = []
    sample = ([T - delay], [1.0]) if delay > 0.0 else None
    if meas_delay:
        taus, w = sample if sensor.kind == "ideal" else sensor.instants()
        registers.append((n, cc[0], np.asarray(taus, float), np.asarray(w, float)))
    if p_delay:
        registers.append((n + meas_delay, cc[2], np.asarray(sample[0], float),
                          np.asarray(sample[1], float)))
    return SampledDataLoop(open_loop, closed, rod_loop, (Ad, Bd, Cd, Dd), T, sensor, controller,
                           plant, io, (ac, bc), hinge_moment_input(plant, ac.shape[0]), pick[1:],
                           tuple(registers))


def dynamic_stiffness(loop: SampledDataLoop, freq_hz) -> np.ndarray:
    """|H / theta| [in lbf / rad] of the closed loop: an external hinge moment H e^{j w t} on
    the surface against the surface angle theta at the sampling instants, exact for the
    sampled-data loop: over one period the continuous part receives

        int_0^T e^{A (T - s)} b_H e^{j w s} ds = e^{j w T} Gamma_{A - j w I}(T) b_H

    per unit of H e^{j w t_k} (Gamma the zero-order-hold integral, by Van Loan's block
    exponential), and a reading held in a register (a delayed sample, the acquisition's
    window) its part of the same integral up to its instants. At 0 Hz the static stiffness
    (inf with integral action).

    Parameters
    ----------
    loop : SampledDataLoop
        The sampled-data loop.
    freq_hz : float or array_like
        The frequencies of the hinge moment, Hz (0 for the static stiffness).
    """
    from scipy.linalg import expm

    a, _ = loop.continuous
    n = a.shape[0]
    a_cl = loop.closed_loop_rod[0]
    out = []

    def received(w, tau):
        """int_0^tau e^{A (tau - s)} b_H e^{j w s} ds."""
        block = np.zeros((n + 1, n + 1), complex)
        block[:n, :n], block[:n, n] = a - 1j * w * np.eye(n), loop.hinge_input
        return np.exp(1j * w * tau) * expm(block * tau)[:n, n]

    for f in np.atleast_1d(np.asarray(freq_hz, float)):
        w = 2.0 * math.pi * f
        z = np.exp(1j * w * loop.period_s)
        e = np.zeros(a_cl.shape[0], complex)
        e[:n] = received(w, loop.period_s)
        for index, row, taus, weights in loop.registers:   # readings made between samples
            e[index] += sum(wi * (row @ received(w, ti)) for ti, wi in zip(taus, weights)
                            if ti > 0.0)
        try:
            x = np.linalg.solve(z * np.eye(a_cl.shape[0]) - a_cl, e)
        except np.linalg.LinAlgError:          # a pole on the unit circle at f (integrator)
            out.append(math.inf)
            continue
        theta_rad = abs(complex((loop.surface_row @ x)[0])) * math.pi / 180.0
        out.append(math.inf if theta_rad < 1e-300 else 1.0 / theta_rad)
    return np.array(out)


class ModalLoop:
    """The open loop L(z) of ``build_sampled_loop`` by modal sums, for studies that evaluate
    many controllers and parameter points (a second formulation: ``tests/test_robustness.py``
    checks the two agree). With A = V diag(lambda) V^-1 the continuous part's
    (``io_plant``), a row c read at the instants tau_i (weights w_i) after t_k and m samples
    later responds to the held current as

        z^-m [ sum_j (cV)_j (sum_i w_i e^{lambda_j tau_i}) g_j(T) (V^-1 b)_j / (z - e^{lambda_j T})
               + sum_j (cV)_j (sum_i w_i g_j(tau_i)) (V^-1 b)_j ],   g_j(t) = (e^{lambda_j t} - 1) / lambda_j

    and the closed loop's poles come from its state-space (``stable``).

    Parameters
    ----------
    plant : LinearPlant
        The linear plant at a trim.
    sensor : SensorModel
        The sensor model.
    io : LoopIo
        How the controller meets the plant.
    period_s : float
        The control period T, s (above ``io.computation_delay_s``).
    """

    def __init__(self, plant: LinearPlant, sensor: SensorModel, io: LoopIo, period_s: float):
        if not io.computation_delay_s < period_s:
            raise ParameterError("computation_delay_s", io.computation_delay_s,
                                 f"is invalid: must be below the control period {period_s:g} s",
                                 "s")
        self.period_s, self.sensor, self.io = period_s, sensor, io
        a, b, c, _ = io_plant(plant, io)
        self._abc = (a, b, c)
        lam, vec = np.linalg.eig(a)
        self._lam, self._cv, self._vinv = lam, c @ vec, np.linalg.inv(vec)
        self._vb = self._vinv @ b[:, 0]
        self._mu = np.exp(lam * period_s)
        self._bd = self._g(period_s) * self._vb
        d = io.computation_delay_s
        sample = ([period_s - d], [1.0], 1) if d > 0.0 else ([0.0], [1.0], 0)
        if sensor.kind == "ideal":
            self._rod = sample
        else:
            taus, w = sensor.instants()
            self._rod = (taus, w, sensor.delay_samples)
        self._pressure = sample

    def _g(self, t):
        x = self._lam * t
        small = np.abs(x) < 1e-9
        safe = np.where(small, 1.0, self._lam)
        return np.where(small, t * (1.0 + 0.5 * x), np.expm1(x) / safe)

    def _sums(self, reading):
        taus, w, _ = reading
        return (sum(wi * np.exp(self._lam * ti) for ti, wi in zip(taus, w)),
                sum(wi * self._g(ti) for ti, wi in zip(taus, w)))

    def _rows(self, row: int, reading):
        """(C_w, D_w): the reading's weighted samples as rows on the state and the held
        current (``lti.weighted_samples`` in modal form)."""
        ew, gw = self._sums(reading)
        cv = self._cv[row]
        return (np.real((cv * ew) @ self._vinv)[None, :],
                np.array([[np.real(np.sum(cv * gw * self._vb))]]))

    def _response(self, row: int, reading, freq_hz) -> np.ndarray:
        m = reading[2]
        ew, gw = self._sums(reading)
        cv = self._cv[row]
        z = np.exp(2j * np.pi * np.asarray(freq_hz, float) * self.period_s)
        h = ((cv * ew * self._bd)[None, :] / (z[:, None] - self._mu[None, :])).sum(axis=1)
        return (h + np.sum(cv * gw * self._vb)) * z ** (-m)

    def responses(self, freq_hz):
        """(G_y, G_p): the held current to the measured rod and to the pressure reading.

        Parameters
        ----------
        freq_hz : float or array_like
            The frequencies, Hz.
        """
        gy = self._response(0, self._rod, freq_hz)
        post = post_filter_state_space(self.sensor.post_filter, self.period_s) \
            if self.sensor.kind != "ideal" else None
        if post is not None:
            gy = gy * lti.frequency_response(*post, freq_hz, self.period_s)
        return gy, self._response(2, self._pressure, freq_hz)

    def open_loop(self, law, freq_hz, law_response=None) -> np.ndarray:
        """L at ``freq_hz`` for the law (A, B, C, D) of ``controller_law``
        (``law_response``: its ``law_responses`` at ``freq_hz``, if already computed).

        Parameters
        ----------
        law : tuple
            The controller's law (A, B, C, D) of :func:`controller_law`.
        freq_hz : float or array_like
            The frequencies, Hz.
        law_response : tuple or None
            :func:`law_responses` of ``law`` at ``freq_hz``; None computes it here.
        """
        gy, gp = self.responses(freq_hz)
        ky, kp = law_responses(law, freq_hz, self.period_s) if law_response is None \
            else law_response
        return -(ky * gy + kp * gp)

    def sensed(self):
        """The discrete state-space the law reads, [measured rod, pressure reading]: the
        same assembly as ``build_sampled_loop`` (scipy-free ZOH, ``lti.zoh``)."""
        if not hasattr(self, "_sensed"):
            a, b, _ = self._abc
            T = self.period_s
            ad, bd = lti.zoh(a, b, T)
            (mc, md), (pc, pd) = self._rows(0, self._rod), self._rows(2, self._pressure)
            mdelay, pdelay = self._rod[2], self._pressure[2]
            sys = (ad, bd, np.vstack([mc, pc]), np.vstack([md, pd]))
            if mdelay or pdelay:
                sys = lti.series(sys, lti.append(*(lti.delay(m) if m else lti.gain([[1.0]])
                                                   for m in (mdelay, pdelay))))
            post = post_filter_state_space(self.sensor.post_filter, T) \
                if self.sensor.kind != "ideal" else None
            if post is not None:
                sys = lti.series(sys, lti.append(post, lti.gain([[1.0]])))
            self._sensed = sys
        return self._sensed

    def stable(self, law) -> bool:
        """Whether the closed loop's poles are inside the unit circle.

        Parameters
        ----------
        law : tuple
            The controller's law (A, B, C, D) of :func:`controller_law`.
        """
        a, _ = lti.feedback(self.sensed(), law, n_ref=1)
        return bool(np.max(np.abs(np.linalg.eigvals(a))) < 1.0)


def law_responses(law, freq_hz, period_s: float):
    """The law's responses (K_y, K_p) to the measured rod and the pressure reading at
    ``freq_hz`` (one batched solve over the frequencies).

    Parameters
    ----------
    law : tuple
        The discrete law (A, B, C, D) of :func:`controller_law`; its measured-rod and pressure
        inputs are used.
    freq_hz : float or array_like
        The frequencies, Hz, solved for in one batch.
    period_s : float
        The control period T, s.
    """
    a, b, c, d = law
    z = np.exp(2j * np.pi * np.asarray(freq_hz, float) * period_s)
    n = a.shape[0]
    cols = b[:, Y:Y + 2]
    if n == 0:
        return tuple(np.full(z.shape, complex(d[0, Y + k])) for k in range(2))
    x = np.linalg.solve(z[:, None, None] * np.eye(n) - a,
                        np.broadcast_to(cols, (z.size,) + cols.shape))
    h = (c @ x)[:, 0, :] + d[0, Y:Y + 2]
    return h[:, 0], h[:, 1]


def margin_summary(freq_hz, L, stable: bool) -> dict:
    """Gain, phase and disk margins of ``L`` with ``loop_metrics``' sign convention (negative
    when the closed loop is unstable).

    Parameters
    ----------
    freq_hz : array_like
        The frequencies of the samples of ``L``, Hz, increasing.
    L : np.ndarray
        The open loop's samples, complex, one per frequency.
    stable : bool
        Whether the closed loop is stable (the sign of the margins).
    """
    m = margins(freq_hz, L)
    gm, pm = m["gain_margin_db"], m["phase_margin_deg"]
    if not stable:
        gm, pm = -abs(gm), -abs(pm)
    return {"gain_margin_db": gm, "phase_margin_deg": pm,
            "disk_margin": disk_margin(L) if stable else 0.0, "stable": stable}


# --- margins and loop metrics -------------------------------------------------------------

def _interp_log(f, y, k):
    """Linear interpolation in log f between samples k and k+1 for the zero of y."""
    y0, y1 = y[k], y[k + 1]
    s = y0 / (y0 - y1)
    return s, math.exp(math.log(f[k]) + s * (math.log(f[k + 1]) - math.log(f[k])))


def _wrap180(deg):
    return (np.asarray(deg) + 180.0) % 360.0 - 180.0


def margins(freq_hz, L) -> dict:
    """All gain crossovers (|L| = 1) with their phase margins, the angle between L and -1,
    180 - |arg L| (arg L wrapped to (-180, 180]: 0 to 180 deg), and all phase crossovers
    (arg L = -180 mod 360) with their gain margins -20 log10 |L|, interpolated in log
    frequency. Summary: ``phase_margin_deg`` is the smallest phase margin, ``gain_margin_db``
    the one of smallest magnitude (nearest instability), ``crossover_hz`` the lowest gain
    crossover (the one that sets the bandwidth). Whether the closed loop is stable is not
    decided here (``loop_metrics``).

    Parameters
    ----------
    freq_hz : array_like
        The frequencies L is sampled at, Hz, increasing (crossovers interpolated in log f).
    L : np.ndarray
        The open loop at those frequencies, complex.
    """
    f = np.asarray(freq_hz, float)
    mag = 20.0 * np.log10(np.abs(L))
    ph = np.degrees(np.unwrap(np.angle(L)))
    gains = []
    for k in np.flatnonzero(np.sign(mag[:-1]) != np.sign(mag[1:])):
        s, fc = _interp_log(f, mag, k)
        phase = ph[k] + s * (ph[k + 1] - ph[k])
        gains.append({"freq_hz": fc, "phase_deg": float(_wrap180(phase)),
                      "phase_margin_deg": float(180.0 - abs(_wrap180(phase)))})
    phases = []
    shifted = (ph + 180.0) / 360.0          # integer where arg L = -180 mod 360
    cells = np.floor(shifted)
    for k in np.flatnonzero(cells[:-1] != cells[1:]):
        line = max(cells[k], cells[k + 1])
        s, fp = _interp_log(f, shifted - line, k)
        m = mag[k] + s * (mag[k + 1] - mag[k])
        phases.append({"freq_hz": fp, "gain_db": float(m), "gain_margin_db": float(-m)})
    # A discrete loop's L is real at the Nyquist frequency: negative there is a phase
    # crossover the sign test above misses (the phase reaches -180 without crossing it).
    if abs(_wrap180(ph[-1] + 180.0)) < 1e-6 and not (phases and phases[-1]["freq_hz"] >= f[-2]):
        phases.append({"freq_hz": float(f[-1]), "gain_db": float(mag[-1]),
                       "gain_margin_db": float(-mag[-1])})
    pm = min((g["phase_margin_deg"] for g in gains), default=math.inf)
    gm = min((p["gain_margin_db"] for p in phases), key=abs, default=math.inf)
    return {"gain_margin_db": gm, "phase_margin_deg": pm,
            "crossover_hz": gains[0]["freq_hz"] if gains else None,
            "gain_crossovers": gains, "phase_crossovers": phases}


def bandwidth_hz(freq_hz, T) -> float | None:
    """First frequency where |T| falls 3 dB below its low-frequency value.

    Parameters
    ----------
    freq_hz : array_like
        The frequencies of the samples of ``T``, Hz, increasing from a low one.
    T : np.ndarray
        The closed loop's samples, complex, one per frequency.
    """
    f = np.asarray(freq_hz, float)
    mag = 20.0 * np.log10(np.abs(T))
    rel = mag - mag[0] + 3.0
    below = np.flatnonzero(rel < 0.0)
    if below.size == 0:
        return None
    k = below[0] - 1
    return _interp_log(f, rel, k)[1]


def frequency_grid(period_s: float, f_min_hz: float = 0.01, points: int = 6000) -> np.ndarray:
    """Log grid up to the Nyquist frequency 1 / (2T), included: there L(z = -1) is real, and
    a negative value is a phase crossover (``margins``).

    Parameters
    ----------
    period_s : float
        The control period T, s.
    f_min_hz : float
        The grid's lowest frequency, Hz.
    points : int
        The number of frequencies.
    """
    return np.logspace(math.log10(f_min_hz), math.log10(0.5 / period_s), points)


def oscillatory_modes(loop: SampledDataLoop) -> list[dict]:
    """Complex closed-loop poles as s = ln(z) / T, least damped first.

    Parameters
    ----------
    loop : SampledDataLoop
        The sampled-data loop.
    """
    modes = []
    for z in loop.closed_loop_poles():
        if z.imag > 1e-9 and abs(z) > 0.0:
            s = np.log(complex(z)) / loop.period_s
            modes.append({"freq_hz": float(abs(s) / (2 * math.pi)),
                          "damping": float(-s.real / abs(s)), "z_magnitude": float(abs(z))})
    return sorted(modes, key=lambda m: m["damping"])


def disk_margin(L) -> float:
    """Balanced (skew 0) disk margin on the samples of L: alpha = 1 / max |S - 1/2|, S = 1 /
    (1 + L) (Seiler, Packard & Gahinet, "An introduction to disk margins", IEEE Control
    Systems 40(5), 2020). The loop tolerates any simultaneous gain and phase change in the
    disk it defines, e.g. gains in [(2 - alpha) / (2 + alpha), (2 + alpha) / (2 - alpha)] or
    phases within +-2 atan(alpha / 2).

    Parameters
    ----------
    L : array_like
        The open loop's samples, complex.
    """
    return float(1.0 / np.max(np.abs(1.0 / (1.0 + np.asarray(L)) - 0.5)))


def loop_metrics(loop: SampledDataLoop, freq_hz=None) -> dict:
    """Margins, disk margin, crossover, closed-loop bandwidth, sensitivity peak and closed-loop
    poles. For an unstable closed loop the margins are reported negative (gain and phase
    margin by their magnitude, disk margin 0): how far it is from stability at its nearest
    crossing, not a margin it has.

    Parameters
    ----------
    loop : SampledDataLoop
        The sampled-data loop.
    freq_hz : array_like or None
        The frequencies, Hz, increasing; None for :func:`frequency_grid` of the loop's period.
    """
    f = frequency_grid(loop.period_s) if freq_hz is None else np.asarray(freq_hz, float)
    L, T = loop.L(f), loop.T(f)
    S = 1.0 / (1.0 + L)
    m = margins(f, L)
    stable = loop.is_stable()
    if not stable:
        m["gain_margin_db"] = -abs(m["gain_margin_db"])
        m["phase_margin_deg"] = -abs(m["phase_margin_deg"])
    k = int(np.argmax(np.abs(S)))
    m.update(disk_margin=disk_margin(L) if stable else 0.0,
             bandwidth_hz=bandwidth_hz(f, T), sensitivity_peak_db=float(20 * np.log10(abs(S[k]))),
             sensitivity_peak_hz=float(f[k]), closed_loop_peak_db=float(
                 20 * np.log10(np.max(np.abs(T)) / abs(T[0]))),
             closed_loop_stable=stable,
             max_closed_loop_pole_magnitude=float(np.max(np.abs(loop.closed_loop_poles()))),
             least_damped_closed_loop_modes=oscillatory_modes(loop)[:3])
    return m
