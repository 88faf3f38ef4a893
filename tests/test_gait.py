"""Gait parameters measured on Winter's data are those of a human walking."""

import numpy as np
import pytest

from cosim.model.gait import lowpass, measure_gait, scale_to_robot, winter_gait


def test_events_and_cycle_are_human():
    g = measure_gait()
    stride = g.events.heel_strikes[1] - g.events.heel_strikes[0]
    assert 0.9 < stride < 1.3  # s, natural cadence (Perry: about 1.1 s)
    assert 2 * g.cycle_time == pytest.approx(stride)
    toe_off = g.events.toe_offs[0]
    stance = (toe_off - g.events.heel_strikes[0]) / stride
    assert 0.55 < stance < 0.68  # stance is about 60 % of the stride


def test_double_support_near_twenty_percent():
    # two double-support periods per stride, each Td: together Td/Tc of the stride
    fraction = winter_gait().normalised.double_support_fraction
    assert 0.15 < fraction < 0.35


def test_lengths_and_heights_are_human():
    g = winter_gait()
    assert 0.5 < 2 * g.step_length / 2 < 0.9  # step length, m
    assert 0.65 < g.leg_length < 1.0
    assert 0.02 < g.hip_height_max - g.hip_height_min < 0.07  # hip bobs 2-7 cm
    assert 0.1 < g.ankle_apex_height - g.standing_ankle_height < 0.25
    assert 0.3 < g.toe_off_angle < 1.4 and 0.2 < g.heel_strike_angle < 0.8
    n = g.normalised
    assert 0 < n.apex_time_fraction < 0.6 and 0 < n.ankle_apex_x < 0.6


def test_lowpass_is_zero_phase_and_cuts_noise():
    fs = 70.0
    t = np.arange(0, 10, 1 / fs)
    slow = np.sin(2 * np.pi * 1.0 * t)
    fast = 0.3 * np.sin(2 * np.pi * 20.0 * t)
    out = lowpass(slow + fast, fs)
    inner = slice(70, -70)
    assert np.max(np.abs(out[inner] - slow[inner])) < 0.02  # no lag, noise gone


def test_scaling_and_overrides(paper_body):
    n = winter_gait().normalised
    g = scale_to_robot(n, paper_body, 3.0, 0.12, 0.2, 3.0)
    assert g.double_support_time == pytest.approx(0.6)
    assert g.ankle_apex_x == pytest.approx(n.ankle_apex_x * 0.24)
    assert g.hip_height_max == pytest.approx(paper_body.ankle_height + n.hip_height_max * paper_body.leg_length)
    o = scale_to_robot(n, paper_body, 3.0, 0.12, 0.2, 3.0, {"toe_off_angle": 0.3, "apex_time": None})
    assert o.toe_off_angle == 0.3 and o.apex_time == g.apex_time
    with pytest.raises(KeyError):
        scale_to_robot(n, paper_body, 3.0, 0.12, 0.2, 3.0, {"bogus": 1.0})
