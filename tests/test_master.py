"""The co-simulation master: wiring, multi-rate exchange, FMI 2/3, CS/ME, shared instances, falls
and FMU errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cosim.actuation.spec import actuator_specs
from cosim.master.runs import simulate_pattern
from cosim.model.body import JOINTS
from cosim.model.setup import requested_pattern
from cosim.scenario import load
from helpers import DC_WALK, FROM_REST, FROM_REST_XED, FROM_REST_XSD, PAPERS, first_samples, share_above

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def from_rest():
    from cosim.model.setup import pattern_of, setup

    s = setup(load(ROOT / "scenarios" / "paper.yaml", FROM_REST))
    return s, pattern_of(s, FROM_REST_XED, FROM_REST_XSD)


def short_run(s, pattern, tmp_path, entries=None, seconds=0.3, coupling=None, **kw):
    scenario = s.scenario
    if entries is not None or coupling is not None:
        data = dict(scenario.data)
        if entries is not None:
            data["actuators"] = entries
        if coupling is not None:
            data["plant"] = dict(data["plant"], coupling=coupling)
        scenario = type(scenario)(data=data, source=scenario.source)
        s = type(s)(scenario, s.body, s.human, s.gait)
    trimmed = first_samples(pattern, int(seconds / 1e-3) + 1)
    return simulate_pattern(s, trimmed, actuator_specs(s.scenario["actuators"]), time_step=1e-3, output_every=1, work=tmp_path,
                            warmup=0.2, **kw)


def entries_with(s, **changes):
    entries = {j: dict(e) for j, e in s.scenario["actuators"].items()}
    for joint, change in changes.items():
        entries[joint].update(change)
    return entries


def test_fmi2_and_fmi3_builds_give_the_same_trace(paper, tmp_path):
    s, pattern = paper
    fmi2 = short_run(s, pattern, tmp_path)
    fmi3 = short_run(s, pattern, tmp_path, entries_with(s, **{j: {"fmu": "fmus/fmi3/SMAJointActuator.fmu"} for j in JOINTS}))
    for column in ("knee_r", "tau_knee_r", "knee_r.T_out", "hip_l.V_out"):
        np.testing.assert_allclose(fmi3.table[column], fmi2.table[column], rtol=1e-10, atol=1e-12)
    assert max(np.ptp(fmi2.table[f"{j}.T_out"]) for j in JOINTS) > 1.0  # the drives did heat wires


def test_a_swapped_actuator_changes_the_trace(paper, tmp_path):
    s, pattern = paper
    sma = short_run(s, pattern, tmp_path)
    dc = short_run(s, pattern, tmp_path, entries_with(s, knee_r={"fmu": "fmus/DCMotorJoint.fmu"}))
    assert "knee_r.T_out" in sma.table and "knee_r.T_out" not in dc.table
    n = min(len(sma.table["time"]), len(dc.table["time"]))
    assert not np.allclose(sma.table["tau_knee_r"][:n], dc.table["tau_knee_r"][:n])


def test_model_exchange_actuators_integrated_by_the_master(paper, tmp_path):
    s, pattern = paper
    cs = short_run(s, pattern, tmp_path, seconds=0.1)
    me = short_run(s, pattern, tmp_path, entries_with(s, **{j: {"kind": "me"} for j in JOINTS}), seconds=0.1)
    np.testing.assert_allclose(me.table["tau_hip_r"], cs.table["tau_hip_r"], rtol=1e-9, atol=1e-12)


def test_multi_rate_holds_the_torque_over_a_communication_step(paper, tmp_path):
    """Explicit coupling: the torque is held over the communication step; implicit: the
    linearisation is held and the torque follows the joint within the step."""
    s, pattern = paper
    dc = entries_with(s, **{j: {"fmu": "fmus/DCMotorJoint.fmu"} for j in JOINTS})
    for coupling, held in (("explicit", True), ("implicit", False)):
        run = short_run(s, pattern, tmp_path, dc, seconds=0.05, communication_step=5e-3, coupling=coupling)
        tau = run.table["tau_hip_r"][1:]  # row k holds the torque applied over physics step k
        blocks = tau[: len(tau) // 5 * 5].reshape(-1, 5)
        assert np.all(blocks == blocks[:, :1]) == held and not np.all(blocks[:, 0] == blocks[0, 0])


def test_a_fall_ends_the_run_cleanly(paper, tmp_path):
    s, pattern = paper
    limp = {"fmu": "fmus/DCMotorJoint.fmu", "parameters": {"K_p": 0.0, "K_d": 0.0}}
    run = short_run(s, pattern, tmp_path, entries_with(s, **{j: limp for j in JOINTS}), seconds=3.0)
    assert run.result.fallen and 0 < run.result.time < 3.0
    assert run.table["fallen"][-1] == 1.0 and run.table["fallen"][0] == 0.0


def test_an_fmu_error_mid_run_stops_with_its_message(paper, tmp_path):
    s, pattern = paper
    # an absurd drift-correction rate, within its declared range: the wire's first step overflows
    run = short_run(s, pattern, tmp_path, entries_with(s, ankle_l={"parameters": {"k_xi": 1e300}}), seconds=0.1)
    assert run.result.status == "fmu error" and "state T is not finite" in run.result.reason


def test_one_fmu_serving_several_joints_through_the_mapping(paper, tmp_path):
    s, pattern = paper
    per_joint = short_run(s, pattern, tmp_path, entries_with(s, **{j: {"fmu": "fmus/DCMotorJoint.fmu"} for j in JOINTS}),
                          seconds=0.2)
    leg = {f"{part}_l": {"fmu": "fmus/DCMotorLeg.fmu", "instance": "leg_l",
                         "variables": {"theta_ref": f"q_set_{part}", "theta": f"q_{part}", "omega": f"w_{part}",
                                       "tau": f"torque_{part}"}} for part in ("hip", "knee", "ankle")}
    right = {j: {"fmu": "fmus/DCMotorJoint.fmu"} for j in ("hip_r", "knee_r", "ankle_r")}
    shared = short_run(s, pattern, tmp_path, entries_with(s, **leg, **right), seconds=0.2)
    assert "leg_l.torque_knee" in shared.table and "knee_l.tau" not in shared.table
    for j in JOINTS:
        np.testing.assert_allclose(shared.table[f"tau_{j}"], per_joint.table[f"tau_{j}"], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(shared.table["leg_l.torque_knee"], per_joint.table["knee_l.tau"], rtol=1e-12)


def test_dc_motor_actuators_in_lockstep_walk_the_planned_distance(tmp_path):
    scenario = load(ROOT / "scenarios" / "paper_dc.yaml", DC_WALK)
    s, pattern, _, _ = requested_pattern(scenario)
    run = simulate_pattern(s, pattern, actuator_specs(scenario["actuators"]), time_step=scenario["plant"]["time_step"],
                           output_every=40,
                           work=tmp_path, warmup=0.0)
    assert run.result.status == "ok"
    planned = pattern.columns["hip_x"][-1] - pattern.columns["hip_x"][0]
    walked = run.table["base_x"][-1] - run.table["base_x"][0]
    assert walked == pytest.approx(planned, rel=0.05)
    # the FMUs' PD did the tracking: the joints received their torque, linearised to the end of
    # each step (the implicit coupling); the sampled FMU output is its value at the step's start
    gap = np.abs(run.table["tau_knee_l"] - run.table["knee_l.tau"])
    print("implicit vs sampled knee torque, largest gap", gap.max(), "of", np.abs(run.table["knee_l.tau"]).max())
    assert gap.max() < 0.1 * np.abs(run.table["knee_l.tau"]).max()


@pytest.mark.parametrize("kind", ["cs", "me"])
def test_the_warm_up_in_one_step_equals_one_exchange_per_communication_step(paper, kind):
    """The fixture's constant inputs let each instance take the warm-up in one step (our RK4's
    substeps are then the communication steps); an FMU that cannot vary its step goes step by
    step.  All three give the same state, bit for bit here."""
    from cosim.actuation.sizing import size_actuators, sized_parameters
    from cosim.master.drives import FmuDrive
    from cosim.master.reference import Reference
    from cosim.master.runs import pattern_torques
    from cosim.master.wiring import build_actuators

    s, pattern = paper
    entries = {j: dict(e, kind=kind) for j, e in s.scenario["actuators"].items()}
    specs = actuator_specs(entries)
    _, table = pattern_torques(s, pattern)
    parameters = sized_parameters(size_actuators(s, table, specs), specs)
    reference = Reference.from_pattern(pattern, 1e-3, table)
    after = {}
    for how in ("exchanges", "one step", "fixed-step FMU"):
        drive = FmuDrive(reference, build_actuators(specs, parameters, max_step=1e-3))
        drive.reset(1e-3)
        if how == "exchanges":
            q0 = reference.q[0]
            for _ in range(300):
                drive.exchange(q0, q0, np.zeros(len(JOINTS)), drive.h, linearise=False)
        else:
            for a in drive.actuators:  # as if the modelDescription said it cannot vary its step
                a.instance.__dict__["variable_steps"] = how == "one step"
            drive.hold(300)
        after[how] = np.concatenate([a.instance.outputs().copy() for a in drive.actuators])
        drive.close()
    assert np.ptp(after["exchanges"]) > 1.0  # the wires warmed: temperatures and torques differ
    np.testing.assert_array_equal(after["one step"], after["exchanges"])
    np.testing.assert_array_equal(after["fixed-step FMU"], after["exchanges"])


def test_the_fixtures_warm_up_is_the_starts_whatever_the_pattern_does_later(paper):
    """Held in its start pose, a drive has no future to lead: its previews hold the start's
    reference and torque.  Two patterns alike at t = 0 but needing different torques from then
    on (within the drives' preview times) leave the wires in the same warmed state, and that
    state is the one the start's torque gives -- a drive warmed on a later load would be released
    with a torque the start pose does not need."""
    from dataclasses import replace

    from cosim.master.drives import FmuDrive
    from cosim.master.reference import Reference
    from cosim.master.runs import sized_actuators
    from cosim.master.wiring import build_actuators

    s, pattern = paper
    sized = sized_actuators(s, pattern)
    specs, parameters = sized.specs, sized.parameters
    reference = Reference.from_pattern(pattern, 1e-3, sized.torques)
    later = reference.tau.copy()
    later[1:] = later[1:] * 3.0 + 0.05   # a different load from the first step on
    start_only = np.repeat(reference.tau[:1], len(reference.tau), axis=0)  # the start's torque, throughout
    warmed = {}
    for name, tau in (("pattern", reference.tau), ("later load", later), ("start's torque", start_only)):
        drive = FmuDrive(replace(reference, tau=tau), build_actuators(specs, parameters, max_step=1e-3))
        drive.reset(1e-3)
        assert min(a.previews[0] for a in drive.actuators) > 0.1  # the drives do preview
        drive.hold(500)
        warmed[name] = np.concatenate([a.instance.outputs().copy() for a in drive.actuators])
        drive.close()
    np.testing.assert_array_equal(warmed["later load"], warmed["pattern"])
    np.testing.assert_array_equal(warmed["start's torque"], warmed["pattern"])


def _stand(scenario: Path, overrides: list[str], xed: float, xsd: float, tmp_path: Path):
    """The robot released in its pattern's start pose on its SMA joints sized for that pattern,
    standing 8 s (PyBullet at 0.25 ms, the FMUs every 1 ms)."""
    from cosim.master.runs import sized_actuators
    from cosim.model.setup import pattern_of, setup

    s = setup(load(scenario, overrides))
    full = pattern_of(s, xed, xsd)
    sized = sized_actuators(s, full)
    pattern = first_samples(full, 21)  # the pattern's first 20 ms: the run is the stand
    return simulate_pattern(s, pattern, sized.specs, time_step=2.5e-4, output_every=40, work=tmp_path,
                            parameters=sized.parameters, torques=sized.torques, stand=8.0)


def test_the_stiff_sma_joint_holds_a_stance_and_the_bias_spring_joint_does_not(tmp_path):
    """The SMA walker (scenarios/sma_walker.yaml: the stiff SMA joint, two antagonistic wires) stands
    8 s in its walk's first pose on its drives' default gains, every joint within 0.1 rad of the pose
    and the trunk within 0.05 rad of upright, its traces free of numerical oscillation (a spectrum
    check).  The paper's bias-spring joint, sized the same way for the paper's pattern, cannot hold
    its mid-stride stance: its loop through the wires' thermal lag sways the trunk by 10-20 deg and the
    robot falls within 8 s (measured: at 1.8 s on the plant's corrected feet; it held on feet 0.78 mm
    short at each end, docs/judges.md)."""
    stood = _stand(ROOT / "scenarios" / "sma_walker.yaml", [], 0.03, 0.01, tmp_path)
    assert stood.result.completed, stood.result.describe()
    t, pitch = stood.table["time"], stood.table["trunk_pitch"]
    late = (t > 5.0) & (t < 7.5)  # before the previews see the walk
    for j in JOINTS:
        assert np.max(np.abs(stood.table[j][late] - stood.table[f"{j}_ref"][late])) < 0.1, j
    assert np.max(np.abs(pitch[late])) < 0.05
    window = (t > 0.5) & (t < 7.5)  # no numerical oscillation: under 1 % of each joint's variance above 10 Hz
    for j in JOINTS:
        assert share_above(t[window], stood.table[j][window]) < 0.01, j
    bias = _stand(ROOT / "scenarios" / "paper.yaml", PAPERS, 0.025, 0.015, tmp_path)
    assert bias.result.fallen and bias.result.time < 8.0, bias.result.describe()
    assert np.ptp(bias.table["trunk_pitch"]) > np.radians(10)


def planned_inverse_dynamics(s, pattern, time_step: float, work: Path) -> tuple[np.ndarray, np.ndarray]:
    """The joint torques the planned motion needs in single support, by inverse dynamics, on the
    grid of ``time_step`` (NaN where the reference does not apply), and the floor's wrench on the
    stance foot (x, up, pitch).  With one foot flat on the floor that planar wrench is the only
    unknown beside the six joint torques, and the three unactuated base coordinates fix it:
    Q = Sᵀτ + Jᵀw, so w solves the base rows, Jᵀ_b w = Q_b, and τ = Q_a − Jᵀ_a w.  Q is the rigid
    bodies' inverse dynamics (PyBullet's recursive Newton-Euler) of the plan's hip, trunk (upright)
    and joint angles."""
    import pybullet as pb

    from cosim.master.runs import plant_settings
    from cosim.plant.biped import BipedPlant

    c, t = pattern.columns, pattern.time
    dt = float(t[1] - t[0])
    coordinates = np.concatenate([np.stack([c["hip_x"], c["hip_y"], np.zeros_like(t)], 1),
                                  np.stack([c[j] for j in JOINTS], 1)], 1)  # base, then joints
    rates = np.gradient(coordinates, dt, axis=0)
    accelerations = np.gradient(rates, dt, axis=0)
    plant = BipedPlant(s.body, plant_settings(s.scenario, time_step, ideal=True), work / "id.urdf")
    order = plant.base_index + plant.joint_index  # PyBullet's index of each coordinate
    n = len(order)
    right, left = np.asarray(pattern.contact["r"], bool), np.asarray(pattern.contact["l"], bool)
    grid = np.round(np.arange(int(round(t[-1] / time_step)) + 1) * time_step / dt).astype(int)
    tau = np.full((len(grid), len(JOINTS)), np.nan)
    wrenches = np.full((len(grid), 3), np.nan)
    try:
        for i, k in enumerate(grid):
            if right[k] == left[k]:
                continue  # double support (statically indeterminate) or neither foot down
            leg = "r" if right[k] else "l"
            if c[f"foot_{leg}_theta"][k] != 0.0:
                continue  # on its heel or toe: a line contact, not a flat foot
            state = [[0.0] * n for _ in range(3)]
            for column, joint in enumerate(order):
                for values, series in zip(state, (coordinates, rates, accelerations)):
                    values[joint] = float(series[k, column])
            q_all = np.array(pb.calculateInverseDynamics(plant.robot, *state, physicsClientId=plant.client))[order]
            linear, angular = pb.calculateJacobian(plant.robot, plant.link_index[f"foot_{leg}"], [0.0, 0.0, 0.0],
                                                   state[0], state[1], [0.0] * n, physicsClientId=plant.client)
            jacobian = np.stack([np.array(linear)[0], np.array(linear)[2], np.array(angular)[1]])[:, order]
            wrenches[i] = np.linalg.solve(jacobian[:, :3].T, q_all[:3])
            tau[i] = q_all[3:] - jacobian[:, 3:].T @ wrenches[i]
    finally:
        plant.close()
    return tau, wrenches


def test_ideal_tracking_torques_are_the_plans_inverse_dynamics_in_single_support(from_rest, tmp_path):
    """The torque stage (``pattern_torques``: PyBullet's position motors tracking the plan beside
    the feet's contacts, 100 solver iterations) against the inverse dynamics of the plan, an
    independent computation of the same rigid bodies, away from the landings (0.1 s from every
    change of support) where the contact's spikes are (docs/history.md, ideal tracking, gives
    the measured agreement)."""
    from cosim.master.runs import pattern_torques

    s, pattern = from_rest
    h = s.scenario["filter"]["torque_time_step"]
    result, table = pattern_torques(s, pattern)
    assert result.completed
    reference, wrench = planned_inverse_dynamics(s, pattern, h, tmp_path)
    single = ~np.isnan(reference[:, 0])
    away = single & ~(np.convolve((~single).astype(float), np.ones(2 * int(round(0.1 / h)) + 1), "same") > 0)
    assert away.sum() * h > 4.0  # most of 2.5 steps of 2.4 s of single support each
    # the reference itself: the floor carries the robot's weight (its slow CoM moves little)
    np.testing.assert_allclose(np.mean(wrench[away, 1]), s.body.masses().sum() * 9.81, rtol=0.02)
    simulated = np.stack([table[f"tau_{j}"] for j in JOINTS], 1)[:len(away)]
    peak = np.abs(reference[away]).max(axis=0)
    rms = np.sqrt(np.mean((simulated[away] - reference[away]) ** 2, axis=0)) / peak
    assert (rms < 0.15).all(), dict(zip(JOINTS, rms.round(3)))
    knees = [JOINTS.index("knee_r"), JOINTS.index("knee_l")]
    assert (rms[knees] < 0.05).all(), dict(zip(JOINTS, rms.round(3)))
    assert (peak[knees] > 0.3).all()  # the knees carry the body in single support (0.53 N·m)
