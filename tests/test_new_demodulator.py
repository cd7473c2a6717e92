"""A demodulator added in one module (``toy_demodulator``, beside this test): defined there,
it runs through ``drake-lvdt step --algorithm toy`` and ``run``'s loops, becomes a column and
a pair of tables of the chapter-4 study, and its own parameter reaches the small-signal model
of ``analyze`` and ``envelope``; in worker processes started by ``spawn`` and on a Dask
worker, which import its module when they unpickle the configuration."""

import importlib
import json
import math
import multiprocessing
import sys
from dataclasses import dataclass, fields, replace

import numpy as np
import pytest

from drake_lvdt.cli import main
from drake_lvdt.config_io import configure
from drake_lvdt.demod import DEMODULATORS
from drake_lvdt.demod.frame import Demodulator, FrameSpec, demodulate
from drake_lvdt.studies.synthetic_frames import synthetic_frames
from drake_lvdt.validation import ParameterError


@pytest.fixture
def toy():
    """The toy's module, imported (which registers the entry) and removed afterwards."""
    module = importlib.import_module("toy_demodulator")
    if "toy" not in DEMODULATORS:
        DEMODULATORS.add(module.ToyRms)
    yield module
    DEMODULATORS.remove("toy")


@pytest.fixture
def spawn():
    """Worker processes started by ``spawn`` (macOS's and Python 3.14's default)."""
    before = multiprocessing.get_start_method(allow_none=True)
    multiprocessing.set_start_method("spawn", force=True)
    yield
    multiprocessing.set_start_method(before, force=True)


def test_the_estimator_on_a_frame_by_hand(toy):
    # 1200 samples = 3.6 periods: for a sine of amplitude A the mean square over the window is
    # A^2 / 2 - A^2 sin(2 pi 3.6 * 2) / (2 * 2 pi 3.6 * 2) with phase 0 (by hand, integral).
    spec = FrameSpec(offset_code=2012.0)
    a = synthetic_frames(1500.0, offset_code=2012.0)[0]
    b = synthetic_frames(500.0, offset_code=2012.0)[0]
    k = 2 * math.pi * 3000.0 * 1200 / 1e6
    scale = math.sqrt(1 - math.sin(2 * k) / (2 * k))           # the same for both channels
    x, va, vb, ok = demodulate(a, b, spec, toy.ToyRms())
    assert va == pytest.approx(1500.0 * scale, rel=2e-3)
    assert x == pytest.approx((1500 - 500) / 2000 / 0.5 * 5.0, rel=1e-9)   # the scale cancels
    assert ok


def test_step_with_the_new_demodulator(toy, capsys):
    assert main(["step", "--algorithm", "toy", "--duration", "1.2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["configuration"].startswith("Toy RMS")
    assert 29.0 < out["peak_deg"] < 31.0                    # it closes the loop


def test_run_has_a_loop_with_the_new_demodulator_and_its_parameter(toy):
    from drake_lvdt.studies.steps import run_configs

    base = configure(acquisition__demod="toy", acquisition__demod__read_at_s=0.9e-3)
    configs, _ = run_configs(base)
    demods = [c.acquisition.demod for c in configs if c.acquisition is not None]
    assert [d.name for d in demods] == list(DEMODULATORS.names())
    assert toy.ToyRms(read_at_s=0.9e-3) in demods


def test_a_parameter_of_the_new_demodulator_reaches_the_small_signal_model(toy):
    """The sensor model of ``analyze`` (``report.linear_models``) and of ``envelope``
    (``sensor_model``) reads the rod at the toy's ``read_at_s``: for the plant x' = u (a ZOH
    input u over the period), the reading of sample k is x_k + read_at_s u_k, so the model's
    (C_m, D_m) is (1, read_at_s) by hand."""
    from drake_lvdt.studies.frequency_analysis import linear_models
    from drake_lvdt.analysis.sampled_data import acquisition_sensor
    from drake_lvdt.studies.envelope import sensor_model

    a, b, c, d = np.zeros((1, 1)), np.ones((1, 1)), np.ones((1, 1)), np.zeros((1, 1))
    for read_at_s in (0.9e-3, 0.2e-3):
        cfg = configure(acquisition__demod="toy", acquisition__demod__read_at_s=read_at_s)
        for sensor in (acquisition_sensor(cfg.acquisition),
                       sensor_model("acquisition:toy", cfg)):
            cm, dm = sensor.measurement(a, b, c, d)
            assert float(np.ravel(cm)[0]) == pytest.approx(1.0, abs=1e-12)
            assert float(np.ravel(dm)[0]) == pytest.approx(read_at_s, rel=1e-9)
    # analyze's loop: its sensor model's delay moves the phase of T(f) by 2 pi f (d1 - d2)
    # at low frequency (a pure delay of the reading), 0.7 ms: 0.25 deg at 1 Hz.
    t = [linear_models(configure(acquisition__demod="toy", acquisition__demod__read_at_s=s))
         [1]["acquisition"].T([1.0])[0] for s in (0.9e-3, 0.2e-3)]
    shift_deg = math.degrees(np.angle(t[1] / t[0]))
    assert shift_deg == pytest.approx(360.0 * 1.0 * 0.7e-3, rel=0.1)


def test_chapter_4_tables_gain_the_new_demodulator_under_spawn(toy, spawn):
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


def test_the_new_demodulator_on_a_dask_worker(toy, tmp_path):
    from distributed import Client, LocalCluster

    from drake_lvdt.dask_runner import run_samples

    base = configure(simulation__duration_s=0.6)
    tasks = [{"sample": k, "config": update_demod(base, demod)}
             for k, demod in enumerate((toy.ToyRms(), DEMODULATORS.default("synchronous")))]
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        rows, computed = run_samples(toy.final_surface_deg, tasks, tmp_path, client=client,
                                     progress=False)
    assert computed == 2 and [r["demodulator"] for r in rows] == ["toy", "synchronous"]
    # the 30 deg step at 0.202 s, 0.4 s later: on its way (18 deg) and alike for both
    # ratiometric estimators (noise-free chain)
    assert 10.0 < rows[0]["final_surface_deg"] < 30.0
    assert rows[0]["final_surface_deg"] == pytest.approx(rows[1]["final_surface_deg"], abs=0.01)


def update_demod(base, demod):
    return replace(base, acquisition=replace(base.acquisition, demod=demod))


def test_a_variant_without_its_behaviour_is_refused_where_it_is_defined():
    with pytest.raises(ParameterError, match="demodulator 'lacking' = 'Lacking' is "
                                             "incomplete: must provide amplitudes"):
        @dataclass(frozen=True)
        class Lacking(Demodulator, name="lacking"):
            pass
    assert "lacking" not in DEMODULATORS


def test_a_second_variant_of_the_same_name_is_refused():
    with pytest.raises(ParameterError, match="demodulator name = 'synchronous' is already "
                                             "registered by drake_lvdt.demod.synchronous"):
        @dataclass(frozen=True)
        class Impostor(Demodulator, name="synchronous"):
            def amplitudes(self, codes_a, codes_b, spec):
                return 1.0, 1.0


def test_a_variant_s_fields_are_its_parameters_only(toy):
    """Its name, label, colour and the kind's class attributes are not fields: the
    configuration's paths, ``--dump-config`` and the tolerance rows see its parameters."""
    from drake_lvdt import config_io
    from drake_lvdt.actuator.failures import FAILURES
    from drake_lvdt.registry import Variant

    kinds = {c.registry for c in Variant.__subclasses__()} | {FAILURES}
    assert len(kinds) == 10
    for registry in kinds:
        for cls in registry:
            assert set(cls.__dataclass_fields__) == {f.name for f in fields(cls)}, cls
    assert [f.name for f in fields(toy.ToyRms)] == ["decimation", "read_at_s"]
    with pytest.raises(ParameterError, match="acquisition.demod.table_suffix = 'x' is not a "
                                             "parameter: choose one of decimation, read_at_s"):
        config_io.update(configure(acquisition__demod="toy"),
                      {"acquisition.demod.table_suffix": "x"})


def test_a_fresh_process_knows_every_built_in_name_from_the_registry_alone():
    """Only the module of the kind's base imported: the first lookup imports the built-in
    modules, in the registry's order (the tables' columns, the command line's choices)."""
    import subprocess

    code = ("from drake_lvdt.demod.frame import DEMODULATORS; "
            "from drake_lvdt.control.controller import CONTROLLERS; "
            "print(' '.join(DEMODULATORS.names())); print(' '.join(CONTROLLERS.names()))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split("\n")
    assert out[0].split() == ["peak_detector", "oversampling_averaging", "synchronous",
                              "tracking_loop", "whitened", "half_wave_rc", "full_wave",
                              "synchronous_analog"]
    assert out[1].split() == ["pid", "pid_tuned", "pid_notch", "pid_dpf", "pid_lowpass",
                              "pid_dpf_analog", "pid_dpf_digital", "pid_dpf_scheduled"]


def test_an_entry_point_module_is_loaded_on_the_first_lookup(monkeypatch):
    """A third-party package's variants: the modules of the ``drake_lvdt.variants``
    entry-point group are imported when a registry is first read."""
    from importlib import metadata

    from drake_lvdt import registry

    loaded = []

    class Point:
        def load(self):
            loaded.append(True)
            return importlib.import_module("toy_demodulator")

    def entry_points(group):
        return [Point()] if group == registry.ENTRY_POINT_GROUP else []

    monkeypatch.setattr(metadata, "entry_points", entry_points)
    monkeypatch.setattr(registry, "_entry_points_loaded", False)
    monkeypatch.setattr(DEMODULATORS, "_loaded", False)
    sys.modules.pop("toy_demodulator", None)
    try:
        assert "toy" in DEMODULATORS and loaded == [True]
    finally:
        DEMODULATORS.remove("toy")
        sys.modules.pop("toy_demodulator", None)
