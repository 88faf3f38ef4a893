"""The PyBullet biped, the paper's contact model and the co-simulation master."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cosim.model.kinematics import segment_orientations, segment_positions
from cosim.master.reference import Reference
from cosim.master.runs import simulate_pattern
from cosim.plant import contact
from cosim.model.body import JOINTS
from cosim.plant.biped import BipedPlant, PlantSettings
from cosim.model.motion import cop_zmp_rms, trace_motion
from helpers import first_samples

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

def test_the_plants_joints_have_the_damping_the_fast_paths_loads_use(paper, tmp_path):
    """The fast path's one-joint load (Eq 12) damps a joint whose FMU damps it itself by
    ``JOINT_DAMPING``, the plant's own joint damping: PyBullet reports that on every actuated joint
    (from the URDF and changeDynamics alike), and none on the base's free joints."""
    from cosim.actuation.load import JOINT_DAMPING

    s, _ = paper
    plant = BipedPlant(s.body, PlantSettings(), tmp_path / "biped.urdf")
    info = lambda j: plant.pb.getJointInfo(plant.robot, j, physicsClientId=plant.client)  # noqa: E731
    assert [info(j)[6] for j in plant.joint_index] == [JOINT_DAMPING] * len(JOINTS)
    assert all(info(j)[6] == 0.0 for j in range(plant.pb.getNumJoints(plant.robot, physicsClientId=plant.client))
               if j not in plant.joint_index)
    assert (tmp_path / "biped.urdf").read_text().count(f'damping="{JOINT_DAMPING:.9g}"') >= len(JOINTS)
    plant.close()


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


def test_a_reused_world_walks_as_a_fresh_one(paper, tmp_path, monkeypatch):
    """A closed plant leaves its PyBullet world to the next plant of the process (reset), and a
    plant reset right after it is built skips the rebuild: the same ideal-tracking steps give the
    same states and torques, bit for bit, in a fresh world, a reused one, and one rebuilt by a
    second reset; a plant whose run in between differed (torques, another physics step and solver
    iterations) leaves nothing behind."""
    from cosim.plant import biped

    s, pattern = paper
    ref = Reference.from_pattern(pattern, 2.5e-4)
    steps = 400  # ideal tracking: the position motors and the feet's contacts are the solver's problem

    def walk(plant, resets=1):
        for _ in range(resets):
            plant.reset(ref.q[0], ref.qd[0], ref.base[0], ref.base_rate[0])
            states = [np.concatenate([st.q, st.qd, st.base, st.applied_torque])
                      for st in (plant.step(position=ref.q[k + 1], velocity=ref.qd[k + 1]) for k in range(steps))]
        return np.array(states)

    monkeypatch.setattr(biped, "_IDLE_WORLDS", (biped.os.getpid(), []))
    fresh = BipedPlant(s.body, PlantSettings(time_step=2.5e-4, solver_iterations=20), tmp_path / "a.urdf")
    first, twice = walk(fresh), walk(fresh, resets=2)
    world = fresh.client
    fresh.close()
    assert biped._IDLE_WORLDS[1] == [world]
    other = BipedPlant(s.body, PlantSettings(time_step=1e-3, solver_iterations=100), tmp_path / "b.urdf")
    assert other.client == world  # the world came back, and another run used it differently
    other.reset(ref.q[0], ref.qd[0], ref.base[0], ref.base_rate[0])
    for _ in range(50):
        other.step(torque=np.full(6, 0.2))
    other.close()
    reused = BipedPlant(s.body, PlantSettings(time_step=2.5e-4, solver_iterations=20), tmp_path / "c.urdf")
    assert reused.client == world
    again = walk(reused)
    reused.close()
    assert np.ptp(first[:, :6]) > 1e-3 and np.abs(first[:, 15:]).max() > 0.01  # it moved, under load
    np.testing.assert_array_equal(twice, first)
    np.testing.assert_array_equal(again, first)


def test_the_c_reader_of_joint_states_gives_the_python_paths_states(paper, tmp_path, monkeypatch):
    """observe reads PyBullet's joint states from C (_states.c) where compiled: the same walk (ideal
    tracking, then torques) gives the same states and fall, bit for bit, with COSIM_NO_BATCH=1;
    and the reader finds a NaN or an inf in a position or a rate, whatever the other values."""
    from cosim.plant import biped

    if biped._states is None:
        pytest.skip("the _states extension is not compiled")
    s, pattern = paper
    ref = Reference.from_pattern(pattern, 1e-3)

    def walk():
        plant = BipedPlant(s.body, PlantSettings(time_step=1e-3, solver_iterations=20), tmp_path / "a.urdf")
        plant.reset(ref.q[0], ref.qd[0], ref.base[0], ref.base_rate[0])
        states = [plant.step(position=ref.q[k + 1], velocity=ref.qd[k + 1]) for k in range(200)]
        # until it falls (3 N·m either way on alternate joints tips it within 0.3 s; the 0.3 N·m this
        # used did so only on feet 0.78 mm short at each end)
        states += [plant.step(torque=np.array([3.0, -3.0] * 3)) for _ in range(1500)]
        plant.close()
        return states

    monkeypatch.delenv("COSIM_NO_BATCH", raising=False)
    c = walk()
    monkeypatch.setenv("COSIM_NO_BATCH", "1")
    py = walk()
    assert any(st.fallen for st in c) and not c[0].fallen
    assert [(st.time, st.fallen, st.fall_reason) for st in c] == [(st.time, st.fallen, st.fall_reason) for st in py]
    for a, b in zip(c, py):
        for x, y in zip((a.q, a.qd, a.base, a.applied_torque), (b.q, b.qd, b.base, b.applied_torque)):
            np.testing.assert_array_equal(x, y)
    state = tuple((0.1 * i, -0.2 * i, (0.0,) * 6, 0.5 * i) for i in range(9))
    out = np.empty(27)
    assert biped._states.joint_states(state, out) is True
    np.testing.assert_array_equal(out, [v for k in (0, 1, 3) for v in (st[k] for st in state)])
    for slot, bad in ((0, float("nan")), (1, float("inf")), (1, -float("inf"))):
        broken = tuple(st if i != 7 else st[:slot] + (bad,) + st[slot + 1:] for i, st in enumerate(state))
        assert biped._states.joint_states(broken, out) is False
    with pytest.raises(ValueError, match="3 x 9"):
        biped._states.joint_states(state, np.empty(26))


def test_paper_contact_walks_a_step_and_its_cop_matches_the_zmp(paper, tmp_path):
    s, pattern = paper
    steps = int(3.0 / 1e-3)
    one_step = first_samples(pattern, steps + 1)
    data = dict(s.scenario.data)
    data["plant"] = dict(data["plant"], contact="paper")
    paper_s = type(s)(type(s.scenario)(data=data, source=s.scenario.source), s.body, s.human, s.gait)
    run = simulate_pattern(paper_s, one_step, None, time_step=1e-3, output_every=5, work=tmp_path)
    assert run.result.status == "ok"
    motion = trace_motion(s.body, run.table)
    assert cop_zmp_rms(run.table, motion) < 0.1 * s.body.foot_length
    # the stance foot holds: no slip beyond the bristles' pre-sliding
    stance = (motion["contact_l"] == 1) & (motion["contact_r"] == 0)
    assert np.ptp(run.table["foot_l_x"][stance]) < 2e-3


@pytest.mark.parametrize("contact_model", ["pybullet", "paper"])
def test_a_flat_foot_pushes_the_floor_at_the_body_models_heel_and_toe(tmp_path, contact_model):
    """The plant's feet are the body model's: a robot standing on both feet flat (the walk from
    rest's first pose, held by the position motors) is pushed by the floor from each sole's heel
    to its toe, the ends every judge's support polygon counts for a flat foot, whichever contact
    model carries it.  (PyBullet's spheres once sat a radius inside each end and pushed 0.78 mm
    inside, so the plant's margin on a walk rocking over a heel read +0.78 mm with its ZMP on the
    pivot: docs/notes/judges-measurements.md.)"""
    from cosim.model.kinematics import foot_point, heel_local, toe_local
    from cosim.model.setup import pattern_of, setup
    from cosim.scenario import load

    s = setup(load(ROOT / "scenarios" / "flat.yaml", []))
    ref = Reference.from_pattern(pattern_of(s, 0.02, 0.01), 1e-3)
    plant = BipedPlant(s.body, PlantSettings(contact=contact_model), tmp_path / "biped.urdf")
    state = plant.reset(ref.q[0], np.zeros(6), ref.base[0], np.zeros(3))
    for _ in range(300):  # settle onto the floor, holding the standing pose
        state = plant.step(position=ref.q[0], velocity=np.zeros(6))
    reading = plant.contact()
    plant.close()
    assert not state.fallen
    pitch = np.array([state.base[2]])
    legs = segment_orientations(pitch, {j: state.q[i:i + 1] for i, j in enumerate(JOINTS)})
    pos = segment_positions(s.body, state.base[:2].reshape(2, 1), pitch, legs)
    for i, leg in enumerate(("r", "l")):
        assert abs(legs[leg]["foot"][0]) < np.radians(0.2)  # standing flat
        heel = foot_point(pos[f"ankle_{leg}"], legs[leg]["foot"], heel_local(s.body))[0][0]
        toe = foot_point(pos[f"ankle_{leg}"], legs[leg]["foot"], toe_local(s.body))[0][0]
        assert reading.extent[i, 0] == pytest.approx(heel, abs=5e-5)
        assert reading.extent[i, 1] == pytest.approx(toe, abs=5e-5)
