"""The noise-sweep figure: it is written, readable in size, and its reference line is right."""

import dataclasses
import math

import matplotlib.image
import numpy as np

from drake_lvdt.studies.demod_figures import cramer_rao_position_std_in, plot_noise_sweep
from drake_lvdt.studies.synthetic_frames import noise_sweep


def test_plot_noise_sweep_writes_a_png(tmp_path):
    res = noise_sweep((0.0, 20.0, 50.0), position_in=2.5, n_frames=10, seed=1)
    out = plot_noise_sweep(res, tmp_path / "sub" / "noise_sweep.png")
    assert out.exists() and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    h, w = matplotlib.image.imread(out).shape[:2]
    assert w >= 1000 and h >= 500                                   # 11 x 5.2 in at 120 dpi
    # Rejected frames are annotated (exercise that branch too).
    part = dataclasses.replace(res, valid_fraction=np.where(res.valid_fraction > 0, 0.5, 0.0))
    assert plot_noise_sweep(part, tmp_path / "part.png").exists()


def test_cramer_rao_line_matches_the_hand_formula():
    res = noise_sweep((0.0, 50.0), position_in=2.5, n_frames=2, seed=0)
    # x = 2.5 in -> r = 0.25, Va = 1516.25, Vb = 909.75 codes (sum 2426); sd(V) = sqrt(2/1200) s
    va, vb = 2426 * 1.25 / 2, 2426 * 0.75 / 2
    expected = 20 * math.hypot(va, vb) / 2426 ** 2 * math.sqrt(2 / 1200) * 50.0
    np.testing.assert_allclose(cramer_rao_position_std_in(res), [0.0, expected], rtol=1e-12)
    # ... and the synchronous estimator's measured spread is near it (it attains the bound).
    res = noise_sweep((50.0,), position_in=2.5, n_frames=100, seed=0)
    sync = res.algorithms.index("synchronous")
    assert 0.7 < res.std_in[sync, 0] / cramer_rao_position_std_in(res)[0] < 1.4
