"""The configuration a study varies about: the user's tree (``--config``, ``--set``) on the
study's own defaults, checked against what the study reads and what it sets itself.

A study that builds its runs from a base ``LoopConfig`` uses every part of it it reads; a
part it does not read, or a path it sweeps (the noise level of ``demod-study``, the post
filter of ``post-filter``), would be an option without effect, so :func:`check_base` refuses
a base that differs from the study's defaults there, naming the first such parameter, its
value and why.
"""

from __future__ import annotations

from drake_lvdt.config_io import to_dict
from drake_lvdt.validation import ParameterError


def _first_difference(a, b, prefix: str):
    """(dotted path, value in ``a``) of the first leaf where the plain trees differ."""
    if isinstance(a, dict) and isinstance(b, dict) and a.get("name") == b.get("name"):
        for key in a:
            if key in b and a[key] != b[key]:
                return _first_difference(a[key], b[key], f"{prefix}.{key}")
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        for i, (x, y) in enumerate(zip(a, b)):
            if x != y:
                return _first_difference(x, y, f"{prefix}.{i}")
    return prefix, a.get("name", a) if isinstance(a, dict) else a


def _plain(tree: dict, path: str):
    """The plain value at ``path`` of a ``to_dict`` tree ("none" below a part that is off)."""
    for part in path.split("."):
        if isinstance(tree, list) and part.isdigit():
            tree = tree[int(part)]
        elif isinstance(tree, dict):
            tree = tree.get(part, "none")
        else:
            return "none"
    return tree


def check_base(base, default, command: str, reads: tuple, sweeps: dict) -> None:
    """Refuse ``base`` where it differs from ``default`` in a top-level part of the tree
    the study does not read (not in ``reads``) or at a path of ``sweeps`` ({path: what the
    study does with it}); ``command`` names the study in the message."""
    if base.acquisition is None and "acquisition" in reads:
        raise ParameterError("acquisition", "none", f"is invalid for {command}: it studies "
                             "the acquisition chain")
    ours, theirs = to_dict(base), to_dict(default)
    for path, why in sweeps.items():
        a, b = _plain(ours, path), _plain(theirs, path)
        if a != b:
            where, value = _first_difference(a, b, path)
            raise ParameterError(where, value, f"has no effect in {command}: {why}")
    for name in base.__dataclass_fields__:
        if name in reads or ours[name] == theirs[name]:
            continue
        where, value = _first_difference(ours[name], theirs[name], name)
        raise ParameterError(where, value, f"has no effect in {command}: it reads only "
                             + ", ".join(reads) + " of the configuration")
