"""The safety assessment's arithmetic against hand calculations: gates, importance, and the
simplex, duplex and triplex trees of a two-part table."""

import math

import pytest

from drake_lvdt.studies import safety as S


def test_gates_and_importance_by_hand():
    a, b, c = (S.Basic(n, n, p) for n, p in (("a", 1e-3), ("b", 2e-2), ("c", 5e-2)))
    top = S.OR(a, S.AND(b, c))
    assert S.probability(top) == pytest.approx(1 - (1 - 1e-3) * (1 - 2e-2 * 5e-2), rel=1e-12)
    sets = S.cut_sets(top)
    assert sorted(sorted(e.name for e in s) for s in sets) == [["a"], ["b", "c"]]
    imp = S.importance(top)
    assert imp["a"] == pytest.approx(1e-3 / (1e-3 + 1e-3), rel=1e-12)     # b c = 1e-3 too
    assert imp["b"] == imp["c"] == pytest.approx(0.5)
    # a repeated event: OR(a, AND(a, b)) reduces to {a}
    assert [sorted(e.name for e in s) for s in S.cut_sets(S.OR(a, S.AND(a, b)))] == [["a"]]


RATES = (S.Rate("driver", "hardover", 10.0, 0.5, "channel", "driver_hardover", "test"),
         S.Rate("actuator", "jam", 2.0, 1.0, "shared", "rod_jam", "test"))
MEASURED = {"driver_hardover": (0.9, 0.2), "rod_jam": (1.0, 0.0)}
T = 3.0


def _p(rate_per_h, hours=T):
    return 1.0 - math.exp(-rate_per_h * hours)


def test_simplex_by_hand():
    l1, l2 = 10e-6 * 0.5, 2e-6
    fa = S.ASSUMPTIONS["false_alarm_per_fh"][0]
    loss, moves = S.simplex(RATES, MEASURED, T)
    assert S.probability(loss) == pytest.approx(1 - (1 - _p(l1)) * (1 - _p(l2)) * (1 - _p(fa)),
                                                rel=1e-12)
    # undetected 10 % moves it; of the detected 90 %, 20 % too late: 0.1 + 0.18 of l1
    assert S.probability(moves) == pytest.approx(_p(l1 * (0.1 + 0.9 * 0.2)), rel=1e-12)


def test_duplex_by_hand():
    """Lost: the jam, or both channels down (a failure in the flight, a latent one from the
    power-up test's interval, a false alarm), or a channel's undetected erroneous failure
    that cannot be isolated (10 % of the hardovers, in either channel)."""
    l1, l2 = 10e-6 * 0.5, 2e-6
    a = {k: v[0] for k, v in S.ASSUMPTIONS.items()}
    down = 1 - (1 - _p(l1)) * (1 - _p(l1 * a["latent_fraction"], a["latent_check_h"])) * (
        1 - _p(a["false_alarm_per_fh"]))
    isolation = _p(l1 * 0.1)
    expected = 1 - (1 - _p(l2)) * (1 - down * down) * (1 - isolation) ** 2
    loss, moves = S.duplex(RATES, MEASURED, T)
    assert S.probability(loss) == pytest.approx(expected, rel=1e-12)
    missed = _p(l1 * 0.1) * (1 - a["cross_channel_coverage"])
    assert S.probability(moves) == pytest.approx(1 - (1 - missed) ** 2, rel=1e-9)


def test_triplex_by_hand():
    l1, l2 = 10e-6 * 0.5, 2e-6
    a = {k: v[0] for k, v in S.ASSUMPTIONS.items()}
    down = 1 - (1 - _p(l1)) * (1 - _p(l1 * a["latent_fraction"], a["latent_check_h"])) * (
        1 - _p(a["false_alarm_per_fh"]))
    loss, moves = S.triplex(RATES, MEASURED, T)
    assert S.probability(loss) == pytest.approx(1 - (1 - _p(l2)) * (1 - down * down) ** 3,
                                                rel=1e-12)
    wrong = _p(l1 * 0.1)
    assert S.probability(moves) == pytest.approx(1 - (1 - 0.5 * wrong * wrong) ** 3, rel=1e-9)


def test_redundancy_orders_the_architectures():
    """With the table's rates and any coverage, duplex and triplex lose the surface less
    often than simplex, and the shared parts bound them from below."""
    measured = {k: (0.95, 0.05) for k in S.MOVES}
    res = S.assess(S.load_rates(), measured)
    p = {r["architecture"]: r["p_loss_per_fh"] for r in res["rows"]}
    shared = sum(r.per_h for r in S.load_rates() if r.scope == "shared")
    assert p["simplex"] > p["duplex"] > p["triplex"] >= 0.99 * shared


def test_rate_table_refuses_bad_rows():
    with pytest.raises(ValueError, match="scope"):
        S.Rate("x", "y", 1.0, 1.0, "both", "rod_jam", "")
    with pytest.raises(ValueError, match="effect"):
        S.Rate("x", "y", 1.0, 1.0, "shared", "sparks", "")
