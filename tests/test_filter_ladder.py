"""The filters' one netlist (``sensor.filter_ladder``) against KCL by hand."""

import numpy as np
import pytest

from drake_lvdt.sensor.complete_filter import CompleteFilterParams
from drake_lvdt.sensor.filter_ladder import Ladder, make_ladder_filter
from drake_lvdt.sensor.transient_filter import TransientFilterParams


def test_the_two_filters_netlists_by_hand():
    """Table 2.8 (510 ohm, 10 nF) and Fig. 2.21's values (56 ohm, 4.7 nF varistor, 33 ohm,
    33 nF + 3.3 nF TVS), as the frame front end's conductances."""
    g1, caps, links = TransientFilterParams().network.conductances()
    assert (g1, caps, links) == (pytest.approx(1 / 510.0), (10e-9,), ())
    g1, caps, links = CompleteFilterParams().network.conductances()
    assert g1 == pytest.approx(1 / 56.0)
    assert caps == (pytest.approx(4.7e-9), pytest.approx(36.3e-9))
    assert links == (pytest.approx(1 / 33.0),)


@pytest.mark.parametrize("nonlinear", [False, True])
def test_complete_filter_node_equations(nonlinear):
    """KCL at the varistor node and the output node, written out: 0.1 A in, 1 mA out, the
    nodes at 30 V (the varistor conducts 1 mA (30/22)^11.7 = 38 mA) and 9 V (the TVS some
    amperes above its 7.6 V knee)."""
    p = CompleteFilterParams()
    v1, v2, i_in, i_load = 30.0, 9.0, 0.1, 1e-3
    i_lp = (v1 - v2) / 33.0
    mov = 1e-3 * (v1 / 22.0) ** p.varistor.alpha
    assert mov == pytest.approx(0.038, rel=0.02)
    assert p.network.clamp_currents([v1, v2]) == [pytest.approx(mov, rel=1e-12),
                                                  float(p.tvs.current(v2))]
    i_mov, i_tvs = (mov, float(p.tvs.current(v2))) if nonlinear else (0.0, 0.0)
    expected = [(i_in - i_mov - i_lp) / 4.7e-9, (i_lp - i_tvs - i_load) / 36.3e-9]
    got = p.network.derivatives([v1, v2], i_in, i_load, nonlinear)
    np.testing.assert_allclose(got, expected, rtol=1e-12)


def test_a_three_node_ladder_as_a_drake_block():
    """Any ladder, not only the two filters: three nodes (one clamp, a linear one), the
    Drake block's derivatives against KCL by hand, its output the last node, its input
    voltage v_1 + R_0 i_in."""
    class Linear:           # a 1 kohm clamp
        @staticmethod
        def current(v):
            return v / 1e3

    net = Ladder((100.0, 200.0, 300.0), (1e-9, 2e-9, 3e-9), (None, Linear(), None))
    block = make_ladder_filter(net, "three_nodes")
    context = block.CreateDefaultContext()
    v = np.array([[1.0, -2.0], [3.0, 0.5], [-4.0, 6.0]])        # (node, channel)
    context.SetContinuousState(v.reshape(-1))
    i_in, i_load = np.array([1e-2, -3e-3]), np.array([2e-4, 5e-4])
    block.GetInputPort("secondary_currents").FixValue(context, i_in)
    block.GetInputPort("load_currents").FixValue(context, i_load)
    d = block.EvalTimeDerivatives(context).CopyToVector().reshape(3, 2)
    for k in range(2):
        i01, i12 = (v[0, k] - v[1, k]) / 200.0, (v[1, k] - v[2, k]) / 300.0
        np.testing.assert_allclose(d[:, k], [(i_in[k] - i01) / 1e-9,
                                             (i01 - v[1, k] / 1e3 - i12) / 2e-9,
                                             (i12 - i_load[k]) / 3e-9], rtol=1e-12)
    np.testing.assert_allclose(block.GetOutputPort("output_voltages").Eval(context), v[2])
    np.testing.assert_allclose(block.GetOutputPort("input_voltages").Eval(context),
                               v[0] + 100.0 * i_in, rtol=1e-15)
