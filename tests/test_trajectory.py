"""Transition conditions of Eq 1, 4 and 5 hold to 1e-9; the pattern is C2 everywhere."""

import numpy as np
import pytest

from cosim.model.pattern import foot_motion, sample_times
from cosim.model.trajectory import PatternError, ankle_trajectory, hip_trajectory, roll_profile, solve_piecewise

XED, XSD = 0.025, 0.015


def eq1_nodes(g, b):
    """Huang's transition conditions (Eq 1), written out independently of the module."""
    qb, qf, lan, laf, lab, ds = (g.toe_off_angle, g.heel_strike_angle, b.ankle_height,
                                 b.ankle_to_toe, b.heel_to_ankle, g.step_length)
    tc, td, tm = g.cycle_time, g.double_support_time, g.apex_time
    return [
        (0.0, 0.0, lan, 0.0),
        (td, laf * (1 - np.cos(qb)) + lan * np.sin(qb), laf * np.sin(qb) + lan * np.cos(qb), -qb),
        (tm, g.ankle_apex_x, g.ankle_apex_height, None),
        (tc, 2 * ds - lab * (1 - np.cos(qf)) - lan * np.sin(qf), lab * np.sin(qf) + lan * np.cos(qf), qf),
        (tc + td, 2 * ds, lan, 0.0),
    ]


def test_ankle_transition_conditions(paper_gait, paper_body):
    traj = ankle_trajectory(paper_gait, paper_body)
    for t, x, y, pitch in eq1_nodes(paper_gait, paper_body):
        ankle, p = traj.evaluate(np.array([t]))
        assert ankle[0, 0, 0] == pytest.approx(x, abs=1e-9)
        assert ankle[0, 1, 0] == pytest.approx(y, abs=1e-9)
        if pitch is not None:
            assert p[0, 0] == pytest.approx(pitch, abs=1e-9)
    ankle, _ = traj.evaluate(np.array([paper_gait.apex_time]))
    assert ankle[1, 1, 0] == pytest.approx(0.0, abs=1e-9)  # the apex is a maximum


def one_sided(f, t, eps=1e-10):
    return f(np.array([t - eps])), f(np.array([t + eps]))


@pytest.mark.parametrize("leg", ["r", "l"])
def test_ankle_continuity_at_every_phase_boundary(paper_gait, paper_body, leg):
    """Left and right limits agree in world coordinates at every phase boundary of both feet
    (including the step from one stride to the next)."""
    g = paper_gait
    path = ankle_trajectory(g, paper_body)
    shift = 0.0 if leg == "r" else g.cycle_time  # the left foot's period starts a step later
    phases = [g.double_support_time, g.apex_time, g.cycle_time, g.cycle_time + g.double_support_time,
              2 * g.cycle_time]
    for t in (shift + p for p in phases):
        (a0, p0, _), (a1, p1, _) = one_sided(lambda x: foot_motion(path, x, leg), t)
        for k, tol in ((0, 1e-9), (1, 1e-7), (2, 1e-6)):
            assert a0[k] == pytest.approx(a1[k], abs=tol), (t, k)
            assert p0[k] == pytest.approx(p1[k], abs=tol), (t, k)


def test_hip_eq4_and_eq5(paper_gait):
    g = paper_gait
    tc, td, ds = g.cycle_time, g.double_support_time, g.step_length
    hip = hip_trajectory(g, XED, XSD)
    ev = lambda t: hip.evaluate(np.atleast_1d(np.asarray(t, float)))[:, :, 0]  # noqa: E731
    assert ev(0)[0, 0] == pytest.approx(XED, abs=1e-9)
    assert ev(td)[0, 0] == pytest.approx(ds - XSD, abs=1e-9)
    assert ev(tc - 1e-12)[0, 0] == pytest.approx(ds + XED, abs=1e-9)
    start, end = hip.x_step.evaluate(np.array([0.0, tc]), 1), hip.x_step.evaluate(np.array([0.0, tc]), 2)
    assert start[0] == pytest.approx(start[1], abs=1e-9)  # Eq 4: periodic velocity
    assert end[0] == pytest.approx(end[1], abs=1e-9)  # and acceleration
    tf = 0.5 * (tc + td)
    assert ev(0.5 * td)[0, 1] == pytest.approx(g.hip_height_min, abs=1e-9)
    assert ev(tf)[0, 1] == pytest.approx(g.hip_height_max, abs=1e-9)
    assert ev(0.5 * td)[1, 1] == pytest.approx(0, abs=1e-9) and ev(tf)[1, 1] == pytest.approx(0, abs=1e-9)
    for t in (0.5 * td, tf, tc, td, tc + td, 2 * tc):
        a, b = one_sided(lambda x: hip.evaluate(x), t)
        assert a[:, :, 0] == pytest.approx(b[:, :, 0], abs=1e-6)


def test_sampled_pattern_has_no_jumps_in_acceleration(paper_gait, paper_body):
    """Numerical check on the sampled output: second differences change smoothly."""
    t = sample_times(paper_gait.cycle_time, 2.5, 1000.0)
    dt = t[1] - t[0]
    signals = [hip_trajectory(paper_gait, XED, XSD).evaluate(t)[0, i] for i in (0, 1)]
    for leg in ("r", "l"):
        ankle, pitch, _ = foot_motion(ankle_trajectory(paper_gait, paper_body), t, leg)
        signals += [ankle[0, 0], ankle[0, 1], pitch[0]]
    for s in signals:
        acc = np.diff(s, 2) / dt**2
        jerk_steps = np.abs(np.diff(acc))
        # a C2 signal's acceleration changes by about jerk*dt per sample; a jump would be O(acc)
        assert jerk_steps.max() < 0.02 * max(np.abs(acc).max(), 1e-9) + 1e-9


def test_roll_profile_is_flat_at_both_ends():
    for p in (3.0, 4.5, 8.0):
        v, dv, ddv = roll_profile(np.array([0.0, 1.0]), p)
        assert v == pytest.approx([0, 1]) and dv == pytest.approx([0, 0]) and ddv == pytest.approx([0, 0], abs=1e-12)
    # p = 3 is the minimum-jerk quintic
    s = np.linspace(0, 1, 11)
    assert roll_profile(s, 3.0)[0] == pytest.approx(10 * s**3 - 15 * s**4 + 6 * s**5, abs=1e-12)


def test_swing_ankle_moves_forward_only(paper_gait, paper_body):
    t = sample_times(paper_gait.cycle_time, 2.0, 1000.0)
    ankle, _, _ = foot_motion(ankle_trajectory(paper_gait, paper_body), t, "r")
    assert np.diff(ankle[0, 0]).min() > -1e-12


def test_solver_rejects_non_square_and_bad_timing(paper_gait):
    with pytest.raises(PatternError):
        solve_piecewise([0, 1], [3], [(0, 0.0, 0, 1.0)])
    import dataclasses
    bad = dataclasses.replace(paper_gait, apex_time=0.1)  # before toe-off
    with pytest.raises(PatternError):
        bad.check()
