"""The README and docs/ against the code they describe: the command tables and every
``drake-lvdt`` invocation against the parser, the registries' entries as the registries have
them, the module paths against the package, the ``--set`` examples against the configuration
tree. What each module is, and each public function's parameters, are its docstrings'
(``tests/test_docstrings.py``)."""

import re
from pathlib import Path

import pytest

from drake_lvdt.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
OPTION = re.compile(r"--[a-z][a-z0-9-]*")
NAME = re.compile(r"`([a-z][a-z0-9_]*)`")


def _subparsers() -> dict:
    """Each command's parser, by name (argparse has no public way to list them)."""
    parser = build_parser()
    (action,) = [a for a in parser._actions if a.dest == "subcommand"]
    return action.choices


COMMANDS = _subparsers()


def _rows(prefix: str):
    """The README's table rows whose first cell starts with ``prefix``, split into cells."""
    return [[c.strip() for c in line.strip().strip("|").split(" | ")]
            for line in README.splitlines() if line.startswith("| `" + prefix)]


def _options(parser) -> dict:
    return {s: a for a in parser._actions for s in a.option_strings}


def test_every_command_has_a_row():
    listed = {re.match(r"`drake-lvdt ([a-z-]+)", row[0]).group(1)
              for row in _rows("drake-lvdt ")}
    assert listed == set(COMMANDS)


STEP_ROWS = _rows("--")
STEP = _options(COMMANDS["step"])


def test_step_rows_name_step_options():
    for row in STEP_ROWS:
        named = set(OPTION.findall(row[0]))
        assert named and named <= set(STEP), row[0]


@pytest.mark.parametrize("row", [r for r in STEP_ROWS
                                 if any(STEP[o].choices for o in OPTION.findall(r[0]))],
                         ids=lambda r: OPTION.findall(r[0])[0])
def test_step_choices_are_the_registries(row):
    """The names a row gives are exactly the option's choices (its registry's entries)."""
    (option,) = [o for o in OPTION.findall(row[0]) if STEP[o].choices]
    choices = set(STEP[option].choices)
    spelled = set(re.findall(r"[a-z][a-z0-9_]*", OPTION.sub("", row[0]))) | set(
        NAME.findall(row[1]))
    assert spelled == choices, option


DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: p.name)
def test_module_paths_exist(doc):
    """Every module a document names by its path (``demod/analog.py``,
    ``drake_lvdt/loop.py``, ``tests/test_docs.py``) is in the repository."""
    paths = set(re.findall(r"`((?:[a-z_]+/)+[a-z_0-9]+\.py)`", doc.read_text()))
    missing = [p for p in paths if not ((ROOT / p).exists() or (ROOT / "drake_lvdt" / p).exists())]
    assert not missing, missing


def test_architecture_tree_lists_each_registry():
    """The configuration tree of docs/architecture.md gives each variant field's registry and
    its entries; they must be the registry's, in its order."""
    from drake_lvdt.actuator.first_stage import FIRST_STAGES
    from drake_lvdt.control import COMMANDS, CONTROLLERS
    from drake_lvdt.demod import DEMODULATORS
    from drake_lvdt.demod.post_filter import POST_FILTERS
    from drake_lvdt.frontends import FRONT_ENDS
    from drake_lvdt.redundancy.redundancy_config import EXCITATIONS, SENSOR_ARRANGEMENTS
    from drake_lvdt.sensor import TRANSIENT_FILTERS

    registries = {"DEMODULATORS": DEMODULATORS, "COMMANDS": COMMANDS,
                  "CONTROLLERS": CONTROLLERS, "FRONT_ENDS": FRONT_ENDS,
                  "FIRST_STAGES": FIRST_STAGES, "TRANSIENT_FILTERS": TRANSIENT_FILTERS,
                  "POST_FILTERS": POST_FILTERS, "SENSOR_ARRANGEMENTS": SENSOR_ARRANGEMENTS,
                  "EXCITATIONS": EXCITATIONS}
    tree = (ROOT / "docs" / "architecture.md").read_text().split("```\nLoopConfig", 1)[1]
    tree = tree.split("```", 1)[0].splitlines()
    listed = {}
    for k, line in enumerate(tree):
        found = re.search(r"<([A-Z_]+)>\s+(.*)", line)
        if not found:
            continue
        text = found.group(2)
        for more in tree[k + 1:]:       # the list continues on lines of its own column
            if not more.startswith(" " * 40):
                break
            text += " " + more.strip()
        listed[found.group(1)] = [part.split()[0] for part in text.split("|")]
    assert set(listed) == set(registries)
    for name, registry in registries.items():
        assert listed[name] == list(registry.names()), name


def _invocations(text: str):
    """(command, the text that follows it) for each ``drake-lvdt COMMAND ...`` of a document,
    to the end of its code span or line."""
    for found in re.finditer(r"drake-lvdt ([a-z][a-z-]*)([^`\n]*)", text):
        yield found.group(1), found.group(2)


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: p.name)
def test_every_invocation_uses_options_its_command_has(doc):
    wrong = []
    for command, rest in _invocations(doc.read_text()):
        if command not in COMMANDS:
            wrong.append(f"drake-lvdt {command}")
            continue
        known = _options(COMMANDS[command])
        wrong += [f"drake-lvdt {command} {o}" for o in OPTION.findall(rest) if o not in known]
    assert not wrong, wrong


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: p.name)
def test_every_set_example_is_a_valid_assignment(doc):
    """Each concrete ``--set PATH=VALUE`` a document gives is accepted by the configuration
    tree (placeholders in capitals are skipped)."""
    from drake_lvdt.config import LoopConfig
    from drake_lvdt.config_io import update

    for path, value in re.findall(r"--set ([a-z_.0-9]+)=([^\s`)|]+)", doc.read_text()):
        if value.isupper():
            continue
        update(LoopConfig(), {path: value})
