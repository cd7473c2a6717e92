"""Flight condition and hinge load (actuator/aero.py) against the ISA tables and the
calibration's load."""

import math

import pytest

from drake_lvdt.actuator.aero import (CONDITIONS, FlightCondition, SurfaceAero,
                                      hinge_damping_inlb_s_per_rad, hinge_stiffness_inlb_per_rad,
                                      isa_density_kg_m3, isa_pressure_pa, isa_temperature_k)
from drake_lvdt.actuator.params import ActuatorParams
from drake_lvdt.config import LoopConfig
from drake_lvdt.config_io import replace_path
from drake_lvdt.validation import ParameterError

# U.S. Standard Atmosphere 1976 (NOAA-S/T 76-1562), Table I, at geopotential altitude:
# (H m, T K, p Pa, rho kg/m^3), printed to 5 significant figures.
USSA_1976 = [
    (0.0, 288.15, 101_325.0, 1.2250),
    (5_000.0, 255.65, 54_020.0, 0.73612),
    (11_000.0, 216.65, 22_632.0, 0.36392),
    (20_000.0, 216.65, 5_474.9, 0.088035),
]


@pytest.mark.parametrize("h, t, p, rho", USSA_1976)
def test_isa_matches_the_1976_standard_atmosphere(h, t, p, rho):
    assert isa_temperature_k(h) == pytest.approx(t, abs=0.005)
    assert isa_pressure_pa(h) == pytest.approx(p, rel=1e-4)
    assert isa_density_kg_m3(h) == pytest.approx(rho, rel=1e-4)


def test_sizing_condition_is_the_calibrations_load():
    """At ``sizing`` the hinge load is the one the actuator was calibrated with: 0.75 of
    27,000 in lbf at the 33.29 deg stop, and 10,000 in lbf s/rad."""
    p = ActuatorParams()
    assert p.condition == CONDITIONS["sizing"]
    assert p.hinge_stiffness_inlb_per_rad == pytest.approx(
        0.75 * 27_000.0 / math.radians(33.29), rel=1e-12)
    assert p.hinge_damping_inlb_s_per_rad == pytest.approx(10_000.0, rel=1e-12)


def test_stiffness_follows_q_and_damping_follows_rho_v():
    s = SurfaceAero()
    ref = CONDITIONS["sizing"]
    k0, b0 = hinge_stiffness_inlb_per_rad(s, ref), hinge_damping_inlb_s_per_rad(s, ref)
    for name in ("taxi", "approach", "climb", "cruise"):
        c = CONDITIONS[name]
        rho, v = isa_density_kg_m3(c.altitude_m), c.airspeed_m_s
        assert hinge_stiffness_inlb_per_rad(s, c) == pytest.approx(
            k0 * (rho * v * v) / (1.225 * 250.0 ** 2), rel=1e-6)
        assert hinge_damping_inlb_s_per_rad(s, c) == pytest.approx(
            b0 * (rho * v) / (1.225 * 250.0), rel=1e-6)
    # rho V of approach and cruise: about 0.28 of the sizing point's.
    for name, ratio in (("approach", 70.0 / 250.0), ("cruise", 0.36392 * 240 / (1.225 * 250))):
        assert CONDITIONS[name].rho_v / ref.rho_v == pytest.approx(ratio, rel=1e-4)
    ground = CONDITIONS["ground"]
    assert hinge_stiffness_inlb_per_rad(s, ground) == 0.0
    assert hinge_damping_inlb_s_per_rad(s, ground) == 0.0


def test_hinge_moment_by_hand():
    """K_h = -q S c C_h,delta in N m/rad for q = 10 kPa, S 2 m^2, c 0.5 m, C_h,delta -0.2:
    2000 N m/rad = 17,701.5 in lbf/rad; B_h = -rho V S c^2 C_h,delta_dot / 4 with rho V =
    2 q / V = 200 kg/(m^2 s) (V = 100 m/s), C_h,delta_dot -1: 25 N m s/rad."""
    s = SurfaceAero(area_m2=2.0, chord_m=0.5, ch_delta_per_rad=-0.2, ch_delta_dot_per_rad=-1.0)
    c = FlightCondition(airspeed_m_s=100.0, dynamic_pressure_pa=10_000.0)
    assert c.density_kg_m3 == pytest.approx(2.0)
    assert hinge_stiffness_inlb_per_rad(s, c) == pytest.approx(2000.0 / 0.112984829, rel=1e-8)
    assert hinge_damping_inlb_s_per_rad(s, c) == pytest.approx(25.0 / 0.112984829, rel=1e-8)


@pytest.mark.parametrize("kwargs, name", [
    ({"airspeed_m_s": -1.0}, "airspeed_m_s"),
    ({"altitude_m": 20_001.0}, "altitude_m"),
    ({"altitude_m": -5.0}, "altitude_m"),
    ({"airspeed_m_s": 0.0, "dynamic_pressure_pa": 100.0}, "dynamic_pressure_pa"),
    ({"altitude_m": 1000.0, "dynamic_pressure_pa": 100.0}, "dynamic_pressure_pa"),
    ({"dynamic_pressure_pa": -1.0}, "dynamic_pressure_pa"),
])
def test_impossible_conditions_are_refused(kwargs, name):
    with pytest.raises(ParameterError) as err:
        FlightCondition(**kwargs)
    assert err.value.name == name


def test_conditions_by_name_in_the_configuration():
    cfg = replace_path(LoopConfig(), "actuator.condition", "cruise")
    assert cfg.actuator.condition == CONDITIONS["cruise"]
    with pytest.raises(ParameterError, match="actuator.condition.*unknown.*ground"):
        replace_path(LoopConfig(), "actuator.condition", "moon")
    with pytest.raises(ParameterError, match="actuator.condition.altitude_m"):
        replace_path(LoopConfig(), "actuator.condition.altitude_m", 21_000.0)
