"""Ageing of the parts: the bound of each part's drift after a number of operating hours, and
the tolerance table at end of life.

The table (``ageing.csv`` beside this module, or a user's file of the same columns) gives,
per technology, the drift a datasheet guarantees after its test duration and the law that
carries it to other durations:

* ``path``: the tolerance rows the law applies to: a row of ``tolerances.csv`` is aged by the
  ageing row that names all of its paths (several parts of one technology share a row, each
  part still ages on its own draw);
* ``drift``, ``kind``: the bound after ``test_hours``, a fraction of the nominal
  (``relative``) or in the parameter's unit (``absolute``), as the tolerance row's kind;
* ``law``: ``power``, bound(t) = drift (t / test_hours)^exponent; or ``log``, the class 2
  ceramics' law, bound(t) = drift log10(t / t0_hours) / log10(test_hours / t0_hours) (a
  constant loss per decade of hours after t0, zero before it);
* ``direction``: ``both`` (the drift may go either way: the tolerance widens by the bound),
  ``decrease`` or ``increase`` (the nominal moves by the bound, e.g. an X7R capacitor's
  ageing loss);
* ``source``: where the figures and the law come from.

The laws of the default table are the datasheets' own: Vishay's thin-film (TNPW e3: 0.05 %,
0.10 %, 0.30 % after 1000, 8000 and 225 000 h) and thick-film (D/CRCW e3: 1 % and 2 % after
1000 and 8000 h) load-life limits both follow (t / 1000 h)^(1/3) (``fit_power_law``: the
exponents 0.333 and 0.333, ``tests/test_ageing.py``); the op-amp's long-term offset drift is a
random walk, sqrt(t) (ST's definition of the figure, drift over sqrt(months)). Extrapolating
past the datasheet's test duration assumes the law holds there: the thin-film figure at
225 000 h says it does for that technology.

End of life (``aged_rows``): each aged row's tolerance becomes its initial tolerance plus
the ageing bound (both are the manufacturer's limits, and a part at end of life is within
their sum), with the row's distribution; a one-directional drift moves the nominal instead.
Rows without an ageing row (the LVDT, the ADCs, the reference: no figure found) keep their
new-part tolerance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from drake_lvdt.tolerance.model import KINDS, Tolerance, number, table_records
from drake_lvdt.validation import (ParameterError, check_choice, check_finite,
                                   check_nonnegative, check_positive, check_range)

DEFAULT_FILE = Path(__file__).with_name("ageing.csv")
COLUMNS = ("path", "drift", "kind", "test_hours", "law", "exponent", "t0_hours", "direction",
           "source")
LAWS = ("power", "log")
DIRECTIONS = ("both", "decrease", "increase")
#: Hours of the longest service life the command accepts (a century of continuous operation).
MAX_HOURS = 876_600.0


@dataclass(frozen=True)
class Ageing:
    """One row of the ageing table (see the module docstring).

    Parameters
    ----------
    path : str
        The tolerance rows' paths the law applies to, joined by ``+``.
    drift : float
        The drift bound after ``test_hours``, >= 0: a fraction of the nominal (``relative``) or in
        the parameter's unit (``absolute``).
    kind : str
        ``relative`` or ``absolute``, as the tolerance rows' kind.
    test_hours : float
        The datasheet's test duration, h, > 0 (> ``t0_hours`` for the log law).
    law : str
        ``power`` or ``log`` (``LAWS``).
    exponent : float
        The power law's exponent, 0..1.
    t0_hours : float
        The log law's start, h, > 0 (no drift before it).
    direction : str
        ``both`` (the tolerance widens), ``decrease`` or ``increase`` (the nominal moves)
        (``DIRECTIONS``).
    source : str
        Where the figures and the law come from.
    """

    path: str
    drift: float
    kind: str = "relative"
    test_hours: float = 1000.0
    law: str = "power"
    exponent: float = 0.5
    t0_hours: float = 1.0
    direction: str = "both"
    source: str = ""

    def __post_init__(self):
        here = self.path
        check_nonnegative(f"{here}: drift", self.drift)
        check_choice(f"{here}: kind", self.kind, KINDS)
        check_positive(f"{here}: test_hours", self.test_hours, "h")
        check_choice(f"{here}: law", self.law, LAWS)
        check_range(f"{here}: exponent", self.exponent, 0.0, 1.0)
        check_positive(f"{here}: t0_hours", self.t0_hours, "h")
        if self.law == "log" and self.test_hours <= self.t0_hours:
            raise ParameterError(f"{here}: test_hours", self.test_hours,
                                 f"is invalid: the log law needs test_hours > t0_hours = "
                                 f"{self.t0_hours}", "h")
        check_choice(f"{here}: direction", self.direction, DIRECTIONS)

    @property
    def paths(self) -> frozenset:
        return frozenset(p.strip() for p in self.path.split("+"))

    def bound(self, hours: float) -> float:
        """The drift bound after ``hours`` of operation (the row's unit).

        Parameters
        ----------
        hours : float
            Operating hours, 0..876,600 h (``MAX_HOURS``).
        """
        check_range("hours", hours, 0.0, MAX_HOURS, "h")
        if hours == 0.0 or self.drift == 0.0:
            return 0.0
        if self.law == "power":
            return self.drift * (hours / self.test_hours) ** self.exponent
        if hours <= self.t0_hours:
            return 0.0
        return self.drift * math.log10(hours / self.t0_hours) / math.log10(
            self.test_hours / self.t0_hours)


def fit_power_law(hours, drifts) -> tuple[float, float]:
    """(drift at the first duration, exponent) of drift = d0 (t / t_first)^n through
    datasheet points (least squares in log-log; ``scipy.optimize.least_squares``).

    Parameters
    ----------
    hours : array_like
        The datasheet's durations, h, > 0 (two or more).
    drifts : array_like
        The drift bounds after them, > 0.
    """
    from scipy.optimize import least_squares

    t = np.asarray(hours, dtype=float)
    d = np.asarray(drifts, dtype=float)
    if t.size < 2 or t.size != d.size or np.any(t <= 0) or np.any(d <= 0):
        raise ParameterError("hours, drifts", (list(t), list(d)),
                             "are invalid: need two or more positive pairs")
    x, y = np.log(t / t[0]), np.log(d)
    fit = least_squares(lambda p: p[0] + p[1] * x - y, [y[0], 0.5])
    return float(np.exp(fit.x[0])), float(fit.x[1])


def load_ageing(path=None) -> tuple[Ageing, ...]:
    """The rows of an ageing table (CSV with ``COLUMNS``; default ``ageing.csv``).

    Parameters
    ----------
    path : str or Path or None
        The CSV file; None: ``DEFAULT_FILE`` (``ageing.csv``).
    """
    path = DEFAULT_FILE if path is None else Path(path)
    rows, seen = [], set()
    for where, rec in table_records(path, COLUMNS, "--ageing"):
        row = Ageing(path=(rec["path"] or "").strip(),
                     drift=number(rec["drift"], "drift", where), kind=rec["kind"].strip(),
                     test_hours=number(rec["test_hours"], "test_hours", where),
                     law=rec["law"].strip(),
                     exponent=number(rec["exponent"], "exponent", where),
                     t0_hours=number(rec["t0_hours"], "t0_hours", where),
                     direction=rec["direction"].strip(),
                     source=(rec["source"] or "").strip())
        for p in row.paths:
            if p in seen:
                raise ParameterError(f"{where}: path", p, "is repeated")
            seen.add(p)
        rows.append(row)
    return tuple(rows)


def ageing_of(row: Tolerance, ageing) -> Ageing | None:
    """The ageing row that names all of ``row``'s paths, or None.

    Parameters
    ----------
    row : Tolerance
        The tolerance row.
    ageing : sequence of Ageing
        The ageing table.
    """
    for a in ageing:
        if set(row.paths) <= a.paths:
            return a
    return None


def aged_rows(rows, hours: float, ageing=None) -> tuple[Tolerance, ...]:
    """The tolerance rows at end of life after ``hours`` of operation (see the module
    docstring); ``ageing`` the ageing table (default ``ageing.csv``). An ageing row whose
    kind is not its tolerance rows' is refused.

    Parameters
    ----------
    rows : sequence of Tolerance
        The tolerance rows (new parts).
    hours : float
        Operating hours, 0..876,600 h (``MAX_HOURS``).
    ageing : sequence of Ageing or None
        The ageing table; None: ``load_ageing()``.
    """
    check_range("--age-hours", hours, 0.0, MAX_HOURS, "h")
    ageing = load_ageing() if ageing is None else ageing
    named = {p for a in ageing for p in a.paths}
    known = {p for r in rows for p in r.paths}
    unknown = sorted(named - known)
    if unknown:
        raise ParameterError("ageing path", unknown[0], "is not a path of the tolerance table")
    out = []
    for row in rows:
        a = ageing_of(row, ageing)
        if a is None or hours == 0.0:
            out.append(row)
            continue
        if a.kind != row.kind:
            raise ParameterError(f"{a.path}: kind", a.kind,
                                 f"is invalid for the tolerance row {row.path} ({row.kind})")
        b = a.bound(hours)
        note = f"; aged {hours:g} h: {a.direction} {b:.4g} ({a.law} law, {a.source})"
        if a.direction == "both":
            out.append(replace(row, tolerance=row.tolerance + b, source=row.source + note))
            continue
        sign = -1.0 if a.direction == "decrease" else 1.0
        nominal = row.nominal * (1.0 + sign * b) if row.kind == "relative" \
            else row.nominal + sign * b
        check_finite(f"{row.path}: aged nominal", nominal)
        out.append(replace(row, nominal=nominal, source=row.source + note))
    return tuple(out)
