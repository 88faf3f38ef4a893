"""The linearly implicit joint coupling (cosim/plant/coupling.py) on the stiff case that an
explicit coupling cannot integrate: a linear spring-damper actuator FMU on a single light link."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cosim.fmi.fmu import open_fmu
from cosim.fmi.instance import FmuInstance
from cosim.plant.coupling import LinearTorque, implicit_torque, joint_response
from helpers import PAPERS, dc_walk, share_above

ROOT = Path(__file__).resolve().parents[1]
LINK = ROOT / "tests" / "data" / "one_link.urdf"  # one revolute joint, 1e-4 kg m^2 about its axis
INERTIA, H = 1e-4, 1e-3


def constrained_inverse(mass_matrix: np.ndarray, contact_jacobian: np.ndarray | None) -> np.ndarray:
    """The reference for joint_response: C = M⁻¹ − M⁻¹Jᵀ(J M⁻¹ Jᵀ)⁺ J M⁻¹ written out with an
    inverse, (J M⁻¹ Jᵀ)⁺ by the same regularised solve (redundant rows of one sole)."""
    inverse = np.linalg.inv(mass_matrix)
    if contact_jacobian is None:
        return inverse
    mj = inverse @ contact_jacobian.T
    a = contact_jacobian @ mj
    a[np.diag_indices_from(a)] += 1e-9 * np.trace(a) / len(a)
    return inverse - mj @ np.linalg.solve(a, mj.T)


def reference(t):
    return 0.5 * np.sin(2 * np.pi * t / 2.0)  # slow: a 2 s period


def run_link(coupling: str, stiffness: float, damping: float, seconds: float = 2.0) -> np.ndarray:
    """The link driven by DCMotorJoint (a PD: tau = K_p (theta_ref - theta) - K_d omega) in lockstep
    with PyBullet at 1 ms, the torque held (explicit) or solved at the end of each step (implicit)."""
    inst = FmuInstance(open_fmu(ROOT / "fmus" / "DCMotorJoint.fmu"), "pd", ["theta_ref", "theta", "omega"], ["tau"],
                       {"K_p": stiffness, "K_d": damping, "tau_max": 1e9})
    return lockstep_link(inst, coupling, seconds)


def lockstep_link(inst: FmuInstance, coupling: str, seconds: float, ratio: int = 1, drift: bool = True) -> np.ndarray:
    """The link driven by a joint-interface FMU instance in lockstep with PyBullet at 1 ms, the FMU
    exchanging every ``ratio`` steps: its torque held (explicit) or linearised and solved at the
    end of each step (implicit; with ``drift``, the FMU's own torque drift over the communication
    step read after its step, as the master does).  The joint angle at every step."""
    import pybullet as pb

    c = pb.connect(pb.DIRECT)
    try:
        pb.setGravity(0, 0, 0, physicsClientId=c)
        pb.setTimeStep(H, physicsClientId=c)
        body = pb.loadURDF(str(LINK), useFixedBase=True, flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=c)
        pb.changeDynamics(body, 0, linearDamping=0, angularDamping=0, jointDamping=0, physicsClientId=c)
        pb.setJointMotorControl2(body, 0, pb.VELOCITY_CONTROL, force=0, physicsClientId=c)
        inst.reset()
        angles = []
        for k in range(int(round(seconds / H))):
            q, qd = pb.getJointState(body, 0, physicsClientId=c)[:2]
            angles.append(q)
            if not abs(q) < 1e3:
                break
            if k % ratio == 0:  # a communication point
                inst.input_values[:] = [reference(k * H), q, qd]
                inst.set_inputs()
                tau = float(inst.outputs()[0])
                if coupling == "implicit":
                    linear = LinearTorque(np.array([tau]), np.array([inst.derivative(0, 1)]),
                                          np.array([inst.derivative(0, 2)]), np.array([q]), np.array([qd]))
                inst.step(ratio * H, push_inputs=False)
                if coupling == "implicit" and drift:
                    linear = replace(linear, rate=np.array([(inst.output(0) - tau) / (ratio * H)]))
            if coupling == "implicit":
                mass = np.array(pb.calculateMassMatrix(body, [q], physicsClientId=c))
                bias = np.array(pb.calculateInverseDynamics(body, [q], [qd], [0.0], physicsClientId=c))
                m_aa, response = joint_response(mass, None, bias, np.array([0]))
                tau = float(implicit_torque(linear, np.array([q]), np.array([qd]), m_aa, response, H,
                                            elapsed=(k % ratio + 1) * H)[0])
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


def test_an_actuators_own_state_moves_its_torque_within_the_communication_step():
    """A first-order lag (FirstOrderLagJoint: the angle it holds lags the reference by Eq 17's 10 ms,
    held by a stiff PD) exchanging every 10 ms with the link stepped at 1 ms.  Over a communication
    step the lag's state moves its torque; the master reads that drift after the FMU's step and
    ramps it in.  Against solve_ivp of the same system (the reference the FMU sees, held over each
    communication step): with the drift the link stays within 1 % of the reference's amplitude,
    holding the torque's state part over the step it is three or more times as far off."""
    stiffness, damping, ratio = 625.0, 0.35, 10
    diameter = 1.1e-6  # Eq 17: tau = rho c_p d / (4 h_c) = 10 ms at the paper's wire constants
    lag = 6500.0 * 837.36 * diameter / (4 * 150.0)
    t = np.arange(0, 2.0, H)
    held = lambda s: reference(np.floor(s / (ratio * H) + 1e-9) * ratio * H)
    exact = solve_ivp(lambda s, y: [y[1], (stiffness * (y[2] - y[0]) - damping * y[1]) / INERTIA,
                                    (held(s) - y[2]) / lag],
                      (0, 2.0), [0.0, 0.0, 0.0], t_eval=t, rtol=1e-10, atol=1e-12, max_step=1e-4).y[0]
    errors = {}
    for drift in (True, False):
        inst = FmuInstance(open_fmu(ROOT / "fmus" / "FirstOrderLagJoint.fmu"), "lag", ["theta_ref", "theta", "omega"],
                           ["tau"], {"K_p": stiffness, "K_d": damping, "d": diameter, "cs_max_step": 1e-4})
        angles = lockstep_link(inst, "implicit", 2.0, ratio=ratio, drift=drift)
        assert len(angles) == len(t)
        errors[drift] = np.max(np.abs(angles - exact))
    assert errors[True] < 0.01 * 0.5
    assert errors[False] > 3 * errors[True]


@pytest.mark.parametrize("contact", ["pybullet", "paper"])
def test_the_contact_jacobian_moves_the_contact_points(contact, paper, tmp_path):
    """The plant's contact Jacobian (the implicit coupling's prediction holds these points still):
    J·q̇ is each contact point's velocity as PyBullet's own link state gives it (v_CoM + ω × r),
    for random joint rates with the robot standing on the floor.  PyBullet's calculateJacobian
    takes its point from the URDF link frame's origin: from the CoM, as its documentation reads,
    the rows belonged to points 16 mm away, and this test failed by 0.07 m/s."""
    from dataclasses import replace as with_

    from cosim.master.reference import Reference
    from cosim.master.runs import plant_settings
    from cosim.plant.biped import BipedPlant

    s, pattern = paper
    reference = Reference.from_pattern(pattern, 2.5e-4)
    plant = BipedPlant(s.body, with_(plant_settings(s.scenario), contact=contact), tmp_path / "biped.urdf")
    try:
        plant.reset(reference.q[0], 0 * reference.qd[0], reference.base[0], 0 * reference.base_rate[0])
        for _ in range(40):  # settle onto the floor
            plant.step(position=reference.q[0])
        pb, c = plant.pb, plant.client
        rng = np.random.default_rng(7)
        plant.observe()
        q, _ = plant._every_dof()
        rates = rng.normal(0.0, 2.0, len(q))
        for j, rate in enumerate(rates):
            pb.resetJointState(plant.robot, j, float(q[j]), float(rate), physicsClientId=c)
        plant.observe()
        q, qd = plant._every_dof()
        jacobian = plant._contact_jacobian(q, qd)
        if contact == "paper":
            points = [(link, w) for i, link in enumerate(plant.foot_links) for w in plant._foot_points(i)[0] if w[2] <= 0]
        else:
            points = [(p[3], p[5]) for p in pb.getContactPoints(plant.robot, plant.floor, physicsClientId=c)
                      if p[3] in plant.foot_links]
        assert jacobian is not None and len(jacobian) == 2 * len(points) >= 4
        expected = []
        for link, world in points:
            state = pb.getLinkState(plant.robot, link, computeLinkVelocity=1, computeForwardKinematics=1,
                                    physicsClientId=c)
            velocity = np.array(state[6]) + np.cross(state[7], np.asarray(world) - np.array(state[0]))
            expected += [velocity[0], velocity[2]]
        np.testing.assert_allclose(jacobian @ qd, expected, atol=1e-6)
        assert np.abs(expected).max() > 0.05  # the rates did move the points
    finally:
        plant.close()


def test_a_foot_on_the_floor_gives_its_joint_the_inertia_it_turns():
    """joint_response: two bodies in a chain; pinning the outer one makes the joint between
    them move the inner one only (the predicted joint acceleration drops accordingly)."""
    m = np.diag([2.0, 0.01])                       # base and a light distal link
    joint, no_bias = np.array([1]), np.zeros(2)
    free = joint_response(m, None, no_bias, joint)[0][0, 0]
    pinned = joint_response(m, np.array([[1.0, 1.0]]), no_bias, joint)[0][0, 0]  # the distal link's world position fixed
    assert free == pytest.approx(100.0)
    assert pinned == pytest.approx(1 / 0.01 - (1 / 0.01) ** 2 / (1 / 2.0 + 1 / 0.01))
    assert pinned < 0.01 * free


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


@pytest.mark.parametrize("path", ["DCMotorJoint.fmu", "fmi3/DCMotorJoint.fmu"])
def test_the_master_takes_the_fmus_own_derivatives_in_fmi2_and_fmi3(path):
    # FMI 3.0 spells the capability providesDirectionalDerivatives, which FMPy 0.3.32 does not read
    # (it reports False): the master reads the XML itself, and gets the exact -K_p, -K_d (a central
    # difference, the fallback, carries its rounding)
    interface = open_fmu(ROOT / "fmus" / path)
    assert interface.derivatives == {"cs", "me"}
    inst = FmuInstance(interface, "pd", ["theta_ref", "theta", "omega"], ["tau"], {"K_p": 7.0, "K_d": 0.3})
    inst.input_values[:] = [0.1, 0.05, 0.2]
    inst.reset()
    assert inst.provides_derivatives
    assert (inst.derivative(0, 1), inst.derivative(0, 2)) == (-7.0, -0.3)
    inst.close()


def test_the_fmus_jacobian_follows_its_inputs():
    # our FMUs evaluate the Jacobians once per state and inputs and serve every derivative call from
    # them (two per joint and point): a change of the inputs must give the derivatives there, e.g. a
    # DC motor's stiffness K_p unsaturated, 0 in its torque limit
    inst = FmuInstance(open_fmu(ROOT / "fmus" / "DCMotorJoint.fmu"), "pd", ["theta_ref", "theta", "omega"], ["tau"],
                       {"K_p": 7.0, "K_d": 0.3, "tau_max": 1.0})
    inst.reset()
    seen = []
    for theta in (0.0, -1.0, 0.0):  # 7 N.m of demand saturates at 1 N.m
        inst.input_values[:] = [0.0, theta, 0.0]
        inst.set_inputs()
        seen.append((inst.derivative(0, 1), inst.derivative(0, 2)))
    inst.close()
    assert seen == [(-7.0, -0.3), (0.0, 0.0), (-7.0, -0.3)]


def test_joint_response_is_the_constrained_inverse_restricted_to_the_joints():
    """joint_response's two solves against the written-out definition (an inverse, then the
    projection), on a random SPD mass matrix and redundant contact rows (two points of one sole),
    with and without contact."""
    rng = np.random.default_rng(7)
    a = rng.normal(size=(9, 9))
    mass = a @ a.T + 9 * np.eye(9)
    bias = rng.normal(size=9)
    actuated = np.array([3, 4, 5, 6, 7, 8])
    row = rng.normal(size=9)
    for jacobian in (None, np.vstack([row, 2 * row, rng.normal(size=(2, 9))])):
        reference = constrained_inverse(mass, jacobian)
        m_aa, drift = joint_response(mass, jacobian, bias, actuated)
        np.testing.assert_allclose(m_aa, reference[np.ix_(actuated, actuated)], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(drift, (reference @ bias)[actuated], rtol=1e-9, atol=1e-12)


def test_at_the_dc_walks_step_the_two_couplings_give_the_same_walk(tmp_path):
    """scenarios/paper_dc.yaml holds its torques (explicit) at 0.25 ms, where that is stable; the
    implicit coupling, the default, must give the same walk there: the scenario's choice of the
    cheaper coupling (2.5 times faster, benchmarks/compare.py) must not change what it computes.
    Over the first second, every joint within 2 % of its range (the coupling's tolerance)."""
    from cosim.model.body import JOINTS

    traces = {}
    for coupling in ("explicit", "implicit"):
        run, _ = dc_walk(tmp_path, 1.0, coupling=coupling)
        assert run.result.completed, run.result.describe()
        traces[coupling] = run.table
    for j in JOINTS:
        explicit, implicit = traces["explicit"][j], traces["implicit"][j]
        assert np.max(np.abs(explicit - implicit)) <= 0.02 * np.ptp(implicit), j


def test_paper_dcs_damping_gains_damp_each_joints_swing_mode_at_0_7():
    """paper_dc.yaml's K_d are chosen for damping, not for the explicit coupling's stability:
    2·0.7·√(K_p·I) with I the inertia about the joint of the segments it swings, from Winter's
    segments (the parallel axis theorem, written out here), to the two digits the scenario gives."""
    from cosim.model.body import body_model
    from cosim.scenario import load

    scenario = load(ROOT / "scenarios" / "paper_dc.yaml")
    body = body_model(scenario["robot"]["height"], scenario["robot"]["mass"])
    thigh, shank, foot = (body.segments[f"{n}_r"] for n in ("thigh", "shank", "foot"))
    # standing straight: the thigh hangs from the hip, the shank from the knee; the foot's CoM
    # lies ahead of and below the ankle (halfway along the sole, half the ankle's height up)
    ahead, below = 0.5 * body.foot_length - body.heel_to_ankle, 0.5 * body.ankle_height
    foot_com = np.hypot(ahead, below)
    segment = lambda s, r: s.mass * (s.radius_of_gyration ** 2 + r ** 2)  # noqa: E731
    ankle = segment(foot, foot_com)
    knee = segment(shank, shank.com_from_proximal * shank.length) + segment(foot, np.hypot(
        ahead, body.shank_length + below))
    hip = (segment(thigh, thigh.com_from_proximal * thigh.length)
           + segment(shank, body.thigh_length + shank.com_from_proximal * shank.length)
           + segment(foot, np.hypot(ahead, body.thigh_length + body.shank_length + below)))
    for joint, inertia in (("hip", hip), ("knee", knee), ("ankle", ankle)):
        for leg in "rl":
            p = scenario["actuators"][f"{joint}_{leg}"]["parameters"]
            assert p["K_d"] == pytest.approx(2 * 0.7 * np.sqrt(p["K_p"] * inertia), abs=0.006), joint


def test_the_dc_walk_exchanges_every_millisecond_with_the_implicit_coupling(tmp_path):
    """The stiff-gain case: the DC motors (K_p 50 N·m/rad, K_d chosen for damping: each
    joint's swing mode at a damping ratio of 0.7, paper_dc.yaml) exchange with the master every
    1 ms while PyBullet steps at 0.25 ms (its contact needs that step, whatever the coupling).
    Implicit: the robot walks the whole pattern (helpers.DC_WALK, from rest), every joint within 2 %
    of its range in the pattern of the walk that exchanges at every physics step, with no
    oscillation (under 1 % of each joint's variance above 10 Hz).  Explicit, the torque held over
    the same 1 ms: the foot's 1e-5 kg·m² under K_p 50 is past the held torque's stability limit,
    and released at the paper's mid-stride rates (up to 1.2 rad/s) the robot falls within the first
    second, where the implicit coupling walks it.  (From rest the held torque's growth is not
    excited within the walk: measured, it walks DC_WALK's 9.6 s.)"""
    from cosim.model.body import JOINTS

    walk, pattern = dc_walk(tmp_path, None, communication_step=0.001, coupling="implicit")
    assert walk.result.completed, walk.result.describe()
    fine, _ = dc_walk(tmp_path, 2.0, communication_step=0.00025, coupling="implicit")
    assert fine.result.completed, fine.result.describe()
    for coupling in ("implicit", "explicit"):
        run, _ = dc_walk(tmp_path, 1.0, gait=PAPERS, communication_step=0.001, coupling=coupling)
        if coupling == "implicit":
            assert run.result.completed, run.result.describe()
        else:
            assert run.result.fallen and run.result.time < 1.0, run.result.describe()
    first = walk.table["time"] <= 2.0 + 1e-9
    base = walk.table["base_x"]
    assert base[-1] - base[0] > 0.9 * (pattern.columns["hip_x"][-1] - pattern.columns["hip_x"][0])
    for j in JOINTS:
        joint_range = np.ptp(pattern.columns[j])
        assert np.max(np.abs(walk.table[j][first] - fine.table[j])) <= 0.02 * joint_range, j
        assert share_above(walk.table["time"], walk.table[j]) < 0.01, j


@pytest.mark.parametrize("points", [0, 2, 4, 16])
def test_the_compiled_step_at_a_point_is_numpys(points, monkeypatch):
    """ImplicitStep.at_point in C (_coupling.c, LAPACK's dgesv from SciPy) against joint_response
    and prepare in numpy (COSIM_NO_BATCH=1), on a biped-sized mass matrix with 0 to 16 contact rows
    (8 sole points of the paper's contact on two feet), with and without a drift."""
    from cosim.plant import coupling
    from cosim.plant.coupling import ImplicitStep

    if coupling._coupling is None:
        pytest.skip("the optional extension was not built")
    rng = np.random.default_rng(points)
    n, h, actuated = 9, 2.5e-4, np.arange(3, 9)
    a = rng.normal(size=(n, n))
    mass = a @ a.T + 0.1 * np.eye(n)
    jacobian = rng.normal(size=(points, n)) if points else None
    bias = rng.normal(size=n)
    for rate in (None, rng.normal(0, 50, 6)):
        linear = LinearTorque(rng.normal(size=6), -rng.uniform(1, 50, 6), -rng.uniform(0, 1, 6), rng.normal(size=6),
                              rng.normal(size=6), rate=rate)
        monkeypatch.delenv("COSIM_NO_BATCH", raising=False)
        assert coupling._dgesv() is not None
        compiled = ImplicitStep.at_point(mass, jacobian, bias, actuated, linear, h)
        monkeypatch.setenv("COSIM_NO_BATCH", "1")
        assert coupling._dgesv() is None
        plain = ImplicitStep.at_point(mass, jacobian, bias, actuated, linear, h)
        for field in ("offset", "by_time", "by_theta", "by_omega"):
            want = getattr(plain, field)
            np.testing.assert_allclose(getattr(compiled, field), want, rtol=0, atol=1e-10 * max(1.0, np.abs(want).max()))
        assert np.abs(plain.by_theta).max() > 0 and (rate is None) == (np.abs(plain.by_time).max() == 0)
        # each physics step's torque: one C call over the packed step against numpy's products
        assert compiled.packed is not None and plain.packed is None
        for k in range(1, 5):
            theta, omega = rng.normal(size=6), rng.normal(size=6)
            want = plain.torque(theta, omega, k * h)
            np.testing.assert_allclose(compiled.torque(theta, omega, k * h), want, rtol=0,
                                       atol=1e-10 * max(1.0, np.abs(want).max()))
    with pytest.raises(ValueError, match="mass is wrong"):
        monkeypatch.delenv("COSIM_NO_BATCH", raising=False)
        ImplicitStep.at_point(np.eye(8), jacobian, np.ones(n), actuated, linear, h)
    with pytest.raises(ValueError, match="actuated"):  # an index past the degrees of freedom writes nowhere
        ImplicitStep.at_point(mass, jacobian, np.ones(n), np.arange(4, 10), linear, h)
    with pytest.raises(ValueError, match="do not fit k = 5"):  # the step's torque refuses a wrong size
        coupling._coupling.torque(compiled.packed, np.zeros(5), np.zeros(5), 0.0, np.zeros(5))


def test_the_prepared_step_gives_implicit_torque():
    """ImplicitStep (prepared once per communication point, the plant's) against implicit_torque
    (the definition) on random stiffnesses, dampings, a random SPD response and states."""
    from cosim.plant.coupling import ImplicitStep

    rng = np.random.default_rng(3)
    n, h = 6, 2.5e-4
    a = rng.normal(size=(n, n))
    m_aa = a @ a.T + n * np.eye(n)
    linear = LinearTorque(rng.normal(size=n), -rng.uniform(1, 50, n), -rng.uniform(0, 1, n), rng.normal(size=n),
                          rng.normal(size=n), rate=rng.normal(0, 100, n))
    drift = rng.normal(size=n)
    step = ImplicitStep.prepare(linear, m_aa, drift, h)
    for k in range(1, 6):
        theta, omega = rng.normal(size=n), rng.normal(size=n)
        np.testing.assert_allclose(step.torque(theta, omega, k * h),
                                   implicit_torque(linear, theta, omega, m_aa, drift, h, elapsed=k * h),
                                   rtol=1e-10, atol=1e-12)
    # no drift given is none: the torque of a stateless actuator, the same at every step
    held = LinearTorque(linear.tau0, linear.stiffness, linear.damping, linear.theta0, linear.omega0)
    still = replace(held, rate=np.zeros(n))
    np.testing.assert_allclose(ImplicitStep.prepare(held, m_aa, drift, h).torque(theta, omega, 3 * h),
                               implicit_torque(still, theta, omega, m_aa, drift, h, elapsed=h), rtol=1e-12)
