"""The one stability verdict of a simulated walk (a plant trace), used by ``cosim simulate``,
``cosim run --plant`` and the benchmarks alike.

A walk is stable when all of these hold, from the end of the run-up (``motion.run_up``) on:

* it completed: the robot did not fall (trunk pitch or hip height past the plant's limits) and no
  FMU failed;
* no foot carrying the robot (half the floor's push or more) turned away from its planned pitch by
  more than ``TILT_LIMIT`` (a foot whose ZMP leaves its sole tips about an edge: the motion the ZMP
  criterion is there to exclude);
* no foot slid on the floor by more than ``SLIP_LIMIT`` while carrying load;
* the **windowed margin** is at least ``MIN_MARGIN``: the margin of the ZMP's running median
  over ``WINDOW`` (centred) against the support polygon.  An impact (a touchdown in a stiff soft
  contact) moves the kinematic ZMP for a few milliseconds; a median over 50 ms cannot follow a
  spike shorter than half of it, so impacts do not decide the verdict, a ZMP that stays outside
  does.

**A ZMP on an edge is not inside.**  A foot whose ZMP reaches one of its edges turns about that
edge (the heel a walk rocks back onto, the toe it tips over): the premise of the ZMP criterion,
a stance foot that does not turn, fails there, and the ZMP stays on the edge for as long as the
foot rocks.  The sign of such a margin is below what either judge resolves: on the walks both
put on an edge the plant's windowed ZMP falls up to a few tenths of a millimetre past the pivot
(its 50 ms median straddling a support change, a grazing toe, the pitched contact sphere) and the
fast path's a few tenths either side of it (docs/judges.md; the agreement page's walks on an
edge).  So every judge (the plan, the fast path, the plant) asks the same of its margin,
``margin_holds``: the ZMP at least ``MIN_MARGIN`` inside, a walk that rocks on an edge being
unstable in all three.  The tilt limit is for what the margin cannot see: a foot
that turns with no ZMP to say so (a rigid construction's chain out of shape).

The raw minimum margin is reported beside it, for comparison.  Pure functions over the trace's
columns.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from .body import JOINTS, LEGS
from .kinematics import segment_orientations
from .motion import judged_samples, stability_margin
from .zmp import check_finite

WINDOW = 0.05          # s: the ZMP's running median
WINDOWED = f"the ZMP (a {WINDOW * 1000:g} ms running median)"  # what a simulated walk's margin is of, as its reason says
TILT_LIMIT = np.radians(5.0)  # rad: a loaded foot turned this far from its planned pitch has tipped
SLIP_LIMIT = 0.01      # m: a loaded foot slid this far on the floor has slipped
MIN_MARGIN = 0.5e-3    # m: the ZMP this far inside the support or more is inside it; nearer, it is on an
# edge the foot turns about.  Above the few tenths of a millimetre by which either judge puts a
# walk resting on an edge either side of it; below the 1 mm that the support rule's FLAT_FOOT_PITCH
# and the sole's SOLE_TOLERANCE already leave to the contact


def margin_holds(margin: float) -> bool:
    """The one verdict's rule for a ZMP margin (m), planned, rebuilt or simulated: at least
    ``MIN_MARGIN`` inside the support polygon.  NaN never holds."""
    return bool(margin >= MIN_MARGIN)


@dataclass(frozen=True)
class WalkVerdict:
    stable: bool
    reason: str                # why not (empty when stable)
    completed: bool            # no fall, no FMU failure
    margin_m: float            # windowed margin's minimum from the run-up on (-inf: no foot on the floor)
    margin_time_s: float
    min_margin_m: float        # the raw margin's minimum over the same samples
    max_tilt_rad: float        # largest turn of a loaded foot away from its planned pitch
    max_slip_m: float          # largest slide of a loaded foot's contact point


def running_median(time: np.ndarray, values: np.ndarray, window: float = WINDOW) -> np.ndarray:
    """The centred running median of uniformly sampled ``values`` over ``window`` seconds."""
    if len(time) < 2:
        return np.asarray(values, float).copy()
    n = max(1, int(round(window / float(time[1] - time[0]))))
    return pd.Series(np.asarray(values, float)).rolling(n, center=True, min_periods=1).median().to_numpy()


def windowed_margin(time: np.ndarray, zmp: np.ndarray, lo: np.ndarray, hi: np.ndarray, start: float,
                    evaluated: np.ndarray | None = None, what: str = "the ZMP (Eq 6)") -> tuple[float, float]:
    """(the windowed margin's minimum, its time) from ``start`` on over the samples where Eq 6 is
    ``evaluated``: the margin of the ZMP's running median over ``WINDOW`` against the support
    polygon (-inf where no foot supports).  A NaN sample among them is an error naming it; so is a
    window with no sample."""
    keep = judged_samples(time, start, evaluated, "the windowed ZMP margin")
    tw = time[keep]
    check_finite(tw, zmp[keep], what)
    windowed = stability_margin(running_median(tw, zmp[keep]), lo[keep], hi[keep])
    check_finite(tw, windowed, "the windowed ZMP margin", infinite_ok=True)
    i = int(np.argmin(windowed))
    return float(windowed[i]), float(tw[i])


CARRYING = 0.5  # of the floor's normal force: a foot pushed this much or more carries the robot


def carrying(touching: dict[str, np.ndarray], normal: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Per leg and sample, whether the foot carries the robot: it touches the floor (``touching``)
    and takes at least ``CARRYING`` of the floor's normal force (``normal``, N per leg).  A foot
    landing, still lightly loaded, may slap down as it likes."""
    total = sum(np.maximum(normal[leg], 0.0) for leg in LEGS)
    return {leg: np.asarray(touching[leg], bool) & (normal[leg] >= CARRYING * total) & (total > 0) for leg in LEGS}


def foot_tilt(table: dict, motion: dict) -> np.ndarray:
    """Per sample, the largest turn away from its planned pitch (rad) of a foot that carries the
    robot (at least half of the floor's normal force: a foot landing, still lightly loaded, may
    slap down as it likes); 0 where none does.  The planned pitch is the reference joints' foot
    with the trunk upright."""
    n = len(table["time"])
    planned = segment_orientations(np.zeros(n), {j: table[f"{j}_ref"] for j in JOINTS})
    loaded = carrying({leg: motion[f"contact_{leg}"] > 0 for leg in LEGS},
                      {leg: table[f"contact_{leg}_fy"] for leg in LEGS})
    tilt = np.zeros(n)
    for leg in LEGS:
        on = loaded[leg]
        turn = np.abs(motion[f"foot_{leg}_theta"] - planned[leg]["foot"])
        tilt = np.where(on, np.maximum(tilt, turn), tilt)
    return tilt


@dataclass(frozen=True)
class Tilt:
    max_rad: float   # the largest turn of a supporting foot away from its reference pitch
    time_s: float


def supporting_foot_tilt(reference: dict, motion: dict, keep: np.ndarray) -> Tilt:
    """The fast path's counterpart of ``foot_tilt``: the largest turn away from its ``reference``
    pitch (``foot_<leg>_theta``) of a foot that supports in a rebuilt ``motion`` (its
    ``contact_<leg>``: a rigid construction has no forces to say which foot carries the robot),
    over the samples ``keep``."""
    tilt = np.zeros(len(motion["time"]))
    for leg in LEGS:
        on = (motion[f"contact_{leg}"] > 0) & keep
        tilt = np.where(on, np.maximum(tilt, np.abs(motion[f"foot_{leg}_theta"] - reference[f"foot_{leg}_theta"])), tilt)
    k = int(np.argmax(tilt))
    return Tilt(float(tilt[k]), float(motion["time"][k]))


SWITCH = 0.5  # of the sole's span: a loaded point that moves this far between two samples is
# another point taking over (the heel's sphere giving way to the toe's as the foot rocks), not a slide
SPAN = 0.04   # m: the span assumed for a foot never seen loaded at both ends


def foot_slip(table: dict) -> np.ndarray:
    """Per sample, how far a loaded foot's contact point has slid since it was set down: while the
    same point carries it, its x should stay put.  The first and the last loaded point of each foot
    are followed separately over runs of loaded samples; a run restarts where the foot is lifted or
    where the point jumps by ``SWITCH`` of the sole's span or more between samples (another point
    has taken over; the span is the widest the foot was seen loaded, heel to toe)."""
    n = len(table["time"])
    slip = np.zeros(n)
    for leg in LEGS:
        lo, hi = table[f"contact_{leg}_xmin"], table[f"contact_{leg}_xmax"]
        both = np.isfinite(lo) & np.isfinite(hi)
        span = float(np.max(hi[both] - lo[both])) if both.any() else 0.0
        jump = SWITCH * (span if span > 1e-3 else SPAN)
        for x in (lo, hi):
            start = None
            for k in range(n):
                if not np.isfinite(x[k]):
                    start = None
                    continue
                if start is None or abs(x[k] - x[k - 1]) >= jump:
                    start = k
                slip[k] = max(slip[k], abs(x[k] - x[start]))
    return slip


def _where(margin: float) -> str:
    if margin < 0:
        return f"leaves the support polygon by {-margin * 1000:.2f} mm"
    return f"comes within {margin * 1000:.2f} mm of the support's edge (it must stay {MIN_MARGIN * 1000:g} mm inside)"


def margin_reason(what: str, margin: float) -> str:
    """Why a ``margin`` (m) of ``what`` fails ``margin_holds``, in one phrase."""
    return f"{what} {_where(margin)}" if np.isfinite(margin) else f"{what} has no support"


def walk_verdict(table: dict, motion: dict, completed: bool, failure: str, start: float) -> WalkVerdict:
    """The verdict of a simulated walk: ``table`` is the plant's trace, ``motion`` its
    ``trace_motion``; ``completed`` and ``failure`` are the run's (a fall or an FMU error);
    ``start`` the end of the run-up.  A NaN sample in the window is an error (``NonFiniteSample``)."""
    t = table["time"]
    keep = t >= start
    if "evaluated" in motion:  # not at the instants of a contact change (zmp.instants)
        keep &= motion["evaluated"] > 0
    nothing = float("nan")
    if not completed or not keep.any():
        reason = failure or f"the walk ended at t = {t[-1] if len(t) else 0.0:.3f} s, before its run-up did"
        return WalkVerdict(False, reason, completed, nothing, nothing, nothing, nothing, nothing)
    tw = t[keep]
    margin, when = windowed_margin(t, motion["zmp_x"], motion["support_min_x"], motion["support_max_x"], start,
                                   motion.get("evaluated"), "the simulated ZMP (Eq 6)")
    raw = stability_margin(motion["zmp_x"][keep], motion["support_min_x"][keep], motion["support_max_x"][keep])
    tilt = foot_tilt(table, motion)[keep]
    slip = foot_slip(table)[keep]
    reason = ""
    if not margin_holds(margin):
        reason = ("no foot is on the floor" if np.isneginf(margin) else
                  margin_reason(WINDOWED, margin)) + f" at t = {when:.3f} s"
    elif tilt.max() > TILT_LIMIT:
        k = int(np.argmax(tilt))
        reason = f"a loaded foot tips {np.degrees(tilt[k]):.1f} deg from its planned pitch at t = {tw[k]:.3f} s " \
                 f"(limit {np.degrees(TILT_LIMIT):g} deg)"
    elif slip.max() > SLIP_LIMIT:
        k = int(np.argmax(slip))
        reason = f"a loaded foot slides {slip[k] * 1000:.1f} mm at t = {tw[k]:.3f} s (limit {SLIP_LIMIT * 1000:g} mm)"
    return WalkVerdict(not reason, reason, True, margin, when, float(raw.min()),
                       float(tilt.max()), float(slip.max()))


__all__ = ["CARRYING", "MIN_MARGIN", "SLIP_LIMIT", "TILT_LIMIT", "WINDOW", "Tilt", "WalkVerdict", "carrying", "margin_holds", "margin_reason", "supporting_foot_tilt", "walk_verdict", "windowed_margin"]
