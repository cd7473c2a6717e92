"""A demodulator added in one module (this one): registered here, it runs through
``drake-lvdt step --algorithm toy`` and becomes a column and a pair of tables of the chapter-4
study, without touching any other file."""

import json
import math
from dataclasses import dataclass

import numpy as np
import pytest

from drake_lvdt.cli import main
from drake_lvdt.demod import DEMODULATORS
from drake_lvdt.demod.frame import DemodulatorParams, FrameSpec, demodulate
from drake_lvdt.demod.study import synthetic_frames


@dataclass(frozen=True)
class ToyRms(DemodulatorParams):
    """Amplitude = sqrt(2) x the rms of the window about the digital offset."""


def toy_amplitudes(codes_a, codes_b, spec: FrameSpec, params: ToyRms):
    def amplitude(x):
        return math.sqrt(2.0 * float(np.mean((np.asarray(x) - spec.offset_code) ** 2)))
    return amplitude(codes_a), amplitude(codes_b)


@pytest.fixture
def toy():
    DEMODULATORS.register("toy", ToyRms, label="Toy RMS", color="tab:olive",
                          amplitudes=toy_amplitudes)
    yield
    DEMODULATORS.unregister("toy")


def test_the_estimator_on_a_frame_by_hand(toy):
    # 1200 samples = 3.6 periods: for a sine of amplitude A the mean square over the window is
    # A^2 / 2 - A^2 sin(2 pi 3.6 * 2) / (2 * 2 pi 3.6 * 2) with phase 0 (by hand, integral).
    spec = FrameSpec(offset_code=2012.0)
    a = synthetic_frames(1500.0, offset_code=2012.0)[0]
    b = synthetic_frames(500.0, offset_code=2012.0)[0]
    k = 2 * math.pi * 3000.0 * 1200 / 1e6
    scale = math.sqrt(1 - math.sin(2 * k) / (2 * k))           # the same for both channels
    x, va, vb, ok = demodulate(a, b, spec, ToyRms())
    assert va == pytest.approx(1500.0 * scale, rel=2e-3)
    assert x == pytest.approx((1500 - 500) / 2000 / 0.5 * 5.0, rel=1e-9)   # the scale cancels
    assert ok


def test_step_with_the_new_demodulator(toy, capsys):
    assert main(["step", "--algorithm", "toy", "--duration", "1.2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["configuration"].startswith("Toy RMS")
    assert 29.0 < out["peak_deg"] < 31.0                    # it closes the loop


def test_chapter_4_tables_gain_the_new_demodulator(toy):
    from drake_lvdt.studies.chapter4 import demodulator_tables, planned_runs, run_chapter4
    from drake_lvdt.studies.tables import tables

    assert demodulator_tables("toy") == ("4.8:toy", "4.11:toy")
    assert {"4.8:toy", "4.11:toy"} <= set(tables())
    plan = planned_runs(seeds=(0,))
    assert {r.algorithm for r in plan if r.table == "4.5"} == set(DEMODULATORS.names())
    assert {r.column for r in plan if r.table == "4.11:toy"} == {"0.120", "0.238", "0.595",
                                                                 "1.120"}
    t4, raw = run_chapter4(only=["4.5"], jobs=2, progress=False, duration_s=1.2,
                           algorithms=["toy", "oversampling_averaging"])
    assert set(t4["4.5"]["model"]) == {"toy", "oversampling_averaging"}
    toy_row = t4["4.5"]["model"]["toy"]
    ref = t4["4.5"]["model"]["oversampling_averaging"]
    # Without noise every ratiometric estimator positions the surface alike (to 0.1 deg).
    assert toy_row["steady_state_deg"] == pytest.approx(ref["steady_state_deg"], abs=0.1)
