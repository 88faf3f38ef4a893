"""One walking pattern: trajectories, inverse kinematics, ZMP and stability margin.

Data flows one way: gait parameters and (xed, xsd) -> ankle and hip trajectories (Eq 1-5)
-> joint angles (inverse kinematics) -> segment motion -> ZMP (Eq 6) and margin.  All of it
is vectorised over the samples; nothing here keeps state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .body import LEGS, BodyModel
from .kinematics import leg_inverse_kinematics
from .motion import DEFAULT_POLYGON, FLAT, HEEL, SWING, TOE, motion_columns
from .zmp import check_finite
from .trajectory import AnkleTrajectory, GaitParameters, ankle_trajectory, hip_trajectory

# Each foot's period starts (toe roll) this many steps after t = 0: right at 0, left a step
# earlier, so that at t = 0 the left foot has just struck the ground one step ahead.
FOOT_PHASE_SHIFT_STEPS = {"r": 0.0, "l": 1.0}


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
        """The smallest margin and its time; a NaN sample is an error (``NonFiniteSample``)."""
        evaluated = self.columns["evaluated"] > 0  # not at the instants of a contact change
        check_finite(self.time, self.columns["zmp_x"], "the planned ZMP (Eq 6)", where=evaluated)
        check_finite(self.time, self.margin, "the planned ZMP margin", infinite_ok=True, where=evaluated)
        i = int(np.argmin(np.where(evaluated, self.margin, np.inf)))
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


def generate_pattern(body: BodyModel, gait: GaitParameters, xed: float, xsd: float,
                     cycles: float, sample_rate: float, polygon: str = DEFAULT_POLYGON) -> Pattern:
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
