"""The chain model of the fast path (``filter.real_trajectory: chain``): its matrices against
independent references, its contact, and its verdicts against the plan's own motion and the plant."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cosim.actuation.load import eq12_inertia
from cosim.model.body import JOINTS, SEGMENT_NAMES, body_model
from cosim.model.chain import BASE, chain_matrices, chain_motion, chain_pose, rooted_pose
from cosim.model.motion import FLAT, SWING
from cosim.model.zmp import GRAVITY

ROOT = Path(__file__).resolve().parents[1]
BODY = body_model(0.40, 1.0)  # the paper's robot
STRAIGHT = {j: np.zeros(1) for j in JOINTS}


def _coordinates(joints: dict, base=(0.0, 0.0, 0.0)) -> np.ndarray:
    return np.array([[v] for v in base] + [np.atleast_1d(joints[j]) for j in JOINTS]).reshape(9, -1)


ANKLE_R, ANKLE_L = 3 + JOINTS.index("ankle_r"), 3 + JOINTS.index("ankle_l")


def test_the_stance_ankle_turns_the_whole_body_above_it_as_eq12_says_standing_straight():
    # independent: Eq 12's I_e of a stance ankle is the parallel-axis sum of every segment but
    # its foot about the ankle (load.py); with the base (the right foot) held, the chain's mass
    # matrix has it on its diagonal
    m = chain_matrices(BODY, _coordinates(STRAIGHT))
    assert m.mass[0, ANKLE_R, ANKLE_R] == pytest.approx(eq12_inertia(BODY)["ankle_r"], rel=1e-6)
    # the other foot's ankle turns its foot alone: the foot's inertia about its ankle
    foot = BODY.segments["foot_l"]
    pose = rooted_pose(BODY, STRAIGHT, "r", np.zeros(1))
    com = pose.positions["foot_l"][:, 0] - pose.positions["ankle_l"][:, 0]
    assert m.mass[0, ANKLE_L, ANKLE_L] == pytest.approx(foot.inertia + foot.mass * float(com @ com), rel=1e-6)
    # the base's x and y carry the whole mass
    assert m.mass[0, 0, 0] == pytest.approx(BODY.mass, rel=1e-9) and m.mass[0, 1, 1] == pytest.approx(BODY.mass, rel=1e-9)
    assert np.allclose(m.mass[0], m.mass[0].T) and np.all(np.linalg.eigvalsh(m.mass[0]) > 0)


def test_gravity_at_the_stance_ankle_is_the_weight_times_its_lever():
    # turning the right ankle by d (the foot held) turns everything above it about the ankle by
    # -d: a segment at x ahead of it falls by x d, so dV/d(ankle) = -g sum m x (analytic), on a
    # leaning pose; lifting the base lifts the whole weight
    rng = np.random.default_rng(3)
    joints = {j: np.array([v]) for j, v in zip(JOINTS, rng.uniform(-0.3, 0.3, 6))}
    pose = rooted_pose(BODY, joints, "r", np.zeros(1))
    lever = sum(BODY.segments[s].mass * pose.positions[s][0, 0] for s in SEGMENT_NAMES if s != "foot_r")
    m = chain_matrices(BODY, _coordinates(joints))
    assert m.gravity[0, ANKLE_R] == pytest.approx(-GRAVITY * lever, rel=1e-6)
    assert m.gravity[0, 1] == pytest.approx(GRAVITY * BODY.mass, rel=1e-9) and m.gravity[0, 0] == 0.0
    # and its stiffness is the Hessian: symmetric, and the gradient's own difference
    d = 1e-5
    knee = 3 + JOINTS.index("knee_r")
    up = chain_matrices(BODY, _coordinates({**joints, "knee_r": joints["knee_r"] + d})).gravity[0]
    down = chain_matrices(BODY, _coordinates({**joints, "knee_r": joints["knee_r"] - d})).gravity[0]
    assert np.allclose(m.stiffness[0], m.stiffness[0].T)
    assert np.allclose(m.stiffness[0, :, knee], (up - down) / (2 * d), atol=1e-4)


def test_the_base_is_a_coordinate_like_the_others():
    # an invariance: the same body posed from the left foot (rooted there) is the pose the chain
    # gives from the right foot's coordinates, and moving the base moves every sole point by it
    rng = np.random.default_rng(8)
    joints = {j: np.array([v]) for j, v in zip(JOINTS, rng.uniform(-0.3, 0.3, 6))}
    pose = chain_pose(BODY, _coordinates(joints, (0.1, 0.02, 0.05)))
    left = rooted_pose(BODY, joints, "l", np.array([pose.orientations["foot_l"][0]]))
    shift = pose.positions["ankle_l"][:, 0]
    for s in SEGMENT_NAMES:
        assert np.allclose(left.positions[s][:, 0] + shift, pose.positions[s][:, 0], atol=1e-12)
    m = chain_matrices(BODY, _coordinates(joints, (0.1, 0.02, 0.05)))
    assert np.allclose(m.jacobian[0][0::2, 0], 1.0) and np.allclose(m.jacobian[0][1::2, 1], 1.0)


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


def _dc(gait_overrides, chain=True):
    from cosim.scenario import load
    return load(ROOT / "scenarios" / "paper_dc.yaml", gait_overrides + (["filter.real_trajectory=chain"] if chain else []))


def test_the_plans_own_joints_on_the_chain_give_the_plans_zmp_back():
    # the invariance: no error, the plan's own contacts and feet: Eq 6 on the chain's motion is the plan's
    from helpers import DC_WALK
    from cosim.model.setup import pattern_of, setup

    s = setup(_dc(DC_WALK))
    p = pattern_of(s, s.scenario.xed, s.scenario.xsd)
    base = np.stack([p.columns[c] for c in BASE])
    contact = {leg: np.where(p.contact[leg] != SWING, FLAT, SWING) for leg in "rl"}
    m = chain_motion(s.body, p.time, {j: p.columns[j] for j in JOINTS}, base, contact, "touching")
    both = (m["evaluated"] > 0) & (p.columns["evaluated"] > 0)
    assert both.mean() > 0.95
    assert np.max(np.abs(m["zmp_x"][both] - p.columns["zmp_x"][both])) < 1e-9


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
    # substep and at half of it, within a quarter of the margin rule (implicit Euler there did not
    # keep it; the trapezoidal rule does, at 0.5 ms: docs/judges.md, 'The chain')
    from helpers import DC_WALK
    import cosim.actuation.chain as chain
    from cosim.filter import absolute_fmus, evaluate_candidate

    sc = _dc(DC_WALK)
    margins = []
    for substep in (chain.CHAIN_STEP, chain.CHAIN_STEP / 2):
        monkeypatch.setattr(chain, "CHAIN_STEP", substep)
        margins.append(evaluate_candidate(absolute_fmus(sc.data), sc.source, 0.0, 0.0).margin_real_m)
    assert abs(margins[1] - margins[0]) < 0.125e-3, margins


def test_auto_takes_the_chain_only_on_flat_feet_with_joint_interface_fmus():
    # filter.real_trajectory: auto is the fast path measured to agree with the co-simulation: the
    # chain on flat feet where every joint runs its own joint-interface FMU, one joint at a time on
    # rolling feet and for a joint with a standalone model (the SMA joints' siblings)
    from helpers import DC_WALK
    from cosim.filter import absolute_fmus
    from cosim.filter.candidate import context_for
    from cosim.scenario import load

    def judge(name, overrides):
        sc = load(ROOT / "scenarios" / f"{name}.yaml", overrides)
        return context_for(absolute_fmus(sc.data), sc.source).real_trajectory

    assert load(ROOT / "scenarios" / "paper_dc.yaml").data["filter"]["real_trajectory"] == "auto"
    assert judge("paper_dc", DC_WALK) == "chain"
    assert judge("paper_dc", []) == "standalone"  # the paper's rolling feet
    assert judge("flat", []) == "chain"  # the delay on flat feet
    assert judge("sma_walker", []) == "standalone"  # flat feet, SMA worm joints with their siblings
    assert judge("paper_dc", DC_WALK + ["filter.real_trajectory=standalone"]) == "standalone"
    assert judge("paper_dc", ["filter.real_trajectory=plant"]) == "plant"
    # a named standalone model on a flat-footed gait keeps the one-joint path
    named = [f"actuators.{j}.standalone_fmu={ROOT / 'fmus' / 'TransportDelayStandalone.fmu'}" for j in JOINTS]
    assert judge("flat", named) == "standalone"


def test_the_chain_mirrored_walks_the_same_walk():
    # an invariance: the same walk with its legs swapped (the left foot leading, so the chain's base,
    # the right foot, is now the other one in every phase) is the same walk mirrored.  Its contact
    # choices are made in a fixed order (the right foot's first), so a change of contact may fall a
    # substep apart: the joints within a milliradian (their errors from the pattern are 10 to 20),
    # the margin within half the margin rule.  (Taken about the pattern, the chain's matrices had
    # put a swing leg's error into the stance foot's lever: which foot was the base then mattered.)
    from helpers import DC_WALK
    from cosim.actuation.chain import chain_run
    from cosim.filter import absolute_fmus
    from cosim.filter import candidate as c
    from cosim.model.verdict import MIN_MARGIN, windowed_margin

    sc = _dc(DC_WALK)
    ctx = c.context_for(absolute_fmus(sc.data), sc.source)
    result = c.CandidateResult(xed_m=0.0, xsd_m=0.0)
    p = c.pattern_stage(ctx.setup, result)
    table = c.torque_stage(ctx.setup, p, result)
    _, sized = c.sizing_stage(ctx, table, result)
    f = sc["filter"]
    sustained = {j: c._sustained(p, table, f["torque_time_step"], j) for j in JOINTS}
    swap = (lambda name: name.replace("_r", "_X").replace("_l", "_r").replace("_X", "_l"))
    runs = [chain_run(ctx.setup.body, ctx.specs, sized, p.time, p.columns, sustained, f["standalone_step"], c.WARMUP),
            chain_run(ctx.setup.body, {j: ctx.specs[swap(j)] for j in JOINTS}, {j: sized.get(swap(j), {}) for j in JOINTS},
                      p.time, {swap(k): v for k, v in p.columns.items()}, {swap(j): v for j, v in sustained.items()},
                      f["standalone_step"], c.WARMUP)]
    first, mirrored = runs
    for j in JOINTS:
        assert np.max(np.abs(first.joints[j] - mirrored.joints[swap(j)])) < 2e-3, j
        assert np.max(np.abs(first.joints[j] - p.columns[j])) > 5e-3, j  # the joints do give
    margins = []
    for run in runs:
        m = chain_motion(ctx.setup.body, p.time, run.joints, run.base, run.contact, "touching")
        margins.append(windowed_margin(p.time, m["zmp_x"], m["support_min_x"], m["support_max_x"], ctx.setup.run_up,
                                       m["evaluated"], "the chain's ZMP")[0])
    assert margins[0] > MIN_MARGIN and abs(margins[0] - margins[1]) < MIN_MARGIN / 2


def test_cosim_run_on_the_chain_writes_the_best_walks_real_motion(tmp_path):
    # the default fast path on flat feet is the chain (auto): the filter's outputs for its best walk
    # carry the chain's real motion, each foot's contact code and lowest sole as one-joint runs do
    import json
    import subprocess
    import sys

    import pandas as pd
    from helpers import DC_WALK

    out = tmp_path / "run"
    sets = [a for o in DC_WALK[:5] + ["filter.resolution=0.03"] for a in ("--set", o)]
    r = subprocess.run([sys.executable, "-m", "cosim", "run", str(ROOT / "scenarios" / "paper_dc.yaml"), *sets,
                        "--workers", "2", "--quiet", "--out", str(out)], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "judged by the fast path's chain" in r.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["real_trajectory"] == "chain" and summary["best"] is not None
    real = pd.read_csv(out / "best" / "real.csv")
    assert set(real.contact_r.unique()) | set(real.contact_l.unique()) <= {0.0, 1.0, 2.0, 3.0}
    assert (real.contact_r == 3.0).mean() > 0.3 and (real.contact_l == 3.0).mean() > 0.3  # flat feet, on the floor
    assert real.lowest_sole_y.min() == pytest.approx(summary["best"]["min_sole_height_m"], abs=1e-12)
    assert real.lowest_sole_y.min() > -1e-3
