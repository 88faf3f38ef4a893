"""The fast path's real motion, rebuilt from the real joint angles and the ground alone: the
invariances a correct construction must keep (the issue's acceptance tests)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cosim.model.body import JOINTS, SEGMENT_NAMES
from cosim.model.motion import HEEL, SWING, TOE
from cosim.model.real_motion import real_motion_from_joints
from cosim.model.setup import pattern_of, setup
from cosim.scenario import load

ROOT = Path(__file__).resolve().parents[1]
TC = 3.0


@pytest.fixture(scope="module")
def long_walk():
    """The paper's best pattern over six steps, so that whole strides follow a delayed start; the
    paper's mid-stride start, whose strides fall on a uniform clock (the windows below count in
    Tc; the walk from rest has the same strides on a ramped clock, tested by the plan-back test)."""
    s = setup(load(ROOT / "scenarios" / "paper.yaml", ["gait.cycles=6", "gait.start=mid_stride"]))
    return s, pattern_of(s, 0.025, 0.015)


def delayed(values: np.ndarray, delay: float, rate: float = 1000.0) -> np.ndarray:
    """A pure transport delay sampled on the pattern's grid, the start value held before."""
    n = int(round(delay * rate))
    return np.concatenate([np.full(n, values[0]), values[:len(values) - n]]) if n else values.copy()


def rebuild(s, pattern, joints):
    return real_motion_from_joints(s.body, pattern.time, joints, float(pattern.columns["hip_x"][0]),
                                   s.gait.double_support_time)


def window_min(margin, time, start, length=2 * TC):
    keep = (time >= start) & (time < start + length - 1e-9)
    return float(np.nanmin(margin[keep]))


def test_real_equal_to_planned_gives_the_plan_back(long_walk):
    s, pattern = long_walk
    motion = rebuild(s, pattern, {j: pattern.columns[j] for j in JOINTS})
    for column in ["hip_x", "hip_y", "trunk_theta", "zmp_x", "support_min_x", "support_max_x", "margin"] + \
            [f"{n}_{c}" for n in SEGMENT_NAMES for c in ("x", "y", "theta")]:
        both = np.isfinite(motion.columns[column]) & np.isfinite(pattern.columns[column])
        assert both.mean() > 0.999, column
        # positions to round-off everywhere; Eq 6 and the polygon may differ at the odd sample where
        # the plan's clock and the motion put a phase's first sample one apart (the plan's
        # phases are cut by a clock comparison at the sample of the change, decided by round-off)
        off = np.abs(motion.columns[column][both] - pattern.columns[column][both]) > 1e-9
        if column in ("zmp_x", "support_min_x", "support_max_x", "margin"):
            assert off.sum() <= 6, column  # one sample per step at most
        else:
            assert not off.any(), column
    # which foot carries the robot is decided from the motion, and it is the plan's
    for leg in ("r", "l"):
        assert np.mean((motion.contact[leg] != SWING) == (pattern.contact[leg] != SWING)) > 0.999
    assert motion.min_sole_height > -1e-12 and motion.max_slip < 1e-12


@pytest.mark.parametrize("delay", [0.0, 0.01, 0.05, 0.5, 3.5])  # 3.5 s is longer than a step
def test_the_same_delay_on_every_joint_keeps_the_plans_margin(long_walk, delay):
    s, pattern = long_walk
    c, t = pattern.columns, pattern.time
    motion = rebuild(s, pattern, {j: delayed(c[j], delay) for j in JOINTS})
    planned = window_min(c["margin"], t, 0.6)
    real = window_min(motion.columns["margin"], t, 0.6 + delay)  # the same whole stride, later
    assert abs(real - planned) < 1e-9  # the issue asks 0.1 mm; the construction keeps it to round-off
    assert motion.min_sole_height > -1e-12


def test_a_delay_on_one_ankle_shifts_the_zmp_the_way_the_body_tilts(long_walk):
    """Hand calculation: in the left foot's single support the foot stands flat, so a stance
    ankle delayed by d tilts everything above it about the ankle by -ankle'(t)·d; to first
    order the CoM, and so (slow walking) the ZMP, moves by -h·ankle'·d, h the CoM's height over
    the ankle."""
    s, pattern = long_walk
    c, t = pattern.columns, pattern.time
    d = 0.01
    joints = {j: c[j] for j in JOINTS}
    joints["ankle_l"] = delayed(c["ankle_l"], d)
    motion = rebuild(s, pattern, joints)
    stance = (t > 0.9) & (t < 2.7)  # the left foot's first single support, away from its ends
    assert np.all(motion.contact["r"][stance] == SWING)
    m = s.body.masses()
    com_y = sum(m[i] * c[f"{n}_y"] for i, n in enumerate(SEGMENT_NAMES)) / m.sum()
    predicted = -(com_y - c["ankle_l_y"]) * np.gradient(c["ankle_l"], t) * d
    measured = motion.columns["zmp_x"] - c["zmp_x"]
    assert np.sign(np.mean(measured[stance])) == np.sign(np.mean(predicted[stance])) != 0
    assert np.corrcoef(predicted[stance], measured[stance])[0, 1] > 0.95
    assert window_min(motion.columns["margin"], t, 0.6) != pytest.approx(window_min(c["margin"], t, 0.6), abs=1e-4)


@pytest.mark.parametrize("right, left", [(0.02, 0.05), (0.0, 0.1), (0.2, 0.05)])
def test_delays_swapped_between_the_legs_give_the_same_margin(long_walk, right, left):
    """The gait repeats with the legs exchanged one step later: swapping the legs' delays
    shifts the real motion by a step and mirrors it, so a whole stride has the same margin."""
    s, pattern = long_walk
    c, t = pattern.columns, pattern.time
    a = rebuild(s, pattern, {j: delayed(c[j], right if j.endswith("_r") else left) for j in JOINTS})
    b = rebuild(s, pattern, {j: delayed(c[j], left if j.endswith("_r") else right) for j in JOINTS})
    ma, mb = window_min(a.columns["margin"], t, 1.0), window_min(b.columns["margin"], t, 1.0 + TC)
    assert ma == pytest.approx(mb, abs=1e-9)
    assert ma < window_min(c["margin"], t, 1.0)  # unequal legs do cost margin
    assert a.min_sole_height == pytest.approx(b.min_sole_height, abs=1e-12)


def test_support_passes_when_the_chain_puts_the_foot_down(long_walk):
    """Which foot carries the robot follows the real motion: a walk started late lands late."""
    s, pattern = long_walk
    c, t = pattern.columns, pattern.time

    def landings(contact):
        return t[np.flatnonzero((contact[1:] != SWING) & (contact[:-1] == SWING)) + 1]

    motion = rebuild(s, pattern, {j: delayed(c[j], 0.7) for j in JOINTS})
    planned, real = landings(pattern.contact["r"]), landings(motion.contact["r"])
    assert len(real) == len(planned) - 1 or len(real) == len(planned)
    np.testing.assert_allclose(real[:2], planned[:2] + 0.7, atol=1.5e-3)
    assert set(np.unique(motion.contact["l"])) <= {SWING, TOE, HEEL, 3}


# ---------------------------------------------------------------- flat feet

@pytest.fixture(scope="module")
def flat_walk():
    """A flat-footed gait on short steps (6 cm: a front heel stands behind the rear toe, the feet
    side by side) at Tc = 6 s, the paper's delay actuators."""
    s = setup(load(ROOT / "scenarios" / "flat.yaml"))
    return s, pattern_of(s, 0.01, 0.01)


def test_flat_feet_the_plans_own_joints_give_the_plan_back(flat_walk):
    s, pattern = flat_walk
    assert np.abs(pattern.columns["foot_r_theta"]).max() < 1e-12  # flat from landing to lift-off
    motion = rebuild(s, pattern, {j: pattern.columns[j] for j in JOINTS})
    for column in ["hip_x", "hip_y", "trunk_theta"] + [f"{n}_{c}" for n in SEGMENT_NAMES for c in ("x", "y")]:
        assert motion.columns[column] == pytest.approx(pattern.columns[column], abs=1e-11), column  # round-off
    assert motion.min_sole_height > -1e-12 and motion.max_slip < 1e-12
    for leg in ("r", "l"):  # the rear foot supports until it lifts, as planned
        assert np.mean((motion.contact[leg] != SWING) == (pattern.contact[leg] != SWING)) > 0.999
    evaluated = (motion.columns["evaluated"] > 0) & (pattern.columns["evaluated"] > 0)
    off = np.abs(motion.columns["margin"][evaluated] - pattern.columns["margin"][evaluated]) > 1e-9
    assert off.sum() <= 4  # the odd sample where the plan's clock and the motion cut a phase one apart


def test_the_walk_from_rest_the_plans_own_joints_give_the_plan_back():
    """The paper's rolling-foot gait from rest (the front foot standing flat in the first double
    support, the rear one flat in the last, a ramped clock): the fast path rebuilds it."""
    s = setup(load(ROOT / "scenarios" / "paper.yaml", ["gait.cycles=4"]))
    pattern = pattern_of(s, 0.025, 0.015)
    motion = rebuild(s, pattern, {j: pattern.columns[j] for j in JOINTS})
    for column in ["hip_x", "hip_y", "trunk_theta"] + [f"{n}_{c}" for n in SEGMENT_NAMES for c in ("x", "y")]:
        assert motion.columns[column] == pytest.approx(pattern.columns[column], abs=1e-10), column  # round-off
    both = (motion.columns["evaluated"] > 0) & (pattern.columns["evaluated"] > 0)
    assert (np.abs(motion.columns["margin"] - pattern.columns["margin"])[both] > 1e-9).sum() <= 6
    assert motion.min_sole_height > -1e-12 and motion.max_slip < 1e-12


def test_flat_feet_the_delayed_chain_stays_on_the_floor_where_the_plant_walks(flat_walk, tmp_path):
    """The paper's delay on flat feet: the fast path keeps every sole within 1 mm of the floor, its
    default (the chain) and one joint at a time (whose rebuilt chain put one 38 mm under when it
    took the front heel for the rear foot's), and the full co-simulation walks the same pattern to
    its end."""
    from cosim.pipeline import run_simulation
    from cosim.filter import absolute_fmus, evaluate_candidate
    from cosim.filter.candidate import context_for

    s, pattern = flat_walk
    for judge in ("auto", "standalone"):
        sc = load(ROOT / "scenarios" / "flat.yaml", [f"filter.real_trajectory={judge}"])
        assert context_for(absolute_fmus(sc.data), sc.source).real_trajectory == \
            ("chain" if judge == "auto" else "standalone")
        fast = evaluate_candidate(absolute_fmus(sc.data), sc.source, 0.01, 0.01)
        assert fast.min_sole_height_m >= -1e-3, (judge, fast)
    sim = run_simulation(load(ROOT / "scenarios" / "flat.yaml", ["plant.gif=false"]), tmp_path, 0.01, 0.01, frames=False)
    assert sim.run.result.completed and sim.summary["simulation"]["walked_distance_m"] > \
        0.9 * sim.summary["simulation"]["planned_distance_m"]


# ---------------------------------------------------------------- contact band, resting, kinks

def _agreement_gait(model: str, tc: float, dsf: float = 0.2, extra=()):
    """One of benchmarks/agreement.py's gaits: flat feet, 6 cm steps, 2 steps from rest; the fast
    path one joint at a time (its construction is what these tests are about)."""
    return load(ROOT / "scenarios" / f"paper_{model}.yaml",
                [f"gait.cycle_time={tc}", "gait.step_length=0.06", f"gait.double_support_fraction={dsf}",
                 "gait.feet=flat", "gait.cycles=2", "plant.gif=false", "filter.real_trajectory=standalone", *extra])


def _fast(scenario, xed, xsd):
    from cosim.filter import absolute_fmus
    from cosim.filter.candidate import CandidateResult, _evaluate, context_for

    result = CandidateResult(xed, xsd)
    detail = _evaluate(context_for(absolute_fmus(scenario.data), scenario.source), result)
    return result, detail.real_motion


def test_a_lagging_walk_from_rest_ends_standing_on_both_feet():
    """The paper's first-order lag at Tc 6 s: the lagging leg brings the last swing foot down
    slower and slower, so it never touches, and the walk ends with it a hair above the floor.  The
    robot ends standing on both feet: that foot supports (it did not, and the ZMP ahead of the
    stance toe read 4.9 mm outside).  Whether this candidate walks is the judges' matter (the full
    co-simulation's robot falls, docs/results/agreement.md); the end's support is the construction's."""
    from cosim.model.kinematics import foot_point, heel_local, toe_local
    from cosim.model.real_motion import LANDING
    from cosim.model.setup import setup

    scenario = _agreement_gait("lag", 6.0, 0.3)
    result, motion = _fast(scenario, 0.03, 0.015)
    assert result.min_sole_height_m >= -1e-3, result
    last = slice(-500, None)  # the last half second: standing
    assert motion["contact_r"][last].all() and motion["contact_l"][last].all()
    body = setup(scenario).body
    ankle = np.stack([motion["ankle_l_x"], motion["ankle_l_y"]])
    pitch = motion["foot_l_theta"]
    low = np.minimum(foot_point(ankle, pitch, heel_local(body))[1], foot_point(ankle, pitch, toe_local(body))[1])
    assert 0 < low[-1] < LANDING  # the last swing foot a hair above the floor: the band, supporting


def test_a_swing_foot_a_hair_above_the_floor_takes_the_robot_where_the_stance_foot_cannot():
    """The lag at Tc 6 s, (xed, xsd) = (3, 0) cm: the last swing foot came down to within LANDING
    and hung there for seconds while the robot stood on the other foot with its ZMP ahead of that
    toe (the windowed margin read -14.6 mm; the full co-simulation's robot stands on both feet).
    A foot within LANDING while the stance foot alone does not hold the robot lands: no sample of
    single support has the swing foot within LANDING and the ZMP off the stance sole."""
    from cosim.model.kinematics import foot_point, heel_local, toe_local
    from cosim.model.real_motion import LANDING
    from cosim.model.setup import setup

    scenario = _agreement_gait("lag", 6.0, 0.2)
    _, motion = _fast(scenario, 0.03, 0.0)
    body = setup(scenario).body
    ev = motion["evaluated"] > 0
    outside = (motion["zmp_x"] < motion["support_min_x"]) | (motion["zmp_x"] > motion["support_max_x"])
    for stance, swing in (("r", "l"), ("l", "r")):
        alone = (motion[f"contact_{stance}"] > 0) & (motion[f"contact_{swing}"] == 0)
        ankle = np.stack([motion[f"ankle_{swing}_x"], motion[f"ankle_{swing}_y"]])
        pitch = motion[f"foot_{swing}_theta"]
        low = np.minimum(foot_point(ankle, pitch, heel_local(body))[1], foot_point(ankle, pitch, toe_local(body))[1])
        hung = alone & ev & (low <= LANDING) & outside
        # a sample or two where the foot enters the band (Eq 6's ZMP of the pose a sample late)
        assert hung.sum() <= 2, (stance, motion["time"][hung][:5])


def test_dc_motors_press_the_rear_foot_into_the_floor_and_the_robot_rests_on_both():
    """The DC motors on flat feet at Tc 12 s: the rebuilt chain pressed the rear foot's toe 1.3 mm
    into the floor while the front foot stood flat (and the fast path rejected the candidate); the
    robot rests on one end of each foot instead, no sole below the floor, and the Eq 6 ZMP has no
    spike where the resting begins (a kink starts a contact phase).  The full co-simulation walks
    the same candidate."""
    from cosim.filter import absolute_fmus, evaluate_candidate

    result, motion = _fast(_agreement_gait("dc", 12.0), 0.015, 0.0)
    assert result.min_sole_height_m >= -1e-3 and result.margin_real_m > 0, result
    ev = motion["evaluated"] > 0
    assert np.abs(motion["zmp_x"][ev] - motion["hip_x"][ev]).max() < 0.1  # no kink spike (one read 0.4 m)
    sc = _agreement_gait("dc", 12.0, extra=["filter.real_trajectory=plant"])
    plant = evaluate_candidate(absolute_fmus(sc.data), sc.source, 0.015, 0.0)
    assert plant.status.value == "stable", plant.reason


def test_a_kink_starts_a_phase_and_a_smooth_curve_does_not():
    from cosim.model.real_motion import _kinks

    t = np.arange(200) * 1e-3
    smooth = np.vstack([0.1 * t ** 2, 0.2 + 0.01 * np.sin(t)])
    kinked = np.vstack([np.where(t < 0.1, 0.0, 0.2 * (t - 0.1)), np.full_like(t, 0.2)])  # a rate jump at sample 100
    assert _kinks([100, 150], smooth, 0.01 * t) == []
    assert _kinks([100, 150], kinked, np.zeros_like(t)) == [100]
    assert _kinks([100], kinked[:, ::-1], np.zeros_like(t)) == [100]  # mirrored in time: the same kink (200-1-100 = 99..100)


def test_a_chain_out_of_shape_rocks_back_onto_the_rear_foot_while_the_zmp_is_behind_the_front_heel(flat_walk):
    """The flat-footed first double support from rest, the rear knee bent by a hair more than
    planned (a chain out of shape: with the front foot flat the rear one would hover above the
    floor, and lift off later as the pattern goes on): the robot rests where its ZMP is.  While
    that is behind the front heel, the rear foot stays on the floor and supports, and the ZMP
    stays in the support; kept flat on the front foot alone, the ZMP would be behind its heel."""
    s, pattern = flat_walk
    t = pattern.time
    rear, front = "r", "l"  # the start pose's legs
    joints = {j: pattern.columns[j].copy() for j in JOINTS}
    joints[f"knee_{rear}"] += 2e-4 * np.clip(t / 0.5, 0, 1)  # rad
    motion = rebuild(s, pattern, joints)
    c = motion.columns
    early = (t > 0.1) & (t < 3.0)  # the first double support
    front_heel = c[f"ankle_{front}_x"] - s.body.heel_to_ankle
    assert np.all(c["zmp_x"][early] < front_heel[early] - 5e-3)

    def lowest(leg):
        pitch = c[f"foot_{leg}_theta"]
        return np.minimum(*(c[f"ankle_{leg}_y"] + x * np.sin(pitch) - s.body.ankle_height * np.cos(pitch)
                            for x in (-s.body.heel_to_ankle, s.body.ankle_to_toe)))

    assert np.abs(lowest(rear)[early]).max() < 1e-9  # the rear foot rests on the floor
    assert lowest(front)[early].min() > -1e-9  # and neither is pressed into it
    assert np.all(motion.contact[rear][early] != SWING)
    evaluated = early & (c["evaluated"] > 0)
    assert c["margin"][evaluated].min() > 5e-3


def test_a_lagging_chain_rocks_back_onto_the_rear_foot_in_the_first_double_support():
    """The paper's first-order lag on flat feet at Tc 12 s, from rest: the lagging chain lifts the
    rear foot a hair while the ZMP is still over it, behind the front heel, and lifts it past the
    contact band only seconds later.  The robot rests on the rear foot meanwhile (it did not: the
    rear foot lost its support back to the start, and the ZMP read 18.8 mm outside the front foot),
    so over that first double support the walk's ZMP (the verdict's running median) stays inside by
    the verdict's margin.  The walk fails at its end (20.5 s), where the full co-simulation's does
    (20.48 s, on an edge: docs/results/agreement.md)."""
    from cosim.model.verdict import margin_holds, windowed_margin

    scenario = _agreement_gait("lag", 12.0)
    result, motion = _fast(scenario, 0.0, 0.0)
    assert result.min_sole_height_m >= -1e-3, result
    t = motion["time"]
    first = (t > 0.1) & (t < 7.0)  # the first double support (the robot stands on both feet)
    assert motion["contact_r"][first].all() and motion["contact_l"][first].all()
    upto = t < 7.0
    inside, _ = windowed_margin(t[upto], motion["zmp_x"][upto], motion["support_min_x"][upto],
                                motion["support_max_x"][upto], setup(scenario).run_up, motion["evaluated"][upto],
                                "the real motion's ZMP")
    assert margin_holds(inside), inside
    assert not margin_holds(result.margin_real_m)


def test_a_rear_toe_hovering_beside_the_stance_heel_does_not_land_through_the_floor():
    """The lag at Tc 12 s with 30 % double support: at the end of the walk the lagging rear foot
    hovers 2 mm above the floor, its toe beside the stance heel, and comes closest and rises again.
    Landing it there would turn the robot about the stance toe and put the stance heel 1.7 mm into
    the floor, or about two points a millimetre apart (it read 55.7 mm under): it does not land,
    and every sole stays within the tolerance."""
    result, motion = _fast(_agreement_gait("lag", 12.0, 0.3), 0.0, 0.0)
    assert result.min_sole_height_m >= -1e-3, result
    assert motion["lowest_sole_y"].min() >= -1e-3


@pytest.mark.xfail(strict=True, raises=AssertionError,
                   reason="a known fault of the rest rule, measured and not yet fixed (docs/judges.md, 'Known faults "
                          "of this rule'): a rest is held until the ZMP of the sample before has passed its edge, and "
                          "a new rest is judged across the jump to it")
def test_a_rest_is_held_while_the_zmp_the_walk_is_judged_by_is_over_it():
    """The lag at Tc 6 s, (xed, xsd) = (1.5, 0) cm rocks between rests in its flat-footed double
    supports; the full co-simulation walks it (docs/results/agreement.md).  A construction that
    judged each rest by the ZMP the walk is judged by would have no judged sample with the ZMP off
    the support.  This one has some, some by metres: the rule judges a new rest by a stencil across
    the jump to it and holds a rest a sample too long.  Judging rests by the motion on them (3a519ed)
    passes this test and was reverted (docs/notes/judges-measurements.md): strict, so that a fix
    that passes it says so."""
    from cosim.model.setup import setup

    scenario = _agreement_gait("lag", 6.0, 0.2)
    _, motion = _fast(scenario, 0.015, 0.0)
    judged = (motion["evaluated"] > 0) & (motion["time"] >= setup(scenario).run_up)
    margin = motion["margin"][judged]  # the ZMP's signed distance inside the support (zmp.stability_margin)
    assert (margin >= -1e-9).all(), motion["time"][judged][margin < -1e-9][:5]
