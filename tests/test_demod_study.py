"""The open-loop demodulator study through the real chain (studies/demod_study.py)."""

import json
import math

import numpy as np
import pytest

from drake_lvdt.cli import main
from drake_lvdt.demod import DEMODULATORS
from drake_lvdt.demod.frame import FrameSpec, demodulate
from drake_lvdt.demod.synchronous import Synchronous
from drake_lvdt.frontends.frame_front_end import adc_noise_covariance
from drake_lvdt.studies.demod_study import (NOISE_POSITION_IN, base_acquisition,
                                            cramer_rao_std_in)
from drake_lvdt.open_loop import chain_codes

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
            "us_per_frame", "noise_std_in_ci95", "efficiency", "efficiency_ci95",
            "flops_per_frame", "us_per_frame_range"}
    assert set(data["algorithms"]) == set(DEMODULATORS.names())
    for a in data["algorithms"].values():
        assert keys <= set(a)
    assert data["seeds"] == 8
    # independent seeds per level: no two levels share one
    seeds = [set(s) for s in data["noise_seeds"]]
    assert all(not (a & b) for i, a in enumerate(seeds) for b in seeds[i + 1:])
    levels = [i for i, v in enumerate(data["noise_vrms"]) if v > 0]
    white, sync = data["algorithms"]["whitened"], data["algorithms"]["synchronous"]
    for i in levels:
        # two-sided, over the level's seeds: the whitened fit is efficient, the synchronous
        # fit is at its exact first-order value (1.15x), above the bound
        lo, hi = white["efficiency_ci95"][i]
        assert lo <= 1.0 <= hi and hi <= 1.10
        lo, hi = sync["efficiency_ci95"][i]
        assert lo <= sync["exact_efficiency"][i] <= hi and lo > 1.0
    md = (tmp_path / "demod_study.md").read_text()
    assert "nan" not in md
    assert "> 70" in md and "> 100" not in md        # only what 10 and 70 Hz support
    assert (tmp_path / "demod_study.png").stat().st_size > 0


def test_bandwidth_is_bracketed_by_the_sampled_frequencies():
    from drake_lvdt.studies.demod_study import bandwidth

    bw, bracket = bandwidth([10.0, 40.0, 70.0], [0.1, -1.0, -5.0])
    assert bracket == [40.0, 70.0] and 40.0 < bw < 70.0
    # -3 dB is 1/2 of the way from -1 to -5 dB: f = 40 (70 / 40)^(1/2)
    assert bw == pytest.approx(40.0 * (70.0 / 40.0) ** 0.5)
    assert bandwidth([10.0, 70.0], [0.3, 2.0]) == (None, None)


def test_findings_state_only_what_the_intervals_support():
    from drake_lvdt.studies.demod_study import findings

    def alg(eff, ci, std_ci):
        return {"efficiency": [None, eff], "efficiency_ci95": [None, ci],
                "noise_std_in_ci95": [None, std_ci], "noisy_bias_pct_fs_max": 0.0,
                "noisy_bias_pct_fs_max_ci95": [-0.01, 0.01]}

    r = {"noise_vrms": [0.0, 0.238], "noisy_bias_vrms": 0.06, "algorithms": {
        "synchronous": alg(1.15, [1.09, 1.21], [1.1e-3, 1.2e-3]),
        "whitened": alg(1.00, [0.95, 1.06], [0.95e-3, 1.05e-3])}}
    text = " ".join(findings(r))
    assert "`whitened` is efficient" in text and "`synchronous` is above the bound" in text
    assert "below `synchronous`" in text
    r["algorithms"]["whitened"] = alg(1.04, [0.99, 1.12], [1.0e-3, 1.15e-3])
    text = " ".join(findings(r))
    assert "`whitened` is efficient" not in text and "below" not in text


def test_the_base_configuration_is_the_users(capsys):
    """A path the study reads changes the result; one it sweeps, or a part it does not read,
    is refused before any work, naming it."""
    from drake_lvdt.config_io import configure
    from drake_lvdt.studies.demod_study import default_base, static_point

    # eq. 4.9's ratio of the dissertation, 0.5, instead of the LVDT's 0.50070: +0.14 % at 2 in
    other = configure(default_base(), acquisition__full_scale_ratio=0.5)
    a = static_point((2.0, default_base(), [0, 1], []))["clean"]["synchronous"]
    b = static_point((2.0, other, [0, 1], []))["clean"]["synchronous"]
    assert b - a == pytest.approx(2.0 * (0.50070126 / 0.5 - 1.0), rel=0.05)
    for bad, message in (("acquisition.noise.rms_v=0.3", "sweeps the noise level"),
                         ("acquisition.demod=synchronous", "runs with its defaults"),
                         ("controller=pid_dpf", "reads only acquisition")):
        assert main(["demod-study", "--set", bad, "--out", "/nonexistent/x"]) == 2
        assert message in capsys.readouterr().err
    assert main(["post-filter", "--set", "acquisition.post_filter=bessel"]) == 2
    assert "runs every filter" in capsys.readouterr().err
    assert main(["readings", "--set", "simulation.seed=4"]) == 2
    assert "its own seeds" in capsys.readouterr().err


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
    from drake_lvdt.config_io import configure
    from drake_lvdt.open_loop import static_codes

    acq = configure(**paths).acquisition
    positions, seeds = (-4.0, 0.0, 2.5), (3, 4, 11)
    drake = np.array([chain_codes(acq, x, 5, s)[0] for x, s in zip(positions, seeds)])
    np.testing.assert_array_equal(static_codes(acq, positions, 5, seeds), drake)
