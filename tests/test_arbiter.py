"""The model-based arbiter of a duplex disagreement: its verdict by hand, the exclusivity of
its gate, its model kept from the failed channel, and the closed loop it keeps flying when a
core stops (without it the loop passivates)."""

import dataclasses

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake_lvdt.actuator.aero import FlightCondition
from drake_lvdt.analysis.sampled_data import SensorModel
from drake_lvdt.config_io import configure
from drake_lvdt.loop import simulate
from drake_lvdt.redundancy import cross_channel_monitor as m
from drake_lvdt.redundancy.arbiter import ArbiterParams, ModelArbiter, verdict
from drake_lvdt.sensor.faults import CoreFaultParams
from drake_lvdt.validation import ParameterError

T = 0.1          # cross-channel threshold of the unit tests [in]


@pytest.mark.parametrize("residuals, expected", [
    ((-0.01, 0.19), (1, 1, 0)),             # channel 1 within 0.05 of the prediction
    ((0.19, -0.01), (1, 0, 1)),
    ((0.10, -0.10), (1, 0, 0)),             # both 0.1 away: neither
    ((0.05, -0.05), (1, 1, 1)),             # on the gate's edge: within
])
def test_verdict_trusts_the_channels_within_the_gate(residuals, expected):
    assert verdict(residuals, 0.05).tolist() == list(expected)


def test_two_channels_a_threshold_apart_are_never_both_trusted():
    """With the gate at T/2 (the largest allowed), two values more than T apart cannot both
    be within it, wherever the prediction is."""
    rng = np.random.default_rng(1)
    x1 = rng.uniform(-1, 1, 5000)
    x2 = x1 + np.sign(rng.uniform(-1, 1, 5000)) * rng.uniform(T * 1.0001, 3 * T, 5000)
    p = x1 + rng.uniform(-2 * T, 2 * T, 5000)
    trusted = [verdict((a - c, b - c), 0.5 * T)[1:].sum() for a, b, c in zip(x1, x2, p)]
    assert max(trusted) == 1 and min(trusted) == 0
    with pytest.raises(ParameterError) as err:
        ArbiterParams(gate_fraction=0.51)
    assert err.value.name == "gate_fraction"


def test_an_arbiter_needs_two_channels():
    with pytest.raises(ParameterError) as err:
        configure(redundancy__arbiter__gate_fraction=0.5)
    assert err.value.name == "redundancy.arbiter"
    cfg = configure(redundancy__channels=2, redundancy__arbiter__gate_fraction=0.4)
    assert cfg.redundancy.arbiter.gate_fraction == 0.4


def _arbiter_after(seconds, values, consolidated):
    """The verdict of an arbiter (ideal sensor, no current, on the ground) fed constant
    channel values and a constant consolidated position for ``seconds``."""
    builder = DiagramBuilder()
    block = builder.AddSystem(ModelArbiter(ArbiterParams(), 2, T, 0.002,
                                           FlightCondition(airspeed_m_s=0.0), SensorModel()))
    for name, value in (("servo_current", [0.0]), ("channel_rod_positions", values),
                        ("consolidated_rod_position", [consolidated])):
        src = builder.AddSystem(ConstantVectorSource(value))
        builder.Connect(src.get_output_port(), block.GetInputPort(name))
    diagram = builder.Build()
    sim = Simulator(diagram)
    sim.AdvanceTo(seconds)
    return block.GetOutputPort("arbiter_verdict").Eval(
        block.GetMyContextFromRoot(sim.get_context())).tolist()


def test_the_model_follows_agreeing_channels_and_ignores_disagreeing_ones():
    """At rest with no current the model predicts the rod where it started (0). Two channels
    that agree at 0.2 in pull it there within 1 s (the 2 Hz alignment correction: e^-(w t)
    (1 + w t) of the step is left, 5e-5 of it at 1 s), so both are trusted; two that
    disagree (0.2 and 0.5 in, the consolidated value held at 0.2) leave it at 0, so neither
    is within T/2 of it."""
    assert _arbiter_after(1.0, [0.2, 0.2], 0.2) == [1.0, 1.0, 1.0]
    assert _arbiter_after(1.0, [0.2, 0.5], 0.2) == [1.0, 0.0, 0.0]


def _duplex(arbiter, core_fault):
    cfg = configure(acquisition__noise__rms_v=0.06, acquisition__monitors__sum_band=0.2,
                    simulation__duration_s=1.2, redundancy__channels=2)
    return simulate(dataclasses.replace(cfg, redundancy=dataclasses.replace(
        cfg.redundancy, arbiter=ArbiterParams() if arbiter else None,
        core_fault=CoreFaultParams(1, 0.26) if core_fault else None)))


def test_a_stopped_core_is_isolated_by_the_arbiter_and_control_continues():
    """Channel 1's core stops at 0.26 s in the slew of the 30 deg step: its own monitors
    see nothing, the channels part beyond the threshold. Without an arbiter the duplex
    passivates with the surface short of the command; with it channel 1 is isolated by the
    arbiter's verdict, channel 2 carries on, and the surface follows the fault-free run's."""
    ref = _duplex(False, False)
    without, with_ = _duplex(False, True), _duplex(True, True)
    s0, s1 = without.redundancy_status[:, -1], with_.redundancy_status[:, -1]
    assert m.field(s0, "mode") == m.PASSIVATED_MODE
    assert ref.surface_deg[-1] - without.surface_deg[-1] > 3.0
    assert m.field(s1, "mode") == m.DEGRADED
    causes = m.channel_field(s1, "isolation_cause").tolist()
    assert causes == [m.ARBITER, 0]
    isolated = m.channel_field(s1, "isolated_s")[0]
    assert 0.26 < isolated < 0.26 + 0.1
    assert np.max(np.abs(with_.surface_deg - ref.surface_deg)) < 0.15
    assert with_.surface_deg[-1] == pytest.approx(ref.surface_deg[-1], abs=0.05)
    # the logged margin: channel 2 within the gate throughout; channel 1 off by how far the
    # rod has moved since its core stopped (the gate: half the table's 0.1005 in threshold)
    assert without.arbiter_gate_ratios is None
    ratios = with_.arbiter_gate_ratios
    assert ratios.shape == (2, with_.t.size) and ratios[1].max() < 1.0
    moved = abs(with_.rod_in[-1] - np.interp(0.26, with_.t, with_.rod_in))
    assert ratios[0, -1] == pytest.approx(moved / (0.5 * 0.1005), rel=0.05)


def test_the_faults_command_offers_every_architecture_of_the_campaign():
    from drake_lvdt.cli import build_parser
    from drake_lvdt.studies.redundancy_faults import ARBITERS, ARCHITECTURES

    faults = build_parser()._subparsers._group_actions[0].choices["faults"]
    option = next(a for a in faults._actions if a.dest == "architecture")
    assert tuple(option.choices) == tuple(ARCHITECTURES)
    assert set(ARBITERS) <= set(ARCHITECTURES)
