"""Gait parameters measured on captured human motion and scaled to the robot.

The captured motion is Winter's Table A.1 (``cosim/data/winter_gait_markers.csv``): raw
sagittal marker coordinates of the right leg over a little more than one stride.

Conventions (after Huang et al. 2001, which the paper follows): ``Tc`` is the time of one
*step*; a stride (two steps, one per leg) lasts 2 Tc.  A step starts at the heel strike of the
front foot; it opens with a double-support phase of length ``Td`` (the rear foot rolls over its
toe and leaves the ground at ``Td``), then the rear foot swings, reaching its apex (height
``Ham``, horizontal distance ``Lam`` from where it left) at ``Tm`` and striking the ground
one step length ``2 Ds`` ahead of where it left at ``Tc``.

Normalisation: times by the step time Tc; horizontal distances by the step length Ds; heights
by the leg length (hip to ankle).  Angles are kept as they are.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from functools import lru_cache
from importlib import resources

import numpy as np
import pandas as pd
from scipy.signal import butter, filtfilt

MARKERS = ("rib_cage", "hip", "knee", "fibula", "ankle", "heel", "mt5", "toe")
# Winter filters his Table A.1 coordinates at about 6 Hz; a common cut-off for walking markers.
BUTTERWORTH_CUTOFF_HZ = 6.0
BUTTERWORTH_ORDER = 4


@dataclass(frozen=True)
class HumanMotion:
    """Filtered marker trajectories in SI units (s, m); arrays indexed by frame."""

    time: np.ndarray
    markers: dict[str, np.ndarray]  # name -> (n, 2) array of x, y

    def xy(self, name: str) -> np.ndarray:
        return self.markers[name]


@dataclass(frozen=True)
class GaitEvents:
    heel_strikes: tuple[float, ...]  # right heel strikes, s
    toe_offs: tuple[float, ...]  # right toe-offs, s


@dataclass(frozen=True)
class NormalisedGait:
    """Dimensionless gait parameters measured on the human (what transfers to the robot)."""

    double_support_fraction: float  # Td / Tc
    apex_time_fraction: float  # (Tm - Td) / (Tc - Td): where in the swing the ankle peaks
    toe_off_angle: float  # qb, rad (foot pitch at toe-off, heel up, as a positive number)
    heel_strike_angle: float  # qf, rad (foot pitch at heel strike, toe up)
    ankle_apex_height: float  # (Ham - ankle height standing) / leg length
    ankle_apex_x: float  # Lam / (2 Ds): fraction of the swing's travel at the apex
    hip_height_min: float  # (hmin - ankle height standing) / leg length
    hip_height_max: float  # (hmax - ankle height standing) / leg length


@dataclass(frozen=True)
class HumanGait:
    """Gait parameters of the captured human, in SI units, with the normalised set."""

    cycle_time: float  # Tc, s (one step)
    double_support_time: float  # Td, s
    apex_time: float  # Tm, s, from the start of the step
    step_length: float  # Ds, m
    leg_length: float  # hip-to-ankle marker distance, m
    standing_ankle_height: float  # ankle marker above the floor in mid-stance, m
    toe_off_angle: float
    heel_strike_angle: float
    ankle_apex_height: float  # Ham above the floor, m
    ankle_apex_x: float  # Lam, m
    hip_height_min: float  # above the floor, m
    hip_height_max: float
    floor_height: float  # y of the floor in the marker frame, m (0: as the data states)
    events: GaitEvents
    normalised: NormalisedGait

    def as_dict(self) -> dict:
        d = asdict(self)
        d["events"] = {k: list(v) for k, v in d["events"].items()}
        return d


def load_winter_markers() -> pd.DataFrame:
    with resources.files("cosim.data").joinpath("winter_gait_markers.csv").open() as f:
        return pd.read_csv(f)


def lowpass(signal: np.ndarray, sample_rate: float, cutoff: float = BUTTERWORTH_CUTOFF_HZ,
            order: int = BUTTERWORTH_ORDER) -> np.ndarray:
    """Zero-phase Butterworth low-pass (filtfilt doubles the effective order, no lag)."""
    b, a = butter(order, cutoff / (0.5 * sample_rate))
    return filtfilt(b, a, signal, axis=0)


def filtered_motion(frame: pd.DataFrame | None = None) -> HumanMotion:
    frame = load_winter_markers() if frame is None else frame
    time = frame["time_s"].to_numpy(float)
    sample_rate = 1.0 / np.median(np.diff(time))
    markers = {}
    for name in MARKERS:
        raw = frame[[f"{name}_x_cm", f"{name}_y_cm"]].to_numpy(float) / 100.0  # cm -> m
        markers[name] = lowpass(raw, sample_rate)
    return HumanMotion(time=time, markers=markers)


def _peak_times(values: np.ndarray, time: np.ndarray) -> tuple[float, ...]:
    """Times of the interior local maxima of ``values``, refined by a parabola through three
    samples (the markers are sampled at only ~70 Hz)."""
    i = np.flatnonzero((values[1:-1] > values[:-2]) & (values[1:-1] >= values[2:])) + 1
    y0, y1, y2 = values[i - 1], values[i], values[i + 1]
    shift = 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2)
    return tuple(float(v) for v in np.interp(i + shift, np.arange(len(time)), time))


def detect_events(motion: HumanMotion) -> GaitEvents:
    """Heel strike and toe-off by the coordinate method of Zeni, Richards & Higginson (2008,
    Gait & Posture 27:710): heel strike where the heel is farthest ahead of the hip, toe-off
    where the toe is farthest behind it.  It needs no force plate and no threshold."""
    hip_x = motion.xy("hip")[:, 0]
    heel_ahead = motion.xy("heel")[:, 0] - hip_x
    toe_behind = hip_x - motion.xy("toe")[:, 0]
    return GaitEvents(
        heel_strikes=_peak_times(heel_ahead, motion.time),
        toe_offs=_peak_times(toe_behind, motion.time),
    )


def _at(motion: HumanMotion, name: str, times) -> np.ndarray:
    xy = motion.xy(name)
    return np.stack([np.interp(times, motion.time, xy[:, 0]), np.interp(times, motion.time, xy[:, 1])], axis=-1)


def foot_pitch(motion: HumanMotion) -> np.ndarray:
    """Heel-to-toe line's angle to the horizontal, rad, relative to its mid-stance value."""
    d = motion.xy("toe") - motion.xy("heel")
    pitch = np.arctan2(d[:, 1], d[:, 0])
    stance = _stance_mask(motion)
    return pitch - np.median(pitch[stance])


def _stance_mask(motion: HumanMotion) -> np.ndarray:
    """Frames with the whole foot on the floor (heel and toe both in contact)."""
    heel_y, toe_y = motion.xy("heel")[:, 1], motion.xy("toe")[:, 1]
    tolerance = 0.015  # m; the filtered markers wander ~1 cm while the foot is flat
    return (heel_y < heel_y.min() + tolerance) & (toe_y < toe_y.min() + tolerance)


def measure_gait(motion: HumanMotion | None = None) -> HumanGait:
    """Measure the paper's gait parameters on one stride of the right leg."""
    motion = filtered_motion() if motion is None else motion
    ev = detect_events(motion)
    if len(ev.heel_strikes) < 2 or not ev.toe_offs:
        raise ValueError("the captured motion needs two heel strikes and a toe-off of the same foot")
    hs0, hs1 = ev.heel_strikes[0], ev.heel_strikes[1]
    toe_off = next((t for t in ev.toe_offs if hs0 < t < hs1), None)
    if toe_off is None:
        raise ValueError("no toe-off between the two heel strikes")
    stride_time = hs1 - hs0
    tc = 0.5 * stride_time
    # Only the right leg is captured: by symmetry the left heel strikes half a stride after the
    # right one, which opens the step in which the right foot leaves the ground.
    step_start = hs0 + tc
    td = toe_off - step_start
    t, ankle = motion.time, motion.xy("ankle")
    swing = (t >= toe_off) & (t <= hs1)
    apex_i = np.flatnonzero(swing)[np.argmax(ankle[swing, 1])]
    apex_time = float(t[apex_i])
    stance = _stance_mask(motion)
    floor = 0.0  # the data's README: the floor is near y = 0; heights are taken from it
    standing_ankle = float(np.median(ankle[stance, 1])) - floor
    ankle_start = _at(motion, "ankle", step_start)
    ankle_end = _at(motion, "ankle", hs1 + td)  # flat again after the heel-contact phase
    step_length = 0.5 * float(ankle_end[0] - ankle_start[0])
    hip = motion.xy("hip")
    leg = np.hypot(*(hip - ankle).T)
    leg_length = float(leg.max())
    cycle = (t >= hs0) & (t <= hs1)
    hip_min = float(hip[cycle, 1].min()) - floor
    hip_max = float(hip[cycle, 1].max()) - floor
    pitch = foot_pitch(motion)
    qb = -float(np.interp(toe_off, t, pitch))
    qf = float(np.interp(hs1, t, pitch))
    ham = float(ankle[apex_i, 1]) - floor
    lam = float(ankle[apex_i, 0] - ankle_start[0])
    normalised = NormalisedGait(
        double_support_fraction=td / tc,
        apex_time_fraction=(apex_time - toe_off) / (hs1 - toe_off),
        toe_off_angle=qb,
        heel_strike_angle=qf,
        ankle_apex_height=(ham - standing_ankle) / leg_length,
        ankle_apex_x=lam / (2 * step_length),
        hip_height_min=(hip_min - standing_ankle) / leg_length,
        hip_height_max=(hip_max - standing_ankle) / leg_length,
    )
    return HumanGait(
        cycle_time=tc, double_support_time=td, apex_time=apex_time - step_start,
        step_length=step_length, leg_length=leg_length, standing_ankle_height=standing_ankle,
        toe_off_angle=qb, heel_strike_angle=qf, ankle_apex_height=ham, ankle_apex_x=lam,
        hip_height_min=hip_min, hip_height_max=hip_max, floor_height=floor,
        events=ev, normalised=normalised,
    )


@lru_cache(maxsize=1)
def winter_gait() -> HumanGait:
    """The gait measured on the shipped Winter data (cached: it is the same every call)."""
    return measure_gait()


# Scenario keys of the human-derived parameters that a scenario may override (robot scale, SI).
OVERRIDABLE = ("apex_time", "toe_off_angle", "heel_strike_angle", "ankle_apex_height",
               "ankle_apex_x", "hip_height_min", "hip_height_max")


def scale_to_robot(normalised: NormalisedGait, body, cycle_time: float, step_length: float,
                   double_support_fraction: float, swing_exponent: float,
                   overrides: dict | None = None):
    """The human's dimensionless gait at the robot's size and speed.

    Times scale with Tc, horizontal distances with Ds, heights with the leg length (measured
    from the standing ankle height, to which the robot's own ankle height Lan is added).
    ``overrides`` replaces any of :data:`OVERRIDABLE` (``None`` values are ignored).
    """
    from .trajectory import GaitParameters  # local: trajectory imports nothing from here

    td = double_support_fraction * cycle_time
    leg, lan = body.leg_length, body.ankle_height
    values = {
        "apex_time": td + normalised.apex_time_fraction * (cycle_time - td),
        "toe_off_angle": normalised.toe_off_angle,
        "heel_strike_angle": normalised.heel_strike_angle,
        "ankle_apex_height": lan + normalised.ankle_apex_height * leg,
        "ankle_apex_x": normalised.ankle_apex_x * 2 * step_length,
        "hip_height_min": lan + normalised.hip_height_min * leg,
        "hip_height_max": lan + normalised.hip_height_max * leg,
    }
    for key, value in (overrides or {}).items():
        if key not in OVERRIDABLE:
            raise KeyError(key)
        if value is not None:
            values[key] = float(value)
    return GaitParameters(cycle_time=cycle_time, double_support_time=td, step_length=step_length,
                          swing_exponent=swing_exponent, **values)


def scaled_human_reference(time: np.ndarray, gait, body, human: HumanGait | None = None,
                           motion: HumanMotion | None = None) -> dict[str, np.ndarray]:
    """The captured human's hip and right-ankle paths at the robot's size and speed.

    The human's time is scaled uniformly by Tc(robot)/Tc(human) and starts at the left heel
    strike (the robot's t = 0); the recorded stride is repeated (positions advance one stride
    per repetition).  x is measured from the right ankle at that instant and scaled by the
    step lengths; heights by the leg lengths, from the standing ankle height to the robot's Lan.
    """
    human = winter_gait() if human is None else human
    motion = filtered_motion() if motion is None else motion
    hs0, hs1 = human.events.heel_strikes[:2]
    stride_time = hs1 - hs0
    start = hs0 + human.cycle_time  # left heel strike, by symmetry
    elapsed = (start - hs0) + np.asarray(time) * human.cycle_time / gait.cycle_time
    repeats = np.floor(elapsed / stride_time)
    t_h = hs0 + elapsed - repeats * stride_time
    stride_length = float(_at(motion, "ankle", hs1)[0] - _at(motion, "ankle", hs0)[0])
    origin = float(_at(motion, "ankle", start)[0])
    x_scale = gait.step_length / human.step_length
    y_scale = body.leg_length / human.leg_length
    out = {}
    for name, column in (("hip", "hip"), ("ankle", "ankle_r")):
        xy = _at(motion, name, t_h)
        out[f"{column}_x"] = (xy[:, 0] + repeats * stride_length - origin) * x_scale
        out[f"{column}_y"] = body.ankle_height + (xy[:, 1] - human.standing_ankle_height - human.floor_height) * y_scale
    return out
