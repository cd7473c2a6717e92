"""Noise held for whole ADC sample periods (a bandwidth below the sample rate, e.g. a noise
block with its own 2 us sample time): the frame front end against the continuous reference,
which holds the same sequence with its own periodic event, and the held sequence's steps."""

import numpy as np
import pytest

from drake_lvdt.config_io import configure
from drake_lvdt.frontends import FRONT_ENDS
from drake_lvdt.open_loop import chain_codes, static_codes
from drake_lvdt.validation import ParameterError

HOLD_S = 2e-6


def _acq(front_end: str, injection: str):
    return configure(acquisition__front_end=FRONT_ENDS.default(front_end),
                     acquisition__noise__rms_v=0.238, acquisition__noise__injection=injection,
                     acquisition__noise__update_period_s=HOLD_S).acquisition


@pytest.mark.parametrize("injection", ["series_voltage", "node_current"])
def test_long_hold_same_codes_in_both_front_ends(injection):
    fast, _ = chain_codes(_acq("frame", injection), 2.0, 3, seed=5)
    ref, _ = chain_codes(_acq("continuous", injection), 2.0, 3, seed=5)
    # one code at most apart (the reference's RK2 error, < 0.5 LSB), mostly the same code
    assert np.abs(fast - ref).max() <= 1.0
    assert np.mean(fast == ref) > 0.85
    # and the noise is there: another seed moves the codes by many codes
    other, _ = chain_codes(_acq("frame", injection), 2.0, 3, seed=6)
    assert np.sqrt(np.mean((fast - other) ** 2)) > 5.0


def test_long_hold_doubles_the_in_band_power():
    # A sequence held tau has the low-frequency density rms^2 tau (tau sinc^2(f tau)): at the
    # same rms a 2 us hold puts twice the 1 us hold's power through the ~30 kHz filter (sinc^2
    # at 30 kHz is 0.99 for 2 us), at the ADC codes (noisy minus noise-free, same seed).
    def power(hold_s):
        acq = configure(acquisition__noise__rms_v=0.5,
                        acquisition__noise__update_period_s=hold_s).acquisition
        quiet = configure(acquisition__noise__rms_v=0.0).acquisition
        seeds = list(range(4))
        d = static_codes(acq, [2.0] * 4, 10, seeds) - static_codes(quiet, [2.0] * 4, 10, seeds)
        return np.mean(d ** 2)

    assert 1.7 < power(2e-6) / power(1e-6) < 2.25


@pytest.mark.parametrize("hold_s", [1.5e-6, 3e-6])
def test_hold_must_be_whole_samples_dividing_the_frame(hold_s):
    # 1.5 us is not whole samples; 3 us does not divide the 2000-sample frame
    with pytest.raises(ParameterError, match="update_period_s"):
        configure(acquisition__noise__update_period_s=hold_s)
