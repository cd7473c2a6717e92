"""Command line: ``drake-lvdt COMMAND [options]``, each command with its own ``--help``; the
README lists them in tables (``tests/test_docs.py`` checks those against this parser).

Every parameter is checked, and every output path tried, before any simulation starts; a bad
one stops the command with exit status 2 and a message naming it. ``step``, ``run``,
``analyze`` and ``montecarlo`` build a :class:`~drake_lvdt.config.LoopConfig` from, in order:
the defaults, ``--config FILE`` (TOML), the command's own options, and ``--set PATH=VALUE``
(repeatable); ``--dump-config`` prints the result as TOML and stops. ``envelope`` and
``robustness`` take ``--config`` and ``--set`` for the base loop their grids vary.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading

from drake_lvdt.validation import ParameterError


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Shows every option's default: its value, unless the help names it already (options
    whose default is "the configuration's value" say what that is)."""

    def _get_help_string(self, action):
        text = action.help or ""
        if ("default" in text or action.default is None or action.default is False
                or action.default == argparse.SUPPRESS):
            return text
        return f"{text} (default: %(default)s)"


def explicit_options(parser, argv: list[str]) -> set[str]:
    """The dests of the options ``argv`` gives (``--opt V`` or ``--opt=V``)."""
    commands = getattr(parser, "commands", {})
    if not argv or argv[0] not in commands:
        return set()
    actions = commands[argv[0]]._option_string_actions
    return {actions[t.partition("=")[0]].dest for t in argv[1:]
            if t.startswith("--") and t.partition("=")[0] in actions}


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``drake-lvdt``: one sub-command per registered study
    (``studies.study.STUDIES``, a :class:`~drake_lvdt.studies.study.Study` subclass in the
    study's own module), in the registry's order."""
    from drake_lvdt.studies.study import STUDIES

    parser = argparse.ArgumentParser(prog="drake-lvdt", description=__doc__,
                                     formatter_class=HelpFormatter)
    sub = parser.add_subparsers(dest="subcommand", required=True)
    for cls in STUDIES:
        study = cls()
        p = sub.add_parser(cls.name, help=cls.help, description=cls.description,
                           formatter_class=HelpFormatter)
        study.add_arguments(p)
        p.set_defaults(func=study.run)
    parser.commands = dict(sub.choices)        # for join_dashed_values
    return parser


def join_dashed_values(parser, argv: list[str]) -> list[str]:
    """``--opt VALUE`` as ``--opt=VALUE`` where VALUE starts with '-' but is no option of the
    command (``--temperature-range -55,125``, ``--times -1``): argparse would read it as an
    unknown option."""
    commands = getattr(parser, "commands", {})
    if not argv or argv[0] not in commands:
        return argv
    actions = commands[argv[0]]._option_string_actions
    takes_value = {opt for opt, a in actions.items() if a.nargs is None}
    out, i = [argv[0]], 1
    while i < len(argv):
        token = argv[i]
        if (token in takes_value and i + 1 < len(argv) and argv[i + 1].startswith("-")
                and argv[i + 1] not in actions):
            out.append(f"{token}={argv[i + 1]}")
            i += 2
        else:
            out.append(token)
            i += 1
    return out


def _stop_on_sigterm(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


def main(argv=None) -> int:
    """Run a command: exit 0 (done), 2 (a bad input, refused before any work, one line),
    130 (interrupted: Ctrl-C, SIGTERM or a lost scheduler; one line says what is kept)."""
    parser = build_parser()
    argv = join_dashed_values(parser, sys.argv[1:] if argv is None else list(argv))
    args = parser.parse_args(argv)
    args.explicit = explicit_options(parser, argv)
    from drake_lvdt.validation import Interrupted

    previous = signal.getsignal(signal.SIGTERM)
    on_main = threading.current_thread() is threading.main_thread()
    if on_main:
        signal.signal(signal.SIGTERM, _stop_on_sigterm)
    try:
        return args.func(args)
    except ParameterError as err:  # say which, exit before simulating
        print(f"error: {err}", file=sys.stderr)
        return 2
    except Interrupted as err:
        print(err, file=sys.stderr)
        return 130
    except KeyboardInterrupt as err:
        how = "SIGTERM" if str(err).startswith("signal") else "Ctrl-C"
        print(f"interrupted ({how}) before {args.subcommand} finished: it writes its results "
              "at its end, so none were written; run the same command again", file=sys.stderr)
        return 130
    finally:
        if on_main:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
