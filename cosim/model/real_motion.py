"""The real motion of a pattern from its real joint angles and the ground alone (the filter's
fast path).

The paper computes the real joint coordinates from the delayed segment angles (its Results,
before Fig 13).  Nothing here comes from the pattern's clock: the pattern gives
only the start pose (the actuators start at rest in it, at the opening of a double support).
The joint angles fix the body's shape; three numbers remain, the hip's x and y and the trunk's
pitch, and the ground decides them, sample by sample:

* **Single support**: the stance foot stands flat where it landed (the premise of the ZMP
  criterion: a foot whose ZMP stays inside its sole does not turn), so the trunk's pitch is
  what the stance leg's joints make of a flat foot, and the hip is where the leg puts it.  The
  other foot is where the chain puts it.
* **Touchdown**: when the chain puts the swing foot, after it has left the floor, back on it
  (its heel or toe reaches it), double support begins; that point is the front foot's pivot,
  fixed on the floor from then on.  A plan's foot lands with no speed, so a real chain a hair
  out of shape can hold it just above the floor; a swing foot that comes down to within
  ``LANDING`` (2 mm) and rises again lands where it came closest, the gap taken up at once (a
  jump between two contact phases, which Eq 6's derivatives never straddle); so does one within
  ``LANDING`` while the stance foot alone does not hold the robot (the ZMP not over its sole):
  the robot tips onto it by that hair, as the plant's robot comes to stand on both feet.
* **Double support**: both feet pivot on the floor, the rear one about its toe (about its heel
  once the chain turns the heel down onto the floor) and the front one about the point it
  landed on.  Both pivots on
  the floor fix the trunk's pitch (the line between them is horizontal) and the hip's height.
  The real chain generally cannot keep both pivots still (a delayed leg is a closed chain out
  of shape): the hip's x passes from the rear foot's no-slip position to the front foot's over
  the double-support time Td counted from the touchdown, and the difference, the feet's slide
  on the floor, is reported.
* **Lift-off**: when the front foot comes down flat, single support passes to it and the rear
  foot leaves the floor.  A real chain may stop short of flat and turn the front foot back up
  instead (the rear leg starting its swing with its toe still held); once it lifts the front
  foot's far end again by ``ROLL_BACK`` (10 µm) after bringing it within ``SETTLE_GAP`` (1 cm)
  of the floor, the weight is on the front foot, which settles flat about its pivot.  (Both are thresholds of this kinematic
  construction; a consistent motion, such as the plan, never meets them.)

* **Rest**: in a flat-footed double support (the stance foot flat, the rear one not yet lifted)
  a real chain, out of shape by a hair, cannot keep both soles on the floor, and the ZMP decides
  where the robot rests.  While the ZMP (Eq 6, from the poses of the samples before
  and the one tried) lies over the soles on the floor, the stance foot stands flat.  Otherwise the
  robot rests on another edge of its soles that leaves none under the floor and has the ZMP over
  it: one end of each foot, or the rear foot flat (it rocks back onto the rear foot while its
  centre of mass is behind the front heel); the rest it is on holds while its ZMP stays over it
  (a rocker turns over only when its ZMP passes the edge it rests on).  A sole counts from heel
  to toe while it is flat, as in the support polygon (``motion.FLAT_FOOT_PITCH``).  If no rest
  has the ZMP over it the stance foot stays flat and the ZMP leaves the support: the robot tips.

Contact is rigid: a foot that the chain holds a millimetre above the floor does not land (the
plant's soft contact would let it); docs/filter.md compares the two.  The construction keeps the
supporting soles on the floor; a foot the chain swings through the floor (a toe scuffing just
after lift-off, a corner turned down in double support) is reported as ``min_sole_height``, and
the filter does not accept a real motion that puts a sole more than ``SOLE_TOLERANCE`` (1 mm)
into the floor.

Support: the stance foot flat in single support, each foot at its pivot in double support (a
foot supports only where it touches the floor); the polygon rule (``touching``, ``feet`` or
``contact_points``) is the scenario's, as for the plan, and reads each foot's rebuilt pitch.  A periodic motion shifted in time as a
whole is reconstructed shifted, and the legs enter symmetrically; the tests check both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .body import LEGS, SEGMENT_NAMES, BodyModel
from .kinematics import (down, foot_point, heel_local, orientations_by_segment, segment_orientations,
                         segment_positions, toe_local)
from .motion import DEFAULT_POLYGON, FLAT, FLAT_FOOT_PITCH, HEEL, SWING, TOE, motion_columns
from .zmp import STENCIL, phase_starts, zmp_x

TOUCH = 1e-12  # m: a sole point this close to the floor is on it (round-off)
FLAT_PITCH = 1e-12  # rad: a foot pitched less than this is flat (round-off)
ROLL_BACK = 1e-5  # m: a front foot whose far end the chain lifts again by this much has stopped rolling down ...
SETTLE_GAP = 1e-2  # m: ... and settles flat if its far end had come this close to the floor
RESTING = 1e-9  # m: a sole point this close to the floor rests on it (a pose's round-off)
LANDING = 2e-3  # m: a swing foot that comes down this close to the floor and no closer lands there
JUMP = 1e-9  # m: a hip that moves this much between two samples by a change of support jumps
SOLE_TOLERANCE = 1e-3  # m: a real motion that puts a sole deeper into the floor is not one the robot can make
OTHER = {"r": "l", "l": "r"}
REAR_FLAT = ("rear", "flat")  # a single support resting on the rear foot, flat (``_rest_on_both``)


@dataclass(frozen=True)
class RealMotion:
    columns: dict[str, np.ndarray]    # as ``motion_columns`` (trace columns, ZMP, margin), and more
    contact: dict[str, np.ndarray]    # per leg: SWING / TOE / HEEL / FLAT codes
    min_sole_height: float            # m, the lowest any sole point goes (< 0: below the floor)
    max_slip: float                   # m, the largest slide of the feet over one double support


def _smooth(x: float) -> float:
    x = min(max(x, 0.0), 1.0)
    return x * x * (3 - 2 * x)


class _Chain:
    """The body's shape at each sample with the trunk upright and the hip at the origin: each
    foot's ankle, heel and toe (2, n) and pitch (n,).  Turning the trunk by theta turns it all
    about the hip."""

    def __init__(self, body: BodyModel, joints: dict[str, np.ndarray], n: int):
        self.body = body
        legs = segment_orientations(np.zeros(n), joints)
        self.pitch = {leg: legs[leg]["foot"] for leg in LEGS}
        self.points = {}
        for leg in LEGS:
            a = legs[leg]
            ankle = body.thigh_length * down(a["thigh"]) + body.shank_length * down(a["shank"])
            self.points[leg] = {"ankle": ankle, "heel": foot_point(ankle, a["foot"], heel_local(body)),
                                "toe": foot_point(ankle, a["foot"], toe_local(body))}
        # the walker reads them one sample and one point at a time: as Python floats, which cost a
        # fraction of numpy's per-element indexing (the same IEEE arithmetic, so the same numbers)
        self.xs = {leg: {name: p[0].tolist() for name, p in pts.items()} for leg, pts in self.points.items()}
        self.ys = {leg: {name: p[1].tolist() for name, p in pts.items()} for leg, pts in self.points.items()}
        self.pitches = {leg: p.tolist() for leg, p in self.pitch.items()}
        # the segments (CoMs, orientations) and the centre of mass in the same frame: the ZMP (Eq 6)
        # of a pose tried, which decides where the robot rests when the chain, out of shape, cannot
        # keep both feet on the floor
        segments = segment_positions(body, np.zeros((2, n)), np.zeros(n), legs)
        orientations = orientations_by_segment(np.zeros(n), legs)
        self.masses, self.inertias = body.masses(), body.inertias()
        self.segments = np.stack([segments[name] for name in SEGMENT_NAMES], axis=-1)  # (2, n, segments)
        self.orientations = np.stack([orientations[name] for name in SEGMENT_NAMES], axis=-1)  # (n, segments)
        com = np.tensordot(self.segments, self.masses, axes=([2], [0])) / self.masses.sum()
        self.com = (com[0].tolist(), com[1].tolist())

    def point(self, leg: str, name: str, k: int, theta: float) -> tuple[float, float]:
        x, y = self.xs[leg][name][k], self.ys[leg][name][k]
        c, s = math.cos(theta), math.sin(theta)
        return c * x - s * y, s * x + c * y

    def com_x(self, k: int, theta: float) -> float:
        """The centre of mass's x from the hip, the trunk turned by theta."""
        return math.cos(theta) * self.com[0][k] - math.sin(theta) * self.com[1][k]

    def segments_at(self, k: int, hip, theta: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The segments' CoM x, y and orientations (segments,) in a pose."""
        c, s = math.cos(theta), math.sin(theta)
        x, y = self.segments[0, k], self.segments[1, k]
        return hip[0] + c * x - s * y, hip[1] + s * x + c * y, self.orientations[k] + theta


@dataclass
class _Pivot:
    leg: str
    name: str      # "heel" or "toe"
    floor_x: float


def _double_support(chain: _Chain, k: int, rear: _Pivot, front: _Pivot, w: float):
    """(hip, theta, slip) with both pivots on the floor, the hip's x blended by ``w``."""
    xs, ys = chain.xs, chain.ys
    rx, ry = xs[rear.leg][rear.name][k], ys[rear.leg][rear.name][k]
    dx, dy = xs[front.leg][front.name][k] - rx, ys[front.leg][front.name][k] - ry
    theta = -math.atan(dy / dx) if dx != 0 else 0.0  # the line between the pivots is horizontal
    pr, pf = chain.point(rear.leg, rear.name, k, theta), chain.point(front.leg, front.name, k, theta)
    x_rear, x_front = rear.floor_x - pr[0], front.floor_x - pf[0]
    return ((1 - w) * x_rear + w * x_front, -pr[1]), theta, abs(x_front - x_rear)


def _look_back(held: list[int], k: int, height: float, marks: np.ndarray, undo) -> None:
    """The contact band's look-back for a point of a supporting foot at ``height``: within LANDING
    of the floor it counts as touching, and ``held`` keeps the samples since it last touched; once
    it rises past LANDING it has not touched since it last did, so those samples of ``marks`` go
    back to ``undo``.  (The plan's own joints lift a foot straight past LANDING: nothing changes.)"""
    if height <= TOUCH:
        held.clear()
    elif height <= LANDING:
        held.append(k)
    else:
        marks[held] = undo
        held.clear()


class _Walker:
    """The sequence of contact phases over the samples (see the module)."""

    def __init__(self, chain: _Chain, time: np.ndarray, double_support_time: float):
        self.chain, self.time, self.td = chain, time, double_support_time
        n = len(time)
        self.hip, self.theta = np.zeros((2, n)), np.zeros(n)
        self.contact = {leg: np.full(n, SWING) for leg in LEGS}
        self.slips: list[float] = [0.0]
        self.breaks: list[int] = []  # samples where a foot's pivot changes within a contact phase
        self.junctions: list[int] = []  # samples where the constraint that sets the pose changes
        self.resting = None  # the (stance end, rear end) a single support rests on (``_rest_on_both``)
        self.settled = {leg: np.zeros(n, bool) for leg in LEGS}  # a foot's far end within the band (``_far_end``)
        self.far_hovering: dict[str, list[int]] = {leg: [] for leg in LEGS}

    def start(self, rear: str, start_hip_x: float) -> None:
        """The pattern opens with a double support: the rear foot flat, about to roll over its toe;
        the front foot just landed on its heel (the start pose, trunk upright)."""
        c = self.chain
        hip = np.array([start_hip_x, -c.points[rear]["toe"][1, 0]])
        self.rear = _Pivot(rear, "toe", float(hip[0] + c.points[rear]["toe"][0, 0]))
        front = OTHER[rear]
        self.front = _Pivot(front, "heel", float(hip[0] + c.points[front]["heel"][0, 0]))
        self.touchdown, self.front_least = self.time[0], math.inf
        self.stance = None

    def run(self) -> None:
        for k in range(len(self.time)):
            if self.stance is None:
                self._double(k)
            else:
                self._single(k)
        if self.stance is not None and self.airborne and self.band_from is not None:
            # the walk ends at rest with the swing foot a hair above the floor, approaching it (a
            # lagging leg closes the last gap slower and slower: it never touches): the robot
            # stands on both feet, the swing one supporting since it came within LANDING
            swing = OTHER[self.stance]
            self.contact[swing][self.band_from:] = FLAT

    def _double(self, k: int) -> None:
        c = self.chain
        if c.xs[self.front.leg]["ankle"][k] < c.xs[self.rear.leg]["ankle"][k]:
            # the chain has put the front foot behind the rear one: they change roles (by the
            # ankles: on short steps a front heel can stand behind the rear toe, feet side by side)
            self.rear, self.front = self.front, self.rear
            self.front_least = math.inf
            self.breaks.append(k)  # the pivots change: a new contact phase for Eq 6's derivatives
        w = _smooth((self.time[k] - self.touchdown) / self.td) if self.td > 0 else 1.0
        hip, theta, slip = _double_support(c, k, self.rear, self.front, w)
        rear = self.rear
        other = "heel" if rear.name == "toe" else "toe"
        body = c.body
        length = body.heel_to_ankle + body.ankle_to_toe
        moved = rear.floor_x + (-length if other == "heel" else length)
        if hip[1] + c.point(rear.leg, other, k, theta)[1] < -TOUCH and abs(moved - self.front.floor_x) >= 0.5 * length:
            # the chain turns the rear foot's other end into the floor: it pivots about that one
            # now, set on the floor where the foot, flat, puts it (a new contact phase).  Not onto
            # a point that nearly meets the front pivot (feet side by side on a short step): the
            # line between the two would no longer fix the trunk; the end's depth is reported
            rear.floor_x = moved
            rear.name = other
            self.breaks.append(k)
            hip, theta, slip = _double_support(c, k, self.rear, self.front, w)
        front = self.front
        gap = hip[1] + c.point(front.leg, "toe" if front.name == "heel" else "heel", k, theta)[1]
        self.front_least = min(self.front_least, gap)  # how close the front foot came to flat
        rolled_back = self.front_least <= SETTLE_GAP and gap > self.front_least + ROLL_BACK
        if gap <= TOUCH or rolled_back:
            # lift-off: the front foot is down flat, or the chain has stopped rolling it down
            # (it turns it back up): the weight is on it, and from the next sample on it stands
            # flat about its pivot while the rear foot leaves the floor
            self.slips.append(slip)
            self._begin_single(self.front, self.rear)
            if gap > TOUCH or (1 - w) * slip > JUMP:
                # it settles flat from the next sample, or the hip, not yet passed over to the
                # front foot's no-slip position (a touchdown less than Td ago), takes it at once:
                # a jump, so a new phase for Eq 6's derivatives
                self.breaks.append(k + 1)
            else:
                self.junctions.append(k + 1)  # a new constraint: the pose's rate may jump (a kink)
        else:
            self.slips[-1] = max(self.slips[-1], slip)
        self.hip[:, k], self.theta[k] = hip, theta
        for pivot in (self.rear, self.front):
            self.contact[pivot.leg][k] = self._code(pivot, k, theta)
        rear = self.rear
        far = "heel" if rear.name == "toe" else "toe"
        self._far_end(rear.leg, k, hip[1] + c.point(rear.leg, far, k, theta)[1])

    def _far_end(self, leg: str, k: int, height: float) -> None:
        """The contact band for a supporting rear foot's far end: within LANDING of the floor it
        touches (the foot supports from heel to toe, as a flat one: the robot settles it down by
        that hair), unless the chain goes on to lift it past LANDING; then it has not touched since
        it last did."""
        if TOUCH < height <= LANDING:
            self.settled[leg][k] = True
        _look_back(self.far_hovering[leg], k, height, self.settled[leg], False)

    def _code(self, pivot: _Pivot, k: int, theta: float) -> int:
        if abs(self.chain.pitches[pivot.leg][k] + theta) <= FLAT_PITCH:
            return FLAT
        return HEEL if pivot.name == "heel" else TOE

    def _begin_single(self, pivot: _Pivot, rear: _Pivot | None = None) -> None:
        """Single support on the foot of ``pivot``, flat, the pivot it came down about staying put;
        the ``rear`` foot still touches the floor (and supports) until the chain lifts it off."""
        self.stance, self.airborne, self.swing_low, self.descending = pivot.leg, False, math.inf, False
        self.resting = None
        self.hovering: list[int] = []  # samples the rear foot supported from just above the floor
        self.band_from = None  # where the swing foot came down within LANDING of the floor, and stayed
        local = heel_local(self.chain.body) if pivot.name == "heel" else toe_local(self.chain.body)
        self.anchor = (float(pivot.floor_x - local[0]), float(-local[1]))
        self.rear_floor_x = None if rear is None else rear.floor_x
        self.rear_name = None if rear is None else rear.name
        self.rear_anchor_x = self.rear_floor_x  # where the rear foot's pivot stands (``_rear_flat``)

    def _single(self, k: int) -> None:
        c, s = self.chain, self.stance
        swing = OTHER[s]
        if self.resting == REAR_FLAT:
            # resting on the rear foot, the stance foot a hair above the floor: were it to come down
            # now, it would come down flat where it is (and the rear foot, were it to lift, leaves
            # from where it stands: ``rear_anchor_x``), so neither change of rest makes the pose jump
            hip, theta = self._rear_flat(k, swing)
            self.anchor = (hip[0] + c.point(s, "ankle", k, theta)[0], self.anchor[1])
        theta = -c.pitches[s][k]
        ankle = c.point(s, "ankle", k, theta)
        hip = (self.anchor[0] - ankle[0], self.anchor[1] - ankle[1])
        heights = {p: hip[1] + c.point(swing, p, k, theta)[1] for p in ("heel", "toe")}
        low = min(heights, key=heights.get)
        lowest, before, was_descending = heights[low], self.swing_low, self.descending
        self.swing_low, self.descending = lowest, lowest < before
        rested = None
        on_floor = not self.airborne and self.rear_floor_x is not None  # the rear foot has not left it
        # whether the stance foot, flat, holds the robot (its ZMP over the soles on the floor)
        holds = on_floor and lowest >= -TOUCH and self._rest_state(k, s, swing, hip, theta)[1]
        if on_floor and (self.resting is not None or lowest < -TOUCH or (lowest <= LANDING and not holds)):
            # the chain presses the rear foot into the floor while the front one stands flat, or
            # holds it a hair above the floor while the ZMP is not over the soles on the floor, or
            # the robot already rests elsewhere (however far the stance foot flat would lift the
            # rear one: it is not standing flat on it): it rests on both instead, or on the rear foot, on
            # the line through one end of each foot (or the rear sole) that leaves no sole point
            # under the floor and the ZMP over it (the front foot tips about an end by the little
            # the chain is out of shape, as the plant's robot settles onto both feet or rocks back)
            rested = self._rest_on_both(k, s, swing, theta, pressed=lowest < -TOUCH)
            if (rested is None or rested[2] != self.resting) and holds:
                rested = None  # the rest it was on has turned over, onto the stance foot flat
            if rested is not None:
                hip, theta = rested[:2]
                heights = {p: hip[1] + c.point(swing, p, k, theta)[1] for p in ("heel", "toe")}
                low = min(heights, key=heights.get)
                lowest = heights[low]
        if on_floor and (rested is None or rested[2] != REAR_FLAT):
            self.rear_anchor_x = hip[0] + c.point(swing, self.rear_name, k, theta)[0]
        pair = None if rested is None else rested[2]
        if pair != self.resting:  # the ends resting on the floor change: a new constraint
            self.resting = pair
            self.junctions.append(k)
        if not self.airborne and lowest <= LANDING and self.rear_floor_x is not None:
            # the rear foot has not yet left the floor (a flat-footed double support: the weight
            # is on the front foot, flat, and the rear one still supports where it touches the
            # floor); its pivot sliding over the floor is the feet's slide.  A rear foot that the
            # chain holds a hair above the floor (within LANDING, as for a landing foot) still
            # supports, the robot tipping onto it by that hair (the plant's does), unless the
            # chain goes on to lift it past LANDING: then it left when it last touched
            self.contact[swing][k] = self._code(_Pivot(swing, low, 0.0), k, theta)
            self._far_end(swing, k, max(heights.values()))
            if lowest <= TOUCH:
                x = hip[0] + c.point(swing, self.rear_name, k, theta)[0]
                self.slips[-1] = max(self.slips[-1], abs(x - self.rear_floor_x))
        if self.rear_floor_x is not None:
            _look_back(self.hovering, k, lowest, self.contact[swing], SWING)
            if lowest > LANDING:
                self.rear_floor_x = None  # it has left the floor: it supports no more, nor did it since it last touched
        if lowest > LANDING:
            self.airborne = True  # a foot lands only after it has left the floor
            self.band_from = None
        elif self.airborne and self.band_from is None:
            self.band_from = k  # the swing foot has come down within LANDING of the floor
        closest = was_descending and not self.descending and before <= LANDING
        if self.airborne and (lowest <= TOUCH or closest
                              or (lowest <= LANDING and not self._stance_holds(k, s, hip, theta))):
            # on the floor, or as close as it comes (it rises again), or within LANDING while the
            # stance foot alone does not hold the robot (its ZMP not over the stance sole: the robot
            # tips onto the swing foot by that hair, as onto a rear foot held as close; the plant's
            # stands on both feet): the sole takes up the gap
            rear, front = self._landing(k, s, swing, low, hip, theta)
            if lowest <= TOUCH or self._lands(k, rear, front):
                self._touch_down(k, rear, front)
                self._double(k)
                return
        self.hip[:, k], self.theta[k] = hip, theta
        self.contact[s][k] = FLAT

    def _zmp(self, k: int, hip, theta: float) -> float:
        """The ZMP (Eq 6) the robot would have were it in this pose at sample k: at k - 1, from
        the poses at k - 2, k - 1 and this one (a sample late, the first a stencil can give); its
        centre of mass where a change of rest lies within that stencil (no acceleration to use)."""
        c = self.chain
        if k < 2 or (self.junctions and self.junctions[-1] >= k - 1) or (self.breaks and self.breaks[-1] >= k - 1):
            return hip[0] + c.com_x(k, theta)
        poses = [c.segments_at(j, self.hip[:, j], self.theta[j]) for j in (k - 2, k - 1)]
        poses.append(c.segments_at(k, hip, theta))
        x, y, o = (np.stack([p[i] for p in poses], axis=-1) for i in range(3))
        dt = self.time[k] - self.time[k - 1]

        def dd(v):
            return (v[:, 2:3] - 2 * v[:, 1:2] + v[:, 0:1]) / (dt * dt)

        return float(zmp_x(c.masses, c.inertias, x[:, 1:2], y[:, 1:2], dd(x), dd(y), dd(o))[0]) + \
            (hip[0] + c.com_x(k, theta)) - (self.hip[0, k - 1] + c.com_x(k - 1, self.theta[k - 1]))

    def _rear_flat(self, k: int, rear: str):
        """(hip, theta) with the rear foot flat, its pivot where it stands (``rear_anchor_x``)."""
        c = self.chain
        theta = -c.pitches[rear][k]
        pr = c.point(rear, self.rear_name, k, theta)
        return (self.rear_anchor_x - pr[0], -pr[1]), theta

    def _resting_span(self, k: int, legs, hip, theta: float) -> tuple[float, float, float]:
        """(lowest sole point, and the x span of the soles resting on the floor) in a pose: a foot
        whose lower end rests on the floor supports from heel to toe while it is flat (pitched
        within ``FLAT_FOOT_PITCH``, the support polygon's rule), otherwise at that end."""
        c = self.chain
        lowest, xs = math.inf, []
        for leg in legs:
            ends = [(hip[1] + y, hip[0] + x) for x, y in (c.point(leg, p, k, theta) for p in ("heel", "toe"))]
            low = min(ends)
            lowest = min(lowest, low[0])
            if low[0] <= RESTING:
                xs += [x for _, x in ends] if abs(c.pitches[leg][k] + theta) <= FLAT_FOOT_PITCH else [low[1]]
        return lowest, (min(xs) if xs else math.inf), (max(xs) if xs else -math.inf)

    def _stance_holds(self, k: int, stance: str, hip, theta: float) -> bool:
        """Whether the stance foot alone holds the robot in a pose: the ZMP over its sole."""
        _, lo, hi = self._resting_span(k, (stance,), hip, theta)
        return lo <= self._zmp(k, hip, theta) <= hi

    def _rest_state(self, k: int, stance: str, rear: str, hip, theta: float) -> tuple[bool, bool]:
        """(on the floor, balanced) for a pose: no sole point below the floor, and the ZMP over the
        soles resting on it (for the stance foot flat: whether it holds the robot)."""
        lowest, lo, hi = self._resting_span(k, (stance, rear), hip, theta)
        if lowest < -RESTING:
            return False, False
        return True, lo <= self._zmp(k, hip, theta) <= hi

    def _rests(self, k: int, stance: str, rear: str) -> list:
        """The poses (hip, theta, resting) resting on the floor other than the stance foot flat:
        one end of the stance foot at its floor position (where the flat foot puts it) and one end
        of the rear foot on the floor (``resting`` = (stance end, rear end)), or the rear foot flat
        where it stands (``REAR_FLAT``)."""
        c = self.chain
        out = []
        for end in ("heel", "toe"):
            local = heel_local(c.body) if end == "heel" else toe_local(c.body)
            floor_x = self.anchor[0] + local[0]  # the flat foot's end (local y: the sole's depth below the ankle)
            for other in ("heel", "toe"):
                dx = c.xs[rear][other][k] - c.xs[stance][end][k]
                dy = c.ys[rear][other][k] - c.ys[stance][end][k]
                if dx == 0:
                    continue
                theta = -math.atan(dy / dx)
                pe = c.point(stance, end, k, theta)
                out.append(((floor_x - pe[0], -pe[1]), theta, (end, other)))
        out.append((*self._rear_flat(k, rear), REAR_FLAT))
        return out

    def _rest_on_both(self, k: int, stance: str, rear: str, flat_theta: float, pressed: bool = True):
        """Where the robot rests when the stance foot, flat, does not hold it (``_rests``): the
        rest it rested on at the last sample while that one stays on the floor and balanced (a
        rocker does not turn over while its ZMP stays over the edge it rests on);
        otherwise, of the balanced ones, the one turning the body least from the stance foot
        flat.  If none is balanced: for a rear foot the chain presses into the floor
        (``pressed``) the line turning least, otherwise None (the robot tips: the ZMP says so)."""
        best = fallback = None
        for hip, theta, resting in self._rests(k, stance, rear):
            floor, balanced = self._rest_state(k, stance, rear, hip, theta)
            if not floor:
                continue
            turn = abs(theta - flat_theta)
            if balanced:
                if resting == self.resting:
                    return hip, theta, resting
                if best is None or turn < abs(best[1] - flat_theta):
                    best = (hip, theta, resting)
            elif resting != REAR_FLAT and (fallback is None or turn < abs(fallback[1] - flat_theta)):
                fallback = (hip, theta, resting)
        return best if best is not None else (fallback if pressed else None)

    def _landing(self, k: int, stance: str, swing: str, point: str, hip, theta: float) -> tuple[_Pivot, _Pivot]:
        """The (rear, front) pivots of the double support that a swing foot coming down at its
        ``point`` begins."""
        c = self.chain
        landed = _Pivot(swing, point, float(hip[0] + c.point(swing, point, k, theta)[0]))
        at = {end: float(hip[0] + c.point(stance, end, k, theta)[0]) for end in ("heel", "toe")}
        near = 0.5 * (c.body.heel_to_ankle + c.body.ankle_to_toe)
        if c.xs[swing]["ankle"][k] >= c.xs[stance]["ankle"][k]:
            # the usual step: the stance foot rolls over its toe behind the foot that landed; on a
            # step shorter than the foot (feet side by side) the two points can nearly meet, and
            # the line between them no longer fixes the trunk: the stance foot's heel serves then.
            # Which foot is in front is read from the ankles (as in a double support): on a short
            # step the swing foot's toe can come down just ahead of the stance heel from behind
            end = "toe" if landed.floor_x - at["toe"] >= near else "heel"
            return _Pivot(stance, end, at[end]), landed
        # the swing foot came down behind: it is the rear one, the stance foot rolls on its heel
        end = "heel" if at["heel"] - landed.floor_x >= near else "toe"
        return landed, _Pivot(stance, end, at[end])

    def _lands(self, k: int, rear: _Pivot, front: _Pivot) -> bool:
        """Whether a swing foot that comes as close as it comes, a hair above the floor, lands: not
        where taking up the gap would turn the robot about the pivots so that a sole goes more than
        ``SOLE_TOLERANCE`` into the floor (beside the stance foot's heel a rear toe cannot be
        brought down by turning about either end of it: the robot stands on, the foot hovering)."""
        c = self.chain
        hip, theta, _ = _double_support(c, k, rear, front, 0.0)
        return min(hip[1] + c.point(leg, p, k, theta)[1] for leg in LEGS for p in ("heel", "toe")) >= -SOLE_TOLERANCE

    def _touch_down(self, k: int, rear: _Pivot, front: _Pivot) -> None:
        self.rear, self.front = rear, front
        self.touchdown, self.stance, self.front_least = self.time[k], None, math.inf


KINK = 3.0  # a second difference this many times its neighbours' is a kink, not a curve


def _kinks(junctions: list[int], hip: np.ndarray, theta: np.ndarray) -> list[int]:
    """The junctions at which the pose's rate jumps: a real chain brings a foot down flat, or
    presses the rear one onto the floor, at a rate the new constraint stops at once.  Eq 6's
    second derivatives are taken within each phase, so a kink starts one; a junction the motion
    passes smoothly (the plan's own joints) does not.  The test: the pose's second difference
    across the junction against the same two samples either side of it.  Junctions nearer each
    other than Eq 6's ``STENCIL`` are all kinks: a robot that changes its rest every sample or two
    (two rests, each with its ZMP over the other, the pose jumping between them) has no smooth
    neighbour to compare with, and a stencil across such a jump is an impulse, not an acceleration
    (a chattering rest of the SMA walker read -3.7 m)."""
    q = np.vstack([hip, theta])
    n = q.shape[1]
    out = []
    every = sorted(set(junctions))

    def d2(i: int) -> np.ndarray:
        return np.abs(q[:, i + 1] - 2 * q[:, i] + q[:, i - 1])

    for i, j in enumerate(every):
        if not 3 <= j <= n - 4:
            continue
        crowded = (i > 0 and j - every[i - 1] < STENCIL) or (i + 1 < len(every) and every[i + 1] - j < STENCIL)
        if crowded or np.any(np.maximum(d2(j - 1), d2(j)) > KINK * np.maximum(d2(j - 2), d2(j + 2)) + 1e-12):
            out.append(j)
    return out


def real_motion_from_joints(body: BodyModel, time: np.ndarray, joints: dict[str, np.ndarray],
                            start_hip_x: float, double_support_time: float, polygon: str = DEFAULT_POLYGON,
                            rear_leg: str = "r") -> RealMotion:
    """The motion the real joint angles make of the robot on the floor, from the start pose (a
    double support with ``rear_leg`` behind, the hip at ``start_hip_x``); see the module."""
    chain = _Chain(body, joints, len(time))
    walker = _Walker(chain, time, double_support_time)
    walker.start(rear_leg, start_hip_x)
    walker.run()
    legs = segment_orientations(walker.theta, joints)
    kinks = _kinks(walker.junctions, walker.hip, walker.theta)
    starts = sorted(set(phase_starts(walker.contact)) | set(walker.breaks) | set(kinks))
    columns = motion_columns(body, time, walker.hip, walker.theta, legs, walker.contact, polygon, starts,
                             settled=walker.settled)
    heights = []
    for leg in LEGS:
        ankle = np.stack([columns[f"ankle_{leg}_x"], columns[f"ankle_{leg}_y"]])
        heights += [foot_point(ankle, legs[leg]["foot"], heel_local(body))[1],
                    foot_point(ankle, legs[leg]["foot"], toe_local(body))[1]]
        columns[f"contact_{leg}"] = (walker.contact[leg] != SWING).astype(float)
    columns["lowest_sole_y"] = np.minimum.reduce(heights)
    return RealMotion(columns=columns, contact=walker.contact, min_sole_height=float(columns["lowest_sole_y"].min()),
                      max_slip=float(max(walker.slips)))
