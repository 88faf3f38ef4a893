"""Table I for H = 0.4 m, M = 1 kg, computed by hand from Winter's fractions."""

import numpy as np
import pytest

from cosim.model.body import SEGMENT_NAMES, body_model
from cosim.model.gait import filtered_motion

H, M = 0.40, 1.0


def test_masses_sum_to_body_mass(paper_body):
    assert paper_body.masses().sum() == pytest.approx(M, rel=1e-12)


def test_lengths_by_hand(paper_body):
    b = paper_body
    assert b.thigh_length == pytest.approx((0.530 - 0.285) * H)  # 0.098 m
    assert b.shank_length == pytest.approx((0.285 - 0.039) * H)  # 0.0984 m
    assert b.leg_length == pytest.approx(0.491 * H)
    assert b.trunk_length == pytest.approx((0.818 - 0.530) * H)
    assert b.foot_length == pytest.approx(0.152 * H)


def test_ankle_height_erratum(paper_body):
    # the paper prints Lan = .39H = 0.156 m, taller than the shank; Winter's is 0.039H
    assert paper_body.ankle_height == pytest.approx(0.0156)
    assert paper_body.ankle_height < paper_body.leg_length / 10


def test_inertias_by_hand(paper_body):
    seg = paper_body.segments
    assert seg["thigh_r"].inertia == pytest.approx(0.100 * M * (0.323 * 0.098) ** 2, rel=1e-12)
    assert seg["shank_l"].inertia == pytest.approx(0.0465 * M * (0.302 * 0.0984) ** 2, rel=1e-12)
    assert seg["foot_r"].inertia == pytest.approx(0.0145 * M * (0.475 * 0.0608) ** 2, rel=1e-12)
    trunk = 0.678 * M * (0.496 * 0.1152) ** 2
    assert seg["trunk"].inertia == pytest.approx(trunk, rel=1e-12)
    # the paper's 1.142 Ltr is not about the CoM: it would give 5.3 times this
    assert 0.678 * M * (1.142 * 0.1152) ** 2 / seg["trunk"].inertia == pytest.approx(5.30, abs=0.01)


def test_trunk_radius_1142_is_not_about_an_end_of_the_segment():
    # parallel axis theorem on Winter's HAT (CoM 0.626 from the hip, rg 0.496 about the CoM)
    about_hip = np.hypot(0.496, 0.626)
    about_shoulder = np.hypot(0.496, 0.374)
    assert about_hip == pytest.approx(0.798, abs=1e-3)
    assert about_shoulder == pytest.approx(0.621, abs=1e-3)
    assert min(abs(1.142 - about_hip), abs(1.142 - about_shoulder)) > 0.3


def test_scales_with_height_and_mass():
    a, b = body_model(0.4, 1.0), body_model(0.8, 3.0)
    assert b.leg_length == pytest.approx(2 * a.leg_length)
    assert b.masses() == pytest.approx(3 * a.masses())
    assert b.inertias() == pytest.approx(3 * 4 * a.inertias())
    assert list(a.table().segment) == list(SEGMENT_NAMES)


def test_heel_to_ankle_fraction_matches_the_markers():
    m = filtered_motion()
    heel, ankle, toe = m.xy("heel")[:, 0], m.xy("ankle")[:, 0], m.xy("toe")[:, 0]
    stance = (m.time > 0.45) & (m.time < 0.8)  # right foot flat (Winter Table A.1)
    measured = np.mean((ankle - heel)[stance] / (toe - heel)[stance])
    assert measured == pytest.approx(0.26, abs=0.01)


def test_rejects_nonpositive():
    with pytest.raises(ValueError):
        body_model(-0.4, 1.0)
