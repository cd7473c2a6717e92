"""The LVDT's coil law (``sensor.lvdt``) against closed forms and against its second use."""

import math

import numpy as np
import pytest

from drake_lvdt.sensor.lvdt import (LvdtParams, coil_operators, current_derivatives,
                                    inductance_matrix, inductance_slope, mutual_inductances)

LV = LvdtParams()


def test_mutual_inductances_at_the_ends_and_the_middle_of_the_stroke():
    """Table 2.2 and Fig. 3.2 by hand: fully extended, ka = K_max and kb = K_min, so
    M_ap = 0.535 sqrt(80 mH 40 mH) = 30.264 mH and M_bp = 0.178 sqrt(...) = 10.069 mH;
    retracted, the other way round; at mid-stroke both are (K_max + K_min) / 2 sqrt(...);
    the slope is half the span, of opposite signs."""
    root = math.sqrt(80e-3 * 40e-3)
    (ma, mb), (dma, dmb) = mutual_inductances(1.0, LV)
    assert ma == pytest.approx(0.535 * root, rel=1e-14)
    assert mb == pytest.approx(0.178 * root, rel=1e-14)
    assert ma == pytest.approx(30.264e-3, abs=1e-6) and mb == pytest.approx(10.069e-3, abs=1e-6)
    (ma, mb), _ = mutual_inductances(-1.0, LV)
    assert (ma, mb) == (pytest.approx(0.178 * root, rel=1e-14),
                        pytest.approx(0.535 * root, rel=1e-14))
    (ma, mb), _ = mutual_inductances(0.0, LV)
    assert ma == mb == pytest.approx(0.3565 * root, rel=1e-14)
    assert (dma, dmb) == (pytest.approx(0.1785 * root, rel=1e-14),
                          pytest.approx(-0.1785 * root, rel=1e-14))


def test_inductance_matrix_is_affine_with_the_slope():
    """L(x) = L(0) + x dL/dx (eq. 3.20 is affine in x), and dL/dx is the finite difference
    of L over the stroke; the self-inductances and the uncoupled secondaries do not move."""
    slope = inductance_slope(LV)
    for x in (-0.8, 0.25, 1.0):
        np.testing.assert_allclose(inductance_matrix(x, LV),
                                   inductance_matrix(0.0, LV) + x * slope, rtol=0, atol=1e-17)
    np.testing.assert_allclose(
        (inductance_matrix(1.0, LV) - inductance_matrix(-1.0, LV)) / 2.0, slope,
        rtol=0, atol=1e-17)
    np.testing.assert_array_equal(np.diag(slope), 0.0)
    assert inductance_matrix(0.3, LV)[1, 2] == 0.0
    np.testing.assert_array_equal(np.diag(inductance_matrix(0.3, LV)), [80e-3, 40e-3, 40e-3])


@pytest.mark.parametrize("coils", [(0, 1, 2), (0, 2), (0,)])
def test_coil_operators_agree_with_the_written_out_inverse(coils):
    """The stacked operators (LAPACK inverse of L(0) + x dL/dx over the coils not open)
    against ``current_derivatives`` (the adjugate written out, the secondaries' mutual
    zero used) on the same currents and voltages; an open coil carries no current, so the
    others obey the sub-system of their rows and columns alone."""
    rng = np.random.default_rng(3)
    xs = np.array([-0.97, -0.2, 0.4, 1.0])
    xdots = np.array([0.9, -3.0, 0.0, 0.5])
    linv, resistance = coil_operators(xs, xdots, LV, coils)
    assert linv.shape == resistance.shape == (xs.size, len(coils), len(coils))
    for k, (x, xdot) in enumerate(zip(xs, xdots)):
        i = np.zeros(3)
        i[list(coils)] = rng.normal(size=len(coils)) * 1e-2
        v = rng.normal(size=3) * 5.0
        stacked = linv[k] @ (v[list(coils)] - resistance[k] @ i[list(coils)])
        if len(coils) == 3:
            expected = np.array(current_derivatives(i, v, x, xdot, LV))
        else:       # the open coils' rows and columns removed, solved directly
            sub = np.ix_(coils, coils)
            r = np.diag(LV.resistances_ohm)[sub] + xdot * inductance_slope(LV)[sub]
            expected = np.linalg.solve(inductance_matrix(x, LV)[sub], v[list(coils)]
                                       - r @ i[list(coils)])
        np.testing.assert_allclose(stacked, expected, rtol=1e-12, atol=0)
