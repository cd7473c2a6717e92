"""``drake-lvdt fdi`` and ``safety``: bad input refused before any work (exit 2, naming the
option), the safety command end to end on a coverage file, and the random command's
spectrum."""

import json
import math

import numpy as np
import pytest

from drake_lvdt.cli import main


@pytest.mark.parametrize("args, message", [
    (["fdi", "--runs", "0"], "--runs"),
    (["fdi", "--workers", "0"], "--workers"),
    (["fdi", "--seed", "-1"], "seed"),
    (["safety", "--flight-hours", "0"], "--flight-hours"),
    (["safety", "--fdi", "/nonexistent/fdi.json"], "--fdi"),
])
def test_bad_input_exits_2(args, message, capsys, tmp_path):
    assert main(args + ["--out", str(tmp_path / "out")]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "out" / "run.json").exists()


def test_safety_writes_its_rows(tmp_path, capsys):
    """A coverage file with every effect detected, none late: safety.json's rows, each
    architecture's loss above the shared parts' rate (they are single points)."""
    from drake_lvdt.studies.safety import MOVES, load_rates

    cov = tmp_path / "coverage.json"
    cov.write_text(json.dumps({"coverage": {k: [1.0, 0.0] for k in MOVES}}))
    assert main(["safety", "--out", str(tmp_path / "s"), "--fdi", str(cov)]) == 0
    rows = json.loads((tmp_path / "s" / "safety.json").read_text())["rows"]
    assert [r["architecture"] for r in rows] == ["simplex", "duplex", "triplex"]
    shared = sum(r.per_h for r in load_rates() if r.scope == "shared")
    for r in rows:
        assert r["p_loss_per_fh"] >= 0.99 * shared
        assert set(r) >= {"architecture", "p_loss_per_fh", "p_uncommanded_per_fh", "dominant"}
    assert (tmp_path / "s" / "safety.md").is_file()


def test_turbulence_command_has_its_rms_and_dryden_shape():
    """600 s of the command: rms within 5 % of rms_deg (one realisation; corner 2 Hz, so
    about 1,500 correlation times), and the spectrum's ratio between 0.1 and 4 Hz within 25 %
    of |H|^2 of the Dryden form."""
    from scipy.signal import welch

    from drake_lvdt.control.command import command_deg
    from drake_lvdt.control.turbulence import TurbulenceCommand

    p = TurbulenceCommand(rms_deg=3.0, corner_hz=2.0, start_s=0.0, seed=4)
    x = np.array([command_deg(t, p) for t in np.arange(0.0, 600.0, 0.002)])
    assert x.std() == pytest.approx(3.0, rel=0.05)
    f, pxx = welch(x, fs=500.0, nperseg=2 ** 14)
    tau = 1.0 / (2.0 * math.pi * 2.0)

    def h2(fr):
        s = 2j * math.pi * fr
        return abs((1 + math.sqrt(3) * tau * s) / (1 + tau * s) ** 2) ** 2

    def band(f0):
        sel = (f > 0.8 * f0) & (f < 1.25 * f0)
        return float(np.mean(pxx[sel])), float(np.mean([h2(v) for v in f[sel]]))

    (p_lo, h_lo), (p_hi, h_hi) = band(0.1), band(4.0)
    assert (p_hi / p_lo) == pytest.approx(h_hi / h_lo, rel=0.25)


def test_detection_excursions_before_and_after_the_passivation():
    """A surface ramping at 10 deg/s from the onset, passivated 60 ms later and still
    moving (a jammed spool): 0.6 deg at the passivation, 1.1 deg 50 ms after (the settle
    time), against a fault-free reference at rest; hand values."""
    from drake_lvdt.studies.fdi import SETTLE_S, detection_metrics

    onset, t_pass = 3.0, 3.06
    t = np.arange(0.0, 4.0, 0.001)
    y = np.where(t > onset, 10.0 * (t - onset), 0.0)
    run = {"status": np.array([2.0, 2.0, t_pass, t_pass, 0.0]),
           "log": {"t_s": t, "bits": np.full(t.size, 2.0)}, "t_s": t, "surface_deg": y,
           "end_s": 4.0}
    task = {"reference_t_s": [0.0, 4.0], "reference_surface_deg": [0.0, 0.0],
            "frequency_hz": None, "window_s": 2.0}
    m = detection_metrics(run, task, onset)
    assert m["excursion_at_passivation_deg"] == pytest.approx(0.6, abs=0.011)
    assert m["excursion_deg"] == pytest.approx(10.0 * (0.06 + SETTLE_S), abs=0.011)
    assert m["detection_time_s"] == pytest.approx(0.06)
