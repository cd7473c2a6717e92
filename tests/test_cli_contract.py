"""The command line's contract, option by option: every option of every command either
changes what is computed or is refused before any work, with one line naming it (exit 2),
no traceback, and nothing written.

``REFUSED`` holds, for every option, an input the command must refuse and the words its
message must contain; ``EFFECT`` the flags that have no wrong value, with what each one
changes. A test fails when a command has an option in neither table, so a new option comes
with its refusal case.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from drake_lvdt.cli import build_parser, main

#: A coverage file for ``safety`` (full coverage; a fixture, not a campaign's result).
COVERAGE_FIXTURE = Path(__file__).with_name("data") / "coverage_fixture.json"

# (command, option): (argv after the command, words of the message)
REFUSED = {
    ("run", "--out"): (["--out", "/proc/x"], "--out = '/proc/x' is not writable"),
    ("run", "--jobs"): (["--jobs", "0"], "--jobs = 0 is invalid: must be an integer >= 1"),
    ("run", "--temperature-c"): (["--temperature-c", "400"],
                                 "--temperature-c = 400.0 degC is outside the valid range"),
    ("run", "--config"): (["--config", "/nonexistent.toml"],
                          "--config = '/nonexistent.toml' cannot be read"),
    ("run", "--set"): (["--set", "acquisition=none"], "acquisition = 'none' has no effect on run"),
    ("run", "--dump-config"): (["--dump-config", "--jobs", "3"],
                               "--jobs = 3 has no effect with --dump-config"),
    ("run", "--condition"): (["--condition", "moon"], "argument --condition: invalid choice"),
    ("run", "--airspeed"): (["--airspeed", "-3"], "actuator.condition.airspeed_m_s = -3.0 m/s "
                                                  "is outside the valid range"),
    ("run", "--altitude"): (["--altitude", "25000"], "actuator.condition.altitude_m = 25000.0 m "
                                                     "is outside the valid range"),
    ("step", "--sensor"): (["--sensor", "lvdt"], "argument --sensor: invalid choice"),
    ("step", "--algorithm"): (["--sensor", "ideal", "--algorithm", "peak_detector"],
                              "--algorithm = 'peak_detector' has no effect with the ideal "
                              "sensor"),
    ("step", "--decimation"): (["--decimation", "0"],
                               "acquisition.demod.decimation = 0 is invalid"),
    ("step", "--noise-vrms"): (["--set", "acquisition=none", "--noise-vrms", "0.2"],
                               "--noise-vrms = 0.2 has no effect with the ideal sensor"),
    ("step", "--front-end"): (["--front-end", "spice"], "argument --front-end: invalid choice"),
    ("step", "--first-stage"): (["--first-stage", "x"], "argument --first-stage: invalid choice"),
    ("step", "--controller"): (["--controller", "lqr"], "argument --controller: invalid choice"),
    ("step", "--command"): (["--command", "chirp"], "argument --command: invalid choice"),
    ("step", "--amplitude"): (["--amplitude", "45"], "command.amplitude_deg = 45.0 deg is "
                                                     "outside the valid range [-30, 30] deg"),
    ("step", "--start"): (["--start", "-1"], "command.start_s = -1.0 s is"),
    ("step", "--rate"): (["--rate", "10"], "--rate = 10.0 has no effect with --command step"),
    ("step", "--frequency"): (["--frequency", "2"],
                              "--frequency = 2.0 has no effect with --command step"),
    ("step", "--hold"): (["--command", "ramp", "--hold", "1"],
                         "--hold = 1.0 has no effect with --command ramp"),
    ("step", "--trim"): (["--set", "command=doublet", "--trim", "10"],
                         "--trim = 10.0 has no effect with --command doublet"),
    ("step", "--duration"): (["--duration", "100000"], "simulation.duration_s = 100000.0 s is "
                                                       "outside the valid range"),
    ("step", "--seed"): (["--seed", "-3"], "simulation.seed = -3 is invalid"),
    ("step", "--temperature-c"): (["--temperature-c", "-300"], "--temperature-c = -300.0 degC"),
    ("step", "--config"): (["--config", ""], "--config = '' is empty"),
    ("step", "--set"): (["--set", "acquisition.lvdt.excitation_hz=3 kHz"],
                        "acquisition.lvdt.excitation_hz = '3 kHz' is not a number"),
    ("step", "--dump-config"): (["--dump-config", "--json"],
                                "--json = True has no effect with --dump-config"),
    ("step", "--condition"): (["--condition", "moon"], "argument --condition: invalid choice"),
    ("step", "--airspeed"): (["--airspeed", "abc"], "argument --airspeed: invalid float value"),
    ("step", "--altitude"): (["--altitude", "-1"], "actuator.condition.altitude_m = -1.0 m is "
                                                   "outside the valid range"),
    ("step", "--plot"): (["--plot", "out.txt"], "--plot = 'out.txt' is invalid: the file must "
                                                "end in .png"),
    ("step", "--traces"): (["--traces", "/proc/x/t.csv"], "--traces = '/proc/x/t.csv' cannot "
                                                          "be written"),
    ("step", "--json"): (["--json", "--dump-config"], "has no effect with --dump-config"),
    ("reproduce", "--out"): (["--only", "2.4", "--out", "/proc/x"], "--out = '/proc/x' is not "
                                                                     "writable"),
    ("reproduce", "--only"): (["--only", "2.4,,3.4"], "--only = '2.4,,3.4' has an empty item"),
    ("reproduce", "--jobs"): (["--jobs", "0"], "--jobs = 0 is invalid"),
    ("reproduce", "--seeds"): (["--only", "3.8", "--seeds", "3"],
                               "--seeds = 3 has no effect: --only 3.8 selects no chapter-4 "
                               "table"),
    ("reproduce", "--reading"): (["--reading", "mine"], "--reading = 'mine' is unknown"),
    ("reproduce", "--algorithm"): (["--algorithm", "fft"], "argument --algorithm: invalid "
                                                           "choice"),
    ("bench", "--repeats"): (["--repeats", "2"], "--repeats = 2 is invalid: must be an integer "
                                                 ">= 3"),
    ("diagram", "--out"): (["--out", "/proc/x"], "--out = '/proc/x' is not writable"),
    ("analyze", "--out"): (["--no-validation", "--out", "/proc/x"], "--out = '/proc/x' is not "
                                                                    "writable"),
    ("analyze", "--freqs"): (["--freqs", "300"], "--freqs = 300.0 Hz is outside the valid range"),
    ("analyze", "--amplitude"): (["--amplitude", "9"], "--amplitude = 9.0 deg is outside the "
                                                       "valid range (0, 5] deg"),
    ("analyze", "--rod-damping"): (["--rod-damping", "-1"], "--rod-damping = -1.0 lbf s/in is "
                                                            "outside the valid range"),
    ("analyze", "--jobs"): (["--jobs", "0"], "--jobs = 0 is invalid"),
    ("analyze", "--no-validation"): (["--no-validation", "--freqs", "1,2"],
                                     "--freqs = '1,2' has no effect with --no-validation"),
    ("analyze", "--temperature-c"): (["--temperature-c", "1000"], "--temperature-c = 1000.0"),
    ("analyze", "--config"): (["--config", "/"], "--config = '/' is a folder"),
    ("analyze", "--set"): (["--rod-damping", "2", "--set", "actuator.rod_damping_lbf_s_per_in=3"],
                           "--rod-damping = 2.0 has no effect: --set "
                           "actuator.rod_damping_lbf_s_per_in=3 replaces it"),
    ("analyze", "--dump-config"): (["--dump-config", "--no-validation"],
                                   "--no-validation = True has no effect with --dump-config"),
    ("analyze", "--condition"): (["--condition", "moon"], "argument --condition: invalid choice"),
    ("analyze", "--airspeed"): (["--airspeed", "500"], "actuator.condition.airspeed_m_s = "
                                                       "500.0 m/s is outside the valid range"),
    ("analyze", "--altitude"): (["--altitude", "30000"], "actuator.condition.altitude_m"),
    ("envelope", "--out"): (["--out", "/proc/x"], "--out = '/proc/x' is not writable"),
    ("envelope", "--jobs"): (["--jobs", "-1"], "--jobs = -1 is invalid"),
    ("envelope", "--config"): (["--config", "/nonexistent.toml"], "cannot be read"),
    ("envelope", "--set"): (["--set", "controller=pid"], "has no effect: the envelope's grid "
                                                         "sets controller"),
    ("run", "--channels"): (["--channels", "4"], "redundancy.channels = 4"),
    ("step", "--channels"): (["--channels", "0"], "redundancy.channels = 0"),
    ("faults", "--architecture"): (["--architecture", "quadruplex"],
                                   "argument --architecture: invalid choice"),
    ("faults", "--healthy-runs"): (["--healthy-runs", "-1"], "--healthy-runs = -1 is invalid"),
    ("faults", "--healthy-s"): (["--healthy-s", "0"], "--healthy-s = 0.0 s is invalid"),
    ("faults", "--healthy-only"): (["--healthy-only", "--duration", "3"],
                                   "--duration = 3.0 has no effect with --healthy-only"),
    ("faults", "--seeds"): (["--seeds", "1"], "--seeds = 1 is invalid: must be an integer >= 2"),
    ("envelope", "--seeds"): (["--seeds", "1"],
                              "--seeds = 1 is invalid: must be an integer >= 2"),
    ("robustness", "--controllers"): (["--controllers", "pid,lqr"],
                                      "--controllers = 'pid,lqr' is invalid: 'lqr' is not a "
                                      "controller"),
    ("faults", "--healthy-start"): (["--healthy-start", "5"],
                                    "--healthy-start = 5 has no effect without --healthy-only"),
    ("thresholds", "--out"): (["--out", "/proc/x"], "--out = '/proc/x' is not writable"),
    ("thresholds", "--samples"): (["--samples", "2"], "--samples = 2 is invalid"),
    ("thresholds", "--noise-frames"): (["--noise-frames", "5"], "--noise-frames = 5 is invalid"),
    ("thresholds", "--seed"): (["--seed", "-1"], "--seed = -1 is invalid"),
    ("thresholds", "--jobs"): (["--jobs", "0"], "--jobs = 0 is invalid"),
    ("fdi", "--out"): (["--out", "/proc/x"], "--out = '/proc/x' is not writable"),
    ("fdi", "--scheduler"): (["--scheduler", "foo"], "--scheduler = 'foo' is invalid"),
    ("fdi", "--workers"): (["--workers", "0"], "--workers = 0 is invalid"),
    ("fdi", "--runs"): (["--runs", "0"], "--runs = 0 is invalid"),
    ("fdi", "--sensor"): (["--sensor", "lvdt"], "argument --sensor: invalid choice"),
    ("fdi", "--seed"): (["--seed", "-2"], "seed = -2 is invalid"),
    ("safety", "--out"): (["--out", "/proc/x", "--fdi", str(COVERAGE_FIXTURE)],
                          "--out = '/proc/x' is not writable"),
    ("safety", "--fdi"): (["--fdi", "/nonexistent.json"], "--fdi = '/nonexistent.json' is "
                                                          "not a file"),
    ("safety", "--rates"): (["--rates", "/nonexistent.csv"], "--rates = '/nonexistent.csv' "
                                                             "is invalid: no such file"),
    ("safety", "--flight-hours"): (["--flight-hours", "0"], "--flight-hours = 0.0 h is invalid"),
    ("robustness", "--out"): (["--out", "/proc/x"], "--out = '/proc/x' is not writable"),
    ("robustness", "--jobs"): (["--jobs", "0"], "--jobs = 0 is invalid"),
    ("robustness", "--config"): (["--config", "/nonexistent.toml"], "cannot be read"),
    ("robustness", "--set"): (["--set", "actuator.bulk_modulus_psi=120000"],
                              "has no effect: the robustness study's grid sets "
                              "actuator.bulk_modulus_psi"),
    ("robustness", "--uncertainty"): (["--uncertainty", "/nonexistent.csv"], "--uncertainty"),
    ("readings", "--out"): (["--out", "/proc/x"], "--out = '/proc/x' is not writable"),
    ("readings", "--jobs"): (["--jobs", "0"], "--jobs = 0 is invalid"),
    ("readings", "--seeds"): (["--seeds", "0"], "--seeds = 0 is invalid"),
    ("readings", "--frames"): (["--frames", "1"], "--frames = 1 is invalid"),
    ("readings", "--only"): (["--only", "4.99"], "--only = '4.99' is not a table of the study"),
    ("post-filter", "--out"): (["--out", "/proc/x"], "--out = '/proc/x' is not writable"),
    ("post-filter", "--jobs"): (["--jobs", "0"], "--jobs = 0 is invalid"),
    ("demod-study", "--out"): (["--out", "/proc/x"], "--out = '/proc/x' is not writable"),
    ("demod-study", "--jobs"): (["--jobs", "0"], "--jobs = 0 is invalid"),
    ("montecarlo", "--samples"): (["--samples", "2000000"], "--samples = 2000000 is invalid: at "
                                                            "most 1,000,000"),
    ("montecarlo", "--method"): (["--method", "lhs"], "argument --method: invalid choice"),
    ("montecarlo", "--out"): (["--out", "/proc/version"], "--out = '/proc/version' is a file"),
    ("montecarlo", "--scheduler"): (["--scheduler", "foo"], "--scheduler = 'foo' is invalid: "
                                                            "give a Dask scheduler's address"),
    ("montecarlo", "--workers"): (["--workers", "0"], "--workers = 0 is invalid"),
    ("montecarlo", "--seed"): (["--seed", "-1"], "--seed = -1 is invalid"),
    ("montecarlo", "--temperature-c"): (["--temperature-c", "25", "--temperature-range",
                                         "-55,125"], "--temperature-c = 25.0 is invalid "
                                                     "together with --temperature-range"),
    ("montecarlo", "--temperature-range"): (["--temperature-range", "-55"],
                                            "--temperature-range = '-55' is invalid: give "
                                            "LO,HI"),
    ("montecarlo", "--loop"): (["--loop", "half"], "argument --loop: invalid choice"),
    ("montecarlo", "--algorithm"): (["--algorithm", "fft"], "argument --algorithm: invalid "
                                                            "choice"),
    ("montecarlo", "--tolerances"): (["--tolerances", "/nonexistent.csv"],
                                     "--tolerances = '/nonexistent.csv' is invalid: no such "
                                     "file"),
    ("montecarlo", "--noise-vrms"): (["--noise-vrms", "-1"], "acquisition.noise.rms_v = -1.0 "
                                                             "Vrms is invalid"),
    ("montecarlo", "--config"): (["--config", "/nonexistent.toml"], "cannot be read"),
    ("montecarlo", "--set"): (["--set", "acquisition=none"], "is invalid for the tolerance "
                                                             "study"),
    ("montecarlo", "--dump-config"): (["--dump-config", "--samples", "5"],
                                      "--samples = 5 has no effect with --dump-config"),
    ("montecarlo", "--condition"): (["--condition", "moon"], "argument --condition: invalid "
                                                             "choice"),
    ("montecarlo", "--airspeed"): (["--airspeed", "-1"], "actuator.condition.airspeed_m_s"),
    ("montecarlo", "--altitude"): (["--altitude", "-1"], "actuator.condition.altitude_m"),
    ("faults", "--out"): (["--out", "/proc/x"], "--out = '/proc/x' is not writable"),
    ("faults", "--jobs"): (["--jobs", "0"], "--jobs = 0 is invalid"),
    ("faults", "--times"): (["--times", "-1"], "--times = -1.0 s is outside the valid range"),
    ("faults", "--duration"): (["--duration", "0"], "--duration = 0.0 s is outside the valid "
                                                    "range"),
    ("faults", "--noise-vrms"): (["--noise-vrms", "-1"], "--noise-vrms = -1.0 Vrms is invalid"),
    ("faults", "--false-trip-s"): (["--false-trip-s", "-1"], "--false-trip-s = -1.0 s is "
                                                             "outside the valid range"),
    ("faults", "--algorithm"): (["--algorithm", "fft"], "argument --algorithm: invalid choice"),
    ("faults", "--seed"): (["--seed", "-1"], "--seed = -1 is invalid"),
    ("faults", "--quick"): (["--quick", "--times", "0.5"], "--times = '0.5' has no effect with "
                                                           "--quick"),
    ("readings", "--temperature-c"): (["--temperature-c", "400"], "--temperature-c = 400.0"),
    ("readings", "--config"): (["--config", "/nonexistent.toml"], "cannot be read"),
    ("readings", "--set"): (["--set", "acquisition.noise.rms_v=0.2"],
                            "has no effect in readings: the readings and the tables set the "
                            "noise"),
    ("readings", "--dump-config"): (["--dump-config", "--frames", "9"],
                                    "--frames = 9 has no effect with --dump-config"),
    ("readings", "--condition"): (["--condition", "moon"], "argument --condition: invalid "
                                                           "choice"),
    ("readings", "--airspeed"): (["--airspeed", "-3"], "actuator.condition.airspeed_m_s"),
    ("readings", "--altitude"): (["--altitude", "-1"], "actuator.condition.altitude_m"),
    ("post-filter", "--seeds"): (["--seeds", "1"], "--seeds = 1 is invalid: must be an integer "
                                                   ">= 2"),
    ("post-filter", "--temperature-c"): (["--temperature-c", "400"], "--temperature-c = 400.0"),
    ("post-filter", "--config"): (["--config", "/nonexistent.toml"], "cannot be read"),
    ("post-filter", "--set"): (["--set", "acquisition.lvdt.nope=1"], "acquisition.lvdt.nope"),
    ("post-filter", "--dump-config"): (["--dump-config", "--seeds", "9"],
                                       "--seeds = 9 has no effect with --dump-config"),
    ("post-filter", "--condition"): (["--condition", "moon"], "argument --condition: invalid "
                                                              "choice"),
    ("post-filter", "--airspeed"): (["--airspeed", "-3"], "actuator.condition.airspeed_m_s"),
    ("post-filter", "--altitude"): (["--altitude", "-1"], "actuator.condition.altitude_m"),
    ("demod-study", "--seeds"): (["--seeds", "0"], "--seeds = 0 is invalid"),
    ("demod-study", "--temperature-c"): (["--temperature-c", "400"], "--temperature-c = 400.0"),
    ("demod-study", "--config"): (["--config", "/nonexistent.toml"], "cannot be read"),
    ("demod-study", "--set"): (["--set", "acquisition.noise.rms_v=0.2"],
                               "has no effect in demod-study: the study sweeps the noise level"),
    ("demod-study", "--dump-config"): (["--dump-config", "--quick"],
                                       "--quick = True has no effect with --dump-config"),
    ("montecarlo", "--age-hours"): (["--age-hours", "-5"], "--age-hours = -5.0 h is outside"),
    ("montecarlo", "--ageing"): (["--ageing", "/nonexistent.csv"], "--ageing = "
                                 "'/nonexistent.csv' has no effect without --age-hours"),
    ("identify", "--out"): (["--out", "/proc/x"], "--out = '/proc/x' is not writable"),
    ("identify", "--jobs"): (["--jobs", "0"], "--jobs = 0 is invalid"),
    ("identify", "--seeds"): (["--seeds", "0"], "--seeds = 0 is invalid"),
    ("real-lvdt", "--out"): (["--out", "/proc/x"], "--out = '/proc/x' is not writable"),
    ("real-lvdt", "--card"): (["--card", "/nonexistent.toml"], "--card = '/nonexistent.toml' "
                                                               "is invalid: no such file"),
}

# Flags with no wrong value: what each changes (checked where it is cheap).
EFFECT = {
    ("bench", "--json"): "prints the results as JSON instead of the table",
    ("bench", "--quick"): "skips the reproduce timing",
    ("bench", "--scaling"): "adds the duration, ADC-rate and --jobs scaling",
    ("diagram", "--no-render"): "writes the .dot files only (no graphviz)",
    ("envelope", "--quick"): "runs the quick grid (ground and sizing, two trims and sensors)",
    ("fdi", "--quick"): "runs 12 calibration and 6 healthy runs, one condition, one OFC "
                        "frequency",
    ("robustness", "--quick"): "runs ground and sizing, two trims, two sensors, three "
                               "controllers, a short search",
    ("demod-study", "--quick"): "runs 5 positions, 3 noise levels and 2 frequencies",
    ("identify", "--quick"): "runs 4-frame proxies, one refined chain, one candidate, one seed",
}


def _options():
    parser = build_parser()
    for command, sub in parser.commands.items():
        for action in sub._actions:
            if action.option_strings and "--help" not in action.option_strings:
                yield command, action.option_strings[0]


def test_every_option_of_every_command_has_a_case():
    missing = [c for c in _options() if c not in REFUSED and c not in EFFECT]
    assert not missing, f"options with no refusal case nor stated effect: {missing}"
    stale = [c for c in list(REFUSED) + list(EFFECT) if c not in set(_options())]
    assert not stale, f"cases for options that do not exist: {stale}"


@pytest.mark.parametrize("command, option", sorted(REFUSED))
def test_a_bad_input_is_refused_before_any_work(command, option, capsys, tmp_path,
                                                monkeypatch):
    """Exit 2 with one line naming the input, no traceback, and nothing written where the
    command would write (a fresh working folder stays empty)."""
    argv, words = REFUSED[(command, option)]
    monkeypatch.chdir(tmp_path)
    try:
        code = main([command, *argv])
    except SystemExit as exit_:          # argparse's own refusal (an unknown choice)
        code = exit_.code
    err = capsys.readouterr().err
    assert code == 2, err
    assert words in err, err
    assert "Traceback" not in err
    assert option.lstrip("-").split("-")[0] in err or "acquisition" in err or "command" in err
    assert list(tmp_path.iterdir()) == [], "written before refusing"


@pytest.mark.parametrize("command", ["run", "step", "analyze", "montecarlo"])
def test_dump_config_prints_the_tree_and_writes_nothing(command, capsys, tmp_path,
                                                        monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main([command, "--dump-config", "--set", "simulation.seed=7"]) == 0
    out = capsys.readouterr().out
    assert "[simulation]" in out and "seed = 7" in out
    assert list(tmp_path.iterdir()) == []


def test_a_value_starting_with_a_dash_is_read_as_the_value(capsys):
    """``--temperature-range -55,125`` as the help writes it (argparse alone reads -55,125 as
    an unknown option)."""
    assert main(["montecarlo", "--temperature-range", "-55,5,7"]) == 2
    assert "--temperature-range = '-55,5,7' is invalid: give LO,HI" in capsys.readouterr().err
    assert main(["montecarlo", "--temperature-range", "-55,-300"]) == 2
    assert "'-55,-300' is invalid: give LO,HI in degC with LO <= HI" in capsys.readouterr().err
    assert main(["montecarlo", "--temperature-range", "-55,400"]) == 2
    assert "--temperature-range high = 400.0 degC is outside" in capsys.readouterr().err


@pytest.mark.parametrize("argv, words", [
    (["faults", "--quick", "--healthy-runs", "3"], "--healthy-runs = 3 has no effect with --quick"),
    (["faults", "--quick", "--healthy-s", "2"], "--healthy-s = 2.0 has no effect with --quick"),
    (["faults", "--healthy-only", "--algorithm", "synchronous"],
     "--algorithm = 'synchronous' has no effect with --healthy-only"),
])
def test_an_option_another_overrides_is_refused(argv, words, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    assert words in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
