"""ZMP (Eq 6) against analytic cases."""

import numpy as np
import pytest

from cosim.model.zmp import GRAVITY, second_derivative, stability_margin, zmp_x


def test_static_posture_zmp_is_com_x():
    rng = np.random.default_rng(1)
    m = rng.uniform(0.1, 1.0, 7)
    x = rng.uniform(-0.1, 0.2, (7, 5))
    y = rng.uniform(0.0, 0.4, (7, 5))
    zero = np.zeros_like(x)
    z = zmp_x(m, rng.uniform(0, 1e-3, 7), x, y, zero, zero, zero)
    assert z == pytest.approx((m[:, None] * x).sum(0) / m.sum(), abs=1e-15)


def test_point_mass_analytic_motion():
    # x = A sin(wt), y = y0 + B cos(wt): ZMP = x - y xdd / (ydd + g)
    t = np.linspace(0, 2, 2001)
    dt = t[1] - t[0]
    a, b, w, y0 = 0.05, 0.01, 3.0, 0.3
    x, y = a * np.sin(w * t), y0 + b * np.cos(w * t)
    xdd, ydd = -a * w**2 * np.sin(w * t), -b * w**2 * np.cos(w * t)
    exact = x - y * xdd / (ydd + GRAVITY)
    numeric = zmp_x(np.array([1.0]), np.array([0.0]), x[None], y[None], second_derivative(x, dt)[None],
                    second_derivative(y, dt)[None], np.zeros((1, t.size)))
    assert numeric == pytest.approx(exact, abs=1e-6)


def test_rotating_body_shifts_zmp_forward_for_counterclockwise_acceleration():
    # A body spinning up counter-clockwise about its fixed CoM needs a floor moment +I*alpha:
    # the reaction (m g up) must act at x = I alpha / (m g) ahead of the CoM.
    m, inertia, alpha = 2.0, 0.01, 5.0
    z = zmp_x(np.array([m]), np.array([inertia]), np.zeros((1, 1)), np.full((1, 1), 0.3),
              np.zeros((1, 1)), np.zeros((1, 1)), np.full((1, 1), alpha))
    assert z[0] == pytest.approx(inertia * alpha / (m * GRAVITY))


def test_margin_sign():
    m = stability_margin(np.array([0.05, 0.0, 0.2]), np.array([0.0, 0.01, 0.0]), np.array([0.1, 0.1, 0.1]))
    assert m == pytest.approx([0.05, -0.01, -0.1])


def test_phases_shorter_than_the_stencil_are_instants():
    from cosim.model.zmp import instants, phasewise_second_derivative

    assert not instants(20, [10]).any()
    assert np.flatnonzero(instants(20, [19])).tolist() == [19]         # a phase at the last sample
    assert np.flatnonzero(instants(20, [2])).tolist() == [0, 1]         # the first phase too short
    assert np.flatnonzero(instants(20, [8, 9, 10])).tolist() == [8, 9]  # a foot bouncing for two samples
    t = np.arange(50) * 0.01
    out = phasewise_second_derivative(t ** 2, 0.01, [10, 11, 49])
    assert np.isnan(out[[10, 49]]).all() and out[~instants(50, [10, 11, 49])] == pytest.approx(np.full(48, 2.0))
