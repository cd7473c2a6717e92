"""The file layer of the configuration: dotted paths into the tree, and TOML.

It only parses and assigns: a value is checked by the dataclass that holds it when the tree
is rebuilt, and the rules that tie dataclasses together by ``config.check_acquisition`` and
``config.check_loop``.

``get_path(cfg, "acquisition.lvdt.excitation_hz")`` reads a parameter, ``replace_path(cfg,
path, value)`` returns a new configuration with it changed (a variant's name selects that
variant with its defaults: ``replace_path(cfg, "acquisition.demod", "peak_detector")``;
``"none"`` switches an optional part off; a path through the two ADCs without an index sets
both), ``update(cfg, {path: value, ...})`` applies several at once (checked once, so
parameters that must agree can change together) and
``configure(acquisition__noise__rms_v=0.238)`` does the same from keyword arguments.
``dump_toml(cfg)`` and ``load_toml(text)`` write and read the whole tree (TOML); the command
line's ``--set PATH=VALUE``, ``--config FILE`` and ``--dump-config`` use them.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import tomllib
import types
import typing

from drake_lvdt.actuator.aero import CONDITIONS
from drake_lvdt.actuator.first_stage import FIRST_STAGES
from drake_lvdt.actuator.params import ActuatorParams
from drake_lvdt.config import AcquisitionConfig, LoopConfig
from drake_lvdt.control import COMMANDS, CONTROLLERS
from drake_lvdt.demod import DEMODULATORS
from drake_lvdt.demod.post_filter import POST_FILTERS
from drake_lvdt.frontends import FRONT_ENDS
from drake_lvdt.redundancy.redundancy_config import VARIANT_FIELDS as REDUNDANCY_VARIANT_FIELDS
from drake_lvdt.registry import Registry
from drake_lvdt.sensor import TRANSIENT_FILTERS
from drake_lvdt.validation import ParameterError, is_number

#: Fields that hold a variant, by (class, field name).
VARIANT_FIELDS = {
    (AcquisitionConfig, "transient_filter"): TRANSIENT_FILTERS,
    (AcquisitionConfig, "front_end"): FRONT_ENDS,
    (AcquisitionConfig, "demod"): DEMODULATORS,
    (AcquisitionConfig, "post_filter"): POST_FILTERS,
    (LoopConfig, "first_stage"): FIRST_STAGES,
    (LoopConfig, "controller"): CONTROLLERS,
    (LoopConfig, "command"): COMMANDS,
    **REDUNDANCY_VARIANT_FIELDS,
}
#: Fields that also take a preset's name: (class, field name) -> {name: value}.
PRESET_FIELDS = {
    (ActuatorParams, "condition"): CONDITIONS,
}
#: Words that switch an optional part off (``acquisition=none`` is the ideal sensor).
NONE_WORDS = ("none", "off")
#: Optional parts that a path into them starts from other parts, not from defaults.
COPIED_FROM = {(AcquisitionConfig, "converter_b"): lambda acq: acq.range_converter}


@functools.lru_cache(maxsize=None)
def _hints(cls) -> dict:
    return typing.get_type_hints(cls)


def _union_args(cls, name) -> tuple:
    hint = _hints(cls).get(name)
    return typing.get_args(hint) if isinstance(hint, types.UnionType) else (hint,)


def _optional(cls, name) -> bool:
    return type(None) in _union_args(cls, name)


def _field_class(cls, name, data):
    """The dataclass a field holds: a variant's (by the ``name`` in ``data``), or the one in
    its annotation, or the type of its default."""
    registry = VARIANT_FIELDS.get((cls, name))
    if registry is not None:
        return registry[data["name"]] if isinstance(data, dict) and "name" in data \
            else None
    for arg in _union_args(cls, name):
        if dataclasses.is_dataclass(arg):
            return arg
    default = _default(cls, name)
    if dataclasses.is_dataclass(default):
        return type(default)
    return None


def _default(cls, name):
    f = cls.__dataclass_fields__[name]
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return None


def to_dict(obj) -> dict:
    """The tree as plain data: a variant's table starts with ``name``; None is ``"none"``.

    Parameters
    ----------
    obj : dataclass
        A configuration, or any dataclass of its tree.
    """
    out = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        registry = VARIANT_FIELDS.get((type(obj), f.name))
        if value is None:
            out[f.name] = "none"
        elif registry is not None:
            out[f.name] = {"name": registry.name_of(value), **to_dict(value)}
        elif dataclasses.is_dataclass(value):
            out[f.name] = to_dict(value)
        elif isinstance(value, tuple) and value and dataclasses.is_dataclass(value[0]):
            out[f.name] = [to_dict(v) for v in value]
        elif isinstance(value, tuple):
            out[f.name] = _as_lists(value)
        else:
            out[f.name] = value
    return out


def _as_lists(value):
    return [_as_lists(v) if isinstance(v, tuple) else v for v in value]


def get_path(cfg, path: str):
    """The value at ``path`` (dotted; an index selects one of the two ADCs; a part that is
    None for a derived design, such as ``acquisition.converter``, reads as that design).

    Parameters
    ----------
    cfg : LoopConfig
        The configuration (or any dataclass of the tree the path starts from).
    path : str
        The dotted path, e.g. ``acquisition.lvdt.excitation_hz`` (``acquisition.adc.0.bits``: an
        index selects one ADC).
    """
    obj = cfg
    parts = path.split(".")
    for i, part in enumerate(parts):
        here = ".".join(parts[:i + 1])
        if isinstance(obj, tuple) and part.isdigit() and int(part) < len(obj):
            obj = obj[int(part)]
        elif dataclasses.is_dataclass(obj) and part in obj.__dataclass_fields__:
            # a part left None for a derived design (the converter) is read as that design
            obj = obj.resolved(part) if hasattr(obj, "resolved") else getattr(obj, part)
        else:
            raise ParameterError(here, None, "is not a parameter" + _choices(obj))
    return obj


def _choices(obj) -> str:
    if dataclasses.is_dataclass(obj):
        return ": choose one of " + ", ".join(f.name for f in dataclasses.fields(obj))
    return ""


def update(cfg, assignments):
    """A copy of ``cfg`` with each (path, value) of ``assignments`` (a mapping or pairs)
    applied in order, then built and checked once (so parameters that must agree can be
    changed together). Values may be Python values or command-line text. Raises
    ``ParameterError`` naming the path.

    Parameters
    ----------
    cfg : LoopConfig
        The configuration (or another dataclass of the tree; the copy has its type).
    assignments : mapping or iterable of (str, object)
        {path: value} or (path, value) pairs, applied in order; a value is a Python value or
        command-line text.
    """
    items = list(assignments.items() if hasattr(assignments, "items") else assignments)
    data = to_dict(cfg)
    for path, value in items:
        parts = path.split(".") if isinstance(path, str) else []
        if not parts or any(not p for p in parts):
            raise ParameterError("path", path, "is invalid: give a dotted path, e.g. "
                                 "acquisition.lvdt.excitation_hz")
        _set(data, type(cfg), parts, value, "")
    return build(type(cfg), data)


def configure(base=None, **paths):
    """``base`` (default ``LoopConfig()``) with parameters given as keyword arguments, ``__``
    standing for the dots of a path: ``configure(acquisition__noise__rms_v=0.238)``.

    Parameters
    ----------
    base : LoopConfig or None
        The configuration the parameters change; None: ``LoopConfig()``.
    paths : object
        The values by path, ``__`` for each dot.
    """
    return update(LoopConfig() if base is None else base,
                  {k.replace("__", "."): v for k, v in paths.items()})


def replace_path(cfg, path: str, value):
    """``update`` with one assignment.

    Parameters
    ----------
    cfg : LoopConfig
        The configuration (or another dataclass of the tree).
    path : str
        The dotted path.
    value : object
        The new value: a Python value or command-line text, a variant's name, or ``"none"`` /
        ``"off"`` for an optional part.
    """
    return update(cfg, [(path, value)])


def _set(data: dict, cls, parts, value, prefix) -> None:
    name, rest = parts[0], parts[1:]
    here = f"{prefix}.{name}" if prefix else name
    if name not in cls.__dataclass_fields__:
        if name == "name" and not rest and prefix and data.get("name") is not None:
            raise ParameterError(here, value, f"is not a parameter: a variant is chosen by "
                                 f"its group's path, e.g. --set {prefix}={value} (the "
                                 f"'name' key is how --dump-config writes the choice)", None)
        raise ParameterError(here, value, "is not a parameter: choose one of "
                             + ", ".join(cls.__dataclass_fields__), None)
    registry = VARIANT_FIELDS.get((cls, name))
    if not rest:
        if isinstance(value, str) and value.lower() in NONE_WORDS and _optional(cls, name):
            data[name] = "none"
        elif registry is not None:
            variant = _variant(registry, value, here)
            data[name] = {"name": registry.name_of(variant), **to_dict(variant)}
        elif isinstance(value, str) and (cls, name) in PRESET_FIELDS:
            data[name] = to_dict(_preset(PRESET_FIELDS[(cls, name)], value, here))
        elif dataclasses.is_dataclass(value):
            data[name] = to_dict(value)
        else:
            if isinstance(value, str) and isinstance(data.get(name), list):
                value = parse_literal(value)         # an array from the command line
            if isinstance(data.get(name), (dict, list)) and not isinstance(value, (list, tuple)):
                raise ParameterError(here, value, "is a group of parameters: set one of them")
            data[name] = value
        return
    child = data.get(name)
    if child == "none" and (cls, name) in COPIED_FROM:      # starts as its twin's parts
        child = data[name] = to_dict(COPIED_FROM[(cls, name)](build(cls, data)))
    elif child == "none":                    # an optional part switched on by a path into it
        kind = _field_class(cls, name, None)
        if kind is None:
            raise ParameterError(here, None, "is not a group of parameters")
        child = data[name] = to_dict(kind())
    if isinstance(child, list) and child and isinstance(child[0], dict):
        kind = type(_default(cls, name)[0])
        if rest[0].isdigit():
            k = int(rest[0])
            if k >= len(child) or not rest[1:]:
                raise ParameterError(f"{here}.{rest[0]}", value,
                                     f"is invalid: give an index below {len(child)} and a "
                                     "parameter")
            _set(child[k], kind, rest[1:], value, f"{here}.{k}")
        else:                                 # no index: every element
            for k, element in enumerate(child):
                _set(element, kind, rest, value, f"{here}.{k}")
        return
    if not isinstance(child, dict):
        raise ParameterError(here, child, "is not a group of parameters")
    kind = _field_class(cls, name, child)
    _set(child, kind, rest, value, here)


def _preset(presets: dict, value: str, here):
    try:
        return presets[value]
    except KeyError:
        raise ParameterError(here, value, "is unknown: choose one of "
                             + ", ".join(map(repr, presets))) from None


def _variant(registry: Registry, value, here):
    if isinstance(value, str):
        try:
            return registry.default(value)
        except ParameterError as err:
            raise ParameterError(here, value, err.rule) from None
    try:
        registry.of(value)
    except ParameterError as err:
        raise ParameterError(here, type(value).__name__, err.rule) from None
    return value


def build(cls, data: dict, prefix: str = ""):
    """The dataclass ``cls`` from plain data (the layout of :func:`to_dict`; fields left out
    take their defaults), each part validated as it is built.

    Parameters
    ----------
    cls : type
        The dataclass to build.
    data : dict
        Its plain data, in the layout of :func:`to_dict` (fields left out take their defaults).
    prefix : str
        The path of ``cls`` in the tree, named in errors ("" for the root).
    """
    if not isinstance(data, dict):
        raise ParameterError(prefix or cls.__name__, data, "is invalid: must be a table")
    unknown = [k for k in data if k not in cls.__dataclass_fields__ and k != "name"]
    if unknown:
        here = f"{prefix}.{unknown[0]}" if prefix else unknown[0]
        raise ParameterError(here, data[unknown[0]], "is not a parameter: choose one of "
                             + ", ".join(cls.__dataclass_fields__))
    kwargs = {}
    for name in cls.__dataclass_fields__:
        if name not in data:
            continue
        kwargs[name] = _value(cls, name, data[name], f"{prefix}.{name}" if prefix else name)
    try:
        return cls(**kwargs)
    except ParameterError as err:
        raise err.within(prefix) from None
    except TypeError as err:
        raise ParameterError(prefix or cls.__name__, data, f"is invalid: {err}") from None


def _value(cls, name, raw, here):
    if isinstance(raw, str) and raw.lower() in NONE_WORDS and _optional(cls, name):
        return None
    registry = VARIANT_FIELDS.get((cls, name))
    if registry is not None:
        if not (isinstance(raw, dict) and "name" in raw):
            raise ParameterError(here, raw, "is invalid: a variant needs its name, one of "
                                 + ", ".join(map(repr, registry.names())))
        entry = _variant(registry, raw["name"], here)
        return build(type(entry), {k: v for k, v in raw.items() if k != "name"}, here)
    default = _default(cls, name)
    if isinstance(raw, dict):
        kind = _field_class(cls, name, raw)
        if kind is None:
            raise ParameterError(here, raw, "is not a group of parameters")
        return build(kind, raw, here)
    if isinstance(raw, list) and raw and isinstance(raw[0], dict):
        kind = type(default[0]) if isinstance(default, tuple) and default else None
        if kind is None:
            raise ParameterError(here, raw, "is not a list of parameter groups")
        return tuple(build(kind, element, f"{here}.{k}") for k, element in enumerate(raw))
    return _coerce_scalar(cls, name, raw, default, here)


def _coerce_scalar(cls, name, raw, default, here):
    args = _union_args(cls, name)
    if isinstance(raw, str) and str not in args:
        raw = parse_literal(raw)
    if float in args and is_number(raw):
        return float(raw)
    if int in args and float not in args and isinstance(raw, float):
        if raw.is_integer():
            raise ParameterError(here, raw, "is invalid: must be an integer (write it "
                                 "without a decimal point)")
        raise ParameterError(here, raw, "is invalid: must be an integer")
    if isinstance(default, tuple) or tuple in args or any(
            typing.get_origin(a) is tuple for a in args):
        if isinstance(raw, list):
            return _as_tuple(raw)
    return raw


def _as_tuple(value):
    if isinstance(value, (list, tuple)):
        return tuple(_as_tuple(v) for v in value)
    return value


def parse_literal(text: str):
    """A command-line value: a TOML literal (number, boolean, quoted string, array), else the
    text itself.

    Parameters
    ----------
    text : str
        A value as given on the command line.
    """
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def from_dict(data: dict, base=None):
    """A LoopConfig from plain data in the layout of :func:`to_dict` (any part of it: what is
    left out keeps ``base``'s value, default ``LoopConfig()``).

    Parameters
    ----------
    data : dict
        Plain data in the layout of :func:`to_dict` (any part of the tree).
    base : LoopConfig or None
        The configuration whose values fill what is left out; None: ``LoopConfig()``.
    """
    base = LoopConfig() if base is None else base
    return update(base, _flatten(data, ""))


def _flatten(data, prefix):
    items = []
    keys = sorted(data, key=lambda k: k != "name")     # a variant's name first
    for key in keys:
        value = data[key]
        path = f"{prefix}.{key}" if prefix else key
        if key == "name" and prefix:
            items.append((prefix, value))
        elif isinstance(value, dict):
            items += _flatten(value, path)
        elif isinstance(value, list) and value and isinstance(value[0], dict):
            for k, element in enumerate(value):
                items += _flatten(element, f"{path}.{k}")
        else:
            items.append((path, value))
    return items


def load_toml(text: str, base=None, source: str | None = None):
    """A LoopConfig from TOML text (what :func:`dump_toml` writes, or any part of it);
    ``source``, the file it came from, is named in every error (with the line of the key
    where it can be found).

    Parameters
    ----------
    text : str
        The TOML text (a leading byte-order mark is dropped).
    base : LoopConfig or None
        The configuration whose values fill what is left out; None: ``LoopConfig()``.
    source : str | None
        The file the text came from, named in every error; None: not from a file.
    """
    option = "--config" if source else "config"
    if text.startswith("\ufeff"):
        text = text[1:]                   # a byte-order mark, as Windows editors write
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        hint = ""
        try:
            json.loads(text)
            hint = " (the file is JSON: --config takes TOML, as --dump-config writes it)"
        except ValueError:
            pass
        raise ParameterError(option, source or "TOML", f"is not valid TOML: {err}{hint}",
                             None) from None
    try:
        return from_dict(data, base)
    except ParameterError as err:
        if not source:
            raise
        line = _toml_line(text, err.name)
        where = f"{source}:{line}" if line else source
        raise ParameterError(f"--config {where}: {err.name}", err.value, err.rule,
                             err.unit or None) from None


def _toml_line(text: str, path: str) -> int | None:
    """The line of ``path``'s key in TOML ``text`` (a table header and a key), if there is
    exactly one."""
    table, found = "", []
    for k, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if line.startswith("["):
            table = line.strip("[] ")
            continue
        key = line.partition("=")[0].strip()
        if key and "=" in line and ".".join(filter(None, (table, key))) == path:
            found.append(k)
    return found[0] if len(found) == 1 else None


def dump_toml(cfg) -> str:
    """The whole tree as TOML (read back by :func:`load_toml` to an equal configuration).

    Parameters
    ----------
    cfg : LoopConfig
        The configuration.
    """
    lines = []
    _emit(to_dict(cfg), [], lines)
    return "\n".join(lines).strip() + "\n"


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise ParameterError("config value", v, "has no TOML form")


def _emit(table: dict, path: list, lines: list) -> None:
    def is_table_list(v):
        return isinstance(v, list) and v and isinstance(v[0], dict)

    scalars = {k: v for k, v in table.items() if not isinstance(v, dict) and not is_table_list(v)}
    if path:
        lines.append(f"\n[{'.'.join(path)}]")
    for k, v in scalars.items():
        lines.append(f"{k} = {_toml_value(v)}")
    for k, v in table.items():
        if isinstance(v, dict):
            _emit(v, path + [k], lines)
    for k, v in table.items():
        if is_table_list(v):
            for element in v:
                lines.append(f"\n[[{'.'.join(path + [k])}]]")
                for kk, vv in element.items():
                    if not isinstance(vv, dict):
                        lines.append(f"{kk} = {_toml_value(vv)}")
                for kk, vv in element.items():
                    if isinstance(vv, dict):
                        _emit(vv, path + [k, kk], lines)
