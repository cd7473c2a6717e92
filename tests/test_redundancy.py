"""Redundant sensing: consolidation against hand-computed mid-value and mean, the monitor's
confirmation, arbitration, phase of flight and bumpless reconfiguration frame by frame, the
Consolidator's timing in Drake, and short closed loops (a channel's fault leaves the
consolidated position within the other channel's noise)."""

import dataclasses

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from drake_lvdt.cli import main
from drake_lvdt.config import LoopConfig
from drake_lvdt.config_io import configure, dump_toml, load_toml
from drake_lvdt.demod.monitors import HOLD, PASSIVATED, STATUS_FIELDS, \
    initial_status
from drake_lvdt.loop import build_loop, simulate
from drake_lvdt.redundancy import cross_channel_monitor as m
from drake_lvdt.redundancy.consolidation import Consolidator, healthy_statuses, no_verdict
from drake_lvdt.redundancy.redundancy_config import channel_seed, rigged, rigging_of
from drake_lvdt.sensor.faults import FaultParams, ground_shift_gains
from drake_lvdt.validation import ParameterError

T = 0.1          # threshold of the unit tests [in]


def step_fn(confirm=4, fade=1, hold=5, gain=0.0):
    return m.MonitorStep(T, confirm, fade, hold, gain)


def statuses(n, flagged=(), mode=HOLD, latched=()):
    s = np.tile(initial_status(), (n, 1))
    for c in flagged:
        s[c, STATUS_FIELDS.index("mode")] = mode
        s[c, STATUS_FIELDS.index("bits")] = 1
    for c in latched:
        s[c, STATUS_FIELDS.index("latched_bits")] = 4
    return s


def run(step, frames, values, stat=None, phase=m.FLIGHT, verdict=None, n=None):
    n = len(values[0]) if n is None else n
    s = m.initial_state(n)
    outs = []
    for k in range(frames):
        v = values[min(k, len(values) - 1)]
        st = statuses(n) if stat is None else stat(k)
        s, y, enable = step(s, v, st, 0.002 * k, phase, verdict)
        outs.append((y, enable))
    return s, outs


def test_consolidate_is_mid_value_and_mean():
    assert m.consolidate([1.0, 5.0, 2.0]) == 2.0          # mid value of three
    assert m.consolidate([-3.0, 1.0]) == -1.0             # mean of two
    assert m.consolidate([0.25]) == 0.25
    with pytest.raises(ValueError):
        m.consolidate([])


def test_triplex_outlier_is_unused_at_once_and_isolated_after_confirmation():
    values = [[1.0, 1.02, 1.5]]                  # channel 3 off by 0.5 > T
    for confirm in (1, 4, 7):
        s, outs = run(step_fn(confirm), confirm + 2, values)
        assert outs[0][0] == pytest.approx(1.01)      # the mean of the two that agree
        iso = m.channel_field(s, "isolated_s")
        assert iso[2] == pytest.approx(0.002 * (confirm - 1))   # the confirm-th frame
        assert iso[0] < 0 and iso[1] < 0
        assert m.CAUSE_NAMES[int(m.channel_field(s, "isolation_cause")[2])] == "cross_channel"
    # within the threshold all three are used: mid-value select
    _, outs = run(step_fn(), 3, [[1.0, 1.02, 1.09]])
    assert outs[-1][0] == pytest.approx(1.02)


def test_duplex_disagreement_holds_then_passivates_without_a_verdict():
    values = [[0.0, 0.0]] * 3 + [[0.0, 0.3]]
    s, outs = run(step_fn(confirm=4), 10, values)
    ys = [y for y, _ in outs]
    assert ys[3:6] == [0.0, 0.0, 0.0]                 # held while unconfirmed
    assert m.field(s, "mode") == m.PASSIVATED_MODE
    assert m.CAUSE_NAMES[int(m.field(s, "cause"))] == "unisolable_disagreement"
    assert m.field(s, "passivation_s") == pytest.approx(0.002 * (3 + 4 - 1))
    assert outs[-1][1] == 0.0


@pytest.mark.parametrize("rule", ["verdict", "history"])
def test_duplex_disagreement_arbitrated_by_verdict_or_own_history(rule):
    values = [[0.0, 0.0]] * 2 + [[0.0, 0.3]]
    verdict = np.array([1.0, 1.0, 0.0]) if rule == "verdict" else no_verdict(2)
    stat = (lambda k: statuses(2)) if rule == "verdict" else (lambda k: statuses(2,
                                                                                latched=(1,)))
    s, outs = run(step_fn(confirm=4), 10, values, stat=stat, verdict=verdict)
    assert m.field(s, "mode") == m.DEGRADED
    assert m.channel_field(s, "isolated_s")[1] == pytest.approx(0.002 * (2 + 3))
    assert outs[-1] == (0.0, 1.0)                     # channel 1 carries on
    cause = "arbiter" if rule == "verdict" else "own_history"
    assert m.CAUSE_NAMES[int(m.channel_field(s, "isolation_cause")[1])] == cause


def test_phase_of_flight_changes_the_action_on_a_transient():
    flagged = lambda k: statuses(2, flagged=(0,) if k in (3, 4) else ())     # noqa: E731
    for phase, readmitted in ((m.FLIGHT, True), (m.GROUND, False)):
        s, outs = run(step_fn(fade=1), 10, [[1.0, 1.04]], stat=flagged, phase=phase)
        # frame 3: channel 1 unused, the step to channel 2 (0.02 < T) faded over one frame
        assert [y for y, _ in outs[2:5]] == pytest.approx([1.02, 1.02, 1.04])
        # in flight channel 1 is back from frame 5 (the mean again), on the ground it is not
        assert outs[6][0] == pytest.approx(1.02 if readmitted else 1.04)
        iso = m.channel_field(s, "isolated_s")
        assert (iso[0] < 0) == readmitted
        assert m.channel_field(s, "excluded_s")[0] == pytest.approx(0.006)
        assert m.field(s, "channels_in_use") == (2 if readmitted else 1)


def test_own_passivation_isolates_and_no_channel_left_passivates():
    dead = lambda k: statuses(2, flagged=(0,) if k >= 2 else (), mode=PASSIVATED)  # noqa
    s, outs = run(step_fn(), 5, [[0.5, 0.5]], stat=dead)
    assert m.CAUSE_NAMES[int(m.channel_field(s, "isolation_cause")[0])] == "own_monitor"
    assert outs[-1][1] == 1.0
    both = lambda k: statuses(2, flagged=(0, 1) if k >= 2 else (), mode=HOLD)  # noqa
    s, outs = run(step_fn(hold=3), 10, [[0.5, 0.5]], stat=both)
    assert m.field(s, "passivation_s") == pytest.approx(0.002 * (2 + 3))   # after 3 held
    assert [e for _, e in outs][:6] == [1.0] * 5 + [0.0]


def test_equalization_carries_the_mean_over_when_a_channel_is_lost():
    # channels biased +0.04 and -0.02 from a rod at 1.0: the mean reads 1.01; equalized,
    # channel 2 alone still reads 1.01 (no step), where the raw channel 2 would read 0.98
    gain = 0.002 / 0.2
    values = [[1.04, 0.98]]
    lost = lambda k: statuses(2, flagged=(0,) if k >= 2000 else (), mode=PASSIVATED)  # noqa
    s, outs = run(step_fn(fade=1, gain=gain), 2005, values, stat=lost)
    e = m.channel_field(s, "equalization")
    assert e == pytest.approx([0.03, -0.03], abs=1e-6)            # (b1 - b2) / 2, hand value
    assert outs[1999][0] == pytest.approx(1.01, abs=1e-9)
    assert outs[-1][0] == pytest.approx(1.01, abs=1e-6)
    # without equalization the same loss steps by half the difference (faded over 1 frame)
    s, outs = run(step_fn(fade=1, gain=0.0), 2005, values, stat=lost)
    assert outs[-1][0] == pytest.approx(0.98)


def test_a_step_within_the_threshold_fades_linearly():
    lost = lambda k: statuses(2, flagged=(0,) if k >= 3 else (), mode=PASSIVATED)  # noqa
    _, outs = run(step_fn(fade=4), 10, [[1.06, 1.0]], stat=lost)
    ys = [y for y, _ in outs]
    assert ys[2] == pytest.approx(1.03)
    assert ys[3:8] == pytest.approx([1.03, 1.0225, 1.015, 1.0075, 1.0])   # 0.03 over 4


def test_consolidator_in_drake_reads_the_previous_frame_and_stamps_its_time():
    """A channel jumps at 10.1 ms: the update at 12 ms first sees it (the data of the 10 ms
    frame) and the fourth consecutive one, at 18 ms, isolates it, stamped 16 ms."""
    builder = DiagramBuilder()
    cons = builder.AddSystem(Consolidator(3, m.MonitorStep(T, 4, 1, 5), 0.002))
    times = [0.0, 0.0101, 0.0101 + 1e-9, 0.05]
    vals = np.array([[1.0, 1.0, 1.0, 1.0], [1.0, 1.0, 1.0, 1.0], [1.0, 1.0, 2.0, 2.0]])
    src = builder.AddSystem(TrajectorySource(PiecewisePolynomial.FirstOrderHold(times, vals)))
    builder.Connect(src.get_output_port(), cons.GetInputPort("channel_values"))
    for name, value in (("channel_status", healthy_statuses(3)), ("flight_phase", [1.0]),
                        ("arbiter_verdict", no_verdict(3))):
        c = builder.AddSystem(ConstantVectorSource(value))
        builder.Connect(c.get_output_port(), cons.GetInputPort(name))
    diagram = builder.Build()
    sim = Simulator(diagram)
    sim.AdvanceTo(0.03)
    ctx = cons.GetMyContextFromRoot(sim.get_context())
    state = cons.GetOutputPort("redundancy_status").Eval(ctx)
    assert m.channel_field(state, "isolated_s")[2] == pytest.approx(0.016, abs=1e-9)
    assert cons.GetOutputPort("consolidated_value").Eval(ctx)[0] == pytest.approx(1.0)
    assert cons.GetOutputPort("servo_enable").Eval(ctx)[0] == 1.0


def test_rigging_reads_the_ends_right():
    rig = rigging_of((-3.3, 3.5), (-3.4, 3.4))        # offset 0.1 in, gain 6.8 / 6.8 ...
    assert rig[1] == pytest.approx(6.8 / 6.8)
    assert rigged([-3.3, 3.5], rig) == pytest.approx([-3.4, 3.4])
    rig = rigging_of((-3.0, 3.8), (-3.4, 3.4))
    assert rig == pytest.approx((0.4, 1.0))
    assert rigged(0.4, rig) == pytest.approx(0.0)


def test_ground_shift_gain_is_the_dc_divider():
    """DC in series with a secondary: the capacitor is open, so the filter output is the
    shift divided between the coil and filter resistance and the converter's input
    resistance (1 / g), times the converter's gain m; negative: the source is in series at
    the coil's terminal (``frontends.frame_front_end.circuit_matrices``)."""
    from drake_lvdt.config import AcquisitionConfig
    from drake_lvdt.sensor.range_converter import transfer_coefficients

    acq = AcquisitionConfig()
    mgain, _, g, _ = transfer_coefficients(acq.range_converter)
    series = acq.lvdt.secondary_a_resistance_ohm + acq.transient_filter.resistance_ohm
    expected = -mgain / (1.0 + g * series)
    assert ground_shift_gains(acq) == pytest.approx([expected, expected], rel=1e-6)


def test_channel_seeds_are_the_run_seed_then_independent():
    assert channel_seed(7, 1) == 7
    assert channel_seed(7, 2) != channel_seed(7, 3) != 7
    assert channel_seed(7, 2) == channel_seed(7, 2)


def test_default_loop_is_the_simplex_loop():
    loop = build_loop(LoopConfig())
    assert loop.channels is None
    names = [s.get_name() for s in loop.diagram.GetSystems()]
    assert not any("redundant" in n for n in names)
    assert load_toml(dump_toml(configure(redundancy__channels=2))).redundancy.channels == 2


@pytest.mark.parametrize("paths, name", [
    ({"redundancy.channels": 4}, "redundancy.channels"),
    ({"redundancy.channels": 2, "acquisition": "none"}, "redundancy.channels"),
    ({"redundancy.channels": 2, "redundancy.lane_2.demod": "full_wave",
      "acquisition.monitors.sum_band": 0.2}, "redundancy.lane_2.monitors"),
    ({"redundancy.channels": 2, "redundancy.monitor.confirm_frames": 0},
     "redundancy.monitor.confirm_frames"),
    ({"redundancy.channels": 2, "redundancy.core_fault.channel": 3},
     "redundancy.core_fault.channel"),
])
def test_bad_redundancy_input_names_the_parameter(paths, name):
    with pytest.raises(ParameterError) as err:
        configure(**{k.replace(".", "__"): v for k, v in paths.items()})
    assert err.value.name == name


def test_cli_channels_option(capsys):
    assert main(["step", "--channels", "3", "--dump-config"]) == 0
    assert "channels = 3" in capsys.readouterr().out
    assert main(["step", "--channels", "4"]) == 2
    assert main(["step", "--sensor", "ideal", "--channels", "2"]) == 2


def _duplex(**kw):
    return configure(acquisition__noise__rms_v=0.06, acquisition__monitors__sum_band=0.2,
                     simulation__duration_s=0.5, redundancy__channels=2, **kw)


def test_duplex_rides_through_a_channel_short_within_the_other_channels_noise():
    """An open B wire on channel 1 at 0.3003 s, in the slew of the step at 0.202 s: the
    channel is excluded within 3 frames by its own monitors, control continues, the surface
    stays within 0.25 deg of the fault-free run, and the consolidated position within 5 sd
    of channel 2's own noise."""
    healthy = _duplex()
    faulty = dataclasses.replace(healthy, acquisition=dataclasses.replace(
        healthy.acquisition, fault=FaultParams("open", "b", 0.3003)))
    ref, r = simulate(healthy), simulate(faulty)
    state = r.redundancy_status[:, -1]
    excluded = m.channel_field(state, "excluded_s")
    assert 0.3003 <= excluded[0] <= 0.3003 + 3 * 0.002
    assert excluded[1] < 0
    assert m.field(state, "mode") == m.DEGRADED and r.servo_current_ma[-1] != 0.0
    after = r.t > 0.32
    err = r.measured_rod_in[after] - r.rod_in[after]
    own = r.channel_rod_in[1][after] - r.rod_in[after]
    sd = np.std(ref.channel_rod_in[1][ref.t > 0.32] - ref.rod_in[ref.t > 0.32])
    assert np.max(np.abs(err - own.mean())) < 5 * sd
    assert np.max(np.abs(r.surface_deg - ref.surface_deg)) < 0.25
    # before the fault the consolidated position is the mean of the two
    before = (r.t > 0.25) & (r.t < 0.3)
    assert r.measured_rod_in[before] == pytest.approx(
        r.channel_rod_in[:, before].mean(axis=0), abs=1e-9)


def test_duplicated_pressure_is_consolidated_for_the_pressure_feedback():
    """pid_dpf with two channels: one pressure reading per channel, consolidated; with two
    ideal readings the consolidated pressure is P1 - P2 itself."""
    from drake_lvdt.loop import make_simulator

    cfg = configure(controller="pid_dpf", redundancy__channels=2, simulation__duration_s=0.3)
    loop = build_loop(cfg)
    sim = make_simulator(loop)
    sim.AdvanceTo(0.25)
    root = sim.get_context()
    systems = {s.get_name(): s for s in loop.diagram.GetSystems()}
    cons = systems["redundant_pressure/consolidator"]
    p = cons.GetOutputPort("consolidated_value").Eval(cons.GetMyContextFromRoot(root))[0]
    hyd = systems["servo_actuator/outputs"]
    chambers = [hyd.get_output_port(k) for k in range(hyd.num_output_ports())
                if hyd.get_output_port(k).size() == 2][0].Eval(hyd.GetMyContextFromRoot(root))
    assert abs(p) > 1.0                                   # the load is not zero
    assert p == pytest.approx(chambers[0] - chambers[1], rel=1e-12)
    assert cons.GetOutputPort("servo_enable").Eval(cons.GetMyContextFromRoot(root))[0] == 1.0


def _chain_run(acq, rod, frames, **faults):
    """(codes (frames, 2, window), positions [in]) of a chain driven by ``rod``."""
    from pydrake.systems.primitives import LogVectorOutput

    from drake_lvdt.acquisition import make_acquisition_chain

    builder = DiagramBuilder()
    chain = builder.AddSystem(make_acquisition_chain(acq, 0, **faults))
    x = builder.AddSystem(TrajectorySource(rod))
    v = builder.AddSystem(TrajectorySource(rod.derivative(1)))
    builder.Connect(x.get_output_port(), chain.GetInputPort("rod_position"))
    builder.Connect(v.get_output_port(), chain.GetInputPort("rod_velocity"))
    log = LogVectorOutput(chain.GetOutputPort("measured_rod_position"), builder, 0.002)
    codes = LogVectorOutput(chain.GetOutputPort("frame_codes"), builder, 0.002)
    sim = Simulator(builder.Build())
    sim.AdvanceTo(frames * 0.002)
    ctx = sim.get_context()
    return (codes.FindLog(ctx).data().T, log.FindLog(ctx).data()[0],
            log.FindLog(ctx).sample_times())


def test_core_link_holds_the_core_where_it_stopped():
    """The rod ramps 0 -> 2 in over 0.1 s; the core stops at 0.05 s: the chain keeps reading
    the rod at the last frame instant before (0.048 s: 0.96 in), within its noise-free error."""
    from drake_lvdt.config import AcquisitionConfig
    from drake_lvdt.sensor.faults import CoreFaultParams

    rod = PiecewisePolynomial.FirstOrderHold([0.0, 0.1, 1.0], np.array([[0.0, 2.0, 2.0]]))
    _, x, t = _chain_run(AcquisitionConfig(), rod, 60,
                         core_fault=CoreFaultParams(1, 0.05))
    late = t > 0.06
    assert x[late] == pytest.approx(0.96, abs=0.01)
    assert x[(t > 0.03) & (t < 0.045)].max() < 0.9          # it followed the rod before


def test_ground_shift_moves_the_codes_by_its_dc_gain_from_its_time():
    from drake_lvdt.config import AcquisitionConfig
    from drake_lvdt.sensor.faults import GroundShiftParams

    acq = AcquisitionConfig()
    rod = PiecewisePolynomial.FirstOrderHold([0.0, 1.0], np.array([[1.0, 1.0]]))
    plain, _, _ = _chain_run(acq, rod, 8)
    shift = GroundShiftParams(0.5, 0.0101)
    shifted, _, _ = _chain_run(acq, rod, 8, ground_shift=shift)
    n = acq.schedule.samples_per_frame
    expected = ground_shift_gains(acq)[0] * 0.5 / acq.adc[0].lsb_v      # about -222 codes
    # the frame the converter delivers at 12 ms (frame index 5, as the demodulator's update
    # reads it) holds the samples of [10, 12) ms: the shift from 10.1 ms on
    k = 6
    d = shifted[k, :n] - plain[k, :n]
    assert np.all(np.abs(d[:100]) <= 1.0)                    # before: the same, but noise
    assert np.median(d[101:1200]) == pytest.approx(expected, abs=1.0)
    assert np.median(shifted[k + 1, :1200] - plain[k + 1, :1200]) == pytest.approx(expected,
                                                                                  abs=1.0)


def test_one_channel_through_the_consolidator_runs_as_the_simplex_loop():
    """A ground shift on a simplex puts its one channel through the consolidator (threshold
    0: nothing to compare); before the shift the surface is the plain simplex loop's."""
    from drake_lvdt.redundancy.thresholds import threshold_in
    from drake_lvdt.sensor.faults import GroundShiftParams

    assert threshold_in([configure().acquisition]) == 0.0
    plain = configure(simulation__duration_s=0.3)
    shifted = configure(simulation__duration_s=0.3,
                        redundancy__ground_shift=GroundShiftParams(0.5, 0.29))
    a, b = simulate(plain), simulate(shifted)
    before = a.t < 0.29
    assert b.surface_deg[before] == pytest.approx(a.surface_deg[before], abs=1e-9)
    assert b.redundancy_status is not None


def test_noise_z_meets_its_false_alarm_budget_on_white_noise():
    """The noise term's z: on independent normal frames, windows of ``confirm_frames``
    consecutive |d| > z sd occur at the budgeted rate (a budget large enough to count:
    100 windows expected in 4e5 frames, two confirmation frames), within 4 Poisson sd."""
    from drake_lvdt.studies.redundancy_thresholds import Derivation, _z_noise

    frames, expected = 400_000, 100.0
    frame_s = 1.8                      # 2000 frames an "hour": 0.5 per hour is 100 windows
    d = Derivation(confirm_frames=2, false_alarms_per_hour=0.5)
    z, n_eff = _z_noise(d, 0.0, frame_s)
    assert n_eff == 2.0
    x = np.random.default_rng(1).standard_normal(frames)
    over = np.abs(x) > z
    windows = int(np.sum(over[1:] & over[:-1]))
    assert abs(windows - expected) < 4 * np.sqrt(expected)


def test_threshold_is_the_sum_of_its_terms_by_hand():
    """pair_terms on made-up data: design 0.01 (the ramp's 0.02 beyond it after start-up),
    tolerance |mean| + z_s sd_upper, noise bias and sd, by hand."""
    from scipy.stats import chi2, norm

    from drake_lvdt.studies.redundancy_thresholds import Derivation, _z_noise, pair_terms

    positions = (-1.0, 1.0)
    nominal = {"a": {"x": [0.01, 0.0]}, "b": {"y": [0.0, 0.0]}}
    samples = [{"a": {"x": [0.01 + dv, 0.0]}, "b": {"y": [0.0, 0.0]}}
               for dv in (0.01, 0.02, 0.03)]
    rng = np.random.default_rng(0)
    a, b = rng.normal(0.0, 0.01, (2, 2, 500))
    level = {"rms_v": 0.2, "a": {"x": (a + 0.01 + np.array([[0.0], [0.004]])).tolist()},
             "b": {"y": b.tolist()}}
    noise = {"nominal": nominal, "levels": [level]}
    ramp = {"x": [0.5] * 5 + [0.02, 0.0], "y": [0.0] * 7}     # the first 5: start-up
    d = Derivation(samples=3)
    t = pair_terms(d, "x", "y", samples, noise, ramp, positions, 0.002)
    assert t["design_in"] == pytest.approx(0.02)
    z_s = norm.isf(0.5e-4)
    sd_up = 0.01 * np.sqrt(2 / chi2.ppf(0.05, 2))
    assert t["tolerance_in"] == pytest.approx(0.02 + z_s * sd_up)
    diff = np.array(level["a"]["x"]) - np.array(level["b"]["y"])
    bias = np.max(np.abs(diff.mean(axis=1) - np.array([0.01, 0.0])))
    assert t["noise_bias_in"] == pytest.approx(bias)
    sd = np.max(diff.std(axis=1, ddof=1))
    z_n, _ = _z_noise(d, t["noise_lag1"], 0.002)
    assert t["threshold_in"] == pytest.approx(0.02 + 0.02 + z_s * sd_up + bias + z_n * sd)
