"""Independent steady-state (phasor + DC) solution of the LVDT, filter and converter.

This is the frequency-domain check of the Drake time-domain simulation: same circuit, other
method. With sinusoidal excitation ``v_exc = sqrt(2) V sin(wt)`` every node is a phasor
(peak value, angle relative to the excitation) plus, with the range converter attached, a DC
part set by the converter's reference current flowing back into the filter node.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drake_lvdt.sensor.lvdt import LvdtParams, check_core_position, inductance_matrix
from drake_lvdt.sensor.range_converter import RangeConverterParams, transfer_coefficients
from drake_lvdt.validation import ParameterError

METER_RESISTANCE_OHM = 10e6  # the SPICE "R_METER" of Section 2.1.2 (Fluke input resistance)


@dataclass(frozen=True)
class SteadyState:
    """Phasors are complex peak values; angles are relative to the excitation voltage.

    Parameters
    ----------
    primary_current_a : complex
        Primary current phasor, complex peak A.
    secondary_voltages_v : np.ndarray
        Secondary voltage phasors at the LVDT terminals (the filter input), complex peak V,
        channels A and B.
    filter_output_v : np.ndarray | None
        Filter output (capacitor) voltage phasors, complex peak V, A and B; None for the meter
        load.
    filter_output_dc_v : np.ndarray | None
        DC part of the filter output voltages, V, A and B; None for the meter load.
    converter_output_v : np.ndarray | None
        Range converter output phasors, complex peak V, A and B; None unless the load is the
        converter.
    converter_output_dc_v : np.ndarray | None
        DC part of the range converter outputs, V, A and B; None unless the load is the converter.
    """

    primary_current_a: complex
    secondary_voltages_v: np.ndarray  # at the LVDT terminals (filter input), complex, 2
    filter_output_v: np.ndarray | None = None  # complex, 2
    filter_output_dc_v: np.ndarray | None = None
    converter_output_v: np.ndarray | None = None  # complex, 2
    converter_output_dc_v: np.ndarray | None = None

    @staticmethod
    def rms(phasor) -> np.ndarray:
        """The rms value of a complex peak phasor (or an array of them).

        Parameters
        ----------
        phasor : complex or numpy.ndarray
            Complex peak value(s).
        """
        return np.abs(phasor) / np.sqrt(2.0)

    @staticmethod
    def phase_deg(phasor) -> np.ndarray:
        """The angle of a phasor (or an array of them), deg.

        Parameters
        ----------
        phasor : complex or numpy.ndarray
            Complex peak value(s).
        """
        return np.degrees(np.angle(phasor))


def solve_steady_state(x: float, load: str = "meter", lvdt: LvdtParams = LvdtParams(),
                       flt=None,
                       converter: RangeConverterParams = RangeConverterParams(),
                       meter_ohm: float = METER_RESISTANCE_OHM) -> SteadyState:
    """Steady state at fixed core position x for load in {"meter", "filter", "converter"}.

    "meter": secondaries into ``meter_ohm`` (Tables 2.4, 2.6); "filter": the RC filter with
    ``meter_ohm`` across each capacitor (Tables 2.9, 2.10); "converter": the filter loaded by
    the range converter's input (Table 3.5).

    Parameters
    ----------
    x : float
        Normalised core position, -1..+1.
    load : str
        The secondaries' load: "meter" (``meter_ohm`` across each secondary), "filter" (the RC
        filter with ``meter_ohm`` across each capacitor) or "converter" (the filter loaded by the
        range converter's input).
    lvdt : LvdtParams
        The LVDT.
    flt : TransientFilterParams or None
        The simplified RC filter (``transient_filter.TransientFilterParams``), needed by the
        "filter" and "converter" loads (None refused there).
    converter : RangeConverterParams
        The range converter (used for the "converter" load).
    meter_ohm : float
        Input resistance of the meter on the secondaries or the filter capacitors, ohm.
    """
    check_core_position(x)
    w = lvdt.omega_rad_s
    z_coils = np.diag(lvdt.resistances_ohm) + 1j * w * inductance_matrix(x, lvdt)
    v_exc = np.sqrt(2.0) * lvdt.excitation_rms_v  # phasor reference, angle 0
    if load == "meter":
        # unknowns [i_p, i_a, i_b]; secondary: v = -R_m i (current into the meter is -i)
        a = z_coils.copy()
        a[1, 1] += meter_ohm
        a[2, 2] += meter_ohm
        i = np.linalg.solve(a, np.array([v_exc, 0, 0], dtype=complex))
        return SteadyState(i[0], -meter_ohm * i[1:])

    if load == "filter":
        g_load, i0 = 1.0 / meter_ohm, 0.0
    elif load == "converter":
        _, _, g_load, i0 = transfer_coefficients(converter)
    else:
        raise ParameterError("load", load, "is unknown: choose 'meter', 'filter' or 'converter'")
    if flt is None:
        raise ParameterError("flt", None, f"is missing: load {load!r} needs the "
                             "simplified filter, e.g. flt=TransientFilterParams()", None)
    rf, yc = flt.resistance_ohm, 1j * w * flt.capacitance_f
    # unknowns [i_p, i_a, i_b, vc_a, vc_b]
    a = np.zeros((5, 5), dtype=complex)
    a[:3, :3] = z_coils
    for k in (1, 2):
        a[k, k] += rf          # v_k = vc_k + R_f (-i_k)
        a[k, k + 2] = -1.0
        a[k + 2, k] = 1.0      # C dvc/dt = (-i_k) - g vc  ->  (yc + g) vc + i_k = 0
        a[k + 2, k + 2] = yc + g_load
    z = np.linalg.solve(a, np.array([v_exc, 0, 0, 0, 0], dtype=complex))
    i, vc = z[:3], z[3:]
    terminal = vc - rf * i[1:]
    # DC: coils are resistors; the reference current i0 splits between g and (R_sec + R_f).
    r_dc = lvdt.resistances_ohm[1:] + rf
    vc_dc = -i0 / (g_load + 1.0 / r_dc)
    state = SteadyState(i[0], terminal, vc, vc_dc)
    if load == "converter":
        m, b, _, _ = transfer_coefficients(converter)
        state = SteadyState(i[0], terminal, vc, vc_dc, m * vc, m * vc_dc + b)
    return state
