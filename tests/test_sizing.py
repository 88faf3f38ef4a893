"""Sizing of the wire actuators: Eq 18 (wire section), Eq 14 (length), Eq 19 (voltage), Eq 17."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cosim.actuation.sizing import Material, SizingError, choose_wires, eq17_response_time, eq18_wire_section, size_joint


@pytest.mark.parametrize("torque", [0.05, 0.3, 0.5, 0.8])
def test_chosen_wires_satisfy_eq18_with_the_thinnest_commercial_diameter(torque):
    diameters = [25e-6, 50e-6, 100e-6, 150e-6, 250e-6]
    d, n = choose_wires(torque, diameters, 172e6, 0.005, max_wires=20)
    need = 4 * torque / (math.pi * 172e6 * 0.005)
    assert n * d ** 2 >= need * (1 - 1e-12)          # Eq 18 holds
    assert (n - 1) * d ** 2 < need                   # and no wire is spare
    thinner = [x for x in diameters if x < d]
    assert all(math.ceil(need / x ** 2) > 20 for x in thinner)  # a thinner wire would need too many


def test_sizing_meets_the_voltage_limit_and_eq17():
    t = np.linspace(0, 6, 601)
    torque = 0.4 * np.sin(t) + 0.1
    angle = 0.5 + 0.4 * np.sin(t + 1)
    js = size_joint("knee_r", torque, angle, 3e-4, max_stress=172e6, pulley_radius=0.005, max_strain=0.08,
                    diameters=[50e-6, 100e-6, 150e-6], max_wires=100, max_voltage=18.0, overdrive=3.0)
    assert js.wires * js.diameter ** 2 >= eq18_wire_section(js.wire_torque, 172e6, 0.005) * (1 - 1e-12)
    assert js.wire_torque >= torque.max() + js.spring_preload  # the wire beats load and spring
    assert js.spring_preload >= -torque.min()                  # the spring covers the negative side
    assert js.voltage <= js.max_voltage <= 18.0
    assert js.response_time == pytest.approx(6500 * 837.36 * js.diameter / 600)
    assert js.response_time == pytest.approx(eq17_response_time(js.diameter))
    # Eq 14: the stroke is a strain change the wire recovers while still at sigma_max
    m = Material.default()
    assert 2 * 0.005 * js.angle_range / js.length == pytest.approx(-m.Omega / m.D - 172e6 / m.D)
    # Eq 19 (Eq 16 at steady state): at that voltage, an austenite wire settles at A_f + 5 K, A_f
    # raised by the rated stress (sigma_max / C_A, 12.5 K at 172 MPa)
    R = m.resistivity_A * js.length / (math.pi * js.diameter ** 2 / 4)
    settles = m.T_inf + js.voltage ** 2 / R / (m.h_c * math.pi * js.diameter * js.length)
    assert settles == pytest.approx(m.A_f + 172e6 / m.C_A + 5.0)
    assert m.A_f + 172e6 / m.C_A + 5.0 == pytest.approx(368.61, abs=0.01)
    # the drive's lead and preview are 0.35 of Eq 17's time (the tracking benchmark's choice), its
    # limit the stated maximum
    params = js.fmu_parameters(m)
    assert params["tau_lead"] == params["preview_time"] == pytest.approx(0.35 * js.response_time)
    assert params["T_max"] == 393.15


def test_sizing_refuses_a_temperature_limit_below_eq19s_hold():
    t = np.linspace(0, 6, 601)
    with pytest.raises(SizingError, match="knee_r: Eq 19 holds the wire at 368.6 K.*max_temperature = 370 K"):
        size_joint("knee_r", 0.4 * np.sin(t) + 0.1, 0.5 + 0.4 * np.sin(t + 1), 3e-4, max_stress=172e6,
                   pulley_radius=0.005, max_strain=0.08, diameters=[50e-6, 100e-6, 150e-6], max_wires=100,
                   max_voltage=18.0, overdrive=3.0, max_temperature=370.0)


def test_impossible_sizing_names_the_joint():
    t = np.linspace(0, 1, 11)
    with pytest.raises(SizingError, match="more than 2 wires"):
        size_joint("hip_l", np.full_like(t, 50.0), t, 1e-3, max_stress=172e6, pulley_radius=0.005, max_strain=0.08,
                   diameters=[100e-6], max_wires=2, max_voltage=18.0, overdrive=3.0)
    with pytest.raises(SizingError, match="hip_l: Eq 19 needs"):
        size_joint("hip_l", np.full_like(t, 0.1), 5 * t, 1e-3, max_stress=172e6, pulley_radius=0.005,
                   max_strain=0.08, diameters=[100e-6], max_wires=100, max_voltage=1.0, overdrive=3.0)
