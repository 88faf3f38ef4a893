"""Inverse kinematics, the sampled pattern and its support polygon."""

import numpy as np
import pytest

from cosim.model.kinematics import UnreachableError, down, leg_inverse_kinematics, segment_orientations
from cosim.model.motion import FLAT, SWING, TOE
from cosim.model.pattern import generate_pattern

TRACE_COLUMNS = (
    ["time", "hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l"]
    + [f"{s}_{c}" for s in ("trunk", "thigh_r", "shank_r", "foot_r", "thigh_l", "shank_l", "foot_l")
       for c in ("x", "y", "theta")]
    + ["hip_x", "hip_y", "ankle_r_x", "ankle_r_y", "ankle_l_x", "ankle_l_y",
       "zmp_x", "support_min_x", "support_max_x", "margin", "evaluated"])


def test_ik_round_trip():
    rng = np.random.default_rng(0)
    hip = np.zeros((2, 200))
    ankle = np.stack([rng.uniform(-0.08, 0.08, 200), rng.uniform(-0.17, -0.08, 200)])
    thigh, shank = leg_inverse_kinematics(hip, ankle, 0.098, 0.0984)
    reached = hip + 0.098 * down(thigh) + 0.0984 * down(shank)
    assert reached == pytest.approx(ankle, abs=1e-12)
    assert np.all(thigh - shank > 0)  # the knee bends forward


def test_unreachable_is_an_error_not_nan():
    hip = np.zeros((2, 3))
    ankle = np.array([[0.0, 0.0, 0.0], [-0.1, -0.3, -0.1]])
    with pytest.raises(UnreachableError, match=r"t = 0\.0010 s"):
        leg_inverse_kinematics(hip, ankle, 0.098, 0.0984, time=np.array([0, 0.001, 0.002]), leg="r")


def test_pattern_columns_and_values(paper_gait, paper_body):
    p = generate_pattern(paper_body, paper_gait, 0.025, 0.015, 2.5, 1000, "feet", "mid_stride")
    assert list(p.columns) == TRACE_COLUMNS
    assert len(p.time) == 7501
    for name, values in p.columns.items():
        assert np.all(np.isfinite(values)), name
    # joint angles and segment orientations agree (hip = thigh - trunk, etc.)
    legs = segment_orientations(p.columns["trunk_theta"], {j: p.columns[j] for j in TRACE_COLUMNS[1:7]})
    assert legs["r"]["shank"] == pytest.approx(p.columns["shank_r_theta"])
    # feet: right in toe roll at the start, left flat in single support
    assert p.contact["r"][100] == TOE and p.contact["l"][1000] == FLAT and p.contact["r"][1000] == SWING
    # a stable paper pattern: positive margin (computed, not asserted from the paper)
    margin, when = p.min_margin()
    assert margin == pytest.approx(p.margin.min()) and 0 <= when <= 7.5


def test_single_support_polygon_is_the_support_foot(paper_gait, paper_body):
    p = generate_pattern(paper_body, paper_gait, 0.025, 0.015, 2.5, 1000, start="mid_stride")
    i = 1500  # right foot swinging, left flat at x = Ds
    lo, hi = p.columns["support_min_x"][i], p.columns["support_max_x"][i]
    assert lo == pytest.approx(0.12 - paper_body.heel_to_ankle)
    assert hi == pytest.approx(0.12 + paper_body.ankle_to_toe)


def test_contact_points_polygon_is_stricter(paper_gait, paper_body):
    feet = generate_pattern(paper_body, paper_gait, 0.025, 0.015, 2.5, 1000, "feet", "mid_stride")
    strict = generate_pattern(paper_body, paper_gait, 0.025, 0.015, 2.5, 1000, "contact_points", "mid_stride")
    width = lambda p: p.columns["support_max_x"] - p.columns["support_min_x"]  # noqa: E731
    assert np.all(width(strict) <= width(feet) + 1e-12)
    assert np.any(width(strict) < width(feet) - 1e-3)


def test_unreachable_candidate_raises(paper_gait, paper_body):
    import dataclasses
    tall = dataclasses.replace(paper_gait, hip_height_min=0.25, hip_height_max=0.26)
    with pytest.raises(UnreachableError):
        generate_pattern(paper_body, tall, 0.025, 0.015, 2.5, 1000)


# ---------------------------------------------------------------- support from the feet's real state

def _one_foot(body, pitch: float, code: int):
    """One foot whose lower end touches the floor at x = 0, pitched by ``pitch`` (rad, + turns the
    toe up), as support_interval takes it."""
    from cosim.model.kinematics import foot_point, heel_local, toe_local

    ankle = np.zeros((2, 1))
    heel = foot_point(ankle, np.array([pitch]), heel_local(body))
    toe = foot_point(ankle, np.array([pitch]), toe_local(body))
    lower = heel if heel[1, 0] <= toe[1, 0] else toe
    ankle = ankle - lower  # that end on the floor at x = 0
    return ({"r": ankle}, {"r": np.array([pitch])}, {"r": np.array([code])},
            foot_point(ankle, np.array([pitch]), heel_local(body))[0, 0],
            foot_point(ankle, np.array([pitch]), toe_local(body))[0, 0])


@pytest.mark.parametrize("degrees", [-20.0, -5.0, -1.5, -0.5, 0.0, 0.5, 1.5, 5.0, 20.0])
@pytest.mark.parametrize("code", [TOE, FLAT])
def test_a_foot_supports_where_it_touches_the_floor(paper_body, degrees, code):
    """``touching``: flat (under 1 degree) heel to toe, pitched only at the end on the floor, whatever
    the gait phase calls it; the paper's ``feet`` keeps heel to toe at every pitch."""
    from cosim.model.motion import FLAT_FOOT_PITCH, support_interval

    pitch = np.radians(degrees)
    ankles, pitches, contact, heel_x, toe_x = _one_foot(paper_body, pitch, code)
    lo, hi = support_interval(paper_body, ankles, pitches, contact, "touching")
    if abs(pitch) <= FLAT_FOOT_PITCH:
        assert (lo[0], hi[0]) == pytest.approx((min(heel_x, toe_x), max(heel_x, toe_x)))
        assert hi[0] - lo[0] > 0.9 * (paper_body.heel_to_ankle + paper_body.ankle_to_toe)
    else:
        assert lo[0] == pytest.approx(0.0, abs=1e-12) and hi[0] == pytest.approx(0.0, abs=1e-12)
        # toe up (pitch > 0, counter-clockwise) puts the heel on the floor, toe down the toe
        assert (heel_x if pitch > 0 else toe_x) == pytest.approx(0.0, abs=1e-12)
    lo, hi = support_interval(paper_body, ankles, pitches, contact, "feet")
    assert (lo[0], hi[0]) == pytest.approx((min(heel_x, toe_x), max(heel_x, toe_x)))


def test_a_swinging_foot_supports_nothing(paper_body):
    from cosim.model.motion import support_interval

    ankles, pitches, _, _, _ = _one_foot(paper_body, 0.0, FLAT)
    lo, hi = support_interval(paper_body, ankles, pitches, {"r": np.array([SWING])}, "touching")
    assert lo[0] == np.inf and hi[0] == -np.inf


def test_touching_is_between_the_papers_rule_and_no_wider(paper_gait, paper_body):
    """Every sample's touching polygon lies inside the paper's heel-to-toe one; in the first double
    support (the rear foot rolling on its toe, the front one landing on its heel) it is the segment
    from the rear toe to the front heel."""
    feet = generate_pattern(paper_body, paper_gait, 0.025, 0.015, 2.5, 1000, "feet", "mid_stride")
    touching = generate_pattern(paper_body, paper_gait, 0.025, 0.015, 2.5, 1000, "touching", "mid_stride")
    assert np.all(touching.columns["support_min_x"] >= feet.columns["support_min_x"] - 1e-12)
    assert np.all(touching.columns["support_max_x"] <= feet.columns["support_max_x"] + 1e-12)
    i = 300  # inside the first double support (Td = 0.6 s): both feet pitched past 1 degree
    assert abs(touching.columns["foot_r_theta"][i]) > np.radians(1) and abs(touching.columns["foot_l_theta"][i]) > np.radians(1)
    from cosim.model.kinematics import foot_point, heel_local, toe_local

    rear_toe = foot_point(np.array([touching.columns["ankle_r_x"], touching.columns["ankle_r_y"]])[:, i:i + 1],
                          touching.columns["foot_r_theta"][i:i + 1], toe_local(paper_body))[0, 0]
    front_heel = foot_point(np.array([touching.columns["ankle_l_x"], touching.columns["ankle_l_y"]])[:, i:i + 1],
                            touching.columns["foot_l_theta"][i:i + 1], heel_local(paper_body))[0, 0]
    assert touching.columns["support_min_x"][i] == pytest.approx(rear_toe)
    assert touching.columns["support_max_x"][i] == pytest.approx(front_heel)


# ---------------------------------------------------------------- non-finite samples

def test_a_phase_that_begins_at_the_last_sample_gives_a_finite_margin(paper_body):
    """At double support 0.5 of 2.5 steps the right foot's swing begins at the pattern's last
    sample: a phase of one sample, an instant with no Eq 6 value, which the margin leaves out by
    name (the ``evaluated`` column) rather than reading NaN as a verdict."""
    from pathlib import Path

    from cosim.model.setup import pattern_of, setup
    from cosim.model.zmp import phase_starts
    from cosim.scenario import load

    s = setup(load(Path(__file__).resolve().parents[1] / "scenarios" / "paper.yaml",
                   ["gait.double_support_fraction=0.5", "gait.start=mid_stride"]))
    p = pattern_of(s, 0.025, 0.015)
    assert phase_starts(p.contact)[-1] == len(p.time) - 1  # the case: a phase of one sample at the end
    assert p.columns["evaluated"].tolist() == [1.0] * (len(p.time) - 1) + [0.0]  # that sample is an instant
    assert np.all(np.isfinite(p.columns["zmp_x"][:-1])) and np.isnan(p.columns["zmp_x"][-1])
    margin, when = p.min_margin()
    assert np.isfinite(margin) and margin == pytest.approx(np.min(p.margin[:-1])) and when < p.time[-1]


def test_a_nan_margin_is_an_error_naming_its_time(paper_gait, paper_body):
    from cosim.model.motion import margin_after_settling
    from cosim.model.zmp import NonFiniteSample

    p = generate_pattern(paper_body, paper_gait, 0.025, 0.015, 2.5, 1000)
    p.columns["zmp_x"][1234] = np.nan
    with pytest.raises(NonFiniteSample, match=r"the planned ZMP \(Eq 6\) is not finite \(nan\) at t = 1\.234 s"):
        p.min_margin()
    margin = p.margin.copy()
    margin[4321] = np.nan
    with pytest.raises(NonFiniteSample, match=r"t = 4\.321 s"):
        margin_after_settling(p.time, margin, 0.6)
    assert margin_after_settling(p.time, p.margin, 0.6) == pytest.approx(p.margin[600:].min())


# ---------------------------------------------------------------- a walk from rest to rest

@pytest.mark.parametrize("name", ["paper.yaml", "flat.yaml"])  # rolling feet, flat feet
def test_the_walk_starts_and_ends_standing_with_both_feet_flat_and_no_rate(name):
    """From rest: every joint's rate and the hip's are zero at both ends, both feet flat on the
    floor; three steps (cycles 2.5) on the ramped clock; the periodic steps in between unchanged."""
    from pathlib import Path

    from cosim.model.body import JOINTS
    from cosim.model.pattern import walk_duration
    from cosim.model.setup import pattern_of, setup
    from cosim.scenario import load

    scenario = load(Path(__file__).resolve().parents[1] / "scenarios" / name)
    p = pattern_of(setup(scenario), scenario.xed, scenario.xsd)
    c, dt = p.columns, p.time[1] - p.time[0]
    tc, ds = scenario["gait"]["cycle_time"], scenario["gait"]["step_length"]
    assert p.time[-1] == pytest.approx(walk_duration(scenario["gait"])) == pytest.approx(3 * tc + 0.2 * tc + tc)
    for name in list(JOINTS) + ["hip_x", "hip_y"]:
        assert abs(c[name][1] - c[name][0]) / dt < 1e-6 and abs(c[name][-1] - c[name][-2]) / dt < 1e-6, name
    for leg in ("r", "l"):
        for k in (0, -1):
            assert abs(c[f"foot_{leg}_theta"][k]) < 1e-12 and p.contact[leg][k] == FLAT
            assert c[f"ankle_{leg}_y"][k] == pytest.approx(c[f"ankle_{leg}_y"][0])  # on the floor
    # in the middle, the steps are the periodic pattern's own: the hip passes Ds per Tc
    mid = (p.time > 1.5 * tc) & (p.time < 2.5 * tc)
    assert np.ptp(c["hip_x"][mid]) == pytest.approx(ds, rel=0.02)


def test_the_plant_starts_from_the_plans_first_state():
    """The co-simulation releases the robot in the pattern's first pose at the pattern's first
    rates: from rest, zero rates, and the same joint angles as the plan."""
    from pathlib import Path

    from cosim.master.reference import Reference
    from cosim.model.body import JOINTS
    from cosim.model.setup import pattern_of, setup
    from cosim.scenario import load

    s = setup(load(Path(__file__).resolve().parents[1] / "scenarios" / "flat.yaml"))
    p = pattern_of(s, 0.01, 0.01)
    ref = Reference.from_pattern(p, 2.5e-4)
    assert np.abs(ref.qd[0]).max() < 1e-6 and np.abs(ref.base_rate[0]).max() < 1e-6
    assert ref.q[0] == pytest.approx(np.array([p.columns[j][0] for j in JOINTS]))
