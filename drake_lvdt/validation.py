"""One error type for bad parameters, the checks that raise it, and the one a command stops
with when it is interrupted.

Every parameter dataclass validates its own fields with these helpers, so a bad value fails
when it is given, before any simulation starts, with a message that names the parameter, its
value, the valid range and the unit, e.g. ``resistance_ohm = -5 ohm is invalid: must be > 0``.
Numbers may be Python or numpy scalars; ``True`` and ``False`` are not numbers.
"""

from __future__ import annotations

import math
import numbers


class ParameterError(ValueError):
    """A parameter with an invalid value.

    Parameters
    ----------
    name : str
        The parameter, as a path in the configuration tree where it is known, else its field name.
    value : object
        The value given.
    rule : str
        What a valid value is (the message's end).
    unit : str | None
        The value's unit; "": read off the name (``unit_of``); None: none.

    Attributes
    ----------
    name : str
        The parameter, as a path in the configuration tree where it is known
        (``acquisition.demod.decimation``), else its field name.
    value : object
        The value given.
    rule : str
        What a valid value is (``"must be an integer >= 1"``, ``"is outside the valid range
        [1e5, 1e6] Hz"``).
    unit : str or None
        The value's unit; "" (default) reads it off the name (``unit_of``), None for none
        (a name whose suffix is not a unit, e.g. ``codes_a``, channel A's codes).
    """

    def __init__(self, name: str, value, rule: str, unit: str | None = ""):
        unit = unit_of(name) if unit == "" else (unit or "")
        self.name, self.value, self.rule, self.unit = name, value, rule, unit
        super().__init__(f"{name} = {_show(value)}{_u(unit)} {rule}")

    def within(self, prefix: str) -> "ParameterError":
        """The same error with ``prefix.`` in front of the name (the path of the dataclass
        that holds the field).

        Parameters
        ----------
        prefix : str
            The path of the dataclass that holds the field ("": the error unchanged).
        """
        if not prefix or self.name.startswith(prefix + "."):
            return self
        err = ParameterError(f"{prefix}.{self.name}", self.value, self.rule, self.unit or None)
        return err


class Interrupted(Exception):
    """A run stopped before its end (Ctrl-C, SIGTERM, a lost Dask scheduler) after writing
    what it had finished; the message says in one line what is kept where and how to go on.
    The command line prints it and exits with status 130."""


#: Units read off a field name's suffix (the names carry their units).
SUFFIX_UNITS = (("_vrms", "Vrms"), ("_psi", "psi"), ("_hz", "Hz"), ("_ohm", "ohm"),
                ("_in2", "in^2"), ("_in3", "in^3"), ("_in", "in"), ("_ma", "mA"), ("_deg", "deg"),
                ("_lsb", "LSB"), ("_codes", "codes"), ("_db", "dB"), ("_dbc", "dBc"),
                ("_gpm", "gpm"), ("_lbf", "lbf"), ("_lb", "lb"), ("_s", "s"), ("_v", "V"),
                ("_a", "A"), ("_f", "F"), ("_h", "H"))


def unit_of(name: str) -> str:
    """The unit a parameter's name ends in (``excitation_hz`` -> Hz), or "" if none.

    Parameters
    ----------
    name : str
        A parameter's name or dotted path (its last part is read).
    """
    last = name.rpartition(".")[2]
    if "_per_" in last:
        return ""
    for suffix, unit in SUFFIX_UNITS:
        if last.endswith(suffix):
            return unit
    return ""


def _show(value) -> str:
    if isinstance(value, float) or (isinstance(value, numbers.Real)
                                    and not isinstance(value, (bool, numbers.Integral))):
        return repr(float(value))
    if isinstance(value, numbers.Integral) and not isinstance(value, bool):
        return repr(int(value))
    return repr(value)


def _u(unit: str) -> str:
    return f" {unit}" if unit else ""


def is_number(value) -> bool:
    """A real number (Python or numpy), not a bool.

    Parameters
    ----------
    value : object
        The value.
    """
    # a plain float or int first: the ABC check costs ~1 us, and the per-frame paths (the
    # demodulators' checks) make thousands of these a simulated second
    return type(value) in (float, int) or (isinstance(value, numbers.Real)
                                           and not isinstance(value, bool))


def _finite_number(value) -> bool:
    return is_number(value) and math.isfinite(float(value))


def _require_number(name: str, value, rule: str, unit: str) -> None:
    """A value that is no number at all (text, a bool, a list) is named as such, with the
    rule and unit it should meet: ``excitation_hz = '3 kHz' is not a number: must be > 0
    (in Hz)``."""
    if not is_number(value):
        unit = unit_of(name) if unit == "" else unit
        raise ParameterError(name, value, f"is not a number: {rule}"
                             + (f" (in {unit})" if unit else ""), None)


def check_finite(name: str, value, unit: str = ""):
    """Require a finite real number.

    Parameters
    ----------
    name : str
        The parameter's name (or path), in the message.
    value : object
        The value checked.
    unit : str
        Its unit, in the message; "": read off the name.
    """
    if not _finite_number(value):
        _require_number(name, value, "must be a finite number", unit)
        raise ParameterError(name, value, "is invalid: must be a finite number", unit)
    return value


def check_positive(name: str, value, unit: str = ""):
    """Require ``value > 0`` (and finite).

    Parameters
    ----------
    name : str
        The parameter's name (or path), in the message.
    value : object
        The value checked.
    unit : str
        Its unit, in the message; "": read off the name.
    """
    if not (_finite_number(value) and value > 0):
        _require_number(name, value, "must be > 0", unit)
        raise ParameterError(name, value, "is invalid: must be > 0", unit)
    return value


def check_nonnegative(name: str, value, unit: str = ""):
    """Require ``value >= 0`` (and finite).

    Parameters
    ----------
    name : str
        The parameter's name (or path), in the message.
    value : object
        The value checked.
    unit : str
        Its unit, in the message; "": read off the name.
    """
    if not (_finite_number(value) and value >= 0):
        _require_number(name, value, "must be >= 0", unit)
        raise ParameterError(name, value, "is invalid: must be >= 0", unit)
    return value


def check_range(name: str, value, lo: float, hi: float, unit: str = ""):
    """Require ``lo <= value <= hi``.

    Parameters
    ----------
    name : str
        The parameter's name (or path), in the message.
    value : object
        The value checked.
    lo : float
        The smallest valid value, in ``unit``.
    hi : float
        The largest valid value, in ``unit``.
    unit : str
        Its unit, in the message; "": read off the name.
    """
    if not (_finite_number(value) and lo <= value <= hi):
        _require_number(name, value, f"must be in [{lo:g}, {hi:g}]", unit)
        raise ParameterError(name, value,
                             f"is outside the valid range [{lo:g}, {hi:g}]{_u(unit)}", unit)
    return value


def check_open_range(name: str, value, lo: float, hi: float, unit: str = ""):
    """Require ``lo < value < hi``.

    Parameters
    ----------
    name : str
        The parameter's name (or path), in the message.
    value : object
        The value checked.
    lo : float
        The bound the value must exceed, in ``unit``.
    hi : float
        The bound the value must stay below, in ``unit``.
    unit : str
        Its unit, in the message; "": read off the name.
    """
    if not (_finite_number(value) and lo < value < hi):
        _require_number(name, value, f"must be in ({lo:g}, {hi:g})", unit)
        raise ParameterError(name, value,
                             f"is outside the valid range ({lo:g}, {hi:g}){_u(unit)}", unit)
    return value


def check_int_at_least(name: str, value, lo: int):
    """Require an integer ``value >= lo`` (numpy integers too, not bools).

    Parameters
    ----------
    name : str
        The parameter's name (or path), in the message.
    value : object
        The value checked.
    lo : int
        The smallest valid integer.
    """
    if not ((type(value) is int or (isinstance(value, numbers.Integral)
                                    and not isinstance(value, bool))) and value >= lo):
        if not is_number(value):
            raise ParameterError(name, value, f"is not a number: must be an integer >= {lo}",
                                 None)
        raise ParameterError(name, value, f"is invalid: must be an integer >= {lo}")
    return value


def check_bool(name: str, value):
    """Require ``True`` or ``False``.

    Parameters
    ----------
    name : str
        The parameter's name (or path), in the message.
    value : object
        The value checked.
    """
    if not isinstance(value, bool):
        raise ParameterError(name, value, "is invalid: must be True or False")
    return value


def check_choice(name: str, value, choices):
    """Require ``value`` to be one of ``choices``.

    Parameters
    ----------
    name : str
        The parameter's name (or path), in the message.
    value : object
        The value checked.
    choices : iterable
        The valid values.
    """
    if value not in tuple(choices):
        raise ParameterError(name, value,
                             f"is unknown: choose one of {', '.join(map(repr, choices))}")
    return value


def check_instance(name: str, value, kinds, allow_none: bool = False):
    """Require an instance of ``kinds`` (a class or a tuple of classes), or None if allowed.

    Parameters
    ----------
    name : str
        The parameter's name (or path), in the message.
    value : object
        The value checked.
    kinds : type or tuple of type
        The valid classes.
    allow_none : bool
        None is valid too.
    """
    if value is None and allow_none:
        return value
    if not isinstance(value, kinds):
        kinds = kinds if isinstance(kinds, tuple) else (kinds,)
        what = " or ".join(k.__name__ for k in kinds) + (" or None" if allow_none else "")
        raise ParameterError(name, type(value).__name__, f"is invalid: must be {what}")
    return value


def read_text(path, option: str) -> str:
    """A user's text file (UTF-8; a byte-order mark, as Windows editors write, is dropped),
    or a ParameterError naming the option and the file: unreadable, or not UTF-8.

    Parameters
    ----------
    path : str or Path
        The file.
    option : str
        The option that named the file (``--config``), in the message.
    """
    from pathlib import Path

    path = Path(path)
    try:
        return path.read_bytes().decode("utf-8-sig")
    except OSError as err:
        raise ParameterError(option, str(path), f"cannot be read: {err.strerror or err}",
                             None) from None
    except UnicodeDecodeError as err:
        raise ParameterError(option, str(path), f"is not UTF-8 text (byte {err.start}: "
                             f"{err.object[err.start:err.start + 1]!r})", None) from None
