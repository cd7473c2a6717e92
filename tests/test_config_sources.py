"""Each shared quantity has one source in the configuration tree, and the rules a frame would
hit are refused when the configuration is built."""

from __future__ import annotations

import ast
import dataclasses
import io
import pathlib
import tokenize

import pytest

import drake_lvdt
from drake_lvdt.adc.adc_controller import AdcSchedule
from drake_lvdt.analysis.sampled_data import SensorModel
from drake_lvdt.config import AcquisitionConfig, LoopConfig
from drake_lvdt.config_io import configure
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


# --- the window rule, checked when the configuration is built --------------------------------

SHORT_WINDOW = ((0, 10e-6), (1, 1990e-6))        # the mux gives the LVDT 10 samples of 2000

#: (overrides, the largest valid decimation by hand). W samples of the LVDT window at f_s,
#: carrier f_c: the carrier needs D < f_s / (2 f_c), three samples need ceil(W / D) >= 3,
#: i.e. D <= floor((W - 1) / 2).
WINDOW_CASES = [
    # 1200 samples, 3 kHz: D < 1e6 / 6000 = 166.7 -> 166 (ceil(1200 / 166) = 8 samples)
    ({}, 166),
    # 500 Hz: D < 1000, but ceil(1200 / 600) = 2 samples -> 599 (ceil(1200 / 599) = 3)
    ({"acquisition__lvdt__excitation_hz": 500.0}, 599),
    # 10 samples: ceil(10 / 4) = 3, ceil(10 / 5) = 2 -> 4 (the carrier allows 166)
    ({"acquisition__frame_windows": SHORT_WINDOW}, 4),
    # 500 kSPS: 600 samples, D < 5e5 / 6000 = 83.3 -> 83 (ceil(600 / 83) = 8 samples)
    ({"acquisition__adc__sample_rate_hz": 5e5}, 83),
    # 500 kSPS and 500 Hz: D < 500, ceil(600 / 300) = 2 -> 299 (ceil(600 / 299) = 3)
    ({"acquisition__adc__sample_rate_hz": 5e5, "acquisition__lvdt__excitation_hz": 500.0}, 299),
]


@pytest.mark.parametrize("overrides, limit", WINDOW_CASES)
def test_the_decimation_limit_is_refused_on_both_sides(overrides, limit):
    for decimation in (1, limit // 2, limit):
        cfg = configure(acquisition__demod__decimation=decimation, **overrides)
        assert cfg.acquisition.demod.decimation == decimation
    for decimation in (limit + 1, 2 * limit):
        with pytest.raises(ParameterError) as err:
            configure(acquisition__demod__decimation=decimation, **overrides)
        assert err.value.name == "acquisition.demod.decimation"
        assert err.value.value == decimation
        assert f"valid range [1, {limit}]" in str(err.value)


@pytest.mark.parametrize("overrides, limit", WINDOW_CASES)
def test_the_frame_applies_the_rule_the_configuration_checks(overrides, limit):
    """What the configuration accepts the frame demodulates; one more and the frame would
    be left with too few samples or an aliased carrier."""
    from drake_lvdt.demod.frame import demodulate, max_decimation
    from drake_lvdt.studies.synthetic_frames import synthetic_frames

    acq = configure(**overrides).acquisition
    spec = acq.frame_spec()
    window = acq.schedule.window_slice(0)
    n = window.stop - window.start
    assert max_decimation(spec.carrier_hz, spec.sample_rate_hz, n) == limit
    frame = synthetic_frames(1000.0, n_samples=n, offset_code=spec.offset_code,
                             carrier_hz=spec.carrier_hz, sample_rate_hz=spec.sample_rate_hz)[0]
    demod = dataclasses.replace(acq.demod, decimation=limit)
    demodulate(frame, frame, spec, demod)     # runs (a 10-sample frame may be rejected: NaN)
    if -(-n // (limit + 1)) < 3:                  # the samples bind: the frame refuses it too
        with pytest.raises(ParameterError, match="at least 3"):
            demodulate(frame, frame, spec, dataclasses.replace(demod, decimation=limit + 1))


def test_a_too_large_decimation_is_refused_before_simulating(capsys, monkeypatch):
    """``step --decimation N`` with N above the limit stops at the configuration: nothing
    is built or simulated."""
    import drake_lvdt.loop
    from drake_lvdt.cli import main

    def never(*args, **kwargs):
        raise AssertionError("the loop was built")

    monkeypatch.setattr(drake_lvdt.loop, "simulate", never)
    monkeypatch.setattr(drake_lvdt.loop, "build_loop", never)
    assert main(["step", "--decimation", "700", "--set",
                 "acquisition.lvdt.excitation_hz=500"]) == 2
    err = capsys.readouterr().err
    assert "acquisition.demod.decimation = 700" in err and "[1, 599]" in err


def test_the_whitened_noise_model_needs_a_hold_of_one_sample_at_most():
    """Its noise model (the chain's covariance at the sample instants) is refused when the
    configuration is built, not at the first frame; the other estimators keep the hold."""
    noisy = {"acquisition__noise__rms_v": 0.238}
    for hold in (1e-6, 0.5e-6):
        configure(acquisition__demod="whitened", acquisition__noise__update_period_s=hold,
                  **noisy)
    with pytest.raises(ParameterError) as err:
        configure(acquisition__demod="whitened", acquisition__noise__update_period_s=2e-6,
                  **noisy)
    assert err.value.name == "acquisition.noise.update_period_s" and err.value.value == 2e-6
    configure(acquisition__demod="synchronous", acquisition__noise__update_period_s=2e-6,
              **noisy)
    configure(acquisition__demod="whitened", acquisition__noise__update_period_s=2e-6)
    assert LoopConfig().acquisition.noise.update_period_s <= 1e-6
