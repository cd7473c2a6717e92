"""An LVDT's model parameters (``LvdtParams``) identified from its datasheet's figures.

A datasheet gives some of: the excitation (Vrms, Hz), the secondaries' voltages at full
stroke or the sensitivity (mV/V per 0.001 in), the primary's and a secondary's impedance
at the excitation frequency, and the output's phase shift. ``model_figures`` computes the
same figures from the model by the phasor solution (``sensor.phasor``: the coils into the
datasheet's measuring load), and ``fit_lvdt`` adjusts the parameters named free (the others
stay at the prior's) with ``scipy.optimize.least_squares`` so that they match: magnitudes
by their relative error, angles in units of 1 deg, each free parameter positive (fitted as
its logarithm; couplings in (0, 1)). It returns the parameters and every figure's residual.

Conventions (the datasheets'): the primary impedance is measured at null with the
secondaries open (the meter's load); a secondary's with the primary driven by its low
impedance source, i.e. Z_a - Z_ap^2 / Z_p; the phase shift is the angle of a secondary's
voltage against the excitation at full stroke (positive: leading).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from drake_lvdt.sensor.lvdt import LvdtParams, inductance_matrix
from drake_lvdt.sensor.phasor import METER_RESISTANCE_OHM, solve_steady_state
from drake_lvdt.validation import ParameterError, check_positive

#: The parameters a fit may free.
FREE_PARAMETERS = ("primary_inductance_h", "primary_resistance_ohm",
                   "secondary_a_inductance_h", "secondary_a_resistance_ohm",
                   "coupling_min", "coupling_max")
COUPLINGS = ("coupling_min", "coupling_max")


@dataclass(frozen=True)
class DatasheetFigures:
    """The electrical figures of a datasheet (None: not given). Voltages are rms.

    Parameters
    ----------
    excitation_rms_v : float
        Excitation of the datasheet's figures, Vrms.
    excitation_hz : float
        Excitation frequency, Hz.
    stroke_in : float
        Half-stroke (full scale), in.
    va_full_scale_rms_v : float | None
        Secondary A's voltage at full stroke, Vrms; None: not given.
    vb_full_scale_rms_v : float | None
        Secondary B's voltage at full stroke, Vrms; None: not given.
    sensitivity_mv_per_v_per_mil : float | None
        Sensitivity, mV of (Va - Vb) per V of excitation per 0.001 in; None: not given.
    primary_impedance_ohm : float | None
        Magnitude of the primary's impedance at null, secondaries open, ohm; None: not given.
    primary_phase_deg : float | None
        Angle of the primary's impedance, deg; None: not given.
    secondary_impedance_ohm : float | None
        Magnitude of a secondary's impedance with the primary driven, ohm; None: not given.
    secondary_phase_deg : float | None
        Angle of a secondary's impedance, deg; None: not given.
    phase_shift_deg : float | None
        Angle of a secondary's voltage against the excitation at full stroke (positive: leading),
        deg; None: not given.
    load_ohm : float
        The datasheet's measuring load on the secondaries, ohm.
    """

    excitation_rms_v: float
    excitation_hz: float
    stroke_in: float
    va_full_scale_rms_v: float | None = None
    vb_full_scale_rms_v: float | None = None
    sensitivity_mv_per_v_per_mil: float | None = None
    primary_impedance_ohm: float | None = None
    primary_phase_deg: float | None = None
    secondary_impedance_ohm: float | None = None
    secondary_phase_deg: float | None = None
    phase_shift_deg: float | None = None
    load_ohm: float = METER_RESISTANCE_OHM

    def __post_init__(self):
        check_positive("excitation_rms_v", self.excitation_rms_v, "Vrms")
        check_positive("excitation_hz", self.excitation_hz, "Hz")
        check_positive("stroke_in", self.stroke_in, "in")
        check_positive("load_ohm", self.load_ohm, "ohm")

    def given(self) -> dict:
        """{figure: value} of the figures the datasheet gives."""
        skip = {"excitation_rms_v", "excitation_hz", "stroke_in", "load_ohm"}
        return {f.name: getattr(self, f.name) for f in fields(self)
                if f.name not in skip and getattr(self, f.name) is not None}


def model_figures(lvdt: LvdtParams, load_ohm: float = METER_RESISTANCE_OHM) -> dict:
    """Every figure of ``DatasheetFigures`` computed from the model ``lvdt``.

    Parameters
    ----------
    lvdt : LvdtParams
        The LVDT model.
    load_ohm : float
        Measuring load on the secondaries, ohm.
    """
    full = solve_steady_state(1.0, "meter", lvdt, meter_ohm=load_ohm)
    va, vb = full.secondary_voltages_v
    w = lvdt.omega_rad_s
    z = np.diag(lvdt.resistances_ohm) + 1j * w * inductance_matrix(0.0, lvdt)
    zs = z[1, 1] - z[1, 0] ** 2 / z[0, 0]
    null = solve_steady_state(0.0, "meter", lvdt, meter_ohm=load_ohm)
    zp = np.sqrt(2.0) * lvdt.excitation_rms_v / null.primary_current_a
    rms = 1.0 / np.sqrt(2.0)
    mils = lvdt.stroke_in * 1000.0
    return {"va_full_scale_rms_v": abs(va) * rms, "vb_full_scale_rms_v": abs(vb) * rms,
            "sensitivity_mv_per_v_per_mil": (abs(va) - abs(vb)) * rms * 1000.0
            / (lvdt.excitation_rms_v * mils),
            "primary_impedance_ohm": abs(zp), "primary_phase_deg": math.degrees(np.angle(zp)),
            "secondary_impedance_ohm": abs(zs),
            "secondary_phase_deg": math.degrees(np.angle(zs)),
            "phase_shift_deg": math.degrees(np.angle(va))}


def _residual(name: str, model: float, datasheet: float) -> float:
    if name.endswith("_deg"):
        return model - datasheet                        # in units of 1 deg
    return (model - datasheet) / datasheet


def fit_lvdt(figures: DatasheetFigures, free=COUPLINGS, prior: LvdtParams = LvdtParams()):
    """(fitted ``LvdtParams``, {figure: {"datasheet", "model", "residual"}}): the ``free``
    parameters of ``prior`` (its excitation and stroke replaced by the datasheet's) fitted to
    the figures the datasheet gives. Refused if there are fewer figures than free
    parameters. The secondaries are taken as a matched pair (B's coil is A's).

    Parameters
    ----------
    figures : DatasheetFigures
        The datasheet's figures.
    free : tuple of str
        Names of the ``LvdtParams`` fields fitted (from ``FREE_PARAMETERS``).
    prior : LvdtParams
        The starting parameters; those not free are kept (the excitation and stroke are the
        datasheet's).
    """
    from scipy.optimize import least_squares

    for name in free:
        if name not in FREE_PARAMETERS:
            raise ParameterError("free", name, "is invalid: choose from "
                                 + ", ".join(FREE_PARAMETERS))
    given = figures.given()
    if len(given) < len(free):
        raise ParameterError("figures", sorted(given), f"are too few for {len(free)} free "
                             "parameters")
    base = replace(prior, excitation_rms_v=figures.excitation_rms_v,
                   excitation_hz=figures.excitation_hz, stroke_in=figures.stroke_in)

    def params(p):
        values = {}
        for name, v in zip(free, p):
            values[name] = 1.0 / (1.0 + math.exp(-v)) if name in COUPLINGS else math.exp(v)
        for a, b in (("secondary_a_inductance_h", "secondary_b_inductance_h"),
                     ("secondary_a_resistance_ohm", "secondary_b_resistance_ohm")):
            if a in values:
                values[b] = values[a]
        return replace(base, **values)

    def residuals(p):
        try:
            model = model_figures(params(p), figures.load_ohm)
        except ParameterError:                          # an invalid coupling pair
            return np.full(len(given), 1e3)
        return np.array([_residual(k, model[k], v) for k, v in given.items()])

    def start(name):
        v = getattr(base, name)
        return math.log(v / (1.0 - v)) if name in COUPLINGS else math.log(v)

    fit = least_squares(residuals, [start(n) for n in free], xtol=1e-12, ftol=1e-12)
    lvdt = params(fit.x)
    model = model_figures(lvdt, figures.load_ohm)
    report = {k: {"datasheet": v, "model": model[k], "residual": _residual(k, model[k], v)}
              for k, v in given.items()}
    return lvdt, report
