"""Where an injected noise's rms is read: its size at a point of the circuit per unit of
``NoiseParams.rms_v``.

The dissertation quotes each noise level in Vrms (Sections 4.4.2-4.4.3, Fig. 4.13) without
saying where it was measured. ``NoiseParams.rms_v`` is defined at the source (the series
voltage source) or at the channel node (the node-current source, ``sensor.noise``); the same
noise read elsewhere has another rms, because the LVDT secondary and the filter shape it:

* ``"source"``: ``NoiseParams``' own definition (gain 1);
* ``"pin"``: the pin node between the LVDT and the filter, u of ``frontends.frame_front_end``'s nodal
  formulation (for the node current, the definition point: gain 1);
* ``"filter_output"``: the filter's output node, the range converter's input.

Each is computed like ``frontends.frame_front_end.node_noise_gain``: the circuit at mid-stroke, its
state's stationary covariance on the hold grid (P = Phi P Phi' + Gamma Q Gamma', scipy's
discrete Lyapunov solver) and the point's variance averaged over 32 midpoints of the hold (a
scope's time average). ``tests/test_chapter4_identification.py`` checks it against the
spectral integral of |H(f)|^2 times the held sequence's spectrum.
"""

from __future__ import annotations

import functools

import numpy as np

from drake_lvdt.validation import check_choice, check_positive

NOISE_POINTS = ("source", "pin", "filter_output")


def noise_level_gain(injection: str, channels: str, hold_s: float, point: str,
                     acq=None) -> float:
    """RMS at ``point`` (channel A) per unit ``NoiseParams.rms_v`` of a noise injected as
    ``injection`` (``series_voltage`` or ``node_current``) into ``channels`` (``independent``
    or ``common``), held ``hold_s`` [s], in the chain ``acq`` (an ``AcquisitionConfig``; None:
    the default chain's LVDT, filter and range converter).

    Parameters
    ----------
    injection : str
        "series_voltage" or "node_current".
    channels : str
        "independent" or "common".
    hold_s : float
        Zero-order hold of the noise sequence, s.
    point : str
        Where the rms is read: "source", "pin" or "filter_output".
    acq : AcquisitionConfig or None
        The chain (its LVDT, filter and range converters); None: the default chain.
    """
    from drake_lvdt.config import AcquisitionConfig
    from drake_lvdt.sensor.noise import CHANNELS, INJECTIONS

    check_choice("injection", injection, INJECTIONS)
    check_choice("channels", channels, CHANNELS)
    check_positive("hold_s", hold_s, "s")
    check_choice("point", point, NOISE_POINTS)
    acq = AcquisitionConfig() if acq is None else acq
    return _gain(acq.lvdt, acq.transient_filter, acq.range_converters, injection, channels,
                 float(hold_s), point)


@functools.lru_cache(maxsize=256)
def _gain(lvdt, flt, converters, injection, channels, hold_s, point) -> float:
    if point == "source" or (point == "pin" and injection == "node_current"):
        return 1.0
    per_source = _rms_per_source(lvdt, flt, converters, injection, channels, hold_s, point)
    if injection == "series_voltage":
        return per_source
    # node_current: rms_v is the pin's rms, so one unit of rms_v is 1 / (pin per source) A
    pin = _rms_per_source(lvdt, flt, converters, injection, channels, hold_s, "pin")
    return per_source / pin


def _rms_per_source(lvdt, flt, converters, injection, channels, hold_s, point) -> float:
    """RMS at ``point`` per unit rms of the source (V or A)."""
    from scipy.linalg import solve_discrete_lyapunov

    from drake_lvdt.frontends.frame_front_end import circuit_matrices, state_layout
    from drake_lvdt.numerics import lti
    from drake_lvdt.sensor.range_converter import converter_lines

    load = converter_lines(converters)[1]
    a, b = circuit_matrices(0.0, 0.0, lvdt, flt, load, noise_injection=injection)
    nc, rows = state_layout(flt)
    a, b = a[:nc, :nc], b[:nc]
    phi, gamma = lti.zoh(a, b, hold_s)
    q = np.ones((2, 2)) if channels == "common" else np.eye(2)
    p = solve_discrete_lyapunov(phi, gamma @ q @ gamma.T)
    c, d = np.zeros(nc), np.zeros(2)
    if point == "pin":
        g1 = flt.ladder()[0]
        c[3], c[1] = 1.0, -1.0 / g1          # u = v_first - i_coil / G_1 (+ n / G_1)
        if injection == "node_current":
            d[0] = 1.0 / g1
    else:
        c[rows[0]] = 1.0
    points = 32
    var = 0.0
    for tau in (np.arange(points) + 0.5) * hold_s / points:
        phi_t, gamma_t = lti.zoh(a, b, tau)
        cz, dn = c @ phi_t, c @ gamma_t + d
        var += (cz @ p @ cz + dn @ q @ dn) / points
    return float(np.sqrt(var))
