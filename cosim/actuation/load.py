"""Eq 12, the one-joint load of an actuator: I_e·θ̈ + c_r·θ̇ + τ_g + τ_s = τ_w.

Its three ingredients live here and only here: the inertia I_e a joint turns, the damping c_r
that the paper leaves unstated, and the load torque τ_g a pattern puts on the joint.  The
Modelica model ``SMAJointStandalone`` integrates the same equation inside the FMU.
"""

from __future__ import annotations

import math

import numpy as np

from ..model.body import LEGS, SEGMENT_NAMES, BodyModel
from ..model.kinematics import segment_positions
from ..model.zmp import second_derivative

ZETA = 0.7           # damping ratio of the SMA sizing's c_r on a wire-loaded joint (the paper gives no c_r)
# N.m.s/rad: the biped's own joint damping (its URDF and PyBullet's changeDynamics, plant/), and so
# Eq 12's c_r for a joint whose actuator FMU damps it itself (its torque's dtau/domega, a PD's K_d):
# the fast path's coupled one-joint load (real.py) adds no damping the plant's joint does not have.
# A c_r at ZETA there (until measured) damped the stance's sway mode, which the DC motors' K_d leaves
# at a damping ratio of about 0.016, and hid the rock back it makes at lift-off (docs/judges.md).
JOINT_DAMPING = 0.0


def eq12_inertia(body: BodyModel) -> dict[str, float]:
    """Eq 12's I_e per joint: the inertia about the joint of the segments it turns, standing
    straight -- the larger of the two sides, because a leg joint turns its distal segments in
    swing and the rest of the body in stance (with only the foot's inertia, a stance ankle would
    shake the whole body at the foot's own, much higher, frequency)."""
    zero = np.zeros(1)
    legs = {leg: {"thigh": zero, "shank": zero, "foot": zero} for leg in LEGS}
    pos = segment_positions(body, np.array([[0.0], [body.standing_hip_height]]), zero, legs)
    com = {n: pos[n][:, 0] for n in SEGMENT_NAMES}
    out = {}
    for leg in LEGS:
        distal_of = {"hip": ("thigh", "shank", "foot"), "knee": ("shank", "foot"), "ankle": ("foot",)}
        where = {"hip": np.array([0.0, body.standing_hip_height]), "knee": pos[f"knee_{leg}"][:, 0],
                 "ankle": pos[f"ankle_{leg}"][:, 0]}
        for joint, parts in distal_of.items():
            distal = {f"{p}_{leg}" for p in parts}
            sides = [0.0, 0.0]
            for name in SEGMENT_NAMES:
                seg = body.segments[name]
                inertia = seg.inertia + seg.mass * float(np.sum((com[name] - where[joint]) ** 2))
                sides[name in distal] += inertia
            out[f"{joint}_{leg}"] = max(sides)
    return out


def eq12_damping(stiffness: float, inertia: float, zeta: float = ZETA) -> float:
    """c_r of Eq 12 that damps a joint of ``inertia`` held by an actuator of ``stiffness``
    (N.m/rad) at the damping ratio ``zeta``: 2 ζ √(K I_e)."""
    return 2 * zeta * math.sqrt(max(stiffness, 0.0) * inertia)


def eq12_load_torque(sustained_torque: np.ndarray, inertia: float, theta_ref: np.ndarray, dt: float) -> np.ndarray:
    """τ_g of Eq 12 for a pattern: the sustained torque the pattern needs at the joint, less the
    part I_e·θ̈_ref of it that Eq 12's own inertia term carries, so that an actuator delivering
    the pattern's torque follows the pattern."""
    return sustained_torque - inertia * second_derivative(theta_ref, dt)


def eq12_implicit_rate(omega: float, dt: float, tau_now: float, tau_slope: float, tau_load: float, damping: float,
                       inertia: float) -> float:
    """θ̇ after ``dt`` of Eq 12 with the actuator's torque linear in the new rate,
    τ = ``tau_now`` + ``tau_slope``·θ̇⁺ (a bias spring, if any, is inside it), and the damping
    c_r·θ̇⁺ at the new rate too: I_e (θ̇⁺ − θ̇)/dt = τ − c_r θ̇⁺ − τ_g, solved for θ̇⁺."""
    return (inertia * omega / dt + tau_now - tau_load) / (inertia / dt + damping - tau_slope)
