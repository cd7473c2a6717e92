"""The cross-channel thresholds: the derived table and its lookup.

``thresholds.json`` beside this module is written by ``drake-lvdt thresholds``
(``studies.redundancy_thresholds``, where the derivation is described): for each transient
filter and each pair of demodulators, the largest disagreement two healthy channels show at the
stated false-alarm budget, and its terms. :func:`threshold_in` reads it for the channels of a
loop; ``redundancy.monitor.threshold_in`` overrides it.
"""

from __future__ import annotations

import functools
import itertools
import json
from pathlib import Path

from drake_lvdt.demod import DEMODULATORS
from drake_lvdt.sensor import TRANSIENT_FILTERS
from drake_lvdt.validation import ParameterError

TABLE = Path(__file__).with_name("thresholds.json")


@functools.lru_cache(maxsize=4)
def _read(path: str) -> dict:
    p = Path(path)
    return json.loads(p.read_text()) if p.is_file() else {}


def load_table(path=None) -> dict:
    """The derived table (empty if there is none).

    Parameters
    ----------
    path : str or Path or None
        The JSON file; None: ``TABLE`` (``thresholds.json`` beside the module).
    """
    return _read(str(TABLE if path is None else Path(path)))


def pair_key(filter_name: str, a: str, b: str) -> str:
    """The table's key of a pair of demodulators behind one kind of transient filter.

    Parameters
    ----------
    filter_name : str
        The transient filter's name (``TRANSIENT_FILTERS``).
    a : str
        One demodulator's name.
    b : str
        The other demodulator's name.
    """
    return f"{filter_name}:" + "+".join(sorted((a, b)))


def threshold_in(acqs, table=None) -> float:
    """The threshold [in] for channels with the acquisition configurations ``acqs``: the
    largest of their pairs' derived thresholds (a channel is compared with each other one);
    0 for a single channel (nothing to compare: a step after a hold is not faded).

    Parameters
    ----------
    acqs : sequence of AcquisitionConfig
        The channels' acquisition configurations.
    table : dict or None
        The derived table; None: ``load_table()``.
    """
    table = load_table() if table is None else table
    values = [0.0]
    for a, b in itertools.combinations(acqs, 2):
        flt = TRANSIENT_FILTERS.name_of(a.transient_filter)
        names = DEMODULATORS.name_of(a.demod), DEMODULATORS.name_of(b.demod)
        entry = table.get("pairs", {}).get(pair_key(flt, *names))
        if entry is None:
            raise ParameterError("redundancy.monitor.threshold_in", None,
                                 f"is not derived for the demodulators {names[0]!r} and "
                                 f"{names[1]!r} behind the {flt!r} filter: give it, or derive "
                                 "it (drake-lvdt thresholds)", "in")
        values.append(float(entry["threshold_in"]))
    return max(values)
