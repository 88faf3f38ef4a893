"""One walking pattern: trajectories, inverse kinematics, ZMP and stability margin.

Data flows one way: gait parameters and (xed, xsd) -> ankle and hip trajectories (Eq 1-5)
-> joint angles (inverse kinematics) -> segment motion -> ZMP (Eq 6) and margin.  All of it
is vectorised over the samples; nothing here keeps state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .body import LEGS, SEGMENT_NAMES, BodyModel
from .kinematics import (foot_point, heel_local, joint_angles, leg_inverse_kinematics,
                         segment_positions, toe_local)
from .trajectory import AnkleTrajectory, GaitParameters, ankle_trajectory, hip_trajectory
from .zmp import second_derivative, stability_margin, zmp_x

JOINTS = ("hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l")
# Each foot's period starts (toe roll) this many steps after t = 0: right at 0, left a step
# earlier, so that at t = 0 the left foot has just struck the ground one step ahead.
FOOT_PHASE_SHIFT_STEPS = {"r": 0.0, "l": 1.0}
# contact codes per foot
SWING, TOE, HEEL, FLAT = 0, 1, 2, 3


@dataclass(frozen=True)
class Pattern:
    """A sampled walking pattern; ``columns`` are the trace's columns (SI units)."""

    time: np.ndarray
    columns: dict[str, np.ndarray]
    contact: dict[str, np.ndarray]  # per leg: SWING / TOE / HEEL / FLAT codes

    @property
    def margin(self) -> np.ndarray:
        return self.columns["margin"]

    def min_margin(self) -> tuple[float, float]:
        i = int(np.argmin(self.margin))
        return float(self.margin[i]), float(self.time[i])


def sample_times(cycle_time: float, cycles: float, sample_rate: float) -> np.ndarray:
    n = int(round(cycles * cycle_time * sample_rate)) + 1
    return np.arange(n) / sample_rate


def foot_motion(ankle_path: AnkleTrajectory, time: np.ndarray, leg: str):
    """Ankle (3, 2, n), pitch (3, n) and contact codes (n,) of one foot in world coordinates."""
    gait = ankle_path.gait
    tc, td = gait.cycle_time, gait.double_support_time
    shifted = time + FOOT_PHASE_SHIFT_STEPS[leg] * tc
    period = np.floor(shifted / (2 * tc))
    phi = shifted - period * 2 * tc
    ankle, pitch = ankle_path.evaluate(phi)
    ankle[0, 0] += (2 * period - FOOT_PHASE_SHIFT_STEPS[leg]) * gait.step_length
    contact = np.select([phi < td, phi < tc, phi < tc + td], [TOE, SWING, HEEL], FLAT)
    contact[(contact == TOE) & (phi == 0)] = FLAT  # the instant the heel starts to rise
    return ankle, pitch, contact


SUPPORT_POLYGONS = ("feet", "contact_points")


def support_interval(body: BodyModel, ankles: dict, pitches: dict, contact: dict,
                     polygon: str = "feet"):
    """Support polygon (its x extent) from the feet touching the floor.

    ``"feet"`` (the paper's convention, the default): every foot in contact counts from its heel
    to its toe (their projections on the floor), so in double support the polygon spans both
    feet.  ``"contact_points"`` is stricter: a foot rolling over its toe or heel supports only at
    that point, a flat foot from heel to toe.
    """
    if polygon not in SUPPORT_POLYGONS:
        raise ValueError(f"support polygon must be one of {SUPPORT_POLYGONS}, got {polygon!r}")
    lo = np.full(next(iter(contact.values())).shape, np.inf)
    hi = np.full_like(lo, -np.inf)
    for leg in contact:
        heel_x = foot_point(ankles[leg], pitches[leg], heel_local(body))[0]
        toe_x = foot_point(ankles[leg], pitches[leg], toe_local(body))[0]
        c = contact[leg]
        if polygon == "feet":
            first, last = np.minimum(heel_x, toe_x), np.maximum(heel_x, toe_x)
        else:
            first = np.where(c == TOE, toe_x, heel_x)
            last = np.where(c == HEEL, heel_x, toe_x)
        on = c != SWING
        lo = np.where(on, np.minimum(lo, first), lo)
        hi = np.where(on, np.maximum(hi, last), hi)
    return lo, hi


def motion_columns(body: BodyModel, time: np.ndarray, hip: np.ndarray, trunk: np.ndarray,
                   legs: dict, contact: dict, polygon: str = "feet") -> dict[str, np.ndarray]:
    """Trace columns of a sagittal motion given by the hip path, the trunk orientation and the
    legs' segment orientations: joint angles, segment CoMs and orientations, ZMP, margin."""
    dt = float(time[1] - time[0])
    pos = segment_positions(body, hip, trunk, legs)
    cols: dict[str, np.ndarray] = {"time": time}
    cols.update(joint_angles(trunk, legs))
    orient = {"trunk": trunk}
    for leg in LEGS:
        for part in ("thigh", "shank", "foot"):
            orient[f"{part}_{leg}"] = legs[leg][part]
    for name in SEGMENT_NAMES:
        cols[f"{name}_x"], cols[f"{name}_y"] = pos[name]
        cols[f"{name}_theta"] = orient[name]
    cols["hip_x"], cols["hip_y"] = hip
    for leg in LEGS:
        cols[f"ankle_{leg}_x"], cols[f"ankle_{leg}_y"] = pos[f"ankle_{leg}"]
    x = np.stack([pos[n][0] for n in SEGMENT_NAMES])
    y = np.stack([pos[n][1] for n in SEGMENT_NAMES])
    theta = np.stack([orient[n] for n in SEGMENT_NAMES])
    zmp = zmp_x(body.masses(), body.inertias(), x, y, second_derivative(x, dt),
                second_derivative(y, dt), second_derivative(theta, dt))
    ankles = {leg: pos[f"ankle_{leg}"] for leg in LEGS}
    feet = {leg: legs[leg]["foot"] for leg in LEGS}
    lo, hi = support_interval(body, ankles, feet, contact, polygon)
    cols["zmp_x"], cols["support_min_x"], cols["support_max_x"] = zmp, lo, hi
    cols["margin"] = stability_margin(zmp, lo, hi)
    return cols


def generate_pattern(body: BodyModel, gait: GaitParameters, xed: float, xsd: float,
                     cycles: float, sample_rate: float, polygon: str = "feet") -> Pattern:
    """The pattern of (xed, xsd): trajectories, joint angles by inverse kinematics, ZMP."""
    time = sample_times(gait.cycle_time, cycles, sample_rate)
    hip = hip_trajectory(gait, xed, xsd).evaluate(time)[0]
    trunk = np.zeros_like(time)  # the pattern keeps the trunk upright
    ankle_path = ankle_trajectory(gait, body)  # both feet follow the same path, a step apart
    legs, contact = {}, {}
    for leg in LEGS:
        ankle, pitch, contact[leg] = foot_motion(ankle_path, time, leg)
        thigh, shank = leg_inverse_kinematics(hip, ankle[0], body.thigh_length, body.shank_length,
                                              time=time, leg=leg)
        legs[leg] = {"thigh": thigh, "shank": shank, "foot": pitch[0]}
    return Pattern(time=time, columns=motion_columns(body, time, hip, trunk, legs, contact, polygon),
                   contact=contact)
