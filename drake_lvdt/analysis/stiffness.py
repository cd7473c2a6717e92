"""Dynamic stiffness of the closed loop, |H / theta| [in lbf / rad] from DC to 100 Hz: an
external hinge moment H on the surface against the surface angle it causes, per controller
and flight condition (``sampled_data.dynamic_stiffness``: exact for the sampled-data loop at
the sampling instants). ``analyze``, ``envelope`` and ``robustness`` report it with these
functions: the curves at 0 deg trim and nominal parameters (ideal sensor, or a given sensor
model), a table at a few frequencies, the ratio to ``pid_tuned`` over 1-10 Hz, a figure.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from drake_lvdt.actuator.aero import CONDITIONS
from drake_lvdt.analysis.linearize import linearize_actuator
from drake_lvdt.analysis.sampled_data import SensorModel, build_sampled_loop, dynamic_stiffness
from drake_lvdt.control import CONTROLLERS
from drake_lvdt.plots import save, subplots

#: DC and 31 log-spaced points from 0.1 to 100 Hz.
FREQS_HZ = (0.0,) + tuple(float(f) for f in np.round(np.logspace(-1, 2, 31), 4))
#: The frequencies of the tables.
TABLE_HZ = (0.0, 1.0, 5.0, 10.0, 100.0)
REFERENCE = "pid_tuned"
BAND_HZ = (1.0, 10.0)


def _finite(v):
    return None if v is None or not math.isfinite(v) else float(v)


def curve(loop, label: dict, freqs=FREQS_HZ) -> dict:
    """One loop's |H / theta| at ``freqs``, with ``label``'s keys (controller, condition, ...)
    and whether the loop is stable.

    Parameters
    ----------
    loop : SampledDataLoop
        The sampled-data loop (``sampled_data.build_sampled_loop``).
    label : dict
        The row's identifying keys and values (controller, condition, trim_deg, sensor), copied
        into it.
    freqs : sequence of float
        The frequencies, Hz (0 for the static stiffness).
    """
    k = dynamic_stiffness(loop, freqs)
    return dict(label, stable=bool(loop.is_stable()), freq_hz=list(freqs),
                stiffness_inlb_per_rad=[_finite(v) for v in k])


def curves(actuator, controllers, conditions, sensor: SensorModel = SensorModel("ideal"),
           trim_deg: float = 0.0) -> list[dict]:
    """Per condition and controller (given by name or as parameters): the curve at
    ``trim_deg``, the actuator's nominal parameters.

    Parameters
    ----------
    actuator : ActuatorParams
        The actuator, nominal parameters (its flight condition replaced by each of ``conditions``).
    controllers : sequence of str or Controller
        The controllers, by name (their defaults) or as parameters.
    conditions : sequence of str
        The flight conditions, names of ``aero.CONDITIONS``.
    sensor : SensorModel
        The sensor model of every loop.
    trim_deg : float
        The trim's surface angle, deg.
    """
    out = []
    for condition in conditions:
        plant = linearize_actuator(replace(actuator, condition=CONDITIONS[condition]), trim_deg)
        for c in controllers:
            params = CONTROLLERS.default(c) if isinstance(c, str) else c
            out.append(curve(build_sampled_loop(plant, params, sensor),
                             {"controller": CONTROLLERS.name_of(params),
                              "condition": condition, "trim_deg": trim_deg,
                              "sensor": sensor.name}))
    return out


def at(row: dict, f_hz: float) -> float | None:
    """The curve at ``f_hz`` (log-interpolated between its points; DC as is).

    Parameters
    ----------
    row : dict
        One curve of :func:`curve` (``freq_hz`` increasing from 0, ``stiffness_inlb_per_rad``).
    f_hz : float
        The frequency, Hz, >= 0 (0: the static stiffness as is; else within the curve's nonzero
        frequencies).
    """
    f = np.array(row["freq_hz"])
    k = np.array([np.nan if v is None else v for v in row["stiffness_inlb_per_rad"]])
    if f_hz == 0.0:
        return row["stiffness_inlb_per_rad"][0]
    return _finite(float(np.exp(np.interp(math.log(f_hz), np.log(f[1:]), np.log(k[1:])))))


def ratios(rows: list[dict], reference: str = REFERENCE, band=BAND_HZ) -> list[dict]:
    """Per row: the smallest ratio over ``band`` of its stiffness to ``reference``'s at the
    same condition (None where either loop is unstable: a stiffness of an unstable loop
    means nothing).

    Parameters
    ----------
    rows : list[dict]
        The curves of :func:`curves`.
    reference : str
        The controller whose curve at the same condition and sensor is the denominator.
    band : tuple of float
        The band (low, high) the smallest ratio is taken over, Hz.
    """
    refs = {(r["condition"], r["sensor"]): r for r in rows if r["controller"] == reference}
    out = []
    for r in rows:
        ref = refs.get((r["condition"], r["sensor"]))
        f = np.array(r["freq_hz"])
        sel = (f >= band[0]) & (f <= band[1])
        value = None
        if ref is not None and ref["stable"] and r["stable"]:
            value = float(np.min(np.array(r["stiffness_inlb_per_rad"], float)[sel]
                                 / np.array(ref["stiffness_inlb_per_rad"], float)[sel]))
        out.append({"controller": r["controller"], "condition": r["condition"],
                    "sensor": r["sensor"], f"min_ratio_to_{reference}_1_10_hz": value,
                    "at_5_hz_inlb_per_rad": at(r, 5.0)})
    return out


def markdown(rows: list[dict], title: str = "Dynamic stiffness") -> str:
    """A table of |H / theta| at ``TABLE_HZ`` and the 1-10 Hz ratio to ``pid_tuned``.

    Parameters
    ----------
    rows : list[dict]
        The curves of :func:`curves` (the first one's ``trim_deg`` is the table's).
    title : str
        The table's heading.
    """
    ratio = {(r["controller"], r["condition"], r["sensor"]):
             r[f"min_ratio_to_{REFERENCE}_1_10_hz"] for r in ratios(rows)}
    lines = [f"## {title}", "",
             "|H / theta| [in lbf / rad], an external hinge moment against the surface angle, "
             f"{rows[0]['trim_deg']:+g} deg trim, nominal parameters; the last column the "
             f"smallest ratio to `{REFERENCE}` over 1-10 Hz (- where either loop is "
             "unstable).", "",
             "| condition | controller | sensor | stable | "
             + " | ".join(f"{f:g} Hz" for f in TABLE_HZ) + f" | min / {REFERENCE} 1-10 Hz |",
             "|---|---|---|---|" + "---|" * len(TABLE_HZ) + "---|"]
    for r in rows:
        cells = []
        for f in TABLE_HZ:
            v = at(r, f)
            cells.append("inf" if v is None and f == 0.0 else "-" if v is None else f"{v:.3g}")
        q = ratio[(r["controller"], r["condition"], r["sensor"])]
        lines.append(f"| {r['condition']} | {r['controller']} | {r['sensor']} | "
                     f"{'yes' if r['stable'] else 'no'} | " + " | ".join(cells)
                     + f" | {'-' if q is None else f'{q:.2f}'} |")
    return "\n".join(lines) + "\n"


def figure(rows: list[dict], path):
    """|H / theta| against frequency, a panel per condition (dotted: unstable loop).

    Parameters
    ----------
    rows : list[dict]
        The curves of :func:`curves`.
    path : str or Path
        The image file to write (``plots.save``).
    """
    conditions = list(dict.fromkeys(r["condition"] for r in rows))
    fig, axes = subplots(1, len(conditions), squeeze=False, sharey=True,
                         figsize=(3.4 * len(conditions) + 0.6, 3.4))
    for ax, c in zip(axes[0], conditions):
        for r in (r for r in rows if r["condition"] == c):
            f = np.array(r["freq_hz"][1:])
            k = np.array([np.nan if v is None else v for v in r["stiffness_inlb_per_rad"][1:]])
            entry = CONTROLLERS[r["controller"]]
            ax.loglog(f, k, color=entry.color, lw=1, ls="-" if r["stable"] else ":",
                      label=r["controller"] if r["sensor"] == "ideal"
                      else f"{r['controller']} ({r['sensor']})")
        ax.axvspan(*BAND_HZ, color="0.92")
        ax.set_title(c, fontsize=9)
        ax.set_xlabel("f [Hz]")
        ax.grid(alpha=0.3, which="both")
    axes[0][0].set_ylabel("|H / theta| [in lbf / rad]")
    axes[0][0].legend(fontsize=6)
    fig.suptitle("Dynamic stiffness (dotted: unstable loop; shaded: 1-10 Hz)")
    return save(fig, path)
