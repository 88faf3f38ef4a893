"""The biped as one chain on the floor, linearised about its own state: the fast path's coupled model
of the real motion (``filter.real_trajectory: chain``; its stepping is ``actuation/chain.py``).

Eq 12 gives each joint its own inertia I_e and loads it with the torque the pattern needs there.
On a chain the joints are not alone: a stance ankle that gives turns the whole body above it, so
it moves the knee's and the hip's loads too, and in double support both feet on the floor close
the chain.  Here the chain is the whole robot, free in the plane: its coordinates z are the
right foot's pose (its ankle's x and y and its pitch: the *base*, a coordinate like any other,
on the floor or in the air) and the six joint angles.  Eq 12 becomes, near a state z_k (the
chain's own, at each communication step: ``actuation/chain.py``),

    M(z_k) z̈ = Bᵀ τ_actuators − ∇V(z_k) − K_g(z_k) (z − z_k) + Jᵀ f

M is the mass matrix of the seven segments in z, ∇V gravity's generalised force (the gradient of
the potential energy), K_g its Hessian (gravity's stiffness: negative for a body that topples),
B picks the joints, J is the Jacobian of the four sole points (each foot's heel and toe) and f
the floor's forces on them.  Neither foot is held by construction: a foot stands while the floor
pushes its points, and turns about one edge when it pushes only there (the plant's feet rock back
onto their heels in a delayed double support; a chain rooted on a foot held flat could not).
Velocity products (Coriolis) are left out: the slow gaits' rates are small (docs/judges.md, "The
chain", measures how little they weigh against the sizing's torques).  Pure functions over numpy
arrays.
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
BASE = ("ankle_r_x", "ankle_r_y", "foot_r_theta")  # the base coordinates, as the pattern's columns name them
COORDINATES = BASE + JOINTS
# the sole points: rows 2 i (x) and 2 i + 1 (y) of ``ChainPose.points`` and the Jacobian
POINTS = (("r", "heel"), ("r", "toe"), ("l", "heel"), ("l", "toe"))


def point_rows(leg: str, end: str) -> tuple[int, int]:
    """The x and y rows of one sole point."""
    i = POINTS.index((leg, end))
    return 2 * i, 2 * i + 1


@dataclass(frozen=True)
class RootedPose:
    """A pose of the chain with its root foot's ankle at the origin."""

    hip: np.ndarray                     # (2, n)
    trunk: np.ndarray                   # (n,) rad
    positions: dict[str, np.ndarray]    # segment CoMs, knees and ankles (2, n)
    orientations: dict[str, np.ndarray]  # every segment's orientation (n,)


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
    return RootedPose(hip, trunk, segment_positions(body, hip, trunk, legs), orientations_by_segment(trunk, legs))


@dataclass(frozen=True)
class ChainPose:
    """The chain's pose at coordinates z (n samples)."""

    hip: np.ndarray                     # (2, n)
    trunk: np.ndarray                   # (n,) rad
    positions: dict[str, np.ndarray]    # segment CoMs, knees and ankles (2, n), on the floor's axes
    orientations: dict[str, np.ndarray]  # every segment's orientation (n,)
    points: np.ndarray                  # (8, n): the sole points' x and y (POINTS)


def chain_pose(body: BodyModel, z: np.ndarray) -> ChainPose:
    """The pose at coordinates ``z`` ((9, n), in COORDINATES' order)."""
    joints = {j: z[3 + c] for c, j in enumerate(JOINTS)}
    rooted = rooted_pose(body, joints, "r", z[2])
    base = z[:2]
    positions = {k: v + base for k, v in rooted.positions.items()}
    points = np.concatenate([foot_point(positions[f"ankle_{leg}"], rooted.orientations[f"foot_{leg}"],
                                        heel_local(body) if end == "heel" else toe_local(body))
                             for leg, end in POINTS])
    return ChainPose(rooted.hip + base, rooted.trunk, positions, rooted.orientations, points)


def potential_energy(body: BodyModel, pose: ChainPose) -> np.ndarray:
    """Gravity's potential energy of the chain (J, above the floor), per sample."""
    return GRAVITY * sum(body.segments[s].mass * pose.positions[s][1] for s in SEGMENT_NAMES)


@dataclass(frozen=True)
class ChainMatrices:
    """The chain at each sample of a pose (n samples, the nine COORDINATES)."""

    mass: np.ndarray        # (n, 9, 9): the mass matrix (kg, kg m, kg m²)
    stiffness: np.ndarray   # (n, 9, 9): gravity's, the Hessian of the potential energy
    gravity: np.ndarray     # (n, 9): the potential energy's gradient (what holds the pose still)
    jacobian: np.ndarray    # (n, 8, 9): of the sole points (POINTS)
    points: np.ndarray      # (n, 8): the sole points themselves (POINTS)


@dataclass(frozen=True)
class _Moves:
    """Every move of chain_matrices' differences as the columns of one (k, m) array of offsets,
    and where each kind of move sits among the columns."""

    offsets: np.ndarray        # (k, m): none (the pose itself), then the moves below
    plus: np.ndarray           # each turning coordinate by +FIRST_STEP (positions' derivatives)
    minus: np.ndarray          # ... by -FIRST_STEP
    up: np.ndarray             # each turning coordinate by +SECOND_STEP (the energy's gradient, the Hessian's diagonal)
    down: np.ndarray           # ... by -SECOND_STEP
    pairs: tuple[tuple[int, ...], ...]  # (a, b, ++, +-, -+, --): each pair by (±, ±) SECOND_STEP (the Hessian's other terms)


def _moves(k: int) -> _Moves:
    h, turning = SECOND_STEP, list(range(2, k))
    moves: list[dict[int, float]] = [{}]
    first, second, pairs = [], [], []
    for i in turning:
        first.append((len(moves), len(moves) + 1))
        moves += [{i: FIRST_STEP}, {i: -FIRST_STEP}]
    for i in turning:
        second.append((len(moves), len(moves) + 1))
        moves += [{i: h}, {i: -h}]
    for a in turning:
        for b in range(a + 1, k):
            pairs.append((a, b, *range(len(moves), len(moves) + 4)))
            moves += [{a: sa * h, b: sb * h} for sa, sb in ((1, 1), (1, -1), (-1, 1), (-1, -1))]
    offsets = np.zeros((k, len(moves)))
    for c, move in enumerate(moves):
        for i, d in move.items():
            offsets[i, c] = d
    return _Moves(offsets, np.array([p for p, _ in first]), np.array([m for _, m in first]),
                  np.array([u for u, _ in second]), np.array([d for _, d in second]), tuple(pairs))


_MOVES = _moves(len(COORDINATES))  # made once: chain_matrices runs at every communication step


def chain_matrices(body: BodyModel, z: np.ndarray) -> ChainMatrices:
    """M, K_g, ∇V, the sole points and their Jacobian at the coordinates ``z`` ((9, n)):
    M = Σ m Jᵥᵀ Jᵥ + I J_ωᵀ J_ω over the segments, from central differences of the kinematics in
    the base's pitch and the joints; the base's x and y move every point by themselves, and the
    potential energy is linear in them.  Every shifted pose is taken in one vectorised call (the
    chain asks for one sample at each communication step: its cost is the call's, not the moves')."""
    n, k = z.shape[1], len(COORDINATES)
    mv = _MOVES
    m = mv.offsets.shape[1]
    # column c * n + j: move c of sample j
    pose = chain_pose(body, (z[:, None, :] + mv.offsets[:, :, None]).reshape(k, m * n))
    segments = [body.segments[s] for s in SEGMENT_NAMES]
    masses = np.array([s.mass for s in segments])
    inertias = np.array([s.inertia for s in segments])
    energy = potential_energy(body, pose).reshape(m, n)
    positions = np.stack([pose.positions[s] for s in SEGMENT_NAMES]).reshape(len(segments), 2, m, n)
    angles = np.stack([pose.orientations[s] for s in SEGMENT_NAMES]).reshape(len(segments), m, n)
    points = pose.points.reshape(8, m, n)
    h = SECOND_STEP
    # (n, ..., 9): the derivatives in every coordinate; the base's x and y move every point by themselves
    com = np.zeros((n, len(segments), 2, k))
    com[:, :, 0, 0] = com[:, :, 1, 1] = 1.0
    com[..., 2:] = np.moveaxis((positions[:, :, mv.plus] - positions[:, :, mv.minus]) / (2 * FIRST_STEP), 3, 0)
    turn = np.zeros((n, len(segments), k))
    turn[..., 2:] = np.moveaxis((angles[:, mv.plus] - angles[:, mv.minus]) / (2 * FIRST_STEP), 2, 0)
    jacobian = np.zeros((n, 8, k))
    jacobian[:, 0::2, 0] = jacobian[:, 1::2, 1] = 1.0
    jacobian[..., 2:] = np.moveaxis((points[:, mv.plus] - points[:, mv.minus]) / (2 * FIRST_STEP), 2, 0)
    gravity = np.zeros((n, k))
    gravity[:, 1] = GRAVITY * masses.sum()
    gravity[:, 2:] = ((energy[mv.up] - energy[mv.down]) / (2 * h)).T
    mass = (np.einsum("s,nski,nskj->nij", masses, com, com) + np.einsum("s,nsi,nsj->nij", inertias, turn, turn))
    stiffness = np.zeros((n, k, k))
    stiffness[:, range(2, k), range(2, k)] = ((energy[mv.up] - 2 * energy[0] + energy[mv.down]) / h**2).T
    for a, b, pp, pm, mp, mm in mv.pairs:
        stiffness[:, a, b] = stiffness[:, b, a] = (energy[pp] - energy[pm] - energy[mp] + energy[mm]) / (4 * h * h)
    return ChainMatrices(mass, stiffness, gravity, jacobian, points[:, 0].T)


def chain_motion(body: BodyModel, time: np.ndarray, joints: dict[str, np.ndarray], base: np.ndarray,
                 contact: dict[str, np.ndarray], polygon: str) -> dict[str, np.ndarray]:
    """The trace columns of the chain's real motion (``motion.motion_columns``: Eq 6's ZMP, the
    support, the margin): its ``joints`` on its ``base`` ((3, n): the right ankle's x, y and the
    right foot's pitch), each foot touching as ``contact`` says (motion.SWING/TOE/HEEL/FLAT).  The
    support reads each foot's pitch (the scenario's rule, as for the plan)."""
    from .motion import motion_columns

    rooted = rooted_pose(body, joints, "r", base[2])
    columns = motion_columns(body, time, rooted.hip + base[:2], rooted.trunk, segment_orientations(rooted.trunk, joints),
                             contact, polygon)
    # the trace's own account of the feet, as the fast path's real.csv gives it: each foot's
    # contact code and the lowest heel or toe at each sample
    for leg in LEGS:
        columns[f"contact_{leg}"] = np.asarray(contact[leg], dtype=float)
    columns["lowest_sole_y"] = np.min([end[1] for leg in LEGS for end in _sole_ends(body, columns, leg)], axis=0)
    return columns


def _sole_ends(body: BodyModel, motion: dict[str, np.ndarray], leg: str) -> tuple[np.ndarray, np.ndarray]:
    """One foot's heel and toe (2, n) in a motion's trace columns."""
    ankle = np.stack([motion[f"ankle_{leg}_x"], motion[f"ankle_{leg}_y"]])
    pitch = motion[f"foot_{leg}_theta"]
    return foot_point(ankle, pitch, heel_local(body)), foot_point(ankle, pitch, toe_local(body))


def sole_slide(body: BodyModel, motion: dict[str, np.ndarray], contact: dict[str, np.ndarray]) -> float:
    """The farthest (m) any heel or toe slides over the floor while it touches it without a
    break (``contact``'s codes per foot), from where it touched."""
    from .motion import FLAT, HEEL, TOE

    worst = 0.0
    for leg in LEGS:
        for end, codes in zip(_sole_ends(body, motion, leg), ((FLAT, HEEL), (FLAT, TOE))):
            on = np.isin(contact[leg], codes)
            firsts = np.flatnonzero(on & ~np.r_[False, on[:-1]])
            lasts = np.flatnonzero(on & ~np.r_[on[1:], False]) + 1
            for first, last in zip(firsts, lasts):
                worst = max(worst, float(np.max(np.abs(end[0, first:last] - end[0, first]))))
    return worst


def lowest_sole(body: BodyModel, motion: dict[str, np.ndarray]) -> float:
    """The lowest height (m) any heel or toe of a motion's trace columns reaches."""
    return float(np.min(motion["lowest_sole_y"]))
