"""Each shared quantity has one source in the configuration tree, and the rules a frame would
hit are refused when the configuration is built."""

from __future__ import annotations

import ast
import dataclasses
import io
import math
import pathlib
import tokenize

import pytest

import drake_lvdt
from drake_lvdt.adc.controller import AdcSchedule
from drake_lvdt.analysis.sampled_data import SensorModel
from drake_lvdt.config import AcquisitionConfig, LoopConfig, configure
from drake_lvdt.demod.frame import FrameSpec
from drake_lvdt.validation import ParameterError

PACKAGE = pathlib.Path(drake_lvdt.__file__).parent

#: Where a number equal to 3000 may stand in the package's code (comments and strings are
#: not code): (file, text of its line), each with the quantity it is.
ALLOWED_3000 = {
    ("sensor/lvdt.py", "excitation_hz: float = 3000.0"),       # the carrier: the tree's default
    ("adc/converter.py", "TEST_FREQUENCY_HZ = 3000.0"),         # eq. 3.37's ADC test signal
    ("studies/envelope.py", "freqs = frequency_grid(cfg.control_period_s, points=3000)"),
    ("bench.py", "a = -np.diag([1e3, 2e3, 3e3, 4e3, 5e3]) + np.diag(np.full(4, 5e2), 1)"),
}                                                           # ^ a grid size; the floor's poles


def _number(text: str):
    number = ast.literal_eval(text)            # 3e3, 3_000, 0x0BB8 alike; complex: no match
    return None if isinstance(number, complex) else number


def numbers_equal_to(value: float):
    """(file, line number, line) of every number token equal to ``value`` in the package."""
    for path in sorted(PACKAGE.rglob("*.py")):
        text = path.read_text(encoding="utf-8")
        lines = text.splitlines()
        for tok in tokenize.generate_tokens(io.StringIO(text).readline):
            if tok.type == tokenize.NUMBER and _number(tok.string) == value:
                yield path.relative_to(PACKAGE).as_posix(), tok.start[0], lines[tok.start[0] - 1]


def test_the_carrier_is_written_only_at_the_trees_default():
    found = [(f, n, line.strip()) for f, n, line in numbers_equal_to(3000.0)
             if "_psi" not in line]                          # a 3000 psi supply is a pressure
    stray = [(f, n, line) for f, n, line in found if (f, line) not in ALLOWED_3000]
    assert not stray, "a 3000 literal outside the configuration tree's default: " + str(stray)
    assert ("sensor/lvdt.py", "excitation_hz: float = 3000.0") in {(f, line)
                                                                     for f, _, line in found}


def test_the_literal_search_finds_every_spelling():
    """The search itself can fail: it sees 3000, 3000.0, 3e3 and 3_000 in code, not in a
    comment or a string."""
    source = "a = 3000\nb = 3e3  # 3000\nc = '3000'\nd = 3_000.0\ne = 30000\nf = 0xBB8\n"
    hits = [tok.start[0] for tok in tokenize.generate_tokens(io.StringIO(source).readline)
            if tok.type == tokenize.NUMBER and _number(tok.string) == 3000.0]
    assert hits == [1, 2, 4, 6]


def test_the_frame_and_schedule_defaults_are_the_default_chains():
    """FrameSpec(), AdcSchedule() and SensorModel() read their defaults from the tree's parts:
    they equal what the default configuration derives."""
    acq = AcquisitionConfig()
    assert dataclasses.replace(acq.frame_spec(), noise_model=None) == FrameSpec()
    assert AdcSchedule() == acq.schedule
    window = acq.schedule.window_slice(0)
    sensor = SensorModel()
    assert sensor.carrier_hz == acq.lvdt.excitation_hz
    assert sensor.window_s == pytest.approx((window.stop - window.start)
                                            * acq.schedule.sample_period_s, rel=1e-12)
    # eq. 4.8's offset of the modelled converter, not the dissertation's printed 2012
    assert 2020.0 < FrameSpec().offset_code < 2030.0
    assert acq.full_scale_ratio == FrameSpec().r_max == 0.5


def test_the_configuration_imports_no_drake_block_for_the_offset():
    text = (PACKAGE / "config.py").read_text(encoding="utf-8")
    assert "demod.system" not in text
