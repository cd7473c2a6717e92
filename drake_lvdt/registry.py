"""Registries of the model's variants: a variant is a class, a registry maps names to classes.

Each kind of variant (a demodulator, a front end, a first stage, a transient filter, a
controller, a command profile, ...) has an abstract base, a frozen dataclass that subclasses
:class:`Variant` and names its :class:`Registry`. A variant is a frozen dataclass subclass of
that base: its fields are its parameters, its methods its behaviour, and its name, label,
colour and description are class keywords, so defining the class registers it::

    from drake_lvdt.demod.frame import Demodulator

    @dataclass(frozen=True)
    class Toy(Demodulator, name="toy", label="toy", color="tab:olive"):
        def amplitudes(self, codes_a, codes_b, spec):
            ...

A class that lacks one of its kind's abstract methods or required class attributes is refused
when it is defined, with a ``ParameterError`` naming it and what it lacks. A subclass without
``name`` is an intermediate base and is not registered.

The configuration holds variants as instances; an instance pickles by reference to its class,
so a worker process that unpickles it imports the module that defines it. A lookup by name
first imports the kind's built-in modules (``Registry(modules=...)``) and the modules of the
``drake_lvdt.variants`` entry-point group (a third-party package's variants), so names resolve
in any process.
"""

from __future__ import annotations

import importlib
import re
from importlib import metadata
from typing import ClassVar

from drake_lvdt.validation import ParameterError

#: The entry-point group whose modules define third-party variants (each loaded once).
ENTRY_POINT_GROUP = "drake_lvdt.variants"

_entry_points_loaded = False
#: A dashed name: lowercase words joined by '-' ("real-lvdt").
_DASHED = re.compile(r"[a-z][a-z0-9]*(-[a-z0-9]+)*")


def load_entry_points() -> None:
    """Import every module of the ``drake_lvdt.variants`` entry-point group (once)."""
    global _entry_points_loaded
    if _entry_points_loaded:
        return
    _entry_points_loaded = True
    for entry_point in metadata.entry_points(group=ENTRY_POINT_GROUP):
        entry_point.load()


class Registry:
    """The variants of one kind, by name: built-in ones in the order of ``modules`` (then
    their order of definition), others after them in their order of definition.

    Parameters
    ----------
    kind : str
        What the variants are ("demodulator", "front end", ...), for messages.
    modules : tuple of str
        Import paths of the modules that define the built-in variants, imported on the
        first lookup.
    dashed : bool
        Names are lowercase words joined by '-' (the commands), not identifiers.
    """

    def __init__(self, kind: str, modules: tuple = (), dashed: bool = False):
        self.kind = kind
        self.modules = tuple(modules)
        self.dashed = dashed
        self._classes: dict[str, type] = {}
        self._ordered: dict[str, type] | None = None
        self._loaded = False

    def add(self, cls: type) -> None:
        """Register ``cls`` under ``cls.name`` (called when the class is defined).

        Parameters
        ----------
        cls : type
            The variant's class (registered under its class attribute ``name``).
        """
        name = cls.name
        if self.dashed and not (isinstance(name, str) and _DASHED.fullmatch(name)):
            raise ParameterError(f"{self.kind} name", name, "is invalid: must be lowercase "
                                 "words joined by '-'")
        if not self.dashed and not (isinstance(name, str) and name.isidentifier()):
            raise ParameterError(f"{self.kind} name", name, "is invalid: must be an identifier")
        old = self._classes.get(name)
        if old is not None and (old.__module__, old.__qualname__) != (cls.__module__,
                                                                       cls.__qualname__):
            raise ParameterError(f"{self.kind} name", name, "is already registered by "
                                 f"{old.__module__}.{old.__qualname__}")
        self._classes[name] = cls
        self._ordered = None

    def remove(self, name: str) -> None:
        """Remove a variant (for tests that define their own).

        Parameters
        ----------
        name : str
            A registered name.
        """
        self[name]
        del self._classes[name]
        self._ordered = None

    def _all(self) -> dict[str, type]:
        if not self._loaded:
            self._loaded = True             # a module's own lookups see what is defined
            try:
                for module in self.modules:
                    importlib.import_module(module)
                load_entry_points()
            except BaseException:
                self._loaded = False
                raise
        if self._ordered is None:
            rank = {m: i for i, m in enumerate(self.modules)}
            seq = {name: i for i, name in enumerate(self._classes)}
            names = sorted(self._classes, key=lambda n: (
                rank.get(self._classes[n].__module__, len(rank)), seq[n]))
            self._ordered = {n: self._classes[n] for n in names}
        return self._ordered

    def __getitem__(self, name: str) -> type:
        try:
            return self._all()[name]
        except (KeyError, TypeError):
            raise ParameterError(self.kind, name, "is unknown: choose one of "
                                 + ", ".join(map(repr, self._all()))) from None

    def __contains__(self, name) -> bool:
        return name in self._all()

    def __iter__(self):
        return iter(self._all().values())

    def __len__(self) -> int:
        return len(self._all())

    def names(self) -> tuple:
        """The registered names, in order."""
        return tuple(self._all())

    def of(self, params) -> type:
        """The class of ``params``, checked to be a registered variant of this kind.

        Parameters
        ----------
        params : Variant
            A variant's parameters (an instance).
        """
        cls = type(params)
        if self._classes.get(getattr(cls, "name", None)) is not cls:
            raise ParameterError(self.kind, cls.__name__, "is not a registered variant: use "
                                 "one of " + ", ".join(c.__name__ for c in self))
        return cls

    def resolve(self, value):
        """A variant from its name (its default parameters) or an instance (checked).

        Parameters
        ----------
        value : str or Variant
            A registered name, or a variant's parameters.
        """
        if isinstance(value, str):
            return self.default(value)
        self.of(value)
        return value

    def name_of(self, params) -> str:
        """The registered name of the variant ``params``.

        Parameters
        ----------
        params : Variant
            A variant's parameters (an instance).
        """
        return self.of(params).name

    def default(self, name: str):
        """The variant ``name`` with its default parameters.

        Parameters
        ----------
        name : str
            A registered name (another is refused).
        """
        return self[name]()

    def param_types(self) -> tuple:
        """The registered classes, in order."""
        return tuple(self)


class Variant:
    """The root of every kind's abstract base.

    A kind's base is declared with ``registry=`` (and ``requires=``, the class attributes
    each variant must define); a subclass with ``name=`` is a variant, registered at its
    definition, with ``label=`` (default: the name), ``color=`` and ``doc=`` (default: the
    first line of its docstring).
    """

    registry: ClassVar[Registry]
    requires: ClassVar[tuple] = ()
    name: ClassVar[str]
    label: ClassVar[str]
    color: ClassVar[str] = "0.3"
    doc: ClassVar[str] = ""

    def __init_subclass__(cls, registry: Registry | None = None, requires: tuple = (),
                          name: str | None = None, label: str | None = None,
                          color: str | None = None, doc: str | None = None, **kwargs):
        super().__init_subclass__(**kwargs)
        if registry is not None:
            cls.registry, cls.requires = registry, tuple(requires)
            return
        if name is None:
            return
        cls.name, cls.label = name, name if label is None else label
        if color is not None:
            cls.color = color
        cls.doc = doc if doc is not None else (cls.__doc__ or "").strip().split("\n")[0]
        missing = sorted(n for n in dir(cls) if getattr(getattr(cls, n, None),
                                                        "__isabstractmethod__", False))
        missing += [n for n in cls.requires if not hasattr(cls, n)]
        if missing:
            raise ParameterError(f"{cls.registry.kind} {name!r}", cls.__name__,
                                 f"is incomplete: must provide {', '.join(missing)}", unit=None)
        cls.registry.add(cls)

