"""Wiring faults in the frame front end, detection and passivation in the closed loop.

Expectations: nodal DC solutions written here (the open wire with its bias network, the
connected pin), the decay of an undriven LVDT, the hold/passivate arithmetic (detection at the
first frame boundary after the faulted block, passivation ``hold_frames`` frames later), the
Appendix-A behaviour without monitors, and the catalogue's size.
"""

from __future__ import annotations

import numpy as np
import pytest

from drake_lvdt.cli import main
from drake_lvdt.config_io import configure
from drake_lvdt.demod.monitors import STATUS_FIELDS, MonitorParams, carrier_fit
from drake_lvdt.frontends.frame_front_end import FrameCircuit, FrameFrontEnd
from drake_lvdt.loop import simulate
from drake_lvdt.sensor.complete_filter import CompleteFilterParams, matched_range_converter
from drake_lvdt.sensor.faults import FaultParams
from drake_lvdt.sensor.lightning import BiasParams, InjectionParams
from drake_lvdt.sensor.lvdt import LvdtParams
from drake_lvdt.sensor.noise import NoiseParams
from drake_lvdt.sensor.range_converter import RangeConverterParams, transfer_coefficients
from drake_lvdt.sensor.transient_filter import TransientFilterParams
from drake_lvdt.studies.fault_catalogue import (catalogue, false_trip_rows, false_trip_runs,
                                                false_trip_totals)

FRAME = 2e-3

loop = configure


@pytest.mark.parametrize("kw, name", [
    (dict(kind="melt"), "kind"), (dict(channel="c"), "channel"),
    (dict(time_s=-0.1), "time_s"), (dict(period_s=0.0), "period_s"),
    (dict(duty=1.0), "duty")])
def test_fault_validation(kw, name):
    with pytest.raises(ValueError, match=name):
        FaultParams(**kw)


def test_intermittent_schedule():
    f = FaultParams("intermittent", "b", 0.1, period_s=0.01, duty=0.3)
    states = [f.state_at(t) for t in (0.0999, 0.1, 0.1029, 0.1031, 0.1099, 0.11, 0.113)]
    assert states == ["ok", "open", "open", "ok", "ok", "open", "ok"]
    assert FaultParams("open", "a", 0.2).state_at(0.3) == "open"
    assert FaultParams("short_to_ground", "excitation", 0.2).state_at(0.1) == "ok"


def _run_front_end(fe, frames, x=0.4, z0=None):
    z = np.zeros(fe.circuit._nc) if z0 is None else z0
    out = []
    for k in range(frames):
        vc, z = fe.propagate(k * FRAME, z, x, 0.0, k)
        out.append(vc)
    return out, z


def test_open_wire_with_bias_goes_to_the_divider_level():
    """Simplified filter: with channel A open the output settles at the DC of the bias
    (15 V through 100 kohm) against the converter's input (g, i0), through R_f; channel B is
    unaffected. When connected the coil's 150 ohm holds the pin near ground."""
    conv, flt, bias = RangeConverterParams(), TransientFilterParams(), BiasParams()
    _, _, g, i0 = transfer_coefficients(conv)
    fe = FrameFrontEnd(FrameCircuit(LvdtParams(), flt, conv, NoiseParams(0.0), bias=bias,
                                    fault=FaultParams("open", "a", 0.0202)))
    out, _ = _run_front_end(fe, 20)
    rb, rf = bias.resistance_ohm, flt.resistance_ohm
    v_open = (bias.supply_v - (rb + rf) * i0) / (1 + (rb + rf) * g)
    assert np.mean(out[-1][0]) == pytest.approx(v_open, rel=1e-4)
    assert np.ptp(out[-1][0]) < 1e-6 * v_open                    # no carrier left
    # connected (frame 9): DC of the pin network with the coil as 150 ohm to ground
    rc = LvdtParams().secondary_a_resistance_ohm
    a = np.array([[1 / rb + 1 / rc + 1 / rf, -1 / rf], [1 / rf, -1 / rf - g]])
    u, v = np.linalg.solve(a, [bias.supply_v / rb, i0])
    c, amp = carrier_fit(out[9][0])
    assert c == pytest.approx(v, abs=2e-4) and 0.02 < v < 0.03
    # channel B keeps its carrier (it changes by ~3 %: A no longer loads the primary)
    ref, _ = _run_front_end(FrameFrontEnd(FrameCircuit(LvdtParams(), flt, conv,
                                                       NoiseParams(0.0), bias=bias)), 20)
    assert carrier_fit(out[-1][1])[1] == pytest.approx(carrier_fit(ref[-1][1])[1], rel=0.05)


@pytest.mark.parametrize("kind", ["open", "short_to_ground"])
def test_excitation_fault_kills_both_channels(kind):
    """No primary drive: the secondaries ring down (tau = 2 L / R ~ 0.3 ms); two frames
    later both carriers are gone (< 0.1 % of their healthy amplitude)."""
    conv = matched_range_converter()
    fe = FrameFrontEnd(FrameCircuit(LvdtParams(), CompleteFilterParams(), conv,
                                    NoiseParams(0.0),
                                    fault=FaultParams(kind, "excitation", 0.02)))
    out, _ = _run_front_end(fe, 13)
    for k in range(2):
        healthy = carrier_fit(out[9][k])[1]
        assert carrier_fit(out[12][k])[1] < 1e-3 * healthy


def test_short_to_ground_complete_filter():
    """Channel A shorted: its output decays to the converter's DC through R_s + R_lp to the
    grounded pin, v = -i0 R / (1 + g R)."""
    conv, flt = matched_range_converter(), CompleteFilterParams()
    _, _, g, i0 = transfer_coefficients(conv)
    fe = FrameFrontEnd(FrameCircuit(LvdtParams(), flt, conv, NoiseParams(0.0),
                                    fault=FaultParams("short_to_ground", "a", 0.01)))
    out, _ = _run_front_end(fe, 10)
    r = flt.total_resistance_ohm
    assert np.max(np.abs(out[-1][0] - (-i0 * r / (1 + g * r)))) < 1e-9


def test_intermittent_contact_in_the_front_end():
    """Open 2 ms of every 4 ms from frame 10: coil A carries no current through each open
    frame (the pin then drifts towards the bias level with R_b C = 4 ms) and its carrier is
    back (within 5 %) in the second half of each connected frame."""
    conv, flt = matched_range_converter(), CompleteFilterParams()
    fe = FrameFrontEnd(FrameCircuit(
        LvdtParams(), flt, conv, NoiseParams(0.0), bias=BiasParams(),
        fault=FaultParams("intermittent", "a", 10 * FRAME, 4e-3, 0.5)))
    z = np.zeros(7)
    amps, currents = [], []
    for k in range(16):
        vc, z = fe.propagate(k * FRAME, z, 0.4, 0.0, k)
        amps.append(carrier_fit(vc[0][1000:])[1])
        currents.append(z[1])
    for k in (10, 12, 14):
        assert currents[k] == 0.0                       # open: i_a held at zero
        assert amps[k + 1] == pytest.approx(amps[9], rel=0.05)
        assert currents[k + 1] != 0.0


def test_short_detected_and_passivated_in_the_loop():
    """Appendix-A circuit, channel A shorted at 0.1003 s (before the step): the fault takes
    effect at the 0.1004 s block, the frame ending at 0.102 s flags it (1.7 ms), the loop
    holds 5 frames and passivates at 0.112 s; the surface stays within 2 deg. Without
    monitors the same fault runs the surface away (Appendix A)."""
    fault = FaultParams("short_to_ground", "a", 0.1003)
    on = simulate(loop(simulation__duration_s=0.3, acquisition__fault=fault,
                       acquisition__monitors=MonitorParams()))
    s = on.fault_status
    assert s[3] == pytest.approx(0.102, abs=1e-9)          # first detection
    assert s[7] == pytest.approx(0.102 + 5 * FRAME, abs=1e-9)  # passivation
    assert s[0] == 2
    after = on.t > 0.1125
    assert np.all(on.servo_current_ma[after] == 0.0)
    i0 = np.searchsorted(on.t, 0.1003)
    assert np.max(np.abs(on.surface_deg[i0:] - on.surface_deg[i0])) < 2.0
    off = simulate(loop(simulation__duration_s=0.3, acquisition__fault=fault))
    assert np.max(np.abs(off.surface_deg)) > 4.0


def test_open_wire_detected_within_three_frames():
    fault = FaultParams("open", "b", 0.2011)   # after the 1.2 ms window of its frame
    r = simulate(loop(simulation__duration_s=0.25, acquisition__fault=fault,
                      acquisition__monitors=MonitorParams(),
                      acquisition__transient_filter="complete",
                      acquisition__bias_network=BiasParams()))
    latency = r.fault_status[3] - fault.time_s
    assert 0 < latency <= 3 * FRAME
    assert latency == pytest.approx(0.204 - 0.2011, abs=1e-9)  # first faulted window


def test_lightning_in_the_loop_rides_through():
    """WF4 level 3 on channel A: flagged, held, recovered (no passivation); the surface follows
    the fault-free run within 0.5 deg."""
    base = dict(simulation__duration_s=0.21, acquisition__transient_filter="complete",
                acquisition__bias_network=BiasParams(), acquisition__monitors=MonitorParams())
    r = simulate(loop(acquisition__injection=InjectionParams("wf4", 3, "a", 0.1003), **base))
    ref = simulate(loop(**base))
    s = r.fault_status
    assert 0.1003 < s[3] <= 0.1003 + 2 * FRAME
    assert s[0] == 0 and s[7] == -1.0 and s[4] == 1        # one episode, recovered
    assert np.max(np.abs(r.surface_deg - ref.surface_deg)) < 0.5


def test_catalogue_and_cli_validation(capsys):
    cases = catalogue()
    assert len(cases) == 2 * (1 + 3 * 3 * 3 + 3 * 3 + 1)
    assert len({c.name for c in cases}) == len(cases)
    with pytest.raises(ValueError, match="fault time"):
        catalogue(times=(-1.0,))
    with pytest.raises(ValueError, match="fault time = 3.0 s is invalid: must be before"):
        catalogue(times=(3.0,), duration_s=2.0)
    assert main(["faults", "--times", "a,b"]) == 2
    assert "--times" in capsys.readouterr().err
    assert main(["faults", "--jobs", "0"]) == 2
    assert "jobs" in capsys.readouterr().err
    with pytest.raises(ValueError, match=r"acquisition\.injection = .* needs a transient filter "
                       "with clamps"):
        loop(acquisition__injection=InjectionParams())
    with pytest.raises(ValueError, match="acquisition.monitors = .* is not modelled by "
                       "front_end = 'continuous'"):
        loop(acquisition__monitors=MonitorParams(), acquisition__front_end="continuous")


def test_false_trip_runs_have_independent_spawned_seeds():
    cases = false_trip_runs(10.0, seeds=3, algorithms=("synchronous", "oversampling_averaging"),
                            filters=("simplified",))
    assert [c.name for c in cases] == (["false_trip_simplified_synchronous"] * 3
                                       + ["false_trip_simplified_oversampling_averaging"] * 3)
    seeds = [c.config.simulation.seed for c in cases]
    assert len(set(seeds)) == 6
    assert seeds == [c.config.simulation.seed for c in false_trip_runs(
        10.0, seeds=3, algorithms=("synchronous", "oversampling_averaging"),
        filters=("simplified",))]
    two = false_trip_runs(10.0, seeds=2, algorithms=("synchronous",), filters=("simplified",))
    assert [c.config.simulation.seed for c in two] == seeds[:2]
    other = false_trip_runs(10.0, seed=1, seeds=3, algorithms=("synchronous",),
                            filters=("simplified",))
    assert not {c.config.simulation.seed for c in other} & set(seeds)
    with pytest.raises(ValueError, match="seeds = 1"):
        false_trip_runs(seeds=1)


def _trip_run(episodes: int, first_s: float = -1.0) -> dict:
    status = dict.fromkeys(STATUS_FIELDS, 0.0)
    status.update(episodes=episodes, first_detection_s=first_s)
    return dict(final_status=np.array([status[k] for k in STATUS_FIELDS]), filter="simplified",
                t=np.linspace(0.0, 10.0, 10001), surface_deg=np.full(10001, 30.0),
                wall_s=2.0)


def test_false_trip_rows_count_the_exposure_and_bound_the_rate():
    cases = false_trip_runs(10.0, seeds=3, algorithms=("synchronous",), filters=("simplified",))
    none = false_trip_rows(cases, [_trip_run(0) for _ in cases])[0]
    # 3 runs x 10 s / 2 ms = 15,000 frames, no trip: the upper end solves (1 - p)^n = 0.025
    assert none["trips"] == 0 and none["frames"] == 15_000 and none["seeds"] == 3
    assert none["trip_rate_per_frame_ci95"] == pytest.approx([0.0, 1 - 0.025 ** (1 / 15_000)])
    assert none["first_detection_s"] == -1.0 and none["final_deg"] == 30.0
    one = false_trip_rows(cases, [_trip_run(0), _trip_run(2, 4.5), _trip_run(1, 7.0)])[0]
    assert one["trips"] == 3 and one["runs_tripped"] == 2 and one["first_detection_s"] == 4.5
    totals = false_trip_totals([none, one])
    assert totals["false_trip_count"] == 3 and totals["false_trip_frames"] == 30_000
    assert totals["false_trip_runs"] == 6 and totals["false_trip_run_s"] == 60.0
    # 3 of 30,000: the upper end solves P(X <= 3 | p) = 0.025 (Poisson-close: 8.77 / n)
    upper = totals["false_trip_rate_upper95_per_frame"]
    assert 8.6 / 30_000 < upper < 8.9 / 30_000
    assert totals["false_trip_rate_upper95_per_hour"] == pytest.approx(upper * 1.8e6)


@pytest.mark.parametrize("argv, message", [
    (["--seeds", "1"], "--seeds = 1 is invalid: must be an integer >= 2"),
    (["--seeds", "3", "--false-trip-s", "0"], "--seeds = 3 has no effect with --false-trip-s 0"),
    (["--seeds", "3", "--healthy-only"], "--seeds = 3 has no effect with --healthy-only")])
def test_faults_seeds_option_refused_where_it_cannot_act(argv, message, capsys, tmp_path):
    assert main(["faults", "--out", str(tmp_path), *argv]) == 2
    assert message in capsys.readouterr().err
