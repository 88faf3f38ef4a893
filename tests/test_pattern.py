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
       "zmp_x", "support_min_x", "support_max_x", "margin"])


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
    p = generate_pattern(paper_body, paper_gait, 0.025, 0.015, 2.5, 1000)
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
    p = generate_pattern(paper_body, paper_gait, 0.025, 0.015, 2.5, 1000)
    i = 1500  # right foot swinging, left flat at x = Ds
    lo, hi = p.columns["support_min_x"][i], p.columns["support_max_x"][i]
    assert lo == pytest.approx(0.12 - paper_body.heel_to_ankle)
    assert hi == pytest.approx(0.12 + paper_body.ankle_to_toe)


def test_contact_points_polygon_is_stricter(paper_gait, paper_body):
    feet = generate_pattern(paper_body, paper_gait, 0.025, 0.015, 2.5, 1000, "feet")
    strict = generate_pattern(paper_body, paper_gait, 0.025, 0.015, 2.5, 1000, "contact_points")
    width = lambda p: p.columns["support_max_x"] - p.columns["support_min_x"]  # noqa: E731
    assert np.all(width(strict) <= width(feet) + 1e-12)
    assert np.any(width(strict) < width(feet) - 1e-3)


def test_unreachable_candidate_raises(paper_gait, paper_body):
    import dataclasses
    tall = dataclasses.replace(paper_gait, hip_height_min=0.25, hip_height_max=0.26)
    with pytest.raises(UnreachableError):
        generate_pattern(paper_body, tall, 0.025, 0.015, 2.5, 1000)
