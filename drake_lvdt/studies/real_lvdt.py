"""``drake-lvdt real-lvdt``: a real LVDT from its published figures, through the chain.

The sensor is the Schaevitz E100 (``sensor/cards/schaevitz_e100.toml``, its sources in the
card): its datasheet figures (``E100_FIGURES``) fit the model's couplings
(``sensor.datasheet_fit.fit_lvdt``; the coils, which the sources do not give, stay at the
dissertation's values), and the card's model is compared with every figure the sources give
(``rows``: the figure, the datasheet's value, its tolerance, the model's, whether it is
within); a figure the sources do not give is listed with the model's value and ``within``
null. Then the acquisition chain runs with the card at the sensor's own 2.5 kHz: every
demodulator reads the real chain's codes with the rod held at five positions over the
sensor's +-0.1 in (``open_loop.estimates_at_rest``), no injected noise, the ADCs'
gain and offset errors zero; the chain's range converter and filter are kept (the E100's
secondaries peak at 2.4 V, inside the converter's +-4.5 V input range), and eq. 4.9's r_max
is the sensor's own 0.2667 (the card's ``acquisition.full_scale_ratio``). The actuator's
+-3.74 in rod does not fit the E100's stroke, so there is no closed loop.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from drake_lvdt.config import LoopConfig
from drake_lvdt.sensor.datasheet_fit import DatasheetFigures, fit_lvdt, model_figures
from drake_lvdt.studies.options import writable_dir
from drake_lvdt.studies.study import Study

CARD = Path(__file__).resolve().parents[1] / "sensor" / "cards" / "schaevitz_e100.toml"
SENSOR = "Schaevitz (Measurement Specialties / TE Connectivity) E100 AC LVDT, +-0.100 in"
SOURCE = ("Analog Devices AD698 data sheet rev. B, p. 10, 'Determining LVDT Sensitivity' and "
          "Figure 19 (E100 at 3 V rms: VA 1.71 V rms, VB 0.99 V rms at +100 mils, 2.4 mV/V/mil); "
          "Analog Devices AD598 data sheet rev. A, p. 7, step 9 (E100: 2.4 mV/V/mil, VA + VB = "
          "2.70 V at VPRI = 3 V, +-0.1 in)")
#: The E100's figures in the sources (voltages rms); the frequency is assumed (card).
E100_FIGURES = DatasheetFigures(excitation_rms_v=3.0, excitation_hz=2500.0, stroke_in=0.1,
                                va_full_scale_rms_v=1.71, vb_full_scale_rms_v=0.99,
                                sensitivity_mv_per_v_per_mil=2.4)
#: The sum VA + VB at null (AD598 p. 7), a figure the fit does not use: a check.
E100_SUM_AT_NULL_RMS_V = 2.70
POSITIONS_IN = (-0.1, -0.05, 0.0, 0.05, 0.1)
FRAMES = 4


#: Decimals the sources print each figure with: they state no tolerance, so the printed
#: value, +- half a unit of its last digit, is all they say.
PRINTED_DECIMALS = {"sensitivity_mv_per_v_per_mil": 1, "va_full_scale_rms_v": 2,
                    "vb_full_scale_rms_v": 2, "sum_at_null_rms_v": 2}


def printed_tolerance(decimals: int) -> float:
    """Half a unit of the last of ``decimals`` printed decimals."""
    return 0.5 * 10.0 ** -decimals


def load_card(path=None):
    """The loop configuration of a model card (TOML, ``--config`` format)."""
    from drake_lvdt.config_io import load_toml
    from drake_lvdt.validation import ParameterError

    from drake_lvdt.validation import read_text

    path = CARD if path is None else Path(path)
    if not path.is_file():
        raise ParameterError("--card", str(path), "is invalid: no such file", None)
    return load_toml(read_text(path, "--card"), source=str(path))


def comparison_rows(lvdt) -> list[dict]:
    """The card's model against every figure: the sources' (within their printed precision)
    and those the sources do not give (``datasheet`` and ``within`` null)."""
    from drake_lvdt.sensor.phasor import solve_steady_state

    model = model_figures(lvdt, E100_FIGURES.load_ohm)
    null = solve_steady_state(0.0, "meter", lvdt, meter_ohm=E100_FIGURES.load_ohm)
    va0, vb0 = np.abs(null.secondary_voltages_v) / np.sqrt(2.0)
    model["sum_at_null_rms_v"] = float(va0 + vb0)
    model["null_voltage_rms_v"] = float(abs(va0 - vb0))
    given = dict(E100_FIGURES.given(), sum_at_null_rms_v=E100_SUM_AT_NULL_RMS_V)
    rows = []
    for name in ("sensitivity_mv_per_v_per_mil", "va_full_scale_rms_v", "vb_full_scale_rms_v",
                 "sum_at_null_rms_v", "phase_shift_deg", "null_voltage_rms_v",
                 "primary_impedance_ohm", "primary_phase_deg", "secondary_impedance_ohm",
                 "secondary_phase_deg"):
        d = given.get(name)
        tol = None if d is None else printed_tolerance(PRINTED_DECIMALS[name])
        rows.append({"figure": name, "datasheet": d, "tolerance": tol,
                     "model": float(model[name]),
                     "within": None if d is None else bool(abs(model[name] - d) <= tol)})
    return rows


def chain_errors(cfg) -> dict:
    """{demodulator: {"positions_in", "error_pct_fs", "linearity_pct_fs"}}: each
    demodulator's mean reading minus the true rod at ``POSITIONS_IN`` (% of the stroke), and
    its best-straight-line nonlinearity (the largest deviation from the least-squares line
    through the readings, % of the stroke)."""
    from drake_lvdt.demod import DEMODULATORS
    from drake_lvdt.open_loop import estimates_at_rest

    acq = cfg.acquisition
    estimators = {n: DEMODULATORS.default(n) for n in DEMODULATORS.names()}
    est = estimates_at_rest(acq, POSITIONS_IN, FRAMES, list(range(len(POSITIONS_IN))),
                            estimators)
    x = np.array(POSITIONS_IN)
    out = {}
    for name, readings in est.items():
        m = np.nanmean(readings, axis=1)
        line = np.polyval(np.polyfit(x, m, 1), x)
        out[name] = {"positions_in": list(x), "error_pct_fs": list((m - x) / acq.lvdt.stroke_in
                                                                   * 100.0),
                     "linearity_pct_fs": float(np.max(np.abs(m - line)) / acq.lvdt.stroke_in
                                               * 100.0)}
    return out


def run_real_lvdt(out: Path, card=None) -> dict:
    """The fit, the comparison and the chain; writes ``real_lvdt.json`` and
    ``real_lvdt.md``. ``card``: a model card's path, or its loaded configuration."""
    cfg = card if isinstance(card, LoopConfig) else load_card(card)
    fitted, residuals = fit_lvdt(E100_FIGURES, prior=cfg.acquisition.lvdt)
    rows = comparison_rows(cfg.acquisition.lvdt)
    doc = {"sensor": SENSOR, "source": SOURCE, "rows": rows,
           "fit": {"free": ["coupling_min", "coupling_max"],
                   "coupling_min": fitted.coupling_min, "coupling_max": fitted.coupling_max,
                   "residuals": residuals},
           "chain": chain_errors(cfg)}
    out = Path(out)
    (out / "real_lvdt.json").write_text(json.dumps(doc, indent=1, default=lambda o: o.item())
                                        + "\n")
    md = real_lvdt_markdown(doc)
    (out / "real_lvdt.md").write_text(md)
    return {**doc, "markdown": md}


def real_lvdt_markdown(doc: dict) -> str:
    from drake_lvdt.demod import DEMODULATORS

    def f(v, spec="{:.4g}"):
        return "-" if v is None else spec.format(v)

    lines = [f"# {doc['sensor']}", "", f"Source: {doc['source']}.", "",
             "| figure | datasheet | tolerance | model | within |", "|---|---|---|---|---|"]
    for r in doc["rows"]:
        within = "-" if r["within"] is None else ("yes" if r["within"] else "no")
        lines.append(f"| {r['figure']} | {f(r['datasheet'])} | {f(r['tolerance'])} | "
                     f"{f(r['model'])} | {within} |")
    fit = doc["fit"]
    lines += ["", f"Fit (couplings free): coupling_min {fit['coupling_min']:.6f}, "
              f"coupling_max {fit['coupling_max']:.6f}; residuals "
              + ", ".join(f"{k} {v['residual']:+.1e}" for k, v in fit["residuals"].items()),
              "", "The chain at 2.5 kHz, rod held, no injected noise: error % of the stroke at "
              + ", ".join(f"{x:+g}" for x in POSITIONS_IN) + " in, and best-straight-line "
              "nonlinearity:", "", "| demodulator | error [% FS] | nonlinearity [% FS] |",
              "|---|---|---|"]
    for name, c in doc["chain"].items():
        lines.append(f"| {DEMODULATORS[name].label} | "
                     + " / ".join(f"{e:+.3f}" for e in c["error_pct_fs"])
                     + f" | {c['linearity_pct_fs']:.3f} |")
    return "\n".join(lines) + "\n"


# --- the command --------------------------------------------------------------------------

class RealLvdt(Study, name="real-lvdt",
               help="a real LVDT's model card against its datasheet's figures, and every "
                    "demodulator on it"):
    """A real LVDT (its model card) against its datasheet's figures, through the chain."""

    def add_arguments(self, p) -> None:
        p.add_argument("--out", default="results/real_lvdt", help="output folder")
        p.add_argument("--card", default=None, metavar="FILE",
                       help="model card (TOML; default "
                            "drake_lvdt/sensor/cards/schaevitz_e100.toml)")

    def run(self, args) -> int:
        card = load_card(args.card)
        out = writable_dir("--out", args.out)
        res = run_real_lvdt(out, card)
        print(res["markdown"])
        print(f"wrote {out / 'real_lvdt.json'} and {out / 'real_lvdt.md'}")
        return 0
