"""The command line as a user runs it: JSON layout, every bad input refused before simulating
with a message naming it, configuration files and paths, traces."""

import json
import subprocess
import sys

import numpy as np
import pytest

from drake_lvdt.cli import build_parser, main
from drake_lvdt.config import LoopConfig
from drake_lvdt.config_io import load_toml

KEYS = {
    "2.4": {"va_rms_v", "va_phase_deg", "vb_rms_v", "vb_phase_deg", "ip_rms_ma"},
    "3.4": {"vout_at_vin_min_v", "vout_at_vin_max_v"},
}


def test_reproduce_only_writes_exact_json_layout(tmp_path):
    assert main(["reproduce", "--only", "2.4,3.4", "--out", str(tmp_path)]) == 0
    tables = json.loads((tmp_path / "tables.json").read_text())
    assert set(tables) == set(KEYS)
    for tid, keys in KEYS.items():
        assert set(tables[tid]) == {"model", "dissertation"}
        assert set(tables[tid]["model"]) == keys
        assert set(tables[tid]["dissertation"]) == keys
    # Table 2.4 in the report, dissertation beside ours (2.625 Vrms, ours within 0.5 %).
    assert abs(tables["2.4"]["model"]["va_rms_v"] - 2.625) < 0.005 * 2.625
    report = (tmp_path / "report.md").read_text()
    assert "Table 2.4" in report and "| va_rms_v | 2.625 |" in report


def test_unknown_table_is_refused(tmp_path, capsys):
    assert main(["reproduce", "--only", "9.9", "--out", str(tmp_path)]) == 2
    assert "--only = '9.9' is unknown: choose from 2.4, 2.6" in capsys.readouterr().err


BAD_STEP = [
    (["--decimation", "0"], "acquisition.demod.decimation = 0 is invalid: must be an integer"),
    (["--noise-vrms", "-1"], "acquisition.noise.rms_v = -1.0 Vrms is invalid: must be >= 0"),
    (["--duration", "0.1"], "simulation.duration_s = 0.1 s is invalid: must be longer than "
                            "the command's start"),
    (["--seed", "-3"], "simulation.seed = -3 is invalid: must be an integer >= 0"),
    (["--sensor", "ideal", "--noise-vrms", "0.6"], "--noise-vrms = 0.6 has no effect with "
                                                   "the ideal sensor"),
    (["--sensor", "ideal", "--algorithm", "peak_detector"], "--algorithm = 'peak_detector' has "
                                                            "no effect with the ideal sensor"),
    (["--rate", "10"], "--rate = 10.0 has no effect with --command step"),
    (["--command", "sine", "--frequency", "300"], "command.frequency_hz = 300.0 Hz is invalid: "
                                                  "must be below the Nyquist frequency 250 Hz"),
    (["--amplitude", "45"], "command.amplitude_deg = 45.0 deg is outside the valid range "
                            "[-30, 30] deg"),
    (["--set", "acquisition.lvdt.excitation_hz=-2"], "acquisition.lvdt.excitation_hz = -2.0 Hz "
                                                     "is invalid: must be > 0"),
    (["--set", "acquisition.frame_windows=[[0, 0.0012], [1, 0.0007]]"],
     "controller.period_s = 0.002 s is invalid: the controller runs once per ADC frame, whose "
     "windows (acquisition.frame_windows) last 0.0019 s"),
    (["--set", "acquisition.front_end=continuous", "--set", "acquisition.monitors.hold_frames=5"],
     "acquisition.monitors = 'MonitorParams' is not modelled by front_end = 'continuous'"),
    (["--set", "acquisition.lvdt.nonsense=1"], "acquisition.lvdt.nonsense = '1' is not a "
                                               "parameter: choose one of excitation_rms_v"),
    (["--set", "acquisition.demod=fft"], "acquisition.demod = 'fft' is unknown: choose one of"),
    (["--set", "excitation_hz"], "--set = 'excitation_hz' is invalid: write PATH=VALUE"),
    (["--set", "acquisition.adc.bits=11.5"], "acquisition.adc.0.bits = 11.5 is invalid: must "
                                             "be an integer"),
    (["--set", "simulation.seed=true"], "simulation.seed = True is not a number: must be an "
                                        "integer >= 0"),
    (["--config", "/nonexistent/cfg.toml"], "--config = '/nonexistent/cfg.toml' cannot be "
                                            "read"),
    (["--condition", "cruise", "--airspeed", "-3"], "actuator.condition.airspeed_m_s = -3.0 m/s "
                                                    "is outside the valid range [0, 400] m/s"),
    (["--altitude", "25000"], "actuator.condition.altitude_m = 25000.0 m is outside the valid "
                              "range [0, 20000] m"),
    (["--set", "actuator.condition=moon"], "actuator.condition = 'moon' is unknown: choose one "
                                           "of 'ground'"),
    (["--plot", "out.txt"], "--plot = 'out.txt' is invalid: the file must end in .png"),
    (["--traces", "/proc/drake_lvdt/t.csv"], "--traces = '/proc/drake_lvdt/t.csv' cannot be "
                                             "written: the folder /proc/drake_lvdt cannot hold "
                                             "it"),
]


@pytest.mark.parametrize("args, message", BAD_STEP)
def test_step_bad_input_exits_2_naming_parameter(args, message, capsys):
    assert main(["step", *args]) == 2
    err = capsys.readouterr().err
    assert message in err, err
    assert "Traceback" not in err


@pytest.mark.parametrize("option, value", [("--condition", "moon"), ("--controller", "lqr")])
def test_unknown_names_are_refused_by_the_parser(option, value, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["step", option, value])
    assert exit_.value.code == 2
    assert f"argument {option}: invalid choice: '{value}'" in capsys.readouterr().err


def test_bad_input_from_a_fresh_process():
    proc = subprocess.run([sys.executable, "-m", "drake_lvdt.cli", "step", "--decimation",
                           "0"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "decimation" in proc.stderr and "Traceback" not in proc.stderr
    proc = subprocess.run([sys.executable, "-m", "drake_lvdt.cli", "step", "--sensor",
                           "radar"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "invalid choice: 'radar'" in proc.stderr


def test_help_shows_defaults_units_and_registry_choices():
    text = build_parser()._subparsers._group_actions[0].choices["step"].format_help()
    for words in ("peak_detector", "oversampling_averaging", "synchronous", "[Vrms]",
                  "[deg]", "[Hz]", "default: 0.202", "frame", "continuous", "exact", "tustin",
                  "--dump-config", "--traces"):
        assert words in text, words


def test_step_json_is_deterministic_and_traces_are_written(tmp_path, capsys):
    args = ["step", "--sensor", "ideal", "--json"]
    assert main(args + ["--traces", str(tmp_path / "t.csv")]) == 0
    first = json.loads(capsys.readouterr().out)
    assert main(args + ["--traces", str(tmp_path / "t.npz")]) == 0
    second = json.loads(capsys.readouterr().out)
    assert set(first) - {"timing"} == set(second) - {"timing"}
    assert {k: v for k, v in first.items() if k != "timing"} == {
        k: v for k, v in second.items() if k != "timing"}
    assert first["settled"] and 0.60 <= first["settling_time_s"] <= 0.75
    assert abs(first["steady_state_deg"] - 30.0) < 0.1
    csv = np.genfromtxt(tmp_path / "t.csv", delimiter=",", names=True)
    assert csv.dtype.names == ("t_s", "command_deg", "surface_deg", "rod_in",
                               "measured_rod_in", "servo_current_ma")
    npz = np.load(tmp_path / "t.npz")
    np.testing.assert_allclose(csv["surface_deg"], npz["surface_deg"], rtol=1e-8)
    assert npz["t_s"][-1] == pytest.approx(2.0) and npz["command_deg"][-1] == 30.0


def test_a_slewing_tail_is_not_a_steady_state(capsys):
    # 0.6 s: the surface is still slewing (~75 deg/s): not settled, no steady state.
    assert main(["step", "--sensor", "ideal", "--duration", "0.6"]) == 0
    out = capsys.readouterr().out
    assert "settled: no" in out and "not a steady state" in out
    assert "steady-state error" not in out


def test_set_config_and_dump_config(tmp_path, capsys):
    assert main(["step", "--dump-config", "--algorithm", "peak_detector",
                 "--set", "acquisition.lvdt.excitation_hz=2500",
                 "--set", "acquisition.adc.gain_error_lsb=2"]) == 0
    text = capsys.readouterr().out
    cfg = load_toml(text)
    assert cfg.acquisition.lvdt.excitation_hz == 2500.0
    assert [a.gain_error_lsb for a in cfg.acquisition.adc] == [2.0, 2.0]
    assert type(cfg.acquisition.demod).__name__ == "PeakDetector"
    # the carrier has one source: the demodulator's frame spec follows the LVDT
    assert cfg.acquisition.frame_spec().carrier_hz == 2500.0
    path = tmp_path / "cfg.toml"
    path.write_text(text)
    assert main(["step", "--config", str(path), "--dump-config"]) == 0
    assert load_toml(capsys.readouterr().out) == cfg
    # a partial file: only what it names changes
    path.write_text("[simulation]\nseed = 7\n")
    assert main(["step", "--config", str(path), "--dump-config"]) == 0
    again = load_toml(capsys.readouterr().out)
    assert again.simulation.seed == 7 and again.acquisition == LoopConfig().acquisition
