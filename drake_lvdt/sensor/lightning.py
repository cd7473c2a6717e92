"""RTCA DO-160G Section 22 pin injection: waveforms 3 and 4, generator, and the nonlinear filter.

Waveforms (Section 22, from SAE ARP5412; Fig. 2.20 of the dissertation):

* **Waveform 3**, damped sine at 1 MHz or 10 MHz: ``v(t) = V k e^(-a t) sin(2 pi f t)``. The
  standard bounds the damping by the 5th peak, 25 % to 75 % of the largest; the middle, 50 %,
  is used (the 5th extremum comes two periods after the 1st: ``a = f ln 2 / 2``, parameter
  ``wf3_fifth_peak_ratio``). ``k`` normalises the largest peak to V.
* **Waveform 4**, double exponential 6.4 us / 69 us: ``v(t) = V k (e^(-a t) - e^(-b t))`` with
  the peak at T1 = 6.4 us and the tail through 50 % at T2 = 69 us, solved for a and b
  (a = 11 354 /s, b = 647 265 /s: ARP5412's constants for the 6.4/69 shape).

Pin-injection levels (DO-160G Table 22-2, waveform set A; V_oc / I_sc, the generator
impedance is their ratio: 25 ohm for WF3, 5 ohm for WF4)::

    level      1        2        3        4         5
    WF3    100/4    250/10   600/24   1500/60   3200/128
    WF4    50/10    125/25   300/60   750/150   1600/320

The dissertation tests waveforms 3 and 4 at level 3 (Section 2.2).

Circuits. The generator (``v_oc(t)`` behind ``R_gen = V_oc / I_sc``) is applied between a
channel's pin (the filter input, where the LVDT secondary lands) and ground:

* :func:`simulate_filter_injection` is the test circuit of Fig. 2.22: generator -> complete
  filter -> range-converter input, one channel, no LVDT: the counterparts of Figs. 2.23/2.24.
* :func:`make_injection_circuit` is the whole front end with the generator on one pin: the
  LVDT's coupled coils (x frozen, with its dM/dt term), both channels' nonlinear filters, the
  optional bias network and the range-converter load. The frame front end integrates it over
  the injection window of a closed-loop run (see ``FrameFrontEnd``), then returns to its exact
  linear propagation. The generator is connected from the injection instant until its waveform
  has decayed to 1e-3 of its peak, then disconnected; the window continues ``settle_s``
  (default 1 ms) longer, because the transient also charges the LVDT coil, whose energy comes
  back through the clamps for a few hundred microseconds.

Both are Drake ``SymbolicVectorSystem``s integrated by Drake's ``radau3`` (L-stable implicit
Runge-Kutta, error controlled): the varistor and TVS make the circuit very stiff when they
conduct, and WF3 at 10 MHz needs nanosecond steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np
import pydrake.symbolic as sym
from pydrake.symbolic import Variable
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.primitives import SymbolicVectorSystem

from drake_lvdt.sensor.complete_filter import CompleteFilterParams
from drake_lvdt.sensor.lvdt import LvdtParams, current_derivatives
from drake_lvdt.sensor.range_converter import channel_loads
from drake_lvdt.validation import (ParameterError, check_choice, check_int_at_least,
                                   check_nonnegative, check_positive, check_range)

WAVEFORMS = ("wf3_1mhz", "wf3_10mhz", "wf4")
#: DO-160G Table 22-2, pin injection (waveform set A): level -> (V_oc [V], I_sc [A]).
PIN_LEVELS = {
    "wf3": {1: (100.0, 4.0), 2: (250.0, 10.0), 3: (600.0, 24.0), 4: (1500.0, 60.0),
            5: (3200.0, 128.0)},
    "wf4": {1: (50.0, 10.0), 2: (125.0, 25.0), 3: (300.0, 60.0), 4: (750.0, 150.0),
            5: (1600.0, 320.0)},
}
WF4_T1_S, WF4_T2_S = 6.4e-6, 69e-6
_trapezoid = getattr(np, "trapezoid", None) or np.trapz  # numpy < 2 has only trapz


@lru_cache(maxsize=8)
def wf4_constants(t1_s: float = WF4_T1_S, t2_s: float = WF4_T2_S) -> tuple[float, float, float]:
    """(a, b, k) of ``k (e^-at - e^-bt)``: peak 1 at t1, 0.5 at t2 on the tail.

    Parameters
    ----------
    t1_s : float
        Time of the peak, s (DO-160 waveform 4: 6.4 us).
    t2_s : float
        Time the tail falls to half the peak, s (DO-160 waveform 4: 69 us), > ``t1_s``.
    """
    from scipy.optimize import brentq

    def peak_time(a, b):
        return math.log(b / a) / (b - a)

    def shape(t, a, b):
        return math.exp(-a * t) - math.exp(-b * t)

    def b_for(a):  # the b that puts the peak at t1 for this a
        return brentq(lambda b: peak_time(a, b) - t1_s, a * 1.0001, 1e3 / t1_s)

    def miss(a):
        b = b_for(a)
        tp = peak_time(a, b)
        return shape(t2_s, a, b) / shape(tp, a, b) - 0.5

    a = brentq(miss, 0.1 / t2_s, 0.99 / t1_s * math.log(2))
    b = b_for(a)
    return a, b, 1.0 / shape(peak_time(a, b), a, b)


@dataclass(frozen=True)
class InjectionParams:
    """One pin injection: ``waveform`` in :data:`WAVEFORMS`, DO-160 ``level`` 1..5, on the pin of
    ``channel`` "a" or "b", at ``time_s``. ``settle_s``: how long the nonlinear integration
    continues after the generator is disconnected.

    Parameters
    ----------
    waveform : str
        The waveform: "wf3_1mhz", "wf3_10mhz" or "wf4" (:data:`WAVEFORMS`).
    level : int
        DO-160G pin-injection level, 1..5 (Table 22-2).
    channel : str
        The channel whose pin is injected: "a" or "b".
    time_s : float
        Injection instant, s (simulation time).
    wf3_fifth_peak_ratio : float
        Waveform 3's 5th peak over its largest, 0.25..0.75 (sets its damping).
    settle_s : float
        How long the nonlinear integration continues after the generator is disconnected, s.
    """

    waveform: str = "wf3_1mhz"
    level: int = 3
    channel: str = "a"
    time_s: float = 0.5
    wf3_fifth_peak_ratio: float = 0.5
    settle_s: float = 1e-3

    def __post_init__(self):
        check_choice("injection waveform", self.waveform, WAVEFORMS)
        check_int_at_least("injection level", self.level, 1)
        check_range("injection level", self.level, 1, 5)
        check_choice("injection channel", self.channel, ("a", "b"))
        check_nonnegative("injection time_s", self.time_s, "s")
        check_range("wf3_fifth_peak_ratio", self.wf3_fifth_peak_ratio, 0.25, 0.75)
        check_nonnegative("injection settle_s", self.settle_s, "s")

    @property
    def family(self) -> str:
        return "wf4" if self.waveform == "wf4" else "wf3"

    @property
    def open_circuit_v(self) -> float:
        return PIN_LEVELS[self.family][self.level][0]

    @property
    def short_circuit_a(self) -> float:
        return PIN_LEVELS[self.family][self.level][1]

    @property
    def source_resistance_ohm(self) -> float:
        """Generator impedance V_oc / I_sc (25 ohm for WF3, 5 ohm for WF4)."""
        return self.open_circuit_v / self.short_circuit_a

    @property
    def frequency_hz(self) -> float | None:
        return {"wf3_1mhz": 1e6, "wf3_10mhz": 10e6}.get(self.waveform)

    @property
    def wf3_damping_per_s(self) -> float:
        """a of WF3: the 5th extremum (two periods after the 1st) at the given ratio."""
        return -math.log(self.wf3_fifth_peak_ratio) * self.frequency_hz / 2.0

    def _wf3_norm(self) -> float:
        a, w = self.wf3_damping_per_s, 2 * math.pi * self.frequency_hz
        t = math.atan(w / a) / w  # first (largest) extremum
        return 1.0 / (math.exp(-a * t) * math.sin(w * t))

    @property
    def on_duration_s(self) -> float:
        """Time after which the waveform's envelope is below 1e-3 of its peak."""
        if self.family == "wf3":
            return math.log(1e3) / self.wf3_damping_per_s
        a, _, k = wf4_constants()
        return math.log(1e3 * k) / a

    @property
    def window_s(self) -> float:
        """Length of the nonlinear integration window from ``time_s``."""
        return self.on_duration_s + self.settle_s

    def voltage(self, tau):
        """Open-circuit voltage [V] at ``tau`` = time since the injection (numpy, 0 before).

        Parameters
        ----------
        tau : float or array_like
            Time since the injection, s.
        """
        tau = np.asarray(tau, dtype=float)
        v = self.open_circuit_v
        if self.family == "wf3":
            a, w = self.wf3_damping_per_s, 2 * math.pi * self.frequency_hz
            out = v * self._wf3_norm() * np.exp(-a * tau) * np.sin(w * tau)
        else:
            a, b, k = wf4_constants()
            out = v * k * (np.exp(-a * tau) - np.exp(-b * tau))
        return np.where(tau >= 0.0, out, 0.0)

    def symbolic_voltage(self, t):
        """Same as :meth:`voltage` for a pydrake.symbolic time ``t`` (absolute time).

        Parameters
        ----------
        t : pydrake.symbolic.Expression
            Absolute time, s.
        """
        tau = t - self.time_s
        v = self.open_circuit_v
        if self.family == "wf3":
            a, w = self.wf3_damping_per_s, 2 * math.pi * self.frequency_hz
            expr = v * self._wf3_norm() * sym.exp(-a * tau) * sym.sin(w * tau)
        else:
            a, b, k = wf4_constants()
            expr = v * k * (sym.exp(-a * tau) - sym.exp(-b * tau))
        return sym.if_then_else(tau >= 0.0, expr, 0.0)


@dataclass(frozen=True)
class BiasParams:
    """Open-wire bias network at each pin: ``resistance_ohm`` to ``supply_v``.

    With the LVDT connected the coil (150 ohm to ground) holds the pin at
    supply_v * 150 / (R + 150) = 22 mV; with the wire open the pin goes to ~13.7 V (with the
    range converter's 651-749 kohm to its 5 V reference), beyond the converter's input range:
    the ADC reads a clipped, recognisable out-of-band level instead of a floating input.

    Parameters
    ----------
    resistance_ohm : float
        Bias resistor from each pin to the supply, ohm.
    supply_v : float
        Bias supply voltage, V.
    """

    resistance_ohm: float = 100e3
    supply_v: float = 15.0

    def __post_init__(self):
        check_positive("bias resistance_ohm", self.resistance_ohm, "ohm")
        if not math.isfinite(self.supply_v):
            raise ParameterError("supply_v", self.supply_v, "is invalid: must be finite", "V")


# --------------------------------------------------------------------------------------------
# Fig. 2.22: generator -> filter -> converter input (one channel, no LVDT)

@dataclass
class InjectionRecord:
    """Waveforms of the Fig. 2.22 test circuit on a uniform time grid.

    Parameters
    ----------
    t : np.ndarray
        Sample times from the injection instant, s.
    generator_v : np.ndarray
        Generator's open-circuit voltage, V.
    pin_v : np.ndarray
        Voltage at the pin (the filter input), V.
    varistor_v : np.ndarray
        Voltage of the first (varistor) node, V.
    output_v : np.ndarray
        Filter output voltage (the range-converter input), V.
    converter_v : np.ndarray
        Range-converter output (the ADC input), within the rails, V.
    varistor_a : np.ndarray
        Varistor current, A.
    tvs_a : np.ndarray
        TVS current, A.
    wall_s : float
        Wall-clock time of the integration, s.
    """
    t: np.ndarray                 # [s], from the injection instant
    generator_v: np.ndarray       # open-circuit voltage
    pin_v: np.ndarray             # filter input
    varistor_v: np.ndarray        # first node
    output_v: np.ndarray          # filter output (range-converter input)
    converter_v: np.ndarray       # range-converter output (ADC input), within the rails
    varistor_a: np.ndarray
    tvs_a: np.ndarray
    wall_s: float

    def peaks(self) -> dict:
        """Largest absolute values (V, A), the output's extremes (V) and the energy absorbed
        by the varistor and the TVS (J)."""
        def absmax(y):
            return float(np.max(np.abs(y)))
        return dict(generator_v=absmax(self.generator_v), pin_v=absmax(self.pin_v),
                    varistor_v=absmax(self.varistor_v), output_v=absmax(self.output_v),
                    output_max_v=float(np.max(self.output_v)),
                    output_min_v=float(np.min(self.output_v)),
                    converter_max_v=float(np.max(self.converter_v)),
                    converter_min_v=float(np.min(self.converter_v)),
                    varistor_a=absmax(self.varistor_a), tvs_a=absmax(self.tvs_a),
                    varistor_energy_j=float(_trapezoid(np.abs(self.varistor_v * self.varistor_a),
                                                       self.t)),
                    tvs_energy_j=float(_trapezoid(np.abs(self.output_v * self.tvs_a), self.t)))


def _pin_voltage(i_out, v1, p: CompleteFilterParams, g_gen, v_gen, bias: BiasParams | None):
    """Pin node (algebraic): i_out + G_b (V_b - u) + G_g (v_g - u) - G_s (u - v1) = 0."""
    gs = 1.0 / p.network.series_ohm[0]
    num, den = i_out + g_gen * v_gen + gs * v1, g_gen + gs
    if bias is not None:
        gb = 1.0 / bias.resistance_ohm
        num, den = num + gb * bias.supply_v, den + gb
    return num / den


def make_filter_test_circuit(inj: InjectionParams, flt: CompleteFilterParams, load: tuple,
                             bias: BiasParams | None = None):
    """Fig. 2.22 as a SymbolicVectorSystem: states [v1, v2]; output [v_gen, pin, v1, v2,
    i_mov, i_tvs]. ``load`` = (g, i0) of the range converter's input. Time is the absolute
    time; the generator stays connected.

    Parameters
    ----------
    inj : InjectionParams
        The injection (its waveform and level; the generator stays connected).
    flt : CompleteFilterParams
        The complete filter.
    load : tuple of float
        (g, i0) of the range converter's input: conductance in S and current in A.
    bias : BiasParams | None
        The open-wire bias network at the pin, or None.
    """
    t = Variable("t")
    v1, v2 = Variable("v1"), Variable("v2")
    g, i0 = load
    vg = inj.symbolic_voltage(t)
    u = _pin_voltage(0.0, v1, flt, 1.0 / inj.source_resistance_ohm, vg, bias)
    net = flt.network
    dyn = net.derivatives([v1, v2], (u - v1) / net.series_ohm[0], g * v2 + i0)
    system = SymbolicVectorSystem(time=t, state=[v1, v2], dynamics=dyn,
                                  output=[vg, u, v1, v2, *net.clamp_currents([v1, v2])])
    system.set_name("do160_filter_test_circuit")
    return system


def _radau_simulator(system, accuracy: float, max_step_s: float):
    simulator = Simulator(system)
    ResetIntegratorFromFlags(simulator, "radau3", max_step_s)
    integrator = simulator.get_mutable_integrator()
    integrator.set_target_accuracy(accuracy)
    return simulator


def simulate_filter_injection(inj: InjectionParams = InjectionParams(time_s=0.0),
                              flt: CompleteFilterParams = CompleteFilterParams(),
                              converter=None, duration_s: float | None = None,
                              points: int = 4000, accuracy: float = 1e-6) -> InjectionRecord:
    """Run Fig. 2.22 from rest (the filter's DC operating point with the converter load) for
    ``duration_s`` (default: until the waveform has decayed, at least 20 us) and return the
    waveforms on a uniform grid of ``points`` samples (plus a finer start for WF3).

    Parameters
    ----------
    inj : InjectionParams
        The injection (its ``time_s`` is set to 0).
    flt : CompleteFilterParams
        The complete filter.
    converter : RangeConverterParams or None
        The range converter that loads the filter; None: the default one.
    duration_s : float | None
        Length of the run, s; None: until the waveform has decayed (at least 20 us).
    points : int
        Number of samples of the uniform output grid.
    accuracy : float
        Target accuracy of the radau3 integrator (relative).
    """
    import time as _time

    from drake_lvdt.sensor.range_converter import RangeConverterParams, transfer_coefficients

    converter = RangeConverterParams() if converter is None else converter
    m, b, g, i0 = transfer_coefficients(converter)
    inj = replace(inj, time_s=0.0)
    duration = max(inj.on_duration_s, 20e-6) if duration_s is None else duration_s
    check_positive("duration_s", duration, "s")
    system = make_filter_test_circuit(inj, flt, (g, i0))
    period = 1.0 / (inj.frequency_hz or 1e6)
    simulator = _radau_simulator(system, accuracy, period / 50.0)
    context = simulator.get_mutable_context()
    # DC operating point: v2 = v1 = -i0 / (g + G_gen-path) ~ the converter's reference pull
    g_path = 1.0 / (inj.source_resistance_ohm + flt.total_resistance_ohm)
    v_dc = -i0 / (g + g_path)
    context.SetContinuousState([v_dc, v_dc])
    context.SetTime(0.0)
    simulator.Initialize()
    times = np.linspace(0.0, duration, points)
    out = np.empty((6, points))
    start = _time.perf_counter()
    port = system.get_output_port(0)
    for j, tj in enumerate(times):
        if tj > context.get_time():
            simulator.AdvanceTo(float(tj))
        out[:, j] = port.Eval(context)
    wall = _time.perf_counter() - start
    rails = (converter.opamp.output_min_v, converter.opamp.output_max_v)
    return InjectionRecord(times, out[0], out[1], out[2], out[3],
                           np.clip(m * out[3] + b, *rails), out[4], out[5], wall)


# --------------------------------------------------------------------------------------------
# The whole front end with the generator on one pin (used inside the frame front end)

def make_injection_circuit(inj: InjectionParams, lvdt: LvdtParams, flt: CompleteFilterParams,
                           load: tuple, bias: BiasParams | None = None):
    """LVDT (coupled coils, eqs. 3.23-3.24) + two nonlinear filters (``flt.network``, clamps
    included) + converter load, with the generator on the pin of ``inj.channel`` during
    [time_s, time_s + on_duration_s).

    States [i_p, i_a, i_b, node 1 (a, b), node 2 (a, b)] (the frame front end's layout; for
    the complete filter v1 and v2); inputs [x, xdot, n_a, n_b] (frozen core position and
    velocity, series noise); outputs [output node (a, b), the clamps' currents per clamped
    node (a, b)] (for the complete filter v2, i_mov, i_tvs).

    Parameters
    ----------
    inj : InjectionParams
        The injection (its channel, waveform, level and instant).
    lvdt : LvdtParams
        The LVDT.
    flt : CompleteFilterParams
        The complete filter (any filter with clamps).
    load : tuple
        (g, i0) of the range converter's input (S, A), one for both channels or a pair (A, B).
    bias : BiasParams | None
        The open-wire bias network at each pin, or None.
    """
    t = Variable("t")
    i = [Variable("i_p"), Variable("i_a"), Variable("i_b")]
    net = flt.network
    v = [[Variable(f"v{j + 1}_{c}") for c in "ab"] for j in range(net.nodes)]
    x, xdot, na, nb = (Variable(n) for n in ("x", "xdot", "n_a", "n_b"))
    loads = channel_loads(load)
    k_inj = "ab".index(inj.channel)
    tau = t - inj.time_s
    on = sym.if_then_else(sym.logical_and(tau >= 0.0, tau < inj.on_duration_s), 1.0, 0.0)
    g_gen = on / inj.source_resistance_ohm
    vg = inj.symbolic_voltage(t)
    pins, dv, clamps = [], [], []
    for k in range(2):
        gg, vv = (g_gen, vg) if k == k_inj else (0.0, 0.0)
        nodes = [v[j][k] for j in range(net.nodes)]
        u = _pin_voltage(-i[1 + k], nodes[0], flt, gg, vv, bias)
        pins.append(u)
        g, i0 = loads[k]
        dv.append(net.derivatives(nodes, (u - nodes[0]) / net.series_ohm[0],
                                  g * nodes[-1] + i0))
        clamps.append(net.clamp_currents(nodes))
    v_exc = math.sqrt(2.0) * lvdt.excitation_rms_v * sym.sin(lvdt.omega_rad_s * t)
    didt = current_derivatives(i, [v_exc, pins[0] + na, pins[1] + nb], x, xdot, lvdt)
    # node-major, as the frame front end's state: node 1 (a, b), node 2 (a, b), ...
    states = i + [s for node in v for s in node]
    dynamics = didt + [dv[k][j] for j in range(net.nodes) for k in range(2)]
    output = v[-1] + [clamps[k][j] for j in range(len(clamps[0])) for k in range(2)]
    system = SymbolicVectorSystem(time=t, state=states, input=[x, xdot, na, nb],
                                  dynamics=dynamics, output=output)
    system.set_name("injection_circuit")
    return system


class InjectionWindow:
    """Integrates :func:`make_injection_circuit` sample by sample for the frame front end.

    ``run(t0, z0, x_of_sample, xdot, noise, count)``: from state z0 at time t0 (a sample
    instant), advance ``count`` sample periods; returns the filter-output voltages at the
    samples t0, t0 + h, ... (2, count), the state at t0 + count h and the largest clamp
    currents seen (for the hand-back check).

    Parameters
    ----------
    inj : InjectionParams
        The injection.
    lvdt : LvdtParams
        The LVDT.
    flt : CompleteFilterParams
        The filter (with its clamps).
    load : tuple
        (g, i0) of the range converter's input (S, A), one for both channels or a pair (A, B).
    bias : BiasParams | None
        The open-wire bias network at each pin, or None.
    sample_period_s : float
        ADC sample period, s: the step of the outputs.
    accuracy : float
        Target accuracy of the radau3 integrator (relative).
    """

    def __init__(self, inj: InjectionParams, lvdt: LvdtParams, flt: CompleteFilterParams,
                 load: tuple, bias: BiasParams | None, sample_period_s: float,
                 accuracy: float = 1e-6):
        self.inj = inj
        self.system = make_injection_circuit(inj, lvdt, flt, load, bias)
        # fine steps while the generator is on (1/40 of a WF3 period; 0.1 us for WF4, whose
        # rise time constant is 1.6 us), error control alone afterwards
        fine = 1.0 / (40.0 * inj.frequency_hz) if inj.frequency_hz else 1e-7
        self._fine_step = min(fine, sample_period_s)
        self._on_until = inj.time_s + inj.on_duration_s
        self.simulator = _radau_simulator(self.system, accuracy, self._fine_step)
        self.h = sample_period_s
        self.segments: list[tuple[float, float]] = []

    def run(self, t0: float, z0: np.ndarray, x: np.ndarray, xdot: float, noise: np.ndarray,
            count: int):
        """``x``: (count,) frozen core position per sample; ``noise``: (2, count * sub)
        series-noise voltages held over equal sub-intervals of each sample period. Records
        (t_end, largest clamp current at the segment's samples) in ``self.segments``.

        Parameters
        ----------
        t0 : float
            Start time, s (a sample instant).
        z0 : np.ndarray
            State at ``t0`` in the layout of :func:`make_injection_circuit`.
        x : np.ndarray
            Frozen normalised core position per sample, (count,).
        xdot : float
            Core velocity, normalised position per second (1/s).
        noise : np.ndarray
            Series-noise voltages, V, (2, count * sub): held over equal sub-intervals of each
            sample period.
        count : int
            Number of sample periods to advance.
        """
        context = self.simulator.get_mutable_context()
        context.SetTime(t0)
        context.SetContinuousState(z0)
        port = self.system.get_input_port(0)
        out_port = self.system.get_output_port(0)
        sub = noise.shape[1] // count
        if not np.any(noise):      # no noise: one input value per sample is exact
            noise, sub = np.zeros((2, count)), 1
        vout = np.empty((2, count))
        clamp = 0.0
        integrator = self.simulator.get_mutable_integrator()
        fine = None
        self.simulator.Initialize()
        y = out_port.Eval(context)
        for j in range(count):
            vout[:, j] = y[:2]
            want = t0 + j * self.h < self._on_until
            if want != fine:
                integrator.set_maximum_step_size(self._fine_step if want else self.h)
                fine = want
            for s in range(sub):
                port.FixValue(context, [x[j], xdot, noise[0, j * sub + s],
                                        noise[1, j * sub + s]])
                self.simulator.AdvanceTo(t0 + (j * sub + s + 1) * self.h / sub)
            y = out_port.Eval(context)
            clamp = max(clamp, float(np.max(np.abs(y[2:]))))
        if abs(t0 - self.inj.time_s) < self.h:
            self.segments = []
        self.segments.append((t0 + count * self.h, clamp))
        return vout, np.array(context.get_continuous_state_vector().CopyToVector()), clamp
