"""Component tolerances and temperature coefficients, one row per parameter path.

The table (``tolerances.csv`` beside this module, or a user's file of the same columns) says,
for each path of the configuration tree (``config_io.get_path``; one part that several
parameters share names them all, joined by ``+``, e.g. the one voltage reference of both
range converters). A row into ``acquisition.demod`` applies to each demodulator of a study
that has the field (an analog stage's hardware, e.g. ``channel_b_gain_ratio``) and leaves the
others as they are:

* ``nominal``: the design value, which must be the default configuration's (the table
  documents the design it was written for; a study varies each part about the value of the
  configuration it is given, so ``--set acquisition.lvdt.excitation_hz=2500`` moves the
  nominal and the tolerance follows it);
* ``tolerance`` and ``kind``: the initial tolerance, a fraction of the nominal
  (``relative``) or in the parameter's own unit (``absolute``);
* ``distribution``: ``uniform`` over +-tolerance, ``normal`` with sigma = tolerance / 3, or
  ``truncated`` (that normal cut at +-tolerance);
* ``tc_per_k`` +- ``tc_tolerance_per_k`` and ``t_ref_c``: the temperature coefficient (per K
  for relative rows, unit/K for absolute ones), the part's own coefficient drawn uniformly
  within the tolerance, about the reference temperature;
* ``source``: where the figures come from.

A sample is two numbers per row in units of its tolerances: ``u`` (the initial deviation,
within [-1, 1] but for ``normal``) and ``w`` (the coefficient's, in [-1, 1]). At temperature T,
with x0 the configuration's value of the row's path,

    relative: value = x0 (1 + u tolerance) (1 + (tc + w tc_tol) (T - t_ref))
    absolute: value = x0 + u tolerance + (tc + w tc_tol) (T - t_ref)
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.stats import truncnorm

from drake_lvdt.config_io import get_path, update
from drake_lvdt.validation import (ParameterError, check_choice, check_finite,
                                   check_nonnegative, check_range, is_number, read_text,
                                   unit_of)

DEFAULT_FILE = Path(__file__).with_name("tolerances.csv")
#: Rows into the demodulator: each evaluated demodulator that has the field takes them.
DEMOD_PREFIX = "acquisition.demod."
COLUMNS = ("path", "nominal", "tolerance", "kind", "distribution", "tc_per_k",
           "tc_tolerance_per_k", "t_ref_c", "source")
KINDS = ("relative", "absolute")
DISTRIBUTIONS = ("uniform", "normal", "truncated")
#: Room temperature: datasheets' initial tolerances hold there [degC].
ROOM_C = 25.0
#: The sweep range of airborne equipment (RTCA DO-160 category, -55 to +125 degC for parts).
TEMPERATURE_RANGE_C = (-55.0, 125.0)
#: Standard deviation of u for each distribution (truncated: the normal cut at 3 sigma).
_SIGMA_U = {"uniform": 1.0 / math.sqrt(3.0), "normal": 1.0 / 3.0,
            "truncated": float(truncnorm.std(-3.0, 3.0)) / 3.0}


@dataclass(frozen=True)
class Tolerance:
    """One row of the table (see the module docstring).

    Parameters
    ----------
    path : str
        The configuration path the row varies (``config.get_path``), or several joined by ``+``
        (one shared part).
    nominal : float
        The design value (finite), which must be the default configuration's.
    tolerance : float
        The initial tolerance, >= 0: a fraction of the nominal (``relative``, 0..0.5) or in the
        parameter's unit (``absolute``).
    kind : str
        ``relative`` or ``absolute`` (``KINDS``).
    distribution : str
        ``uniform``, ``normal`` or ``truncated`` (``DISTRIBUTIONS``).
    tc_per_k : float
        The temperature coefficient (finite), 1/K for a relative row, unit/K for an absolute one.
    tc_tolerance_per_k : float
        The coefficient's tolerance, >= 0, in the coefficient's unit.
    t_ref_c : float
        The reference temperature of the coefficient, degC, -273.15..1000.
    source : str
        Where the figures come from.
    where : str
        ``file:line`` of the row, for messages ("" when not read from a file).
    """

    path: str
    nominal: float
    tolerance: float
    kind: str = "relative"
    distribution: str = "uniform"
    tc_per_k: float = 0.0
    tc_tolerance_per_k: float = 0.0
    t_ref_c: float = ROOM_C
    source: str = ""
    where: str = ""              # file:line of the row, for messages

    def __post_init__(self):
        here = f"{self.where}: {self.path}" if self.where else self.path
        check_finite(f"{here}: nominal", self.nominal)
        check_nonnegative(f"{here}: tolerance", self.tolerance)
        check_choice(f"{here}: kind", self.kind, KINDS)
        check_choice(f"{here}: distribution", self.distribution, DISTRIBUTIONS)
        if self.kind == "relative":
            check_range(f"{here}: tolerance", self.tolerance, 0.0, 0.5)
        check_finite(f"{here}: tc_per_k", self.tc_per_k)
        check_nonnegative(f"{here}: tc_tolerance_per_k", self.tc_tolerance_per_k)
        check_range(f"{here}: t_ref_c", self.t_ref_c, -273.15, 1000.0, "degC")

    @property
    def paths(self) -> tuple:
        """The parameters this part sets (``path``, split at ``+``)."""
        return tuple(p.strip() for p in self.path.split("+"))

    @property
    def demod_fields(self) -> tuple:
        """The demodulator fields this row sets (``acquisition.demod.<field>``), or ()."""
        return tuple(p[len(DEMOD_PREFIX):] for p in self.paths if p.startswith(DEMOD_PREFIX))

    @property
    def sigma_u(self) -> float:
        """Standard deviation of ``u``."""
        return _SIGMA_U[self.distribution]

    def value(self, u: float = 0.0, w: float = 0.0, temperature_c: float = ROOM_C,
              nominal: float | None = None) -> float:
        """The parameter at deviation ``u``, coefficient deviation ``w`` and temperature,
        about ``nominal`` (default: the row's own).

        Parameters
        ----------
        u : float
            The initial deviation, in units of the tolerance.
        w : float
            The coefficient's deviation, in units of its tolerance (drawn within -1..1).
        temperature_c : float
            The temperature, degC.
        nominal : float | None
            The value to vary about; None: the row's ``nominal``.
        """
        x0 = self.nominal if nominal is None else float(nominal)
        alpha = self.tc_per_k + w * self.tc_tolerance_per_k
        dt = temperature_c - self.t_ref_c
        if self.kind == "relative":
            return x0 * (1.0 + u * self.tolerance) * (1.0 + alpha * dt)
        return x0 + u * self.tolerance + alpha * dt

    def draw(self, rng: np.random.Generator) -> tuple[float, float]:
        """(u, w) of one part.

        Parameters
        ----------
        rng : np.random.Generator
            The random generator.
        """
        if self.distribution == "uniform":
            u = rng.uniform(-1.0, 1.0)
        elif self.distribution == "normal":
            u = rng.normal(0.0, 1.0 / 3.0)
        else:
            u = float(truncnorm.rvs(-3.0, 3.0, random_state=rng)) / 3.0
        return float(u), float(rng.uniform(-1.0, 1.0))


def number(text, column: str, where: str) -> float:
    """A table cell as a float, or a ``ParameterError`` naming the file, line and column.

    Parameters
    ----------
    text : str
        The cell.
    column : str
        The column's name, for the message.
    where : str
        ``file:line`` of the row, for the message.
    """
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise ParameterError(f"{where}: {column}", text, "is not a number", None) from None
    return value


def table_records(path: Path, columns, option: str):
    """(``file:line``, record) of each row of a CSV table with ``columns``: the file must
    exist and be UTF-8 (a byte-order mark is read), its header must name every column, and a
    row with fewer or more fields than the header is refused; every error is a
    ``ParameterError`` naming ``option`` or the file and line. Blank lines are skipped; the
    cells come stripped.

    Parameters
    ----------
    path : Path
        The CSV file.
    columns : sequence of str
        The columns the header must name.
    option : str
        The option that named the file, for the messages.
    """
    if not path.is_file():
        raise ParameterError(option, str(path), "is invalid: no such file", None)
    reader = csv.reader(read_text(path, option).splitlines())
    header = [h.strip() for h in next(reader, [])]
    missing = [c for c in columns if c not in header]
    if missing:
        raise ParameterError(f"{path.name}:1 columns", ",".join(header),
                             f"is incomplete: missing {', '.join(missing)} (the header "
                             f"must name {', '.join(columns)})", None)
    for fields in reader:
        where = f"{path.name}:{reader.line_num}"
        if not any(f.strip() for f in fields):
            continue
        if len(fields) != len(header):
            raise ParameterError(where, ",".join(fields), f"has {len(fields)} fields: the "
                                 f"header has {len(header)} ({', '.join(header)})", None)
        yield where, dict(zip(header, (f.strip() for f in fields)))


def load_tolerances(path=None) -> tuple[Tolerance, ...]:
    """The rows of a tolerance table (CSV with ``COLUMNS``; default ``tolerances.csv``;
    ``table_records``). A field that is no number, an unknown word or a repeated path is
    refused, naming the file and the line.

    Parameters
    ----------
    path : str or Path or None
        The CSV file; None: ``DEFAULT_FILE`` (``tolerances.csv``).
    """
    path = DEFAULT_FILE if path is None else Path(path)
    rows, seen = [], set()
    for where, rec in table_records(path, COLUMNS, "--tolerances"):
        for one in (q.strip() for q in rec["path"].split("+")):
            if one in seen:
                raise ParameterError(f"{where}: path", one, "is repeated", None)
            seen.add(one)
        rows.append(Tolerance(
            path=rec["path"], nominal=number(rec["nominal"], "nominal", where),
            tolerance=number(rec["tolerance"], "tolerance", where), kind=rec["kind"],
            distribution=rec["distribution"],
            tc_per_k=number(rec["tc_per_k"], "tc_per_k", where),
            tc_tolerance_per_k=number(rec["tc_tolerance_per_k"], "tc_tolerance_per_k",
                                      where),
            t_ref_c=number(rec["t_ref_c"], "t_ref_c", where), source=rec["source"],
            where=where))
    if not rows:
        raise ParameterError("--tolerances", str(path), "is invalid: the table has no rows",
                             None)
    return tuple(rows)


def _design_values(row) -> list:
    """The default design's value of each path of ``row`` (a row into the demodulator: each
    registered demodulator's default that has the field)."""
    from drake_lvdt.config import LoopConfig
    from drake_lvdt.demod import DEMODULATORS

    if row.demod_fields:
        return [getattr(DEMODULATORS.default(n), f) for f in row.demod_fields
                for n in DEMODULATORS.names() if hasattr(DEMODULATORS.default(n), f)]
    return [float(get_path(LoopConfig(), p)) for p in row.paths]


def check_rows(rows, cfg) -> None:
    """Every row's path is a number of ``cfg``, or a row into the demodulator a number of at
    least one registered demodulator, and its ``nominal`` is the default design's value
    (refused before any simulation otherwise, naming the file and line).

    Parameters
    ----------
    rows : sequence of Tolerance
        The tolerance rows.
    cfg : LoopConfig
        The configuration the rows' paths must exist in.
    """
    from drake_lvdt.demod import DEMODULATORS

    for row in rows:
        at = f"{row.where}: " if row.where else ""
        if row.demod_fields and len(row.demod_fields) != len(row.paths):
            raise ParameterError(f"{at}{row.path}", None, "is invalid: a row sets "
                                 "demodulator fields or configuration paths, not both", None)
        for field in row.demod_fields:
            if not any(is_number(getattr(DEMODULATORS.default(n), field, None))
                       for n in DEMODULATORS.names()):
                raise ParameterError(f"{at}{DEMOD_PREFIX}{field}", None, "is not a number of "
                                     "any demodulator: " + ", ".join(DEMODULATORS.names()))
        for path in () if row.demod_fields else row.paths:
            try:
                value = get_path(cfg, path)
            except ParameterError as err:
                raise ParameterError(f"{at}{err.name}", err.value, err.rule, None) from None
            if not is_number(value):
                raise ParameterError(f"{at}{path}", value, "is not a number: a tolerance "
                                     "row needs a numeric parameter")
        for design in _design_values(row):
            if not math.isclose(design, row.nominal, rel_tol=1e-9, abs_tol=1e-300):
                raise ParameterError(
                    f"{at}nominal", row.nominal, f"differs from the default design's "
                    f"{row.path} = {design!r}: the column documents the design; the study "
                    f"varies each part about the configuration's value, so give another "
                    f"value with --set {row.paths[0]}=... (or --config)", unit_of(row.paths[0]))


def nominals(rows, cfg) -> tuple:
    """The value each row varies about: ``cfg``'s at the row's (first) path; a row into
    the demodulator: ``cfg``'s demodulator's field if it has it, else the row's nominal.

    Parameters
    ----------
    rows : sequence of Tolerance
        The tolerance rows.
    cfg : LoopConfig
        The configuration.
    """
    demod = cfg.acquisition.demod if cfg.acquisition is not None else None
    return tuple(float(getattr(demod, row.demod_fields[0], row.nominal)) if row.demod_fields
                 else float(get_path(cfg, row.paths[0])) for row in rows)


def overridden(rows, cfg) -> dict:
    """{path: {"design", "configuration"}} of the rows whose configuration value is not the
    table's design value (a ``--set`` or ``--config`` moved it).

    Parameters
    ----------
    rows : sequence of Tolerance
        The tolerance rows.
    cfg : LoopConfig
        The configuration.
    """
    return {row.path: {"design": row.nominal, "configuration": x0}
            for row, x0 in zip(rows, nominals(rows, cfg))
            if not math.isclose(x0, row.nominal, rel_tol=1e-12, abs_tol=1e-300)}


def demodulator_parts(rows, u, w, temperature_c: float) -> dict:
    """{field: (row, u, w, temperature)} of the rows into the demodulator, for
    :func:`with_parts` (each demodulator varies its own value of the field).

    Parameters
    ----------
    rows : sequence of Tolerance
        The tolerance rows.
    u : sequence of float
        Each row's initial deviation, in units of its tolerance.
    w : sequence of float
        Each row's coefficient deviation, in units of its tolerance.
    temperature_c : float
        The temperature, degC.
    """
    return {f: (r, float(ui), float(wi), float(temperature_c))
            for r, ui, wi in zip(rows, u, w) for f in r.demod_fields}


def with_parts(params, parts: dict):
    """The demodulator ``params`` with those of ``parts`` (``demodulator_parts``) it has,
    each about ``params``' own value.

    Parameters
    ----------
    params : Demodulator
        The demodulator.
    parts : dict
        ``demodulator_parts``'s dict.
    """
    from dataclasses import replace

    own = {f: r.value(u, w, t, nominal=getattr(params, f))
           for f, (r, u, w, t) in parts.items() if hasattr(params, f)}
    return replace(params, **own) if own else params


def nominal_config(base, rows):
    """``base`` with the demodulator's constants fixed at its design
    (``AcquisitionConfig.firmware_*``: the firmware does not know the parts), after checking
    the rows against it (``check_rows``).

    Parameters
    ----------
    base : LoopConfig
        The configuration the study is given.
    rows : sequence of Tolerance
        The tolerance rows.
    """
    check_rows(rows, base)
    spec = base.acquisition.frame_spec()
    return update(base, {"acquisition.firmware_carrier_hz": spec.carrier_hz,
                         "acquisition.firmware_offset_code": float(spec.offset_code)})


def apply(nominal, rows, u, w, temperature_c: float):
    """The configuration of one part set: ``nominal`` (from ``nominal_config``) with each row
    at its (u, w) and the temperature, about ``nominal``'s own values (the rows into the
    demodulator: ``demodulator_parts``). Raises ``ParameterError`` for a physically invalid
    combination.

    Parameters
    ----------
    nominal : LoopConfig
        The nominal configuration (``nominal_config``).
    rows : sequence of Tolerance
        The tolerance rows.
    u : sequence of float
        Each row's initial deviation, in units of its tolerance.
    w : sequence of float
        Each row's coefficient deviation, in units of its tolerance.
    temperature_c : float
        The temperature, degC.
    """
    return update(nominal, {p: r.value(float(ui), float(wi), temperature_c,
                                       nominal=get_path(nominal, p))
                            for r, ui, wi in zip(rows, u, w) if not r.demod_fields
                            for p in r.paths})


def draw_sample(rows, seed_sequence: np.random.SeedSequence):
    """(u, w) arrays of one sample from its own seed sequence.

    Parameters
    ----------
    rows : sequence of Tolerance
        The tolerance rows.
    seed_sequence : np.random.SeedSequence
        The sample's seed sequence.
    """
    rng = np.random.default_rng(seed_sequence)
    uw = np.array([r.draw(rng) for r in rows])
    return uw[:, 0], uw[:, 1]


def at_temperature(cfg, temperature_c: float, rows=None):
    """``cfg`` at ``temperature_c``: each row's temperature coefficient (its nominal
    coefficient, ``w = 0``) applied to the value ``cfg`` holds, the demodulator's constants
    kept at ``cfg``'s design (``--temperature-c`` of ``run``, ``step`` and ``analyze``). Rows
    whose part is absent (the ideal sensor has no acquisition chain) are skipped.

    Parameters
    ----------
    cfg : LoopConfig
        The configuration.
    temperature_c : float
        The temperature, -273..300 degC.
    rows : sequence of Tolerance or None
        The tolerance rows; None: ``load_tolerances()``.
    """
    check_range("temperature_c", temperature_c, -273.0, 300.0, "degC")
    rows = load_tolerances() if rows is None else rows
    if cfg.acquisition is None:
        return cfg
    check_rows(rows, cfg)
    spec = cfg.acquisition.frame_spec()
    demod = cfg.acquisition.demod
    assignments = {p: r.value(0.0, 0.0, temperature_c, nominal=get_path(cfg, p))
                   for r in rows for p in r.paths
                   if not r.demod_fields or hasattr(demod, p[len(DEMOD_PREFIX):])}
    assignments.setdefault("acquisition.firmware_carrier_hz", spec.carrier_hz)
    assignments.setdefault("acquisition.firmware_offset_code", float(spec.offset_code))
    return update(cfg, assignments)
