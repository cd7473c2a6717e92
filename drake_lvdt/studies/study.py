"""A study is a command of ``drake-lvdt``: its name, its help, its options and what it runs.

Each study is a subclass of :class:`Study` in the study's own module; defining the class
registers it in :data:`STUDIES`, and the command line (``cli.build_parser``) adds one
sub-command per registered study, in the registry's order::

    class Envelope(Study, name="envelope", help="margins over the flight envelope"):
        def add_arguments(self, parser):
            parser.add_argument("--out", default="results/envelope", help="output folder")

        def run(self, args) -> int:
            ...                      # check every option, then compute and write the files
            return 0

``run`` checks its arguments before any work (a ``ParameterError`` names the option) and
returns the exit status. The options the studies share (``--config``, ``--set``,
``--dump-config``, the Dask options, the output paths) are written once, in
``studies.options``. The built-in studies are the modules of :data:`STUDIES`; a third-party
package's study is a module of the ``drake_lvdt.variants`` entry-point group.
"""

from __future__ import annotations

from typing import ClassVar

from drake_lvdt.registry import Registry
from drake_lvdt.validation import ParameterError

#: The commands, in the order ``drake-lvdt --help`` lists them.
STUDIES = Registry("command", dashed=True, modules=(
    "drake_lvdt.studies.steps",
    "drake_lvdt.studies.tables",
    "drake_lvdt.bench",
    "drake_lvdt.diagrams",
    "drake_lvdt.studies.frequency_analysis",
    "drake_lvdt.studies.envelope",
    "drake_lvdt.studies.robustness",
    "drake_lvdt.studies.chapter4_readings",
    "drake_lvdt.studies.chapter4_identification",
    "drake_lvdt.studies.real_lvdt",
    "drake_lvdt.studies.post_filter_study",
    "drake_lvdt.studies.demod_study",
    "drake_lvdt.studies.montecarlo",
    "drake_lvdt.studies.fault_catalogue",
    "drake_lvdt.studies.redundancy_thresholds",
    "drake_lvdt.studies.fdi",
    "drake_lvdt.studies.safety",
))


class Study:
    """The base of every command: ``name``, ``help`` (and ``description``, the text of its
    own ``--help``, default none) are class keywords; a subclass with ``name`` is
    registered in :data:`STUDIES` when it is defined."""

    name: ClassVar[str]
    help: ClassVar[str]
    description: ClassVar[str | None] = None

    def __init_subclass__(cls, name: str | None = None, help: str | None = None,
                          description: str | None = None, **kwargs):
        super().__init_subclass__(**kwargs)
        if name is None:
            return
        if not help:
            raise ParameterError(f"command {name!r}", cls.__name__, "is incomplete: must "
                                 "give help=", unit=None)
        if cls.run is Study.run:
            raise ParameterError(f"command {name!r}", cls.__name__, "is incomplete: must "
                                 "provide run", unit=None)
        cls.name, cls.help, cls.description = name, help, description
        STUDIES.add(cls)

    def add_arguments(self, parser) -> None:
        """Add the command's options to its ``argparse`` parser (none by default).

        Parameters
        ----------
        parser : argparse.ArgumentParser
            The command's parser.
        """

    def run(self, args) -> int:
        """Check the options, run the study and write its files.

        Parameters
        ----------
        args : argparse.Namespace
            The parsed options (``args.explicit``: the ones given on the command line).

        Returns
        -------
        int
            The exit status (0: done; 1: done, and a result misses its requirement).
        """
        raise NotImplementedError
