"""The uncertainty set of ``drake-lvdt robustness``: what a real actuator and its controller
vary, one row per parameter of ``uncertainty.csv`` beside this module (or a user's file of the
same columns: parameter, low, high, nominal, unit, source), each range cited or marked
assumed in its ``source``.

A point of the set is a dict {parameter: value}. It is applied to a loop by
``actuator_at`` (bulk modulus, flow gain, null pressure gain, supply pressure with the same
valve, friction), ``io_at`` (the computation delay and the pressure reading's gain, in the
sampled-data analysis) and ``controller_at`` (the same two on a controller that models them,
for the hybrid loop). The trims to the stops and the flight conditions are the grid's, not
the box's.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, replace
from pathlib import Path

from drake_lvdt.validation import ParameterError, is_number

DEFAULT_FILE = Path(__file__).with_name("uncertainty.csv")
COLUMNS = ("parameter", "low", "high", "nominal", "unit", "source")
#: The parameters a row may name, and the unit each must be given in.
PARAMETERS = {"computation_delay_s": "s", "bulk_modulus_psi": "psi", "flow_gain_scale": "-",
              "null_pressure_gain_ratio": "-", "pressure_gain_scale": "-",
              "supply_pressure_psi": "psi", "coulomb_friction_lbf": "lbf"}
#: Parameters the linear model cannot see (Coulomb friction is removed for the linearisation,
#: ``analysis.linearize``): varied in the hybrid confirmations only.
HYBRID_ONLY = ("coulomb_friction_lbf",)
#: Parameters of the plant (each new value needs a new trim and linearisation).
PLANT = ("bulk_modulus_psi", "flow_gain_scale", "null_pressure_gain_ratio",
         "supply_pressure_psi")


@dataclass(frozen=True)
class Range:
    parameter: str
    low: float
    high: float
    nominal: float
    unit: str
    source: str


@dataclass(frozen=True)
class UncertaintySet:
    """The box: one ``Range`` per parameter."""

    ranges: tuple

    def __post_init__(self):
        names = [r.parameter for r in self.ranges]
        if len(set(names)) != len(names):
            raise ParameterError("uncertainty set", names, "is invalid: a parameter appears "
                                 "twice")

    @property
    def names(self) -> tuple:
        return tuple(r.parameter for r in self.ranges)

    def range(self, name: str) -> Range:
        return next(r for r in self.ranges if r.parameter == name)

    def linear_names(self) -> tuple:
        """The box's dimensions the linear analysis varies."""
        return tuple(n for n in self.names if n not in HYBRID_ONLY)

    def nominal(self) -> dict:
        return {r.parameter: r.nominal for r in self.ranges}

    def corners(self, names) -> list[dict]:
        """Every corner of the box over ``names`` (the others at their nominal values)."""
        lists = [(self.range(n).low, self.range(n).high) for n in names]
        return [dict(self.nominal(), **dict(zip(names, values)))
                for values in itertools.product(*lists)]

    def bounds(self, names) -> list[tuple]:
        return [(self.range(n).low, self.range(n).high) for n in names]


def load(path=None) -> UncertaintySet:
    """The set in ``path`` (default ``uncertainty.csv`` beside this module); every row is
    checked (known parameter and unit, low <= nominal <= high, a source), else
    ``ParameterError`` naming the row."""
    from drake_lvdt.tolerance.model import table_records

    path = DEFAULT_FILE if path is None else Path(path)
    return UncertaintySet(tuple(_row(rec, where)
                                for where, rec in table_records(path, COLUMNS, "--uncertainty")))


def _row(row: dict, line: str) -> Range:
    name = row["parameter"]
    where = f"{line} ({name})"
    if name not in PARAMETERS:
        raise ParameterError(where, name, "is not a parameter: choose one of "
                             + ", ".join(PARAMETERS))
    if row["unit"] != PARAMETERS[name]:
        raise ParameterError(where, row["unit"], f"is invalid: the unit is {PARAMETERS[name]}")
    values = []
    for key in ("low", "high", "nominal"):
        try:
            values.append(float(row[key]))
        except ValueError:
            raise ParameterError(f"{where} {key}", row[key], "is not a number") from None
        if not is_number(values[-1]):
            raise ParameterError(f"{where} {key}", row[key], "is not a finite number")
    low, high, nominal = values
    if not low <= nominal <= high:
        raise ParameterError(where, (low, nominal, high),
                             "is invalid: needs low <= nominal <= high", row["unit"])
    if not row["source"].strip():
        raise ParameterError(where, "", "needs a source (a citation, or 'assumed: ...')")
    return Range(name, low, high, nominal, row["unit"], row["source"])


def actuator_at(base, point: dict):
    """``base`` (an ``ActuatorParams``) at the point: the same valve at the point's supply
    pressure (``rated_flow_gpm`` and ``null_pressure_gain_ratio`` are rating values), its
    flow gain scaled, the point's bulk modulus, null pressure gain and friction."""
    changes = {}
    if "bulk_modulus_psi" in point:
        changes["bulk_modulus_psi"] = float(point["bulk_modulus_psi"])
    if "flow_gain_scale" in point:
        changes["rated_flow_gpm"] = base.rated_flow_gpm * float(point["flow_gain_scale"])
    if "null_pressure_gain_ratio" in point:
        changes["null_pressure_gain_ratio"] = float(point["null_pressure_gain_ratio"])
    if "supply_pressure_psi" in point:
        changes["supply_pressure_psi"] = float(point["supply_pressure_psi"])
    if "coulomb_friction_lbf" in point:
        changes["coulomb_friction_lbf"] = float(point["coulomb_friction_lbf"])
    return replace(base, **changes)


def io_at(io, point: dict):
    """A ``LoopIo`` with the point's computation delay and the pressure reading's gain
    scaled."""
    return replace(io, computation_delay_s=float(point.get("computation_delay_s",
                                                           io.computation_delay_s)),
                   pressure_gain=io.pressure_gain * float(point.get("pressure_gain_scale", 1.0)))


def controller_at(controller, point: dict):
    """``controller`` with the point's computation delay and transducer gain, if it models
    them (the structured laws); others as they are (they read the pressure at t_k)."""
    changes = {}
    if hasattr(controller, "computation_delay_s") and "computation_delay_s" in point:
        changes["computation_delay_s"] = float(point["computation_delay_s"])
    transducer = getattr(controller, "transducer", None)
    if transducer is not None and "pressure_gain_scale" in point:
        changes["transducer"] = replace(transducer, gain=transducer.gain
                                        * float(point["pressure_gain_scale"]))
    return replace(controller, **changes) if changes else controller


def models_io(controller) -> bool:
    """Whether the hybrid loop can apply the set's delay and pressure gain to it."""
    return hasattr(controller, "computation_delay_s")
