"""The PyBullet biped, the paper's contact model and the co-simulation master."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cosim.fmu import FmuError
from cosim.kinematics import segment_orientations, segment_positions
from cosim.master import Reference, build_actuators
from cosim.plant import contact
from cosim.plant.biped import JOINTS, BipedPlant, PlantSettings
from cosim.scenario import load
from cosim.simulate import cop_zmp_rms, real_motion, simulate_pattern
from cosim.study import pattern_of, setup

ROOT = Path(__file__).resolve().parents[1]
P = contact.ContactParameters()


# ---------------------------------------------------------------- the friction law alone (Eq 7-10)

def test_mixing_function_follows_eq10():
    z_max = contact.steady_state_friction(0.0, P) / P.sigma0
    z_ba = P.breakaway_fraction * z_max
    assert contact.mixing(np.array([0.5 * z_ba]), np.array([1.0]), P)[0] == 0.0   # stiction
    assert contact.mixing(np.array([1.01 * z_max]), np.array([1e-9]), P)[0] == 1.0  # sliding
    mid = contact.mixing(np.array([0.5 * (z_ba + z_max)]), np.array([1e-9]), P)[0]
    assert mid == pytest.approx(0.5)                                               # the sine ramp
    assert contact.mixing(np.array([z_max]), np.array([-1.0]), P)[0] == 0.0         # unloading


def test_steady_sliding_gives_the_stribeck_curve_of_eq9():
    N = np.array([10.0])
    for v in (0.002, 0.01, 0.05):
        z = np.zeros(1)
        for _ in range(2000):  # slide at constant v until the bristle settles
            z, zdot = contact.advance_bristles(z, np.array([v]), 1e-3, P)
        force = contact.friction_force(N, z, zdot, np.array([v]), P)[0]
        expected = -(N[0] * (P.mu_coulomb + (P.mu_static - P.mu_coulomb) * np.exp(-(v / P.stribeck_velocity) ** 2))
                     + P.sigma2 * v)
        assert force == pytest.approx(expected, rel=1e-4)  # alpha meets 1 flat: z creeps the last bit


def block_on_floor(push: float, seconds: float = 2.0, mass: float = 1.0):
    """A block pushed sideways by ``push`` newtons, held by Eq 7-10 friction; returns x(t), v(t)."""
    N = np.array([mass * 9.81])
    dt, x, v, z = 1e-4, 0.0, 0.0, np.zeros(1)
    xs, vs = [], []
    for _ in range(int(seconds / dt)):
        z, zdot = contact.advance_bristles(z, np.array([v]), dt, P, substeps=2)
        f = contact.friction_force(N, z, zdot, np.array([v]), P)[0]
        v += dt * (push + f) / mass
        x += dt * v
        xs.append(x)
        vs.append(v)
    return np.array(xs), np.array(vs)


def test_below_breakaway_the_block_sticks_without_drift():
    weight = 9.81
    breakaway = P.breakaway_fraction * P.mu_static * weight  # sigma0 z_ba N
    x, v = block_on_floor(0.9 * breakaway)
    # pre-sliding: a spring displacement of push / (sigma0 N), then no drift at all
    assert x[-1] == pytest.approx(0.9 * breakaway / (P.sigma0 * weight), rel=0.01)
    assert abs(x[-1] - x[len(x) // 2]) < 1e-9
    assert abs(v[-1]) < 1e-7


def test_above_static_friction_the_block_slides():
    weight = 9.81
    x, v = block_on_floor(1.2 * P.mu_static * weight, seconds=1.0)
    assert v[-1] > 0.5  # accelerating: the push beats mu_s N, and sliding friction is mu_c N
    accel = np.polyfit(np.arange(len(v))[-2000:] * 1e-4, v[-2000:], 1)[0]
    expected = 1.2 * P.mu_static * 9.81 - P.mu_coulomb * 9.81 - P.sigma2 * v[-1000]
    assert accel == pytest.approx(expected, rel=0.02)


def test_normal_force_of_eq11():
    depth = np.array([-1e-3, 0.0, 1e-3, 1e-3])
    rate = np.array([0.0, 0.0, 0.0, -1.0])
    assert list(contact.normal_force(depth, rate, 1e4, 50.0)) == [0.0, 0.0, 10.0, 0.0]  # never pulls


# ---------------------------------------------------------------- the biped

@pytest.fixture(scope="module")
def paper():
    s = setup(load(ROOT / "scenarios" / "paper.yaml"))
    return s, pattern_of(s, 0.025, 0.015)


def test_urdf_pose_matches_the_patterns_kinematics(paper, tmp_path):
    s, pattern = paper
    plant = BipedPlant(s.body, PlantSettings(), tmp_path / "biped.urdf")
    ref = Reference.from_pattern(pattern, 1e-3)
    k = 1234
    plant.reset(ref.q[k], np.zeros(6), ref.base[k], np.zeros(3))
    coms = plant.segment_coms()
    legs = segment_orientations(np.zeros(1), {j: ref.q[k:k + 1, i] for i, j in enumerate(JOINTS)})
    expected = segment_positions(s.body, ref.base[k:k + 1, :2].T, np.zeros(1), legs)
    for i, name in enumerate(("trunk", "thigh_r", "shank_r", "foot_r", "thigh_l", "shank_l", "foot_l")):
        np.testing.assert_allclose(coms[i], expected[name][:, 0], atol=1e-9)
    masses = [plant.pb.getDynamicsInfo(plant.robot, j)[0] for j in plant.segment_links]
    assert sum(masses) == pytest.approx(s.body.mass)
    assert (tmp_path / "biped.urdf").read_text().startswith("<?xml")
    plant.close()


@pytest.fixture(scope="module")
def ideal_walk(paper, tmp_path_factory):
    s, pattern = paper
    return simulate_pattern(s, pattern, mode="ideal", time_step=1e-3, output_every=5,
                            work=tmp_path_factory.mktemp("ideal"))


def test_ideal_tracking_walks_the_planned_distance(paper, ideal_walk):
    s, pattern = paper
    assert ideal_walk.result.status == "ok"
    planned = pattern.columns["hip_x"][-1] - pattern.columns["hip_x"][0]
    walked = ideal_walk.table["base_x"][-1] - ideal_walk.table["base_x"][0]
    assert walked == pytest.approx(planned, rel=0.05)
    assert np.max(np.abs(ideal_walk.table["trunk_pitch"])) < 0.1


def test_cop_agrees_with_the_kinematic_zmp_in_single_support(paper, ideal_walk):
    s, _ = paper
    motion = real_motion(s.body, ideal_walk.table)
    rms = cop_zmp_rms(ideal_walk.table, motion)
    assert rms < 0.1 * s.body.foot_length, rms


def short_run(s, pattern, tmp_path, entries=None, seconds=0.3, **kw):
    scenario = s.scenario
    if entries is not None:
        data = dict(scenario.data)
        data["actuators"] = entries
        scenario = type(scenario)(data=data, source=scenario.source)
        s = type(s)(scenario, s.body, s.human, s.gait)
    ref_steps = int(seconds / 1e-3)
    trimmed = type(pattern)(time=pattern.time[:ref_steps + 1],
                            columns={k: v[:ref_steps + 1] for k, v in pattern.columns.items()},
                            contact={k: v[:ref_steps + 1] for k, v in pattern.contact.items()})
    return simulate_pattern(s, trimmed, mode="fmu", time_step=1e-3, output_every=1, work=tmp_path,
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
    s, pattern = paper
    run = short_run(s, pattern, tmp_path, entries_with(s, **{j: {"fmu": "fmus/DCMotorJoint.fmu"} for j in JOINTS}),
                    seconds=0.05, communication_step=5e-3)
    tau = run.table["tau_hip_r"][1:]  # row k holds the torque applied over physics step k
    blocks = tau[: len(tau) // 5 * 5].reshape(-1, 5)
    assert np.all(blocks == blocks[:, :1]) and not np.all(blocks[:, 0] == blocks[0, 0])


def test_a_bad_mapping_fails_before_stepping(paper):
    s, _ = paper
    bad = entries_with(s, knee_l={"variables": {"theta_ref": "theta_demand", "theta": "theta", "omega": "omega", "tau": "tau"}})
    with pytest.raises(FmuError, match=r"SMAJointActuator\.fmu: has no variable 'theta_demand' "
                                       r"\(theta_ref of joint knee_l, actuators\.knee_l\.variables\.theta_ref\)"):
        build_actuators(bad)
    with pytest.raises(FmuError, match=r"no such FMU"):
        build_actuators(entries_with(s, hip_r={"fmu": "fmus/Missing.fmu"}))


def test_cli_bad_mapping_exits_2_and_writes_nothing(tmp_path):
    out = tmp_path / "out"
    run = subprocess.run([sys.executable, "-m", "cosim", "simulate", "scenarios/paper.yaml", "--out", str(out),
                          "--set", "actuators.knee_r.variables.tau=torque"], cwd=ROOT, capture_output=True, text=True)
    assert run.returncode == 2
    assert "SMAJointActuator.fmu: has no variable 'torque'" in run.stderr and len(run.stderr.strip().splitlines()) == 1
    assert not out.exists()


def test_a_fall_ends_the_run_cleanly(paper, tmp_path):
    s, pattern = paper
    limp = {"fmu": "fmus/DCMotorJoint.fmu", "parameters": {"K_p": 0.0, "K_d": 0.0}}
    run = short_run(s, pattern, tmp_path, entries_with(s, **{j: limp for j in JOINTS}), seconds=3.0)
    assert run.result.status.startswith("fallen") and 0 < run.result.time < 3.0
    assert run.table["fallen"][-1] == 1.0 and run.table["fallen"][0] == 0.0


def test_an_fmu_error_mid_run_stops_with_its_message(paper, tmp_path):
    s, pattern = paper
    run = short_run(s, pattern, tmp_path, entries_with(s, ankle_l={"parameters": {"d": 0.0}}), seconds=0.1)
    assert run.result.status.startswith("fmu error") and "state T is not finite" in run.result.status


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


def test_paper_contact_walks_a_step_and_its_cop_matches_the_zmp(paper, tmp_path):
    s, pattern = paper
    steps = int(3.0 / 1e-3)
    one_step = type(pattern)(time=pattern.time[:steps + 1], columns={k: v[:steps + 1] for k, v in pattern.columns.items()},
                             contact={k: v[:steps + 1] for k, v in pattern.contact.items()})
    data = dict(s.scenario.data)
    data["plant"] = dict(data["plant"], contact="paper")
    paper_s = type(s)(type(s.scenario)(data=data, source=s.scenario.source), s.body, s.human, s.gait)
    run = simulate_pattern(paper_s, one_step, mode="ideal", time_step=1e-3, output_every=5, work=tmp_path)
    assert run.result.status == "ok"
    motion = real_motion(s.body, run.table)
    assert cop_zmp_rms(run.table, motion) < 0.1 * s.body.foot_length
    # the stance foot holds: no slip beyond the bristles' pre-sliding
    stance = (motion["contact_l"] == 1) & (motion["contact_r"] == 0)
    assert np.ptp(run.table["foot_l_x"][stance]) < 2e-3


def test_cosim_simulate_writes_every_output(tmp_path):
    out = tmp_path / "sim"
    run = subprocess.run([sys.executable, "-m", "cosim", "simulate", "scenarios/paper.yaml", "--mode", "ideal",
                          "--set", "gait.cycles=1", "--set", "plant.gif_fps=5", "--out", str(out)],
                         cwd=ROOT, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    for name in ("trace.csv", "segments.csv", "summary.json", "trajectories.png", "zmp.png", "simulation.csv",
                 "torques.png", "joints.png", "segments.png", "zmp_simulated.png", "walk.gif", "biped.urdf"):
        assert (out / name).is_file(), name
    import json

    import pandas as pd

    sim = pd.read_csv(out / "simulation.csv")
    for column in ["zmp_cop_x", "fallen", "contact_r_fx", "contact_l_fy", "zmp_x", "margin"] + \
            [f"{j}_ref" for j in JOINTS] + list(JOINTS) + [f"tau_{j}" for j in JOINTS]:
        assert column in sim.columns, column
    summary = json.loads((out / "summary.json").read_text())["simulation"]
    assert summary["status"] == "ok" and set(summary["max_abs_torque_Nm"]) == set(JOINTS)
    assert summary["max_abs_torque_Nm"]["knee_r"] == pytest.approx(sim["tau_knee_r"].abs().max())


def test_dc_motor_actuators_in_lockstep_walk_the_planned_distance(tmp_path):
    from cosim.study import requested_pattern

    scenario = load(ROOT / "scenarios" / "paper_dc.yaml")
    s, pattern, _, _ = requested_pattern(scenario)
    run = simulate_pattern(s, pattern, mode="fmu", time_step=scenario["plant"]["time_step"], output_every=40,
                           work=tmp_path, warmup=0.0)
    assert run.result.status == "ok"
    planned = pattern.columns["hip_x"][-1] - pattern.columns["hip_x"][0]
    walked = run.table["base_x"][-1] - run.table["base_x"][0]
    assert walked == pytest.approx(planned, rel=0.05)
    # the FMUs' PD did the tracking: their torque output is what the joints received
    np.testing.assert_allclose(run.table["tau_knee_l"], run.table["knee_l.tau"], atol=1e-12)
