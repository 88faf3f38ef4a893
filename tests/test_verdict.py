"""The one stability verdict of a simulated walk (cosim.model.verdict), on synthetic traces whose
answer is known, and on walks of the plant that fall and that do not."""

import numpy as np
import pytest

from cosim.model.body import JOINTS, LEGS
from cosim.model.kinematics import segment_orientations
from cosim.model.verdict import (MIN_MARGIN, SLIP_LIMIT, TILT_LIMIT, WINDOW, margin_holds, running_median,
                                  supporting_foot_tilt, walk_verdict, windowed_margin)
from cosim.model.zmp import NonFiniteSample

RATE = 1000.0


def _walk(seconds=2.0):
    """A flat double stance on feet from x = -0.05 to 0.05 m, the ZMP at 0: 50 mm of margin."""
    t = np.arange(int(seconds * RATE) + 1) / RATE
    n = len(t)
    table = {"time": t}
    for j in JOINTS:
        table[f"{j}_ref"] = np.full(n, 0.1 if j.startswith("knee") else 0.0)
    planned = segment_orientations(np.zeros(n), {j: table[f"{j}_ref"] for j in JOINTS})
    motion = {"zmp_x": np.zeros(n), "support_min_x": np.full(n, -0.05), "support_max_x": np.full(n, 0.05)}
    for leg, x in (("r", -0.05), ("l", 0.0)):
        table[f"contact_{leg}_xmin"], table[f"contact_{leg}_xmax"] = np.full(n, x), np.full(n, x + 0.05)
        table[f"contact_{leg}_fy"] = np.full(n, 4.9)
        motion[f"contact_{leg}"] = np.ones(n)
        motion[f"foot_{leg}_theta"] = planned[leg]["foot"].copy()
    return table, motion


def test_a_steady_stance_is_stable_with_its_margin():
    table, motion = _walk()
    v = walk_verdict(table, motion, True, "", 0.1)
    assert v.stable and v.reason == "" and v.margin_m == pytest.approx(0.05) and v.min_margin_m == pytest.approx(0.05)
    assert v.max_tilt_rad == pytest.approx(0.0, abs=1e-12) and v.max_slip_m == 0.0


def test_an_impact_spike_does_not_decide_but_a_lasting_excursion_does():
    table, motion = _walk()
    spike = (table["time"] >= 1.0) & (table["time"] < 1.0 + 0.4 * WINDOW)  # shorter than half the window
    motion["zmp_x"][spike] = 0.2
    v = walk_verdict(table, motion, True, "", 0.1)
    assert v.stable and v.min_margin_m == pytest.approx(-0.15) and v.margin_m == pytest.approx(0.05)
    lasting = (table["time"] >= 1.0) & (table["time"] < 1.0 + 2 * WINDOW)
    motion["zmp_x"][lasting] = 0.2
    v = walk_verdict(table, motion, True, "", 0.1)
    assert not v.stable and v.margin_m == pytest.approx(-0.15) and "leaves the support polygon by 150.00 mm" in v.reason


@pytest.mark.parametrize("edge", [-0.05, 0.05])  # the heel a walk rocks back onto, the toe it tips over
@pytest.mark.parametrize("offset", [-0.3e-3, -2e-6, 0.0, 2e-6, 0.3e-3])
def test_a_zmp_resting_on_an_edge_is_unstable_whichever_side_of_it_by_a_hair(edge, offset):
    """A ZMP on the edge a foot turns about, by the few tenths of a millimetre either judge
    makes of it (the plant past the pivot, the fast path's rest micrometres inside), is a foot
    rocking: unstable, at the heel and (mirrored) at the toe alike; the same walk with its ZMP
    MIN_MARGIN inside that edge is stable."""
    table, motion = _walk()
    inward = -np.sign(edge)
    rocking = (table["time"] >= 1.0) & (table["time"] < 1.0 + 4 * WINDOW)
    motion["zmp_x"][rocking] = edge + inward * offset
    v = walk_verdict(table, motion, True, "", 0.1)
    assert not v.stable and v.margin_m == pytest.approx(offset, abs=1e-12)
    assert ("leaves the support polygon" if offset < 0 else "comes within") in v.reason
    motion["zmp_x"][rocking] = edge + inward * MIN_MARGIN
    v = walk_verdict(table, motion, True, "", 0.1)
    assert v.stable and v.margin_m == pytest.approx(MIN_MARGIN, abs=1e-12)


def test_the_margin_rule_is_one_threshold_and_nan_never_holds():
    assert margin_holds(MIN_MARGIN) and margin_holds(0.05)
    assert not margin_holds(np.nextafter(MIN_MARGIN, 0.0)) and not margin_holds(0.0) and not margin_holds(-0.01)
    assert not margin_holds(float("nan")) and not margin_holds(float("-inf"))


def test_a_fall_is_unstable_whatever_the_margin():
    table, motion = _walk()
    v = walk_verdict(table, motion, False, "fallen at t = 1.310 s: trunk pitch 57 deg", 0.1)
    assert not v.stable and not v.completed and v.reason.startswith("fallen at t = 1.310 s")


@pytest.mark.parametrize("leg", LEGS)
def test_a_tipping_foot_is_unstable(leg):
    table, motion = _walk()
    motion[f"foot_{leg}_theta"][1500:] += 1.5 * TILT_LIMIT
    v = walk_verdict(table, motion, True, "", 0.1)
    assert not v.stable and "tips 7.5 deg" in v.reason and v.max_tilt_rad == pytest.approx(1.5 * TILT_LIMIT)
    table[f"contact_{leg}_fy"][1500:] = 1.0  # a lightly loaded foot (landing) may turn as it likes ...
    assert walk_verdict(table, motion, True, "", 0.1).stable
    table[f"contact_{leg}_fy"][1500:] = 4.9
    motion[f"contact_{leg}"][1500:] = 0  # ... and so may a swinging one
    assert walk_verdict(table, motion, True, "", 0.1).stable


def test_a_sliding_foot_is_unstable_and_a_new_footing_is_not_a_slide():
    table, motion = _walk()
    drift = np.clip((table["time"] - 1.0) * 0.05, 0, None)  # 5 cm/s from t = 1 s
    table["contact_r_xmin"] = table["contact_r_xmin"] + drift
    table["contact_r_xmax"] = table["contact_r_xmax"] + drift
    v = walk_verdict(table, motion, True, "", 0.1)
    assert not v.stable and "slides" in v.reason and v.max_slip_m == pytest.approx(0.05, abs=1e-6)
    table, motion = _walk()
    table["contact_r_xmin"][1000:1010] = np.nan  # lifted ...
    table["contact_r_xmax"][1000:1010] = np.nan
    table["contact_r_xmin"][1010:] += 0.1  # ... and set down 10 cm further on
    table["contact_r_xmax"][1010:] += 0.1
    v = walk_verdict(table, motion, True, "", 0.1)
    assert v.stable and v.max_slip_m < SLIP_LIMIT


def test_no_foot_on_the_floor_is_unstable_and_a_nan_is_an_error():
    table, motion = _walk()
    motion["support_min_x"][1200:1300], motion["support_max_x"][1200:1300] = np.inf, -np.inf
    v = walk_verdict(table, motion, True, "", 0.1)
    assert not v.stable and v.reason.startswith("no foot is on the floor at t = 1.2")
    table, motion = _walk()
    motion["zmp_x"][777] = np.nan
    with pytest.raises(NonFiniteSample, match=r"the simulated ZMP \(Eq 6\) is not finite \(nan\) at t = 0\.777 s"):
        walk_verdict(table, motion, True, "", 0.1)


def test_the_running_median_is_time_shift_and_mirror_invariant():
    rng = np.random.default_rng(3)
    t = np.arange(500) / RATE
    z = rng.normal(size=500)
    m = running_median(t, z)
    assert running_median(t + 7.0, z) == pytest.approx(m)
    assert running_median(t, -z) == pytest.approx(-m)
    assert running_median(t, np.full(500, 0.3)) == pytest.approx(np.full(500, 0.3))


def test_a_foot_rocking_from_heel_to_toe_is_not_a_slide():
    """The loaded point jumps from the heel's sphere to the toe's (a foot length) and back: no slide."""
    table, motion = _walk()
    heel, toe = table["contact_r_xmin"][0], table["contact_r_xmax"][0]
    for k in range(1000, 1500):
        table["contact_r_xmin"][k] = table["contact_r_xmax"][k] = heel if (k // 50) % 2 else toe
    v = walk_verdict(table, motion, True, "", 0.1)
    assert v.stable and v.max_slip_m < 1e-12


def test_the_fast_paths_tilt_counts_only_supporting_feet_and_keeps_a_time_shift():
    """A rebuilt motion whose supporting foot turns 6 deg from its plan while the swing foot turns 30:
    the tilt is the supporting foot's (the fast path has no forces: a foot supports by its contact
    code), and a common time shift moves only the time it reports."""
    t = np.arange(1001) / RATE
    planned = {f"foot_{leg}_theta": np.full_like(t, 0.1) for leg in LEGS}
    motion = {"time": t, "contact_r": np.ones_like(t), "contact_l": np.zeros_like(t),
              "foot_r_theta": 0.1 + np.radians(6.0) * np.sin(np.pi * t), "foot_l_theta": np.full_like(t, 0.1 + np.radians(30))}
    tilt = supporting_foot_tilt(planned, motion, np.ones_like(t, bool))
    assert tilt.max_rad == pytest.approx(np.radians(6.0)) and tilt.time_s == pytest.approx(0.5)
    assert tilt.max_rad > TILT_LIMIT
    shifted = supporting_foot_tilt(planned, dict(motion, time=t + 3.0), np.ones_like(t, bool))
    assert shifted.max_rad == tilt.max_rad and shifted.time_s == pytest.approx(3.5)
    assert supporting_foot_tilt(planned, motion, t > 0.9).max_rad < np.radians(6.0) * np.sin(0.1 * np.pi) + 1e-12
    motion["contact_r"][:] = 0  # no foot supports: nothing tilts
    assert supporting_foot_tilt(planned, motion, np.ones_like(t, bool)).max_rad == 0.0


def test_the_windowed_margin_is_the_verdicts_and_ignores_a_spike_shorter_than_half_its_window():
    table, motion = _walk()
    t = table["time"]
    spike = (t > 1.0) & (t < 1.0 + 0.4 * WINDOW)
    motion["zmp_x"][spike] = 0.2  # 150 mm outside, for 20 ms
    margin, _ = windowed_margin(t, motion["zmp_x"], motion["support_min_x"], motion["support_max_x"], 0.1)
    assert margin == pytest.approx(0.05)
    v = walk_verdict(table, motion, True, "", 0.1)
    assert v.stable and v.margin_m == margin and v.min_margin_m == pytest.approx(-0.15)
    motion["zmp_x"][(t > 1.0) & (t < 1.0 + 0.6 * WINDOW)] = 0.2  # 30 ms: the median follows it
    assert windowed_margin(t, motion["zmp_x"], motion["support_min_x"], motion["support_max_x"], 0.1)[0] < 0
