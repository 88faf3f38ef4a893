"""The biped as one chain standing on a flat foot, linearised about a pattern: the fast path's
coupled model of the real motion (``filter.real_trajectory: chain``; its stepping is
``actuation/chain.py``).

Eq 12 gives each joint its own inertia I_e and loads it with the torque the pattern needs there.
On a chain the joints are not alone: a stance ankle that gives turns the whole body above it, so
it moves the knee's and the hip's loads too, and in double support both feet on the floor close
the chain.  Here Eq 12 becomes, for the six joint angles θ near the pattern's θ_p, with the
*root* foot standing where it is (the foot that carries the robot; in double support the rear
one, until it lifts):

    M(θ_p) θ̈ = τ_actuators − ∇V(θ_p) − K_g(θ_p) (θ − θ_p) + Jᵀ f

M is the joint-space mass matrix of the chain on its root foot, ∇V gravity's torque (the
gradient of the potential energy), K_g its Hessian (gravity's stiffness: negative for a body
that topples), J the Jacobian of the other foot's heel and toe and f the floor's forces on them.
Velocity products (Coriolis) are left out: the slow gaits' rates are small (docs/judges.md, "The
chain", measures how little they weigh against the sizing's torques).  Everything here is a pure function over numpy
arrays; the root foot stands at the pattern's pitch (flat: the premise of the ZMP criterion;
``gait.feet: flat``) and the tilt it had when it became the root.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .body import JOINTS, LEGS, SEGMENT_NAMES, BodyModel
from .kinematics import down, foot_point, heel_local, orientations_by_segment, segment_orientations, segment_positions, toe_local
from .zmp import GRAVITY

# rad: the central differences of the mass matrix (first derivatives of positions, exact to
# round-off for this smooth kinematics) and of gravity's Hessian (second differences)
FIRST_STEP = 1e-6
SECOND_STEP = 1e-4
# the other foot's points, in the order of ``ChainMatrices.points``' columns
POINTS = ("heel_x", "heel_y", "toe_x", "toe_y")


def other_leg(leg: str) -> str:
    return "l" if leg == "r" else "r"


@dataclass(frozen=True)
class RootedPose:
    """A pose of the chain with its root foot's ankle at the origin."""

    hip: np.ndarray                     # (2, n)
    trunk: np.ndarray                   # (n,) rad
    positions: dict[str, np.ndarray]    # segment CoMs, knees and ankles (2, n)
    orientations: dict[str, np.ndarray]  # every segment's orientation (n,)
    points: np.ndarray                  # (4, n): the other foot's heel x, y and toe x, y


def rooted_pose(body: BodyModel, joints: dict[str, np.ndarray], root: str, pitch: np.ndarray) -> RootedPose:
    """The chain's pose from its joint angles, its ``root`` foot's ankle at the origin and that
    foot at ``pitch``: the root leg's joints fix its shank, thigh and so the trunk (the
    kinematics' conventions), and the rest hangs from the hip."""
    shank = pitch - joints[f"ankle_{root}"]
    thigh = shank + joints[f"knee_{root}"]
    trunk = thigh - joints[f"hip_{root}"]
    knee = -body.shank_length * down(shank)
    hip = knee - body.thigh_length * down(thigh)
    legs = segment_orientations(trunk, joints)
    positions = segment_positions(body, hip, trunk, legs)
    other = other_leg(root)
    ankle, foot = positions[f"ankle_{other}"], legs[other]["foot"]
    points = np.concatenate([foot_point(ankle, foot, heel_local(body)), foot_point(ankle, foot, toe_local(body))])
    return RootedPose(hip, trunk, positions, orientations_by_segment(trunk, legs), points)


def potential_energy(body: BodyModel, pose: RootedPose) -> np.ndarray:
    """Gravity's potential energy of the chain (J, up to a constant), per sample."""
    return GRAVITY * sum(body.segments[s].mass * pose.positions[s][1] for s in SEGMENT_NAMES)


@dataclass(frozen=True)
class ChainMatrices:
    """The chain on its root foot at each sample of a pose (n samples, the six JOINTS)."""

    mass: np.ndarray        # (n, 6, 6) kg m²: the joint-space mass matrix
    stiffness: np.ndarray   # (n, 6, 6) N m/rad: gravity's, the Hessian of the potential energy
    gravity: np.ndarray     # (n, 6) N m: the potential energy's gradient (the torque that holds the pose still)
    jacobian: np.ndarray    # (n, 4, 6) m/rad: of the other foot's points (POINTS)
    points: np.ndarray      # (n, 4) m: the other foot's points, relative to the root's ankle


def _shifted(joints: dict[str, np.ndarray], moves: dict[str, float]) -> dict[str, np.ndarray]:
    out = dict(joints)
    for j, d in moves.items():
        out[j] = out[j] + d
    return out


def chain_matrices(body: BodyModel, joints: dict[str, np.ndarray], root: str, pitch: np.ndarray) -> ChainMatrices:
    """M, K_g, ∇V and the other foot's points and Jacobian at the pose ``joints`` (each (n,)) on
    the ``root`` foot at ``pitch``: M = Σ m Jᵥᵀ Jᵥ + I J_ωᵀ J_ω over the segments, from central
    differences of the kinematics."""
    n = len(pitch)
    mass = np.zeros((n, 6, 6))
    jacobian = np.zeros((n, 4, 6))
    gravity = np.zeros((n, 6))
    com = {s: np.zeros((n, 2, 6)) for s in SEGMENT_NAMES}
    turn = {s: np.zeros((n, 6)) for s in SEGMENT_NAMES}
    energy = (lambda moves: potential_energy(body, rooted_pose(body, _shifted(joints, moves), root, pitch)))
    h = SECOND_STEP
    centre = rooted_pose(body, joints, root, pitch)
    level = potential_energy(body, centre)
    # each joint's energy a step either side: its gradient and its Hessian's diagonal
    side = {j: (energy({j: h}), energy({j: -h})) for j in JOINTS}
    for c, j in enumerate(JOINTS):
        plus = rooted_pose(body, _shifted(joints, {j: FIRST_STEP}), root, pitch)
        minus = rooted_pose(body, _shifted(joints, {j: -FIRST_STEP}), root, pitch)
        for s in SEGMENT_NAMES:
            com[s][:, :, c] = ((plus.positions[s] - minus.positions[s]) / (2 * FIRST_STEP)).T
            turn[s][:, c] = (plus.orientations[s] - minus.orientations[s]) / (2 * FIRST_STEP)
        jacobian[:, :, c] = ((plus.points - minus.points) / (2 * FIRST_STEP)).T
        gravity[:, c] = (side[j][0] - side[j][1]) / (2 * h)
    for s in SEGMENT_NAMES:
        seg = body.segments[s]
        mass += seg.mass * np.einsum("nki,nkj->nij", com[s], com[s]) + seg.inertia * np.einsum("ni,nj->nij", turn[s], turn[s])
    stiffness = np.zeros((n, 6, 6))
    for a, ja in enumerate(JOINTS):
        for b in range(a, 6):
            jb = JOINTS[b]
            if a == b:
                value = (side[ja][0] - 2 * level + side[ja][1]) / h**2
            else:
                value = (energy({ja: h, jb: h}) - energy({ja: h, jb: -h}) - energy({ja: -h, jb: h})
                         + energy({ja: -h, jb: -h})) / (4 * h * h)
            stiffness[:, a, b] = stiffness[:, b, a] = value
    points = centre.points.T
    return ChainMatrices(mass, stiffness, gravity, jacobian, points)


def stance_roots(on_r: np.ndarray, on_l: np.ndarray) -> np.ndarray:
    """Per sample, the root leg: the foot alone on the floor, or in double support the one that
    lifts next (the rear foot, which has carried the robot; the front one takes over as it lifts).
    In a double support nothing lifts after (the walk's last), the foot that stood before it."""
    n = len(on_r)
    root = np.full(n, "", dtype="<U1")
    single_r, single_l = on_r & ~on_l, on_l & ~on_r
    root[single_r], root[single_l] = "r", "l"
    lifts_next = ""
    for i in range(n - 1, -1, -1):  # backwards: the foot that stands alone next lifts the other
        if single_r[i] or single_l[i]:
            lifts_next = other_leg(root[i])
        elif on_r[i] and on_l[i]:
            root[i] = lifts_next
    stood = "l"
    for i in range(n):
        if not root[i]:
            root[i] = stood
        stood = root[i]
    return root


def chain_motion(body: BodyModel, time: np.ndarray, joints: dict[str, np.ndarray], root: np.ndarray,
                 root_ankle: np.ndarray, other_contact: np.ndarray, pitch: dict[str, np.ndarray],
                 polygon: str) -> dict[str, np.ndarray]:
    """The trace columns of the chain's real motion (``motion.motion_columns``: Eq 6's ZMP, the
    support, the margin): its ``joints`` on the ``root`` foot, whose ankle stands at ``root_ankle``
    (2, n) at the foot's ``pitch`` (per leg), the other foot touching as ``other_contact`` says.
    Eq 6 is not differentiated across a change of root (a new phase)."""
    from .motion import FLAT, motion_columns

    hip, trunk = np.zeros((2, len(time))), np.zeros(len(time))
    for leg in LEGS:
        sel = root == leg
        if sel.any():
            pose = rooted_pose(body, {j: joints[j][sel] for j in JOINTS}, leg, pitch[leg][sel])
            hip[:, sel] = pose.hip + root_ankle[:, sel]
            trunk[sel] = pose.trunk
    contact = {leg: np.where(root == leg, FLAT, other_contact).astype(int) for leg in LEGS}
    starts = [int(i) for i in np.flatnonzero(root[1:] != root[:-1]) + 1]
    return motion_columns(body, time, hip, trunk, segment_orientations(trunk, joints), contact, polygon, starts=starts)


def lowest_sole(body: BodyModel, motion: dict[str, np.ndarray]) -> float:
    """The lowest height (m) any heel or toe of a motion's trace columns reaches."""
    ends = [foot_point(np.stack([motion[f"ankle_{leg}_x"], motion[f"ankle_{leg}_y"]]), motion[f"foot_{leg}_theta"], local)[1]
            for leg in LEGS for local in (heel_local(body), toe_local(body))]
    return float(np.min(ends))
