"""The command-line options the studies share, and the checks they make before any work.

The configuration options (``--config FILE``, ``--set PATH=VALUE``, ``--dump-config``,
``--temperature-c`` and the flight condition), the Dask options (``--scheduler``,
``--workers``), the output paths (a file or folder tried before any simulation) and the
lists of values. ``step``, ``run``, ``analyze`` and ``montecarlo`` build a
:class:`~drake_lvdt.config.LoopConfig` from, in order: the defaults, ``--config FILE``
(TOML), the command's own options, and ``--set`` (repeatable); ``--dump-config`` prints the
result as TOML and stops.
"""

from __future__ import annotations

from pathlib import Path

from drake_lvdt.validation import ParameterError


def writable_file(option: str, path: str | None, suffixes=None) -> Path | None:
    """The path of an output file, after checking its suffix and that its folder can be
    created and written to (a file is created and removed there)."""
    if path is None:
        return None
    p = Path(path)
    if suffixes and p.suffix.lower() not in suffixes:
        raise ParameterError(option, path, f"is invalid: the file must end in "
                             f"{' or '.join(suffixes)}", None)
    if p.is_dir():
        raise ParameterError(option, path, "is a folder: give a file name", None)
    folder = p.parent if str(p.parent) else Path(".")
    try:
        writable_dir(option, folder)
    except ParameterError as err:
        reason = err.rule.removeprefix("is not writable: ")
        raise ParameterError(option, path, f"cannot be written: the folder {folder} cannot "
                             f"hold it ({reason})", None) from None
    return p


def writable_dir(option: str, path) -> Path:
    """The output folder ``path``, created, after checking that a file can be written there."""
    p = Path(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
        probe = p / ".drake_lvdt_write_test"
        probe.write_text("")
        probe.unlink()
    except OSError as err:
        message = f"is not writable: {err.strerror or err}"
        raise ParameterError(option, str(path), message, None) from None
    return p


def parse_set(items) -> list[tuple[str, str]]:
    """The (path, value) pairs of the ``--set PATH=VALUE`` options, each checked for its form."""
    out = []
    for item in items or ():
        path, sep, value = item.partition("=")
        if not sep or not path.strip():
            raise ParameterError("--set", item, "is invalid: write PATH=VALUE, e.g. "
                                 "acquisition.lvdt.excitation_hz=2500", None)
        if not value.strip():
            raise ParameterError("--set", item, "is invalid: the value after '=' is empty",
                                 None)
        out.append((path.strip(), value.strip()))
    return out


def base_config(args, base=None):
    """``base`` (default ``LoopConfig()``) with ``--config FILE`` (TOML, UTF-8, a byte-order
    mark allowed) on top."""
    from drake_lvdt.config import LoopConfig
    from drake_lvdt.config_io import load_toml
    from drake_lvdt.validation import read_text

    cfg = LoopConfig() if base is None else base
    if getattr(args, "config", None) is not None:
        if not args.config.strip():
            raise ParameterError("--config", args.config, "is empty: give a TOML file", None)
        path = Path(args.config)
        if path.is_dir():
            raise ParameterError("--config", args.config, "is a folder: give a TOML file", None)
        cfg = load_toml(read_text(path, "--config"), cfg, source=str(path))
    return cfg


def overrides(option_path: str, set_path: str) -> bool:
    """A ``--set`` of ``set_path`` replaces what an option set at ``option_path``: the same
    path, or a group that holds it."""
    return set_path == option_path or option_path.startswith(set_path + ".")


def finish_config(cfg, args, assignments):
    """``cfg`` with the command's options (``assignments``: (path, value[, option])), then
    ``--set`` (last), then ``--temperature-c``. An option whose path a ``--set`` replaces
    has no effect: refused, naming both."""
    from drake_lvdt.config_io import update

    options = [(path, getattr(args, option), f"--{option}")
               for option, path in CONDITION_OPTIONS.items() if given(args, option)]
    options += [(a[0], a[1], a[2] if len(a) > 2 else None) for a in assignments]
    sets = parse_set(getattr(args, "set", None))
    for path, value, option in options:
        for set_path, set_value in sets:
            if option and overrides(path, set_path):
                raise ParameterError(option, value, f"has no effect: --set {set_path}="
                                     f"{set_value} replaces it (give one of them)", None)
    cfg = update(cfg, [(p, v) for p, v, _ in options] + sets)
    temperature = getattr(args, "temperature", None)
    if temperature is not None:
        from drake_lvdt.tolerance.model import at_temperature
        from drake_lvdt.validation import check_range
        check_range("--temperature-c", temperature, -273.0, 300.0, "degC")
        cfg = at_temperature(cfg, temperature)
    return cfg


#: The flight-condition options of the commands that simulate or linearise, applied in this
#: order (a preset, then airspeed or altitude changed from it).
CONDITION_OPTIONS = {"condition": "actuator.condition",
                     "airspeed": "actuator.condition.airspeed_m_s",
                     "altitude": "actuator.condition.altitude_m"}


def given(args, name) -> bool:
    """Whether option ``name`` (its dest) was given on the command line (``main`` records
    them; without that record, whether it holds a value)."""
    explicit = getattr(args, "explicit", None)
    if explicit is not None:
        return name in explicit
    return getattr(args, name, None) is not None


def refuse_with_dump_config(args, names) -> None:
    """``--dump-config`` prints the configuration and stops: an option that only acts on a
    run (an output file, the jobs, the output folder) has no effect beside it."""
    if not getattr(args, "dump_config", False):
        return
    for name in names:
        if given(args, name):
            raise ParameterError(option_flag(name), getattr(args, name), "has no effect with "
                                 "--dump-config, which prints the configuration and stops",
                                 None)


def option_flag(name: str) -> str:
    """The option of the dest ``name`` (``noise_vrms`` -> ``--noise-vrms``)."""
    return "--" + name.replace("_", "-")


def study_base(args, default, check):
    """The base configuration of a study: ``default`` with ``--config``, the options and
    ``--set`` (``finish_config``), refused where the study would ignore it (``check``);
    beside ``--dump-config``, the study's own options are refused."""
    refuse_with_dump_config(args, ("out", "jobs", "seeds", "frames", "only", "quick"))
    base = finish_config(base_config(args, default), args, [])
    check(base)
    return base


def seeded_study_start(args, default, check):
    """(base, output folder) of a study over ``--seeds`` seeds on ``--jobs`` processes:
    ``study_base``, then with ``--dump-config`` the base printed and (base, None); else
    ``--seeds`` (at least 2) and ``--jobs`` (at least 1) checked and ``--out`` created."""
    from drake_lvdt.validation import check_int_at_least

    base = study_base(args, default, check)
    if args.dump_config:
        print_config(base)
        return base, None
    check_int_at_least("--seeds", args.seeds, 2)
    check_int_at_least("--jobs", args.jobs, 1)
    return base, writable_dir("--out", args.out)


def print_config(base) -> int:
    """``--dump-config``: print ``base`` as TOML; the exit status 0."""
    from drake_lvdt.config_io import dump_toml
    print(dump_toml(base), end="")
    return 0


def split_list(option: str, text: str) -> list[str]:
    """The comma-separated items of ``text``; an empty list or an empty item (``1,,2``) is
    refused (an empty list never means "everything")."""
    items = [t.strip() for t in text.split(",")]
    if not text.strip():
        raise ParameterError(option, text, "is empty: give at least one item (leave the "
                             "option out for the default)", None)
    if not all(items):
        raise ParameterError(option, text, "has an empty item: separate the items with one "
                             "comma each", None)
    return items


def number_list(option: str, text: str, unit: str, example: str) -> tuple:
    """``split_list`` of numbers."""
    items = split_list(option, text)
    try:
        return tuple(float(f) for f in items)
    except ValueError:
        raise ParameterError(option, text, f"is invalid: give comma-separated numbers in "
                             f"{unit}, e.g. {example}", None) from None


def add_config_options(p, temperature: bool = True, condition: bool = True) -> None:
    """Add ``--config``, ``--set``, ``--dump-config`` (and ``--temperature-c`` and the
    flight-condition options unless told not to) to the parser ``p``."""
    if temperature:
        p.add_argument("--temperature-c", dest="temperature", type=float, default=None,
                       help="temperature of the parts [degC]: the temperature coefficients "
                            "of drake_lvdt/tolerance/tolerances.csv applied to the "
                            "configuration's values, the demodulator's constants kept "
                            "(default: the parts' nominal values)")
    p.add_argument("--config", metavar="FILE", default=None,
                   help="TOML configuration (see --dump-config), applied before the options")
    p.add_argument("--set", metavar="PATH=VALUE", action="append", default=None,
                   help="set any parameter of the configuration tree, e.g. "
                        "acquisition.lvdt.excitation_hz=2500 (repeatable, applied last; "
                        "a variant's name selects it, 'none' switches a part off)")
    p.add_argument("--dump-config", action="store_true",
                   help="print the resulting configuration as TOML and stop")
    if condition:
        add_condition_options(p)


def check_dask_options(args) -> None:
    """``--scheduler`` reads as an address; ``--workers`` at least 1, and only for the
    LocalCluster (an existing cluster has its own workers)."""
    from drake_lvdt.dask_runner import check_scheduler
    from drake_lvdt.validation import check_int_at_least

    check_scheduler(args.scheduler)
    if args.workers is not None:
        if args.scheduler:
            raise ParameterError("--workers", args.workers, "has no effect with --scheduler: "
                                 "the existing cluster has its own workers", None)
        check_int_at_least("--workers", args.workers, 1)


def add_grid_study_options(p, out: str, quick: str, grid_sets: str) -> None:
    """The options of a study over a grid about a base loop (envelope, robustness)."""
    p.add_argument("--out", default=out, help="output folder")
    p.add_argument("--jobs", type=int, default=2, help="parallel processes")
    p.add_argument("--quick", action="store_true", help=quick)
    p.add_argument("--config", metavar="FILE", default=None,
                   help=f"TOML configuration of the base loop ({grid_sets})")
    p.add_argument("--set", metavar="PATH=VALUE", action="append", default=None,
                   help="set a parameter of the base loop (repeatable)")


def add_dask_options(p) -> None:
    """Add ``--scheduler`` and ``--workers`` to the parser ``p``."""
    p.add_argument("--scheduler", default=None, metavar="ADDR",
                   help="an existing Dask scheduler, e.g. tcp://HOST:8786 (default: a "
                        "LocalCluster on this machine)")
    p.add_argument("--workers", type=int, default=None,
                   help="LocalCluster worker processes (default: the CPUs)")


def add_condition_options(p) -> None:
    """Add ``--condition``, ``--airspeed`` and ``--altitude`` to the parser ``p``."""
    from drake_lvdt.actuator.aero import CONDITIONS, MAX_ALTITUDE_M

    p.add_argument("--condition", choices=tuple(CONDITIONS), default=None,
                   help="flight condition: the hinge load's dynamic pressure and airspeed "
                        "(default: the configuration's, sizing)")
    p.add_argument("--airspeed", type=float, default=None, metavar="M_PER_S",
                   help="true airspeed [m/s], replacing the condition's")
    p.add_argument("--altitude", type=float, default=None, metavar="M",
                   help=f"ISA altitude [m], 0 to {MAX_ALTITUDE_M:g}, replacing the condition's")


def refuse_grid_paths(args, study: str, grid_paths) -> None:
    """Refuse a ``--set`` that the study's grid overrides at every point."""
    for path, value in parse_set(args.set):
        for grid_path in grid_paths:
            if overrides(path, grid_path) or overrides(grid_path, path):
                raise ParameterError("--set", f"{path}={value}", f"has no effect: the "
                                     f"{study}'s grid sets {grid_path} at every point "
                                     "(conditions, controllers, sensors, commands, the "
                                     "uncertainty set)", None)
