"""One walking pattern: trajectories, inverse kinematics, ZMP and stability margin.

Data flows one way: gait parameters and (xed, xsd) -> ankle and hip trajectories (Eq 1-5)
-> joint angles (inverse kinematics) -> segment motion -> ZMP (Eq 6) and margin.  All of it
is vectorised over the samples; nothing here keeps state.
"""

from __future__ import annotations

import math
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


STARTS = ("rest", "mid_stride")


def steps_from_rest(cycles: float) -> int:
    """The whole steps a walk from rest takes for ``gait.cycles`` (at least one)."""
    return max(1, int(math.ceil(cycles - 1e-9)))


def rest_duration(steps: int, cycle_time: float, double_support_time: float) -> float:
    """A walk from rest's duration (s): its steps, the last double support, and the clock's two
    half-ramps of one Tc each (``walking_clock``)."""
    return steps * cycle_time + double_support_time + cycle_time


def walk_duration(gait: dict) -> float:
    """The pattern's duration (s) for a scenario's ``gait`` section (its defaults filled in)."""
    tc = gait["cycle_time"]
    if gait.get("start", "rest") == "rest":
        return rest_duration(steps_from_rest(gait["cycles"]), tc, gait["double_support_fraction"] * tc)
    return gait["cycles"] * tc


def walking_clock(time: np.ndarray, ramp: float, duration: float) -> np.ndarray:
    """The pattern's own clock tau(t) for a walk from rest to rest: its rate rises from 0 to 1 over
    the first ``ramp`` seconds and falls back to 0 over the last (a quintic smootherstep, so the
    clock's rate and its derivative are continuous and zero at both ends); ``duration`` is the
    walk's, so tau runs from 0 to duration - ramp.  Every trajectory evaluated at tau(t) then
    starts and ends with zero rates (d/dt = d/dtau * tau')."""
    t = np.asarray(time, float)

    def ramped(x):  # the integral of the smootherstep 6x^5 - 15x^4 + 10x^3, times the ramp
        x = np.clip(x, 0.0, 1.0)
        return ramp * (x ** 6 - 3 * x ** 5 + 2.5 * x ** 4)

    middle = 0.5 * ramp + (t - ramp)
    return np.where(t < ramp, ramped(t / ramp),
                    np.where(t > duration - ramp, (duration - ramp) - ramped((duration - t) / ramp), middle))


def foot_motion(ankle_path: AnkleTrajectory, time: np.ndarray, leg: str):
    """Ankle (3, 2, n), pitch (3, n) and contact codes (n,) of one foot in world coordinates, at
    the pattern's clock ``time``."""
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


def _pose_at(ankle_path: AnkleTrajectory, leg: str, at: float) -> tuple[np.ndarray, float]:
    """Where the foot of ``leg`` stands (its ankle, (2,)) and its pitch at the pattern's clock ``at``."""
    ankle, pitch, _ = foot_motion(ankle_path, np.array([at]), leg)
    return ankle[0, :, 0], float(pitch[0, 0])


def generate_pattern(body: BodyModel, gait: GaitParameters, xed: float, xsd: float,
                     cycles: float, sample_rate: float, polygon: str = DEFAULT_POLYGON,
                     start: str = "rest") -> Pattern:
    """The pattern of (xed, xsd): trajectories, joint angles by inverse kinematics, ZMP.

    ``start="rest"``: the walk starts standing, both feet flat and every rate zero, and ends so,
    after ``steps_from_rest(cycles)`` steps.  It runs the periodic pattern on its own clock
    (``walking_clock``, ramped over one cycle time Tc at each end) from the opening of a double
    support to the close of one; in the first double support the front foot stands flat (it
    does not land), in the last the rear foot stays flat (it does not roll onto its toe).
    ``start="mid_stride"`` (the paper's): the pattern's first sample is mid-stride, a double
    support opening at full speed, over ``cycles`` steps."""
    if start not in STARTS:
        raise ValueError(f"start must be one of {STARTS}, got {start!r}")
    tc, td = gait.cycle_time, gait.double_support_time
    if start == "rest":
        steps = steps_from_rest(cycles)
        time = np.arange(int(round(rest_duration(steps, tc, td) * sample_rate)) + 1) / sample_rate
        tau = walking_clock(time, tc, time[-1])
        tau[-1] = steps * tc + td  # exactly the close of the last double support (no round-off)
    else:
        time = sample_times(tc, cycles, sample_rate)
        tau = time
    hip = hip_trajectory(gait, xed, xsd).evaluate(tau)[0]
    trunk = np.zeros_like(time)  # the pattern keeps the trunk upright
    ankle_path = ankle_trajectory(gait, body)  # both feet follow the same path, a step apart
    legs, contact = {}, {}
    for leg in LEGS:
        ankle, pitch, contact[leg] = foot_motion(ankle_path, tau, leg)
        ankle, pitch = ankle[0], pitch[0]
        if start == "rest":
            # the first double support's front foot (the left: FOOT_PHASE_SHIFT_STEPS) stands flat
            # where it would end its heel roll; the last one's rear foot stays flat where it stood
            # at the start of its toe roll (the right after an even number of steps)
            end = tau[-1]
            held = []
            if leg == "l":
                held.append((tau < td, td))
            if leg == ("r" if steps % 2 == 0 else "l"):
                held.append((tau >= end - td, end - td))
            for mask, at in held:
                where, angle = _pose_at(ankle_path, leg, at)
                ankle[:, mask], pitch[mask], contact[leg][mask] = where[:, None], angle, FLAT
            contact[leg][-1] = FLAT  # the landing foot's heel roll closes at the last sample (its
            # phase is Tc + Td there, which the clock's floating point may put a hair short of)
        thigh, shank = leg_inverse_kinematics(hip, ankle, body.thigh_length, body.shank_length,
                                              time=time, leg=leg)
        legs[leg] = {"thigh": thigh, "shank": shank, "foot": pitch}
    return Pattern(time=time, columns=motion_columns(body, time, hip, trunk, legs, contact, polygon),
                   contact=contact)
