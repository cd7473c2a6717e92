"""The package's API documented by its docstrings, in the style of python-control's
``docstrings_test.py``: every module says what it is, and every public function, class and
method of the modules in scope has a docstring whose numpydoc ``Parameters`` section lists each
parameter of its signature, with a type and a description, and no parameter it lacks.

What is checked, in each module in scope (walked with ``pkgutil.walk_packages``):

- the functions and classes the module defines (an object imported into it is checked where it
  is defined; a name with a leading underscore is private and left out), a numba-compiled
  function through the Python function it compiles, a cached one (``functools.lru_cache``)
  through the function it wraps;
- a class's constructor parameters in the class docstring (numpydoc's convention): a dataclass's
  ``init`` fields (or a named tuple's), else its ``__init__``'s parameters. A field may be
  listed under ``Parameters`` or ``Attributes``, and a field a dataclass inherits may be
  documented in the base class that declares it;
- the public methods a class defines (static and class methods included). A method that
  overrides a base-class method of the package and has no ``Parameters`` of its own is checked
  against the nearest base's docstring of that method (the docstring Python's ``inspect.getdoc``
  inherits): one description serves every variant that implements the base's method, and its
  parameter names must still be the override's;
- ``*args`` and ``**kwargs`` by their names without the stars; a parameter whose name starts
  with an underscore is private (a cache a method passes itself) and left out.

Left out: properties (read like fields, named with their unit; no parameters to check) and the
exclusions below, each with its reason.
"""

import dataclasses
import importlib
import inspect
import pkgutil
import warnings
from pathlib import Path

import numpydoc.docscrape as npd
import pytest

import drake_lvdt

# The packages (``SCOPE``, every module under them) and the single modules (``SCOPE_MODULES``,
# dotted names: a top-level module, or one module of a package not wholly in scope) whose API is
# checked. The study code (``studies/``) and ``cli.py`` are documented by their commands'
# ``--help``.
SCOPE = ("sensor", "adc", "demod", "control", "actuator", "monitoring", "redundancy",
         "tolerance", "frontends", "numerics", "analysis")
SCOPE_MODULES = ("config", "config_io", "loop", "validation", "metrics", "plots", "diagrams",
                 "registry", "acquisition", "runner", "dask_runner", "bench", "open_loop")

# Objects that cannot reasonably follow the rule, by qualified name, each with its reason (none
# so far: a numba-compiled function is checked through its Python function, ``py_func``).
EXCLUDED: dict[str, str] = {}


def _modules(prefixes=None, singles=()):
    """The names of the package's public modules whose first part is in ``prefixes``, or whose
    dotted name (without ``drake_lvdt.``) is in ``singles`` (every module when ``prefixes`` is
    None)."""
    found = []
    for info in pkgutil.walk_packages(drake_lvdt.__path__, "drake_lvdt."):
        parts = info.name.split(".")[1:]
        if any(p.startswith("_") for p in parts):
            continue
        if prefixes is not None and not (parts[0] in prefixes or ".".join(parts) in singles):
            continue
        found.append(info.name)
    return found


ALL_MODULES = _modules()
MODULES = _modules(SCOPE, SCOPE_MODULES)


@pytest.mark.parametrize("name", ALL_MODULES)
def test_every_module_says_what_it_is(name):
    """Each module opens with a docstring whose summary says what it is (an empty package
    ``__init__.py`` only marks its folder, and is exempt)."""
    module = importlib.import_module(name)
    if module.__file__.endswith("__init__.py") and not Path(module.__file__).read_text().strip():
        return
    summary = (inspect.getdoc(module) or "").strip().split("\n\n", 1)[0]
    assert len(summary.split()) >= 3, f"{name}: no module docstring"


def _parse(obj):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")     # numpydoc's style warnings: the checks below decide
        if inspect.isclass(obj):
            return npd.ClassDoc(obj, config={"show_class_members": False})
        return npd.FunctionDoc(obj)


def _entries(doc, sections=("Parameters", "Other Parameters")):
    """(name, type, description) of each entry of the ``sections`` of a parsed docstring, an
    entry ``x, y : float`` split into its names."""
    for section in sections:
        for entry in doc[section]:
            for name in entry.name.split(","):
                yield name.strip().lstrip("*"), entry.type.strip(), " ".join(entry.desc).strip()


def _signature_names(function, drop_first: bool):
    names = list(inspect.signature(function).parameters)
    return [n for n in (names[1:] if drop_first else names) if not n.startswith("_")]


def _is_named_tuple(cls) -> bool:
    return issubclass(cls, tuple) and hasattr(cls, "_fields")


def _class_parameters(cls):
    """The constructor parameters of a class of the package, and the classes (itself and its
    bases in the package) whose docstrings may document them."""
    if dataclasses.is_dataclass(cls):
        names = [f.name for f in dataclasses.fields(cls) if f.init and f.name[0] != "_"]
    elif _is_named_tuple(cls):
        names = list(cls._fields)
    elif "__init__" in vars(cls):
        names = _signature_names(cls.__init__, drop_first=True)
    else:
        names = []
    owners = [cls] + [c for c in cls.__mro__[1:] if dataclasses.is_dataclass(c)
                      and c.__module__.startswith("drake_lvdt.")] * dataclasses.is_dataclass(cls)
    return names, owners


def _method_docs(cls, name):
    """The docstrings of method ``name`` along the class's MRO in the package: the first with a
    ``Parameters`` section is the one that documents it."""
    for owner in cls.__mro__:
        if not owner.__module__.startswith("drake_lvdt.") or name not in vars(owner):
            continue
        function = inspect.unwrap(_function(vars(owner)[name]))
        if function.__doc__ is None:
            continue
        doc = _parse(function)
        if doc["Parameters"] or doc["Other Parameters"]:
            return doc
    return None


def _function(member):
    return member.__func__ if isinstance(member, (staticmethod, classmethod)) else member


def _check(label, names, docs, has_docstring, fields=False):
    """The problems of one callable: ``names`` its parameters, ``docs`` the parsed docstrings
    that may document them. ``fields``: a dataclass's, whose fields may be listed under
    ``Attributes`` too (where other attributes, e.g. properties, may also be)."""
    if not has_docstring:
        return [f"{label}: no docstring"]
    problems = []
    entries = [e for doc in docs if doc is not None for e in _entries(doc)]
    attributes = [e for doc in docs if doc is not None and fields
                  for e in _entries(doc, ("Attributes",))]
    documented = [e[0] for e in entries + attributes]
    missing = [n for n in names if n not in documented]
    extra = [e[0] for e in entries if e[0] not in names]
    if missing:
        problems.append(f"{label}: parameters not documented: {missing}")
    if extra:
        problems.append(f"{label}: documented parameters it does not take: {extra}")
    bare = [e[0] for e in entries + attributes if e[0] in names and not (e[1] and e[2])]
    if bare:
        problems.append(f"{label}: entries without a type or a description: {bare}")
    return problems


def _check_class(module_name, cls):
    label = f"{module_name}.{cls.__qualname__}"
    if label in EXCLUDED:
        return [], 0, 0
    names, owners = _class_parameters(cls)
    problems = _check(label, names, [_parse(c) for c in owners if c.__doc__],
                      cls.__doc__ is not None and cls.__doc__.strip() != "",
                      fields=dataclasses.is_dataclass(cls) or _is_named_tuple(cls))
    checked, count = 1, len(names)
    for name, member in vars(cls).items():
        function = _function(member)
        if name.startswith("_") or not inspect.isfunction(function):
            continue
        method_label = f"{label}.{name}"
        if method_label in EXCLUDED:
            continue
        drop = not isinstance(member, staticmethod)
        params = _signature_names(function, drop_first=drop)
        own = function.__doc__ is not None and function.__doc__.strip() != ""
        inherited = own or any(name in vars(base) for base in cls.__mro__[1:])
        doc = _method_docs(cls, name) if params else None
        problems += _check(method_label, params, [doc], inherited)
        checked, count = checked + 1, count + len(params)
    return problems, checked, count


def _check_module(name):
    """The problems of one module's public API, and how many callables and parameters it has."""
    module = importlib.import_module(name)
    problems, checked, count = [], 0, 0
    for attr, obj in vars(module).items():
        if attr.startswith("_") or getattr(obj, "__module__", None) != name:
            continue
        if inspect.isclass(obj):
            found, n_callables, n_params = _check_class(name, obj)
        elif inspect.isfunction(inspect.unwrap(getattr(obj, "py_func", obj))):
            # a numba dispatcher: its Python function; a cached one (``functools.lru_cache``):
            # the function it wraps
            obj = inspect.unwrap(getattr(obj, "py_func", obj))
            label = f"{name}.{attr}"
            if label in EXCLUDED:
                continue
            params = _signature_names(obj, drop_first=False)
            found = _check(label, params, [_parse(obj)], bool((obj.__doc__ or "").strip()))
            n_callables, n_params = 1, len(params)
        else:
            continue
        problems += found
        checked, count = checked + n_callables, count + n_params
    return problems, checked, count


@pytest.mark.parametrize("name", MODULES)
def test_parameters_documented(name):
    problems, _, _ = _check_module(name)
    assert not problems, "\n".join(problems)


def test_scope_is_not_empty():
    """The walk finds every package and every single module in scope, and the callables they
    define (a walk that found nothing would pass the test above vacuously)."""
    singles = {f"drake_lvdt.{m}" for m in SCOPE_MODULES}
    assert {m.split(".")[1] for m in MODULES if m not in singles} == set(SCOPE)
    assert singles <= set(MODULES), sorted(singles - set(MODULES))
    assert sum(_check_module(m)[1] for m in MODULES) >= 300


def test_exclusions_exist():
    """Each exclusion names an object of the package (a stale one is removed)."""
    for label in EXCLUDED:
        parts = label.split(".")
        for k in range(len(parts) - 1, 1, -1):
            try:
                obj = importlib.import_module(".".join(parts[:k]))
            except ModuleNotFoundError:
                continue
            for attr in parts[k:]:
                obj = getattr(obj, attr)
            break
        else:
            pytest.fail(label)


if __name__ == "__main__":      # counts: python tests/test_docstrings.py
    totals = [_check_module(m) for m in MODULES]
    print(f"{len(MODULES)} modules, {sum(t[1] for t in totals)} callables, "
          f"{sum(t[2] for t in totals)} parameters, {sum(len(t[0]) for t in totals)} problems")
