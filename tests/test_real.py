"""The fast path's real trajectories: joints through their actuators alone, and the real motion
they make."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cosim.actuation.sizing import eq17_response_time
from cosim.actuation.spec import actuator_specs
from cosim.model.body import JOINTS
from cosim.scenario import load

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper.yaml"
LAG = [f"actuators.{j}.fmu=fmus/FirstOrderLagJoint.fmu" for j in JOINTS]


def test_real_motion_of_the_planned_joints_is_the_plan():
    from cosim.model.real_motion import real_motion_from_joints
    from cosim.model.setup import pattern_of, setup

    s = setup(load(PAPER))
    pattern = pattern_of(s, 0.025, 0.01)
    motion = real_motion_from_joints(s.body, s.gait, pattern, {j: pattern.columns[j] for j in JOINTS})
    for column in ("hip_x", "hip_y", "zmp_x", "margin", "foot_r_x", "trunk_theta"):
        np.testing.assert_allclose(motion[column], pattern.columns[column], atol=1e-9)


def test_the_lag_models_real_trajectory_is_a_first_order_lag_of_the_reference():
    from scipy.integrate import solve_ivp

    from cosim.actuation.real import joint_trajectory

    t = np.linspace(0, 6, 6001)
    reference = 0.4 + 0.3 * np.sin(2 * np.pi * t / 3)
    spec = actuator_specs(load(PAPER, LAG)["actuators"])["knee_r"]
    d = 127e-6
    real = joint_trajectory(spec, {"d": d}, 1e-3, t, reference, np.zeros_like(t), step=0.005, warmup=0.0)
    tau = eq17_response_time(d)
    sol = solve_ivp(lambda s, y: [(np.interp(s, t, reference) - y[0]) / tau], (0, 6), [reference[0]], t_eval=t,
                    rtol=1e-9, atol=1e-12, max_step=0.005)
    # the FMU sees the reference sampled every 5 ms and held: agreement to that sampling
    assert np.max(np.abs(real - sol.y[0])) < 2e-3
    assert np.ptp(real) < 0.8 * np.ptp(reference)  # a 1.15 s lag on a 3 s cycle damps the swing
