"""Frame-exact analog front end: the fast formulation of LVDT + noise + filter + converter.

The reference front end integrates the LVDT and filter as continuous Drake states and samples
them with a 1 MSPS discrete update: a million integrator steps per simulated second. But the
circuit is *linear* in its currents and voltages; only the core position x (which moves less
than 0.3 % of the stroke in a frame) makes it time-varying. So once per 2 ms frame this system
propagates the circuit exactly:

* the frame is cut into blocks (default 10 x 200 us) with x frozen at each block's midpoint,
  extrapolated from x and xdot at the frame start (the actuator's state);
* on each block the augmented system z = [i_p, i_a, i_b, vc_a, vc_b, sin wt, cos wt, 1] is LTI
  with the series noise as a zero-order-held input, so z[j+1] = Phi z[j] + Gamma n[j] with
  [Phi Gamma] from one matrix exponential: exact at every sample instant;
* the range converter (static, ``range_converter.transfer_coefficients`` + rails) and the mux
  with crosstalk give, per sample, what ``AdcPairSampler`` would hold.

Output ``frame_voltages`` has the sampler's layout, so the same ``AdcFrameConverter`` and
``Demodulator`` follow. It equals the reference up to the frozen-x approximation and the
reference's integration error; ``tests/test_frame_front_end.py`` checks the two against each
other. The state carried from frame to frame is the circuit's, so start-up transients and the
dM/dt terms (through xdot) are kept.

Extensions (issue 6), all off by default, the dissertation's circuit keeping its original
matrices bit for bit:

* the complete filter of Fig. 2.21 (``complete_filter.CompleteFilterParams``): two nodes per
  channel, z = [i_p, i_a, i_b, v1_a, v1_b, v2_a, v2_b, sin, cos, 1]; linear, because its
  varistor and TVS conduct ~1e-10 A at signal level (:func:`circuit_matrices`);
* wiring faults per 200 us block (:class:`FaultParams`): short to ground, open (the coil's
  current forced to zero, its row removed from L(x)), intermittent, on a channel or on the
  excitation; and the open-wire bias network (``lightning.BiasParams``) at the pins;
* a DO-160 pin injection (``lightning.InjectionParams``): its window is integrated with the
  nonlinear varistor and TVS (``lightning.InjectionWindow``) and handed back to the exact
  linear propagation once the clamps are off again (their currents at the hand-back are the
  signal-level ~1e-10 A, checked in ``tests/test_lightning.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_lvdt.adc.controller import AdcSchedule
from drake_lvdt.adc.converter import AdcParams
from drake_lvdt.adc.sampler import mux_weights
from drake_lvdt.sensor.lvdt import LvdtParams, inductance_matrix, inductance_slope
from drake_lvdt.sensor.noise import NoiseParams, noise_frame
from drake_lvdt.sensor.range_converter import RangeConverterParams, transfer_coefficients
from drake_lvdt.sensor.complete_filter import CompleteFilterParams
from drake_lvdt.sensor.lightning import BiasParams, InjectionParams, InjectionWindow
from drake_lvdt.sensor.transient_filter import TransientFilterParams
from drake_lvdt.validation import check_choice, check_int_at_least, check_nonnegative, \
    check_positive


FAULT_KINDS = ("short_to_ground", "open", "intermittent")
FAULT_CHANNELS = ("a", "b", "excitation")


@dataclass(frozen=True)
class FaultParams:
    """A wiring fault from ``time_s`` on (Appendix A and Section 5.1).

    ``kind``:

    * ``"short_to_ground"``: a channel's signal wire at the interface (LVDT + terminal = filter
      input) tied to ground: the secondary is shorted and the filter input sees 0 V (Appendix
      A). On ``channel="excitation"`` the primary drive is shorted: the primary sees 0 V.
    * ``"open"``: the wire is broken: the coil's current is forced to zero (an ideal open:
      the coil's current is set to 0 at the fault). A channel's filter input is then driven
      only by the bias network (``BiasParams``), if the interface has one, and the range
      converter's input network; ``"excitation"``: the primary is open.
    * ``"intermittent"``: an open that comes and goes: open during the first ``duty`` of
      every ``period_s`` from ``time_s``, connected otherwise.

    Faults take effect at the first 200 us block starting at or after the event (the frame
    front end's block resolution); an intermittent contact is sampled at each block start."""

    kind: str = "short_to_ground"
    channel: str = "a"
    time_s: float = 0.75
    period_s: float = 0.01
    duty: float = 0.5

    def __post_init__(self):
        check_choice("fault kind", self.kind, FAULT_KINDS)
        check_choice("fault channel", self.channel, FAULT_CHANNELS)
        check_nonnegative("fault time_s", self.time_s, "s")
        check_positive("fault period_s", self.period_s, "s")
        if not (isinstance(self.duty, (int, float)) and 0.0 < self.duty < 1.0):
            raise ValueError(f"fault duty = {self.duty!r} is invalid: must be in (0, 1)")

    def state_at(self, t: float) -> str:
        """``"ok"``, ``"short"`` or ``"open"`` for the faulted wire at time t."""
        if t < self.time_s - 1e-12:
            return "ok"
        if self.kind == "short_to_ground":
            return "short"
        if self.kind == "open":
            return "open"
        phase = ((t - self.time_s + 1e-12) % self.period_s) / self.period_s
        return "open" if phase < self.duty else "ok"


def augmented_matrices(x: float, xdot: float, lvdt: LvdtParams, flt: TransientFilterParams,
                       converter: RangeConverterParams, shorted: tuple = (),
                       load: tuple | None = None):
    """Continuous (A, B) of the loaded circuit at frozen x, for z above and input noise n.

    ``shorted`` lists channels (0 = A, 1 = B) whose filter input is grounded; ``load`` is the
    converter's (g, i0), computed from ``converter`` when not given."""
    g, i0 = transfer_coefficients(converter)[2:] if load is None else load
    linv = np.linalg.inv(inductance_matrix(x, lvdt))
    r = np.diag(lvdt.resistances_ohm + np.array([0.0, flt.resistance_ohm, flt.resistance_ohm]))
    r = r + xdot * inductance_slope(lvdt)  # the dM/dt terms (eq. 3.21)
    a = np.zeros((8, 8))
    b = np.zeros((8, 2))
    # L di/dt = [V sin, vc_a + n_a, vc_b + n_b] - R i      (eqs. 3.23-3.24, filter load)
    drive = np.zeros((3, 8))
    drive[0, 5] = np.sqrt(2.0) * lvdt.excitation_rms_v
    drive[1, 3] = drive[2, 4] = 1.0
    a[:3, :] = linv @ drive
    a[:3, :3] -= linv @ r
    b[:3, :] = linv[:, 1:]
    # C dvc/dt = -i_sec - (g vc + i0)   (the converter input draws g vc + i0)
    c = flt.capacitance_f
    a[3, 1] = a[4, 2] = -1.0 / c
    a[3, 3] = a[4, 4] = -g / c
    a[3, 7] = a[4, 7] = -i0 / c
    w = lvdt.omega_rad_s
    a[5, 6], a[6, 5] = w, -w
    for k in shorted:  # secondary shorted (v = 0, no R_f), filter input at 0 V, noise bypassed
        a[:3, :] = a[:3, :] - np.outer(linv[:, 1 + k], drive[1 + k])
        a[:3, :3] = a[:3, :3] + np.outer(linv[:, 1 + k], np.eye(3)[1 + k]) * flt.resistance_ohm
        b[:3, k] = 0.0
        a[3 + k, 1 + k] = 0.0
        a[3 + k, 3 + k] = -(1.0 / flt.resistance_ohm + g) / c
    return a, b


def state_layout(flt) -> tuple[int, tuple[int, int]]:
    """(circuit state size, indices of the two filter-output voltages) for a filter.

    Simplified filter: z = [i_p, i_a, i_b, vc_a, vc_b]; complete filter:
    z = [i_p, i_a, i_b, v1_a, v1_b, v2_a, v2_b] (v1: varistor node, v2: output node)."""
    if isinstance(flt, CompleteFilterParams):
        return 7, (5, 6)
    if isinstance(flt, TransientFilterParams):
        return 5, (3, 4)
    raise TypeError(f"transient filter must be TransientFilterParams or CompleteFilterParams, "
                    f"got {type(flt).__name__}")


def circuit_matrices(x: float, xdot: float, lvdt: LvdtParams, flt, load: tuple,
                     wiring: tuple = ("ok", "ok", "ok"), bias: BiasParams | None = None):
    """Continuous (A, B) of the linear circuit at frozen x, for z = [circuit state, sin wt,
    cos wt, 1] and the series noise n (2), for either filter, any wiring and a bias network.

    ``wiring`` = (primary, channel A, channel B), each ``"ok"``, ``"short"`` or ``"open"``.
    The varistor and TVS of the complete filter are their capacitances (they conduct ~1e-10 A
    at signal level). Nodal formulation per channel: the pin (filter input) u is algebraic;
    by KCL,  i_out + G_b (V_b - u) - G_1 (u - v_first) = 0  (i_out = -i_coil: the current the
    LVDT delivers; 0 when open); a short forces u = 0 and the coil's terminal to 0; the coil's
    terminal voltage is u + n (the noise source in series). With the simplified filter, no
    bias and ``"ok"``/``"short"`` wiring this is exactly :func:`augmented_matrices`."""
    g, i0 = load
    nc, _ = state_layout(flt)
    n = nc + 3
    sin_i, cos_i, one = nc, nc + 1, nc + 2
    complete = isinstance(flt, CompleteFilterParams)
    e = np.eye(n)
    a = np.zeros((n, n))
    b = np.zeros((n, 2))
    g1 = 1.0 / (flt.series_resistance_ohm if complete else flt.resistance_ohm)
    gb = 0.0 if bias is None else 1.0 / bias.resistance_ohm
    vb = 0.0 if bias is None else bias.supply_v
    drive = np.zeros((3, n))        # coil terminal voltages (state part)
    drive_n = np.zeros((3, 2))      # ... noise part
    if wiring[0] == "ok":
        drive[0, sin_i] = np.sqrt(2.0) * lvdt.excitation_rms_v
    for k in range(2):
        coil, first = 1 + k, 3 + k
        state = wiring[1 + k]
        if state == "short":
            u = np.zeros(n)
        else:
            u = g1 * e[first] + gb * vb * e[one]
            if state == "ok":
                u = u - e[coil]
            u = u / (g1 + gb)
        if state == "ok":
            drive[coil] = u
            drive_n[coil, k] = 1.0
        i1 = g1 * (u - e[first])    # current into the first filter node
        if complete:
            out = 5 + k
            glp = 1.0 / flt.lowpass_resistance_ohm
            a[first] = (i1 - glp * (e[first] - e[out])) / flt.node1_capacitance_f
            a[out] = (glp * (e[first] - e[out]) - g * e[out] - i0 * e[one]) \
                / flt.output_capacitance_f
        else:
            a[first] = (i1 - g * e[first] - i0 * e[one]) / flt.capacitance_f
    active = [c for c in range(3) if wiring[c] != "open"]
    if active:
        idx = np.array(active)
        linv = np.linalg.inv(inductance_matrix(x, lvdt)[np.ix_(idx, idx)])
        r = (np.diag(lvdt.resistances_ohm) + xdot * inductance_slope(lvdt))[np.ix_(idx, idx)]
        a[idx] = linv @ drive[idx]
        a[np.ix_(idx, idx)] -= linv @ r
        b[idx] = linv @ drive_n[idx]
    w = lvdt.omega_rad_s
    a[sin_i, cos_i], a[cos_i, sin_i] = w, -w
    return a, b


def expm(m: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring with a 12th-order Taylor series.

    For the 10 x 10 blocks here it is accurate to ~1e-14 and ~50x faster than
    ``scipy.linalg.expm`` on this machine's BLAS (which pays a large per-call overhead)."""
    norm = np.linalg.norm(m, 1)
    squarings = max(0, int(np.ceil(np.log2(norm / 0.5)))) if norm > 0.5 else 0
    b = m / 2.0**squarings
    result = term = np.eye(m.shape[0])
    for k in range(1, 13):
        term = term @ b / k
        result = result + term
    for _ in range(squarings):
        result = result @ result
    return result


def discretize(a: np.ndarray, b: np.ndarray, h: float):
    """Exact zero-order-hold discretisation via one matrix exponential."""
    n, m = b.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = a, b
    e = expm(block * h)
    return e[:n, :n], e[:n, n:]


def _matrix_powers(phi: np.ndarray, count: int) -> np.ndarray:
    """[I, Phi, Phi^2, ..., Phi^count] (count + 1, n, n) by doubling: log2(count) products."""
    powers = np.eye(phi.shape[0])[None]
    square = phi
    while powers.shape[0] < count + 1:
        powers = np.concatenate([powers, powers @ square])
        square = square @ square
    return powers[:count + 1]


def _propagate_block(phi: np.ndarray, z0: np.ndarray, m: int, forced=None,
                     rows: tuple = (3, 4)):
    """z[j+1] = Phi z[j] + forced[j] for j < M = ``m``, vectorised (``forced`` (M, n), or None
    for no noise).

    Returns the filter-output voltages (state ``rows``) at the M sample instants (2, M)
    (z[0] .. z[M-1]) and z[M]. The forced part is a convolution with the impulse response
    Phi^m, done by FFT."""
    if m == 0:
        return np.empty((2, 0)), z0
    powers = _matrix_powers(phi, m)                      # (M + 1, n, n)
    out = powers[:m][:, list(rows), :]                   # rows of the output voltages
    if forced is None:  # no noise: the free response alone
        return (out @ z0).T, powers[m] @ z0
    # vc[j] = C Phi^j z0 + sum_{l < j} C Phi^(j-1-l) forced[l]; the sum by FFT convolution
    size = 2 * m
    h = np.fft.rfft(out, size, axis=0)                   # (k, 2, n)
    f = np.fft.rfft(forced, size, axis=0)                # (k, n)
    conv = np.fft.irfft(np.einsum("kab,kb->ka", h, f), size, axis=0)
    vc = out @ z0
    vc[1:] += conv[:m - 1]
    z_end = powers[m] @ z0 + np.einsum("lab,lb->a", powers[m - 1::-1], forced)
    return vc.T, z_end


class FrameFrontEnd(LeafSystem):
    """Inputs ``core_position`` [-1..1] and ``core_velocity`` [1/s]; outputs
    ``frame_voltages`` [V, 2 x N] (as ``AdcPairSampler``), ``circuit_state`` and
    ``filter_output_frame`` [V, 2 x N] (the filter-output voltages of the frame computed at the
    last update, i.e. of [t_k, t_k + T) after the event at t_k).

    Options beyond the dissertation's circuit (all off by default):

    * ``flt`` may be a :class:`~drake_lvdt.sensor.complete_filter.CompleteFilterParams`
      (Fig. 2.21; its varistor and TVS as capacitances: the circuit stays linear);
    * ``fault``: any :class:`FaultParams` (short, open, intermittent; channel or excitation);
    * ``bias``: the open-wire bias network at both pins;
    * ``injection``: a DO-160 pin injection (complete filter only). Over the injection window
      ``[time_s, time_s + window_s)`` the circuit is integrated with the nonlinear varistor and
      TVS by ``lightning.InjectionWindow`` (Drake radau3, from the exact circuit state at the
      sample instant at or before ``time_s``, x frozen per block as elsewhere, the same
      series noise); the linear propagation resumes from the window's final state.
    """

    def __init__(self, lvdt: LvdtParams = LvdtParams(),
                 flt: TransientFilterParams = TransientFilterParams(),
                 converter: RangeConverterParams = RangeConverterParams(),
                 noise: NoiseParams = NoiseParams(), schedule: AdcSchedule = AdcSchedule(),
                 adc: tuple[AdcParams, AdcParams] = (AdcParams(), AdcParams()),
                 dummy_channel_v: float = 0.0, blocks_per_frame: int = 10,
                 fault: FaultParams | None = None, bias: BiasParams | None = None,
                 injection: InjectionParams | None = None):
        super().__init__()
        self.fault, self.bias, self.injection = fault, bias, injection
        check_int_at_least("blocks_per_frame", blocks_per_frame, 1)
        self.lvdt, self.flt, self.converter, self.noise = lvdt, flt, converter, noise
        self._nc, self._out_rows = state_layout(flt)
        if fault is not None and not isinstance(fault, FaultParams):
            raise TypeError(f"fault must be a FaultParams, got {type(fault).__name__}")
        if injection is not None:
            if not isinstance(flt, CompleteFilterParams):
                raise ValueError("injection needs the complete filter (varistor and TVS): "
                                 "pass flt=CompleteFilterParams()")
            if fault is not None:
                raise ValueError("give either a wiring fault or an injection, not both")
        # The dissertation's circuit (simplified filter, no bias, no open wire) keeps the
        # original matrices bit for bit.
        self._legacy = (isinstance(flt, TransientFilterParams) and bias is None and (
            fault is None or (fault.kind == "short_to_ground" and fault.channel in "ab")))
        self.schedule = schedule
        n = schedule.samples_per_frame
        if n % blocks_per_frame:
            raise ValueError(f"blocks_per_frame = {blocks_per_frame} must divide the "
                             f"{n} samples of a frame")
        self._n, self._blocks = n, blocks_per_frame
        self._h = schedule.sample_period_s
        k = self._h / noise.update_period_s
        if k < 1 - 1e-9 or abs(k - round(k)) > 1e-6:
            raise ValueError(f"noise update_period_s = {noise.update_period_s} s must divide the "
                             f"sample period {self._h} s a whole number of times")
        self._noise_sub = int(round(k))
        m, b, g, i0 = transfer_coefficients(converter)
        self._m, self._b, self._load = m, b, (g, i0)
        self._rails = (converter.opamp.output_min_v, converter.opamp.output_max_v)
        self._w0, self._dummy = mux_weights(schedule, adc, dummy_channel_v)
        self._window = None
        if injection is not None:
            self._window = InjectionWindow(injection, lvdt, flt, self._load, bias, self._h)
            # from the sample instant at or before the injection (the window must contain
            # the waveform's start: WF3 at 10 MHz has ten periods per sample)
            g0 = int(np.floor(injection.time_s / self._h + 1e-9))
            self._inj_samples = (g0, int(np.ceil((injection.time_s + injection.window_s)
                                                 / self._h - 1e-9)))
        self._x = self.DeclareVectorInputPort("core_position", 1)
        self._xdot = self.DeclareVectorInputPort("core_velocity", 1)
        self._circuit = self.DeclareDiscreteState(self._nc)
        self._frame = self.DeclareDiscreteState(2 * n)
        self._filter_out = self.DeclareDiscreteState(2 * n)
        self.DeclarePeriodicDiscreteUpdateEvent(schedule.frame_period_s, 0.0, self._update)
        self.DeclareStateOutputPort("frame_voltages", self._frame)
        self.DeclareStateOutputPort("circuit_state", self._circuit)
        self.DeclareStateOutputPort("filter_output_frame", self._filter_out)

    def wiring_at(self, t: float) -> tuple:
        """(primary, channel A, channel B) wiring states at time t."""
        wiring = ["ok", "ok", "ok"]
        if self.fault is not None:
            k = ("excitation", "a", "b").index(self.fault.channel)
            wiring[k] = self.fault.state_at(t)
        return tuple(wiring)

    def matrices(self, x: float, xdot: float, wiring: tuple):
        """(A, B) of the circuit on one block."""
        if self._legacy:
            shorted = tuple(k for k in range(2) if wiring[1 + k] == "short")
            return augmented_matrices(x, xdot, self.lvdt, self.flt, self.converter, shorted,
                                      self._load)
        return circuit_matrices(x, xdot, self.lvdt, self.flt, self._load, wiring, self.bias)

    def propagate(self, t0: float, z0: np.ndarray, x0: float, xdot: float, frame_index: int):
        """Filter-output voltages (2, N) at the frame's samples and the state at its end."""
        w = self.lvdt.omega_rad_s
        nc = self._nc
        z = np.concatenate([z0, [np.sin(w * t0), np.cos(w * t0), 1.0]])
        sub = self._noise_sub
        noisy = self.noise.rms_v > 0.0
        # noise[:, j*sub + m] is held over the m-th sub-interval of sample interval j
        raw = noise_frame(self.noise, frame_index, self._n * sub) if noisy else None
        if noisy:
            noise = raw.reshape(2, self._n, sub).transpose(1, 2, 0).reshape(self._n, 2 * sub).T
        vc = np.empty((2, self._n))
        per_block = self._n // self._blocks
        g_frame = int(round(t0 / self._h))  # global index of the frame's first sample
        rows = self._out_rows
        for blk in range(self._blocks):
            x = x0 + xdot * (blk + 0.5) * per_block * self._h
            xc = min(max(x, -1.0), 1.0)
            wiring = self.wiring_at(t0 + blk * per_block * self._h)
            for c in range(3):
                if wiring[c] == "open":
                    z[c] = 0.0  # an ideal open: the coil's current stops
            a, b = self.matrices(xc, xdot, wiring)
            # Over one sample: Phi = Phi_p^sub and the m-th noise sub-interval enters through
            # Phi_p^(sub-1-m) Gamma_p (p = the noise update period).
            phi_p, gamma_p = discretize(a, b, self._h / sub)
            powers = _matrix_powers(phi_p, sub)       # by doubling: 80 sub-steps at 125 kSPS
            phi = powers[sub]
            j0 = blk * per_block
            forced = (np.hstack(list(powers[sub - 1::-1] @ gamma_p)) @ noise[:, j0:j0 + per_block]
                      if noisy else None)
            for lo, hi, nonlinear in self._segments(g_frame + j0, per_block):
                if nonlinear:
                    t_lo = t0 + (j0 + lo) * self._h
                    vout, z_nl, _ = self._window.run(
                        t_lo, z[:nc], np.full(hi - lo, xc), xdot,
                        raw[:, (j0 + lo) * sub:(j0 + hi) * sub] if noisy
                        else np.zeros((2, (hi - lo) * sub)), hi - lo)
                    vc[:, j0 + lo:j0 + hi] = vout
                    t_hi = t0 + (j0 + hi) * self._h
                    z = np.concatenate([z_nl, [np.sin(w * t_hi), np.cos(w * t_hi), 1.0]])
                else:
                    vc[:, j0 + lo:j0 + hi], z = _propagate_block(
                        phi, z, hi - lo, None if forced is None else forced[:, lo:hi].T, rows)
        return vc, z[:nc]

    def _segments(self, g_block: int, count: int):
        """[(lo, hi, nonlinear)] covering samples 0..count of a block starting at global
        sample g_block: the injection window's samples are nonlinear."""
        if self._window is None:
            return [(0, count, False)]
        a, b = self._inj_samples
        lo, hi = max(a - g_block, 0), min(b - g_block, count)
        if lo >= hi:
            return [(0, count, False)]
        out = [(0, lo, False)] if lo > 0 else []
        out.append((lo, hi, True))
        if hi < count:
            out.append((hi, count, False))
        return out

    def _update(self, context, discrete_state):
        t = context.get_time()
        k = int(round(t / self.schedule.frame_period_s))
        z0 = context.get_discrete_state(self._circuit).get_value()
        vc, z_end = self.propagate(t, z0, self._x.Eval(context)[0], self._xdot.Eval(context)[0],
                                   k)
        v_out = np.clip(self._m * vc + self._b, *self._rails)
        held = self._w0 * v_out + self._dummy
        discrete_state.get_mutable_vector(self._circuit).SetFromVector(z_end)
        discrete_state.get_mutable_vector(self._frame).SetFromVector(held.reshape(-1))
        discrete_state.get_mutable_vector(self._filter_out).SetFromVector(vc.reshape(-1))
