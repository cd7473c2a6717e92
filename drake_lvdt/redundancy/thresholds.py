"""The cross-channel thresholds, derived from the healthy spread (placeholder)."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

from drake_lvdt.demod import DEMODULATORS
from drake_lvdt.validation import ParameterError

TABLE = Path(__file__).with_name("thresholds.json")


def load_table(path=None) -> dict:
    path = TABLE if path is None else Path(path)
    if not path.is_file():
        return {}
    return json.loads(path.read_text())


def pair_key(a: str, b: str) -> str:
    return "+".join(sorted((a, b)))


def threshold_in(demods, table=None) -> float:
    """The threshold for channels with the demodulators ``demods``: the largest of their
    pairs' derived thresholds [in]."""
    table = load_table() if table is None else table
    names = [DEMODULATORS.name_of(d) for d in demods]
    values = []
    for a, b in itertools.combinations(names, 2):
        entry = table.get("pairs", {}).get(pair_key(a, b))
        if entry is None:
            raise ParameterError("redundancy.monitor.threshold_in", None,
                                 f"is not derived for the demodulators {a!r} and {b!r}: "
                                 "give it, or derive it (drake-lvdt thresholds)", "in")
        values.append(float(entry["threshold_in"]))
    return max(values)
