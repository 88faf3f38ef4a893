"""The chain model of the fast path (``filter.real_trajectory: chain``): its matrices against
independent references, its contact, and its verdicts against the plan's own motion and the plant."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cosim.actuation.load import eq12_inertia
from cosim.model.body import JOINTS, SEGMENT_NAMES, body_model
from cosim.model.chain import chain_matrices, chain_motion, lowest_sole, rooted_pose, stance_roots
from cosim.model.motion import FLAT, SWING
from cosim.model.zmp import GRAVITY

ROOT = Path(__file__).resolve().parents[1]
BODY = body_model(0.40, 1.0)  # the paper's robot
STRAIGHT = {j: np.zeros(1) for j in JOINTS}


def test_the_root_ankle_turns_the_whole_body_above_it_as_eq12_says_standing_straight():
    # independent: Eq 12's I_e of a stance ankle is the parallel-axis sum of every segment but
    # its foot about the ankle (load.py); the chain's mass matrix has it on its diagonal
    m = chain_matrices(BODY, STRAIGHT, "r", np.zeros(1))
    assert m.mass[0, 2, 2] == pytest.approx(eq12_inertia(BODY)["ankle_r"], rel=1e-6)
    # the other foot's ankle turns its foot alone: the foot's inertia about its ankle
    foot = BODY.segments["foot_l"]
    com = rooted_pose(BODY, STRAIGHT, "r", np.zeros(1)).positions["foot_l"][:, 0] - \
        rooted_pose(BODY, STRAIGHT, "r", np.zeros(1)).positions["ankle_l"][:, 0]
    assert m.mass[0, 5, 5] == pytest.approx(foot.inertia + foot.mass * float(com @ com), rel=1e-6)
    assert np.allclose(m.mass[0], m.mass[0].T) and np.all(np.linalg.eigvalsh(m.mass[0]) > 0)


def test_gravity_at_the_root_ankle_is_the_weight_times_its_lever():
    # turning the root ankle by d turns everything above it about the ankle by -d: a segment at x
    # ahead of it falls by x d, so dV/d(ankle) = -g sum m x (analytic), on a leaning pose
    rng = np.random.default_rng(3)
    joints = {j: np.array([v]) for j, v in zip(JOINTS, rng.uniform(-0.3, 0.3, 6))}
    pose = rooted_pose(BODY, joints, "r", np.zeros(1))
    lever = sum(BODY.segments[s].mass * pose.positions[s][0, 0] for s in SEGMENT_NAMES if s != "foot_r")
    m = chain_matrices(BODY, joints, "r", np.zeros(1))
    assert m.gravity[0, 2] == pytest.approx(-GRAVITY * lever, rel=1e-6)
    # and its stiffness is the Hessian: symmetric, and the gradient's own difference
    d = 1e-5
    up = chain_matrices(BODY, {**joints, "knee_r": joints["knee_r"] + d}, "r", np.zeros(1)).gravity[0]
    down = chain_matrices(BODY, {**joints, "knee_r": joints["knee_r"] - d}, "r", np.zeros(1)).gravity[0]
    assert np.allclose(m.stiffness[0], m.stiffness[0].T)
    assert np.allclose(m.stiffness[0, :, 1], (up - down) / (2 * d), atol=1e-4)


def test_the_chain_moves_under_its_actuators_gravity_and_the_floor_alone(monkeypatch):
    # the sizing's sustained torques are what a drive that previews its load is told, not a load
    # on the chain: the DC motors preview nothing, so with those torques zeroed the chain walks
    # the same, to the bit (as errors about the pattern, the chain had carried where those
    # smoothed torques differ from its own dynamics of the pattern as a load: docs/judges.md)
    from helpers import DC_WALK
    import cosim.filter.candidate as candidate
    from cosim.filter import absolute_fmus, evaluate_candidate

    sc = _dc(DC_WALK)
    walked = evaluate_candidate(absolute_fmus(sc.data), sc.source, 0.0, 0.0)
    sustained = candidate._sustained
    monkeypatch.setattr(candidate, "_sustained", lambda *a: 0.0 * sustained(*a))
    unloaded = evaluate_candidate(absolute_fmus(sc.data), sc.source, 0.0, 0.0)
    assert np.isfinite(walked.margin_real_m)
    assert unloaded.margin_real_m == walked.margin_real_m
    assert unloaded.min_sole_height_m == walked.min_sole_height_m


def test_the_root_is_the_foot_alone_or_in_double_support_the_one_that_lifts_next():
    on_r = np.array([1, 1, 1, 0, 0, 1, 1, 1, 1], bool)
    on_l = np.array([1, 1, 1, 1, 1, 1, 1, 0, 1], bool)
    # rest (both), r lifts: l carries; r lands, l lifts: r carries; l lands: the last stand
    assert "".join(stance_roots(on_r, on_l)) == "rrrllllrr"


def _dc(gait_overrides, chain=True):
    from cosim.scenario import load
    return load(ROOT / "scenarios" / "paper_dc.yaml", gait_overrides + (["filter.real_trajectory=chain"] if chain else []))


def test_the_plans_own_joints_on_the_chain_give_the_plans_zmp_back():
    # the invariance: no error, the plan's own contacts and feet: Eq 6 on the chain's motion is the plan's
    from helpers import DC_WALK
    from cosim.model.setup import pattern_of, setup

    s = setup(_dc(DC_WALK))
    p = pattern_of(s, s.scenario.xed, s.scenario.xsd)
    on = {leg: p.contact[leg] != SWING for leg in "rl"}
    root = stance_roots(on["r"], on["l"])
    ankle = np.stack([np.where(root == "r", p.columns["ankle_r_x"], p.columns["ankle_l_x"]),
                      np.where(root == "r", p.columns["ankle_r_y"], p.columns["ankle_l_y"])])
    other = np.where(root == "r", p.contact["l"], p.contact["r"])
    other = np.where(other != SWING, FLAT, SWING)
    m = chain_motion(s.body, p.time, {j: p.columns[j] for j in JOINTS}, root, ankle, other,
                     {leg: p.columns[f"foot_{leg}_theta"] for leg in "rl"}, "touching")
    both = (m["evaluated"] > 0) & (p.columns["evaluated"] > 0)
    # (to 2 µm: where a change of root and the plan's change of phase cut Eq 6's stencils apart)
    assert np.max(np.abs(m["zmp_x"][both] - p.columns["zmp_x"][both])) < 1e-5
    assert np.allclose(m["hip_x"], p.columns["hip_x"], atol=1e-9) and np.allclose(m["trunk_theta"], p.columns["trunk_theta"])
    assert lowest_sole(s.body, m) > -1e-9


def test_the_dc_chain_stays_on_the_floor_from_rest_and_walks_what_the_plant_walks():
    # DC motors, flat feet from rest, Tc 3 s, 20 % double support, (xed, xsd) = (0, 0): the plant
    # walks it 3.2 mm inside (docs/results/agreement.md); the one-joint fast path put its
    # construction's ZMP 41 mm outside (a closed chain out of shape in double support)
    from helpers import DC_WALK
    from cosim.filter import absolute_fmus, evaluate_candidate

    sc = _dc(DC_WALK)
    r = evaluate_candidate(absolute_fmus(sc.data), sc.source, 0.0, 0.0, keep_detail=True)
    assert r.status.value == "stable", r.reason
    assert 0.5e-3 < r.margin_real_m < 12e-3  # inside, within millimetres of the plant's
    assert r.min_sole_height_m > -1e-3  # no sole more than the tolerance into the floor
    # from rest: the chain starts in the pattern's start pose and only settles into its actuators'
    # give under the load (τ/K_p, a fraction of a degree), no jolt
    p = r.detail.pattern
    for j in JOINTS:
        assert r.detail.real_joints[j][0] == pytest.approx(p.columns[j][0], abs=1e-12)
    settle = max(float(np.max(np.abs(r.detail.real_joints[j][:500] - p.columns[j][:500]))) for j in JOINTS)
    assert settle < np.radians(1.0)


def test_the_chain_on_rolling_feet_is_a_clear_error_naming_the_key():
    from cosim.scenario import ScenarioError, load
    with pytest.raises(ScenarioError, match=r"filter.real_trajectory: chain needs gait.feet = flat"):
        load(ROOT / "scenarios" / "paper_dc.yaml", ["filter.real_trajectory=chain"])


def test_the_chains_margin_keeps_its_value_at_half_its_substep(monkeypatch):
    # a refined step is an invariance a converged model keeps: the DC walk's margin at the chain's
    # 1 ms substep and at half of it, within a quarter of the margin rule (implicit Euler there did
    # not keep it; the trapezoidal rule does: docs/judges.md, 'The chain')
    from helpers import DC_WALK
    import cosim.actuation.chain as chain
    from cosim.filter import absolute_fmus, evaluate_candidate

    sc = _dc(DC_WALK)
    margins = []
    for substep in (chain.CHAIN_STEP, chain.CHAIN_STEP / 2):
        monkeypatch.setattr(chain, "CHAIN_STEP", substep)
        margins.append(evaluate_candidate(absolute_fmus(sc.data), sc.source, 0.0, 0.0).margin_real_m)
    assert abs(margins[1] - margins[0]) < 0.125e-3, margins


def test_a_change_of_root_keeps_the_chains_pose(monkeypatch):
    # the pattern lifts the rear foot while the real front one stands a little pitched (a lag's
    # walk at Tc 6 s: tens of milliradians): the front foot becomes the root as it stands, so at
    # the change the chain has one pose, whichever foot it is built from, and the old root is on
    # the floor where it stood (forcing the new root flat had turned the whole chain by that pitch
    # and driven the old root's sole back to the floor with a kick: docs/judges.md, 'The chain')
    import cosim.filter.candidate as candidate
    from cosim.filter import absolute_fmus, evaluate_candidate
    from cosim.model.kinematics import foot_point, heel_local, toe_local
    from cosim.scenario import load

    runs = []
    real = candidate.chain_run
    monkeypatch.setattr(candidate, "chain_run", lambda *a, **k: runs.append(real(*a, **k)) or runs[-1])
    monkeypatch.setattr(candidate, "margin_holds", lambda margin: True)  # keep the detail of any verdict
    sc = load(ROOT / "scenarios" / "paper_lag.yaml",
              ["gait.cycle_time=6", "gait.step_length=0.06", "gait.double_support_fraction=0.3", "gait.feet=flat",
               "gait.cycles=2", "filter.real_trajectory=chain"])
    r = evaluate_candidate(absolute_fmus(sc.data), sc.source, 0.0, 0.015, keep_detail=True)
    run, m, p = runs[-1], r.detail.real_motion, r.detail.pattern
    changes = np.flatnonzero(run.root[1:] != run.root[:-1]) + 1
    assert len(changes) == 2
    assert max(abs(run.root_tilt[k]) for k in changes) > 1e-2  # the front foot was pitched
    for k in changes:
        joints = {j: np.array([run.joints[j][k]]) for j in JOINTS}
        old, new = run.root[k - 1], run.root[k]
        before = rooted_pose(BODY, joints, old, np.array([p.columns[f"foot_{old}_theta"][k] + run.root_tilt[k - 1]]))
        after = rooted_pose(BODY, joints, new, np.array([p.columns[f"foot_{new}_theta"][k] + run.root_tilt[k]]))
        assert after.trunk[0] == pytest.approx(before.trunk[0], abs=1e-9)
        ankle = np.array([m[f"ankle_{old}_x"][k], m[f"ankle_{old}_y"][k]])
        ends = [float(foot_point(ankle[:, None], np.array([m[f"foot_{old}_theta"][k]]), local(BODY))[1, 0])
                for local in (heel_local, toe_local)]
        assert abs(min(ends)) < 5e-6, ends  # its lower end on the floor (to the contact's micrometres)
