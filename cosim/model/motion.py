"""Evaluating a sagittal motion, planned or real: Eq 6's ZMP, the support polygon, the margin.

Every motion the project judges goes through here: the pattern (``motion_columns``, from the
hip path, the trunk and the legs' segment orientations) and a simulated one (``trace_motion``,
from a plant trace).  Eq 6 itself is ``zmp.zmp_of_segments``; the support polygon is
``support_interval``.  Pure functions over numpy arrays.
"""

from __future__ import annotations

import numpy as np

from .body import JOINTS, LEGS, SEGMENT_NAMES, BodyModel
from .kinematics import (foot_com_local, foot_point, heel_local, joint_angles, orientations_by_segment,
                         segment_orientations,
                         segment_positions, toe_local)
from .zmp import GRAVITY, NonFiniteSample, check_finite, instants, phase_starts, stability_margin, zmp_of_segments

# contact codes per foot
SWING, TOE, HEEL, FLAT = 0, 1, 2, 3
SUPPORT_POLYGONS = ("touching", "feet", "contact_points")
DEFAULT_POLYGON = "touching"
FLAT_FOOT_PITCH = np.radians(1.0)  # rad: a foot pitched less than this is flat (its far end within
# about 1 mm of the floor on the paper's 6 cm foot, the contact's own depth)
CONTACT_THRESHOLD = 0.02  # of the weight: a simulated foot carrying less is not in contact
SETTLE = 0.05  # s: the robot settling onto its feet from the pattern's start pose


def _ends(body: BodyModel, ankle: np.ndarray, pitch: np.ndarray, settled: np.ndarray | None = None):
    """A foot's heel and toe (2, n) on the floor plane, and whether it is flat (or ``settled``)."""
    flat = np.abs(pitch) <= FLAT_FOOT_PITCH
    return (foot_point(ankle, pitch, heel_local(body)), foot_point(ankle, pitch, toe_local(body)),
            flat if settled is None else flat | settled)


def _union(spans) -> tuple[np.ndarray, np.ndarray]:
    """The x extent of the feet's supporting spans: ``spans`` yields (on, first, last) per foot."""
    lo = hi = None
    for on, first, last in spans:
        if lo is None:
            lo, hi = np.full(np.shape(on), np.inf), np.full(np.shape(on), -np.inf)
        lo = np.where(on, np.minimum(lo, first), lo)
        hi = np.where(on, np.maximum(hi, last), hi)
    return lo, hi


def support_interval(body: BodyModel, ankles: dict, pitches: dict, contact: dict,
                     polygon: str = DEFAULT_POLYGON, settled: dict | None = None):
    """Support polygon (its x extent) from the feet touching the floor.

    ``"touching"`` (the default): a foot supports where it touches the floor, read from its own
    pitch: flat (|pitch| <= ``FLAT_FOOT_PITCH``) from heel to toe, pitched past that only at its
    lower end, unless ``settled`` there (the fast path's rigid construction: the far end within
    its contact band of the floor, so the robot settles the foot down).  ``"feet"`` (the paper's convention, kept to reproduce it; not conservative): every
    foot in contact counts from its heel to its toe, so in double support the polygon spans both
    feet even while the front one lands on its heel and the rear one rolls on its toe.
    ``"contact_points"``: a foot coded by its gait phase as rolling over its toe or heel supports
    only at that point (even while it is still flat), a flat-coded one from heel to toe.
    """
    if polygon not in SUPPORT_POLYGONS:
        raise ValueError(f"support polygon must be one of {SUPPORT_POLYGONS}, got {polygon!r}")

    def spans():
        for leg, c in contact.items():
            heel, toe, flat = _ends(body, ankles[leg], pitches[leg], None if settled is None else settled[leg])
            heel_x, toe_x = heel[0], toe[0]
            if polygon == "feet":
                first, last = np.minimum(heel_x, toe_x), np.maximum(heel_x, toe_x)
            elif polygon == "touching":
                edge = np.where(heel[1] <= toe[1], heel_x, toe_x)  # the end nearer the floor
                first = np.where(flat, np.minimum(heel_x, toe_x), edge)
                last = np.where(flat, np.maximum(heel_x, toe_x), edge)
            else:
                first = np.where(c == TOE, toe_x, heel_x)
                last = np.where(c == HEEL, heel_x, toe_x)
            yield c != SWING, first, last

    return _union(spans())


def contact_interval(body: BodyModel, ankles: dict, pitches: dict, contact: dict, extent: dict):
    """Support polygon (its x extent) of a simulated walk by the ``touching`` rule: a loaded foot
    (``contact[leg]``) flat within ``FLAT_FOOT_PITCH`` supports heel to toe, as in the plan; a
    pitched one where the floor pushes on it, ``extent[leg]`` (first x, last x of its loaded
    contact points, NaN where none: the plant's contact points)."""
    def spans():
        for leg, c in contact.items():
            heel, toe, flat = _ends(body, ankles[leg], pitches[leg])
            first = np.where(flat, np.minimum(heel[0], toe[0]), extent[leg][0])
            last = np.where(flat, np.maximum(heel[0], toe[0]), extent[leg][1])
            yield (c != SWING) & np.isfinite(first) & np.isfinite(last), first, last

    return _union(spans())


def _eq6(body: BodyModel, time: np.ndarray, x: np.ndarray, y: np.ndarray, theta: np.ndarray,
         contact: dict, starts: list[int] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Eq 6's ZMP and where it is evaluated (1; 0 at the ``zmp.instants`` of a contact change)."""
    starts = phase_starts(contact) if starts is None else starts
    zmp = zmp_of_segments(body.masses(), body.inertias(), x, y, theta, float(time[1] - time[0]), starts)
    return zmp, (~instants(len(time), starts)).astype(float)


def motion_columns(body: BodyModel, time: np.ndarray, hip: np.ndarray, trunk: np.ndarray,
                   legs: dict, contact: dict, polygon: str = DEFAULT_POLYGON,
                   starts: list[int] | None = None, settled: dict | None = None) -> dict[str, np.ndarray]:
    """Trace columns of a sagittal motion given by the hip path, the trunk orientation and the
    legs' segment orientations: joint angles, segment CoMs and orientations, ZMP, margin.
    Eq 6's derivatives are taken within each contact phase (``starts``; by default where the
    feet touching the floor change)."""
    pos = segment_positions(body, hip, trunk, legs)
    cols: dict[str, np.ndarray] = {"time": time}
    cols.update(joint_angles(trunk, legs))
    orient = orientations_by_segment(trunk, legs)
    for name in SEGMENT_NAMES:
        cols[f"{name}_x"], cols[f"{name}_y"] = pos[name]
        cols[f"{name}_theta"] = orient[name]
    cols["hip_x"], cols["hip_y"] = hip
    for leg in LEGS:
        cols[f"ankle_{leg}_x"], cols[f"ankle_{leg}_y"] = pos[f"ankle_{leg}"]
    zmp, evaluated = _eq6(body, time, np.stack([pos[n][0] for n in SEGMENT_NAMES]),
                          np.stack([pos[n][1] for n in SEGMENT_NAMES]), np.stack([orient[n] for n in SEGMENT_NAMES]),
                          contact, starts)
    ankles = {leg: pos[f"ankle_{leg}"] for leg in LEGS}
    feet = {leg: legs[leg]["foot"] for leg in LEGS}
    lo, hi = support_interval(body, ankles, feet, contact, polygon, settled)
    cols["zmp_x"], cols["support_min_x"], cols["support_max_x"] = zmp, lo, hi
    cols["margin"] = stability_margin(zmp, lo, hi)
    cols["evaluated"] = evaluated
    return cols


def trace_motion(body: BodyModel, table: dict[str, np.ndarray],
                 polygon: str = DEFAULT_POLYGON) -> dict[str, np.ndarray]:
    """Kinematic ZMP (Eq 6) of a simulated motion (a plant trace: joint angles, trunk pitch,
    segment CoMs, contact forces and points), its support polygon from the feet that carry load
    (``touching``: from the points where the floor pushes on them; the other rules from the
    feet's simulated pitch), the margin, and the segment orientations."""
    t = table["time"]
    out = {}
    if len(t) < 3:
        return out
    trunk = table["trunk_pitch"]
    legs = segment_orientations(trunk, {j: table[j] for j in JOINTS})
    theta = {"trunk": trunk}
    for leg in LEGS:
        for part in ("thigh", "shank", "foot"):
            theta[f"{part}_{leg}"] = legs[leg][part]
    weight = body.mass * GRAVITY
    ankles, pitches, contact, soles = {}, {}, {}, []
    for leg in LEGS:
        pitches[leg] = theta[f"foot_{leg}"]
        com = np.stack([table[f"foot_{leg}_x"], table[f"foot_{leg}_y"]])
        ankles[leg] = com - foot_point(np.zeros_like(com), pitches[leg], foot_com_local(body))
        soles += [foot_point(ankles[leg], pitches[leg], heel_local(body))[1],
                  foot_point(ankles[leg], pitches[leg], toe_local(body))[1]]
        on = table[f"contact_{leg}_fy"] > CONTACT_THRESHOLD * weight
        contact[leg] = np.where(on, FLAT, SWING)
        out[f"contact_{leg}"] = on.astype(float)
    zmp, evaluated = _eq6(body, t, np.stack([table[f"{n}_x"] for n in SEGMENT_NAMES]),
                          np.stack([table[f"{n}_y"] for n in SEGMENT_NAMES]),
                          np.stack([theta[n] for n in SEGMENT_NAMES]), contact)
    if polygon == "touching":
        # where the floor pushes on each foot, as the plant reports it, however lightly: a foot
        # that still touches pulls the centre of pressure towards it (a rear foot unloading in a
        # flat-footed double support holds the CoP behind the front heel until it lifts), so the
        # support is every point the floor pushes, not just the feet over CONTACT_THRESHOLD (which
        # decides Eq 6's contact phases: a grazing foot does not start one)
        extent = {leg: (table[f"contact_{leg}_xmin"], table[f"contact_{leg}_xmax"]) for leg in LEGS}
        touching = {leg: np.where(np.isfinite(extent[leg][0]) & (table[f"contact_{leg}_fy"] > 0), FLAT, SWING)
                    for leg in LEGS}
        lo, hi = contact_interval(body, ankles, pitches, touching, extent)
    else:
        lo, hi = support_interval(body, ankles, pitches, contact, polygon)
    out["zmp_x"] = zmp
    out["support_min_x"], out["support_max_x"] = lo, hi
    out["margin"] = stability_margin(zmp, lo, hi)
    out["evaluated"] = evaluated
    for name, values in theta.items():
        out[f"{name}_theta"] = values
    # the sole's corners (the contact spheres' centres are at the sole's height less their radius)
    out["lowest_sole_y"] = np.minimum.reduce(soles)
    return out


def run_up(gait, start: str = "rest") -> float:
    """Start of the window in which a real motion's margin counts: the first SETTLE seconds are
    the robot's settling onto its feet.  A walk from rest starts where the actuators do; a
    mid-stride pattern (the paper's) starts at full speed while the actuators start at rest in its
    first pose, so its first double support is their run-up."""
    return SETTLE if start == "rest" else max(SETTLE, gait.double_support_time)


def judged_samples(time: np.ndarray, start: float, evaluated: np.ndarray | None = None,
                   what: str = "the ZMP margin") -> np.ndarray:
    """The samples a margin is judged over: from ``start`` on, where Eq 6 is ``evaluated`` (not
    the instants of a contact change); none is an error naming ``what`` (``NonFiniteSample``)."""
    keep = time >= start
    if evaluated is not None:
        keep &= np.asarray(evaluated) > 0
    if not keep.any():
        raise NonFiniteSample(f"{what}: no sample after t = {start:.3f} s (the run ended at "
                              f"t = {time[-1] if len(time) else 0.0:.3f} s)")
    return keep


def margin_after_settling(time: np.ndarray, margin: np.ndarray, start: float, evaluated: np.ndarray | None = None,
                          what: str = "the ZMP margin") -> float:
    """The smallest margin from ``start`` on (-inf where no foot supports) over the samples where
    Eq 6 is ``evaluated``; a NaN sample among them is an error naming it (``NonFiniteSample``)."""
    keep = judged_samples(time, start, evaluated, what)
    check_finite(time[keep], margin[keep], what, infinite_ok=True)
    return float(np.min(margin[keep]))


def single_support(motion: dict) -> np.ndarray:
    return (motion["contact_r"] + motion["contact_l"]) == 1


def cop_zmp_rms(table: dict, motion: dict, trim: int = 2) -> float:
    """RMS of CoP minus kinematic ZMP over single support (samples next to a contact change and the
    ends of the run are left out: the finite differences straddle the impact there)."""
    ss = single_support(motion)
    keep = ss.copy()
    change = np.flatnonzero(np.diff(ss.astype(int)) != 0)
    for k in change:
        keep[max(0, k - trim):k + trim + 2] = False
    keep[:trim] = keep[-trim:] = False
    d = table["zmp_cop_x"][keep] - motion["zmp_x"][keep]
    return float(np.sqrt(np.mean(d ** 2))) if d.size else float("nan")
