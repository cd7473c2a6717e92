"""The open-loop demodulator study through the real chain (studies/demod_study.py)."""

import json
import math

import numpy as np
import pytest

from drake_lvdt.cli import main
from drake_lvdt.demod import DEMODULATORS
from drake_lvdt.demod.frame import FrameSpec, demodulate
from drake_lvdt.demod.synchronous import Synchronous
from drake_lvdt.frontends.frame import adc_noise_covariance
from drake_lvdt.studies.demod_study import (NOISE_POSITION_IN, base_acquisition,
                                            cramer_rao_std_in)
from drake_lvdt.studies.open_loop import chain_codes

SPEC = FrameSpec(carrier_hz=3000.0, sample_rate_hz=1e6, offset_code=2012.0)
N = 1200


@pytest.mark.parametrize("common", [False, True])
def test_cramer_rao_bound_of_white_noise_by_hand(common):
    # Independent white noise sigma per channel: each amplitude's bound is about 2 sigma^2 / N
    # (a whole number of cycles would make it exact), and the position's follows through
    # eqs. 4.1 / 4.9, x = 10 (Va - Vb) / (Va + Vb). With one noise common to both channels
    # the errors are correlated and the position's bound is |g_a + g_b| instead of the root
    # sum of squares. The synchronous demodulator meets the bound (within the sampling error
    # of 400 frames).
    va, vb, sigma = 1698.0, 728.0, 30.0
    t = np.arange(N) / 1e6
    clean = np.array([[2012 + va * np.sin(2 * np.pi * 3000 * t + 0.13),
                       2012 + vb * np.sin(2 * np.pi * 3000 * t + 0.13)]] * 400)
    cov = np.zeros((2, 2, N))
    cov[0, 0, 0] = cov[1, 1, 0] = sigma ** 2
    if common:
        cov[0, 1, 0] = cov[1, 0, 0] = sigma ** 2
    s = va + vb
    ga, gb = 10 * 2 * vb / s ** 2, -10 * 2 * va / s ** 2
    amp = math.sqrt(2 * sigma ** 2 / N)
    hand = abs(ga + gb) * amp if common else math.hypot(ga, gb) * amp
    crb = cramer_rao_std_in(clean, cov, SPEC)
    assert crb == pytest.approx(hand, rel=0.05)
    rng = np.random.default_rng(0)
    e = rng.standard_normal((400, 1 if common else 2, N)) * sigma
    noise = np.repeat(e, 2, axis=1) if common else e
    est = [demodulate(a, b, SPEC, Synchronous()).position_in for a, b in clean + noise]
    assert np.std(est) == pytest.approx(crb, rel=0.1)


def test_noise_covariance_at_the_adc_is_the_chains():
    # The model's covariance (Lyapunov, circuit at the frozen core) against the noise in
    # 100 frames of the real chain (the noisy codes minus the same run without injected
    # noise): variance and the lag-5 and lag-40 covariances within 8 % of the variance.
    acq = base_acquisition(0.238)
    clean, _ = chain_codes(base_acquisition(), NOISE_POSITION_IN, 100)
    noisy, _ = chain_codes(acq, NOISE_POSITION_IN, 100)
    x = noisy - clean
    r = adc_noise_covariance(acq, NOISE_POSITION_IN / 5.0, 41)
    for p, q in ((0, 0), (1, 1), (0, 1)):
        for lag in (0, 5, 40):
            emp = np.mean(x[:, p, lag:] * x[:, q, :N - lag])
            assert emp == pytest.approx(r[p, q, lag], abs=0.08 * r[0, 0, 0])


def test_demod_study_quick_writes_the_issue_keys(tmp_path):
    assert main(["demod-study", "--quick", "--out", str(tmp_path), "--jobs", "2"]) == 0
    data = json.loads((tmp_path / "demod_study.json").read_text())
    keys = {"bias_pct_fs_max", "linearity_pct_fs", "noise_std_in", "crb_std_in", "noise_vrms",
            "bandwidth_hz", "group_delay_ms", "phase_sensitivity_pct_fs_per_deg",
            "us_per_frame"}
    assert set(data["algorithms"]) == set(DEMODULATORS.names())
    for a in data["algorithms"].values():
        assert keys <= set(a)
    sync = data["algorithms"]["synchronous"]
    # unbiased and efficient: the synchronous estimate's spread within 1.2x the bound
    for std, crb in zip(sync["noise_std_in"][1:], sync["crb_std_in"][1:]):
        assert std <= 1.2 * crb
    assert (tmp_path / "demod_study.png").stat().st_size > 0


@pytest.mark.parametrize("paths", [
    dict(acquisition__noise__rms_v=0.238),
    dict(acquisition__noise__rms_v=0.1, acquisition__noise__injection="node_current",
         acquisition__noise__channels="common", acquisition__demod="synchronous_analog"),
    dict(acquisition__noise__rms_v=0.1, acquisition__fault__kind="open",
         acquisition__fault__channel="b", acquisition__fault__time_s=0.005),
])
def test_static_codes_are_the_drake_chains_codes(paths):
    """The batch entry point (``open_loop.static_codes``: the frame front end's computation
    and the frame conversion called directly) against the Drake chain run by the
    ``Simulator`` (``chain_codes``), bit for bit, position by position with its seed: noise,
    an analog demodulator in the front end, a wiring fault part-way through."""
    from drake_lvdt.config import configure
    from drake_lvdt.studies.open_loop import static_codes

    acq = configure(**paths).acquisition
    positions, seeds = (-4.0, 0.0, 2.5), (3, 4, 11)
    drake = np.array([chain_codes(acq, x, 5, s)[0] for x, s in zip(positions, seeds)])
    np.testing.assert_array_equal(static_codes(acq, positions, 5, seeds), drake)
