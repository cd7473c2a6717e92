"""The noise-whitened demodulator (demod/whitened.py), its algebra (numerics/gls.py) and the
noise model it and the Cramer-Rao bound rest on, against closed forms, a second formulation
and the chain's own noise, over several independent seeds."""

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource
from scipy.linalg import solve_discrete_lyapunov

from drake_lvdt.acquisition import make_acquisition_chain
from drake_lvdt.analysis.sampled_data import acquisition_sensor
from drake_lvdt.demod import DEMODULATORS
from drake_lvdt.demod.frame import FrameSpec, demodulate, demodulate_frames
from drake_lvdt.demod.synchronous import Synchronous
from drake_lvdt.demod.whitened import WhitenedLeastSquares, grid
from drake_lvdt.numerics import gls
from drake_lvdt.numerics.carrier import fit_operator
from drake_lvdt.numerics.sampling import std_interval
from drake_lvdt.studies.demod_study import (NOISE_POSITION_IN, STATIC_POSITIONS_IN,
                                            codes_at_rest, cramer_rao_std_in,
                                            linear_functionals, study_acquisition,
                                            default_base)

BASE = default_base()
CPS = 3000.0 / 1e6


def chain(level_v):
    acq = study_acquisition(BASE, level_v)
    return acq, acq.frame_spec()


def random_markov(rng, nz=4, n=200):
    """A stable state-space noise (A, P, C, white) and its lag covariances."""
    a = rng.standard_normal((nz, nz))
    a *= 0.9 / max(abs(np.linalg.eigvals(a)))
    g = rng.standard_normal((nz, 2))
    p = solve_discrete_lyapunov(a, g @ np.array([[1.0, 0.97], [0.97, 1.0]]) @ g.T)
    c = rng.standard_normal((2, nz))
    white = [0.02, 0.05]
    r = np.empty((2, 2, n))
    power = p.copy()
    for k in range(n):
        r[:, :, k] = c @ power @ c.T
        power = a @ power
    r[0, 0, 0] += white[0]
    r[1, 1, 0] += white[1]
    return (a, p, c, white), r


def test_kalman_solve_is_the_dense_solve():
    """Sigma^-1 v by the Kalman filter and its adjoint against the Cholesky factor of the
    block-Toeplitz covariance built from the lag covariances: a random noise, and the chain's
    at 2 in and 0.238 Vrms (decimation 4: 300 samples per channel)."""
    (a, p, c, white), r = random_markov(np.random.default_rng(0))
    v = np.random.default_rng(1).standard_normal((2 * r.shape[2], 3))
    np.testing.assert_allclose(gls.MarkovNoise(a, p, c, white, r.shape[2]).solve(v),
                               gls.DenseNoise(r).solve(v), rtol=1e-7, atol=1e-9)
    _, spec = chain(0.238)
    model = spec.noise_model
    r = model.covariance(2.0, 1200)[:, :, ::4][:, :, :300]
    v = np.random.default_rng(2).standard_normal((600, 2))
    dense = gls.DenseNoise(r).solve(v)
    np.testing.assert_allclose(model.markov(2.0, 300, 4).solve(v), dense,
                               rtol=1e-6, atol=1e-9 * np.abs(dense).max())


def test_linear_std_is_the_quadratic_form():
    (_, _, _, _), r = random_markov(np.random.default_rng(3), n=150)
    h = np.random.default_rng(4).standard_normal(300)
    assert gls.linear_std_in(h, r) == pytest.approx(math.sqrt(h @ gls.block_toeplitz(r) @ h),
                                                    rel=1e-12)


def test_block_toeplitz_orientation():
    """Block (p, q) holds E[e_p(i) e_q(j)]: r[p][q][i - j] below the diagonal."""
    r = np.arange(2 * 2 * 3, dtype=float).reshape(2, 2, 3)
    s = gls.block_toeplitz(r)
    assert s[2, 0] == r[0, 0, 2] and s[0, 2] == r[0, 0, 2]
    assert s[3 + 2, 0] == r[1, 0, 2] and s[0, 3 + 2] == r[1, 0, 2]
    assert s[3, 2] == r[0, 1, 2] and s[2, 3] == r[0, 1, 2]


def test_white_independent_noise_gives_the_ordinary_fit():
    """Sigma = sigma^2 I: GLS is ordinary least squares, channel by channel."""
    n = 400
    r = np.zeros((2, 2, n))
    r[0, 0, 0] = r[1, 1, 0] = 9.0
    op = gls.gls_operator(gls.DenseNoise(r), CPS)
    ols = fit_operator(n, CPS, True)[1:]
    np.testing.assert_allclose(op[:2, :n], ols, atol=1e-12)
    np.testing.assert_allclose(op[2:, n:], ols, atol=1e-12)
    np.testing.assert_allclose(op[:2, n:], 0.0, atol=1e-12)


def test_without_a_noise_model_it_is_the_synchronous_fit():
    """No injected noise: the spec has no noise model, and the estimate is the synchronous
    fit's to the last bit's order."""
    acq, spec = chain(0.0)
    assert spec.noise_model is None
    codes = codes_at_rest(acq, 2.0, 3, [0])[0]
    for a, b in codes:
        assert demodulate(a, b, spec, WhitenedLeastSquares()).position_in == pytest.approx(
            demodulate(a, b, spec, Synchronous()).position_in, abs=1e-12)


def test_grid_brackets_the_stroke():
    g = grid(WhitenedLeastSquares(), 5.0)
    assert g[0] == -5.0 and g[-1] == 5.0 and np.allclose(np.diff(g), 0.5)
    assert len(grid(WhitenedLeastSquares(grid_step_in=3.0), 5.0)) == 5


# --------------------------------------------------------------------------- the chain's noise

@pytest.fixture(scope="module")
def noise_frames():
    """1000 frames (10 seeds x 100) of the chain's noise at 2 in, 0.238 Vrms: the noisy
    codes minus those of the same seeds without injected noise."""
    acq, spec = chain(0.238)
    seeds = list(range(500, 510))
    noisy = codes_at_rest(acq, NOISE_POSITION_IN, 100, seeds)
    clean = codes_at_rest(study_acquisition(BASE), NOISE_POSITION_IN, 100, seeds)
    e = (noisy - clean).reshape(-1, 2, noisy.shape[-1])
    return e - e.mean(axis=0), clean.reshape(-1, 2, clean.shape[-1]).mean(axis=0), spec


def test_difference_mode_covariance_is_the_chains(noise_frames):
    """The model's covariance (the circuit's Lyapunov solution and the converters' white
    noise) against 1000 frames of the chain: each channel's and the difference mode
    e_a - e_b's (2.8 % of the variance, what sets the bound) at lags 0, 5, 20 and 100 within
    5 %. A common noise with coherence 0.95 instead of 1 would double the difference mode."""
    e, _, spec = noise_frames
    n = e.shape[2]
    r = spec.noise_model.covariance(NOISE_POSITION_IN, n)
    d = e[:, 0] - e[:, 1]
    for lag in (0, 5, 20, 100):
        emp = np.mean(d[:, lag:] * d[:, :n - lag])
        model = r[0, 0, lag] + r[1, 1, lag] - r[0, 1, lag] - r[1, 0, lag]
        assert emp == pytest.approx(model, rel=0.05), lag
        for c in range(2):
            assert np.mean(e[:, c, lag:] * e[:, c, :n - lag]) == pytest.approx(
                r[c, c, lag], rel=0.05), (lag, c)
    assert (r[0, 0, 0] + r[1, 1, 0] - 2 * r[0, 1, 0]) / (r[0, 0, 0] + r[1, 1, 0]) \
        == pytest.approx(0.028, abs=0.003)


def test_position_weighted_combinations_have_the_models_spread(noise_frames):
    """The first-order position errors of the synchronous and the whitened fits, h' e,
    over the 1000 frames: their standard deviations, with their 95 % intervals, contain the
    model's sqrt(h' Sigma h) and the model's ratios to the bound are 1.15 and 1.00."""
    e, mean, spec = noise_frames
    r = spec.noise_model.covariance(NOISE_POSITION_IN, e.shape[2])
    bound = cramer_rao_std_in(mean[None], r, spec)
    for name, h in linear_functionals(mean, spec, spec.noise_model).items():
        proj = (e.reshape(len(e), -1) @ h).reshape(10, 100)
        s = std_interval(proj)
        model = gls.linear_std_in(h, r)
        assert s["ci"][0] <= model <= s["ci"][1], name
        assert model / bound == pytest.approx({"synchronous": 1.153, "whitened": 1.0005}[name],
                                              abs=0.01)


@pytest.mark.parametrize("level_v", [0.06, 1.12])
def test_efficiency_over_independent_seeds(level_v):
    """8 seeds x 60 frames, other seeds at each level: the whitened fit's pooled std /
    bound has a 95 % interval that contains 1 and ends below 1.10; the synchronous fit's
    contains its exact first-order value (1.15) and excludes 1. Two-sided: an estimator, or
    a bound, wrong either way fails (e.g. the bound without the cross-channel covariance is
    2.8x too large)."""
    acq, spec = chain(level_v)
    seeds = list(range(700, 708)) if level_v < 1 else list(range(800, 808))
    codes = codes_at_rest(acq, NOISE_POSITION_IN, 60, seeds)
    mean = codes_at_rest(study_acquisition(BASE), NOISE_POSITION_IN, 4, [0])[0].mean(axis=0)
    bound = cramer_rao_std_in(mean[None], spec.noise_model.markov(NOISE_POSITION_IN, 1200), spec)
    exact = {n: gls.linear_std_in(h, spec.noise_model.covariance(NOISE_POSITION_IN, 1200))
             for n, h in linear_functionals(mean, spec, spec.noise_model).items()}
    for name in ("whitened", "synchronous"):
        est = np.array([demodulate_frames(c, spec, DEMODULATORS.default(name),
                                          acq.frame_period_s, NOISE_POSITION_IN) for c in codes])
        lo, hi = (c / bound for c in std_interval(est)["ci"])
        if name == "whitened":
            assert lo <= 1.0 <= hi and hi <= 1.10, (lo, hi)
        else:
            assert lo <= exact[name] / bound <= hi and lo > 1.0, (lo, hi)


def test_bound_needs_the_cross_channel_covariance(noise_frames):
    """The bound with the channels' cross-covariance left out (independent channels of the
    same spectra) is 2.8x larger: the common 97 % cancels in the ratio."""
    _, mean, spec = noise_frames
    r = spec.noise_model.covariance(NOISE_POSITION_IN, 1200)
    alone = r.copy()
    alone[0, 1] = alone[1, 0] = 0.0
    ratio = cramer_rao_std_in(mean[None], alone, spec) / cramer_rao_std_in(mean[None], r, spec)
    assert ratio == pytest.approx(2.8, abs=0.2)


@pytest.mark.parametrize("position_in", [-2.0, 2.0])
def test_bias_under_dither_is_the_chains(position_in):
    """At the stroke's worst positions for the chain's own nonlinearity, 8 seeds x 60 frames
    under 0.06 Vrms (which dithers the quantisation): the whitened fit's mean error is under
    0.02 % FS and within 0.004 % FS of the synchronous fit's on the same frames (both are
    linear in the data: the chain's bias, not the estimator's)."""
    acq, spec = chain(0.06)
    codes = codes_at_rest(acq, position_in, 62, list(range(900, 908)))[:, 2:]
    bias = {}
    for name in ("whitened", "synchronous"):
        est = np.array([demodulate_frames(c, spec, DEMODULATORS.default(name),
                                          acq.frame_period_s, position_in) for c in codes])
        bias[name] = (float(np.mean(est)) - position_in) / 5.0 * 100.0
    assert abs(bias["whitened"]) < 0.02
    assert bias["whitened"] == pytest.approx(bias["synchronous"], abs=0.004)


def test_the_drake_chain_runs_it_from_the_registry():
    """``make_acquisition_chain`` with ``acquisition.demod = whitened`` and 0.595 Vrms: the
    Drake demodulator's position after frame k is ``demodulate`` of frame k's codes with the
    chain's spec (its noise model)."""
    from dataclasses import replace

    acq = replace(study_acquisition(BASE, 0.595), demod=WhitenedLeastSquares())
    builder = DiagramBuilder()
    system = builder.AddSystem(make_acquisition_chain(acq, 3))
    for port, value in (("rod_position", 2.0), ("rod_velocity", 0.0)):
        builder.Connect(builder.AddSystem(ConstantVectorSource([value])).get_output_port(),
                        system.GetInputPort(port))
    sim = Simulator(builder.Build())
    sim.Initialize()
    window = acq.schedule.window_slice(0)
    n = acq.schedule.samples_per_frame
    codes, positions = [], []
    for k in range(1, 7):
        sim.AdvanceTo(k * acq.frame_period_s)
        ctx = system.GetMyContextFromRoot(sim.get_context())
        c = system.GetOutputPort("frame_codes").Eval(ctx)
        codes.append((c[window].copy(), c[n + window.start:n + window.stop].copy()))
        positions.append(system.GetOutputPort("measured_rod_position").Eval(ctx)[0])
    spec = acq.frame_spec()
    offline = [demodulate(a, b, spec, acq.demod).position_in for a, b in codes[1:-1]]
    np.testing.assert_allclose(positions[2:], offline, rtol=0, atol=1e-12)
    assert np.std(offline) > 0 and abs(np.mean(offline) - 2.0) < 0.05


def test_small_signal_model_and_its_departure_under_noise():
    """The sampled-data sensor model of ``acquisition:whitened`` is the synchronous fit's
    (sin^2 over the window): exact without injected noise. With the text's noise at 2 in the
    whitened fit weighs the rod earlier in the window (the weights' centroid 0.2-0.3 ms
    before the synchronous fit's), at null it is the same (docs/demodulators.md)."""
    acq, spec = chain(0.238)
    sens = acquisition_sensor(acq, "whitened")
    taus, w = WhitenedLeastSquares().position_weights(sens.carrier_hz, sens.window_s)
    t2, w2 = Synchronous().position_weights(sens.carrier_hz, sens.window_s)
    np.testing.assert_array_equal(taus, t2)
    np.testing.assert_array_equal(w, w2)

    def centroid_us(x, name):
        mean = codes_at_rest(study_acquisition(BASE), x, 2, [0])[0].mean(axis=0)
        h = linear_functionals(mean, spec, _At(spec.noise_model, x))[name]
        (va, vb), phase = gls.carrier_of(mean, CPS)
        k = np.arange(mean.shape[1])
        # a rod change at sample k moves Va by +S/2 r_max/S_max sin, Vb by the opposite
        weight = np.sin(2 * math.pi * CPS * k + phase) * (h[:k.size] - h[k.size:])
        weight /= weight.sum()
        return float(np.sum(weight * k))              # samples of 1 us

    assert centroid_us(0.0, "whitened") == pytest.approx(centroid_us(0.0, "synchronous"),
                                                         abs=2.0)
    shift = centroid_us(2.0, "synchronous") - centroid_us(2.0, "whitened")
    assert 200.0 < shift < 300.0


class _At:
    """The noise model's operators designed at ``x`` (whatever position is asked)."""

    def __init__(self, model, x):
        self.model, self.x = model, x

    def operator(self, _x, n, decimation, cps):
        return self.model.operator(self.x, n, decimation, cps)


def test_operation_count_is_the_operators_size():
    """Per frame: the first pass's 2 x 2 rows and the two (4, 2n) operators, a multiply-add
    (2 operations) per element: 40 n, plus 48 to place the frame, interpolate and project;
    the synchronous fit's 3 rows per channel: 12 n + 13."""
    spec = FrameSpec()
    ops = WhitenedLeastSquares().operations_per_frame(spec, 1200)
    assert ops["flops"] == 2 * (2 * 2 * 1200 + 2 * 4 * 2 * 1200) + 45
    sync = Synchronous().operations_per_frame(spec, 1200)
    assert sync["flops"] == 2 * 2 * 3 * 1200 + 13


def test_chain_noise_keeps_each_converters_parts_and_white_noise():
    """The noise model holds channel B's own range converter, and each converter's white
    noise is its quantisation, 1/12 LSB^2, plus its internal noise squared."""
    from dataclasses import replace

    from drake_lvdt.demod.whitened import ChainNoise
    from drake_lvdt.sensor.range_converter import RangeConverterParams

    acq = study_acquisition(BASE, 0.238)
    other = replace(acq, converter_b=replace(RangeConverterParams(), rf_ohm=10.5e3))
    model = ChainNoise.of(other)
    assert model.acq.range_converters[1] == other.range_converters[1] \
        != other.range_converters[0]
    internal = acq.adc[0].internal_noise_lsb_rms
    assert ChainNoise.of(acq).white_codes2() == pytest.approx([1 / 12 + internal ** 2] * 2)
