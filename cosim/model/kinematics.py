"""Inverse and forward kinematics of the sagittal leg; segment centre-of-mass positions.

Angles are counter-clockwise positive, x forward, y up.  A segment's absolute orientation
``theta`` is its rotation from its reference pose: legs hanging straight down, the trunk
upright, the foot flat.  So a thigh with ``theta > 0`` swings forward.  Joint angles are
relative: hip flexion ``thigh - trunk``, knee flexion ``thigh - shank`` (> 0 bent), ankle
dorsiflexion ``foot - shank``.  The knee bends forward, as a human's does.
"""

from __future__ import annotations

import numpy as np

from .body import BodyModel


class UnreachableError(ValueError):
    """The leg cannot reach the ankle from the hip (too far, or too close)."""


def leg_inverse_kinematics(hip: np.ndarray, ankle: np.ndarray, thigh: float, shank: float,
                           time: np.ndarray | None = None, leg: str = "") -> tuple[np.ndarray, np.ndarray]:
    """Thigh and shank orientations from hip and ankle positions, arrays (2, n) -> (n,), (n,).

    Law of cosines in the hip-knee-ankle triangle.  A pose the leg cannot reach raises
    :class:`UnreachableError` naming the first instant and by how much it misses.
    """
    dx, dy = ankle[0] - hip[0], ankle[1] - hip[1]
    reach = np.hypot(dx, dy)
    longest, shortest = thigh + shank, abs(thigh - shank)
    bad = (reach > longest * (1 + 1e-12)) | (reach < shortest)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        when = f" at t = {time[i]:.4f} s" if time is not None else ""
        miss = reach[i] - longest if reach[i] > longest else shortest - reach[i]
        side = {"r": "right ", "l": "left "}.get(leg, "")
        raise UnreachableError(
            f"the {side}leg cannot reach its ankle{when}: hip-ankle distance {reach[i]:.4f} m, "
            f"leg {longest:.4f} m (misses by {miss * 1000:.2f} mm); lower the hip or change xed/xsd")
    reach = np.minimum(reach, longest)
    direction = np.arctan2(dx, -dy)  # hip->ankle line, from straight down
    cos_hip = (thigh**2 + reach**2 - shank**2) / (2 * thigh * reach)
    cos_knee = (thigh**2 + shank**2 - reach**2) / (2 * thigh * shank)
    theta_thigh = direction + np.arccos(np.clip(cos_hip, -1, 1))  # knee in front of the line
    knee_flexion = np.pi - np.arccos(np.clip(cos_knee, -1, 1))
    return theta_thigh, theta_thigh - knee_flexion


def down(theta: np.ndarray) -> np.ndarray:
    """Unit vector of a leg segment (proximal to distal) with orientation theta, (2, n)."""
    return np.stack([np.sin(theta), -np.cos(theta)])


def up(theta: np.ndarray) -> np.ndarray:
    """Unit vector of the trunk (hip to shoulder) with orientation theta."""
    return np.stack([-np.sin(theta), np.cos(theta)])


def foot_point(ankle: np.ndarray, pitch: np.ndarray, local: tuple[float, float]) -> np.ndarray:
    """A point fixed in the foot, ``local`` = (forward, up) from the ankle in the flat foot."""
    c, s = np.cos(pitch), np.sin(pitch)
    return np.stack([ankle[0] + local[0] * c - local[1] * s, ankle[1] + local[0] * s + local[1] * c])


def foot_com_local(body: BodyModel) -> tuple[float, float]:
    """The foot's CoM in the flat foot's frame: middle of the sole's length, half the ankle
    height below the ankle (Winter: halfway along the ankle-metatarsal line)."""
    return (0.5 * (body.ankle_to_toe - body.heel_to_ankle), -0.5 * body.ankle_height)


def heel_local(body: BodyModel) -> tuple[float, float]:
    return (-body.heel_to_ankle, -body.ankle_height)


def toe_local(body: BodyModel) -> tuple[float, float]:
    return (body.ankle_to_toe, -body.ankle_height)


def segment_positions(body: BodyModel, hip: np.ndarray, trunk: np.ndarray,
                      legs: dict[str, dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """CoM positions (2, n) of all segments, plus knee and ankle positions of each leg.

    ``legs[leg]`` holds orientations ``thigh``, ``shank``, ``foot``; the chain runs from the hip.
    """
    seg = body.segments
    out = {"trunk": hip + seg["trunk"].com_from_proximal * seg["trunk"].length * up(trunk)}
    for leg, angles in legs.items():
        knee = hip + body.thigh_length * down(angles["thigh"])
        ankle = knee + body.shank_length * down(angles["shank"])
        out[f"thigh_{leg}"] = hip + seg[f"thigh_{leg}"].com_from_proximal * body.thigh_length * down(angles["thigh"])
        out[f"shank_{leg}"] = knee + seg[f"shank_{leg}"].com_from_proximal * body.shank_length * down(angles["shank"])
        out[f"foot_{leg}"] = foot_point(ankle, angles["foot"], foot_com_local(body))
        out[f"knee_{leg}"] = knee
        out[f"ankle_{leg}"] = ankle
    return out


def orientations_by_segment(trunk: np.ndarray, legs: dict[str, dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Every segment's orientation by its name (``body.SEGMENT_NAMES``): the trunk's and the legs'."""
    out = {"trunk": trunk}
    for leg, angles in legs.items():
        for part in ("thigh", "shank", "foot"):
            out[f"{part}_{leg}"] = angles[part]
    return out


def joint_angles(trunk: np.ndarray, legs: dict[str, dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Relative joint angles from segment orientations (see the module's conventions)."""
    out = {}
    for leg, a in legs.items():
        out[f"hip_{leg}"] = a["thigh"] - trunk
        out[f"knee_{leg}"] = a["thigh"] - a["shank"]
        out[f"ankle_{leg}"] = a["foot"] - a["shank"]
    return out


def segment_orientations(trunk: np.ndarray, joints: dict[str, np.ndarray]) -> dict[str, dict[str, np.ndarray]]:
    """Inverse of :func:`joint_angles`: segment orientations from the trunk's and the joints'."""
    legs = {}
    for leg in ("r", "l"):
        thigh = trunk + joints[f"hip_{leg}"]
        shank = thigh - joints[f"knee_{leg}"]
        legs[leg] = {"thigh": thigh, "shank": shank, "foot": shank + joints[f"ankle_{leg}"]}
    return legs
