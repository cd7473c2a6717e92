"""Studies as entries: a ``Study`` subclass is a command of ``drake-lvdt`` (its options, its
help, its run) with nothing else edited; an incomplete one is refused when it is defined."""

import pytest

from drake_lvdt.cli import build_parser, main
from drake_lvdt.studies.study import STUDIES, Study
from drake_lvdt.validation import ParameterError


@pytest.fixture
def toy():
    """A study defined here, removed after the test."""

    class Toy(Study, name="toy-study", help="a study defined by a test"):
        def add_arguments(self, p):
            p.add_argument("--count", type=int, default=3, help="how many")

        def run(self, args):
            if args.count < 1:
                raise ParameterError("--count", args.count, "is invalid: at least 1", None)
            print("toy " * args.count)
            return 7

    yield Toy
    STUDIES.remove("toy-study")


def test_a_defined_study_is_a_command(toy, capsys):
    parser = build_parser()
    assert list(parser.commands)[-1] == "toy-study"          # after the built-in ones
    assert "how many (default: 3)" in parser.commands["toy-study"].format_help()
    assert main(["toy-study", "--count", "2"]) == 7
    assert capsys.readouterr().out.split() == ["toy", "toy"]
    assert main(["toy-study", "--count", "0"]) == 2            # refused, one line, exit 2
    assert "--count = 0 is invalid" in capsys.readouterr().err


def test_the_built_in_commands_keep_their_order():
    assert STUDIES.names() == (
        "run", "step", "reproduce", "bench", "diagram", "analyze", "envelope", "robustness",
        "readings", "identify", "real-lvdt", "post-filter", "demod-study", "montecarlo",
        "faults", "thresholds", "fdi", "safety")


def test_an_incomplete_study_is_refused():
    with pytest.raises(ParameterError, match="must provide run"):
        class NoRun(Study, name="no-run", help="x"):
            pass
    with pytest.raises(ParameterError, match="must give help"):
        class NoHelp(Study, name="no-help"):
            def run(self, args):
                return 0
    with pytest.raises(ParameterError, match="lowercase words joined by '-'"):
        class BadName(Study, name="Bad_Name", help="x"):
            def run(self, args):
                return 0
    assert not {"no-run", "no-help", "Bad_Name"} & set(STUDIES.names())


def test_every_table_but_chapter_4_has_its_function():
    from drake_lvdt.studies.tables import tables

    for table in tables().values():
        assert (table.compute is None) == (table.study == "chapter4"), table.id
        assert bool(table.announce) == (table.study == "extras"), table.id
