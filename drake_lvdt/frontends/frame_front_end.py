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
  [Phi Gamma] from one matrix exponential: exact at every sample instant. These
  transitions depend only on the block's x and xdot, so ``block_table.BlockTable``
  computes them exactly at grid nodes (once each) and interpolates them (cubic in x,
  quadratic in xdot; ~1e-9 V on the outputs, bound and test in that module). Each block's
  noise response is a parallel scan, a product per power of two (``numerics.lti``); with
  the hand-over from block to block and the samples of each block by doubling (Phi^j z0)
  it is one compiled call per frame (``_frame_blocks``);
* the range converter (static, ``range_converter.transfer_coefficients`` + rails) and the mux
  with crosstalk give, per sample, what ``AdcPairSampler`` would hold.

Output ``frame_voltages`` has the sampler's layout, so the same ``AdcFrameConverter`` and
``Demodulator`` follow. It equals the reference up to the frozen-x approximation and the
reference's integration error; ``tests/test_frame_front_end.py`` checks the two against each
other. The state carried from frame to frame is the circuit's, so start-up transients and the
dM/dt terms (through xdot) are kept.

Extensions, all off by default:

* any filter of ``TRANSIENT_FILTERS`` by its linear ladder, e.g. the complete filter of
  Fig. 2.21: two nodes per channel, z = [i_p, i_a, i_b, v1_a, v1_b, v2_a, v2_b, sin, cos, 1];
  linear, because its varistor and TVS conduct ~1e-10 A at signal level
  (:func:`circuit_matrices`);
* wiring faults per 200 us block (``sensor.faults.FaultParams``): short to ground, open (the coil's
  current forced to zero, its row removed from L(x)), intermittent, on a channel or on the
  excitation; and the open-wire bias network (``lightning.BiasParams``) at the pins;
* a DO-160 pin injection (``lightning.InjectionParams``): its window is integrated with the
  nonlinear varistor and TVS (``lightning.InjectionWindow``) and handed back to the exact
  linear propagation once the clamps are off again (their currents at the hand-back are the
  signal-level ~1e-10 A, checked in ``tests/test_lightning.py``).
"""

from __future__ import annotations

import functools
import weakref
from dataclasses import dataclass

import numba
import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_lvdt.adc.adc_controller import AdcSchedule
from drake_lvdt.adc.converter import AdcParams
from drake_lvdt.adc.sampler import mux_weights
from drake_lvdt.frontends.block_table import BlockTable
from drake_lvdt.frontends.front_end import FrontEnd
from drake_lvdt.numerics import lti
from drake_lvdt.sensor.faults import OK_WIRING, FaultParams, wiring_at
from drake_lvdt.sensor.filter_ladder import TransientFilter
from drake_lvdt.sensor.lightning import BiasParams, InjectionParams, InjectionWindow
from drake_lvdt.sensor.lvdt import LvdtParams, coil_operators
from drake_lvdt.sensor.noise import NoiseParams, noise_frame
from drake_lvdt.sensor.range_converter import (RangeConverterParams, channel_loads,
                                               channel_rails, converter_lines)
from drake_lvdt.sensor.transient_filter import TransientFilterParams
from drake_lvdt.validation import ParameterError, check_int_at_least


@dataclass(frozen=True)
class FrameFrontEndParams(FrontEnd, name="frame", label="frame-exact (fast)", color="tab:blue",
                          doc="the circuit propagated exactly once per frame"):
    """``blocks_per_frame``: the core position is frozen per block (default 10 x 200 us); it
    must divide the frame's samples.

    Parameters
    ----------
    blocks_per_frame : int
        Blocks per frame, each with the core position frozen at its midpoint, >= 1; must divide the
        frame's samples.
    """

    blocks_per_frame: int = 10

    options = ("fault", "bias_network", "injection", "monitors", "transient_filter",
               "analog_demodulator")

    def __post_init__(self):
        check_int_at_least("blocks_per_frame", self.blocks_per_frame, 1)

    def build(self, builder, acq, schedule, seed: int, core_position, core_velocity):
        """Add the frame front end for the acquisition configuration ``acq``
        (:meth:`FrameCircuit.from_config`; ``schedule`` is ``acq``'s, the front ends'
        common signature). Returns (``frame_voltages`` port, {exported name: port})."""
        front = builder.AddNamedSystem("frame_front_end", FrameFrontEnd.from_config(acq, seed))
        builder.Connect(core_position, front.GetInputPort("core_position"))
        builder.Connect(core_velocity, front.GetInputPort("core_velocity"))
        return front.GetOutputPort("frame_voltages"), {
            "filter_output_frame": front.GetOutputPort("filter_output_frame")}

    def integrator(self, control_period_s: float):
        """None: the loop's default integrator (the front end is discrete)."""
        return None

    def check(self, acq) -> None:
        """The blocks must divide the frame's samples."""
        n = acq.schedule.samples_per_frame
        if n % self.blocks_per_frame:
            raise ParameterError("front_end.blocks_per_frame", self.blocks_per_frame,
                                 f"is invalid: must divide the {n} samples of a frame")


def state_layout(flt) -> tuple[int, tuple[int, int]]:
    """(circuit state size, indices of the two filter-output voltages) for a filter variant
    of ``TRANSIENT_FILTERS``: z = [i_p, i_a, i_b, node 1 (a, b), node 2 (a, b), ...]; the
    simplified filter has one node (its capacitor), the complete filter two (varistor node,
    output node).

    Parameters
    ----------
    flt : TransientFilter
        The transient filter, any variant of ``TRANSIENT_FILTERS`` (its ``ladder`` gives the node
        count).
    """
    _, caps, _ = flt.ladder()
    nc = 3 + 2 * len(caps)
    return nc, (nc - 2, nc - 1)


def circuit_matrices(x, xdot: float, lvdt: LvdtParams, flt, load: tuple,
                     wiring: tuple = OK_WIRING, bias: BiasParams | None = None,
                     noise_injection: str = "series_voltage", template=None):
    """Continuous (A, B) of the linear circuit at frozen x, for z = [circuit state, sin wt,
    cos wt, 1] and the noise n (2), for any filter of ``TRANSIENT_FILTERS`` (its ``ladder``),
    any wiring and a bias network. ``noise_injection`` (``sensor.noise``): n is a voltage in
    series with each coil, or a current into each pin node (an ideal current source). ``x``
    may be an array of positions (and ``xdot`` a scalar or an array as long): then A and B
    are stacks, one matrix per position.

    ``wiring`` = (primary, channel A, channel B), each ``"ok"``, ``"short"`` or ``"open"``.
    Nodal formulation per channel: the pin (filter input) u is algebraic; by KCL,
    i_out + G_b (V_b - u) - G_1 (u - v_first) = 0  (i_out = -i_coil: the current the LVDT
    delivers; 0 when open); a short forces u = 0 and the coil's terminal to 0; the coil's
    terminal voltage is u + n (the noise source in series), or with a node current n the KCL
    gains + n and u its share n / (G_1 + G_b) (0 when shorted). Node j of the ladder:
    C_j v_j' = (current in) - (current out), the last node loaded by the range converter
    (g v + i0). The coils: L(x) di/dt = (terminal voltages) - (R + xdot dL/dx) i
    (eqs. 3.21-3.24).

    ``template``: :func:`circuit_template` of the same arguments, to skip the part that does
    not depend on x and xdot (the front end computes it once per wiring).

    Parameters
    ----------
    x : float or np.ndarray
        The frozen core position, normalised (-1..1 over the stroke), or an array of positions (one
        matrix each).
    xdot : float
        The core velocity, normalised, 1/s (a scalar, or an array as long as ``x``).
    lvdt : LvdtParams
        The LVDT (coils, coupling law, excitation).
    flt : TransientFilter
        The transient filter, any variant of ``TRANSIENT_FILTERS``.
    load : tuple
        The range converters' load on the last filter node: one (g, i0) for both channels (g in S,
        i0 in A) or a pair (A, B) (``channel_loads``).
    wiring : tuple
        (primary, channel A, channel B), each ``"ok"``, ``"short"`` or ``"open"``.
    bias : BiasParams | None
        The open-wire bias network at both pins; None for no bias network.
    noise_injection : str
        How the noise enters (``sensor.noise``): ``"series_voltage"`` in series with each coil, or
        ``"node_current"`` into each pin node.
    template : tuple or None
        :func:`circuit_template` of the same arguments; None computes it here.
    """
    if template is None:
        template = circuit_template(lvdt, flt, load, wiring, bias, noise_injection)
    a0, b0, drive, drive_n = template
    xs = np.atleast_1d(np.asarray(x, dtype=float))
    a = np.repeat(a0[None], xs.size, axis=0)
    b = np.repeat(b0[None], xs.size, axis=0)
    active = [c for c in range(3) if wiring[c] != "open"]
    if active:
        idx = np.array(active)
        linv, r = coil_operators(xs, xdot, lvdt, active)
        a[:, idx] = linv @ drive[idx]
        a[:, idx[:, None], idx] -= linv @ r
        b[:, idx] = linv @ drive_n[idx]
    return (a[0], b[0]) if np.ndim(x) == 0 else (a, b)


def circuit_template(lvdt: LvdtParams, flt, load: tuple, wiring: tuple = OK_WIRING,
                     bias: BiasParams | None = None, noise_injection: str = "series_voltage"):
    """The part of :func:`circuit_matrices` that does not depend on the core: (A without the
    coil rows, B without them, the coils' terminal drive on the state and on the noise).

    Parameters
    ----------
    lvdt : LvdtParams
        The LVDT: its excitation drives the primary, at the carrier's angular frequency.
    flt : TransientFilter
        The filter whose ladder (G_1, node capacitances, links) gives the node rows.
    load : tuple
        The converters' (g, i0) on the last node, g in S, i0 in A: one for both or a pair (A, B).
    wiring : tuple
        (primary, channel A, channel B) as in :func:`circuit_matrices`: "ok", "short" or "open".
    bias : BiasParams | None
        The bias network, R_b to V_b at each pin; None for none.
    noise_injection : str
        ``"series_voltage"`` (a voltage in series with each coil) or ``"node_current"`` (a current
        into each pin node).
    """
    loads = channel_loads(load)
    g1, caps, links = flt.ladder()
    nc, _ = state_layout(flt)
    n = nc + 3
    sin_i, cos_i, one = nc, nc + 1, nc + 2
    e = np.eye(n)
    a = np.zeros((n, n))
    b = np.zeros((n, 2))
    gb = 0.0 if bias is None else 1.0 / bias.resistance_ohm
    vb = 0.0 if bias is None else bias.supply_v
    current_noise = noise_injection == "node_current"
    drive = np.zeros((3, n))        # coil terminal voltages (state part)
    drive_n = np.zeros((3, 2))      # ... noise part
    pin_n = np.zeros((2, 2))        # noise part of the pin voltages u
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
        if current_noise and state != "short":
            pin_n[k, k] = 1.0 / (g1 + gb)
        if state == "ok":
            drive[coil] = u
            drive_n[coil] = pin_n[k] if current_noise else np.eye(2)[k]
        inflow = g1 * (u - e[first])    # current into the first filter node
        b[first] = g1 * pin_n[k] / caps[0]
        for j, cap in enumerate(caps):
            node = 3 + 2 * j + k
            if j + 1 < len(caps):
                outflow = links[j] * (e[node] - e[node + 2])
            else:
                g, i0 = loads[k]
                outflow = g * e[node] + i0 * e[one]
            a[node] = (inflow - outflow) / cap
            inflow = outflow
    w = lvdt.omega_rad_s
    a[sin_i, cos_i], a[cos_i, sin_i] = w, -w
    return a, b, drive, drive_n


def node_noise_gain(lvdt: LvdtParams, flt, load: tuple, noise: NoiseParams,
                    bias: BiasParams | None = None) -> float:
    """RMS [V] of the noise at channel A's pin node (between the LVDT and the filter) per 1 A
    rms of node-current noise (``sensor.noise``, ``node_current``; common or independent per
    ``noise.channels``), zero-order held every ``noise.update_period_s``, with the core at
    mid-stroke, as a scope would show it (the time average over the hold). The circuit's
    state at the hold instants has the stationary covariance P = Phi P Phi' + Gamma Q Gamma'
    (scipy's discrete Lyapunov solver); tau into a hold the pin u = (G_1 v_first - i_coil +
    n) / (G_1 + G_b) (``circuit_matrices``) is C (Phi(tau) z + Gamma(tau) n) + D n, whose
    variance is averaged over 32 midpoints of the hold.

    Parameters
    ----------
    lvdt : LvdtParams
        The LVDT, its core at mid-stroke.
    flt : TransientFilter
        The transient filter between the pin node and the converter (``TRANSIENT_FILTERS``).
    load : tuple
        The converters' (g, i0) on the filter's last node (g in S, i0 in A), one or a pair.
    noise : NoiseParams
        The noise (its hold ``update_period_s`` and ``channels``; its ``rms_v`` is not used: the
        gain is per 1 A rms).
    bias : BiasParams | None
        The open-wire bias network at both pins; None for no bias network.
    """
    from scipy.linalg import solve_discrete_lyapunov

    a, b = circuit_matrices(0.0, 0.0, lvdt, flt, load, bias=bias,
                            noise_injection="node_current")
    nc, _ = state_layout(flt)
    phi, gamma = lti.zoh(a[:nc, :nc], b[:nc], noise.update_period_s)
    q = np.ones((2, 2)) if noise.channels == "common" else np.eye(2)
    p = solve_discrete_lyapunov(phi, gamma @ q @ gamma.T)
    g1 = flt.ladder()[0]
    gb = 0.0 if bias is None else 1.0 / bias.resistance_ohm
    c = np.zeros(nc)
    c[3], c[1] = g1 / (g1 + gb), -1.0 / (g1 + gb)       # channel A's first node and coil
    d = np.array([1.0 / (g1 + gb), 0.0])
    points = 32
    var = 0.0
    for tau in (np.arange(points) + 0.5) * noise.update_period_s / points:
        phi_t, gamma_t = lti.zoh(a[:nc, :nc], b[:nc], tau)
        cz, dn = c @ phi_t, c @ gamma_t + d
        var += (cz @ p @ cz + dn @ q @ dn) / points
    return float(np.sqrt(var))


def adc_noise_state_space(acq, x: float):
    """(Phi_h, P, C): the injected noise as it reaches the converters, from the circuit
    (simplified or complete filter, no bias network) with the core frozen at ``x`` [-1..1],
    as a state-space process at the ADC sample instants: the circuit's state z_{k+1} =
    Phi_h z_k + w_k with the stationary covariance P on the noise's hold grid (scipy's
    discrete Lyapunov solver; stationary at every hold instant, so at the samples too),
    Phi_h the transition over one sample, and the noise at the converters C z_k, C the
    filter-output rows times the range converter's gain in codes per volt.

    Parameters
    ----------
    acq : AcquisitionConfig
        The acquisition chain (LVDT, filter, noise, range converters, ADCs); the noise's hold must
        not exceed the ADC sample period (refused otherwise).
    x : float
        The frozen core position, normalised, -1..1.
    """
    from scipy.linalg import solve_discrete_lyapunov

    noise = acq.noise
    if noise.update_period_s > 1.0 / acq.adc[0].sample_rate_hz * (1 + 1e-9):
        raise ParameterError("noise.update_period_s", noise.update_period_s,
                             "is invalid here: a hold longer than the ADC sample period makes "
                             "the noise at the sample instants cyclostationary (give one that "
                             "divides the sample period)", "s")
    (m, _), load = converter_lines(acq.range_converters)
    a, b = circuit_matrices(x, 0.0, acq.lvdt, acq.transient_filter, load,
                            noise_injection=noise.injection)
    nc, rows = state_layout(acq.transient_filter)
    phi, gamma = lti.zoh(a[:nc, :nc], b[:nc], noise.update_period_s)
    scale = noise.rms_v if noise.injection == "series_voltage" else noise.rms_v / \
        node_noise_gain(acq.lvdt, acq.transient_filter, load, noise)
    q = scale ** 2 * (np.ones((2, 2)) if noise.channels == "common" else np.eye(2))
    p = solve_discrete_lyapunov(phi, gamma @ q @ gamma.T)
    sub = int(round(1.0 / (acq.adc[0].sample_rate_hz * noise.update_period_s)))
    phi_h = np.linalg.matrix_power(phi, sub)
    c = np.zeros((2, nc))
    c[0, rows[0]], c[1, rows[1]] = m[0] / acq.adc[0].lsb_v, m[1] / acq.adc[1].lsb_v
    return phi_h, p, c


def adc_noise_covariance(acq, x: float, lags: int):
    """The injected noise as it reaches the converters (``adc_noise_state_space``): its auto-
    and cross-covariances in codes^2 at the ADC sample instants, r[p][q][k] = E[n_p(i + k)
    n_q(i)] for k = 0 .. lags - 1 (p, q = channel A, B), i.e. C_p Phi_h^k P C_q'. The ADC's
    own noise and quantisation are not in it.

    Parameters
    ----------
    acq : AcquisitionConfig
        The acquisition chain (as :func:`adc_noise_state_space`).
    x : float
        The frozen core position, normalised, -1..1.
    lags : int
        The number of lags k = 0 .. lags - 1, in ADC samples.
    """
    phi_h, p, c = adc_noise_state_space(acq, x)
    out = np.empty((2, 2, lags))
    power = p.copy()                 # Phi_h^k P
    for k in range(lags):
        out[:, :, k] = c @ power @ c.T
        power = phi_h @ power
    return out


@dataclass(frozen=True)
class BlockCircuit:
    """What a block's transitions depend on besides x and xdot: the circuit (LVDT, filter,
    the range converter's load, wiring, bias network, noise injection) and the block's
    sampling (sample period, noise updates per sample, samples per block, with noise or
    not). Hashable, so that ``block_table`` can share one table between the runs and
    chains of a process that have the same circuit.

    Parameters
    ----------
    lvdt : LvdtParams
        The circuit's LVDT.
    flt : TransientFilter
        The circuit's transient filter (``TRANSIENT_FILTERS``).
    load : tuple
        The range converters' load per channel, ((g, i0) of A, (g, i0) of B), g in S, i0 in A.
    wiring : tuple
        (primary, channel A, channel B), each ``"ok"``, ``"short"`` or ``"open"``.
    bias : BiasParams | None
        The open-wire bias network at both pins, or None.
    injection : str
        The noise injection, ``"series_voltage"`` or ``"node_current"`` (``sensor.noise``).
    sample_period_s : float
        The ADC sample period, s.
    noise_sub : int
        Noise updates per sample interval (the noise's zero-order-hold sub-intervals), >= 1.
    block_samples : int
        Samples per block, m.
    noisy : bool
        Whether the noise map G is computed (the noise's rms is above 0).
    """

    lvdt: LvdtParams
    flt: TransientFilter
    load: tuple
    wiring: tuple
    bias: BiasParams | None
    injection: str
    sample_period_s: float
    noise_sub: int
    block_samples: int
    noisy: bool

    @functools.cached_property
    def template(self):
        """``circuit_template`` of this circuit."""
        return circuit_template(self.lvdt, self.flt, self.load, self.wiring, self.bias,
                                self.injection)

    def transitions(self, xs: np.ndarray, xdot) -> np.ndarray:
        """Exactly, for blocks with the core at ``xs`` and ``xdot`` (a scalar or one per
        block), one row per block: the sample transition Phi squared 0 .. K - 1 times
        (Phi^(2^k), for doubling and the scan over a block's m samples), Phi^m, and with
        noise the map G from a sample's noise sub-intervals to the state (columns
        q*2 + channel).

        Parameters
        ----------
        xs : np.ndarray
            The blocks' frozen core positions, normalised, -1..1, one per block.
        xdot : float or np.ndarray
            The core velocity, normalised, 1/s: a scalar, or one per block.
        """
        a, b = circuit_matrices(xs, xdot, self.lvdt, self.flt, self.load, self.wiring,
                                self.bias, self.injection, self.template)
        sub, blocks, m = self.noise_sub, xs.size, self.block_samples
        nc = a.shape[-1] - 3
        # Over one sample: Phi = Phi_p^sub, and the q-th noise sub-interval enters through
        # Phi_p^(sub-1-q) Gamma_p (p = the noise update period).
        phi_p, gamma_p = lti.zoh(a, b, self.sample_period_s / sub)
        parts = []
        if self.noisy:
            powers = lti.matrix_powers(phi_p, sub)                   # (blocks, sub + 1, .)
            phi = powers[:, sub]
            g = (powers[:, sub - 1::-1] @ gamma_p[:, None]).transpose(0, 2, 1, 3)
            parts.append(g[:, :nc])         # the noise drives the circuit, not the carrier
        else:
            phi = lti.power_from_squarings(lti.squarings(phi_p, sub + 1), sub)
        squares = lti.squarings(phi, m + 1)
        parts = squares + [lti.power_from_squarings(squares, m)] + parts
        return np.concatenate([q.reshape(blocks, -1) for q in parts], axis=1)


@numba.njit(cache=True)
def _frame_blocks(packed, squares, noise_map, levels, z, opens, raw, rows, m, sub):
    """A frame's filter-output voltages (2, blocks m) and the circuit state at its end, from
    the blocks' packed rows (``BlockCircuit.transitions``; ``squares`` and ``noise_map``
    their squarings and G as views), the augmented state ``z`` at the frame's start, the
    coils open in each block (``opens``, (blocks, states)) and the frame's noise ``raw``
    (2, blocks m sub; (2, 0) without noise). Block by block: the noise's forcing
    (:func:`_block_forcing`) and zero-state response (``lti.scan_block``), the block's
    samples Phi^j times its initial state (``lti.doubling``) plus that response, and the
    hand-over by Phi^m (plus the response at the block's end). One compiled call per frame
    instead of some forty numpy calls."""
    blocks, nz = packed.shape[0], z.size
    nc = nz - 3
    noisy = raw.shape[1] > 0
    out = np.empty((2, blocks * m))
    cols = np.empty((nz, m))
    tmp = np.empty(m)
    forced = np.empty((nc, m))
    x = np.empty((noise_map.shape[2], m))
    response = np.zeros((nc, m + 1))
    scratch = np.empty((nc, m + 1))
    z = z.copy()
    phi_m = levels * nz * nz
    for b in range(blocks):
        if noisy:
            _block_forcing(noise_map[b], raw, b, m, sub, x, forced)
            lti.scan_block(squares[b], forced, response, scratch)
        for i in range(nz):
            if opens[b, i]:
                z[i] = 0.0          # an ideal open: the coil's current stops
        lti.doubling(packed[b], nz, z, m, cols, tmp)
        for r in range(2):
            for j in range(m):
                out[r, b * m + j] = cols[rows[r], j]
                if noisy:
                    out[r, b * m + j] += response[rows[r], j]
        handed = np.zeros(nz)
        for i in range(nz):
            for l in range(nz):
                handed[i] += packed[b, phi_m + i * nz + l] * z[l]
        if noisy:
            for i in range(nc):
                handed[i] += response[i, m]
        z = handed
    return out, z[:nc]


@numba.njit(cache=True)
def _forcing(noise_map, raw, m, sub):
    """The noise's forcing of each block's samples, (blocks, nc, m) (:func:`_block_forcing`
    of each block)."""
    blocks, nc, width = noise_map.shape
    out = np.empty((blocks, nc, m))
    x = np.empty((width, m))
    for b in range(blocks):
        _block_forcing(noise_map[b], raw, b, m, sub, x, out[b])
    return out


@numba.njit(cache=True)
def _block_forcing(noise_map, raw, b, m, sub, x, out):
    """Block b's noise forcing into ``out`` (nc, m): its noise map G_b (nc, 2 sub) times its
    sub-intervals, column j holding raw[c, (b m + j) sub + q] at row 2 q + c of the scratch
    ``x`` (2 sub, m) (``lti.fused_product``: numpy's ``G @`` of that reordering, compiled,
    without the reordered copy of the whole frame)."""
    for q in range(sub):
        for c in range(2):
            row = x[2 * q + c]
            for j in range(m):
                row[j] = raw[c, (b * m + j) * sub + q]
    lti.fused_product(noise_map, x, out, m)


@numba.njit(cache=True)
def _held(sensed, m, b, low, high, w0, dummy):
    """What the sample-and-holds hold (2, N): each channel's range converter, v = m u + b
    within its rails, then the mux's crosstalk, w0 v + dummy (``adc.sampler.mux_weights``);
    one compiled pass instead of four numpy ones."""
    out = np.empty_like(sensed)
    for c in range(2):
        for j in range(sensed.shape[1]):
            v = min(max(m[c] * sensed[c, j] + b[c], low[c]), high[c])
            out[c, j] = w0[c, j] * v + dummy[c, j]
    return out


#: :func:`_frame_blocks`' noise without injected noise.
_QUIET = np.empty((2, 0))


@functools.lru_cache(maxsize=16)
def block_table(circuit: BlockCircuit) -> BlockTable:
    """The ``BlockTable`` of ``circuit``'s transitions, one per circuit in a process: the
    seven demodulators of a Monte Carlo sample, or the runs of a table, compute each node
    once. Its nodes are computed one at a time, so a shared table gives every run the same
    bits as its own would. Held here, not by the Drake system: pydrake keeps a Python
    ``LeafSystem`` in a diagram alive for the life of the process.

    Parameters
    ----------
    circuit : BlockCircuit
        The circuit and block sampling whose transitions are tabulated.
    """
    return BlockTable(circuit.transitions)


class FrameCircuit:
    """The frame front end's computation, without Drake: :meth:`propagate` one frame of the
    circuit, :meth:`frame` the held voltages the ADCs see, :meth:`rest_frames` a run of them
    with the core at rest (``FrameFrontEnd`` runs it in a Drake system; the static studies
    call it directly, ``open_loop``). :meth:`from_config` builds it from an
    acquisition configuration; the fields are the configuration's, for the tests that vary
    one part alone. The seed is the caller's, per call: one circuit serves runs of many
    seeds.

    The options beyond the dissertation's circuit (all off by default):

    * ``flt`` may be any filter of ``TRANSIENT_FILTERS``, e.g. the complete filter of
      Fig. 2.21 (its varistor and TVS as capacitances: the circuit stays linear);
    * ``fault``: any :class:`FaultParams` (short, open, intermittent; channel or excitation);
    * ``bias``: the open-wire bias network at both pins;
    * ``injection``: a DO-160 pin injection (complete filter only). Over the injection window
      ``[time_s, time_s + window_s)`` the circuit is integrated with the nonlinear varistor and
      TVS by ``lightning.InjectionWindow`` (Drake radau3, from the exact circuit state at the
      sample instant at or before ``time_s``, x frozen per block as elsewhere, the same
      series noise); the linear propagation resumes from the window's final state;
    * ``analog``: an analog demodulator between the filter and the converter
      (:func:`analog_stage`).

    Parameters
    ----------
    lvdt : LvdtParams
        The LVDT (coils, coupling law, excitation).
    flt : TransientFilter
        The transient filter, any variant of ``TRANSIENT_FILTERS``.
    converter : RangeConverterParams or tuple
        One range converter for both channels, or a pair (A, B).
    noise : NoiseParams
        The injected noise (level, hold, injection, channels).
    schedule : AdcSchedule
        The ADC schedule (samples per frame, frame and sample periods).
    adc : tuple[AdcParams, AdcParams]
        The two ADCs (A, B) (the mux's crosstalk weights).
    dummy_channel_v : float
        The mux's dummy channel level, V.
    params : FrameFrontEndParams
        The frame front end's parameters (blocks per frame).
    fault : FaultParams | None
        A wiring fault (short, open, intermittent); None for none.
    bias : BiasParams | None
        The open-wire bias network at both pins; None for none.
    injection : InjectionParams | None
        A DO-160 pin injection (complete filter only); None for none.
    analog : tuple or None
        An analog demodulator between the filter and the converter, (stage function, its params,
        its phase, state size) as :func:`analog_stage` gives; None for none.
    """

    def __init__(self, lvdt: LvdtParams = LvdtParams(),
                 flt=TransientFilterParams(),
                 converter: RangeConverterParams = RangeConverterParams(),
                 noise: NoiseParams = NoiseParams(), schedule: AdcSchedule = AdcSchedule(),
                 adc: tuple[AdcParams, AdcParams] = (AdcParams(), AdcParams()),
                 dummy_channel_v: float = 0.0,
                 params: FrameFrontEndParams = FrameFrontEndParams(),
                 fault: FaultParams | None = None, bias: BiasParams | None = None,
                 injection: InjectionParams | None = None, analog=None):
        # Cross-field rules (injection needs a filter with clamps, not with a fault; the blocks
        # and the noise updates divide the frame) are checked with the acquisition
        # configuration (``config.check_acquisition``).
        self.fault, self.bias, self.injection = fault, bias, injection
        self.lvdt, self.flt, self.converter, self.noise = lvdt, flt, converter, noise
        self._nc, self._out_rows = state_layout(flt)
        self.schedule = schedule
        n = schedule.samples_per_frame
        self._n, self._blocks = n, params.blocks_per_frame
        self._h = schedule.sample_period_s
        # noise updates per sample interval, or sample intervals per update (a longer hold)
        self._noise_sub = max(1, int(round(self._h / noise.update_period_s)))
        self._noise_rep = max(1, int(round(noise.update_period_s / self._h)))
        (m, b), self._load = converter_lines(converter)
        self._m, self._b = m, b                     # channel A's line, then B's
        # node_current: the source current that puts rms_v on the node (noise_frame * scale)
        self._noise_scale = (1.0 if noise.injection == "series_voltage" or noise.rms_v == 0.0
                             else 1.0 / node_noise_gain(lvdt, flt, self._load, noise, bias))
        self._rails = channel_rails(converter)
        self._w0, self._dummy = mux_weights(schedule, adc, dummy_channel_v)
        # Phi^(2^k), k < levels, reach the m + 1 instants of a block (``lti.squarings``)
        self._levels = int(np.ceil(np.log2(n // params.blocks_per_frame + 1)))
        self._tables = {}                   # wiring -> weak reference to its BlockTable
        self._halves = np.arange(self._blocks) + 0.5        # block midpoints, in blocks
        self._no_opens = np.zeros((self._blocks, self._nc + 3), dtype=np.bool_)
        self._no_noise_map = np.empty((self._blocks, self._nc, 0))
        self._window = None
        if injection is not None:
            self._window = InjectionWindow(injection, lvdt, flt, self._load, bias, self._h)
            # from the sample instant at or before the injection (the window must contain
            # the waveform's start: WF3 at 10 MHz has ten periods per sample)
            g0 = int(np.floor(injection.time_s / self._h + 1e-9))
            self._inj_samples = (g0, int(np.ceil((injection.time_s + injection.window_s)
                                                 / self._h - 1e-9)))
        # An analog demodulator between the filter and the converter (``demod.analog``):
        # (stage function, its params, its phase, state size) or None.
        self.analog = analog

    @classmethod
    def from_config(cls, acq) -> FrameCircuit:
        """The circuit of the acquisition configuration ``acq`` (an ``AcquisitionConfig``):
        its LVDT, filter, range converters, noise, schedule, ADCs, dummy-channel level and
        front-end parameters, and its fault, bias network, injection and analog
        demodulator.

        Parameters
        ----------
        acq : AcquisitionConfig
            The acquisition configuration.
        """
        return cls(acq.lvdt, acq.transient_filter, acq.range_converters, acq.noise,
                   acq.schedule, acq.adc, acq.dummy_channel_v, acq.front_end,
                   fault=acq.fault, bias=acq.bias_network, injection=acq.injection,
                   analog=analog_stage(acq))

    @property
    def state_size(self) -> int:
        """Size of the circuit's state (the coils' currents and the filter's node voltages,
        ``state_layout``)."""
        return self._nc

    def rest_frames(self, x: float, frames: int, seed: int = 0):
        """Held voltages (2, N) of frames 0 .. ``frames`` - 1, one at a time (:meth:`frame`),
        with the core at rest at ``x`` [-1..1] and the circuit (and the analog stage) at
        rest at t = 0.

        Parameters
        ----------
        x : float
            The core's rest position, normalised, -1..1.
        frames : int
            The number of frames, >= 0.
        seed : int
            The run's seed (the noise streams), >= 0.
        """
        z = np.zeros(self._nc)
        state = None if self.analog is None else np.zeros(self.analog[3])
        for k in range(frames):
            held, _, z, state = self.frame(k * self.schedule.frame_period_s, z, state, x,
                                           0.0, seed)
            yield held

    def wiring_at(self, t: float) -> tuple:
        """(primary, channel A, channel B) wiring states at time t.

        Parameters
        ----------
        t : float
            The time, s.
        """
        return wiring_at(self.fault, t)

    def _table(self, wiring: tuple) -> BlockTable:
        """The ``BlockTable`` of this circuit with one wiring (``block_table``), looked up
        once and then held by a weak reference: hashing the circuit's parameters every frame
        cost more than the interpolation, and the cache stays the only owner."""
        ref = self._tables.get(wiring)
        table = None if ref is None else ref()
        if table is None:
            table = block_table(BlockCircuit(
                self.lvdt, self.flt, self._load, wiring, self.bias, self.noise.injection,
                self._h, self._noise_sub, self._n // self._blocks, self.noise.rms_v > 0.0))
            self._tables[wiring] = weakref.ref(table)
        return table

    def _transitions(self, xs: np.ndarray, xdot: float, wirings: list) -> np.ndarray:
        """The blocks' packed rows (``BlockCircuit.transitions``: squarings, Phi^m, G),
        interpolated from the tables of their wirings."""
        kinds = set(wirings)
        if len(kinds) == 1:
            return self._table(wirings[0]).lookup(xs, xdot)
        packed = None
        for wiring in kinds:
            on = np.array([w == wiring for w in wirings])
            rows = self._table(wiring).lookup(xs[on], xdot)
            if packed is None:
                packed = np.empty((xs.size, rows.shape[1]))
            packed[on] = rows
        return packed

    def _squares(self, packed: np.ndarray) -> np.ndarray:
        """The squarings Phi^(2^k) of packed rows, (blocks, k, states, states) (a view)."""
        nz, k = self._nc + 3, self._levels
        return packed[:, :k * nz * nz].reshape(packed.shape[0], k, nz, nz)

    def _noise_map(self, packed: np.ndarray) -> np.ndarray:
        """G of packed rows (blocks, circuit states, noise sub-intervals x channels)."""
        nz = self._nc + 3
        return packed[:, (self._levels + 1) * nz * nz:].reshape(packed.shape[0], self._nc, -1)

    def propagate(self, t0: float, z0: np.ndarray, x0: float, xdot: float, frame_index: int,
                  seed: int = 0):
        """Filter-output voltages (2, N) at the frame's samples and the state at its end.

        All blocks at once: their transitions (``BlockCircuit.transitions``, tabulated over
        x and xdot by ``BlockTable``) are a stack; the noise's response, the hand-over of the
        state from block to block and the samples by doubling are one compiled call
        (``_frame_blocks``).

        Parameters
        ----------
        t0 : float
            The frame's start time, s (it sets the carrier's phase).
        z0 : np.ndarray
            The circuit state at the frame's start (``state_size``,): coil currents (A) and filter
            node voltages (V).
        x0 : float
            The core position at the frame's start, normalised, -1..1.
        xdot : float
            The core velocity over the frame, normalised, 1/s.
        frame_index : int
            The frame's index from the run's start (its noise stream's frame).
        seed : int
            The run's seed (the noise streams), >= 0.
        """
        w = self.lvdt.omega_rad_s
        nc, n, blocks, sub = self._nc, self._n, self._blocks, self._noise_sub
        m = n // blocks
        z = np.concatenate([z0, [np.sin(w * t0), np.cos(w * t0), 1.0]])
        # np.clip's wrapper costs more than the two ufuncs it amounts to
        xs = np.minimum(np.maximum(x0 + xdot * self._halves * m * self._h, -1.0), 1.0)
        if self.fault is None:
            opens = self._no_opens
            packed = self._table(OK_WIRING).lookup(xs, xdot)
        else:
            wirings = [self.wiring_at(t) for t in t0 + np.arange(blocks) * m * self._h]
            opens = np.zeros((blocks, nc + 3), dtype=np.bool_)   # the coils open per block
            for blk, wiring in enumerate(wirings):
                opens[blk, :3] = [state == "open" for state in wiring]
            packed = self._transitions(xs, xdot, wirings)
        raw, noise_map = _QUIET, self._no_noise_map
        if self.noise.rms_v > 0.0:
            # raw[:, j*sub + q] is held over the q-th sub-interval of sample interval j
            raw = noise_frame(self.noise, seed, frame_index, n * sub // self._noise_rep)
            if self._noise_rep > 1:     # the sequence the reference holds for rep samples
                raw = np.repeat(raw, self._noise_rep, axis=1)
            if self._noise_scale != 1.0:
                raw = self._noise_scale * raw
            noise_map = self._noise_map(packed)
        if self._window is not None:
            g_frame = int(round(t0 / self._h))  # global index of the frame's first sample
            if any(nonlinear for blk in range(blocks)
                   for _, _, nonlinear in self._segments(g_frame + blk * m, m)):
                forced = None if raw is _QUIET else _forcing(noise_map, raw, m, sub)
                return self._propagate_blocks(t0, z, xs, xdot, self._squares(packed)[:, 0],
                                              forced, opens, None if raw is _QUIET else raw,
                                              g_frame)
        # The noise's response lives in the circuit's states alone: Phi is block upper
        # triangular (the carrier does not depend on the circuit), so its circuit block (the
        # squarings' top-left nc x nc) propagates it.
        return _frame_blocks(packed, self._squares(packed), noise_map, self._levels, z, opens,
                             raw, self._out_rows, m, sub)

    def _propagate_blocks(self, t0, z, xs, xdot, phi, forced, opens, raw, g_frame):
        """:meth:`propagate` block by block, for a frame holding the injection window."""
        w, nc, sub = self.lvdt.omega_rad_s, self._nc, self._noise_sub
        m = self._n // self._blocks
        if forced is not None:          # lti.propagate forces the whole state
            forced = np.concatenate([forced, np.zeros((self._blocks, 3, m))], axis=1)
        vc = np.empty((2, self._n))
        for blk in range(self._blocks):
            z[opens[blk]] = 0.0
            j0 = blk * m
            for lo, hi, nonlinear in self._segments(g_frame + j0, m):
                if nonlinear:
                    t_lo = t0 + (j0 + lo) * self._h
                    vout, z_nl, _ = self._window.run(
                        t_lo, z[:nc], np.full(hi - lo, xs[blk]), xdot,
                        raw[:, (j0 + lo) * sub:(j0 + hi) * sub] if raw is not None
                        else np.zeros((2, (hi - lo) * sub)), hi - lo)
                    vc[:, j0 + lo:j0 + hi] = vout
                    t_hi = t0 + (j0 + hi) * self._h
                    z = np.concatenate([z_nl, [np.sin(w * t_hi), np.cos(w * t_hi), 1.0]])
                else:
                    vc[:, j0 + lo:j0 + hi], z = lti.propagate(
                        phi[blk], z, hi - lo, None if forced is None else
                        forced[blk, :, lo:hi], self._out_rows)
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

    def frame(self, t: float, z0: np.ndarray, analog_state, x: float, xdot: float,
              seed: int = 0):
        """Frame k = t / T from the circuit state ``z0`` (and the analog stage's state, or
        None): (held voltages (2, N) as ``AdcPairSampler`` holds them, filter-output
        voltages (2, N), the circuit state and the analog stage's state at the frame's
        end).

        Parameters
        ----------
        t : float
            The frame's start time t_k, s.
        z0 : np.ndarray
            The circuit state at the frame's start (``state_size``,): coil currents (A) and filter
            node voltages (V).
        analog_state : np.ndarray or None
            The analog stage's state at the frame's start, or None without an analog stage.
        x : float
            The core position at the frame's start, normalised, -1..1.
        xdot : float
            The core velocity over the frame, normalised, 1/s.
        seed : int
            The run's seed (the noise streams), >= 0.
        """
        k = int(round(t / self.schedule.frame_period_s))
        vc, z_end = self.propagate(t, z0, x, xdot, k, seed)
        sensed = vc
        if self.analog is not None:
            fn, params, phase, _ = self.analog
            sensed, analog_state = fn(params, vc, t, self._h, self.lvdt.excitation_hz,
                                      analog_state, phase)
        return (_held(sensed, self._m, self._b, *self._rails, self._w0, self._dummy), vc,
                z_end, analog_state)


class FrameFrontEnd(LeafSystem):
    """Inputs ``core_position`` [-1..1] and ``core_velocity`` [1/s]; outputs
    ``frame_voltages`` [V, 2 x N] (as ``AdcPairSampler``), ``circuit_state`` and
    ``filter_output_frame`` [V, 2 x N] (the filter-output voltages of the frame computed at the
    last update, i.e. of [t_k, t_k + T) after the event at t_k).

    ``circuit``: the :class:`FrameCircuit` it runs (the dissertation's circuit by default;
    :meth:`from_config` for an acquisition configuration's), ``seed`` the run's.

    Parameters
    ----------
    circuit : FrameCircuit | None
        The circuit it runs; None for the dissertation's circuit (``FrameCircuit()``).
    seed : int
        The run's seed (the noise streams), >= 0.
    """

    def __init__(self, circuit: FrameCircuit | None = None, seed: int = 0):
        super().__init__()
        self.circuit = FrameCircuit() if circuit is None else circuit
        self.seed = seed
        schedule, analog = self.circuit.schedule, self.circuit.analog
        n = schedule.samples_per_frame
        self._analog_state = (self.DeclareDiscreteState(analog[3]) if analog is not None
                              else None)
        self._x = self.DeclareVectorInputPort("core_position", 1)
        self._xdot = self.DeclareVectorInputPort("core_velocity", 1)
        self._circuit = self.DeclareDiscreteState(self.circuit.state_size)
        self._frame = self.DeclareDiscreteState(2 * n)
        self._filter_out = self.DeclareDiscreteState(2 * n)
        self.DeclarePeriodicDiscreteUpdateEvent(schedule.frame_period_s, 0.0, self._update)
        self.DeclareStateOutputPort("frame_voltages", self._frame)
        self.DeclareStateOutputPort("circuit_state", self._circuit)
        self.DeclareStateOutputPort("filter_output_frame", self._filter_out)

    @classmethod
    def from_config(cls, acq, seed: int = 0) -> FrameFrontEnd:
        """The frame front end of the acquisition configuration ``acq``
        (:meth:`FrameCircuit.from_config`) with the run's ``seed``.

        Parameters
        ----------
        acq : AcquisitionConfig
            The acquisition configuration.
        seed : int
            The run's seed (the noise streams), >= 0.
        """
        return cls(FrameCircuit.from_config(acq), seed)

    def propagate(self, t0: float, z0: np.ndarray, x0: float, xdot: float, frame_index: int):
        """:meth:`FrameCircuit.propagate` with this system's seed.

        Parameters
        ----------
        t0 : float
            The frame's start time t_k, s.
        z0 : np.ndarray
            The circuit state at t_k (``circuit.state_size``,), in A and V.
        x0 : float
            The core position at t_k, normalised (-1..1 over the stroke).
        xdot : float
            The core velocity held over the frame, normalised, 1/s.
        frame_index : int
            The frame's index: its noise streams' frame, drawn with this system's seed.
        """
        return self.circuit.propagate(t0, z0, x0, xdot, frame_index, self.seed)

    def _update(self, context, discrete_state):
        state = (None if self._analog_state is None
                 else context.get_discrete_state(self._analog_state).get_value())
        held, vc, z_end, state = self.circuit.frame(
            context.get_time(), context.get_discrete_state(self._circuit).get_value(),
            state, self._x.Eval(context)[0], self._xdot.Eval(context)[0], self.seed)
        if self._analog_state is not None:
            discrete_state.get_mutable_vector(self._analog_state).SetFromVector(state)
        discrete_state.get_mutable_vector(self._circuit).SetFromVector(z_end)
        discrete_state.get_mutable_vector(self._frame).SetFromVector(held.reshape(-1))
        discrete_state.get_mutable_vector(self._filter_out).SetFromVector(vc.reshape(-1))


def analog_stage(acq):
    """(stage, params, phase, state size) of ``acq``'s demodulator if it is analog
    (``demod.analog``), else None.

    Parameters
    ----------
    acq : AcquisitionConfig
        The acquisition configuration (its demodulator).
    """
    d = acq.demod
    if not d.is_analog:
        return None
    return type(d).analog_stage, d, d.analog_phase(acq), d.analog_state_size()
