"""Ankle and hip trajectories of the walking pattern (the paper's Eq 1-5).

Time conventions (Huang et al. 2001, followed by the paper): one step lasts ``Tc``; it opens
with a double-support phase ``[0, Td]``.  Each foot repeats every two steps; within its own
period ``phi in [0, 2 Tc)`` a foot

* ``[0, Td)``          rolls over its toe, heel rising, pitch 0 -> -qb (Eq 1, contact phase);
* ``[Td, Tc)``         swings, apex (Lam, Ham) at ``Tm`` (Eq 1-2, polynomial swing);
* ``[Tc, Tc + Td)``    lands on its heel with pitch qf and rolls down flat (contact phase);
* ``[Tc + Td, 2 Tc)``  stands flat, carrying the body in single support.

The right foot starts its period at t = 0 at x = 0; the left one is a step (Tc) ahead.
Angles are counter-clockwise positive with x forward and y up, so a foot pitch > 0 lifts the
toe.  Everything is SI: m, s, rad.

Contact phases are geometric: the ankle turns about the toe (or heel) with the foot, so its
path is sinusoidal in the foot angle, ``Laf (1 - cos q) + Lan sin q`` etc. (Eq 1).  The foot
angle itself varies as ``q = qb I_s(p, p)`` (regularised incomplete beta function) with ``s``
the phase's normalised time.  This is our reading of the paper's exponent ``p``: the larger p,
the more sharply the roll accelerates the foot (its peak angular velocity and acceleration
grow with p), while the foot always leaves and reaches the floor without angular velocity or
acceleration.  (A profile such as ``qb s^p`` throws the ankle into the swing at ``p qb / Td``,
several times the swing's mean speed, and C2 matching at the short contact phase then makes the
swing polynomials overshoot and run backwards.)  p >= 3 keeps
position, velocity and acceleration continuous where the foot leaves or reaches flat.

Swing phases are polynomials whose coefficients are solved from the transition conditions of
Eq 1 (position, velocity and acceleration equal to the contact phases' at ``Td`` and ``Tc``,
apex position at ``Tm``):

* x: two 4th-order pieces meeting at ``Tm`` with ``x = Lam`` there, C2 at the join;
* y: a 5th-order piece up to the apex and a 4th-order piece after it, ``y = Ham`` with zero
  vertical velocity at ``Tm``, C2 at the join;
* foot pitch: one 5th-order piece from toe-off to heel strike.

Hip (Eq 3-5): x by two cubics on ``[0, Td]`` and ``[Td, Tc]`` through ``xed`` (hip ahead of the
rear ankle when double support starts) and ``Ds - xsd`` (hip behind the front ankle when it
ends), with the periodic C2 conditions of Eq 4.  y by two cubics with the minimum ``hmin`` in
the middle of double support (``0.5 Td``) and the maximum ``hmax`` in the middle of single
support.  The paper's text prints that instant as ``Tf = 0.5 (Tc - Td)``, which lies *inside*
double support whenever Td > Tc/3; we read it as ``Tf = 0.5 (Tc + Td)``, the middle of single
support.  With this reading both cubics last Tc/2, and that is exactly what makes the hip's
vertical acceleration continuous at the extrema.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import beta, betainc

from .body import BodyModel


class PatternError(ValueError):
    """A walking pattern that cannot be built (bad timing, unreachable pose...)."""


# --- piecewise polynomials ---------------------------------------------------------------


@dataclass(frozen=True)
class Piecewise:
    """Polynomial pieces on ``[breaks[i], breaks[i+1])``, coefficients in ascending powers of
    the local time ``t - breaks[i]``."""

    breaks: np.ndarray  # (n + 1,)
    coefficients: tuple[np.ndarray, ...]  # n arrays

    def evaluate(self, t: np.ndarray, derivative: int = 0) -> np.ndarray:
        t = np.asarray(t, float)
        piece = np.clip(np.searchsorted(self.breaks, t, side="right") - 1, 0, len(self.coefficients) - 1)
        out = np.empty_like(t)
        for i, c in enumerate(self.coefficients):
            mask = piece == i
            if mask.any():
                out[mask] = _polyval(c, t[mask] - self.breaks[i], derivative)
        return out


def _power_row(degree: int, tau: float, derivative: int) -> np.ndarray:
    """d^k/dtau^k of [1, tau, tau^2, ...] at tau."""
    row = np.zeros(degree + 1)
    for n in range(derivative, degree + 1):
        factor = 1.0
        for j in range(derivative):
            factor *= n - j
        row[n] = factor * tau ** (n - derivative)
    return row


def _polyval(coefficients: np.ndarray, tau: np.ndarray, derivative: int) -> np.ndarray:
    c = np.asarray(coefficients, float)
    for _ in range(derivative):
        c = c[1:] * np.arange(1, len(c))
    if len(c) == 0:
        return np.zeros_like(tau)
    return np.polynomial.polynomial.polyval(tau, c)


def solve_piecewise(breaks, degrees, values, equal=()) -> Piecewise:
    """Solve polynomial pieces from linear boundary conditions.

    ``values``: (piece, local time, derivative order, value) conditions;
    ``equal``: (piece a, local time a, piece b, local time b, derivative order) conditions
    equating two pieces' derivatives (joins between pieces, periodicity across steps).
    The system must be square and regular.
    """
    breaks = np.asarray(breaks, float)
    offsets = np.concatenate([[0], np.cumsum([d + 1 for d in degrees])])
    n = offsets[-1]

    def row(piece, tau, k):
        r = np.zeros(n)
        r[offsets[piece]:offsets[piece + 1]] = _power_row(degrees[piece], tau, k)
        return r

    rows = [row(p, tau, k) for p, tau, k, _ in values]
    rows += [row(pa, ta, k) - row(pb, tb, k) for pa, ta, pb, tb, k in equal]
    rhs = [v for *_, v in values] + [0.0] * len(equal)
    a = np.array(rows)
    if a.shape != (n, n):
        raise PatternError(f"polynomial conditions: {a.shape[0]} equations for {n} coefficients")
    try:
        coefficients = np.linalg.solve(a, np.array(rhs))
    except np.linalg.LinAlgError as exc:
        raise PatternError("polynomial conditions are singular (coincident phase instants)") from exc
    return Piecewise(breaks, tuple(coefficients[offsets[i]:offsets[i + 1]] for i in range(len(degrees))))


def _joins(breaks, piece: int, orders) -> list:
    """Continuity of the given derivative orders where ``piece`` meets the next one."""
    return [(piece, breaks[piece + 1] - breaks[piece], piece + 1, 0.0, k) for k in orders]


# --- gait parameters at robot scale ----------------------------------------------------------


@dataclass(frozen=True)
class GaitParameters:
    """The pattern's gait parameters at robot scale (SI)."""

    cycle_time: float  # Tc
    double_support_time: float  # Td
    apex_time: float  # Tm, from the start of the step (Td < Tm < Tc)
    step_length: float  # Ds
    toe_off_angle: float  # qb
    heel_strike_angle: float  # qf
    ankle_apex_height: float  # Ham, above the floor
    ankle_apex_x: float  # Lam, from where the ankle left
    hip_height_min: float  # hmin, above the floor
    hip_height_max: float  # hmax
    swing_exponent: float  # p

    def check(self) -> None:
        tc, td, tm = self.cycle_time, self.double_support_time, self.apex_time
        if not 0 < td < tm < tc:
            raise PatternError(f"need 0 < Td < Tm < Tc, got Td={td:g} s, Tm={tm:g} s, Tc={tc:g} s")
        if not 0 < self.ankle_apex_x < 2 * self.step_length:
            raise PatternError(f"ankle apex x Lam={self.ankle_apex_x:g} m must lie within the swing (0, 2 Ds)")
        if self.hip_height_min > self.hip_height_max:
            raise PatternError("hip_height_min is above hip_height_max")


# --- contact-phase geometry (Eq 1) -----------------------------------------------------------


def _rotate(v: tuple[float, float], theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    c, s = np.cos(theta), np.sin(theta)
    return v[0] * c - v[1] * s, v[0] * s + v[1] * c


def rolling_ankle(pivot_x: np.ndarray, lever: tuple[float, float], theta, dtheta, ddtheta):
    """Ankle position, velocity and acceleration while the foot turns about a fixed point on the
    floor; ``lever`` is the pivot-to-ankle vector of the flat foot.  Returns (3, 2, n)."""
    fx, fy = _rotate(lever, theta)  # f(theta)
    dfx, dfy = -fy, fx  # f'(theta): f turned a quarter
    pos = np.stack([pivot_x + fx, fy])
    vel = np.stack([dfx * dtheta, dfy * dtheta])
    acc = np.stack([-fx * dtheta**2 + dfx * ddtheta, -fy * dtheta**2 + dfy * ddtheta])
    return np.stack([pos, vel, acc])


def roll_profile(s: np.ndarray, p: float):
    """Foot-roll progress over a contact phase and its first two derivatives in s.

    The regularised incomplete beta function ``I_s(p, p)``: it goes 0 -> 1 with slope
    ``s^(p-1) (1-s)^(p-1) / B(p, p)``, so for p >= 3 both its slope and its curvature vanish at
    both ends (p = 3 is the minimum-jerk quintic ``10 s^3 - 15 s^4 + 6 s^5``).  The foot leaves
    and meets the flat position, and the swing, without angular velocity or acceleration; the
    larger p, the more the roll is concentrated mid-phase (higher peak angular velocity and
    acceleration).
    """
    s = np.asarray(s, float)
    norm = beta(p, p)
    value = betainc(p, p, s)
    slope = s ** (p - 1) * (1 - s) ** (p - 1) / norm
    curvature = (p - 1) * (s ** (p - 2) * (1 - s) ** (p - 1) - s ** (p - 1) * (1 - s) ** (p - 2)) / norm
    return value, slope, curvature


def toe_roll_pitch(s: np.ndarray, gait: GaitParameters):
    """Foot pitch over [0, Td] (heel rising, 0 -> -qb), with its first two time derivatives."""
    u, du, ddu = roll_profile(s, gait.swing_exponent)
    qb, td = gait.toe_off_angle, gait.double_support_time
    return -qb * u, -qb * du / td, -qb * ddu / td**2


def heel_roll_pitch(s: np.ndarray, gait: GaitParameters):
    """Foot pitch over [Tc, Tc + Td] (toe coming down, qf -> 0), with its time derivatives."""
    u, du, ddu = roll_profile(1.0 - s, gait.swing_exponent)
    qf, td = gait.heel_strike_angle, gait.double_support_time
    return qf * u, -qf * du / td, qf * ddu / td**2


def toe_roll(phi, gait: GaitParameters, ankle_to_toe: float, ankle_height: float):
    """Contact phase [0, Td) of Eq 1: the foot turns about its toe (at x = Laf from where the
    ankle stood).  Returns ankle (3, 2, n) and pitch (pos, vel, acc)."""
    th, dth, ddth = toe_roll_pitch(np.asarray(phi, float) / gait.double_support_time, gait)
    return rolling_ankle(ankle_to_toe, (-ankle_to_toe, ankle_height), th, dth, ddth), (th, dth, ddth)


def heel_roll(phi, gait: GaitParameters, heel_to_ankle: float, ankle_height: float):
    """Contact phase [Tc, Tc + Td) of Eq 1: the foot lands on its heel (Lab behind the ankle's
    final place 2 Ds) and turns down flat.  Returns ankle (3, 2, n) and pitch (pos, vel, acc)."""
    s = (np.asarray(phi, float) - gait.cycle_time) / gait.double_support_time
    th, dth, ddth = heel_roll_pitch(s, gait)
    pivot = 2 * gait.step_length - heel_to_ankle
    return rolling_ankle(pivot, (heel_to_ankle, ankle_height), th, dth, ddth), (th, dth, ddth)


@dataclass(frozen=True)
class AnkleTrajectory:
    """One foot's ankle path and pitch over its two-step period, at robot scale."""

    gait: GaitParameters
    heel_to_ankle: float  # Lab
    ankle_to_toe: float  # Laf
    ankle_height: float  # Lan
    swing_x: Piecewise
    swing_y: Piecewise
    swing_pitch: Piecewise

    def evaluate(self, phi: np.ndarray):
        """Ankle (3, 2, n) [pos/vel/acc][x/y] relative to where the foot started its period, and
        pitch (3, n), at foot phase ``phi`` in [0, 2 Tc)."""
        g = self.gait
        phi = np.asarray(phi, float)
        tc, td = g.cycle_time, g.double_support_time
        ankle = np.zeros((3, 2, phi.size))
        pitch = np.zeros((3, phi.size))
        toe = phi < td
        swing = (phi >= td) & (phi < tc)
        heel = (phi >= tc) & (phi < tc + td)
        flat = phi >= tc + td
        a, th = toe_roll(phi[toe], g, self.ankle_to_toe, self.ankle_height)
        ankle[:, :, toe], pitch[:, toe] = a, np.stack(th)
        a, th = heel_roll(phi[heel], g, self.heel_to_ankle, self.ankle_height)
        ankle[:, :, heel], pitch[:, heel] = a, np.stack(th)
        for k in range(3):
            ankle[k, 0, swing] = self.swing_x.evaluate(phi[swing], k)
            ankle[k, 1, swing] = self.swing_y.evaluate(phi[swing], k)
            pitch[k, swing] = self.swing_pitch.evaluate(phi[swing], k)
        ankle[0, 0, flat] = 2 * g.step_length
        ankle[0, 1, flat] = self.ankle_height
        return ankle, pitch


def ankle_trajectory(gait: GaitParameters, body: BodyModel) -> AnkleTrajectory:
    """Solve the swing polynomials from the transition conditions of Eq 1."""
    gait.check()
    tc, td, tm = gait.cycle_time, gait.double_support_time, gait.apex_time
    start, start_pitch = toe_roll(np.array([td]), gait, body.ankle_to_toe, body.ankle_height)
    end, end_pitch = heel_roll(np.array([tc]), gait, body.heel_to_ankle, body.ankle_height)
    start, end = start[:, :, 0], end[:, :, 0]
    breaks = [td, tm, tc]
    h1, h2 = tm - td, tc - tm

    def ends(axis: int, last_piece: int, last_length: float):
        return [(0, 0.0, k, start[k, axis]) for k in range(3)] + [
            (last_piece, last_length, k, end[k, axis]) for k in range(3)]

    swing_x = solve_piecewise(
        breaks, [4, 4],
        ends(0, 1, h2) + [(0, h1, 0, gait.ankle_apex_x), (1, 0.0, 0, gait.ankle_apex_x)],
        _joins(breaks, 0, (1, 2)))
    swing_y = solve_piecewise(
        breaks, [5, 4],
        ends(1, 1, h2) + [(0, h1, 0, gait.ankle_apex_height), (1, 0.0, 0, gait.ankle_apex_height),
                          (0, h1, 1, 0.0), (1, 0.0, 1, 0.0)],
        _joins(breaks, 0, (2,)))
    swing_pitch = solve_piecewise(
        [td, tc], [5],
        [(0, 0.0, k, float(start_pitch[k][0])) for k in range(3)]
        + [(0, tc - td, k, float(end_pitch[k][0])) for k in range(3)])
    return AnkleTrajectory(gait, body.heel_to_ankle, body.ankle_to_toe, body.ankle_height,
                           swing_x, swing_y, swing_pitch)


# --- hip (Eq 3-5) ----------------------------------------------------------------------------


@dataclass(frozen=True)
class HipTrajectory:
    gait: GaitParameters
    x_step: Piecewise  # over one step [0, Tc], relative to the step's rear ankle
    y_step: Piecewise  # over [Td/2, Tc + Td/2]

    def evaluate(self, t: np.ndarray) -> np.ndarray:
        """Hip (3, 2, n): position, velocity, acceleration of x and y at times t >= 0."""
        g = self.gait
        t = np.asarray(t, float)
        tc = g.cycle_time
        k = np.floor(t / tc)
        tau = t - k * tc
        out = np.zeros((3, 2, t.size))
        for d in range(3):
            out[d, 0] = self.x_step.evaluate(tau, d)
        out[0, 0] += k * g.step_length
        # y is periodic with its own phase origin at Td/2
        t0 = 0.5 * g.double_support_time
        tau_y = t0 + np.mod(t - t0, tc)
        for d in range(3):
            out[d, 1] = self.y_step.evaluate(tau_y, d)
        return out


def hip_trajectory(gait: GaitParameters, xed: float, xsd: float) -> HipTrajectory:
    """Eq 3-4 for x (periodic C2 cubics through xed and Ds - xsd) and Eq 5 for y."""
    tc, td, ds = gait.cycle_time, gait.double_support_time, gait.step_length
    breaks = [0.0, td, tc]
    x_step = solve_piecewise(
        breaks, [3, 3],
        [(0, 0.0, 0, xed), (0, td, 0, ds - xsd), (1, 0.0, 0, ds - xsd), (1, tc - td, 0, ds + xed)],
        # C2 at Td, and Eq 4: velocity and acceleration at the end of a step equal those at its
        # start, so that consecutive steps join smoothly
        _joins(breaks, 0, (1, 2)) + [(0, 0.0, 1, tc - td, k) for k in (1, 2)])
    tf = 0.5 * (tc + td)  # middle of single support (the paper's "0.5 (Tc - Td)", see above)
    t0 = 0.5 * td
    hmin, hmax = gait.hip_height_min, gait.hip_height_max
    y_step = solve_piecewise(
        [t0, tf, t0 + tc], [3, 3],
        [(0, 0.0, 0, hmin), (0, 0.0, 1, 0.0), (0, tf - t0, 0, hmax), (0, tf - t0, 1, 0.0),
         (1, 0.0, 0, hmax), (1, 0.0, 1, 0.0), (1, t0 + tc - tf, 0, hmin), (1, t0 + tc - tf, 1, 0.0)])
    return HipTrajectory(gait, x_step, y_step)
