"""Simplified lightning transient filter (Section 2.2, Fig. 2.25, Tables 2.8-2.10).

Per channel: the LVDT secondary's + terminal feeds R_f into a node held by C_f to ground; the
node is the filter output. The secondary current flows through R_f into C_f (minus what the
next stage draws), so the filter *loads* the LVDT: La (40 mH) and C_f (10 nF) resonate near
8 kHz and lift the 3 kHz output from 2.625 to 2.879 Vrms (Table 2.10). That is why the filter
takes the LVDT's secondary currents as input and returns the voltage at its input terminals,
rather than filtering a buffered LVDT voltage.

    C_f dVc/dt = i_in - i_load            (state Vc, one per channel)
    v_in       = Vc + R_f i_in            (the LVDT's terminal voltage, feedthrough)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drake_lvdt.sensor.filter_ladder import Ladder, TransientFilter, make_ladder_filter
from drake_lvdt.validation import check_positive


@dataclass(frozen=True)
class TransientFilterParams(TransientFilter, name="simplified", label="simplified RC (Fig. 2.25)",
                            color="tab:blue", doc="R_f 510 ohm + C_f 10 nF per channel"):
    """Table 2.8.

    Parameters
    ----------
    resistance_ohm : float
        Series resistance R_f from the pin to the filter node, ohm.
    capacitance_f : float
        Capacitance C_f from the filter node to ground, F.
    """

    clamps = False

    resistance_ohm: float = 510.0
    capacitance_f: float = 10e-9

    def __post_init__(self):
        check_positive("resistance_ohm", self.resistance_ohm, "ohm")
        check_positive("capacitance_f", self.capacitance_f, "F")

    @property
    def network(self) -> Ladder:
        """The netlist: R_f from the pin into one node held by C_f, no clamp."""
        return Ladder((self.resistance_ohm,), (self.capacitance_f,), (None,))

    @property
    def cutoff_hz(self) -> float:
        """1 / (2 pi R C): 31.2 kHz for the defaults (Table 2.8 'real cut-off')."""
        return 1.0 / (2.0 * np.pi * self.resistance_ohm * self.capacitance_f)

    def make_system(self):
        return make_transient_filter(self)

    def steady_state(self, x, load, lvdt, converter):
        from drake_lvdt.sensor.phasor import solve_steady_state
        return solve_steady_state(x, load, lvdt, self, converter)

    def default_converter(self):
        from drake_lvdt.sensor.range_converter import RangeConverterParams
        return RangeConverterParams()     # Tables 3.1-3.2


def make_transient_filter(p: TransientFilterParams = TransientFilterParams()):
    """Two-channel filter (``filter_ladder.make_ladder_filter`` of ``p.network``). Inputs
    ``secondary_currents`` [A, 2] (from the LVDT) and ``load_currents`` [A, 2] (drawn by the
    next stage); outputs ``output_voltages`` [V, 2] (capacitor voltages, state only) and
    ``input_voltages`` [V, 2] (seen by the LVDT).

    Parameters
    ----------
    p : TransientFilterParams
        The filter.
    """
    return make_ladder_filter(p.network, "transient_filter")
