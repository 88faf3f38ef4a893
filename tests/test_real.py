"""The fast path's real joint trajectories: each joint through its actuator alone (the real motion
they make is tested in test_real_motion.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cosim.actuation.real import joint_trajectory
from cosim.actuation.sizing import eq17_response_time
from cosim.actuation.spec import actuator_specs
from cosim.model.body import JOINTS
from cosim.scenario import load

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper.yaml"
LAG = [f"actuators.{j}.fmu=fmus/FirstOrderLagJoint.fmu" for j in JOINTS]


def test_the_lags_standalone_idealisation_is_a_first_order_lag_of_the_reference():
    """FirstOrderLagStandalone, the paper's idealisation (a joint that is exactly the lagged
    reference), named as the joint's standalone_fmu."""
    from scipy.integrate import solve_ivp

    from cosim.actuation.real import joint_trajectory

    t = np.linspace(0, 6, 6001)
    reference = 0.4 + 0.3 * np.sin(2 * np.pi * t / 3)
    spec = actuator_specs(load(PAPER, LAG + ["actuators.knee_r.standalone_fmu=fmus/FirstOrderLagStandalone.fmu"])
                          ["actuators"])["knee_r"]
    assert spec.standalone is not None and spec.standalone.model_name.endswith("FirstOrderLagStandalone")
    d = 127e-6
    real = joint_trajectory(spec, {"d": d}, 1e-3, t, reference, np.zeros_like(t), step=0.005, warmup=0.0)
    tau = eq17_response_time(d)
    sol = solve_ivp(lambda s, y: [(np.interp(s, t, reference) - y[0]) / tau], (0, 6), [reference[0]], t_eval=t,
                    rtol=1e-9, atol=1e-12, max_step=0.005)
    # the FMU sees the reference sampled every 5 ms and held: agreement to that sampling
    assert np.max(np.abs(real - sol.y[0])) < 2e-3
    assert np.ptp(real) < 0.8 * np.ptp(reference)  # a 1.15 s lag on a 3 s cycle damps the swing


@pytest.mark.parametrize("fmu", ["FirstOrderLagJoint", "TransportDelayJoint"])
def test_the_fast_path_runs_the_lag_and_the_delay_as_the_plant_does_giving_under_load(fmu):
    """The lag and the delay have no standalone sibling: the fast path runs the joint FMU the plant
    runs, held in the start pose first (the lag's state starts in the pose, the delay's buffer holds
    it), whose position loop gives under a steady load by tau / K_p (analytic: K_p (theta_lag -
    theta) = tau at rest), and follows the pose exactly with none."""
    kp = 50.0
    spec = actuator_specs(load(PAPER, [f"actuators.{j}.fmu=fmus/{fmu}.fmu" for j in JOINTS]
                               + [f"actuators.knee_r.parameters.K_p={kp}"])["actuators"])["knee_r"]
    assert spec.standalone is None
    t = np.linspace(0, 8, 8001)
    reference = np.full_like(t, 0.6)
    free = joint_trajectory(spec, {"d": 127e-6}, 0.02, t, reference, np.zeros_like(t), step=0.005, warmup=2.0)
    loaded = joint_trajectory(spec, {"d": 127e-6}, 0.02, t, reference, np.full_like(t, 0.5), step=0.005, warmup=2.0)
    # warmed in the pose for five of Eq 17's 1.15 s (longer than the 2 s warm-up), as the plant's
    # fixture: the lag starts within e^-5 of the pose, not from its own start value (0: 0.6 rad off);
    # the joint, released onto that residue with only the loop's K_d (the plant's joints have no
    # damping of their own), overshoots it by at most as much again
    assert np.max(np.abs(free - 0.6)) <= 2 * 0.6 * np.exp(-5) * 1.01
    if fmu == "FirstOrderLagJoint":  # the lag's residue rings (no damping beyond K_d's); the delay's buffer has none
        assert np.max(np.abs(free - 0.6)) > 0.6 * np.exp(-5)
    assert loaded[-1] == pytest.approx(0.6 - 0.5 / kp, abs=1e-5)  # 0.59 rad: the loop gives 10 mrad


def test_a_stiff_joint_interface_fmu_on_its_one_joint_load_follows_eq12():
    """The fast path couples DCMotorJoint (a PD, tau = K_p (ref - theta) - K_d omega) to Eq 12's
    load implicitly: at a 5 ms communication step with K_p far too stiff for an explicit coupling
    (omega h = 5 on the 1e-4 kg m^2 joint), the angle follows solve_ivp of the same equation."""
    from scipy.integrate import solve_ivp

    from cosim.actuation.load import JOINT_DAMPING

    kp, kd, inertia = 100.0, 0.05, 1e-4
    spec = actuator_specs(load(PAPER, [f"actuators.{j}.fmu=fmus/DCMotorJoint.fmu" for j in JOINTS]
                               + ["actuators.knee_r.parameters.K_p=100", "actuators.knee_r.parameters.K_d=0.05",
                                  "actuators.knee_r.parameters.tau_max=1000"])["actuators"])["knee_r"]
    t = np.linspace(0, 6, 6001)
    reference = 0.4 + 0.3 * np.sin(2 * np.pi * t / 3)
    tau_load = 0.2 * np.ones_like(t)
    real = joint_trajectory(spec, {}, inertia, t, reference, tau_load, step=0.005, warmup=0.0)
    c_r = JOINT_DAMPING  # the plant's joint damping: the PD's K_d is the FMU's own
    sol = solve_ivp(lambda s, y: [y[1], (kp * (np.interp(s, t, reference) - y[0]) - kd * y[1] - c_r * y[1] - 0.2) / inertia],
                    (0, 6), [reference[0], 0.0], t_eval=t, rtol=1e-9, atol=1e-12, max_step=1e-3)
    assert np.all(np.isfinite(real))
    # the FMU sees the reference every 5 ms, held: agreement to that sampling (0.3 rad amplitude)
    assert np.max(np.abs(real[t > 0.5] - sol.y[0][t > 0.5])) < 0.01


def test_a_coupled_joint_is_damped_by_its_fmu_alone_as_the_plants_joint_is():
    """The plant's joints have no damping of their own (the URDF's, ``JOINT_DAMPING``): a DC joint
    holding a stance's inertia (0.03 kg m^2, the body about an ankle) with the swing-mode K_d of
    ``paper_dc.yaml`` (0.04) sways at the damping ratio K_d / (2 sqrt(K_p I)) = 0.016 alone.  On a
    step of load the fast path's joint overshoots its new rest -tau/K_p as that analytic damped
    oscillator does (a peak of 1.95 times the step), within the 1 ms implicit substeps' own damping
    (omega h / 2 = 0.02 more); a c_r of Eq 12 at ZETA = 0.7 there (43 times K_d) would leave an overshoot of 5 %."""
    from scipy.integrate import solve_ivp

    from cosim.actuation.load import JOINT_DAMPING, ZETA, eq12_damping

    kp, kd, inertia, step_load = 50.0, 0.04, 0.03, 0.2
    spec = actuator_specs(load(PAPER, [f"actuators.{j}.fmu=fmus/DCMotorJoint.fmu" for j in JOINTS]
                               + [f"actuators.ankle_r.parameters.K_p={kp}", f"actuators.ankle_r.parameters.K_d={kd}",
                                  "actuators.ankle_r.parameters.tau_max=1000"])["actuators"])["ankle_r"]
    t = np.linspace(0, 2, 2001)
    tau_load = np.where(t >= 1.0, step_load, 0.0)
    real = joint_trajectory(spec, {}, inertia, t, np.zeros_like(t), tau_load, step=0.005, warmup=0.0)
    rest = -step_load / kp
    zeta = (kd + JOINT_DAMPING) / (2 * np.sqrt(kp * inertia))
    peak = 1 + np.exp(-np.pi * zeta / np.sqrt(1 - zeta**2))  # the analytic first peak, per the step
    assert peak == pytest.approx(1.95, abs=0.005)
    assert np.max(np.abs(real[t < 0.9])) < 1e-12  # no load, no motion (the spline of the angle rings just before the step)
    assert 0.95 * peak < real.min() / rest <= peak
    sol = solve_ivp(lambda s, y: [y[1], (-kp * y[0] - kd * y[1] - (step_load if s >= 1.0 else 0.0)) / inertia],
                    (0, 2), [0.0, 0.0], t_eval=t, rtol=1e-10, atol=1e-13, max_step=1e-3)
    first = (t >= 1.0) & (t < 1.3)  # the first two swings (the mode's period is 0.15 s): within a fifth
    assert np.max(np.abs(real[first] - sol.y[0][first])) < 0.2 * abs(rest)  # of the step (the substeps' damping, phase)
    damped = 1 + np.exp(-np.pi * ZETA / np.sqrt(1 - ZETA**2))  # what Eq 12's c_r at ZETA would give
    assert eq12_damping(kp, inertia) > 40 * kd and damped < 1.05


def test_the_sma_joints_warm_up_holds_the_starts_previews():
    """The fast path warms the SMA joint in its start pose with its previews at the start's values:
    a pattern that needs a different torque after t = 0 (within the preview time) leaves the joint
    where the same warm-up puts it, to the last bit; the walk itself then differs (it previews)."""
    spec = actuator_specs(load(PAPER)["actuators"])["knee_r"]
    sized = {"d": 127e-6, "n": 94, "l0": 0.30, "k_s": 0.3, "tau_s0": 0.66, "theta0": 0.63, "V_max": 17.0}
    t = np.linspace(0, 2, 2001)
    reference = 0.6 + 0.2 * np.sin(2 * np.pi * t / 2)
    load_ = 0.3 * np.ones_like(t)
    later = load_.copy()
    later[1:] = 0.6
    one = joint_trajectory(spec, sized, 0.02, t, reference, load_, step=0.005, warmup=3.0, planned=load_)
    two = joint_trajectory(spec, sized, 0.02, t, reference, load_, step=0.005, warmup=3.0, planned=later)
    assert one[0] == two[0]
    assert np.max(np.abs(one - two)) > 1e-3


def test_a_joint_interface_fmu_with_a_state_is_coupled_with_its_drift():
    """A foreign joint-interface FMU with a state of its own (FirstOrderLagJoint without its
    standalone sibling: a 20 ms lag held by a stiff PD) on Eq 12's load, exchanging every 5 ms:
    the fast path reads the torque's drift over each step after the FMU's step (coupling.py's τ̇)
    and follows solve_ivp of the same system (the reference held over each step, as the FMU sees
    it) within 0.5 mrad of a 0.3 rad swing (holding the lag's share of the torque over the step
    instead of reading its drift misses this by several times)."""

    from scipy.integrate import solve_ivp

    from cosim.actuation.load import JOINT_DAMPING

    kp, kd, inertia, d, step = 100.0, 0.05, 1e-4, 2.2e-6, 0.005
    lag = eq17_response_time(d)
    assert 0.019 < lag < 0.021
    spec = actuator_specs(load(PAPER, LAG + ["actuators.knee_r.parameters.K_p=100",
                                             "actuators.knee_r.parameters.K_d=0.05"])["actuators"])["knee_r"]
    assert spec.standalone is None  # the lag runs as any joint-interface FMU: the coupled load
    t = np.linspace(0, 3, 3001)
    reference = 0.4 + 0.3 * np.sin(2 * np.pi * t / 3)
    real = joint_trajectory(spec, {"d": d}, inertia, t, reference, 0.2 * np.ones_like(t), step=step, warmup=0.0)
    c_r = JOINT_DAMPING  # the plant's joint damping: the PD's K_d is the FMU's own
    held = lambda s: np.interp(np.floor(s / step + 1e-9) * step, t, reference)  # noqa: E731
    # the lag starts from its own start value, 0 (no warm-up)
    sol = solve_ivp(lambda s, y: [y[1], (kp * (y[2] - y[0]) - (kd + c_r) * y[1] - 0.2) / inertia, (held(s) - y[2]) / lag],
                    (0, 3), [reference[0], 0.0, 0.0], t_eval=t, rtol=1e-10, atol=1e-12, max_step=2e-4)
    after = t > 0.1  # past the start (the lag jumps from 0 to the reference's 0.4 rad: five lag times)
    assert np.max(np.abs(real[after] - sol.y[0][after])) < 5e-4
