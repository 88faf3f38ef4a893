"""The linearly implicit joint coupling (cosim/plant/coupling.py) on the stiff case that an
explicit coupling cannot integrate: a linear spring-damper actuator FMU on a single light link."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cosim.fmi.fmu import open_fmu
from cosim.fmi.instance import FmuInstance
from cosim.plant.coupling import LinearTorque, constrained_inverse, implicit_torque

ROOT = Path(__file__).resolve().parents[1]
LINK = ROOT / "tests" / "data" / "one_link.urdf"  # one revolute joint, 1e-4 kg m^2 about its axis
INERTIA, H = 1e-4, 1e-3


def reference(t):
    return 0.5 * np.sin(2 * np.pi * t / 2.0)  # slow: a 2 s period


def run_link(coupling: str, stiffness: float, damping: float, seconds: float = 2.0) -> np.ndarray:
    """The link driven by DCMotorJoint (a PD: tau = K_p (theta_ref - theta) - K_d omega) in lockstep
    with PyBullet at 1 ms, the torque held (explicit) or solved at the end of each step (implicit)."""
    import pybullet as pb

    c = pb.connect(pb.DIRECT)
    try:
        pb.setGravity(0, 0, 0, physicsClientId=c)
        pb.setTimeStep(H, physicsClientId=c)
        body = pb.loadURDF(str(LINK), useFixedBase=True, flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=c)
        pb.changeDynamics(body, 0, linearDamping=0, angularDamping=0, jointDamping=0, physicsClientId=c)
        pb.setJointMotorControl2(body, 0, pb.VELOCITY_CONTROL, force=0, physicsClientId=c)
        inst = FmuInstance(open_fmu(ROOT / "fmus" / "DCMotorJoint.fmu"), "pd", ["theta_ref", "theta", "omega"], ["tau"],
                           {"K_p": stiffness, "K_d": damping, "tau_max": 1e9})
        inst.reset()
        angles = []
        for k in range(int(round(seconds / H))):
            q, qd = pb.getJointState(body, 0, physicsClientId=c)[:2]
            angles.append(q)
            if not abs(q) < 1e3:
                break
            inst.input_values[:] = [reference(k * H), q, qd]
            inst.set_inputs()
            tau = float(inst.outputs()[0])
            if coupling == "implicit":
                linear = LinearTorque(np.array([tau]), np.array([inst.derivative(0, 1)]),
                                      np.array([inst.derivative(0, 2)]), np.array([q]), np.array([qd]))
                mass = np.array(pb.calculateMassMatrix(body, [q], physicsClientId=c))
                bias = np.array(pb.calculateInverseDynamics(body, [q], [qd], [0.0], physicsClientId=c))
                tau = float(implicit_torque(linear, np.array([q]), np.array([qd]), constrained_inverse(mass, None),
                                            bias, np.array([0]), H)[0])
            inst.step(H, push_inputs=False)
            pb.setJointMotorControl2(body, 0, pb.TORQUE_CONTROL, force=tau, physicsClientId=c)
            pb.stepSimulation(physicsClientId=c)
        inst.close()
        return np.array(angles)
    finally:
        pb.disconnect(c)


def test_a_stiff_actuator_is_stable_implicitly_and_diverges_explicitly():
    stiffness, damping = 625.0, 0.35  # omega*h = 2.5 at the 1 ms step, damping ratio 0.7
    omega = np.sqrt(stiffness / INERTIA)
    assert omega * H >= 2 and damping / (2 * np.sqrt(stiffness * INERTIA)) >= 0.7
    t = np.arange(0, 2.0, H)
    exact = solve_ivp(lambda s, y: [y[1], (stiffness * (reference(s) - y[0]) - damping * y[1]) / INERTIA], (0, 2.0),
                      [0.0, 0.0], t_eval=t, rtol=1e-10, atol=1e-12, max_step=1e-4).y[0]
    implicit = run_link("implicit", stiffness, damping)
    assert len(implicit) == len(t)
    assert np.max(np.abs(implicit - exact)) < 0.01 * 0.5  # within 1 % of the reference's amplitude
    explicit = run_link("explicit", stiffness, damping)
    # the held torque overshoots every step: the angle flips from sample to sample (PyBullet's
    # joint-velocity cap keeps it bounded) and is nowhere near the solution
    assert len(explicit) < len(t) or np.max(np.abs(explicit - exact)) > 0.2 * 0.5
    assert np.max(np.abs(np.diff(explicit, 2))) > 50 * np.max(np.abs(np.diff(implicit, 2)))


def test_a_foot_on_the_floor_gives_its_joint_the_inertia_it_turns():
    """constrained_inverse: two bodies in a chain; pinning the outer one makes the joint between
    them move the inner one only (the predicted joint acceleration drops accordingly)."""
    m = np.diag([2.0, 0.01])                       # base and a light distal link
    free = constrained_inverse(m, None)
    pinned = constrained_inverse(m, np.array([[1.0, 1.0]]))  # the distal link's world position fixed
    assert free[1, 1] == pytest.approx(100.0)
    assert pinned[1, 1] == pytest.approx(1 / 0.01 - (1 / 0.01) ** 2 / (1 / 2.0 + 1 / 0.01))
    assert pinned[1, 1] < 0.01 * free[1, 1]


def test_an_fmu_without_directional_derivatives_is_probed_by_a_central_difference():
    exact = FmuInstance(open_fmu(ROOT / "fmus" / "DCMotorJoint.fmu"), "pd", ["theta_ref", "theta", "omega"], ["tau"],
                        {"K_p": 7.0, "K_d": 0.3})
    exact.input_values[:] = [0.1, 0.05, 0.2]
    exact.reset()
    probed = FmuInstance(exact.interface, "probe", ["theta_ref", "theta", "omega"], ["tau"], {"K_p": 7.0, "K_d": 0.3})
    probed.input_values[:] = [0.1, 0.05, 0.2]
    probed.reset()
    probed.__dict__["provides_derivatives"] = False  # as a foreign FMU without them would say
    for i, expected in ((1, -7.0), (2, -0.3)):
        assert exact.derivative(0, i) == pytest.approx(expected, rel=1e-12)
        assert probed.derivative(0, i) == pytest.approx(expected, rel=1e-6)
    assert list(probed.input_values) == [0.1, 0.05, 0.2]  # the probe puts the inputs back
    exact.close()
    probed.close()
