"""The real motion of a pattern from its real joint angles (the filter's fast path).

The paper: "using these segment angles, the real Cartesian joint coordinates, resulted from the
SMA actuation, are calculated".  This version places the stance feet where the *pattern* puts
them (on the planned clock) and blends the hip over double support from the rear foot to the
front one; the trunk and the legs follow from the real joint angles.
"""

from __future__ import annotations

import numpy as np

from .body import JOINTS, LEGS, BodyModel
from .kinematics import down, segment_orientations
from .motion import HEEL, SWING, TOE, motion_columns
from .pattern import FOOT_PHASE_SHIFT_STEPS, Pattern
from .trajectory import GaitParameters


def _smooth(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def stance_weights(gait: GaitParameters, time: np.ndarray, contact: dict) -> dict[str, np.ndarray]:
    """How much each foot holds the robot: 1 in single support; over double support the weight
    moves smoothly from the rear (toe-rolling) foot to the front (heel-rolling) one."""
    tc, td = gait.cycle_time, gait.double_support_time
    w = {}
    for leg in LEGS:
        phi = np.mod(time + FOOT_PHASE_SHIFT_STEPS[leg] * tc, 2 * tc)
        c = contact[leg]
        w[leg] = np.select([c == SWING, c == TOE, c == HEEL], [0.0, 1 - _smooth(phi / td), _smooth((phi - tc) / td)], 1.0)
    total = w["r"] + w["l"]
    return {leg: w[leg] / np.where(total > 0, total, 1.0) for leg in LEGS}


def real_motion_from_joints(body: BodyModel, gait: GaitParameters, pattern: Pattern, joints: dict[str, np.ndarray],
                            polygon: str = "feet") -> dict[str, np.ndarray]:
    """Trace columns (as ``cosim pattern`` writes) of the motion the real joint angles make, the
    stance feet where the pattern puts them."""
    cols = pattern.columns
    weights = stance_weights(gait, pattern.time, pattern.contact)
    hip = np.zeros((2, len(pattern.time)))
    trunk = np.zeros(len(pattern.time))
    for leg in LEGS:
        foot = cols[f"foot_{leg}_theta"]
        shank = foot - joints[f"ankle_{leg}"]
        thigh = shank + joints[f"knee_{leg}"]
        ankle = np.stack([cols[f"ankle_{leg}_x"], cols[f"ankle_{leg}_y"]])
        hip_leg = ankle - body.shank_length * down(shank) - body.thigh_length * down(thigh)
        hip += weights[leg] * hip_leg
        trunk += weights[leg] * (thigh - joints[f"hip_{leg}"])
    legs = segment_orientations(trunk, joints)
    return motion_columns(body, pattern.time, hip, trunk, legs, pattern.contact, polygon)
