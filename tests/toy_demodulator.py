"""A demodulator defined outside the package, in one module (``test_new_demodulator``).

``ToyRms``: amplitude = sqrt(2) x the rms of the window about the digital offset; its
small-signal model reads the rod at one instant, ``read_at_s`` after the window opens. The
module is imported by the test's fixture (so the rest of the suite never sees the entry), and
by the worker processes that unpickle a configuration holding it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drake_lvdt.demod.frame import Demodulator, FrameSpec
from drake_lvdt.validation import check_range


@dataclass(frozen=True)
class ToyRms(Demodulator, name="toy", label="Toy RMS", color="tab:olive"):
    """``read_at_s``: the instant its small-signal model reads the rod at [s]."""

    read_at_s: float = 0.6e-3

    def __post_init__(self):
        super().__post_init__()
        check_range("read_at_s", self.read_at_s, 0.0, 2e-3, "s")

    def amplitudes(self, codes_a, codes_b, spec: FrameSpec):
        def amplitude(x):
            return math.sqrt(2.0 * float(np.mean((np.asarray(x) - spec.offset_code) ** 2)))
        return amplitude(codes_a), amplitude(codes_b)

    def position_weights(self, carrier_hz: float, window_s: float):
        return np.array([self.read_at_s]), np.array([1.0])


def final_surface_deg(task: dict) -> dict:
    """A Dask task: the loop of ``task["config"]`` simulated; its last surface angle."""
    from drake_lvdt.loop import simulate

    result = simulate(task["config"])
    return {"sample": task["sample"], "demodulator": task["config"].acquisition.demod.name,
            "final_surface_deg": float(result.surface_deg[-1])}
